import { readFileSync } from 'node:fs';
import { Vector3 } from 'three';
import { beforeAll, describe, expect, it } from 'vitest';
// @ts-expect-error: a plain ES module script (no types)
import { buildAvatarFixtures } from '../scripts/build-avatar-fixtures.mjs';
import { DEFAULT_OFFSETS, JOINT_NAMES, parseTrack, standingHeight, type JointName } from '../src/index.js';
import { HumanoidAvatar, loadAvatar } from '../src/avatar/humanoid-avatar.js';
import { AvatarLoadError } from '../src/avatar/manikin-avatar.js';
import { createManikin } from '../src/runtime/manikin.js';
import { trackBody, trackFrames } from '../src/tracks/track-frames.js';

const GLB = new URL('../public/avatar/manikin-avatar.glb', import.meta.url);
const walk = parseTrack(readFileSync(new URL('../public/tracks/02_01.track.json', import.meta.url), 'utf8'));
let files: { vrm1: string; vrm0: string; mixamo: string };

const bytes = (path: string | URL) => {
  const b = readFileSync(path);
  return b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength) as ArrayBuffer;
};

beforeAll(() => {
  files = buildAvatarFixtures();
});

/** Every mapped bone of `avatar` on the joint the runtime solved, frame by frame (worst distance, m). */
async function drive(avatar: HumanoidAvatar, height: number): Promise<{ wrist: number; any: number }> {
  const body = avatar.fitTo(height);
  const m = await createManikin({ model: new URL('../public/models/manikin-s.onnx', import.meta.url), solver: new URL('../src/ik/wasm-ik.wasm', import.meta.url), body });
  const solved = await m.solveFrames(trackFrames(walk).slice(0, 120));
  await m.dispose();
  let wrist = 0;
  let any = 0;
  const v = new Vector3();
  for (let i = 0; i < solved.frames; i += 7) {
    avatar.applyPose({ rootPosition: solved.rootPositions.subarray(3 * i, 3 * i + 3), localRotations: solved.localRotations.subarray(88 * i, 88 * i + 88) });
    avatar.updateMatrixWorld(true);
    JOINT_NAMES.forEach((name: JointName, j) => {
      const bone = avatar.bone(name);
      if (!bone) return;
      bone.getWorldPosition(v);
      const d = v.distanceTo(new Vector3().fromArray(solved.worldPositions, 66 * i + 3 * j));
      any = Math.max(any, d);
      if (name.endsWith('wrist')) wrist = Math.max(wrist, d);
    });
  }
  return { wrist, any };
}

describe('loadAvatar', () => {
  it.each([
    ['vrm1', 'vrm-1'],
    ['vrm0', 'vrm-0'],
    ['mixamo', 'mixamo'],
  ] as const)('loads the %s fixture, measures its body and drives its hand bones onto the solved wrists', async (which, kind) => {
    const avatar = await loadAvatar(bytes(files[which]));
    expect(avatar.kind).toBe(kind);
    expect(avatar.vrm !== null).toBe(kind.startsWith('vrm'));
    // Built from the CC0 avatar, whose rig is the default body: the same proportions come back
    // (the Mixamo file's A-pose turned back to the T-pose, its centimetres as metres).
    const own = avatar.ownBody.offsets;
    for (let k = 0; k < own.length; k++) expect(Math.abs(own[k]! - DEFAULT_OFFSETS.flat()[k]!)).toBeLessThan(2e-3);
    expect(standingHeight(avatar.ownBody)).toBeGreaterThan(1.5);
    expect(standingHeight(avatar.ownBody)).toBeLessThan(1.9);
    // Fitted to the track's person: every bone on its joint, the hands within 1 cm (in fact ~1e-6 m).
    const r = await drive(avatar, standingHeight(trackBody(walk)));
    expect(r.wrist).toBeLessThan(0.01);
    expect(r.any).toBeLessThan(0.01);
  });

  it('finds this project\'s own avatar by its bone names', async () => {
    const avatar = await loadAvatar(bytes(GLB));
    expect(avatar.kind).toBe('manikin');
    const r = await drive(avatar, 1.62);
    expect(r.wrist).toBeLessThan(1e-4);
  });

  it('drives a rig without an upper chest: its chest bone carries spine3, the arms still on the solved joints', async () => {
    const { GLTFLoader } = await import('three/examples/jsm/loaders/GLTFLoader.js');
    const scene = (await new GLTFLoader().parseAsync(bytes(GLB), '')).scene;
    const map: Record<string, string> = Object.fromEntries(JOINT_NAMES.map((n) => [n, n]));
    delete map.spine3;
    const avatar = HumanoidAvatar.fromScene(scene, map);
    expect(avatar.kind).toBe('custom');
    expect(avatar.bone('spine3')).toBeNull();
    // The neck and collars hang from the chest in the measured body (spine3's offset is zero).
    expect(Array.from(avatar.ownBody.offsets.subarray(27, 30))).toEqual([0, 0, 0]);
    const r = await drive(avatar, 1.7);
    expect(r.wrist).toBeLessThan(0.01);
    expect(r.any).toBeLessThan(0.01);
  });

  it('fits the avatar uniformly to a height and keeps its proportions', async () => {
    const avatar = await loadAvatar(bytes(files.vrm1));
    const own = standingHeight(avatar.ownBody);
    const body = avatar.fitTo(1.9);
    expect(standingHeight(body)).toBeCloseTo(1.9, 9);
    expect(avatar.scale.x).toBeCloseTo(1.9 / own, 9);
    expect(body.offsets[3 * 18]! / body.offsets[3 * 9 + 1]!).toBeCloseTo(avatar.ownBody.offsets[3 * 18]! / avatar.ownBody.offsets[3 * 9 + 1]!, 9);
    expect(() => avatar.fitTo(-1)).toThrow(RangeError);
  });

  it('refuses a damaged VRM with an AvatarLoadError, whatever the damage (cut short, bytes flipped)', async () => {
    const good = new Uint8Array(readFileSync(files.vrm1));
    let seed = 7;
    const next = () => (seed = (seed * 1103515245 + 12345) % 2147483648) / 2147483648;
    const damaged: [Uint8Array, boolean][] = [];
    // Cut short: always refused.
    for (const cut of [12, 20, 100, 2000, good.length >> 1, good.length - 3]) damaged.push([good.slice(0, cut), true]);
    // Bytes flipped in the JSON chunk (the document, the VRM extension): refused, unless a flip
    // lands where it changes nothing the loader reads (then it loads).
    for (let k = 0; k < 6; k++) {
      const b = good.slice();
      for (let i = 0; i < 8; i++) b[20 + Math.floor(next() * 3000)] = Math.floor(next() * 256);
      damaged.push([b, false]);
    }
    let refused = 0;
    for (const [b, mustFail] of damaged) {
      const r = await loadAvatar(b.slice().buffer).then(() => 'loaded', (e: Error) => e);
      if (r === 'loaded') {
        expect(mustFail).toBe(false);
        continue;
      }
      refused++;
      expect(r).toBeInstanceOf(AvatarLoadError);
      expect((r as Error).message).toMatch(/^manikin avatar <\d+ bytes>: (is not a loadable glTF|is not a humanoid avatar this can drive) \(.+\)$/s);
    }
    expect(refused).toBeGreaterThanOrEqual(6);
  });

  it('refuses what it cannot drive, naming the file and the cause', async () => {
    await expect(loadAvatar(new ArrayBuffer(8))).rejects.toThrow(AvatarLoadError);
    await expect(loadAvatar(new ArrayBuffer(8))).rejects.toThrow(/not a loadable glTF/);
    await expect(loadAvatar(new URL('file:///nonexistent/avatar.vrm'))).rejects.toThrow(/could not be read/);
    // A glTF whose bones have unknown names: the error lists some and says to pass a map.
    const renamed = Buffer.from(readFileSync(files.mixamo));
    for (let at = renamed.indexOf('mixamorig:'); at >= 0; at = renamed.indexOf('mixamorig:', at)) renamed.write('rigbone00-', at, 'latin1');
    await expect(loadAvatar(new Uint8Array(renamed).buffer)).rejects.toThrow(/no known humanoid bone names.*rigbone00-Hips.*Pass a bone map/);
  });
});
