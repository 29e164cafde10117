/** Files the demo serves (public/), for the benchmarks: read from disk in Node, fetched in Chromium. */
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
