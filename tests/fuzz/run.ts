/**
 * `npm run fuzz [-- --runs N] [--only ts|python]`: every fuzz entry point with N generated inputs
 * (default 10,000), TypeScript (fast-check, tests/fuzz/targets.ts) then Python (Hypothesis,
 * training/tests/test_fuzz.py). Prints one JSON object; exits 1 on the first failure, after
 * writing the failing input to tests/fixtures/fuzz/ (text inputs) so that it is replayed from
 * then on (`npm test` and pytest replay every file there).
 */
import fc from 'fast-check';
import { spawnSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { parseArgs } from 'node:util';
import { TARGETS, emptyTally, fuzzProperty, type FuzzTally } from './targets.js';

const { values } = parseArgs({ options: { runs: { type: 'string', default: '10000' }, only: { type: 'string' }, seed: { type: 'string' } } });
const runs = Number(values.runs);
if (!Number.isInteger(runs) || runs < 1) throw new Error(`--runs must be a whole number of at least 1, got ${values.runs}`);
const seed = values.seed === undefined ? Date.now() % 2 ** 31 : Number(values.seed);
const ROOT = fileURLToPath(new URL('../../', import.meta.url));
const started = performance.now();
const report: Record<string, unknown> = { runs_per_entry_point: runs, seed };

function finish(failed: string | null): never {
  report.failed = failed;
  report.seconds = Math.round((performance.now() - started) / 100) / 10;
  console.log(JSON.stringify({ fuzz: report }, null, 1));
  process.exit(failed ? 1 : 0);
}

if (values.only !== 'python') {
  const ts: Record<string, FuzzTally & { inputs: number }> = {};
  report.typescript = ts;
  for (const target of TARGETS) {
    await target.prepare?.();
    const tally = emptyTally();
    const r = await fc.check(fuzzProperty(target, tally), { numRuns: runs, seed });
    ts[target.name] = { inputs: r.numRuns, ...tally, slowestMs: Math.round(tally.slowestMs * 10) / 10 };
    if (r.failed) {
      const input = r.counterexample?.[0];
      const kept = target.keep && typeof input === 'string' ? target.keep(input) : null;
      console.error(`fuzz: ${target.name} failed after ${r.numRuns} inputs (seed ${seed}): ${(r.errorInstance as Error)?.stack ?? String(r.errorInstance)}`);
      console.error(kept ? `the input is kept as tests/fixtures/fuzz/${kept}` : `the input: ${JSON.stringify(input).slice(0, 2000)}`);
      finish(target.name);
    }
  }
}

if (values.only !== 'ts') {
  const python = process.env.MANIKIN_PYTHON ?? (existsSync(join(ROOT, '.venv/bin/python')) ? join(ROOT, '.venv/bin/python') : 'python3');
  const dir = mkdtempSync(join(tmpdir(), 'manikin-fuzz-report-'));
  const counts = join(dir, 'counts.json');
  const r = spawnSync(python, ['-m', 'pytest', '-q', '-x', '-p', 'no:cacheprovider', 'tests/test_fuzz.py'], {
    cwd: join(ROOT, 'training'),
    env: { ...process.env, MANIKIN_FUZZ_EXAMPLES: String(runs), MANIKIN_FUZZ_REPORT: counts, MANIKIN_FUZZ_SEED: String(seed) },
    stdio: ['ignore', 'pipe', 'inherit'],
    encoding: 'utf8',
  });
  report.python = existsSync(counts) ? JSON.parse(readFileSync(counts, 'utf8')) : {};
  rmSync(dir, { recursive: true, force: true });
  if (r.status !== 0) {
    console.error(r.stdout);
    finish('python');
  }
}
finish(null);
