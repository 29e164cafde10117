/** Files for the benchmarks: read from disk in Node, fetched in Chromium (Vite serves the repository root in the bench). */
import type { BenchEnv } from './ik.js';

export async function asset(env: BenchEnv, path: string): Promise<Uint8Array> {
  if (env === 'node') {
    const { readFile } = await import('node:fs/promises');
    return new Uint8Array(await readFile(new URL(`../public/${path}`, import.meta.url)));
  }
  const res = await fetch(`/${path}`);
  if (!res.ok) throw new Error(`bench: /${path}: HTTP ${res.status}`);
  return new Uint8Array(await res.arrayBuffer());
}

/** A repository file (a test fixture): from disk in Node, from the bench's Vite dev server in Chromium. */
export async function fixture(env: BenchEnv, path: string): Promise<Uint8Array> {
  if (env === 'node') {
    const { readFile } = await import('node:fs/promises');
    return new Uint8Array(await readFile(new URL(`../${path}`, import.meta.url)));
  }
  const res = await fetch(`/${path}`);
  if (!res.ok) throw new Error(`bench: /${path}: HTTP ${res.status}`);
  return new Uint8Array(await res.arrayBuffer());
}
