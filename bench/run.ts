/**
 * Benchmark runner: `npm run bench -- [--only ik] [--json] [--env node|chromium]`.
 *
 * --env node (default) runs the benchmarks in this process (tsx loads the solver from src/).
 * --env chromium serves the demo page (index.html) with Vite (the repo's vite.config.ts) and runs
 * the same benchmarks in it, in headless Chromium through playwright-core (`?bench=<names>`).
 *
 * With --json, stdout carries exactly one JSON object, `{"<name>": {...}, ...}`, on one line;
 * progress goes to stderr. Benchmarks are the entries of BENCHES in bench/benches.ts.
 */
import { Console } from 'node:console';
import { existsSync } from 'node:fs';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { Command, InvalidArgumentError, Option } from 'commander';
import { BENCH_NAMES, DEFAULT_BENCHES, runBenches, unknownBenches, type BenchEnv, type BenchOptions, type BenchOutput } from './benches.js';
import { SAMPLING } from './display-allocations.js';

const ROOT = fileURLToPath(new URL('..', import.meta.url));
/** Debian's chromium package; BENCH_CHROMIUM overrides it. */
const CHROMIUM = process.env.BENCH_CHROMIUM ?? '/usr/bin/chromium';
const PAGE_TIMEOUT_MS = 120_000;
/** The soak's simulated minutes run at about 10 s each in headless Chromium here: its page waits longer. */
const SOAK_MS_PER_MINUTE = 30_000;
/** The reach bench's 10,000 cases (two passes) take about 3 minutes in headless Chromium here. */
const REACH_MS_PER_CASE = 60;

const log = (line: string) => void process.stderr.write(`${line}\n`);

function positiveInt(what: string) {
  return (v: string): number => {
    const n = Number(v);
    if (!Number.isInteger(n) || n < 1) throw new InvalidArgumentError(`${what} must be a positive integer.`);
    return n;
  };
}

function names(v: string, previous: string[] | undefined): string[] {
  return [...(previous ?? []), ...v.split(',').map((s) => s.trim()).filter((s) => s !== '')];
}

type RunOptions = Omit<BenchOptions, 'log' | 'env'>;

async function runInNode(selected: readonly string[], options: RunOptions): Promise<Record<string, BenchOutput>> {
  return runBenches(selected, { ...options, env: 'node', log });
}

async function runInChromium(selected: readonly string[], options: RunOptions): Promise<Record<string, BenchOutput>> {
  if (!existsSync(CHROMIUM)) {
    throw new Error(`--env chromium needs Chromium at ${CHROMIUM}, which is missing: install it with \`apt-get install chromium\` (Debian/Ubuntu).`);
  }
  const { createServer, createLogger } = await import('vite');
  const { chromium } = await import('playwright-core');

  const server = await createServer({
    root: ROOT,
    configFile: join(ROOT, 'vite.config.ts'),
    // Vite's messages go to stderr, warnings and errors only, so stdout stays for the result.
    customLogger: createLogger('warn', { console: new Console(process.stderr, process.stderr) }),
    clearScreen: false,
    // Own dependency cache, so a dev server running beside this one is not disturbed.
    cacheDir: 'node_modules/.vite-bench',
    server: { port: 0, strictPort: false, host: '127.0.0.1', hmr: false, watch: null },
    // Pre-bundle up front so no dependency discovery reloads the page mid-run.
    optimizeDeps: { entries: ['index.html', 'bench/browser-entry.ts'], include: ['three', 'three/addons/animation/CCDIKSolver.js'] },
  });
  let browser: Awaited<ReturnType<typeof chromium.launch>> | undefined;
  try {
    await server.listen();
    const base = server.resolvedUrls?.local[0];
    if (!base) throw new Error('the Vite dev server did not report a local URL');
    const query = new URLSearchParams({ bench: selected.join(',') });
    if (options.samples !== undefined) query.set('samples', String(options.samples));
    if (options.seed !== undefined) query.set('seed', String(options.seed));
    if (options.ccdikIterations !== undefined) query.set('ccdikIterations', String(options.ccdikIterations));
    if (options.minutes !== undefined) query.set('minutes', String(options.minutes));
    const url = new URL(`index.html?${query}`, base).href;
    const pageTimeout = PAGE_TIMEOUT_MS + (selected.includes('soak') ? (options.minutes ?? 10) * SOAK_MS_PER_MINUTE : 0) + (selected.includes('reach') ? (options.samples ?? 10_000) * REACH_MS_PER_CASE : 0);
    log(`bench: serving ${url}`);

    browser = await chromium.launch({
      executablePath: CHROMIUM,
      headless: true,
      args: ['--no-sandbox', '--disable-background-networking', '--disable-component-update', '--disable-gpu', '--enable-precise-memory-info'],
    });
    log(`bench: Chromium ${browser.version()}`);
    const page = await browser.newPage();

    // Any page error, failed request or crash ends the run with that error.
    let fail: (err: Error) => void = () => {};
    const failed = new Promise<never>((_, reject) => {
      fail = reject;
    });
    failed.catch(() => {});
    page.on('console', (msg) => log(`[chromium] ${msg.type() === 'log' ? '' : `${msg.type()}: `}${msg.text()}`));
    page.on('pageerror', (err) => {
      log(`[chromium] page error: ${err.stack ?? err.message}`);
      fail(new Error(`page error in Chromium: ${err.message}`));
    });
    page.on('requestfailed', (req) => fail(new Error(`Chromium could not load ${req.url()}: ${req.failure()?.errorText ?? 'failed'}`)));
    page.on('response', (res) => {
      if (res.status() >= 400) fail(new Error(`Chromium got HTTP ${res.status()} for ${res.url()}`));
    });
    page.on('crash', () => fail(new Error('the Chromium page crashed')));

    // The pipeline bench's allocation count: the V8 sampling heap profiler of the page.
    const cdp = await page.context().newCDPSession(page);
    await page.exposeFunction('__benchHeapSampling', async (cmd: 'start' | 'stop') => {
      if (cmd === 'start') {
        await cdp.send('HeapProfiler.startSampling', SAMPLING);
        return null;
      }
      const { profile } = await cdp.send('HeapProfiler.stopSampling');
      return profile.head;
    });
    // The soak bench's heap figure: the page's used heap after a full collection.
    await page.exposeFunction('__benchHeapAfterGc', async () => {
      await cdp.send('HeapProfiler.collectGarbage');
      return (await cdp.send('Runtime.getHeapUsage')).usedSize;
    });
    await Promise.race([page.goto(url, { waitUntil: 'load' }), failed]);
    const done = page.waitForFunction(() => window.__benchResult !== undefined || window.__benchError !== undefined, null, {
      timeout: pageTimeout,
      polling: 200,
    });
    try {
      await Promise.race([done, failed]);
    } catch (err) {
      if (err instanceof Error && err.name === 'TimeoutError') {
        const started = await page.evaluate(() => window.__benchStarted === true).catch(() => false);
        throw new Error(`no benchmark result from Chromium within ${pageTimeout / 1000} s (${started ? 'the page started the run' : 'bench/browser-entry.ts never started'})`);
      }
      throw err;
    }
    const { result, error } = await page.evaluate(() => ({ result: window.__benchResult, error: window.__benchError }));
    if (error !== undefined) throw new Error(`the benchmark failed in Chromium: ${error}`);
    if (result === undefined) throw new Error('the page reported no result');
    return result;
  } finally {
    await browser?.close().catch(() => {});
    await server.close().catch(() => {});
  }
}

function printTables(outputs: Record<string, BenchOutput>): void {
  const lines: string[] = [];
  for (const [name, output] of Object.entries(outputs)) {
    const width = Math.max(...output.rows.map(([label]) => label.length));
    lines.push(`${name}`, `${'-'.repeat(name.length)}`);
    for (const [label, value] of output.rows) lines.push(`  ${label.padEnd(width)}  ${value}`);
    lines.push('');
  }
  process.stdout.write(`${lines.join('\n')}`);
}

async function main(argv: string[]): Promise<void> {
  const program = new Command('bench')
    .description('manikin-web benchmarks')
    .option('--only <names>', `comma-separated benchmarks to run (known: ${BENCH_NAMES.join(', ')}; default: all)`, names)
    .option('--json', 'print one JSON object on stdout (progress on stderr)', false)
    .addOption(new Option('--env <env>', 'where to run').choices(['node', 'chromium']).default('node'))
    .option('--samples <n>', 'workload size (ik: arm solves, default 4096)', positiveInt('--samples'))
    .option('--seed <n>', 'workload seed', positiveInt('--seed'))
    .option('--ccdik-iterations <n>', 'ik: CCDIKSolver iteration setting (default: the documented 1)', positiveInt('--ccdik-iterations'))
    .option('--minutes <n>', 'soak: simulated minutes (default 10)', positiveInt('--minutes'))
    .showHelpAfterError();
  program.parse(argv);
  const opts = program.opts<{ only?: string[]; json: boolean; env: BenchEnv; samples?: number; seed?: number; ccdikIterations?: number; minutes?: number }>();

  const selected = opts.only && opts.only.length > 0 ? [...new Set(opts.only)] : [...DEFAULT_BENCHES];
  const bad = unknownBenches(selected);
  if (bad.length > 0) throw new Error(`unknown benchmark${bad.length > 1 ? 's' : ''} ${bad.map((b) => `"${b}"`).join(', ')} (known: ${BENCH_NAMES.join(', ')})`);

  const runOptions: RunOptions = { samples: opts.samples, seed: opts.seed, ccdikIterations: opts.ccdikIterations, minutes: opts.minutes };
  const t0 = performance.now();
  const outputs = opts.env === 'chromium' ? await runInChromium(selected, runOptions) : await runInNode(selected, runOptions);
  log(`bench: done in ${((performance.now() - t0) / 1000).toFixed(1)} s`);

  if (opts.json) {
    const json: Record<string, unknown> = {};
    for (const [name, output] of Object.entries(outputs)) json[name] = output.json;
    process.stdout.write(`${JSON.stringify(json)}\n`);
  } else {
    printTables(outputs);
  }
}

main(process.argv).catch((err: unknown) => {
  log(`bench: ${err instanceof Error ? err.message : String(err)}`);
  process.exitCode = 1;
});
