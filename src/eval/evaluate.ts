/**
 * `manikin eval`: the metrics of docs/model.md (Evaluation) of the shipped runtime against tracks with ground truth,
 * the same JSON shape as `python -m manikin_train eval` and the same protocol: each track at the
 * model's rate (every k-th frame where its rate is a whole multiple, else resampled), streamed
 * online from a fresh state, the network's newest output on each frame ('latest' timing), the
 * track's own body.
 */
import { createManikin, type ManikinOptions, type SolvedMotion } from '../runtime/manikin.js';
import { JOINT_COUNT } from '../body/skeleton.js';
import { TrackPlayer, TrackSample } from '../tracks/track-player.js';
import { trackBody, trackFrames } from '../tracks/track-frames.js';
import type { Track } from '../tracks/track-format.js';
import type { TrackerFrame } from '../runtime/manikin.js';
import { romViolations, sequenceMetrics, summarize, type Metrics, type SequenceMetrics } from './metrics.js';
import { heuristicMotion, MissingTrackerError } from '../baselines/heuristic.js';
import { LimbSolver } from '../ik/limb-solver.js';

/** The tracks cannot be scored as asked (no ground truth, no feet for a five-point model, a lost tracker for the heuristic). */
export class EvalError extends Error {
  override name = 'EvalError';
}

export interface EvalResult {
  models: Record<string, Metrics>;
  sequences: number;
  frames: number;
}

interface Resampled {
  frames: TrackerFrame[];
  gt: Float64Array;
  contacts: Uint8Array;
}

/** The track at `fps`: decimated where its rate is a whole multiple, else interpolated. */
export function resampleTrack(track: Track, fps: number): Resampled {
  const gt = track.groundTruth;
  if (!gt) throw new EvalError(`eval: track "${track.source.name}" has no groundTruth (needed to score it)`);
  const all = trackFrames(track);
  const src = track.fps ?? (track.frames > 1 ? (track.frames - 1) / (track.times[track.frames - 1]! - track.times[0]!) : fps);
  const k = src / fps;
  const J3 = 3 * JOINT_COUNT;
  const contact = (i: number, s: 'left' | 'right') => (gt.contacts ? (gt.contacts[s][i] ? 1 : 0) : 0);
  if (Math.abs(k - Math.round(k)) < 1e-3 && Math.round(k) >= 1) {
    const step = Math.round(k);
    const idx: number[] = [];
    for (let i = 0; i < track.frames; i += step) idx.push(i);
    const out: Resampled = { frames: idx.map((i) => all[i]!), gt: new Float64Array(J3 * idx.length), contacts: new Uint8Array(2 * idx.length) };
    idx.forEach((i, n) => {
      out.gt.set(gt.positions.slice(J3 * i, J3 * (i + 1)), J3 * n);
      out.contacts[2 * n] = contact(i, 'left');
      out.contacts[2 * n + 1] = contact(i, 'right');
    });
    return out;
  }
  const player = new TrackPlayer(track);
  const s = new TrackSample();
  const t0 = track.times[0]!;
  const t1 = track.times[track.frames - 1]!;
  const n = Math.floor((t1 - t0) * fps + 1e-9) + 1;
  const out: Resampled = { frames: [], gt: new Float64Array(J3 * n), contacts: new Uint8Array(2 * n) };
  for (let f = 0; f < n; f++) {
    const t = t0 + f / fps;
    player.sample(s, t);
    const i = s.frame;
    const w = s.fraction;
    const j = Math.min(i + 1, track.frames - 1);
    const pose = (k2: 'head' | 'left' | 'right') => (s.valid[k2] ? { position: Array.from(s.positions[k2]), orientation: Array.from(s.rotations[k2]), device: track[k2].device as never } : null);
    const frame = { time: t, head: pose('head'), left: pose('left'), right: pose('right') } as TrackerFrame;
    const feet = track.feet;
    if (feet) {
      // The ankles interpolated like the ground truth (five-point models read them).
      const foot = (side: 'left' | 'right') => {
        const f = feet[side];
        if (f.valid && (f.valid[i] === false || f.valid[j] === false)) return null;
        return { position: [0, 1, 2].map((c) => f.positions[3 * i + c]! * (1 - w) + f.positions[3 * j + c]! * w) };
      };
      frame.feet = { left: foot('left'), right: foot('right') };
    }
    out.frames.push(frame);
    for (let c = 0; c < J3; c++) out.gt[J3 * f + c] = gt.positions[J3 * i + c]! * (1 - w) + gt.positions[J3 * j + c]! * w;
    out.contacts[2 * f] = contact(i, 'left') & contact(j, 'left');
    out.contacts[2 * f + 1] = contact(i, 'right') & contact(j, 'right');
  }
  return out;
}

/** A solved track's metrics against its resampled ground truth (the solver holds the track's body). */
function scoreMotion(motion: SolvedMotion, r: Resampled, fps: number, solver: LimbSolver, track: Track): SequenceMetrics {
  const rom = romViolations(solver, motion.localRotations, motion.frames);
  return sequenceMetrics(motion.worldPositions, r.gt, motion.frames, fps, r.contacts, rom, track.floorHeight ?? 0);
}

/** The learning-free baselines, by name: `heuristic` (three trackers) and `heuristic-5p` (five points). */
export const HEURISTICS: readonly string[] = Object.freeze(['heuristic', 'heuristic-5p']);

/**
 * Metrics of each model over the tracks (models: name -> ManikinOptions.model source; the names
 * `heuristic` and `heuristic-5p` with any value are the heuristic baselines).
 */
export async function evaluateTracks(tracks: readonly Track[], models: Record<string, NonNullable<ManikinOptions['model']> | null>, options: Pick<ManikinOptions, 'solver' | 'network'> = {}): Promise<EvalResult> {
  const result: EvalResult = { models: {}, sequences: tracks.length, frames: 0 };
  for (const [name, model] of Object.entries(models)) {
    if (HEURISTICS.includes(name) || model === null) {
      const five = name === 'heuristic-5p';
      const solver = await LimbSolver.load(options.solver);
      const seqs: SequenceMetrics[] = [];
      let frames = 0;
      for (const track of tracks) {
        const r = resampleTrack(track, 30);
        if (five && !track.feet) throw new EvalError(`eval: ${name} needs the feet's positions, and the track has no feet entries ("${track.source.name}")`);
        let motion;
        try {
          motion = heuristicMotion(solver, trackBody(track), r.frames, 'throw', five ? 'five-point' : 'three-point');
        } catch (e) {
          if (!(e instanceof MissingTrackerError)) throw e;
          throw new EvalError(`eval: ${e.message} ("${track.source.name}")`);
        }
        solver.setBody(trackBody(track));
        seqs.push(scoreMotion(motion, r, 30, solver, track));
        frames += motion.frames;
      }
      solver.dispose();
      result.models[name] = summarize(seqs);
      result.frames = frames;
      continue;
    }
    const m = await createManikin({ model, ...options, outputTiming: 'latest' });
    const seqs: SequenceMetrics[] = [];
    let frames = 0;
    for (const track of tracks) {
      if (m.mode === 'five-point' && !track.feet) {
        await m.dispose();
        throw new EvalError(`eval: ${name} needs the feet's positions, and track "${track.source.name}" has no feet entries`);
      }
      m.setBody(trackBody(track));
      const r = resampleTrack(track, m.network.info.fps);
      const solved = await m.solveFrames(r.frames);
      seqs.push(scoreMotion(solved, r, m.network.info.fps, m.solver, track));
      frames += solved.frames;
    }
    result.models[name] = summarize(seqs);
    result.frames = frames;
    await m.dispose();
  }
  return result;
}
