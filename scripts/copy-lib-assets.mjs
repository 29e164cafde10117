#!/usr/bin/env node
// Copies the non-TypeScript files the library needs at run time next to its compiled JS: the wasm
// solver, and the bundled ONNX models (dist/models/, the runtime's default model location).
import { copyFileSync, existsSync, mkdirSync, readdirSync } from 'node:fs';
import { fileURLToPath } from 'node:url';

const root = fileURLToPath(new URL('..', import.meta.url));
mkdirSync(`${root}dist/ik`, { recursive: true });
copyFileSync(`${root}src/ik/wasm-ik.wasm`, `${root}dist/ik/wasm-ik.wasm`);
mkdirSync(`${root}dist/models`, { recursive: true });
const models = `${root}public/models`;
if (existsSync(models)) {
  for (const f of readdirSync(models)) if (f.endsWith('.onnx') || f.endsWith('.md')) copyFileSync(`${models}/${f}`, `${root}dist/models/${f}`);
}
mkdirSync(`${root}dist/avatar`, { recursive: true });
if (existsSync(`${root}public/avatar/manikin-avatar.glb`)) copyFileSync(`${root}public/avatar/manikin-avatar.glb`, `${root}dist/avatar/manikin-avatar.glb`);
