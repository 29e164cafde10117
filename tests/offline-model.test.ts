import { readFileSync } from 'node:fs';
import { beforeAll, describe, expect, it } from 'vitest';
import { Joint, OfflineModelError, parseTrack } from '../src/index.js';
import { createManikin, type Manikin } from '../src/runtime/manikin.js';
import { NetworkOutput } from '../src/runtime/network-model.js';
import { WindowBlend, windowPlan } from '../src/runtime/offline-windows.js';
import { trackBody, trackFrames } from '../src/tracks/track-frames.js';
import type { Track } from '../src/tracks/track-format.js';

const MODEL = new URL('../public/models/manikin-l.onnx', import.meta.url);
const SOLVER = new URL('../src/ik/wasm-ik.wasm', import.meta.url);
const load = (file: string): Track => parseTrack(readFileSync(new URL(`../public/tracks/${file}`, import.meta.url), 'utf8'));
const vectors = JSON.parse(readFileSync(new URL('./vectors/offline-windows.json', import.meta.url), 'utf8')) as {
  cases: { frames: number; window: number; overlap: number; starts: number[]; weights: number[][] }[];
};

describe('offline windows', () => {
  it('plans the windows and weights of the shared vectors (as the Python training code does)', () => {
    for (const c of vectors.cases) {
      const plan = windowPlan(c.frames, c.window, c.overlap);
      expect(plan.starts, JSON.stringify(c)).toEqual(c.starts);
      const flat = c.weights.flat();
      expect(plan.weights.length).toBe(flat.length);
      for (let i = 0; i < flat.length; i++) expect(plan.weights[i]).toBeCloseTo(flat[i]!, 12);
    }
    expect(() => windowPlan(10, 20, 20)).toThrow(/overlap < window/);
    expect(() => windowPlan(0, 20, 5)).toThrow(/no frames/);
  });

  it('blends windows that agree back to the same outputs, rotations of either sign', () => {
    const frames = 300;
    const plan = windowPlan(frames, 100, 30);
    const blend = new WindowBlend(frames, false);
    const o = new NetworkOutput();
    for (let k = 0; k < plan.starts.length; k++) {
      for (let i = 0; i < plan.length; i++) {
        const t = plan.starts[k]! + i;
        const a = t / 200;
        const sign = k % 2 ? -1 : 1; // the same rotation as -q in odd windows
        o.rootRotation.set([0, sign * Math.sin(a / 2), 0, sign * Math.cos(a / 2)]);
        o.ankleTargets.set([a, 0.1, -a, 0.2, 0, 0.3]);
        o.swivelCosSin.set([Math.cos(a), Math.sin(a), 1, 0, 1, 0, 1, 0]);
        blend.add(t, plan.weights[k * plan.length + i]!, o);
      }
    }
    const out = blend.finish();
    for (let t = 0; t < frames; t++) {
      const a = t / 200;
      const s = Math.sign(out.rootRotations[4 * t + 3]!);
      expect(s * out.rootRotations[4 * t + 1]!).toBeCloseTo(Math.sin(a / 2), 6);
      expect(out.ankleTargets[6 * t]).toBeCloseTo(a, 6);
      expect(out.swivelCosSin[8 * t + 1]).toBeCloseTo(Math.sin(a), 6);
    }
  });
});

describe('manikin-l, the offline model', () => {
  let m: Manikin;
  const long = load('02_06.track.json'); // 19 s at 30 fps: several of the model's windows
  beforeAll(async () => {
    m = await createManikin({ model: MODEL, solver: SOLVER, body: trackBody(long), outputTiming: 'latest' });
  });

  it('is offline: it solves recorded tracks, and refuses live frames with the reason', () => {
    expect(m.network.info).toMatchObject({ kind: 'manikin-l', offline: true });
    expect(m.network.info.overlap).toBeGreaterThan(0);
    expect(m.network.info.overlap).toBeLessThan(m.network.info.window);
    const first = trackFrames(long)[0]!;
    expect(() => m.update(first)).toThrow(OfflineModelError);
    expect(() => m.update(first)).toThrow(/offline kind.*use manikin-s for live/);
  });

  it('solves a long track with the hands on the trackers and no seam at the window borders', async () => {
    const solved = await m.solveFrames(trackFrames(long));
    const n = long.frames;
    expect(solved.accepted.every((a) => a === 1)).toBe(true);
    let hands = 0;
    for (let i = 0; i < n; i++) {
      for (const [side, j] of [['left', Joint.left_wrist], ['right', Joint.right_wrist]] as const) {
        const p = long[side].positions;
        const w = solved.worldPositions;
        hands = Math.max(hands, Math.hypot(w[66 * i + 3 * j]! - p[3 * i]!, w[66 * i + 3 * j + 1]! - p[3 * i + 1]!, w[66 * i + 3 * j + 2]! - p[3 * i + 2]!));
      }
    }
    expect(hands).toBeLessThan(5e-4);
    // The largest joint step from frame i - 1 to i, at the frames where a window starts or ends
    // (the track is at the model's 30 fps: a frame is a tick) against every other frame's.
    const plan = windowPlan(n, m.network.info.window, m.network.info.overlap);
    expect(plan.starts.length).toBeGreaterThanOrEqual(3);
    const border = new Set<number>();
    plan.starts.forEach((s, k) => {
      for (const b of [s, s + plan.length]) for (let d = -1; d <= 1; d++) if (k > 0 || b > s) border.add(b + d);
    });
    let atBorder = 0;
    let inside = 0;
    for (let i = 1; i < n; i++) {
      let step = 0;
      for (let j = 0; j < 22; j++) {
        const a = 66 * i + 3 * j;
        const b = a - 66;
        const w = solved.worldPositions;
        step = Math.max(step, Math.hypot(w[a]! - w[b]!, w[a + 1]! - w[b + 1]!, w[a + 2]! - w[b + 2]!));
      }
      if (border.has(i)) atBorder = Math.max(atBorder, step);
      else inside = Math.max(inside, step);
    }
    expect(atBorder).toBeGreaterThan(0);
    expect(atBorder).toBeLessThanOrEqual(inside);
  });
});

describe('manikin-l windows in groups', () => {
  it('gives the same outputs whether the windows run in one call or one at a time', async () => {
    const { NetworkModel } = await import('../src/runtime/network-model.js');
    const track = load('02_06.track.json');
    const frames = trackFrames(track);
    const n = frames.length;
    const pos = new Float32Array(9 * n);
    const rot = new Float32Array(12 * n);
    frames.forEach((f, i) => {
      (['head', 'left', 'right'] as const).forEach((k, j) => {
        pos.set(f[k]!.position as number[], 9 * i + 3 * j);
        rot.set(f[k]!.orientation as number[], 12 * i + 4 * j);
      });
    });
    const all = await NetworkModel.load(MODEL);
    const one = await NetworkModel.load(MODEL, { windowBatch: 1 });
    const a = await all.runSequence(n, pos, rot, 1);
    const b = await one.runSequence(n, pos, rot, 1);
    for (const k of ['rootRotations', 'torsoRotations', 'swivelCosSin', 'ankleTargets', 'toeDirections', 'contacts'] as const) {
      let worst = 0;
      for (let i = 0; i < a[k].length; i++) worst = Math.max(worst, Math.abs(a[k][i]! - b[k][i]!));
      expect(worst, k).toBeLessThan(1e-5);
    }
    await all.dispose();
    await one.dispose();
    await expect(NetworkModel.load(MODEL, { windowBatch: 0 })).rejects.toThrow(/windowBatch must be a positive integer/);
  });
});
