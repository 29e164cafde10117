/**
 * The entry points fuzzed (tests/fuzz.test.ts runs a few hundred inputs each in `npm test`;
 * `npm run fuzz` runs 10,000 each and the Python side). Each input must end in a result or the
 * project's typed error with a reason: any other exception, a run over 1 s or a heap that grows
 * by more than 256 MB on one input fails it.
 */
import fc from 'fast-check';
import { CommanderError } from 'commander';
import { mkdtempSync, readFileSync, readdirSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { BvhTrackError, bvhToTrack } from '../../src/avatar/bvh-track.js';
import type { CliError } from '../../src/cli/commands.js';
import { createManikin, type Manikin } from '../../src/runtime/manikin.js';
import type { FivePointFrame, TrackerFrame } from '../../src/runtime/tracker-input.js';
import { TrackFormatError, parseTrack } from '../../src/tracks/track-format.js';
import { trackBody, trackFrames } from '../../src/tracks/track-frames.js';
import { absurdPose } from '../../bench/soak.js';
import { editFrame, editedJson, editedText, frameEdit, type FrameEdit } from './mutations.js';

const ROOT = new URL('../../', import.meta.url);
const read = (path: string) => readFileSync(new URL(path, ROOT), 'utf8');
/** Where the inputs fuzzers found are kept (each replayed by both languages where it applies). */
export const REGRESSIONS = new URL('tests/fixtures/fuzz/', ROOT);

export interface FuzzTarget<T> {
  name: string;
  /** Generated inputs. */
  arbitrary: fc.Arbitrary<T>;
  /** Run one input: 'result' or 'refused' (a typed error with a reason); rejects otherwise. */
  run(input: T): Promise<Outcome>;
  /** Load what the runs share (models), so that it is not timed as the first input. */
  prepare?(): Promise<void>;
  /** Kept inputs of this target (file name -> input). */
  regressions(): [string, T][];
  /** Write a found input as a regression fixture (its file name). */
  keep?(input: T): string;
}

export type Outcome = 'result' | 'refused';

/** Run `fn`: 'result', or 'refused' for a typed error (one of `allowed`, with a message). */
async function typed(fn: () => unknown, allowed: readonly (abstract new (...a: never[]) => Error)[]): Promise<Outcome> {
  try {
    await fn();
    return 'result';
  } catch (e) {
    if (allowed.some((c) => e instanceof c) && (e as Error).message.length > 0) return 'refused';
    throw e;
  }
}

function regressionFiles(ext: string): [string, string][] {
  let names: string[];
  try {
    names = readdirSync(REGRESSIONS).filter((n) => n.endsWith(ext)).sort();
  } catch {
    return [];
  }
  return names.map((n) => [n, readFileSync(new URL(n, REGRESSIONS), 'latin1')]);
}

let kept = 0;
function keepText(text: string, ext: string): string {
  const name = `found-${Date.now().toString(36)}-${kept++}${ext}`;
  writeFileSync(new URL(name, REGRESSIONS), text, 'latin1');
  return name;
}

// ---------------------------------------------------------------------------------------------
// Tracks: parseTrack (and validateTrack inside it). A track it accepts must also be usable: its
// frames and body are built without an error.

const TRACK_SEEDS = ['tests/fixtures/tracks/valid-full.json', 'tests/fixtures/tracks/valid-minimal.json', 'tests/fixtures/tracks/bandai_walk_normal_001_60f.python.track.json'].map((p) => JSON.parse(read(p)) as Record<string, unknown>);

export const trackTarget: FuzzTarget<string> = {
  name: 'track (parseTrack, validateTrack)',
  arbitrary: editedJson(TRACK_SEEDS),
  run(text) {
    return typed(() => {
      const track = parseTrack(text);
      trackFrames(track);
      trackBody(track);
    }, [TrackFormatError]);
  },
  regressions: () => regressionFiles('.track.json'),
  keep: (text) => keepText(text, '.track.json'),
};

// ---------------------------------------------------------------------------------------------
// BVH: bvhToTrack. Seeds: the fixtures of four rigs, cut to 40 frames.

function shortBvh(path: string, frames = 40): string {
  const lines = read(path).split('\n');
  const m = lines.findIndex((l) => /^\s*Frame Time:/.test(l));
  const f = lines.findIndex((l) => /^\s*Frames:/.test(l));
  lines[f] = `Frames: ${frames}`;
  return lines.slice(0, m + 1 + frames).join('\n') + '\n';
}

const BVH_SEEDS = ['bandai_walk_normal_001_60f.bvh', 'cmu_daz_10_04_60f.bvh', 'cmu_mb_08_01_60f.bvh', 'synthetic_orders.bvh'].map((n) => shortBvh(`training/tests/fixtures/mocap/${n}`));

export const bvhTarget: FuzzTarget<string> = {
  name: 'BVH (bvhToTrack)',
  arbitrary: editedText(BVH_SEEDS),
  async run(text) {
    // three's BVHLoader logs what it does not understand (console.error, console.warn) and
    // sometimes goes on: a track made while it complained is a malformed file accepted.
    const said: string[] = [];
    const { error, warn } = console;
    console.error = console.warn = (...a: unknown[]) => void said.push(a.map(String).join(' '));
    let outcome: Outcome;
    try {
      outcome = await typed(() => bvhToTrack(text, { name: 'fuzz.bvh' }), [BvhTrackError]);
    } finally {
      console.error = error;
      console.warn = warn;
    }
    if (outcome === 'result' && said.length) throw new Error(`a track was made while BVHLoader said: ${said[0]}`);
    return outcome;
  },
  regressions: () => regressionFiles('.bvh'),
  keep: (text) => keepText(text, '.bvh'),
};

// ---------------------------------------------------------------------------------------------
// Manikin.update: a real track's frames with fields broken. It never throws; a frame it refuses
// says why; a pose it gives is finite and near the head.

export interface UpdateInput {
  fivePoint: boolean;
  start: number;
  edits: FrameEdit[];
}

const STREAM_FRAMES = 24;
const SAMPLE = parseTrack(read('public/tracks/02_06.track.json'));
const SAMPLE_FRAMES = trackFrames(SAMPLE);
const manikins: Partial<Record<'three' | 'five', Promise<Manikin>>> = {};
function manikin(fivePoint: boolean): Promise<Manikin> {
  const k = fivePoint ? 'five' : 'three';
  return (manikins[k] ??= createManikin({ model: new URL(`public/models/${fivePoint ? 'manikin-5p' : 'manikin-s'}.onnx`, ROOT), solver: new URL('src/ik/wasm-ik.wasm', ROOT), body: trackBody(SAMPLE) }));
}

function poseProblem(m: Manikin): string | null {
  const p = m.pose;
  if (!p.accepted && !p.reason) return 'a refused frame without a reason';
  return p.valid ? absurdPose(p) : null;
}

export const updateTarget: FuzzTarget<UpdateInput> = {
  name: 'Manikin.update (three- and five-point frames)',
  async prepare() {
    await Promise.all([manikin(false), manikin(true)]);
  },
  arbitrary: fc.record({ fivePoint: fc.boolean(), start: fc.nat({ max: SAMPLE_FRAMES.length - STREAM_FRAMES }), edits: fc.array(frameEdit, { minLength: 1, maxLength: 6 }) }),
  async run({ fivePoint, start, edits }) {
    const m = await manikin(fivePoint);
    m.reset();
    let refused = 0;
    for (let i = 0; i < STREAM_FRAMES; i++) {
      let f: TrackerFrame | FivePointFrame = SAMPLE_FRAMES[start + i]!;
      if (fivePoint) f = { ...f, feet: f.feet ?? null } as FivePointFrame;
      for (const e of edits) if (e.frame % STREAM_FRAMES === i) f = editFrame(f, e.field, e.value);
      m.update(f);
      const bad = poseProblem(m);
      if (bad) throw new Error(`frame ${i}: ${bad}`);
      if (!m.pose.accepted) refused++;
    }
    return refused ? 'refused' : 'result';
  },
  regressions: () => {
    const file = new URL('update-cases.json', REGRESSIONS);
    try {
      return (JSON.parse(readFileSync(file, 'utf8')) as { name: string; input: UpdateInput }[]).map((c) => [c.name, reviveNumbers(c.input)]);
    } catch {
      return [];
    }
  },
};

/** JSON has no NaN or Infinity: the update cases write them as strings "NaN", "Infinity", "-Infinity". */
function reviveNumbers(input: UpdateInput): UpdateInput {
  const special: Record<string, number> = { NaN: Number.NaN, Infinity: Infinity, '-Infinity': -Infinity };
  return { ...input, edits: input.edits.map((e) => ({ ...e, value: typeof e.value === 'string' && e.value in special ? special[e.value] : e.value })) };
}

// ---------------------------------------------------------------------------------------------
// `manikin solve` (and the other commands), as shipped: the built program (dist/, what
// bin/manikin.js runs), in-process. Argument lists: a well-formed command (solve, eval, body with
// their flags, good, bad and missing files), then words dropped, swapped or put in.

const WORK = mkdtempSync(join(tmpdir(), 'manikin-fuzz-'));
const BAD_TRACK = join(WORK, 'bad.track.json');
writeFileSync(BAD_TRACK, '{"format": "manikin-track", "version": 1, "frames": 2}');
// Copies: a mutated command can name a track as its --out and overwrite it.
const TRACKS = ['valid-full.json', 'valid-minimal.json'].map((n) => {
  const copy = join(WORK, n);
  writeFileSync(copy, read(`tests/fixtures/tracks/${n}`));
  return copy;
});
TRACKS.push(BAD_TRACK, join(WORK, 'missing.json'), WORK);
const OUTS = ['out.json', 'out.bvh', 'out.glb', 'out.fbx', 'OUT.JSON', join('no-folder', 'out.json'), ''].map((n) => join(WORK, n));
const MODEL_COPY = join(WORK, 'copy.onnx');
writeFileSync(MODEL_COPY, readFileSync(new URL('public/models/manikin-s.onnx', ROOT)));
const MODELS = ['manikin-l', 'manikin-s', 'manikin-l5p', 'manikin-5p', 'direct', 'direct-5p', 'heuristic', 'nope', '', 'x.onnx', BAD_TRACK, MODEL_COPY];
const WORDS = ['solve', 'eval', 'body', 'help', '--out', '--model', '--mode', '--quiet', '--json', '--models', '--model-dir', '--height', '--upper-arm', '--thigh', '--help', '-h', '--version', '-V', '--', '-', '', 'three-point', 'five-point', 'nope', '1.7', '-1', 'NaN', '1e300', '0', '2.5', WORK, ...TRACKS, ...OUTS, ...MODELS];

const pick = <T>(xs: readonly T[]) => fc.constantFrom(...xs);
const solveArgs = fc
  .tuple(pick(TRACKS), pick(OUTS), fc.option(pick(MODELS), { freq: 2 }), fc.option(pick(['three-point', 'five-point', 'both']), { freq: 3 }), fc.boolean())
  .map(([track, out, model, mode, quiet]) => ['solve', track, '--out', out, ...(model !== null ? ['--model', model] : []), ...(mode !== null ? ['--mode', mode] : []), ...(quiet ? ['--quiet'] : [])]);
const evalArgs = fc
  .tuple(fc.array(pick(TRACKS), { minLength: 1, maxLength: 2 }), fc.option(fc.array(pick(MODELS), { minLength: 1, maxLength: 3 }).map((m) => m.join(','))), fc.option(pick([WORK, join(WORK, 'none')])), fc.boolean())
  .map(([tracks, models, dir, json]) => ['eval', ...tracks, ...(models !== null ? ['--models', models] : []), ...(dir !== null ? ['--model-dir', dir] : []), ...(json ? ['--json'] : [])]);
const bodyArgs = fc
  .array(fc.tuple(pick(['--height', '--upper-arm', '--forearm', '--thigh', '--shank', '--torso']), fc.oneof(fc.double().map(String), pick(['1.7', '0.3', '-1', '0', 'NaN', '1e300', 'x', '']))), { maxLength: 3 })
  .chain((opts) => fc.boolean().map((json) => ['body', ...opts.flat(), ...(json ? ['--json'] : [])]));
type ArgEdit = { kind: 'drop' | 'swap' | 'put'; at: number; to: number; word: string };
const argEdit: fc.Arbitrary<ArgEdit> = fc.record({ kind: pick(['drop', 'swap', 'put'] as const), at: fc.nat(), to: fc.nat(), word: fc.oneof({ arbitrary: pick(WORDS), weight: 5 }, fc.string({ maxLength: 8 })) });
function editArgs(args: string[], edits: readonly ArgEdit[]): string[] {
  const out = [...args];
  for (const e of edits) {
    const i = e.at % (out.length + 1);
    if (e.kind === 'put') out.splice(i, 0, e.word);
    else if (out.length && e.kind === 'drop') out.splice(i % out.length, 1);
    else if (out.length) {
      const j = e.to % out.length;
      [out[i % out.length], out[j]] = [out[j]!, out[i % out.length]!];
    }
  }
  return out;
}

type Program = { parseAsync(argv: readonly string[], options: { from: 'user' }): Promise<unknown> };
let built: Promise<{ manikinProgram: (io: object) => Program; CliError: typeof CliError }> | undefined;
const builtCli = () => (built ??= Promise.all([import(String(new URL('dist/cli/program.js', ROOT))), import(String(new URL('dist/cli/commands.js', ROOT)))]).then(([p, c]) => ({ manikinProgram: p.manikinProgram, CliError: c.CliError })));
const builtErrors = async () => {
  const lib = await import(String(new URL('dist/index.js', ROOT)));
  return [lib.TrackFormatError, lib.ModelLoadError, lib.BodyError, lib.SolverError, lib.EvalError] as (abstract new (...a: never[]) => Error)[];
};

export const cliTarget: FuzzTarget<string[]> = {
  name: 'manikin solve / eval / body arguments',
  arbitrary: fc.tuple(fc.oneof({ arbitrary: solveArgs, weight: 3 }, evalArgs, bodyArgs), fc.option(fc.array(argEdit, { minLength: 1, maxLength: 3 }), { freq: 2 })).map(([args, edits]) => (edits ? editArgs(args, edits) : args)),
  async prepare() {
    // The first solve loads onnxruntime's wasm (over a second): not an input's time.
    const { manikinProgram } = await builtCli();
    const quiet = { print: () => {}, progress: () => {}, commanderOutput: () => {} };
    for (const model of ['manikin-l', 'manikin-l5p']) await manikinProgram(quiet).parseAsync(['solve', TRACKS[0]!, '--out', OUTS[0]!, '--model', model], { from: 'user' });
  },
  async run(args) {
    const { manikinProgram, CliError: BuiltCliError } = await builtCli();
    const program = manikinProgram({ print: () => {}, progress: () => {}, commanderOutput: () => {} });
    return typed(() => program.parseAsync(args, { from: 'user' }), [CommanderError, BuiltCliError, ...(await builtErrors())]);
  },
  regressions: () => [],
};

export const TARGETS = [trackTarget, bvhTarget, updateTarget, cliTarget] as FuzzTarget<unknown>[];

/** Limits on one input. */
export const MAX_MS = 1000;
export const MAX_HEAP_GROWTH = 256 * 2 ** 20;

/** What a fuzz run saw: inputs that gave a result, inputs refused with a reason, the slowest. */
export interface FuzzTally {
  result: number;
  refused: number;
  slowestMs: number;
}

export const emptyTally = (): FuzzTally => ({ result: 0, refused: 0, slowestMs: 0 });

/** A property for `target`: every input within the limits (counted in `tally`). */
export function fuzzProperty<T>(target: FuzzTarget<T>, tally: FuzzTally): fc.IAsyncPropertyWithHooks<[T]> {
  return fc.asyncProperty(target.arbitrary, async (input) => {
    const heap = process.memoryUsage().heapUsed;
    const t0 = performance.now();
    tally[await target.run(input)]++;
    const ms = performance.now() - t0;
    tally.slowestMs = Math.max(tally.slowestMs, ms);
    if (ms > MAX_MS) throw new Error(`took ${ms.toFixed(0)} ms (over ${MAX_MS} ms)`);
    const grew = process.memoryUsage().heapUsed - heap;
    if (grew > MAX_HEAP_GROWTH) throw new Error(`the heap grew by ${(grew / 2 ** 20).toFixed(0)} MB on one input`);
  });
}
