/**
 * BVH -> track (src/avatar/bvh-track.ts): the Python importer's conversion, three's BVHLoader.
 * Fixtures: training/tests/fixtures/mocap/bandai_walk_normal_001_60f.bvh (Bandai, CC BY-NC 4.0)
 * and its Python conversion, tests/fixtures/tracks/bandai_walk_normal_001_60f.python.track.json
 * (`python -m manikin_train track <bvh> --map bandai`, trackers and body only).
 */
import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { BVH_JOINT_MAPS, BvhTrackError, bvhToTrack } from '../src/avatar/bvh-track.js';
import { createManikin } from '../src/runtime/manikin.js';
import { trackBody, trackFrames } from '../src/tracks/track-frames.js';

const BVH = readFileSync(new URL('../training/tests/fixtures/mocap/bandai_walk_normal_001_60f.bvh', import.meta.url), 'utf8');
const SOLVER = new URL('../src/ik/wasm-ik.wasm', import.meta.url);
const PYTHON = JSON.parse(readFileSync(new URL('./fixtures/tracks/bandai_walk_normal_001_60f.python.track.json', import.meta.url), 'utf8'));

function worst(a: number[], b: number[], stride: 3 | 4): number {
  let m = 0;
  for (let i = 0; i < a.length; i += stride) {
    if (stride === 3) m = Math.max(m, Math.hypot(a[i]! - b[i]!, a[i + 1]! - b[i + 1]!, a[i + 2]! - b[i + 2]!));
    else {
      const d = Math.abs(a[i]! * b[i]! + a[i + 1]! * b[i + 1]! + a[i + 2]! * b[i + 2]! + a[i + 3]! * b[i + 3]!);
      m = Math.max(m, (2 * Math.acos(Math.min(1, d)) * 180) / Math.PI);
    }
  }
  return m;
}

describe('bvhToTrack', () => {
  const track = bvhToTrack(BVH, { name: 'bandai_walk_normal_001_60f.bvh' });

  it('picks the Bandai joint map and agrees with the Python importer', () => {
    expect(track.source.name).toMatch(/joint map bandai/);
    expect(track.frames).toBe(60);
    expect(track.fps).toBe(30);
    expect(track.times[59]).toBeCloseTo(59 / 30, 6);
    // Wrists: the source joints, the Python tracker rebuilt by FK (median bone lengths).
    for (const side of ['left', 'right'] as const) {
      expect(worst(track[side].positions, PYTHON[side].positions, 3)).toBeLessThan(0.005);
      expect(worst(track[side].rotations, PYTHON[side].rotations, 4)).toBeLessThan(0.2);
    }
    // The head: the Python importer clamps the torso to its range (it moved the head 1.2 cm, 3 deg here).
    expect(worst(track.head.positions, PYTHON.head.positions, 3)).toBeLessThan(0.015);
    expect(worst(track.head.rotations, PYTHON.head.rotations, 4)).toBeLessThan(3.5);
    for (const k of ['upperArm', 'forearm', 'thigh', 'shank', 'torso'] as const) expect(track.body.boneLengths[k]).toBeCloseTo(PYTHON.body.boneLengths[k], 3);
    expect(Math.abs(track.body.height - PYTHON.body.height)).toBeLessThan(0.04);
  });

  it('solves: the runtime puts the hands on the converted wrists', async () => {
    const m = await createManikin({ model: new URL('../public/models/manikin-s.onnx', import.meta.url), solver: SOLVER, body: trackBody(track) });
    const solved = await m.solveFrames(trackFrames(track));
    let far = 0;
    for (let i = 0; i < track.frames; i++) {
      for (const [side, joint] of [['left', 20], ['right', 21]] as const) {
        const p = track[side].positions;
        const w = solved.worldPositions;
        far = Math.max(far, Math.hypot(w[66 * i + 3 * joint]! - p[3 * i]!, w[66 * i + 3 * joint + 1]! - p[3 * i + 1]!, w[66 * i + 3 * joint + 2]! - p[3 * i + 2]!));
      }
    }
    expect(far).toBeLessThan(1e-4);
    await m.dispose();
  });

  it('refuses a file that is not BVH, a broken MOTION block, a bad number and a map that does not fit', () => {
    expect(() => bvhToTrack('{"format": "manikin-track"}', { name: 'x.bvh' })).toThrow(/x\.bvh: line 1: not a BVH file/);
    expect(() => bvhToTrack(BVH.replace(/Frame Time:.*\n/, ''), { name: 'x.bvh' })).toThrow(/expected "Frame Time: <seconds>"/);
    expect(() => bvhToTrack(BVH.replace(/Frames:\s*60/, 'Frames: 1'), { name: 'x.bvh' })).toThrow(/at least 2/);
    const lines = BVH.split('\n');
    const motion = lines.findIndex((l) => l.startsWith('Frame Time'));
    lines[motion + 3] = lines[motion + 3]!.replace(/^\S+/, 'abc');
    expect(() => bvhToTrack(lines.join('\n'), { name: 'x.bvh' })).toThrow(BvhTrackError);
    // What three's BVHLoader logs and reads on from (src/avatar/bvh-structure.ts).
    expect(() => bvhToTrack(BVH.replace('Xrotation', 'Xrotatoin'), { name: 'x.bvh' })).toThrow(/x\.bvh: line \d+: unknown channel "Xrotatoin"/);
    expect(() => bvhToTrack(BVH.replace('CHANNELS 6', 'CHANNELS 5'), { name: 'x.bvh' })).toThrow(/"CHANNELS 5" in .* lists 6 channels/);
    expect(() => bvhToTrack(BVH.replace(/\{\n/, '\n'), { name: 'x.bvh' })).toThrow(/expected "\{" after ROOT/);
    expect(() => bvhToTrack(`${BVH.trimEnd()} 0\n`, { name: 'x.bvh' })).toThrow(/a frame line has \d+ values, expected \d+/);
    expect(() => bvhToTrack(`${BVH.trimEnd()}\n${lines[motion + 1]}\n`, { name: 'x.bvh' })).toThrow(/more frame lines than "Frames: 60"/);
    expect(() => bvhToTrack(BVH, { name: 'x.bvh', jointMap: 'mixamo' })).toThrow(/joint map "mixamo" needs joints this file lacks: .*mixamorig:LeftArm/);
    // No preset's names, and no left knee to read off them (bvh-infer-map.test.ts has the rest).
    const renamed = BVH.replaceAll('LowerLeg_L', 'Segment_L');
    expect(() => bvhToTrack(renamed, { name: 'x.bvh' })).toThrow(
      /no joint map fits this skeleton: bandai \(missing LowerLeg_L\).*none could be read off its names and hierarchy: expected one left knee joint .*found none/,
    );
    expect(Object.keys(BVH_JOINT_MAPS)).toEqual(['bandai', 'cmu-bvh', 'mixamo']);
  });
});
