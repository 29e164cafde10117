/**
 * The body: per-joint rest offsets (T-pose, y up, facing +z, metres) of a person, built from a
 * height and optional segment lengths. The default adult is read off the CC0 MakeHuman
 * "game_engine" rig (docs/body-model.md). Same numbers and rules as `wasm-ik/src/body.rs`.
 */
import { vec3 } from 'gl-matrix';
import { JOINT_COUNT, Joint, PARENTS } from './skeleton.js';
import type { Vec3Tuple } from './range-of-motion.js';

/** Rest offset of each joint from its parent (parent frame = world frame in the T-pose). */
export const DEFAULT_OFFSETS: readonly Vec3Tuple[] = Object.freeze([
  [0.0, 0.0, 0.0],
  [0.1014, -0.0081, -0.0083],
  [-0.1014, -0.0081, -0.0083],
  [0.0, 0.0798, -0.0387],
  [0.0, -0.3944, 0.0],
  [0.0, -0.3944, 0.0],
  [0.0, 0.0663, 0.0154],
  [0.0, -0.4076, 0.0],
  [0.0, -0.4076, 0.0],
  [0.0, 0.0751, 0.0017],
  [0.0054, -0.0602, 0.1168],
  [-0.0054, -0.0602, 0.1168],
  [0.0, 0.3189, 0.0135],
  [0.0227, 0.2477, 0.03],
  [-0.0227, 0.2477, 0.03],
  [0.0, 0.1008, 0.0392],
  [0.1473, -0.0227, -0.0023],
  [-0.1473, -0.0227, -0.0023],
  [0.2421, 0.0, 0.0],
  [-0.2421, 0.0, 0.0],
  [0.2386, 0.0, 0.0],
  [-0.2386, 0.0, 0.0],
] as const);
/** Sole to ankle joint, metres. */
export const DEFAULT_ANKLE_HEIGHT = 0.0682;
/** Head joint to the top of the head, metres. */
export const DEFAULT_HEAD_TOP = 0.1523;

export interface Body {
  /** 22 x 3 rest offsets, joint-major, metres. */
  readonly offsets: Float64Array;
  readonly ankleHeight: number;
  readonly headTop: number;
}

export interface BodyOptions {
  /** Standing height, sole to the top of the head, metres. */
  height: number;
  /** Shoulder to elbow. */
  upperArm?: number;
  /** Elbow to wrist. */
  forearm?: number;
  /** Hip to knee. */
  thigh?: number;
  /** Knee to ankle. */
  shank?: number;
  /** Pelvis to neck along the spine (spine1 + spine2 + spine3 + neck offsets). */
  torso?: number;
}

export type BodyField = 'height' | 'upperArm' | 'forearm' | 'thigh' | 'shank' | 'torso';

export class BodyError extends Error {
  override readonly name = 'BodyError';
  constructor(readonly field: BodyField, value: unknown) {
    super(`createBody: ${field} must be a finite positive length in metres, got ${String(value)}`);
  }
}

const TORSO_CHAIN = [Joint.spine1, Joint.spine2, Joint.spine3, Joint.neck] as const;
const TORSO_SCALED = [...TORSO_CHAIN, Joint.left_collar, Joint.right_collar] as const;

const scratch = vec3.create();
function offsetView(b: Body, j: number): Float64Array {
  return b.offsets.subarray(3 * j, 3 * j + 3);
}

export function defaultBody(): Body {
  return { offsets: Float64Array.from(DEFAULT_OFFSETS.flat()), ankleHeight: DEFAULT_ANKLE_HEIGHT, headTop: DEFAULT_HEAD_TOP };
}

/** Sole to the top of the head in the rest pose. */
export function standingHeight(b: Body): number {
  let top = b.headTop;
  for (let j = Joint.head; j > 0; j = PARENTS[j]!) top += b.offsets[3 * j + 1]!;
  let sole = -b.ankleHeight;
  for (let j = Joint.left_ankle; j > 0; j = PARENTS[j]!) sole += b.offsets[3 * j + 1]!;
  return top - sole;
}

export function torsoLength(b: Body): number {
  return TORSO_CHAIN.reduce((s, j) => s + vec3.length(offsetView(b, j) as unknown as vec3), 0);
}

function isLength(v: unknown): v is number {
  return typeof v === 'number' && Number.isFinite(v) && v > 0;
}

/**
 * The default body scaled uniformly to `height`, then with any given segment set to its length
 * (both sides). The resulting standing height follows from the overrides: see `standingHeight`.
 */
export function createBody(options: BodyOptions): Body {
  const { height } = options;
  if (!isLength(height)) throw new BodyError('height', height);
  const fields = ['upperArm', 'forearm', 'thigh', 'shank', 'torso'] as const;
  for (const f of fields) {
    const v = options[f];
    if (v !== undefined && !isLength(v)) throw new BodyError(f, v);
  }
  const base = defaultBody();
  const s = height / standingHeight(base);
  const offsets = base.offsets.map((x) => x * s);
  const body: Body = { offsets, ankleHeight: base.ankleHeight * s, headTop: base.headTop * s };
  const setLength = (joints: readonly number[], len: number | undefined) => {
    if (len === undefined) return;
    for (const j of joints) {
      const o = offsetView(body, j) as unknown as vec3;
      vec3.scale(o, vec3.normalize(scratch, o), len);
    }
  };
  setLength([Joint.left_elbow, Joint.right_elbow], options.upperArm);
  setLength([Joint.left_wrist, Joint.right_wrist], options.forearm);
  setLength([Joint.left_knee, Joint.right_knee], options.thigh);
  setLength([Joint.left_ankle, Joint.right_ankle], options.shank);
  if (options.torso !== undefined) {
    const k = options.torso / torsoLength(body);
    for (const j of TORSO_SCALED) {
      const o = offsetView(body, j) as unknown as vec3;
      vec3.scale(o, o, k);
    }
  }
  return body;
}

if (DEFAULT_OFFSETS.length !== JOINT_COUNT) throw new Error('body-model: offsets do not cover every joint');
