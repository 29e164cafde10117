import { describe, expect, it } from 'vitest';
import {
  BodyError, DEFAULT_ANKLE_HEIGHT, DEFAULT_HEAD_TOP, JOINT_NAMES, LIMB_JOINTS, LIMB_NAMES, PARENTS, RANGE_OF_MOTION,
  SWIVEL_REFERENCES, createBody, defaultBody, standingHeight,
} from '../src/index.js';
import { num, readVectors } from './vectors.js';

interface BodyVectors {
  joints: { name: string; parent: number }[];
  limbs: { name: string; joints: number[] }[];
  default: { offsets: number[][]; ankleHeight: number; headTop: number; height: number };
  rom: Record<string, unknown>[];
  swivelReferences: { n0: number[]; t0: number[]; sign: number }[];
  bodies: { height: number; overrides: Record<string, number | null>; offsets: number[][]; ankleHeight: number; headTop: number; standingHeight: number }[];
  errors: { height: number | string; overrides: Record<string, number | string>; field: string }[];
}

const v = readVectors<BodyVectors>('body.json');

function options(height: number | string, overrides: Record<string, number | string | null>) {
  const o: Record<string, number> = { height: num(height)! };
  for (const [k, x] of Object.entries(overrides)) if (x !== null) o[k] = num(x)!;
  return o as unknown as Parameters<typeof createBody>[0];
}

describe('body model matches tests/vectors/body.json', () => {
  it('has the same joints, parents and limbs', () => {
    expect([...JOINT_NAMES]).toEqual(v.joints.map((j) => j.name));
    expect([...PARENTS]).toEqual(v.joints.map((j) => j.parent));
    expect([...LIMB_NAMES]).toEqual(v.limbs.map((l) => l.name));
    expect(LIMB_JOINTS.map((l) => [...l])).toEqual(v.limbs.map((l) => l.joints));
  });

  it('has the same default body', () => {
    const b = defaultBody();
    expect(Array.from(b.offsets)).toEqual(v.default.offsets.flat());
    expect(DEFAULT_ANKLE_HEIGHT).toBe(v.default.ankleHeight);
    expect(DEFAULT_HEAD_TOP).toBe(v.default.headTop);
    expect(standingHeight(b)).toBeCloseTo(v.default.height, 12);
  });

  it('has the same ranges of motion and swivel references', () => {
    expect(RANGE_OF_MOTION.map((r) => ({ ...r, twistAxis: [...r.twistAxis], twist: [...r.twist], swingAxis: [...r.swingAxis], swing1: [...r.swing1], swing2: [...r.swing2], hingeAxis: [...r.hingeAxis], hinge: [...r.hinge], twistReference: [...r.twistReference] }))).toEqual(v.rom);
    expect(SWIVEL_REFERENCES.map((r) => ({ n0: [...r.n0], t0: [...r.t0], sign: r.sign }))).toEqual(v.swivelReferences);
  });

  it.each(v.bodies.map((b, i) => [i, b] as const))('builds body %i from height and overrides', (_, c) => {
    const b = createBody(options(c.height, c.overrides));
    const want = c.offsets.flat();
    b.offsets.forEach((x, i) => expect(x).toBeCloseTo(want[i]!, 12));
    expect(b.ankleHeight).toBeCloseTo(c.ankleHeight, 12);
    expect(b.headTop).toBeCloseTo(c.headTop, 12);
    expect(standingHeight(b)).toBeCloseTo(c.standingHeight, 12);
  });

  it.each(v.errors.map((e) => [e.field, e] as const))('rejects a bad %s by name', (field, e) => {
    expect(() => createBody(options(e.height, e.overrides))).toThrowError(BodyError);
    try {
      createBody(options(e.height, e.overrides));
    } catch (err) {
      expect((err as BodyError).field).toBe(field);
      expect((err as Error).message).toMatch(new RegExp(`createBody: ${field} must be a finite positive length`));
    }
  });
});
