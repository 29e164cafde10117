/**
 * Browser side of `npm run bench -- --env chromium`: bench/run.ts serves the demo page
 * (index.html) with Vite and opens it in headless Chromium with `?bench=<names>`; the demo loads
 * this module once it is up (src/demo/main.ts). The query string names the benchmarks and
 * options; the outputs land on `window.__benchResult` (or the failure on `window.__benchError`).
 * LimbSolver.load() finds the wasm module through Vite (`new URL('./wasm-ik.wasm', import.meta.url)`).
 */
import { runBenches, type BenchOptions, type BenchOutput } from './benches.js';

declare global {
  interface Window {
    __benchStarted?: boolean;
    __benchResult?: Record<string, BenchOutput>;
    __benchError?: string;
  }
}

function numberParam(params: URLSearchParams, key: string): number | undefined {
  const v = params.get(key);
  return v === null || v === '' ? undefined : Number(v);
}

async function main(): Promise<void> {
  window.__benchStarted = true;
  const params = new URLSearchParams(location.search);
  const names = (params.get('bench') ?? '').split(',').filter((s) => s !== '');
  const options: BenchOptions = {
    env: 'chromium',
    samples: numberParam(params, 'samples'),
    seed: numberParam(params, 'seed'),
    ccdikIterations: numberParam(params, 'ccdikIterations'),
    minutes: numberParam(params, 'minutes'),
    log: (line) => console.log(line),
  };
  const status = document.getElementById('status');
  if (status) status.textContent = `benchmark: running ${names.join(', ')}`;
  window.__benchResult = await runBenches(names, options);
  if (status) status.textContent = 'benchmark: done';
}

main().catch((err: unknown) => {
  window.__benchError = err instanceof Error ? `${err.name}: ${err.message}\n${err.stack ?? ''}` : String(err);
});
