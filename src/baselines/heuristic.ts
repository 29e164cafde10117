/**
 * The `heuristic` baseline in TypeScript (the twin of training/manikin_train/heuristic.py), for the
 * demo's side-by-side view: no learning, what a typical web avatar rig does with three trackers.
 * Pelvis upright under the head, facing its heading; the pelvis-to-head bend spread over the
 * spine; the head joint takes the headset's rotation; two-bone arms with a fixed elbow pole (down
 * and back); ankles straight under the hips, knees toward a pole in front. Limbs are placed with
 * the wasm solver (the swivel read off the pole-rule elbow).
 *
 * `heuristic-5p` is the same rig on five-point frames (positions of the head, wrist and ankle
 * joints only): the heading from the line across the body (left minus right, hands plus feet),
 * the head and wrists turned to it, the legs reaching the given ankles.
 */
import { quat, vec3 } from 'gl-matrix';
import type { Body } from '../body/body-model.js';
import { fivePointLateral } from '../body/heading.js';
import { forwardKinematics } from '../body/kinematics.js';
import { JOINT_COUNT, Joint, LIMB_JOINTS, PARENTS } from '../body/skeleton.js';
import { LimbInput, LimbResult, LimbSolver } from '../ik/limb-solver.js';
import { applyOffset, handOffset, headOffset, pointJoint } from '../runtime/devices.js';
import type { FivePointFrame, ManikinMode, TrackerFrame } from '../runtime/manikin.js';
import { SolvedMotion } from '../runtime/solved-motion.js';

const ARM_POLE = vec3.fromValues(0, -1, -0.6);
const KNEE_POLE = vec3.fromValues(0, 0, 1);
const TOE_AIM = vec3.fromValues(0, -0.45, 1);
const SPINE = [Joint.spine1, Joint.spine2, Joint.spine3] as const;

export class HeuristicRig {
  readonly localRotations = new Float64Array(4 * JOINT_COUNT);
  readonly worldPositions = new Float64Array(3 * JOINT_COUNT);
  readonly rootPosition = new Float64Array(3);
  private readonly _rot = new Float64Array(4 * JOINT_COUNT);
  private readonly _rest = new Float64Array(3 * JOINT_COUNT);
  private readonly _zero = new Float64Array(3);
  private readonly _in = new LimbInput();
  private readonly _out = new LimbResult();
  private readonly _len: [number, number][] = [];
  private _body!: Body;
  /** The five-point heading's yaw of the frame before (held where a frame's line gives none). */
  private _yaw = 0;
  private readonly _heading = new Float64Array(4);
  private readonly _left = new Float64Array(2);

  constructor(readonly solver: LimbSolver, body: Body) {
    this.setBody(body);
  }

  setBody(body: Body): void {
    this._body = body;
    this.solver.setBody(body);
    const ident = new Float64Array(4 * JOINT_COUNT);
    for (let j = 0; j < JOINT_COUNT; j++) ident[4 * j + 3] = 1;
    forwardKinematics(body.offsets, this._zero, ident, this._rest, this._rot);
    this._len.length = 0;
    for (const [, m, e] of LIMB_JOINTS) {
      const len = (j: number) => Math.sqrt(body.offsets[3 * j]! ** 2 + body.offsets[3 * j + 1]! ** 2 + body.offsets[3 * j + 2]! ** 2);
      this._len.push([len(m), len(e)]);
    }
  }

  /**
   * `heuristic-5p`: the pose from five-point joint positions (15 numbers: head, left and right
   * wrist, left and right ankle). The heading faces along left x up, the left from the hands and
   * the feet (`fivePointLateral`); a frame where it is undefined keeps the last one (a new rig
   * starts facing +z).
   */
  solveFivePoint(points: ArrayLike<number>): this {
    // Facing along left x up = (-left_z, 0, left_x); where the left is undefined, the last yaw.
    if (fivePointLateral(points, this._left)) this._yaw = Math.atan2(-this._left[1]!, this._left[0]!);
    const h = this._heading;
    h[0] = 0;
    h[1] = Math.sin(this._yaw / 2);
    h[2] = 0;
    h[3] = Math.cos(this._yaw / 2);
    const at = (k: number) => [points[3 * k]!, points[3 * k + 1]!, points[3 * k + 2]!];
    return this.solve(at(0), h, [at(1), at(2)], [h, h], [at(3), at(4)]);
  }

  /** Pose from the head joint and both wrists (positions 3, rotations 4 each); the legs reach `ankles` where given, else stand under the hips. */
  solve(
    head: ArrayLike<number>,
    headRot: ArrayLike<number>,
    wrists: readonly [ArrayLike<number>, ArrayLike<number>],
    wristRots: readonly [ArrayLike<number>, ArrayLike<number>],
    ankles?: readonly [ArrayLike<number>, ArrayLike<number>],
  ): this {
    const rest = this._rest;
    const local = this.localRotations;
    local.fill(0);
    for (let j = 0; j < JOINT_COUNT; j++) local[4 * j + 3] = 1;
    const hq = quat.fromValues(0, headRot[1]!, 0, headRot[3]!);
    quat.normalize(hq, hq);
    const footY = Math.min(rest[3 * Joint.left_foot + 1]!, rest[3 * Joint.right_foot + 1]!);
    const floorToPelvis = -footY;
    const headRest = vec3.fromValues(rest[3 * Joint.head]!, rest[3 * Joint.head + 1]!, rest[3 * Joint.head + 2]!);
    const pelvis = vec3.transformQuat(vec3.create(), headRest, hq);
    vec3.set(pelvis, head[0]! - pelvis[0]!, Math.min(floorToPelvis, head[1]! - 0.75 * headRest[1]!), head[2]! - pelvis[2]!);
    const want = vec3.fromValues(head[0]! - pelvis[0]!, head[1]! - pelvis[1]!, head[2]! - pelvis[2]!);
    vec3.transformQuat(want, want, quat.invert(quat.create(), hq));
    const bend = quat.rotationTo(quat.create(), vec3.normalize(vec3.create(), headRest), vec3.normalize(want, want));
    const third = quat.slerp(quat.create(), quat.create(), bend, 1 / 3);
    for (let k = 0; k < 4; k++) local[k] = hq[k]!;
    for (const j of SPINE) for (let k = 0; k < 4; k++) local[4 * j + k] = third[k]!;
    const wp = this.worldPositions;
    const wr = this._rot;
    forwardKinematics(this._body.offsets, this._zero, local, wp, wr, Joint.head);
    const neck = quat.fromValues(wr[4 * Joint.neck]!, wr[4 * Joint.neck + 1]!, wr[4 * Joint.neck + 2]!, wr[4 * Joint.neck + 3]!);
    const hl = quat.multiply(quat.create(), quat.invert(neck, neck), quat.fromValues(headRot[0]!, headRot[1]!, headRot[2]!, headRot[3]!));
    for (let k = 0; k < 4; k++) local[4 * Joint.head + k] = hl[k]!;
    forwardKinematics(this._body.offsets, this._zero, local, wp, wr, Joint.right_shoulder);
    for (let k = 0; k < 3; k++) this.rootPosition[k] = head[k]! - wp[3 * Joint.head + k]!;
    forwardKinematics(this._body.offsets, this.rootPosition, local, wp, wr);
    const ankleY = floorToPelvis + rest[3 * Joint.left_ankle + 1]!;
    const pole = vec3.create();
    const target = vec3.create();
    const elbow = vec3.create();
    for (let l = 0; l < 4; l++) {
      const [base, , end] = LIMB_JOINTS[l]!;
      const parent = PARENTS[base]!;
      const inp = this._in;
      for (let k = 0; k < 4; k++) inp.parentRotation[k] = wr[4 * parent + k]!;
      for (let k = 0; k < 3; k++) inp.basePosition[k] = wp[3 * base + k]!;
      if (l < 2) {
        vec3.set(target, wrists[l]![0]!, wrists[l]![1]!, wrists[l]![2]!);
        for (let k = 0; k < 4; k++) inp.targetRotation[k] = wristRots[l]![k]!;
        inp.aim.fill(0);
        vec3.transformQuat(pole, ARM_POLE, hq);
      } else {
        const a = ankles ? ankles[l - 2]! : null;
        if (a) vec3.set(target, a[0]!, a[1]!, a[2]!);
        else vec3.set(target, wp[3 * base]!, ankleY, wp[3 * base + 2]!);
        inp.targetRotation.fill(0);
        inp.targetRotation[3] = 1;
        const aim = vec3.transformQuat(vec3.create(), TOE_AIM, hq);
        for (let k = 0; k < 3; k++) inp.aim[k] = aim[k]!;
        vec3.transformQuat(pole, KNEE_POLE, hq);
      }
      for (let k = 0; k < 3; k++) inp.targetPosition[k] = target[k]!;
      // The pole-rule elbow (law of cosines), then its swivel for the solver.
      const [l1, l2] = this._len[l]!;
      const b = vec3.fromValues(wp[3 * base]!, wp[3 * base + 1]!, wp[3 * base + 2]!);
      const d = vec3.sub(vec3.create(), target, b);
      const dist = vec3.length(d);
      const dc = Math.min(Math.max(dist, Math.abs(l1 - l2) + 1e-6), l1 + l2 - 1e-6);
      vec3.scale(d, d, 1 / Math.max(dist, 1e-9));
      const a = (l1 * l1 - l2 * l2 + dc * dc) / (2 * dc);
      const h = Math.sqrt(Math.max(l1 * l1 - a * a, 0));
      const side = vec3.scaleAndAdd(vec3.create(), pole, d, -vec3.dot(pole, d));
      vec3.normalize(side, side);
      vec3.scaleAndAdd(elbow, b, d, a);
      vec3.scaleAndAdd(elbow, elbow, side, h);
      const { swivel } = this.solver.swivelFromPose(l, { parentRotation: inp.parentRotation, basePosition: inp.basePosition, midPosition: elbow, endPosition: target });
      inp.swivel = swivel;
      this.solver.solveLimb(l, inp, this._out);
      const [bj, mj, ej] = LIMB_JOINTS[l]!;
      for (let k = 0; k < 4; k++) {
        local[4 * bj + k] = this._out.baseRotation[k]!;
        local[4 * mj + k] = this._out.midRotation[k]!;
        local[4 * ej + k] = this._out.endRotation[k]!;
      }
      void end;
    }
    forwardKinematics(this._body.offsets, this.rootPosition, local, wp, wr);
    return this;
  }
}

/**
 * The heuristic rig over recorded frames (device offsets applied as the runtime does), as the
 * runtime's `solveFrames` returns a recording: a frame without all three trackers (in
 * 'five-point' mode, `heuristic-5p`: all five points, read by position as the runtime reads them)
 * holds the previous pose with `missing: 'hold'` (not accepted, with its reason), or is an error.
 * The rig keeps no state between frames, so only the first frame starts a stream.
 */
/** A frame lacks a tracker the heuristic needs (with `missing: 'throw'`). */
export class MissingTrackerError extends Error {
  override name = 'MissingTrackerError';
}

export function heuristicMotion(
  solver: LimbSolver,
  body: Body,
  frames: readonly (TrackerFrame | FivePointFrame)[],
  missing: 'hold' | 'throw' = 'throw',
  mode: ManikinMode = 'three-point',
): SolvedMotion {
  const rig = new HeuristicRig(solver, body);
  const pose = mode === 'five-point' ? fivePointPoser(rig) : threePointPoser(rig);
  const name = mode === 'five-point' ? 'heuristic-5p' : 'heuristic';
  const lacks = mode === 'five-point' ? 'lacks a point (the five-point heuristic needs the head, both wrists and both ankles)' : 'lacks a tracker (the heuristic needs all three)';
  const n = frames.length;
  const out = new SolvedMotion(n);
  if (n > 0) out.resets[0] = 1;
  for (let i = 0; i < n; i++) {
    const posed = pose(frames[i]!);
    if (!posed) {
      if (missing === 'throw') throw new MissingTrackerError(`${name}: frame ${i} ${lacks}`);
      out.reasons[i] = `${name}: the frame ${lacks}; the pose before held`;
    }
    out.store(i, frames[i]!.time, rig, posed);
  }
  return out;
}

/** Poses the rig from a three-point frame's device poses; false (the rig untouched) without all three. */
function threePointPoser(rig: HeuristicRig): (frame: TrackerFrame | FivePointFrame) => boolean {
  const head = new Float64Array(3), headRot = new Float64Array(4);
  const w = [new Float64Array(3), new Float64Array(3)] as const;
  const wr = [new Float64Array(4), new Float64Array(4)] as const;
  return (frame) => {
    const f = frame as TrackerFrame;
    if (!f.head || !f.left || !f.right) return false;
    applyOffset(f.head.position, f.head.orientation, headOffset(f.head.device ?? 'headset'), head, headRot);
    applyOffset(f.left.position, f.left.orientation, handOffset(f.left.device ?? 'controller', 'left', f.left.profile), w[0], wr[0]);
    applyOffset(f.right.position, f.right.orientation, handOffset(f.right.device ?? 'controller', 'right', f.right.profile), w[1], wr[1]);
    rig.solve(head, headRot, w, wr);
    return true;
  };
}

/** Poses the rig from a five-point frame's joints, read as the runtime reads them (`pointJoint`); false without all five. */
function fivePointPoser(rig: HeuristicRig): (frame: TrackerFrame | FivePointFrame) => boolean {
  const points = new Float64Array(15);
  const p = new Float64Array(3), r = new Float64Array(4);
  return (frame) => {
    const f = frame as FivePointFrame;
    const all = [f.head, f.left, f.right, f.feet ? f.feet.left : null, f.feet ? f.feet.right : null];
    if (!all.every((q) => q)) return false;
    all.forEach((q, k) => {
      if (k < 3) {
        pointJoint(q!, k === 0 ? null : k === 1 ? 'left' : 'right', p, r);
        points.set(p, 3 * k);
      } else {
        for (let c = 0; c < 3; c++) points[3 * k + c] = q!.position[c]!;
      }
    });
    rig.solveFivePoint(points);
    return true;
  };
}
