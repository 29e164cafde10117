/**
 * A tiny timing harness in the style of three-mesh-bvh's benchmark: warm up, then time several
 * runs of a loop, each run capped in time, and report the median throughput. Env-agnostic: it
 * uses only `performance.now()`, so the same code runs in Node and in the browser.
 */

export interface TimingOptions {
  /** Time spent calling the body before any run is timed (lets the JIT and caches settle). */
  warmupMs?: number;
  /** Number of timed runs; the median is reported. */
  runs?: number;
  /** A run calls the body until at least this much time has passed. */
  runMs?: number;
}

export interface Timing {
  /** Median over the runs of operations per second. */
  opsPerSec: number;
  /** Median seconds per operation (1 / opsPerSec). */
  secPerOp: number;
  /** Each run's operations per second, in run order. */
  runs: number[];
  /** Operations performed in all timed runs together. */
  ops: number;
}

export const DEFAULT_TIMING: Required<TimingOptions> = { warmupMs: 150, runs: 5, runMs: 300 };

export function median(values: readonly number[]): number {
  if (values.length === 0) return NaN;
  const s = [...values].sort((a, b) => a - b);
  const h = s.length >> 1;
  return s.length % 2 === 1 ? s[h]! : 0.5 * (s[h - 1]! + s[h]!);
}

/** The p-th percentile (nearest rank below: the value at floor(p/100 * n) of the sorted values); NaN for none. */
export function percentile(values: ArrayLike<number>, p: number): number {
  const s = Array.from(values).sort((a, b) => a - b);
  return s.length ? s[Math.min(s.length - 1, Math.floor((p / 100) * s.length))]! : Number.NaN;
}

/** Call `body` until `ms` have passed; returns [calls, elapsed ms]. */
function loopFor(body: () => void, ms: number): [number, number] {
  let calls = 0;
  const t0 = performance.now();
  let t = t0;
  do {
    body();
    calls++;
    t = performance.now();
  } while (t - t0 < ms);
  return [calls, t - t0];
}

/**
 * Time `body`, which performs `opsPerCall` operations per call (for example one pass over a
 * sample set). Nothing is allocated here between calls.
 */
export function measure(body: () => void, opsPerCall: number, options: TimingOptions = {}): Timing {
  const { warmupMs, runs, runMs } = { ...DEFAULT_TIMING, ...options };
  if (warmupMs > 0) loopFor(body, warmupMs);
  const rates: number[] = [];
  let ops = 0;
  for (let r = 0; r < runs; r++) {
    const [calls, ms] = loopFor(body, runMs);
    ops += calls * opsPerCall;
    rates.push((calls * opsPerCall * 1000) / ms);
  }
  const opsPerSec = median(rates);
  return { opsPerSec, secPerOp: 1 / opsPerSec, runs: rates, ops };
}
