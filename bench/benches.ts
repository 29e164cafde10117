/**
 * The benchmarks by name, env-agnostic (no node: imports): bench/run.ts runs them in Node, and
 * bench/browser-entry.ts runs the same entries in Chromium. Add a benchmark (for example
 * `pipeline`) as one more entry of BENCHES.
 */
import { runIkBench, type BenchEnv } from './ik.js';
import { runPipelineBench } from './pipeline.js';
import { asset, fixture } from './assets.js';
import { runReachBench } from './reach.js';
import { runSoakBench } from './soak.js';

export type { BenchEnv } from './ik.js';

export interface BenchOptions {
  env: BenchEnv;
  /** Workload size (each benchmark says what it counts). */
  samples?: number | undefined;
  seed?: number | undefined;
  /** ik: CCDIKSolver `iteration` setting. */
  ccdikIterations?: number | undefined;
  /** soak: simulated minutes (default 10). */
  minutes?: number | undefined;
  log: (line: string) => void;
}

export interface BenchOutput {
  /** The object printed under the benchmark's name with --json. */
  json: Record<string, unknown>;
  /** Label / value rows of the readable table. */
  rows: [string, string][];
}

export interface Bench {
  description: string;
  run(options: BenchOptions): Promise<BenchOutput>;
}

function rate(perS: number): string {
  const ns = 1e9 / perS;
  const r = perS >= 1e6 ? `${(perS / 1e6).toFixed(2)} M/s` : `${(perS / 1e3).toFixed(1)} k/s`;
  return `${r}  (${ns < 100 ? ns.toFixed(1) : ns.toFixed(0)} ns each)`;
}

const metres = (m: number) => `${m.toExponential(2)} m`;

export const BENCHES: Readonly<Record<string, Bench>> = Object.freeze({
  ik: {
    description: 'analytic wasm limb solver: the runtime path (solveBody), single limbs and the batch path (offline, eval) vs three.js CCDIKSolver on random arm targets',
    async run(o: BenchOptions): Promise<BenchOutput> {
      const { figures: f, details: d } = await runIkBench({
        env: o.env, samples: o.samples, seed: o.seed, ccdikIterations: o.ccdikIterations, log: o.log,
      });
      const rows: [string, string][] = [
        ['solveBody (the runtime path: whole body, assembly, states), bodies', rate(f.body_solves_per_s)],
        ['solveBody, per limb', rate(f.body_limb_solves_per_s)],
        ['solveLimb (one arm per call)', rate(f.limb_solves_per_s)],
        [`solveBatch (${d.batchFrames} frames x 4 limbs)`, rate(f.batch_limb_solves_per_s)],
        [`CCDIKSolver.update (iteration ${f.ccdik_iterations_setting})`, rate(f.ccdik_limb_solves_per_s)],
        ['speedup vs CCDIK, single', `${f.speedup_vs_ccdik_single.toFixed(1)} x`],
        ['speedup vs CCDIK, batch', `${f.speedup_vs_ccdik_batch.toFixed(1)} x`],
        ['max end error, solveLimb', metres(f.max_end_error_m)],
        ['max end error, solveBatch (all 4 limbs)', `${metres(d.batchMaxEndError)}; arms ${d.batchMatchesSingle ? 'identical to' : 'DIFFER from'} solveLimb`],
        ['CCDIK end error, mean / max', `${metres(f.ccdik_mean_end_error_m)} / ${metres(d.ccdikMaxEndError)}`],
        ['CCDIK iterations, mean (setting)', `${f.ccdik_mean_iterations} (${f.ccdik_iterations_setting})`],
        ['targets out of reach', String(d.outOfReach)],
        ['  wrapper copy-in/out alone (no wasm)', rate(d.copyInOutOnlyPerS)],
        ['  batch copy-in/out alone, per limb', rate(d.batchCopyOnlyPerS)],
        ['  CCDIK reset + update', rate(d.ccdikWithResetPerS)],
        ['  CCDIK reset alone (subtracted)', rate(d.ccdikResetOnlyPerS)],
        ['env / samples', `${f.env} / ${f.samples} arm solves`],
      ];
      return { json: { ...f }, rows };
    },
  },
  pipeline: {
    description: 'network step, display update (solver + avatar), allocations, offline solve (manikin-s; manikin-l on a 60 s track)',
    async run(o: BenchOptions): Promise<BenchOutput> {
      const f = await runPipelineBench({ env: o.env, samples: o.samples, log: o.log });
      const ms = (x: number) => `${x.toFixed(3)} ms`;
      const rows: [string, string][] = [
        ['network step p50 / p99', `${ms(f.network_step_ms_p50)} / ${ms(f.network_step_ms_p99)}`],
        ['display update p50 / p99 (solver + avatar pose)', `${ms(f.display_update_ms_p50)} / ${ms(f.display_update_ms_p99)}`],
        ['update starting a network step p50 / p99', `${ms(f.update_with_network_ms_p50)} / ${ms(f.update_with_network_ms_p99)}`],
        ['allocated per display frame (steady state)', `${f.allocated_bytes_per_frame.toFixed(2)} bytes (profiling sessions in order: ${f.allocated_bytes_per_frame_sessions.map((b) => b.toFixed(2)).join(', ')})`],
        ['a hand lost 2 s in every 5: allocated per frame', `${f.lost_hand_allocated_bytes_per_frame.toFixed(2)} bytes (sessions: ${f.lost_hand_allocated_bytes_per_frame_sessions.map((b) => b.toFixed(2)).join(', ')})`],
        ['five-point mode (manikin-5p): display update p50, allocated per frame', `${ms(f.five_point_display_update_ms_p50)}, ${f.five_point_allocated_bytes_per_frame.toFixed(2)} bytes (sessions: ${f.five_point_allocated_bytes_per_frame_sessions.map((b) => b.toFixed(2)).join(', ')})`],
        ['offline solve', `${f.offline_frames_per_s.toFixed(0)} frames/s`],
        ['offline solve, manikin-l on a 60 s track at 30 fps', `${f.offline_l_frames_per_s.toFixed(0)} frames/s; ready to play in the demo (parse + manikin-l + direct + heuristic) ${f.offline_l_60s_ready_s.toFixed(2)} s`],
        ['model', `${f.model} (${f.model_parameters_note})`],
      ];
      return { json: { ...f }, rows };
    },
  },
  soak: {
    description: 'a simulated 90 Hz session (10 minutes, --minutes N) streaming the sample tracks end to end, with faults on a seeded schedule: lost hands and head, device switches, teleports, NaN and absurd poses, bad timestamps, rate bursts (not in the default run: --only soak)',
    async run(o: BenchOptions): Promise<BenchOutput> {
      const f = await runSoakBench({ env: o.env, minutes: o.minutes, seed: o.seed, asset: (path) => asset(o.env, path), log: o.log });
      const rows: [string, string][] = [
        ['simulated session', `${f.minutes} min, ${f.frames} frames, ${f.faults} faults (${Object.entries(f.faults_by_kind).map(([k, n]) => `${k} ${n}`).join(', ')})`],
        ['heap growth (after a collection, start to end)', `${f.heap_growth_bytes} bytes`],
        ['invalid poses outside faults', String(f.invalid_outside_faults)],
        ['longest recovery after a fault', `${f.max_recovery_s.toFixed(3)} s (${f.max_recovery_fault || 'none'})`],
        [`update p99, first / last slice (${f.slice_minutes} min each)`, `${f.p99_ms_first_slice.toFixed(3)} / ${f.p99_ms_last_slice.toFixed(3)} ms`],
      ];
      return { json: { ...f }, rows };
    },
  },
  reach: {
    description: 'hands on the trackers wherever a body can reach: real poses of every dataset perturbed within the joint ranges (10,000 cases, --samples N), streamed to the live manikin-s at 90 Hz; on target = wrist within 1 mm (not in the default run: --only reach)',
    async run(o: BenchOptions): Promise<BenchOutput> {
      const f = await runReachBench({ env: o.env, samples: o.samples, seed: o.seed, fixture: (path) => fixture(o.env, path), asset: (path) => asset(o.env, path), log: o.log });
      const rows: [string, string][] = [
        ['cases (poses)', `${f.cases} (${f.poses})`],
        ['wrists within 1 mm of their trackers', `${f.on_target_pct.toFixed(2)} % (collars only: ${f.collars_only_on_target_pct.toFixed(2)} %)`],
        ['worst miss', `${metres(f.worst_miss_m)} (collars only: ${metres(f.collars_only_worst_miss_m)})`],
        ['ROM violations', `${f.rom_violation_pct.toFixed(3)} % of cases`],
        ['display update median / p99', `${f.median_ms.toFixed(4)} / ${f.p99_ms.toFixed(4)} ms`],
        ...Object.entries(f.by_dataset).map(([k, d]): [string, string] => [`  ${k}`, `${d.cases} cases, ${d.on_target_pct.toFixed(2)} % on target, worst ${metres(d.worst_miss_m)}`]),
      ];
      return { json: { ...f }, rows };
    },
  },
});

/** Benchmarks a plain `npm run bench` runs (the soak and the reach bench are asked for by name: they take minutes). */
export const DEFAULT_BENCHES: readonly string[] = ['ik', 'pipeline'];

export const BENCH_NAMES: readonly string[] = Object.keys(BENCHES);

/** Names not in BENCHES, for a clear error. */
export function unknownBenches(names: readonly string[]): string[] {
  return names.filter((n) => !Object.hasOwn(BENCHES, n));
}

/** Run `names` in order; the result maps each name to its output. */
export async function runBenches(names: readonly string[], options: BenchOptions): Promise<Record<string, BenchOutput>> {
  const bad = unknownBenches(names);
  if (bad.length > 0) throw new Error(`unknown benchmark ${bad.join(', ')} (known: ${BENCH_NAMES.join(', ')})`);
  const out: Record<string, BenchOutput> = {};
  for (const name of names) {
    options.log(`bench: ${name} (${options.env})`);
    out[name] = await BENCHES[name]!.run(options);
  }
  return out;
}
