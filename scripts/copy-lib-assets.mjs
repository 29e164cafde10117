#!/usr/bin/env node
// Copies the non-TypeScript files the library needs at run time next to its compiled JS.
import { copyFileSync, mkdirSync } from 'node:fs';
import { fileURLToPath } from 'node:url';

const root = fileURLToPath(new URL('..', import.meta.url));
mkdirSync(`${root}dist/ik`, { recursive: true });
copyFileSync(`${root}src/ik/wasm-ik.wasm`, `${root}dist/ik/wasm-ik.wasm`);
