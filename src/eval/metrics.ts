/**
 * Evaluation metrics (defined in docs/model.md, Evaluation), the TypeScript twin of
 * `training/manikin_train/metrics.py`: same definitions, same units, per sequence, averaged per
 * sequence and then over sequences (`summarize`). Positions are frame-major (T x 22 x 3, metres).
 */
import { quat, vec3 } from 'gl-matrix';
import { JOINT_COUNT, Joint, LIMB_JOINTS } from '../body/skeleton.js';
import { SPEC } from '../ik/abi.js';
import type { LimbSolver } from '../ik/limb-solver.js';

export const UPPER = [0, 3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21] as const;
export const LOWER = [1, 2, 4, 5, 7, 8, 10, 11] as const;
export const HANDS = [20, 21] as const;
export const FEET = [7, 8, 10, 11] as const;
const MIDS = [Joint.left_elbow, Joint.right_elbow, Joint.left_knee, Joint.right_knee] as const;
const TOES = [Joint.left_foot, Joint.right_foot] as const;
export const HINGE_TOLERANCE_DEG = 1.0;
export const ROM_SLACK_DEG = 0.5;
export const POP_THRESHOLD_M = 0.05;
export const METRIC_NAMES = ['MPJPE', 'U-PE', 'L-PE', 'H-PE', 'F-PE', 'MPJVE', 'Jitter', 'GP', 'FootSkate', 'ROMViolationPct', 'Pops'] as const;
export type MetricName = (typeof METRIC_NAMES)[number];
export type Metrics = Record<MetricName, number>;
export interface SequenceMetrics extends Metrics {
  frames: number;
}

function dist(a: ArrayLike<number>, ai: number, b: ArrayLike<number>, bi: number): number {
  return Math.hypot(a[ai]! - b[bi]!, a[ai + 1]! - b[bi + 1]!, a[ai + 2]! - b[bi + 2]!);
}

/**
 * Per frame, whether a limb joint leaves its range (the solver's enforced ranges plus
 * ROM_SLACK_DEG, elbows and knees off their hinge by more than HINGE_TOLERANCE_DEG). The solver
 * must hold the body of the sequence (setBody).
 */
export function romViolations(solver: LimbSolver, localRotations: ArrayLike<number>, frames: number): Uint8Array {
  const out = new Uint8Array(frames);
  const slack = (ROM_SLACK_DEG * Math.PI) / 180;
  const angles = new Float64Array(5);
  const q = [quat.create(), quat.create(), quat.create()];
  const rest = quat.create();
  const axisQ = quat.create();
  const spec = new Float64Array(SPEC.LEN);
  for (let l = 0; l < 4; l++) {
    solver.limbSpec(l, spec);
    const hinge = vec3.normalize(vec3.create(), vec3.fromValues(spec[6]!, spec[7]!, spec[8]!));
    const o2n = vec3.normalize(vec3.create(), vec3.fromValues(spec[3]!, spec[4]!, spec[5]!));
    const reach = solver.reach(l);
    const twistAtMid = spec[29] !== 0;
    const ranges = [
      [spec[11]!, spec[12]!],
      [reach.minFlexion, reach.maxFlexion],
      [spec[13]!, spec[14]!],
      [spec[18]!, spec[19]!],
      [spec[20]!, spec[21]!],
    ] as const;
    const joints = LIMB_JOINTS[l]!;
    for (let t = 0; t < frames; t++) {
      for (let k = 0; k < 3; k++) {
        const at = 4 * (JOINT_COUNT * t + joints[k]!);
        quat.set(q[k]!, localRotations[at]!, localRotations[at + 1]!, localRotations[at + 2]!, localRotations[at + 3]!);
        quat.normalize(q[k]!, q[k]!);
      }
      solver.jointAngles(l, q[0]!, q[1]!, q[2]!, angles);
      let bad = false;
      for (let k = 0; k < 5; k++) if (angles[k]! < ranges[k]![0] - slack || angles[k]! > ranges[k]![1] + slack) bad = true;
      // The mid joint must be a hinge (plus, for arms, the forearm twist).
      quat.setAxisAngle(axisQ, hinge, -angles[1]!);
      quat.multiply(rest, axisQ, q[1]!);
      if (twistAtMid) {
        const y = rest[0]! * o2n[0]! + rest[1]! * o2n[1]! + rest[2]! * o2n[2]!;
        const w = rest[3]!;
        const tw = Math.abs(y) < 1e-300 && Math.abs(w) < 1e-300 ? 0 : 2 * Math.atan2(y, w);
        quat.setAxisAngle(axisQ, o2n, -tw);
        quat.multiply(rest, axisQ, rest);
      }
      const offAxis = 2 * Math.acos(Math.min(1, Math.abs(rest[3]!)));
      if (offAxis > (HINGE_TOLERANCE_DEG * Math.PI) / 180) bad = true;
      if (bad) out[t] = 1;
    }
  }
  return out;
}

/** One frame's position errors in metres: the mean joint distance over all joints and over each group (UPPER, LOWER, HANDS, FEET). */
export interface FrameErrors {
  /** MPJPE: all 22 joints. */
  mpjpe: number;
  /** U-PE. */
  upperPe: number;
  /** L-PE. */
  lowerPe: number;
  /** H-PE: the two wrists (HANDS). */
  handPe: number;
  /** F-PE. */
  footPe: number;
}

/** Each joint's groups, as bits: 1 UPPER, 2 LOWER, 4 HANDS, 8 FEET. */
const GROUPS = (() => {
  const g = new Uint8Array(JOINT_COUNT);
  [UPPER, LOWER, HANDS, FEET].forEach((joints, b) => {
    for (const j of joints) g[j]! |= 1 << b;
  });
  return g;
})();

/**
 * The position errors of `frame` of a frame-major motion against the ground truth (both T x 22 x
 * 3, metres): the per-frame terms of sequenceMetrics' MPJPE, U-PE, L-PE, H-PE and F-PE (its values
 * are their means over the frames, in cm). Writes `out` where given.
 */
export function frameErrors(pred: ArrayLike<number>, gt: ArrayLike<number>, frame: number, out: FrameErrors = { mpjpe: 0, upperPe: 0, lowerPe: 0, handPe: 0, footPe: 0 }): FrameErrors {
  const J = JOINT_COUNT;
  let all = 0, up = 0, low = 0, hand = 0, foot = 0;
  for (let j = 0; j < J; j++) {
    const e = dist(pred, 3 * (J * frame + j), gt, 3 * (J * frame + j));
    const g = GROUPS[j]!;
    all += e;
    if (g & 1) up += e;
    if (g & 2) low += e;
    if (g & 4) hand += e;
    if (g & 8) foot += e;
  }
  out.mpjpe = all / J;
  out.upperPe = up / UPPER.length;
  out.lowerPe = low / LOWER.length;
  out.handPe = hand / HANDS.length;
  out.footPe = foot / FEET.length;
  return out;
}

/** Metrics of one sequence (see metrics.py). `violations` from romViolations, or null. */
export function sequenceMetrics(pred: ArrayLike<number>, gt: ArrayLike<number>, frames: number, fps: number, contacts: ArrayLike<boolean | number>, violations: Uint8Array | null, floor = 0): SequenceMetrics {
  const J = JOINT_COUNT;
  let all = 0, up = 0, low = 0, hand = 0, foot = 0;
  let f: FrameErrors | undefined;
  for (let t = 0; t < frames; t++) {
    f = frameErrors(pred, gt, t, f);
    all += f.mpjpe;
    up += f.upperPe;
    low += f.lowerPe;
    hand += f.handPe;
    foot += f.footPe;
  }
  const m: SequenceMetrics = {
    MPJPE: (100 * all) / frames,
    'U-PE': (100 * up) / frames,
    'L-PE': (100 * low) / frames,
    'H-PE': (100 * hand) / frames,
    'F-PE': (100 * foot) / frames,
    MPJVE: 0, Jitter: 0, GP: 0, FootSkate: 0, ROMViolationPct: 0, Pops: 0, frames,
  };
  if (frames > 1) {
    let v = 0, pops = 0, skate = 0, planted = 0;
    for (let t = 1; t < frames; t++) {
      for (let j = 0; j < J; j++) {
        const a = 3 * (J * t + j), b = 3 * (J * (t - 1) + j);
        let d2 = 0;
        for (let k = 0; k < 3; k++) {
          const d = (pred[a + k]! - pred[b + k]!) - (gt[a + k]! - gt[b + k]!);
          d2 += d * d;
        }
        v += Math.sqrt(d2) * fps * 100;
      }
      let pop = false;
      for (const j of MIDS) {
        const sp = dist(pred, 3 * (J * t + j), pred, 3 * (J * (t - 1) + j));
        const sg = dist(gt, 3 * (J * t + j), gt, 3 * (J * (t - 1) + j));
        if (sp - sg > POP_THRESHOLD_M) pop = true;
      }
      if (pop) pops++;
      for (let s = 0; s < 2; s++) {
        if (!contacts[2 * t + s]) continue;
        const a = 3 * (J * t + TOES[s]!), b = 3 * (J * (t - 1) + TOES[s]!);
        skate += Math.hypot(pred[a]! - pred[b]!, pred[a + 2]! - pred[b + 2]!) * fps * 100;
        planted++;
      }
    }
    m.MPJVE = v / ((frames - 1) * J);
    m.Pops = pops;
    m.FootSkate = planted ? skate / planted : 0;
  }
  if (frames > 3) {
    let jit = 0;
    for (let t = 0; t + 3 < frames; t++) {
      for (let j = 0; j < J; j++) {
        let d2 = 0;
        for (let k = 0; k < 3; k++) {
          const p = (i: number) => pred[3 * (J * (t + i) + j) + k]!;
          const d = p(3) - 3 * p(2) + 3 * p(1) - p(0);
          d2 += d * d;
        }
        jit += Math.sqrt(d2);
      }
    }
    m.Jitter = ((jit / ((frames - 3) * J)) * fps ** 3) / 100;
  }
  let gp = 0;
  for (let t = 0; t < frames; t++) {
    let lowest = Infinity;
    for (const j of FEET) lowest = Math.min(lowest, pred[3 * (J * t + j) + 1]!);
    gp += Math.max(0, floor - lowest);
  }
  m.GP = (100 * gp) / frames;
  if (violations) m.ROMViolationPct = (100 * violations.reduce((a, x) => a + x, 0)) / frames;
  return m;
}

/** Mean over sequences; Pops as frames per 100,000 frame steps over all sequences. */
export function summarize(seqs: readonly SequenceMetrics[]): Metrics {
  const out = {} as Metrics;
  for (const k of METRIC_NAMES) out[k] = seqs.length ? seqs.reduce((a, s) => a + s[k], 0) / seqs.length : Number.NaN;
  const steps = seqs.reduce((a, s) => a + s.frames, 0) - seqs.length;
  out.Pops = (1e5 * seqs.reduce((a, s) => a + s.Pops, 0)) / Math.max(steps, 1);
  return out;
}
