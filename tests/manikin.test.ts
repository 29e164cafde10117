import { readFileSync } from 'node:fs';
import { quat, vec3 } from 'gl-matrix';
import { beforeAll, describe, expect, it } from 'vitest';
import { createBody, Joint, parseTrack, SolverLoadError } from '../src/index.js';
import { forwardKinematics } from '../src/body/kinematics.js';
import { handOffset, headOffset, type DeviceOffset } from '../src/runtime/devices.js';
import { createManikin, type Manikin, type TrackerFrame } from '../src/runtime/manikin.js';
import { ModelLoadError } from '../src/runtime/network-model.js';
import { trackBody, trackFrames } from '../src/tracks/track-frames.js';
import type { Track } from '../src/tracks/track-format.js';

const MODEL = new URL('../public/models/manikin-s.onnx', import.meta.url);
const SOLVER = new URL('../src/ik/wasm-ik.wasm', import.meta.url);
const index = JSON.parse(readFileSync(new URL('../public/tracks/index.json', import.meta.url), 'utf8')) as { tracks: { file: string }[] };
const load = (file: string): Track => parseTrack(readFileSync(new URL(`../public/tracks/${file}`, import.meta.url), 'utf8'));
const walk = load('dataset-1_walk_active_001.track.json');

let m: Manikin;
beforeAll(async () => {
  m = await createManikin({ model: MODEL, solver: SOLVER, body: trackBody(walk) });
});

const dist = (a: ArrayLike<number>, ai: number, b: ArrayLike<number>, bi: number) => Math.hypot(a[ai]! - b[bi]!, a[ai + 1]! - b[bi + 1]!, a[ai + 2]! - b[bi + 2]!);

/** The largest distance a tracked wrist moves between two frames of the track. */
function fastestStep(track: Track, side: 'left' | 'right'): number {
  let best = 0;
  for (let i = 1; i < track.frames; i++) best = Math.max(best, dist(track[side].positions, 3 * i, track[side].positions, 3 * (i - 1)));
  return best;
}

/** The device pose that puts a joint at (p, q) through `offset` (the inverse of applyOffset). */
function devicePose(p: ArrayLike<number>, q: ArrayLike<number>, offset: DeviceOffset): { position: number[]; orientation: number[] } {
  const qd = quat.multiply(quat.create(), quat.fromValues(q[0]!, q[1]!, q[2]!, q[3]!), quat.invert(quat.create(), offset.rotation as unknown as quat));
  const o = vec3.transformQuat(vec3.create(), offset.position as unknown as vec3, qd);
  return { position: [p[0]! - o[0]!, p[1]! - o[1]!, p[2]! - o[2]!], orientation: Array.from(qd) };
}

describe('pipeline on the bundled sample tracks', () => {
  // Within 0.5 mm: on a frame where the predicted torso leaves a wrist further out of reach than
  // the collar's reach assist (at most 35 deg) recovers, the arm points at the target fully
  // extended (the manikin-s trained 2026-12-17 evening: 0.33 mm on one frame of the wave track).
  it('puts both hands within 0.5 mm of their trackers on every frame', async () => {
    for (const { file } of index.tracks) {
      const track = load(file);
      m.setBody(trackBody(track));
      const solved = await m.solveFrames(trackFrames(track));
      let worst = 0;
      for (let i = 0; i < track.frames; i++) {
        expect(solved.accepted[i]).toBe(1);
        for (const [side, j] of [['left', Joint.left_wrist], ['right', Joint.right_wrist]] as const) {
          worst = Math.max(worst, dist(solved.worldPositions, 66 * i + 3 * j, track[side].positions, 3 * i));
        }
      }
      expect(worst, file).toBeLessThan(5e-4);
    }
    m.setBody(trackBody(walk));
  });

  it('streams frames at any display rate with the hands exact (update, 90 Hz from a 30 Hz track)', async () => {
    m.reset();
    const frames = trackFrames(walk);
    const t0 = walk.times[0]!;
    const end = walk.times[walk.frames - 1]!;
    let worst = 0;
    for (let t = t0; t <= end; t += 1 / 90) {
      // Sample the track by linear interpolation of positions (enough for this check).
      const i = Math.min(walk.frames - 2, Math.floor((t - t0) * 30));
      const w = (t - walk.times[i]!) * 30;
      const lerp = (k: 'head' | 'left' | 'right') => {
        const a = frames[i]![k]!;
        const b = frames[i + 1]![k]!;
        const q = quat.slerp(quat.create(), a.orientation as unknown as quat, b.orientation as unknown as quat, w);
        return { position: [0, 1, 2].map((c) => a.position[c]! * (1 - w) + b.position[c]! * w), orientation: Array.from(q), device: a.device } as never;
      };
      const frame: TrackerFrame = { time: t, head: lerp('head'), left: lerp('left'), right: lerp('right') };
      const p = await m.updateAsync(frame);
      expect(p.accepted).toBe(true);
      worst = Math.max(worst, dist(p.worldPositions, 3 * Joint.left_wrist, frame.left!.position, 0), dist(p.worldPositions, 3 * Joint.right_wrist, frame.right!.position, 0));
    }
    expect(worst).toBeLessThan(1e-4);
  });
});

describe('robustness', () => {
  it('holds a lost hand, eases it to a relaxed pose, and brings it back without a jump', async () => {
    m.reset();
    const frames = trackFrames(walk);
    const statuses: string[] = [];
    let prev: Float64Array | null = null;
    let maxStep = 0;
    let heldRel: number[] | null = null;
    for (let i = 0; i < frames.length; i++) {
      const f = { ...frames[i]!, left: i >= 20 && i < 80 ? null : frames[i]!.left };
      const p = await m.updateAsync(f);
      statuses.push(p.tracking.left);
      const w = p.worldPositions.subarray(3 * Joint.left_wrist, 3 * Joint.left_wrist + 3);
      if (prev) maxStep = Math.max(maxStep, dist(w, 0, prev, 0));
      prev = Float64Array.from(w);
      if (i === 22) heldRel = [0, 1, 2].map((k) => w[k]! - f.head!.position[k]!);
      if (i === 76) {
        // Relaxed: below the shoulder by most of the arm's length.
        const sh = p.worldPositions[3 * Joint.left_shoulder + 1]!;
        expect(sh - w[1]!).toBeGreaterThan(0.35);
      }
      if (i >= 95) expect(dist(w, 0, walk.left.positions, 3 * i)).toBeLessThan(1e-4);
    }
    expect(statuses[25]).toBe('held');
    expect(statuses).toContain('easing');
    expect(statuses[70]).toBe('relaxed');
    expect(statuses[81]).toBe('recovering');
    expect(statuses[100]).toBe('tracked');
    expect(heldRel).not.toBeNull();
    // The substitutes never move the wrist faster than the walking actor's own hand does.
    expect(maxStep).toBeLessThan(1.2 * fastestStep(walk, 'left'));
  });

  it('switches from a controller to a tracked hand without a jump', async () => {
    m.reset();
    const frames = trackFrames(walk);
    let prev: number[] | null = null;
    let maxStep = 0;
    for (let i = 0; i < frames.length; i++) {
      const f = frames[i]!;
      const r = f.right!;
      // The same physical wrist, as a controller grip pose, then as a hand-tracking wrist joint.
      const device = i < 50 ? 'controller' : 'hand';
      const pose = devicePose(r.position, r.orientation, handOffset(device, 'right'));
      const p = await m.updateAsync({ ...f, right: { ...pose, device } });
      const w = Array.from(p.worldPositions.subarray(3 * Joint.right_wrist, 3 * Joint.right_wrist + 3));
      if (prev) maxStep = Math.max(maxStep, dist(w, 0, prev, 0));
      prev = w;
      // Exact on the tracker, except while the switch blends out the difference between the
      // last pose of one device and the first of the other (here one frame of hand motion).
      const off = dist(w, 0, walk.right.positions, 3 * i);
      if (i < 50 || i >= 50 + 0.25 * 30 + 1) expect(off).toBeLessThan(1e-4);
      else expect(off).toBeLessThan(0.02);
    }
    expect(maxStep).toBeLessThan(1.2 * fastestStep(walk, 'right'));
  });

  it('resets on a teleport instead of flailing', async () => {
    m.reset();
    const frames = trackFrames(walk);
    const shift = [3, 0, -2];
    let resetAt = -1;
    let worstAfter = 0;
    for (let i = 0; i < frames.length; i++) {
      const f = frames[i]!;
      const move = (x: { position: ArrayLike<number> } | null) => (x && i >= 60 ? { ...x, position: [0, 1, 2].map((k) => x.position[k]! + shift[k]!) } : x);
      const p = await m.updateAsync({ ...f, head: move(f.head) as never, left: move(f.left) as never, right: move(f.right) as never });
      if (p.reset && i > 0) resetAt = i;
      if (i >= 62) {
        // The body follows the teleported trackers: every joint near the shifted ground truth.
        for (let j = 0; j < 22; j++) {
          const gt = [0, 1, 2].map((k) => walk.groundTruth!.positions[66 * i + 3 * j + k]! + shift[k]!);
          worstAfter = Math.max(worstAfter, dist(p.worldPositions, 3 * j, gt, 0));
        }
      }
    }
    expect(resetAt).toBe(60);
    expect(worstAfter).toBeLessThan(0.35);
  });

  it('rejects NaN, absurd and malformed poses with a reason and keeps the last good pose', async () => {
    m.reset();
    const frames = trackFrames(walk);
    for (let i = 0; i < 10; i++) await m.updateAsync(frames[i]!);
    const kept = Float64Array.from(m.pose.worldPositions);
    const base = frames[10]!;
    const cases: [TrackerFrame, RegExp][] = [
      [{ ...base, head: { ...base.head!, position: [Number.NaN, 1.6, 0] } }, /head: position\[0\] is NaN/],
      [{ ...base, left: { ...base.left!, position: [1e7, 1, 0] } }, /left: position\[0\] = 10000000 m is beyond/],
      [{ ...base, right: { ...base.right!, orientation: [0, 0, 0, 2] } }, /right: orientation is not a unit quaternion/],
      [{ ...base, right: { ...base.right!, orientation: [0, 0, Number.POSITIVE_INFINITY, 1] } }, /right: orientation\[2\] is Infinity/],
      [{ ...base, time: Number.NaN }, /frame.time is NaN/],
      [null as unknown as TrackerFrame, /no frame \(null or undefined\)/],
      [{ ...base, time: '1' as unknown as number }, /frame.time is 1/],
    ];
    for (const [frame, reason] of cases) {
      const p = await m.updateAsync(frame);
      expect(p.accepted).toBe(false);
      expect(p.reason).toMatch(reason);
      expect(Array.from(p.worldPositions)).toEqual(Array.from(kept));
    }
    const p = await m.updateAsync(base);
    expect(p.accepted).toBe(true);
  });

  it('rejects late and out-of-order frames and goes on with the next good one', async () => {
    m.reset();
    const frames = trackFrames(walk);
    for (let i = 0; i < 20; i++) await m.updateAsync(frames[i]!);
    const kept = Float64Array.from(m.pose.worldPositions);
    for (const late of [frames[5]!, frames[19]!]) {
      const p = await m.updateAsync(late);
      expect(p.accepted).toBe(false);
      expect(p.reason).toMatch(/late or out of order/);
      expect(Array.from(p.worldPositions)).toEqual(Array.from(kept));
    }
    const p = await m.updateAsync(frames[20]!);
    expect(p.accepted).toBe(true);
    expect(dist(p.worldPositions, 3 * Joint.right_wrist, walk.right.positions, 60)).toBeLessThan(1e-4);
  });

  it('fails at load, not at the first frame, for a missing or corrupt model or solver', async () => {
    await expect(createManikin({ model: new URL('./no-such-model.onnx', import.meta.url), solver: SOLVER })).rejects.toThrow(ModelLoadError);
    await expect(createManikin({ model: new URL('./no-such-model.onnx', import.meta.url), solver: SOLVER })).rejects.toThrow(/could not be read/);
    const bytes = new Uint8Array(readFileSync(MODEL));
    const corrupt = bytes.slice(0, bytes.length >> 1);
    await expect(createManikin({ model: corrupt, solver: SOLVER })).rejects.toThrow(ModelLoadError);
    await expect(createManikin({ model: new TextEncoder().encode('not a model at all, just text'), solver: SOLVER })).rejects.toThrow(ModelLoadError);
    await expect(createManikin({ model: MODEL, solver: new TextEncoder().encode('nope') })).rejects.toThrow(SolverLoadError);
  });

  it("refuses a model whose torso joints are not the runtime's, naming both", async () => {
    const bytes = new Uint8Array(readFileSync(MODEL));
    // One more metadata entry (ModelProto field 14) after the file's: the later value wins.
    const other = withMetadata(bytes, 'manikin.torso_joints', JSON.stringify(['spine1', 'spine2', 'spine3', 'neck', 'head', 'left_shoulder', 'right_shoulder']));
    await expect(createManikin({ model: other, solver: SOLVER })).rejects.toThrow(
      /predicts the torso joints \[spine1, spine2, spine3, neck, head, left_shoulder, right_shoulder\]; this runtime's are \[spine1, spine2, spine3, neck, head, left_collar, right_collar\]/,
    );
    await expect(createManikin({ model: withMetadata(bytes, 'manikin.torso_joints', '{"a": 1}'), solver: SOLVER })).rejects.toThrow(/manikin.torso_joints is/);
    // The same entry with the runtime's joints loads.
    const same = await createManikin({ model: withMetadata(bytes, 'manikin.torso_joints', JSON.stringify(['spine1', 'spine2', 'spine3', 'neck', 'head', 'left_collar', 'right_collar'])), solver: SOLVER });
    await same.dispose();
  });
});

/** `bytes` (an ONNX model) with a metadata entry appended: protobuf field 14 {1: key, 2: value}. */
function withMetadata(bytes: Uint8Array, key: string, value: string): Uint8Array {
  const varint = (n: number) => {
    const out: number[] = [];
    while (n >= 0x80) {
      out.push((n & 0x7f) | 0x80);
      n >>>= 7;
    }
    out.push(n);
    return out;
  };
  const str = (field: number, s: string) => {
    const b = new TextEncoder().encode(s);
    return [(field << 3) | 2, ...varint(b.length), ...b];
  };
  const entry = [...str(1, key), ...str(2, value)];
  return new Uint8Array([...bytes, (14 << 3) | 2, ...varint(entry.length), ...entry]);
}

describe('calibration', () => {
  function tpose(height: number, upperArm: number, forearm: number) {
    const body = createBody({ height, upperArm, forearm });
    const rest = new Float64Array(88);
    for (let j = 0; j < 22; j++) rest[4 * j + 3] = 1;
    const pos = new Float64Array(66);
    const rot = new Float64Array(88);
    // Standing on the floor: the soles at y = 0.
    let sole = -body.ankleHeight;
    for (let j = Joint.left_ankle; j > 0; j = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19][j]!) sole += body.offsets[3 * j + 1]!;
    forwardKinematics(body.offsets, [0.3, -sole, -1.2], rest, pos, rot);
    const at = (j: number) => [pos.subarray(3 * j, 3 * j + 3), rot.subarray(4 * j, 4 * j + 4)] as const;
    const [hp, hq] = at(Joint.head);
    const [lp, lq] = at(Joint.left_wrist);
    const [rp, rq] = at(Joint.right_wrist);
    return {
      body,
      sample: {
        head: { ...devicePose(hp, hq, headOffset('headset')), device: 'headset' as const },
        left: { ...devicePose(lp, lq, handOffset('controller', 'left', 'meta-quest-touch-plus')), device: 'controller' as const, profile: 'meta-quest-touch-plus' },
        right: { ...devicePose(rp, rq, handOffset('controller', 'right', 'meta-quest-touch-plus')), device: 'controller' as const, profile: 'meta-quest-touch-plus' },
      },
    };
  }

  it('measures height and arm length from a T-pose (controllers and headset offsets undone)', () => {
    const { body, sample } = tpose(1.86, 0.34, 0.285);
    const got = m.calibrate(sample);
    const h = (b: typeof body) => {
      let top = b.headTop;
      for (let j = Joint.head; j > 0; j = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19][j]!) top += b.offsets[3 * j + 1]!;
      return top;
    };
    expect(Math.abs(h(got) - h(body))).toBeLessThan(0.01);
    const arm = (b: typeof body) => Math.hypot(...b.offsets.subarray(3 * Joint.left_elbow, 3 * Joint.left_elbow + 3)) + Math.hypot(...b.offsets.subarray(3 * Joint.left_wrist, 3 * Joint.left_wrist + 3));
    expect(Math.abs(arm(got) - arm(body))).toBeLessThan(0.01);
    expect(m.body).toBe(got);
    m.setBody(trackBody(walk));
  });

  it('refuses a sample that is not a T-pose', () => {
    const { sample } = tpose(1.7, 0.3, 0.26);
    const down = { ...sample, left: { ...sample.left, position: [sample.left.position[0]!, 0.8, sample.left.position[2]!] } };
    expect(() => m.calibrate(down)).toThrow(/left wrist .* hold the arms out/);
    const crouch = { ...sample, head: { ...sample.head, position: [0, 0.7, 0] } };
    expect(() => m.calibrate(crouch)).toThrow(/stand straight/);
    expect(() => m.calibrate({ ...sample, right: { ...sample.right, orientation: [0, 0, 0, 0] } })).toThrow(/right: orientation/);
  });
});
