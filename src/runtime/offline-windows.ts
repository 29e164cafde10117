/**
 * Whole tracks through the offline model (`manikin-l`) in overlapping windows, blended: the
 * same plan as training/manikin_train/offline_windows.py (tests/vectors/offline-windows.json
 * holds both languages to it).
 *
 * A track is cut into windows of `window` frames, neighbours sharing `overlap` (the last window
 * ends on the track's last frame, so all are full length and run as one batch). Each frame's
 * outputs are the weighted mean of the windows that hold it, a window's weight ramping over
 * `overlap` frames at each end it shares: the blend changes smoothly, so no seam shows.
 * Rotations blend as sign-aligned quaternions, unit vectors (swivel (cos, sin), toe directions)
 * as means normalized, ankle targets and contacts as means.
 */
import type { NetworkOutput, SequenceOutputs } from './network-model.js';

export interface WindowPlan {
  /** Each window's first frame. */
  readonly starts: readonly number[];
  /** Frames per window (the track's length if shorter than the window). */
  readonly length: number;
  /** Blend weight of window k's frame i at `k * length + i`. */
  readonly weights: Float64Array;
}

/** The windows of a track of `frames` frames. */
export function windowPlan(frames: number, window: number, overlap: number): WindowPlan {
  if (!(Number.isInteger(window) && window >= 1 && Number.isInteger(overlap) && overlap >= 0 && overlap < window)) {
    throw new RangeError(`offline windows: need window >= 1 and 0 <= overlap < window, got ${window}, ${overlap}`);
  }
  if (!(frames >= 1)) throw new RangeError('offline windows: no frames');
  const starts: number[] = [];
  if (frames <= window) starts.push(0);
  else {
    for (let s = 0; s < frames - window; s += window - overlap) starts.push(s);
    starts.push(frames - window);
  }
  const length = Math.min(frames, window);
  const weights = new Float64Array(starts.length * length).fill(1);
  for (let k = 0; k < starts.length; k++) {
    for (let i = 0; i < overlap; i++) {
      const ramp = (i + 1) / (overlap + 1);
      if (k > 0) weights[k * length + i] = ramp;
      if (k < starts.length - 1) weights[k * length + length - 1 - i] = ramp;
    }
  }
  return { starts, length, weights };
}

type SequenceArrays<A> = { [K in Exclude<keyof SequenceOutputs, 'frames'>]: A };

/** Each of a sequence's output arrays for `frames` frames, made by `make(length)`. */
function sequenceArrays<A>(frames: number, localRotations: boolean, make: (n: number) => A): SequenceArrays<A> {
  return {
    rootRotations: make(4 * frames),
    torsoRotations: make(28 * frames),
    swivelCosSin: make(8 * frames),
    ankleTargets: make(6 * frames),
    toeDirections: make(6 * frames),
    contacts: make(2 * frames),
    wristRotations: make(8 * frames),
    localRotations: make(localRotations ? 88 * frames : 0),
  };
}

/** Zeroed outputs of `frames` frames (`localRotations` sized only for the direct kinds). */
export function emptySequence(frames: number, localRotations: boolean): SequenceOutputs {
  return { frames, ...sequenceArrays(frames, localRotations, (n) => new Float32Array(n)) };
}

/**
 * Accumulates windows' outputs in float64 (sums of weighted values) and writes the blend. One
 * per offline run.
 */
export class WindowBlend {
  private readonly _sums: SequenceArrays<Float64Array>;
  private readonly _total: Float64Array;

  constructor(
    readonly frames: number,
    private readonly _local: boolean,
  ) {
    this._sums = sequenceArrays(frames, _local, (n) => new Float64Array(n));
    this._total = new Float64Array(frames);
  }

  /** One window's step for frame `t`, with weight `w`. */
  add(t: number, w: number, o: NetworkOutput): void {
    const s = this._sums;
    this._total[t]! += w;
    addQuats(s.rootRotations, t, 1, o.rootRotation, w);
    if (this._local) {
      addQuats(s.localRotations, t, 22, o.localRotations, w);
      return;
    }
    addQuats(s.torsoRotations, t, 7, o.torsoRotations, w);
    addQuats(s.wristRotations, t, 2, o.wristRotations, w);
    addValues(s.swivelCosSin, t, o.swivelCosSin, w);
    addValues(s.ankleTargets, t, o.ankleTargets, w);
    addValues(s.toeDirections, t, o.toeDirections, w);
    addValues(s.contacts, t, o.contacts, w);
  }

  /** The blended outputs. */
  finish(): SequenceOutputs {
    const out = emptySequence(this.frames, this._local);
    const s = this._sums;
    const tot = this._total;
    for (let t = 0; t < this.frames; t++) {
      if (!(tot[t]! > 0)) throw new Error(`offline windows: frame ${t} is in no window`);
    }
    normalizeInto(out.rootRotations, s.rootRotations, 4);
    if (this._local) {
      normalizeInto(out.localRotations, s.localRotations, 4);
      return out;
    }
    normalizeInto(out.torsoRotations, s.torsoRotations, 4);
    normalizeInto(out.wristRotations, s.wristRotations, 4);
    normalizeInto(out.swivelCosSin, s.swivelCosSin, 2);
    normalizeInto(out.toeDirections, s.toeDirections, 3);
    meanInto(out.ankleTargets, s.ankleTargets, tot, 6);
    meanInto(out.contacts, s.contacts, tot, 2);
    return out;
  }
}

/** `count` quaternions of frame t: w * q, each in the hemisphere of what is already summed. */
function addQuats(sum: Float64Array, t: number, count: number, q: Float32Array, w: number): void {
  const base = 4 * count * t;
  for (let j = 0; j < count; j++) {
    const a = base + 4 * j;
    const dot = sum[a]! * q[4 * j]! + sum[a + 1]! * q[4 * j + 1]! + sum[a + 2]! * q[4 * j + 2]! + sum[a + 3]! * q[4 * j + 3]!;
    const sw = dot < 0 ? -w : w;
    for (let c = 0; c < 4; c++) sum[a + c]! += sw * q[4 * j + c]!;
  }
}

function addValues(sum: Float64Array, t: number, v: Float32Array, w: number): void {
  const n = v.length;
  for (let i = 0; i < n; i++) sum[n * t + i]! += w * v[i]!;
}

/** Each group of `size` numbers normalized to unit length (a weighted mean's direction). */
function normalizeInto(out: Float32Array, sum: Float64Array, size: number): void {
  for (let a = 0; a < sum.length; a += size) {
    let n = 0;
    for (let c = 0; c < size; c++) n += sum[a + c]! * sum[a + c]!;
    n = Math.sqrt(n);
    for (let c = 0; c < size; c++) out[a + c] = sum[a + c]! / n;
  }
}

function meanInto(out: Float32Array, sum: Float64Array, total: Float64Array, perFrame: number): void {
  for (let i = 0; i < sum.length; i++) out[i] = sum[i]! / total[Math.floor(i / perFrame)]!;
}
