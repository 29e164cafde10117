/**
 * The third stage: a display frame's body from the network's two newest outputs (blended in
 * time) and the effective tracker poses.
 *
 * - Solver models (manikin-s, manikin-5p): the root rotation and torso from the network, then one
 *   call into the crate's whole-body solve (`LimbSolver.solveBody`), which places the root so the
 *   head joint is on the head tracker, bends the torso (about the head joint, within the spine's
 *   ranges) and turns a collar toward a wrist the torso leaves out of reach (in three-point mode
 *   also back from one it leaves nearer than full elbow flexion allows), softens the legs'
 *   targets near full reach (the model's knee softness) and solves the four limbs: one forward
 *   kinematics, all in Rust. The arms go to the wrist trackers (five points: with the network's
 *   wrist rotations), the legs to the network's ankle targets aimed along its toe directions
 *   (five points: to the ankle points).
 * - Direct models (direct, direct-5p): every rotation from the network, one forward kinematics
 *   here, the root placed so the head joint is on the head tracker.
 */
import { quat } from 'gl-matrix';
import type { Body } from '../body/body-model.js';
import { forwardKinematics } from '../body/kinematics.js';
import { JOINT_COUNT, Joint } from '../body/skeleton.js';
import { BodyInput, BodyResult, LimbState, type LimbSolver, type ReachAssist } from '../ik/limb-solver.js';
import { TORSO_COUNT, TORSO_JOINTS, type ModelInfo, type NetworkOutput } from './network-model.js';
import { slerpInto } from './quat64.js';

/** Where a solved frame is written (ManikinPose's buffers). */
export interface PoseBuffers {
  readonly rootPosition: Float64Array;
  readonly rootRotation: Float64Array;
  readonly localRotations: Float64Array;
  readonly worldPositions: Float64Array;
  readonly limbFlags: Float64Array;
  readonly contacts: Float64Array;
}

export class PoseSolver {
  private readonly _in = new BodyInput();
  private readonly _res = new BodyResult();
  private readonly _states = [new LimbState(), new LimbState(), new LimbState(), new LimbState()] as const;
  private readonly _local = new Float64Array(4 * JOINT_COUNT);
  private readonly _fkPos = new Float64Array(3 * JOINT_COUNT);
  private readonly _fkRot = new Float64Array(4 * JOINT_COUNT);
  private readonly _zero = new Float64Array(3);
  private readonly _q = quat.create();
  private _offsets: Float64Array;

  constructor(
    readonly solver: LimbSolver,
    private readonly _info: Pick<ModelInfo, 'solver' | 'fivePoint' | 'kneeSoftness'>,
    body: Body,
    reachAssist: ReachAssist = 'torso',
  ) {
    this._offsets = body.offsets;
    this._in.rootFromHead = true;
    this._in.reachAssist = reachAssist;
    this._in.kneeSoftness = _info.kneeSoftness;
  }

  /** The body the solve uses (the caller has set it on the solver too). */
  setBody(body: Body): void {
    this._offsets = body.offsets;
  }

  /** Forget the limbs' continuity (a new stream). */
  reset(): void {
    for (let i = 0; i < 4; i++) this._states[i]!.reset();
  }

  /**
   * The body into `pose`: outputs `A` (older) and `B` (newer) blended by `blend[0]` (0: A, 1: B;
   * in an array: a double argument is boxed where V8 does not inline the call), `positions` and
   * `rotations` the effective trackers (TrackerConditioner's).
   */
  solve(pose: PoseBuffers, A: NetworkOutput, B: NetworkOutput, blend: Float64Array, positions: Float64Array, rotations: Float64Array): void {
    const a = blend[0]!;
    const local = this._local;
    local.fill(0);
    for (let j = 0; j < JOINT_COUNT; j++) local[4 * j + 3] = 1;
    slerpInto(local, 0, A.rootRotation, 0, B.rootRotation, 0, a, this._q);
    if (!this._info.solver) {
      for (let j = 1; j < JOINT_COUNT; j++) slerpInto(local, 4 * j, A.localRotations, 4 * j, B.localRotations, 4 * j, a, this._q);
      forwardKinematics(this._offsets, this._zero, local, this._fkPos, this._fkRot);
      const root = pose.rootPosition;
      for (let k = 0; k < 3; k++) root[k] = positions[k]! - this._fkPos[3 * Joint.head + k]!;
      const wp = pose.worldPositions;
      for (let j = 0; j < JOINT_COUNT; j++) for (let k = 0; k < 3; k++) wp[3 * j + k] = this._fkPos[3 * j + k]! + root[k]!;
      pose.localRotations.set(local);
      pose.limbFlags.fill(0);
    } else {
      for (let k = 0; k < TORSO_COUNT; k++) slerpInto(local, 4 * TORSO_JOINTS[k]!, A.torsoRotations, 4 * k, B.torsoRotations, 4 * k, a, this._q);
      const inp = this._in;
      // The head joint's target: the root goes where it puts the head there.
      for (let k = 0; k < 3; k++) inp.rootPosition[k] = positions[k]!;
      inp.localRotations.set(local);
      const five = this._info.fivePoint;
      for (let l = 0; l < 4; l++) {
        const limb = inp.limbs[l]!;
        const c = A.swivelCosSin[2 * l]! + (B.swivelCosSin[2 * l]! - A.swivelCosSin[2 * l]!) * a;
        const s = A.swivelCosSin[2 * l + 1]! + (B.swivelCosSin[2 * l + 1]! - A.swivelCosSin[2 * l + 1]!) * a;
        inp.setSwivel(l, Math.atan2(s, c));
        const tp = limb.targetPosition;
        if (l < 2) {
          for (let k = 0; k < 3; k++) tp[k] = positions[3 + 3 * l + k]!;
          // Five points: the wrist rotation is the network's (the points have none).
          if (five) slerpInto(limb.targetRotation, 0, A.wristRotations, 4 * l, B.wristRotations, 4 * l, a, this._q);
          else for (let k = 0; k < 4; k++) limb.targetRotation[k] = rotations[4 + 4 * l + k]!;
          limb.aim.fill(0);
        } else {
          const k2 = l - 2;
          let n = 0;
          for (let k = 0; k < 3; k++) {
            tp[k] = five ? positions[9 + 3 * k2 + k]! : A.ankleTargets[3 * k2 + k]! + (B.ankleTargets[3 * k2 + k]! - A.ankleTargets[3 * k2 + k]!) * a;
            const d = A.toeDirections[3 * k2 + k]! + (B.toeDirections[3 * k2 + k]! - A.toeDirections[3 * k2 + k]!) * a;
            limb.aim[k] = d;
            n += d * d;
          }
          n = Math.sqrt(n) || 1;
          for (let k = 0; k < 3; k++) limb.aim[k] = limb.aim[k]! / n;
          limb.targetRotation.fill(0);
          limb.targetRotation[3] = 1;
        }
      }
      this.solver.solveBody(inp, this._res, this._states);
      pose.rootPosition.set(this._res.rootPosition);
      pose.localRotations.set(this._res.localRotations);
      pose.worldPositions.set(this._res.worldPositions);
      pose.limbFlags.set(this._res.flags);
      for (let k = 0; k < 2; k++) pose.contacts[k] = A.contacts[k]! + (B.contacts[k]! - A.contacts[k]!) * a;
      // The torso's bend turns the pelvis too.
      for (let k = 0; k < 4; k++) local[k] = this._res.localRotations[k]!;
    }
    for (let k = 0; k < 4; k++) pose.rootRotation[k] = local[k]!;
  }
}
