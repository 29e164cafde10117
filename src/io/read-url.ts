/**
 * The bytes behind a URL, in Node and in the browser: `file:` URLs through node:fs, everything
 * else through fetch (an HTTP error status is an error). A relative string resolves against the
 * page, or in Node against the working directory. One reader for the solver, the network and the
 * avatar; each wraps the error in its own load error.
 */
export async function readUrl(source: URL | string): Promise<ArrayBuffer> {
  const url = source instanceof URL ? source : new URL(source, globalThis.location?.href ?? `file://${process.cwd()}/`);
  if (url.protocol === 'file:') {
    // Names in variables: bundlers leave node-only imports alone (Vite: @vite-ignore).
    const fsName = 'node:fs/promises';
    const urlName = 'node:url';
    const fs = (await import(/* @vite-ignore */ fsName)) as typeof import('node:fs/promises');
    const { fileURLToPath } = (await import(/* @vite-ignore */ urlName)) as typeof import('node:url');
    const buf = await fs.readFile(fileURLToPath(url));
    return buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength) as ArrayBuffer;
  }
  const res = await fetch(url);
  if (!res.ok) throw new Error(`HTTP ${res.status} ${res.statusText}`);
  return res.arrayBuffer();
}
