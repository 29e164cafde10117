/**
 * Plays a track: a clock with play, pause, seek and speed, and `sample(time)`, which gives the
 * tracker poses at any time by interpolating between the recorded frames (positions linearly,
 * rotations by slerp) into a caller-owned `TrackSample`, so playback allocates nothing per frame.
 */
import { quat } from 'gl-matrix';
import type { Track, TrackerTrack } from './track-format.js';

const TRACKERS = ['head', 'left', 'right'] as const;
export type TrackerName = (typeof TRACKERS)[number];

/** The tracker poses at one time. `valid[i]` is false when tracking was lost at either frame. */
export class TrackSample {
  time = 0;
  /** Index of the recorded frame at or before `time`, and the fraction toward the next one. */
  frame = 0;
  fraction = 0;
  readonly positions = { head: new Float64Array(3), left: new Float64Array(3), right: new Float64Array(3) };
  readonly rotations = { head: new Float64Array(4), left: new Float64Array(4), right: new Float64Array(4) };
  readonly valid = { head: true, left: true, right: true };
}

// Scratch quaternions in double precision (gl-matrix works on any array type).
const qa = new Float64Array(4) as unknown as quat;
const qb = new Float64Array(4) as unknown as quat;
const qr = new Float64Array(4) as unknown as quat;

export class TrackPlayer {
  readonly track: Track;
  /** Playback rate (1 = real time; negative plays backwards). */
  speed = 1;
  /** Whether playback wraps at the ends. */
  loop = false;
  private _time: number;
  private _playing = false;

  constructor(track: Track) {
    if (track.frames < 1 || track.times.length !== track.frames) throw new Error('TrackPlayer: the track has no frames (validate it with validateTrack first)');
    this.track = track;
    this._time = track.times[0]!;
  }

  get start(): number {
    return this.track.times[0]!;
  }
  get end(): number {
    return this.track.times[this.track.frames - 1]!;
  }
  get duration(): number {
    return this.end - this.start;
  }
  get time(): number {
    return this._time;
  }
  get playing(): boolean {
    return this._playing;
  }

  play(): this {
    this._playing = true;
    return this;
  }
  pause(): this {
    this._playing = false;
    return this;
  }

  /** Jump to `time` (seconds on the track's clock), clamped to the track (wrapped when looping). */
  seek(time: number): this {
    if (!Number.isFinite(time)) throw new RangeError(`TrackPlayer.seek: time must be finite, got ${time}`);
    this._time = this._fit(time);
    return this;
  }

  /** Move the clock by `dt` wall-clock seconds times `speed` when playing; stops at the ends unless looping. */
  advance(dt: number): this {
    if (!Number.isFinite(dt)) throw new RangeError(`TrackPlayer.advance: dt must be finite, got ${dt}`);
    if (!this._playing) return this;
    const t = this._time + dt * this.speed;
    this._time = this._fit(t);
    if (!this.loop && (t >= this.end || t <= this.start) && t !== this._time) this._playing = false;
    return this;
  }

  private _fit(t: number): number {
    const { start, end } = this;
    if (this.loop && end > start) {
      const span = end - start;
      return start + ((((t - start) % span) + span) % span);
    }
    return Math.min(end, Math.max(start, t));
  }

  /** The tracker poses at `time` (default: the clock) into `out`. */
  sample(out: TrackSample, time = this._time): TrackSample {
    if (!Number.isFinite(time)) throw new RangeError(`TrackPlayer.sample: time must be finite, got ${time}`);
    const times = this.track.times;
    const t = Math.min(this.end, Math.max(this.start, time));
    // Binary search for the last frame at or before t.
    let lo = 0;
    let hi = this.track.frames - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (times[mid]! <= t) lo = mid;
      else hi = mid - 1;
    }
    const next = Math.min(lo + 1, this.track.frames - 1);
    const f = next === lo ? 0 : (t - times[lo]!) / (times[next]! - times[lo]!);
    out.time = t;
    out.frame = lo;
    out.fraction = f;
    for (const name of TRACKERS) out.valid[name] = sampleTracker(this.track[name], lo, next, f, out.positions[name], out.rotations[name]);
    return out;
  }


}

/** One tracker between frames a and b (fraction f) into pos and rot; returns whether it was tracked. */
function sampleTracker(tr: TrackerTrack, a: number, b: number, f: number, pos: Float64Array, rot: Float64Array): boolean {
  const p = tr.positions;
  for (let k = 0; k < 3; k++) pos[k] = p[3 * a + k]! + f * (p[3 * b + k]! - p[3 * a + k]!);
  const r = tr.rotations;
  quat.set(qa, r[4 * a]!, r[4 * a + 1]!, r[4 * a + 2]!, r[4 * a + 3]!);
  quat.set(qb, r[4 * b]!, r[4 * b + 1]!, r[4 * b + 2]!, r[4 * b + 3]!);
  quat.slerp(qr, qa, qb, f);
  quat.normalize(qr, qr);
  rot.set(qr as unknown as Float64Array);
  return tr.valid ? tr.valid[a]! && (f === 0 || tr.valid[b]!) : true;
}
