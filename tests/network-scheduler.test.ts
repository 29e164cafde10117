// The second stage with a stand-in for the model: ticks at the network's rate, priming, the
// live queue, stream resets, and the offline path giving the live path's outputs.
import { describe, expect, it } from 'vitest';
import { NetworkOutput, type SequenceOutputs } from '../src/runtime/network-model.js';
import { NetworkScheduler, type SchedulerModel } from '../src/runtime/network-scheduler.js';

/**
 * A model whose output encodes its input: contacts = (head x of the tick, steps since reset),
 * so a test reads which tick an output came from and whether the state was reset.
 */
class StandIn implements SchedulerModel {
  readonly info = { fps: 30, points: 3, primeSteps: 2, solver: true } as SchedulerModel['info'];
  steps = 0;
  primes = 0;
  resets = 0;
  inputs: number[] = [];
  private _gate: Promise<void> | null = null;
  private _open: (() => void) | null = null;
  /** Hold every step until `release` (a slow network). */
  hold(): void {
    this._gate = new Promise((r) => (this._open = r));
  }
  release(): void {
    this._open?.();
    this._gate = null;
  }
  reset(): void {
    this.resets++;
    this.steps = 0;
  }
  async prime(): Promise<void> {
    this.primes++;
  }
  async step(pos: ArrayLike<number>, _rot: ArrayLike<number>, _pp: ArrayLike<number>, _pr: ArrayLike<number>, _scale: number, out: NetworkOutput): Promise<NetworkOutput> {
    if (this._gate) await this._gate;
    this.inputs.push(pos[0]!);
    out.contacts[0] = pos[0]!;
    out.contacts[1] = ++this.steps;
    return out;
  }
  async runSequence(frames: number, positions: Float32Array): Promise<SequenceOutputs> {
    const z = (n: number) => new Float32Array(n * frames);
    const contacts = z(2);
    for (let k = 0; k < frames; k++) {
      contacts[2 * k] = positions[9 * k]!;
      contacts[2 * k + 1] = k + 1;
    }
    return { frames, rootRotations: z(4), torsoRotations: z(28), swivelCosSin: z(8), ankleTargets: z(6), toeDirections: z(6), contacts, wristRotations: z(8), localRotations: z(0) };
  }
}

const rot = Float64Array.from([0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1]);
/** Frame positions whose head x is the time (so a tick's input is its resampled time). */
const at = (t: number) => Float64Array.from([t, 1.6, 0, 0.2, 1, 0.3, -0.2, 1, 0.3, 0, 0, 0, 0, 0, 0]);

describe('NetworkScheduler', () => {
  it('runs a tick every network period from 90 Hz frames, resampled to the tick time, primed once a stream', async () => {
    const m = new StandIn();
    const s = new NetworkScheduler(m);
    s.reset();
    for (let i = 0; i <= 90; i++) {
      const t = i / 90;
      s.frame({ lastTime: t, fresh: i === 0, positions: at(t), rotations: rot }, true);
      await s.settle();
    }
    expect(m.inputs.length).toBe(31); // ticks at 0, 1/30, ..., 1
    m.inputs.forEach((x, k) => expect(x).toBeCloseTo(k / 30, 5));
    expect(m.primes).toBe(1);
    expect(s.count).toBe(31);
    expect(s.newer.contacts[1]).toBe(31);
  });

  it('keeps at most two steps pending when the network is slow (the newest replaced), and blends by time', async () => {
    const m = new StandIn();
    const s = new NetworkScheduler(m);
    s.reset();
    m.hold();
    for (let i = 0; i < 10; i++) s.frame({ lastTime: i / 30, fresh: i === 0, positions: at(i / 30), rotations: rot }, true);
    m.release();
    await s.settle();
    // The first step ran (held), one queued behind it, the newest tick replacing the rest.
    expect(m.inputs.map((x) => Math.round(x * 30))).toEqual([0, 1, 9]);
    s.blendAt(s.newer.time);
    expect(s.blend[0]).toBe(0);
    s.blendAt(s.newer.time + 0.5 / 30);
    expect(s.blend[0]).toBeCloseTo(0.5, 9);
    const latest = new NetworkScheduler(m, 'latest');
    latest.blendAt(0);
    expect(latest.blend[0]).toBe(1);
  });

  it('drops a step that finishes after a reset, and resets the network state', async () => {
    const m = new StandIn();
    const s = new NetworkScheduler(m);
    s.reset();
    m.hold();
    s.frame({ lastTime: 0, fresh: true, positions: at(0), rotations: rot }, true);
    s.reset();
    m.release();
    await s.settle();
    expect(s.count).toBe(0);
    expect(m.resets).toBe(2);
  });

  it('skips the ticks of frames run without the network', async () => {
    const m = new StandIn();
    const s = new NetworkScheduler(m);
    s.reset();
    for (let i = 0; i < 30; i++) {
      s.frame({ lastTime: i / 30, fresh: i === 0, positions: at(i / 30), rotations: rot }, i % 2 === 0);
      await s.settle();
    }
    expect(m.inputs.length).toBe(15);
  });

  it('offline: collected ticks run per stream segment give the outputs the live path gives', async () => {
    const times = [...Array(60).keys()].map((i) => i / 45);
    const fresh = (i: number) => i === 0 || i === 30;
    const live = new NetworkScheduler(new StandIn());
    const liveOut: number[][] = [];
    for (let i = 0; i < times.length; i++) {
      if (fresh(i)) live.reset();
      live.frame({ lastTime: times[i]!, fresh: fresh(i), positions: at(times[i]!), rotations: rot }, true);
      await live.settle();
      liveOut.push([live.count, live.newer.contacts[0]!, live.newer.contacts[1]!]);
    }
    /** The frames collected offline and the network run over them. */
    const collected = async () => {
      const sc = new NetworkScheduler(new StandIn());
      sc.collect();
      for (let i = 0; i < times.length; i++) {
        if (fresh(i)) sc.reset();
        sc.frame({ lastTime: times[i]!, fresh: fresh(i), positions: at(times[i]!), rotations: rot }, true);
      }
      await sc.runCollected();
      return sc;
    };
    const off = await collected();
    const offOut: number[][] = [];
    for (let i = 0; i < times.length; i++) {
      off.replayTo(times[i]!, fresh(i));
      offOut.push([off.count, off.newer.contacts[0]!, off.newer.contacts[1]!]);
    }
    expect(offOut).toEqual(liveOut);
    expect(liveOut[30]![2]).toBe(1); // the second stream started from a reset state
    // Replayed without the first stream's last frames, its last outputs are never due: the
    // second stream still starts from its own first output.
    const skip = await collected();
    for (let i = 0; i < times.length; i++) {
      if (i >= 20 && i < 30) continue;
      skip.replayTo(times[i]!, fresh(i));
      if (i === 30) expect([skip.count, skip.newer.contacts[1]]).toEqual([1, 1]);
    }
    expect([skip.count, skip.newer.contacts[1]]).toEqual([liveOut[59]![0], liveOut[59]![2]]);
  });
});
