/**
 * Records tracker poses frame by frame into a track (the format of docs/track-format.md).
 * `push` copies the poses into growing arrays (amortised: the arrays double, so recording
 * allocates only now and then, never per frame in steady state), `toTrack` returns a validated
 * track. A frame whose time does not move forward, or whose pose is not finite, is refused with a
 * reason and nothing is recorded for it.
 */
import { QUATERNION_TOLERANCE, validateTrack } from './track-format.js';
import type { HandDevice, HeadDevice, Track, TrackBody, TrackLabels, TrackLicence, TrackSource } from './track-format.js';

export interface RecordedPose {
  position: ArrayLike<number>;
  /** (x, y, z, w), unit. */
  rotation: ArrayLike<number>;
  /** false when the tracker was lost this frame (its pose is then a placeholder). */
  valid?: boolean;
}

export interface RecorderDevices {
  head: HeadDevice;
  left: HandDevice;
  right: HandDevice;
  /** WebXR input profile ids of the hands, if known. */
  leftProfile?: string;
  rightProfile?: string;
}

const NAMES = ['head', 'left', 'right'] as const;

class Growing {
  data: Float64Array;
  length = 0;
  constructor(capacity: number) {
    this.data = new Float64Array(capacity);
  }
  pushFrom(src: ArrayLike<number>, n: number) {
    this._reserve(n);
    for (let i = 0; i < n; i++) this.data[this.length + i] = src[i]!;
    this.length += n;
  }
  pushOne(x: number) {
    this._reserve(1);
    this.data[this.length++] = x;
  }
  private _reserve(n: number) {
    if (this.length + n > this.data.length) {
      const next = new Float64Array(Math.max(2 * this.data.length, this.length + n));
      next.set(this.data.subarray(0, this.length));
      this.data = next;
    }
  }
  toArray(): number[] {
    return Array.from(this.data.subarray(0, this.length));
  }
}

/** Frames `from` to the recorder's end, as copies (what a RecordingStore saves). */
export interface RecordingChunk {
  from: number;
  times: Float64Array;
  /** head, left, right: 3 numbers a frame. */
  positions: [Float64Array, Float64Array, Float64Array];
  /** head, left, right: 4 numbers a frame. */
  rotations: [Float64Array, Float64Array, Float64Array];
  /** head, left, right: 1 when tracked. */
  valid: [Uint8Array, Uint8Array, Uint8Array];
}

export class TrackRecorder {
  readonly devices: RecorderDevices;
  private readonly _times = new Growing(1024);
  private readonly _pos = NAMES.map(() => new Growing(3 * 1024));
  private readonly _rot = NAMES.map(() => new Growing(4 * 1024));
  private readonly _valid: boolean[][] = NAMES.map(() => []);

  constructor(devices: RecorderDevices) {
    this.devices = devices;
  }

  get frames(): number {
    return this._times.length;
  }

  /** Record one frame at `time` (seconds). Throws, recording nothing, on a bad frame. */
  push(time: number, head: RecordedPose, left: RecordedPose, right: RecordedPose): this {
    if (!Number.isFinite(time)) throw new RangeError(`TrackRecorder.push: time must be finite, got ${time}`);
    const last = this._times.length > 0 ? this._times.data[this._times.length - 1]! : -Infinity;
    if (!(time > last)) throw new RangeError(`TrackRecorder.push: time ${time} does not come after the last frame's ${last}`);
    this._check('head', head);
    this._check('left', left);
    this._check('right', right);
    this._times.pushOne(time);
    this._add(0, head);
    this._add(1, left);
    this._add(2, right);
    return this;
  }

  private _check(name: string, p: RecordedPose) {
    const x = p.position;
    if (x.length !== 3 || !(Number.isFinite(x[0]) && Number.isFinite(x[1]) && Number.isFinite(x[2]))) {
      throw new RangeError(`TrackRecorder.push: ${name}.position must be 3 finite numbers`);
    }
    const r = p.rotation;
    const n = r.length === 4 ? Math.hypot(r[0]!, r[1]!, r[2]!, r[3]!) : Number.NaN;
    if (!(Math.abs(n - 1) <= QUATERNION_TOLERANCE)) {
      throw new RangeError(`TrackRecorder.push: ${name}.rotation must be a unit quaternion (x, y, z, w), got length ${n}`);
    }
  }

  private _add(i: number, p: RecordedPose) {
    this._pos[i]!.pushFrom(p.position, 3);
    this._rot[i]!.pushFrom(p.rotation, 4);
    this._valid[i]!.push(p.valid !== false);
  }

  /** Frames `from` (inclusive) to the end, copied. */
  chunk(from: number): RecordingChunk {
    const n = this.frames;
    if (!Number.isInteger(from) || from < 0 || from > n) throw new RangeError(`TrackRecorder.chunk: from must be a frame index 0..${n}, got ${from}`);
    const three = <T>(f: (i: number) => T): [T, T, T] => [f(0), f(1), f(2)];
    return {
      from,
      times: this._times.data.slice(from, n),
      positions: three((i) => this._pos[i]!.data.slice(3 * from, 3 * n)),
      rotations: three((i) => this._rot[i]!.data.slice(4 * from, 4 * n)),
      valid: three((i) => Uint8Array.from(this._valid[i]!.slice(from, n), Number)),
    };
  }

  /** Append a chunk's frames (a saved recording read back); its `from` must be this recorder's frame count. */
  pushChunk(c: RecordingChunk): this {
    if (c.from !== this.frames) throw new RangeError(`TrackRecorder.pushChunk: the chunk starts at frame ${c.from}, the recording has ${this.frames}`);
    // (push copies the numbers: views of the chunk are enough.)
    const pose = (i: number, k: number): RecordedPose => ({ position: c.positions[i]!.subarray(3 * k, 3 * k + 3), rotation: c.rotations[i]!.subarray(4 * k, 4 * k + 4), valid: c.valid[i]![k] === 1 });
    for (let k = 0; k < c.times.length; k++) this.push(c.times[k]!, pose(0, k), pose(1, k), pose(2, k));
    return this;
  }

  /** The recording as a validated track. */
  toTrack(info: { body: TrackBody; source: TrackSource; licence: TrackLicence; floorHeight?: number; labels?: TrackLabels }): Track {
    if (this.frames === 0) throw new Error('TrackRecorder.toTrack: nothing has been recorded');
    const tracker = (i: number) => {
      const valid = this._valid[i]!;
      return {
        positions: this._pos[i]!.toArray(),
        rotations: this._rot[i]!.toArray(),
        ...(valid.every(Boolean) ? {} : { valid: [...valid] }),
      };
    };
    const d = this.devices;
    const track = {
      format: 'manikin-track',
      version: 1,
      frames: this.frames,
      times: this._times.toArray(),
      head: { device: d.head, ...tracker(0) },
      left: { device: d.left, ...(d.leftProfile ? { profile: d.leftProfile } : {}), ...tracker(1) },
      right: { device: d.right, ...(d.rightProfile ? { profile: d.rightProfile } : {}), ...tracker(2) },
      body: info.body,
      floorHeight: info.floorHeight ?? 0,
      source: info.source,
      licence: info.licence,
      ...(info.labels ? { labels: info.labels } : {}),
    };
    return validateTrack(track);
  }
}
