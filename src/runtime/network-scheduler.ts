/**
 * The second stage: the network at its own rate. Each accepted frame's effective tracker poses
 * are resampled to the network's ticks (its training data's rate, 30 Hz) due by the frame's time
 * (positions linearly, rotations by slerp between the frame before and this one), and each tick
 * is run or collected:
 *
 * - live (`frame` with `run`): at most two pending steps, a third replacing the newest, so
 *   inference that cannot keep up skips ticks instead of falling behind; a display frame never
 *   waits. A stream's first step is preceded by the model's priming steps on that tick.
 * - offline (`collect`, then `runCollected`): every tick kept, the network run over each stream
 *   segment in one call (`NetworkModel.runSequence`), and the outputs handed back in time order
 *   as frames are solved (`replayTo`).
 *
 * Both paths end in the same output step (`older` <- `newer` <- the new output), and `weight(t)`
 * blends them for a display frame. Tested with a stand-in for the model
 * (tests/network-scheduler.test.ts).
 */
import { NetworkOutput, TORSO_COUNT, type NetworkModel, type SequenceOutputs } from './network-model.js';
import { slerp64, WEIGHT } from './quat64.js';
import { MAX_POINT_NUMBERS } from './tracker-conditioning.js';

/** Seconds by which a network tick may fall after a frame and still run on it (frame times in files are rounded). */
export const TICK_SLACK = 1e-4;

/** A conditioned frame (TrackerConditioner). */
export interface ConditionedFrame {
  readonly lastTime: number;
  readonly fresh: boolean;
  readonly positions: Float64Array;
  readonly rotations: Float64Array;
}

/** What the scheduler needs of a model: its rate, kind and steps (NetworkModel, or a stand-in in tests). */
export type SchedulerModel = Pick<NetworkModel, 'info' | 'reset' | 'step' | 'prime' | 'runSequence'>;

export class NetworkScheduler {
  /** The output before the newest, and the newest (valid once `count` is 2 and 1). */
  readonly older = new NetworkOutput();
  readonly newer = new NetworkOutput();
  /** Outputs received in this stream. */
  count = 0;
  /** The network's input scale (the model's reference height over the body's head height). */
  scale = 1;
  /** A failed step's error, until `settle` throws it. */
  error: Error | null = null;

  private readonly _period: number;
  private readonly _np: number;
  private _nextTick = Number.NaN;
  private _lastTime = Number.NaN;
  private readonly _prevPos = new Float64Array(MAX_POINT_NUMBERS);
  private readonly _prevRot = new Float64Array(12);
  private readonly _tickPos = new Float32Array(MAX_POINT_NUMBERS);
  /** The tick's interpolation weight, at [WEIGHT] (slerp64 reads it there). */
  private readonly _tickWeight = new Float64Array(WEIGHT + 1);
  private readonly _tickRot = new Float32Array(12);
  private readonly _s64 = new Float64Array(4);
  private readonly _lastTickPos = new Float32Array(MAX_POINT_NUMBERS);
  private readonly _lastTickRot = new Float32Array(12);
  private _haveLastTick = false;
  // The live queue: at most two steps, each with its tick and the tick before.
  private readonly _queuePos = [new Float32Array(MAX_POINT_NUMBERS), new Float32Array(MAX_POINT_NUMBERS)];
  private readonly _queueRot = [new Float32Array(12), new Float32Array(12)];
  private readonly _queuePrevPos = [new Float32Array(MAX_POINT_NUMBERS), new Float32Array(MAX_POINT_NUMBERS)];
  private readonly _queuePrevRot = [new Float32Array(12), new Float32Array(12)];
  private readonly _queueTime = new Float64Array(2);
  private _queued = 0;
  private _busy: Promise<void> | null = null;
  private _epoch = 0;
  private _primeNext = true;
  private readonly _stepOut = new NetworkOutput();
  private readonly _first = { pos: new Float32Array(MAX_POINT_NUMBERS), rot: new Float32Array(12), prevPos: new Float32Array(MAX_POINT_NUMBERS), prevRot: new Float32Array(12) };
  // Offline.
  private _collect: TickCollector | null = null;
  private _replay: NetworkOutput[] = [];
  private _replayEpochs: number[] = [];
  private _next = 0;

  constructor(
    readonly network: SchedulerModel,
    private readonly _timing: 'smooth' | 'latest' = 'smooth',
  ) {
    this._period = 1 / network.info.fps;
    this._np = 3 * network.info.points;
  }

  /** A new stream: the network's state, the schedule and the outputs start over. */
  reset(): void {
    this._epoch++;
    this.network.reset();
    this._primeNext = true;
    this._nextTick = Number.NaN;
    this._lastTime = Number.NaN;
    this._haveLastTick = false;
    this._queued = 0;
    this.count = 0;
  }

  /**
   * An accepted frame (the conditioner's: its time `lastTime`, `fresh`, effective `positions` and
   * `rotations`): the ticks due by then resampled from the frame before, then run (live) or
   * collected (offline). With `run` false the ticks are skipped, not run later. (The frame as an
   * object: a double argument is boxed where V8 does not inline the call.)
   */
  frame(frame: ConditionedFrame, run: boolean): void {
    const t = frame.lastTime;
    let fresh = frame.fresh;
    const positions = frame.positions;
    const rotations = frame.rotations;
    if (!run) {
      // The ticks due by now are skipped; a new stream's first tick is this frame's time.
      if (fresh || this._nextTick !== this._nextTick) this._nextTick = t;
      else while (this._nextTick <= t + TICK_SLACK) this._nextTick += this._period;
    } else {
      if (fresh || this._nextTick !== this._nextTick) this._nextTick = t;
      const t0 = this._lastTime;
      while (this._nextTick <= t + TICK_SLACK) {
        const w = fresh || t0 !== t0 || t <= t0 ? 1 : Math.min(1, (this._nextTick - t0) / (t - t0));
        for (let i = 0; i < this._np; i++) this._tickPos[i] = this._prevPos[i]! + (positions[i]! - this._prevPos[i]!) * w;
        this._tickWeight[WEIGHT] = w;
        for (let k = 0; k < 3; k++) {
          slerp64(this._s64, this._prevRot, 4 * k, rotations, 4 * k, this._tickWeight);
          for (let c = 0; c < 4; c++) this._tickRot[4 * k + c] = this._s64[c]!;
        }
        if (!this._haveLastTick) {
          this._lastTickPos.set(this._tickPos);
          this._lastTickRot.set(this._tickRot);
          this._haveLastTick = true;
        }
        this._enqueue(this._nextTick);
        this._lastTickPos.set(this._tickPos);
        this._lastTickRot.set(this._tickRot);
        this._nextTick += this._period;
        fresh = false;
      }
      if (!this._collect) this._pump();
    }
    this._lastTime = t;
    for (let i = 0; i < this._np; i++) this._prevPos[i] = positions[i]!;
    for (let i = 0; i < 12; i++) this._prevRot[i] = rotations[i]!;
  }

  /**
   * How much of `newer` (against `older`) a display frame at `t` shows, into `blend[0]`: 1 with
   * 'latest'. (Into an array: a double returned or passed where V8 does not inline is boxed.)
   */
  readonly blend = new Float64Array(1);
  blendAt(t: number): void {
    if (this.count < 2 || this._timing === 'latest') {
      this.blend[0] = 1;
      return;
    }
    const x = (t - this.newer.time) / this._period;
    this.blend[0] = x <= 0 ? 0 : x >= 1 ? 1 : x;
  }

  /** Wait until every queued step has run; throws a step's error. */
  async settle(): Promise<void> {
    while (this._busy) await this._busy;
    if (this.error) {
      const e = this.error;
      this.error = null;
      throw e;
    }
  }

  /** The output step, live and offline: the newest becomes the older, `out` the newest. */
  private _accept(out: NetworkOutput): void {
    this.older.copyFrom(this.newer);
    this.newer.copyFrom(out);
    this.count++;
  }

  private _enqueue(time: number): void {
    if (this._collect) {
      this._collect.push(time, this._tickPos, this._tickRot, this._epoch);
      return;
    }
    const i = this._queued < 2 ? this._queued++ : 1;
    this._queuePos[i]!.set(this._tickPos);
    this._queueRot[i]!.set(this._tickRot);
    this._queuePrevPos[i]!.set(this._lastTickPos);
    this._queuePrevRot[i]!.set(this._lastTickRot);
    this._queueTime[i] = time;
  }

  private _pump(): void {
    if (this._busy || this._queued === 0) return;
    const epoch = this._epoch;
    const time = this._queueTime[0]!;
    const net = this.network;
    let run: Promise<NetworkOutput>;
    if (this._primeNext && net.info.primeSteps > 0) {
      // (The queue shifts below, before the priming ends: the first step's inputs are copied.)
      const f = this._first;
      f.pos.set(this._queuePos[0]!);
      f.rot.set(this._queueRot[0]!);
      f.prevPos.set(this._queuePrevPos[0]!);
      f.prevRot.set(this._queuePrevRot[0]!);
      const scale = this.scale;
      run = net.prime(f.pos, f.rot, scale).then(() => net.step(f.pos, f.rot, f.prevPos, f.prevRot, scale, this._stepOut));
    } else {
      run = net.step(this._queuePos[0]!, this._queueRot[0]!, this._queuePrevPos[0]!, this._queuePrevRot[0]!, this.scale, this._stepOut);
    }
    this._primeNext = false;
    if (this._queued === 2) {
      this._queuePos[0]!.set(this._queuePos[1]!);
      this._queueRot[0]!.set(this._queueRot[1]!);
      this._queuePrevPos[0]!.set(this._queuePrevPos[1]!);
      this._queuePrevRot[0]!.set(this._queuePrevRot[1]!);
      this._queueTime[0] = this._queueTime[1]!;
    }
    this._queued--;
    this._busy = run.then(
      (out) => {
        this._busy = null;
        if (epoch === this._epoch) {
          out.time = time;
          this._accept(out);
        }
        this._pump();
      },
      (e: unknown) => {
        this._busy = null;
        this.error = e instanceof Error ? e : new Error(String(e));
      },
    );
  }

  // -------------------------------------------------------------------------------------------
  // Offline.

  /** From now on ticks are collected, not run (an offline solve's first pass). */
  collect(): void {
    this._collect = new TickCollector(this._np);
    this._replay = [];
    this._replayEpochs = [];
  }

  /** Run the network over each collected stream segment, from a zero state; then `replayTo` hands the outputs back. */
  async runCollected(): Promise<void> {
    const ticks = this._collect;
    if (!ticks) throw new Error('NetworkScheduler.runCollected: nothing collected (call collect first)');
    this._collect = null;
    const np = this._np;
    const solver = this.network.info.solver;
    for (const seg of ticks.segments()) {
      const r = await this.network.runSequence(seg.count, ticks.positions.subarray(np * seg.start, np * (seg.start + seg.count)), ticks.rotations.subarray(12 * seg.start, 12 * (seg.start + seg.count)), this.scale);
      for (let k = 0; k < seg.count; k++) {
        this._replay.push(sequenceStep(r, k, ticks.times[seg.start + k]!, solver));
        this._replayEpochs.push(ticks.epochs[seg.start]!);
      }
    }
    this._next = 0;
    this.reset();
  }

  /**
   * The offline outputs due by `t` through the output step; `fresh` (the frame started a stream)
   * moves to the next stream's outputs first.
   */
  replayTo(t: number, fresh: boolean): void {
    const out = this._replay;
    if (fresh) {
      this.count = 0;
      if (this._next > 0) {
        const done = this._replayEpochs[this._next - 1];
        while (this._next < out.length && this._replayEpochs[this._next] === done) this._next++;
      }
    }
    while (this._next < out.length && out[this._next]!.time <= t + TICK_SLACK && (this.count === 0 || this._replayEpochs[this._next] === this._replayEpochs[this._next - 1])) {
      this._accept(out[this._next]!);
      this._next++;
    }
  }

  /** Drop the offline outputs (and leave collect mode, if a solve stopped before running them). */
  endReplay(): void {
    this._collect = null;
    this._replay = [];
    this._replayEpochs = [];
    this._next = 0;
  }

  /** Forget a pending step's result (the pipeline is being disposed). */
  abandon(): void {
    this._epoch++;
  }
}

/** Network ticks gathered by an offline solve, split into segments at stream resets. */
class TickCollector {
  positions: Float32Array;
  rotations = new Float32Array(12 * 1024);
  times = new Float64Array(1024);
  epochs = new Int32Array(1024);
  count = 0;
  /** `np`: position numbers per tick (9, or 15 for five points). */
  constructor(readonly np: number) {
    this.positions = new Float32Array(np * 1024);
  }
  push(time: number, pos: Float32Array, rot: Float32Array, epoch: number): void {
    if (this.count === this.times.length) {
      const grow = <T extends Float32Array | Float64Array | Int32Array>(a: T): T => {
        const b = new (a.constructor as new (n: number) => T)(a.length * 2);
        b.set(a);
        return b;
      };
      this.positions = grow(this.positions);
      this.rotations = grow(this.rotations);
      this.times = grow(this.times);
      this.epochs = grow(this.epochs);
    }
    this.positions.set(pos.subarray(0, this.np), this.np * this.count);
    this.rotations.set(rot, 12 * this.count);
    this.times[this.count] = time;
    this.epochs[this.count] = epoch;
    this.count++;
  }
  *segments(): Generator<{ start: number; count: number }> {
    let start = 0;
    for (let i = 1; i <= this.count; i++) {
      if (i === this.count || this.epochs[i] !== this.epochs[start]) {
        if (i > start) yield { start, count: i - start };
        start = i;
      }
    }
  }
}

/** Frame k of a sequence's outputs as one network step's (a new NetworkOutput). */
export function sequenceStep(r: SequenceOutputs, k: number, time: number, solver: boolean): NetworkOutput {
  const o = new NetworkOutput();
  o.time = time;
  o.rootRotation.set(r.rootRotations.subarray(4 * k, 4 * k + 4));
  if (!solver) {
    o.localRotations.set(r.localRotations.subarray(88 * k, 88 * k + 88));
    return o;
  }
  o.torsoRotations.set(r.torsoRotations.subarray(4 * TORSO_COUNT * k, 4 * TORSO_COUNT * (k + 1)));
  o.swivelCosSin.set(r.swivelCosSin.subarray(8 * k, 8 * k + 8));
  o.ankleTargets.set(r.ankleTargets.subarray(6 * k, 6 * k + 6));
  o.toeDirections.set(r.toeDirections.subarray(6 * k, 6 * k + 6));
  o.contacts.set(r.contacts.subarray(2 * k, 2 * k + 2));
  o.wristRotations.set(r.wristRotations.subarray(8 * k, 8 * k + 8));
  return o;
}
