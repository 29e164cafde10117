/**
 * Degrees of freedom and range of motion of every joint (degrees, relative to the T-pose), and
 * each limb's swivel reference. Same numbers as `wasm-ik/src/body.rs`; sources and the meaning
 * of every axis in docs/body-model.md, the swivel convention in docs/swivel.md.
 */
import { JOINT_COUNT } from './skeleton.js';

export type Vec3Tuple = readonly [number, number, number];
export type Range = readonly [number, number];

/** free: the root; ball: twist + 2-DoF swing; hinge: 1 DoF (+ the forearm twist); swing: 2 DoF. */
export type JointKind = 'free' | 'ball' | 'hinge' | 'swing';

export interface JointRom {
  readonly kind: JointKind;
  /** Twist is about this bone axis (parent frame at rest). */
  readonly twistAxis: Vec3Tuple;
  readonly twist: Range;
  /** First swing axis (perpendicular to the bone); the second is twistAxis x swingAxis. */
  readonly swingAxis: Vec3Tuple;
  readonly swing1: Range;
  readonly swing2: Range;
  readonly hingeAxis: Vec3Tuple;
  readonly hinge: Range;
  /** Whether the limb solver enforces this joint's range. */
  readonly enforced: boolean;
  /**
   * The orientation (x, y, z, w) the twist is measured from: the twist of `rotation *
   * reference^-1` about `reference * twistAxis`. The identity but for the hips (docs/body-model.md).
   */
  readonly twistReference: readonly [number, number, number, number];
}

const Z3: Vec3Tuple = [0, 0, 0];
const Z2: Range = [0, 0];
const X: Vec3Tuple = [1, 0, 0];
const NX: Vec3Tuple = [-1, 0, 0];
const Y: Vec3Tuple = [0, 1, 0];
const NY: Vec3Tuple = [0, -1, 0];
const Z: Vec3Tuple = [0, 0, 1];
const NZ: Vec3Tuple = [0, 0, -1];
const IDENTITY = [0, 0, 0, 1] as const;
/** The hips' twist reference: 60 degrees of flexion about -x (wasm-ik body::HIP_TWIST_REFERENCE). */
export const HIP_TWIST_REFERENCE = [-0.5, 0, 0, 0.8660254037844386] as const;

const ball = (twistAxis: Vec3Tuple, twist: Range, swingAxis: Vec3Tuple, swing1: Range, swing2: Range, enforced: boolean): JointRom => ({
  kind: 'ball', twistAxis, twist, swingAxis, swing1, swing2, hingeAxis: Z3, hinge: Z2, enforced, twistReference: IDENTITY,
});
const hinge = (twistAxis: Vec3Tuple, twist: Range, hingeAxis: Vec3Tuple, range: Range, enforced = true): JointRom => ({
  kind: 'hinge', twistAxis, twist, swingAxis: Z3, swing1: Z2, swing2: Z2, hingeAxis, hinge: range, enforced, twistReference: IDENTITY,
});
const swing = (twistAxis: Vec3Tuple, swingAxis: Vec3Tuple, swing1: Range, swing2: Range): JointRom => ({
  kind: 'swing', twistAxis, twist: Z2, swingAxis, swing1, swing2, hingeAxis: Z3, hinge: Z2, enforced: true, twistReference: IDENTITY,
});

/** Range of motion per joint, SMPL order. */
export const RANGE_OF_MOTION: readonly JointRom[] = Object.freeze([
  { kind: 'free', twistAxis: Y, twist: Z2, swingAxis: Z3, swing1: Z2, swing2: Z2, hingeAxis: Z3, hinge: Z2, enforced: false, twistReference: IDENTITY },
  // Hips: internal rotation to 45 degrees, external to 60, from HIP_TWIST_REFERENCE.
  { ...ball(NY, [-60, 45], X, [-120, 30], [-30, 50], false), twistReference: HIP_TWIST_REFERENCE }, // left_hip
  { ...ball(NY, [-45, 60], X, [-120, 30], [-50, 30], false), twistReference: HIP_TWIST_REFERENCE }, // right_hip
  ball(Y, [-20, 20], X, [-40, 60], [-20, 20], false), // spine1
  hinge(NY, Z2, X, [0, 150]), // left_knee
  hinge(NY, Z2, X, [0, 150]), // right_knee
  ball(Y, [-35, 35], X, [-30, 50], [-30, 30], false), // spine2
  ball(NY, [-45, 45], X, [-45, 40], [-20, 20], true), // left_ankle
  ball(NY, [-45, 45], X, [-45, 40], [-20, 20], true), // right_ankle
  ball(Y, [-20, 20], X, [-30, 30], [-20, 20], false), // spine3
  hinge(Z, Z2, X, [-30, 30], false), // left_foot (toes)
  hinge(Z, Z2, X, [-30, 30], false), // right_foot (toes)
  ball(Y, [-50, 50], X, [-35, 50], [-30, 30], false), // neck
  ball(X, [-35, 35], Z, [-10, 45], [-30, 30], false), // left_collar
  ball(NX, [-35, 35], Z, [-45, 10], [-30, 30], false), // right_collar
  ball(Y, [-40, 40], X, [-35, 25], [-20, 20], false), // head
  ball(X, [-90, 90], Z, [-180, 180], [-180, 180], true), // left_shoulder
  ball(NX, [-90, 90], Z, [-180, 180], [-180, 180], true), // right_shoulder
  hinge(X, [-80, 80], NY, [0, 150]), // left_elbow (twist: forearm pronation/supination)
  hinge(NX, [-80, 80], Y, [0, 150]), // right_elbow
  swing(X, NZ, [-70, 70], [-25, 35]), // left_wrist
  swing(NX, Z, [-70, 70], [-35, 25]), // right_wrist
]);

if (RANGE_OF_MOTION.length !== JOINT_COUNT) throw new Error('range-of-motion: table does not cover every joint');

export interface SwivelReference {
  /** Limb axis at the centre of the limb's range, in the frame of the limb base's parent. */
  readonly n0: Vec3Tuple;
  /** Where swivel 0 puts the elbow or knee when the limb points along n0. */
  readonly t0: Vec3Tuple;
  /** +1 or -1 so that a positive swivel moves the elbow or knee away from the body on both sides. */
  readonly sign: 1 | -1;
}

/** Swivel references in limb order (left arm, right arm, left leg, right leg). */
export const SWIVEL_REFERENCES: readonly SwivelReference[] = Object.freeze([
  { n0: [0.5, 0, 0.85], t0: [0, -1, 0], sign: 1 },
  { n0: [-0.5, 0, 0.85], t0: [0, -1, 0], sign: -1 },
  { n0: [0, -1, 0], t0: [0, 0, 1], sign: -1 },
  { n0: [0, -1, 0], t0: [0, 0, 1], sign: 1 },
]);
