/**
 * Five-point mode (`createManikin({ mode: 'five-point' })`, the bundled manikin-5p): positions
 * only of head, wrists and ankles in, the hands and the feet solved onto them on every frame.
 */
import { readFileSync } from 'node:fs';
import { beforeAll, describe, expect, it } from 'vitest';
import { Joint, parseTrack } from '../src/index.js';
import { quat, vec3 } from 'gl-matrix';
import { evaluateTracks } from '../src/eval/evaluate.js';
import { handOffset, headOffset, type DeviceOffset } from '../src/runtime/devices.js';
import { createManikin, type FivePointFrame, type Manikin, type PointInput } from '../src/runtime/manikin.js';
import { ModelLoadError } from '../src/runtime/network-model.js';
import { trackBody, trackFrames } from '../src/tracks/track-frames.js';
import type { Track } from '../src/tracks/track-format.js';
import { trackPoints } from '../src/demo/five-point.js';
import { heuristicMotion } from '../src/baselines/heuristic.js';
import { LimbSolver } from '../src/ik/limb-solver.js';

const MODEL = new URL('../public/models/manikin-5p.onnx', import.meta.url);
const SOLVER = new URL('../src/ik/wasm-ik.wasm', import.meta.url);
const index = JSON.parse(readFileSync(new URL('../public/tracks/index.json', import.meta.url), 'utf8')) as { tracks: { file: string }[] };
const load = (file: string): Track => parseTrack(readFileSync(new URL(`../public/tracks/${file}`, import.meta.url), 'utf8'));
const walk = load('dataset-1_walk_active_001.track.json');
const wave = load('dataset-2_wave-both-hands_active_007.track.json');
const dist = (a: ArrayLike<number>, ai: number, b: ArrayLike<number>, bi: number) => Math.hypot(a[ai]! - b[bi]!, a[ai + 1]! - b[bi + 1]!, a[ai + 2]! - b[bi + 2]!);

let m: Manikin;
beforeAll(async () => {
  m = await createManikin({ mode: 'five-point', model: MODEL, solver: SOLVER, body: trackBody(walk) });
});

/** Frame i of a track as a five-point frame (positions only). */
function pointsFrame(track: Track, i: number): FivePointFrame {
  const p = (a: number[]) => ({ position: a.slice(3 * i, 3 * i + 3) });
  return { time: track.times[i]!, head: p(track.head.positions), left: p(track.left.positions), right: p(track.right.positions), feet: { left: p(track.feet!.left.positions), right: p(track.feet!.right.positions) } };
}

/** The device pose that puts the joint at (p, q) through `offset` (the inverse of applyOffset). */
function device(p: number[], q: number[], offset: DeviceOffset): { position: number[]; orientation: number[] } {
  const qd = quat.multiply(quat.create(), quat.fromValues(q[0]!, q[1]!, q[2]!, q[3]!), quat.invert(quat.create(), offset.rotation as unknown as quat));
  const o = vec3.transformQuat(vec3.create(), offset.position as unknown as vec3, qd);
  return { position: [p[0]! - o[0]!, p[1]! - o[1]!, p[2]! - o[2]!], orientation: Array.from(qd) };
}

/** The track re-recorded as a headset and Quest controllers (joints unchanged). */
function asVr(track: Track): Track {
  const vr: Track = structuredClone(track);
  const trackers = [[vr.head, headOffset('headset'), 'headset'], [vr.left, handOffset('controller', 'left', 'meta-quest-touch-plus'), 'controller'], [vr.right, handOffset('controller', 'right', 'meta-quest-touch-plus'), 'controller']] as const;
  for (const [t, offset, kind] of trackers) {
    for (let i = 0; i < vr.frames; i++) {
      const d = device(t.positions.slice(3 * i, 3 * i + 3), t.rotations.slice(4 * i, 4 * i + 4), offset);
      t.positions.splice(3 * i, 3, ...d.position);
      t.rotations.splice(4 * i, 4, ...d.orientation);
    }
    (t as { device: string }).device = kind;
    if (kind === 'controller') (t as { profile?: string }).profile = 'meta-quest-touch-plus';
  }
  return vr;
}

describe('five-point mode', () => {
  it('loads a five-point model in five-point mode and refuses a model of the other kind', async () => {
    expect(m.mode).toBe('five-point');
    expect(m.network.info.kind).toBe('manikin-5p');
    expect(m.network.info.points).toBe(5);
    await expect(createManikin({ mode: 'five-point', model: new URL('../public/models/manikin-s.onnx', import.meta.url), solver: SOLVER })).rejects.toThrow(ModelLoadError);
    await expect(createManikin({ mode: 'five-point', model: new URL('../public/models/manikin-s.onnx', import.meta.url), solver: SOLVER })).rejects.toThrow(/three-point model.*needs a five-point model/);
    // Without a mode, the model says which.
    const byModel = await createManikin({ model: MODEL, solver: SOLVER });
    expect(byModel.mode).toBe('five-point');
    await byModel.dispose();
  });

  it('puts the wrists and the ankles on their points on the sample tracks wherever the torso leaves them in reach', async () => {
    let reached = 0;
    for (const { file } of index.tracks) {
      const track = load(file);
      m.setBody(trackBody(track));
      const solved = await m.solveFrames(trackFrames(track));
      let hands = 0;
      let handMean = 0;
      let feet = 0;
      let ankleMean = 0;
      for (let i = 0; i < track.frames; i++) {
        expect(solved.accepted[i]).toBe(1);
        for (const [s, side, j, shoulder] of [[0, 'left', Joint.left_wrist, Joint.left_shoulder], [1, 'right', Joint.right_wrist, Joint.right_shoulder]] as const) {
          const e = dist(solved.worldPositions, 66 * i + 3 * j, track[side].positions, 3 * i);
          handMean += e / (2 * track.frames);
          // (The reach assist turns a collar at most 35 deg: a point beyond that stays out of reach.)
          if (dist(solved.worldPositions, 66 * i + 3 * shoulder, track[side].positions, 3 * i) < m.solver.reach(s).maxDistance * (1 - 1e-5)) {
            hands = Math.max(hands, e);
            reached++;
          }
        }
        // An ankle leaves its point only where the leg cannot reach it: within the model's knee
        // softness (2 mm) of full reach, or beyond it where the torso put the hip too far, or
        // nearer the hip than the knee's full bend allows (3 frames of CMU 02_06 with the mirror ensemble).
        for (const [l, side, j, hip] of [[2, 'left', Joint.left_ankle, Joint.left_hip], [3, 'right', Joint.right_ankle, Joint.right_hip]] as const) {
          const e = dist(solved.worldPositions, 66 * i + 3 * j, track.feet![side].positions, 3 * i);
          ankleMean += e / (2 * track.frames);
          const d = dist(solved.worldPositions, 66 * i + 3 * hip, track.feet![side].positions, 3 * i);
          if (d < m.solver.reach(l).maxDistance - m.network.info.kneeSoftness && d > m.solver.reach(l).minDistance * (1 + 1e-5)) {
            feet = Math.max(feet, e);
            reached++;
          }
        }
      }
      expect(hands, file).toBeLessThan(1e-4);
      expect(handMean, file).toBeLessThan(1e-3);
      expect(feet, file).toBeLessThan(1e-4);
      // (Mean over every frame, out of reach included: 7.8 mm on CMU 02_06, a fast 19 s clip of a
      // person no model trained on, where the predicted torso leaves the hips high; under 5 mm
      // on the others.)
      expect(ankleMean, file).toBeLessThan(1e-2);
    }
    expect(reached).toBeGreaterThan(3500); // of 4,064 limb-frames
    m.setBody(trackBody(walk));
  });

  it('streams five-point frames with update, the hands and feet on the points', async () => {
    m.reset();
    let worst = 0;
    for (let i = 0; i < walk.frames; i++) {
      const pose = await m.updateAsync(pointsFrame(walk, i));
      expect(pose.accepted).toBe(true);
      worst = Math.max(worst, dist(pose.worldPositions, 3 * Joint.left_wrist, walk.left.positions, 3 * i), dist(pose.worldPositions, 3 * Joint.right_wrist, walk.right.positions, 3 * i));
    }
    expect(worst).toBeLessThan(1e-4);
  });

  it('moves a headset or controller pose with its orientation to its joint first', async () => {
    m.reset();
    let worst = 0;
    for (let i = 0; i < 40; i++) {
      const f = pointsFrame(walk, i);
      const at = (a: number[], n: number) => a.slice(n * i, n * i + n);
      f.head = { ...device(at(walk.head.positions, 3), at(walk.head.rotations, 4), headOffset('headset')), device: 'headset' };
      f.left = { ...device(at(walk.left.positions, 3), at(walk.left.rotations, 4), handOffset('controller', 'left', 'meta-quest-touch-plus')), device: 'controller', profile: 'meta-quest-touch-plus' };
      const pose = await m.updateAsync(f);
      expect(pose.accepted, pose.reason ?? '').toBe(true);
      worst = Math.max(worst, dist(pose.worldPositions, 3 * Joint.left_wrist, walk.left.positions, 3 * i), dist(pose.worldPositions, 3 * Joint.head, walk.head.positions, 3 * i));
    }
    expect(worst).toBeLessThan(1e-4);
  });

  it("draws the demo's targets on the joints, a headset or controller pose moved by its offset", () => {
    const vr = asVr(walk);
    const out = new Float64Array(15);
    let worst = 0;
    let moved = 0;
    for (let i = 0; i < vr.frames; i += 7) {
      expect(trackPoints(vr, i, out)).toBe(out);
      const joints = [walk.head.positions, walk.left.positions, walk.right.positions, walk.feet!.left.positions, walk.feet!.right.positions];
      joints.forEach((p, k) => (worst = Math.max(worst, dist(out, 3 * k, p, 3 * i))));
      moved = Math.max(moved, dist(vr.head.positions, 3 * i, walk.head.positions, 3 * i));
    }
    expect(moved).toBeGreaterThan(0.05);
    expect(worst).toBeLessThan(1e-5); // (gl-matrix works in float32)
    const { feet: _, ...noFeet } = walk;
    expect(trackPoints(noFeet as Track, 0, out)).toBeNull();
  });

  it('refuses to score a track without feet (eval), the five-point heuristic too', async () => {
    const { feet: _feet, ...noFeet } = walk;
    void _feet;
    await expect(evaluateTracks([noFeet as Track], { 'manikin-5p': MODEL })).rejects.toThrow(/no feet entries/);
    await expect(evaluateTracks([noFeet as Track], { 'heuristic-5p': null }, { solver: SOLVER })).rejects.toThrow(/heuristic-5p needs the feet's positions.*no feet entries/);
  });

  it('poses the heuristic-5p rig from the five points alone: head and ankles on their points, devices moved to their joints, a missing point held or refused', async () => {
    const solver = await LimbSolver.load(SOLVER);
    const body = trackBody(walk);
    const a = heuristicMotion(solver, body, trackFrames(walk), 'throw', 'five-point');
    const n = walk.frames;
    let head = 0;
    const ankle: number[] = [];
    for (let i = 0; i < n; i++) {
      head = Math.max(head, dist(a.worldPositions, 66 * i + 3 * Joint.head, walk.head.positions, 3 * i));
      ankle.push(dist(a.worldPositions, 66 * i + 3 * Joint.left_ankle, walk.feet!.left.positions, 3 * i), dist(a.worldPositions, 66 * i + 3 * Joint.right_ankle, walk.feet!.right.positions, 3 * i));
    }
    expect(head).toBeLessThan(1e-9);
    ankle.sort((x, y) => x - y);
    expect(ankle[Math.floor(ankle.length / 2)]!).toBeLessThan(1e-6);
    // The same walk from a headset and controllers: the same body (the rig reads the joints).
    const b = heuristicMotion(solver, body, trackFrames(asVr(walk)), 'throw', 'five-point');
    // (To 0.02 mm: the devices' round trip differs in the last bits, and a knee near full reach,
    // as the walk's right knee on frame 23, turns that into 1.5e-5 m.)
    let worst = 0;
    for (let k = 0; k < a.worldPositions.length; k++) worst = Math.max(worst, Math.abs(a.worldPositions[k]! - b.worldPositions[k]!));
    expect(worst).toBeLessThan(2e-5);
    // A frame without a foot: an error naming it, or the pose before held.
    const frames = trackFrames(walk);
    frames[5]!.feet = { left: null, right: frames[5]!.feet!.right };
    expect(() => heuristicMotion(solver, body, frames, 'throw', 'five-point')).toThrow(/heuristic-5p: frame 5 lacks a point/);
    const held = heuristicMotion(solver, body, frames, 'hold', 'five-point');
    expect(Array.from(held.worldPositions.subarray(66 * 5, 66 * 6))).toEqual(Array.from(held.worldPositions.subarray(66 * 4, 66 * 5)));
    solver.dispose();
  });

  it('rejects a stream that starts without a point, and a bad point, with its reason, and keeps the last good pose', async () => {
    m.reset();
    const noFoot = pointsFrame(walk, 0);
    noFoot.feet!.left = null;
    let pose = await m.updateAsync(noFoot);
    expect(pose.accepted).toBe(false);
    expect(pose.reason).toMatch(/left foot is not tracked \(a stream starts with all five points\)/);
    expect((await m.updateAsync({ ...pointsFrame(walk, 0), feet: null })).reason).toMatch(/left foot is not tracked/);
    await m.updateAsync(pointsFrame(walk, 1));
    const good = Float64Array.from(m.pose.worldPositions);
    const nan = pointsFrame(walk, 2);
    (nan.feet!.right!.position as number[])[1] = Number.NaN;
    pose = await m.updateAsync(nan);
    expect(pose.accepted).toBe(false);
    expect(pose.reason).toMatch(/right foot: position\[1\] is NaN/);
    expect(Array.from(pose.worldPositions)).toEqual(Array.from(good));
    pose = await m.updateAsync(pointsFrame(walk, 3));
    expect(pose.accepted).toBe(true);
  });

  it('holds a lost ankle and wrist, eases them to a relaxed place, and blends them back when found', async () => {
    m.setBody(trackBody(wave));
    m.reset();
    const lostFrom = 20;
    const foundAt = lostFrom + 45; // 1.5 s later: held 0.3 s, eased over 0.8 s, then relaxed
    expect(wave.frames).toBeGreaterThan(foundAt + 30);
    const o = trackBody(wave).offsets;
    const armLength = dist(o, 3 * Joint.right_elbow, [0, 0, 0], 0) + dist(o, 3 * Joint.right_wrist, [0, 0, 0], 0);
    const legLength = dist(o, 3 * Joint.left_knee, [0, 0, 0], 0) + dist(o, 3 * Joint.left_ankle, [0, 0, 0], 0);
    // The rest left hip's distance to the side of the head (the rest pose's offsets along x).
    const restHipSide = o[3 * Joint.left_hip]! - [Joint.spine1, Joint.spine2, Joint.spine3, Joint.neck, Joint.head].reduce((x, j) => x + o[3 * j]!, 0);
    const frames = Array.from({ length: foundAt + 30 }, (_, i) => {
      const f = pointsFrame(wave, i);
      if (i >= lostFrom && i < foundAt) {
        f.feet!.left = null;
        f.right = null;
      }
      return f;
    });
    const seen: string[] = [];
    const seenWrist: string[] = [];
    let heldFrames = 0;
    let heldAnkle = 0;
    let heldWrist = 0;
    let step = 0;
    let wristStep = 0;
    const last = new Float64Array(6);
    const at = (i: number, k: 'left' | 'right' | 'head', c: number) => wave[k].positions[3 * i + c]!;
    for (let i = 0; i < frames.length; i++) {
      const pose = await m.updateAsync(frames[i]!);
      expect(pose.accepted, pose.reason ?? '').toBe(true);
      const { leftFoot, right } = pose.tracking;
      if (seen[seen.length - 1] !== leftFoot) seen.push(leftFoot);
      if (seenWrist[seenWrist.length - 1] !== right) seenWrist.push(right);
      const w = pose.worldPositions;
      // No jumps: the (standing) ankle moves at most 2.5 cm a frame throughout, the (waving) wrist
      // at most 5 cm from its loss to the frame it is found (easing some 65 cm down in 0.8 s;
      // tracked, it moves up to 17 cm a frame).
      if (i > 0) step = Math.max(step, dist(w, 3 * Joint.left_ankle, last, 0));
      if (i >= lostFrom && i <= foundAt) wristStep = Math.max(wristStep, dist(w, 3 * Joint.right_wrist, last, 3));
      for (let c = 0; c < 3; c++) {
        last[c] = w[3 * Joint.left_ankle + c]!;
        last[3 + c] = w[3 * Joint.right_wrist + c]!;
      }
      if (leftFoot === 'held') {
        // Where it was last seen, in the world (where the leg reaches it: the hip within the leg's
        // length less 1 cm); the wrist where it was relative to the head.
        if (dist(w, 3 * Joint.left_hip, wave.feet!.left.positions, 3 * (lostFrom - 1)) < legLength - 0.01) {
          heldAnkle = Math.max(heldAnkle, dist(w, 3 * Joint.left_ankle, wave.feet!.left.positions, 3 * (lostFrom - 1)));
          heldFrames++;
        }
        const offset = [0, 1, 2].map((c) => at(lostFrom - 1, 'right', c) - at(lostFrom - 1, 'head', c) + at(i, 'head', c));
        heldWrist = Math.max(heldWrist, dist(w, 3 * Joint.right_wrist, offset, 0));
      }
      if (i === foundAt - 1) {
        expect(leftFoot).toBe('relaxed');
        // At the relaxed place: below the head front to back, its rest hip's distance to the side,
        // at the height it was lost at; so near below the hip wherever the network puts the pelvis
        // under the head (4.2 cm on this track with the bundled manikin-5p before the feet's
        // calibration changed the track's input scale, 5.9 cm since); the wrist hanging by the shoulder.
        expect(Math.abs(Math.hypot(w[3 * Joint.left_ankle]! - w[3 * Joint.head]!, w[3 * Joint.left_ankle + 2]! - w[3 * Joint.head + 2]!) - Math.abs(restHipSide))).toBeLessThan(0.005);
        expect(Math.hypot(w[3 * Joint.left_ankle]! - w[3 * Joint.left_hip]!, w[3 * Joint.left_ankle + 2]! - w[3 * Joint.left_hip + 2]!)).toBeLessThan(0.08);
        expect(Math.abs(w[3 * Joint.left_ankle + 1]! - wave.feet!.left.positions[3 * (lostFrom - 1) + 1]!)).toBeLessThan(0.01);
        expect(Math.hypot(w[3 * Joint.right_wrist]! - w[3 * Joint.right_shoulder]!, w[3 * Joint.right_wrist + 2]! - w[3 * Joint.right_shoulder + 2]!)).toBeLessThan(0.08);
        expect(w[3 * Joint.right_shoulder + 1]! - w[3 * Joint.right_wrist + 1]!).toBeGreaterThan(0.9 * armLength);
      }
      if (i === foundAt) {
        // Found: still on its way back, not snapped to the point.
        expect(leftFoot).toBe('recovering');
        expect(dist(w, 3 * Joint.right_wrist, wave.right.positions, 3 * i)).toBeGreaterThan(0.05);
      }
      if (i === foundAt + 29) {
        expect(leftFoot).toBe('tracked');
        expect(dist(w, 3 * Joint.left_ankle, wave.feet!.left.positions, 3 * i)).toBeLessThan(1e-4);
        expect(dist(w, 3 * Joint.right_wrist, wave.right.positions, 3 * i)).toBeLessThan(1e-4);
      }
    }
    expect(seen).toEqual(['tracked', 'held', 'easing', 'relaxed', 'recovering', 'tracked']);
    expect(seenWrist).toEqual(seen);
    expect(heldFrames).toBeGreaterThan(2);
    expect(heldAnkle).toBeLessThan(1e-3);
    expect(heldWrist).toBeLessThan(1e-3);
    expect(step).toBeLessThan(0.025);
    expect(wristStep).toBeLessThan(0.05);
    // The offline solve (solveFrames: every frame read before any is solved) eases them the same way.
    const solved = await m.solveFrames(frames);
    const i = foundAt - 1;
    const sw = solved.worldPositions;
    expect(Math.abs(Math.hypot(sw[66 * i + 3 * Joint.left_ankle]! - sw[66 * i + 3 * Joint.head]!, sw[66 * i + 3 * Joint.left_ankle + 2]! - sw[66 * i + 3 * Joint.head + 2]!) - Math.abs(restHipSide))).toBeLessThan(0.005);
    expect(Math.hypot(sw[66 * i + 3 * Joint.left_ankle]! - sw[66 * i + 3 * Joint.left_hip]!, sw[66 * i + 3 * Joint.left_ankle + 2]! - sw[66 * i + 3 * Joint.left_hip + 2]!)).toBeLessThan(0.08);
    expect(sw[66 * i + 3 * Joint.right_shoulder + 1]! - sw[66 * i + 3 * Joint.right_wrist + 1]!).toBeGreaterThan(0.9 * armLength);
  });

  it('moves a held ankle with the head when a teleport comes as it is lost', async () => {
    m.setBody(trackBody(wave));
    m.reset();
    const shift = (f: FivePointFrame, dx: number): FivePointFrame => {
      const move = (q: PointInput | null | undefined) => (q ? { position: [q.position[0]! + dx, q.position[1]!, q.position[2]!] } : null);
      return { time: f.time, head: move(f.head)!, left: move(f.left), right: move(f.right), feet: { left: move(f.feet!.left), right: move(f.feet!.right) } };
    };
    for (let i = 0; i < 20; i++) await m.updateAsync(pointsFrame(wave, i));
    const before = wave.feet!.left.positions[3 * 19]! - wave.head.positions[3 * 19]!;
    for (let i = 20; i < 26; i++) {
      const f = shift(pointsFrame(wave, i), 5);
      f.feet!.left = null;
      const pose = await m.updateAsync(f);
      expect(pose.accepted, pose.reason ?? '').toBe(true);
      if (i === 20) expect(pose.reset).toBe(true);
      expect(pose.tracking.leftFoot).toBe('held');
      // The ankle keeps its place relative to the head (a few cm: the head's own motion since).
      expect(Math.abs(pose.worldPositions[3 * Joint.left_ankle]! - pose.worldPositions[3 * Joint.head]! - before)).toBeLessThan(0.05);
    }
  });
});
