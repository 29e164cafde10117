/**
 * Vitest global setup: builds the library (`npm run build:lib`: the wasm solver, dist/ and its
 * bundled models) once, before any test file runs. The CLI and package tests run what dist/ holds,
 * so a dist/ left from before a change (a new model in public/models) would test the old one, and
 * a build inside one test file would rewrite dist/ while another file's CLI reads it.
 */
import { execFileSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';

export default function setup(): void {
  execFileSync('npm', ['run', '--silent', 'build:lib'], { cwd: fileURLToPath(new URL('..', import.meta.url)), stdio: ['ignore', 'ignore', 'inherit'] });
}
