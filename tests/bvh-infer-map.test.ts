/**
 * The joint map read off a BVH skeleton's names and hierarchy (src/avatar/bvh-infer-map.ts):
 * the Python importer's rule on the shared vectors (tests/vectors/bvh-joint-maps.json, written by
 * training/tests/test_mocap_infer_map.py), and bvhToTrack on the Bandai fixture renamed as SMPL
 * names its joints (no preset fits): the same track as through the preset, the right hand's
 * half-turn roll measured from the clip.
 */
import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { INFERRED, UnreadableSkeletonError, inferJointMap, nameWords } from '../src/avatar/bvh-infer-map.js';
import { bvhToTrack } from '../src/avatar/bvh-track.js';

interface Case {
  name: string;
  names: string[];
  parents: number[];
  offsets: [number, number, number][];
  map: Record<string, unknown> | null;
  error: string | null;
}
const VECTORS = JSON.parse(readFileSync(new URL('./vectors/bvh-joint-maps.json', import.meta.url), 'utf8')) as { cases: Case[] };
const FIXTURES = new URL('../training/tests/fixtures/mocap/', import.meta.url);
const BANDAI = readFileSync(new URL('bandai_walk_normal_001_60f.bvh', FIXTURES), 'utf8');
const DAZ = readFileSync(new URL('cmu_daz_10_04_60f.bvh', FIXTURES), 'utf8');
const MB = readFileSync(new URL('cmu_mb_08_01_60f.bvh', FIXTURES), 'utf8');
const DAZ_PYTHON = JSON.parse(readFileSync(new URL('./fixtures/tracks/cmu_daz_10_04_60f.python.track.json', import.meta.url), 'utf8'));
const MB_PYTHON = JSON.parse(readFileSync(new URL('./fixtures/tracks/cmu_mb_08_01_60f.python.track.json', import.meta.url), 'utf8'));

/** The Bandai joints under SMPL's names (as the Python test's SMPL_ON_BANDAI). */
const SMPL_NAMES: Record<string, string> = { Hips: 'Pelvis', Spine: 'Spine2', Chest: 'Spine3' };
for (const [side, s] of [['L', 'L'], ['R', 'R']] as const) {
  Object.assign(SMPL_NAMES, {
    [`Shoulder_${side}`]: `${s}_Collar`,
    [`UpperArm_${side}`]: `${s}_Shoulder`,
    [`LowerArm_${side}`]: `${s}_Elbow`,
    [`Hand_${side}`]: `${s}_Wrist`,
    [`UpperLeg_${side}`]: `${s}_Hip`,
    [`LowerLeg_${side}`]: `${s}_Knee`,
    [`Foot_${side}`]: `${s}_Ankle`,
    [`Toes_${side}`]: `${s}_Foot`,
  });
}
/** The BVH under a new root turned +90 deg about x, which stands its y-up body along z (the Python test's z_up_text). */
function zUp(text: string): string {
  const [head, motion] = text.split('MOTION') as [string, string];
  const body = head.replace('HIERARCHY', '').replace('ROOT ', 'JOINT ');
  const indented = body.replace(/^\n+|\n+$/g, '').split('\n').map((l) => (l.trim() ? `  ${l}` : l)).join('\n');
  const lines = motion.replace(/^\n+|\n+$/g, '').split('\n');
  const frames = lines.map((l, k) => (k >= 2 && l.trim() ? `90 0 0 ${l}` : l));
  return `HIERARCHY\nROOT ZUp\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n${indented}\n}\nMOTION\n${frames.join('\n')}\n`;
}
const renamed = (text: string, names: Record<string, string>) => text.replace(/^(\s*(?:ROOT|JOINT)\s+)(\S+)/gm, (_, head: string, n: string) => head + (names[n] ?? n));

function worstDistance(a: number[], b: number[]): number {
  let m = 0;
  for (let i = 0; i < a.length; i += 3) m = Math.max(m, Math.hypot(a[i]! - b[i]!, a[i + 1]! - b[i + 1]!, a[i + 2]! - b[i + 2]!));
  return m;
}

function worstAngleDeg(a: number[], b: number[]): number {
  let m = 0;
  for (let i = 0; i < a.length; i += 4) {
    const d = Math.abs(a[i]! * b[i]! + a[i + 1]! * b[i + 1]! + a[i + 2]! * b[i + 2]! + a[i + 3]! * b[i + 3]!);
    m = Math.max(m, (2 * Math.acos(Math.min(1, d)) * 180) / Math.PI);
  }
  return m;
}

describe('inferJointMap', () => {
  it('splits names into words as the Python rule does', () => {
    expect(nameWords('mixamorig:LeftUpLeg')).toEqual(['left', 'up', 'leg']);
    expect(nameWords('LHipJoint')).toEqual(['l', 'hip', 'joint']);
    expect(nameWords('upper_arm.L')).toEqual(['upper', 'arm', 'l']);
    expect(nameWords('Bip01 R Forearm')).toEqual(['bip', '01', 'r', 'forearm']);
  });

  it('reads the shared vectors map for map and reason for reason', () => {
    expect(VECTORS.cases.length).toBeGreaterThanOrEqual(19);
    for (const c of VECTORS.cases) {
      const skeleton = { names: c.names, parents: c.parents, offsets: c.offsets };
      if (c.error) {
        let reason = '';
        try {
          inferJointMap(skeleton);
        } catch (e) {
          expect(e).toBeInstanceOf(UnreadableSkeletonError);
          reason = (e as UnreadableSkeletonError).reason;
        }
        expect(reason, c.name).toBe(c.error);
      } else {
        expect(inferJointMap(skeleton), c.name).toEqual(c.map);
      }
    }
  });
});

describe('bvhToTrack without a preset', () => {
  it('converts the Bandai walk under SMPL names as the Bandai preset does', () => {
    const ref = bvhToTrack(BANDAI, { name: 'walk.bvh' });
    const got = bvhToTrack(renamed(BANDAI, SMPL_NAMES), { name: 'walk.bvh' });
    expect(ref.source.name).toMatch(/joint map bandai/);
    expect(got.source.name).toMatch(new RegExp(`joint map ${INFERRED}`));
    for (const side of ['left', 'right'] as const) {
      expect(got[side].positions).toEqual(ref[side].positions);
      // The right hand too: the preset's 180 deg roll, measured from the clip.
      expect(Math.max(...got[side].rotations.map((v, i) => Math.abs(v - ref[side].rotations[i]!)))).toBeLessThan(1e-9);
    }
    expect(got.head.positions).toEqual(ref.head.positions);
    // The head: levelled on the clip either way; the preset's neutral posture differs from none by a constant the levelling takes out.
    expect(worstAngleDeg(got.head.rotations, ref.head.rotations)).toBeLessThan(1);
    expect(got.body.height).toBeCloseTo(ref.body.height, 9);
  });

  it('reads a rig with position channels on the root only as the Python importer does (the CMU MotionBuilder rig)', () => {
    // Its joints below the root keep their offsets: three's BVHLoader gives them position tracks
    // equal to the offset, which the conversion once took off too, folding the skeleton to a point.
    for (const t of [bvhToTrack(MB, { name: 'mb.bvh' }), bvhToTrack(renamed(MB, { LeftArm: 'LeftUpperArm', RightArm: 'RightUpperArm' }), { name: 'mb.bvh' })]) {
      // Within 1 cm: the Python floor sits under its canonical body's rebuilt toes, 8 mm off
      // this rig's (the same 8 mm on both wrists and the head).
      for (const side of ['left', 'right'] as const) {
        expect(worstDistance(t[side].positions, MB_PYTHON[side].positions)).toBeLessThan(0.01);
        expect(worstAngleDeg(t[side].rotations, MB_PYTHON[side].rotations)).toBeLessThan(0.2);
      }
      expect(worstDistance(t.head.positions, MB_PYTHON.head.positions)).toBeLessThan(0.015);
      // The heights are measured differently (here from the head's height, which on this rig's
      // short spine stands 1.29 m high; there from the canonical body): 1.424 against 1.485 m.
      expect(Math.abs(t.body.height - MB_PYTHON.body.height)).toBeLessThan(0.08);
    }
  });

  it('reads a z-up source as z-up: the same track as the y-up file', () => {
    for (const text of [MB, BANDAI]) {
      const ref = bvhToTrack(text, { name: 'y.bvh' });
      const got = bvhToTrack(zUp(text), { name: 'z.bvh' });
      for (const k of ['head', 'left', 'right'] as const) {
        expect(worstDistance(got[k].positions, ref[k].positions)).toBeLessThan(1e-6);
        // (a quaternion or its negative; the angle's own rounding is about 0.05 deg)
        expect(worstAngleDeg(got[k].rotations, ref[k].rotations)).toBeLessThan(0.1);
      }
    }
    const flipped = zUp(MB).replace(/^90 0 0 /gm, '180 0 0 ');
    expect(() => bvhToTrack(flipped, { name: 'down.bvh' })).toThrow(/down\.bvh: the body stands upright along -y in 100 % of its frames and never along y or z/);
  });

  it('reads joint names with spaces whole (3ds Max Biped style), and refuses two joints of one name', () => {
    const biped: Record<string, string> = { Hips: 'Bip01 Pelvis', LowerBack: 'Bip01 Spine', Spine: 'Bip01 Spine1', Spine1: 'Bip01 Spine2', Neck: 'Bip01 Neck', Neck1: 'Bip01 Neck1', Head: 'Bip01 Head' };
    for (const [side, s] of [['Left', 'L'], ['Right', 'R']] as const) {
      Object.assign(biped, {
        [`${s}HipJoint`]: `Bip01 ${s} HipJoint`,
        [`${side}UpLeg`]: `Bip01 ${s} Thigh`,
        [`${side}Leg`]: `Bip01 ${s} Calf`,
        [`${side}Foot`]: `Bip01 ${s} Foot`,
        [`${side}ToeBase`]: `Bip01 ${s} Toe0`,
        [`${side}Shoulder`]: `Bip01 ${s} Clavicle`,
        [`${side}Arm`]: `Bip01 ${s} UpperArm`,
        [`${side}ForeArm`]: `Bip01 ${s} Forearm`,
        [`${side}Hand`]: `Bip01 ${s} Hand`,
        [`${side}FingerBase`]: `Bip01 ${s} Finger0`,
        [`${side}HandIndex1`]: `Bip01 ${s} Finger01`,
        [`${s}Thumb`]: `Bip01 ${s} Finger1`,
      });
    }
    const ref = bvhToTrack(MB, { name: 'mb.bvh' });
    const got = bvhToTrack(renamed(MB, biped), { name: 'biped.bvh' });
    expect(ref.source.name).toMatch(/joint map cmu-bvh/);
    expect(got.source.name).toMatch(/joint map inferred/);
    for (const k of ['head', 'left', 'right'] as const) {
      expect(got[k].positions).toEqual(ref[k].positions);
      expect(got[k].rotations).toEqual(ref[k].rotations);
    }
    expect(() => bvhToTrack(renamed(MB, { LeftHandIndex1: 'LThumb' }), { name: 'twice.bvh' })).toThrow(/twice\.bvh: two joints are named "LThumb"/);
  });

  it('converts the Daz-rig clip, which no TypeScript preset has (its toes an End Site), as the Python importer does with its preset', () => {
    const t = bvhToTrack(DAZ, { name: 'daz.bvh' });
    expect(t.source.name).toMatch(/joint map inferred/);
    // Measured: trackers within 1e-6 m, rotations within 0.13 deg (the angle's own rounding), heights 3 mm apart.
    for (const k of ['head', 'left', 'right'] as const) {
      expect(worstDistance(t[k].positions, DAZ_PYTHON[k].positions)).toBeLessThan(1e-5);
      expect(worstAngleDeg(t[k].rotations, DAZ_PYTHON[k].rotations)).toBeLessThan(0.3);
    }
    expect(Math.abs(t.body.height - DAZ_PYTHON.body.height)).toBeLessThan(0.01);
  });

  it('drops a leading reference pose (the T-pose frame of the CMU conversions) as the Python importer does, and keeps a clip that starts with its motion whole', () => {
    for (const [text, python] of [[DAZ, DAZ_PYTHON], [MB, MB_PYTHON]] as const) {
      const t = bvhToTrack(text, { name: 'ref.bvh' });
      expect(t.frames).toBe(59);
      expect(python.frames).toBe(59);
      // No jump into the motion left: the first step as slow as the clip's others (under 7.5 m/s).
      for (const k of ['head', 'left', 'right'] as const) {
        const p = t[k].positions;
        expect(Math.hypot(p[3]! - p[0]!, p[4]! - p[1]!, p[5]! - p[2]!) * t.fps!).toBeLessThan(7.5);
      }
    }
    expect(bvhToTrack(BANDAI, { name: 'bandai.bvh' }).frames).toBe(60);
  });
});
