/**
 * The first stage of the pipeline: a frame of tracker input in, the effective tracker poses out
 * (`positions`: head joint, left and right wrist, and in five-point mode left and right ankle;
 * `rotations`: head, left and right wrist), or the reason the frame is refused.
 *
 * - Device offsets: a headset or controller pose moved to the joint it stands for.
 * - Refusals: no frame, a time not after the last one, the head not tracked, a pose that is not
 *   finite or not a unit quaternion (the pipeline keeps its last pose).
 * - Streams: the first frame, a gap longer than maxGapSeconds, a head move beyond
 *   teleportDistance or a turn beyond teleportTurnDegrees starts a new stream (`fresh`).
 * - Lost hands (three-point mode): held where they were relative to the head's heading for
 *   holdSeconds, then eased over relaxSeconds to hanging beside the body; a found hand (or one
 *   that switched device) blends back onto its tracker over recoverSeconds (no faster than
 *   RECOVER_SPEED). Five-point mode: a lost wrist is held at its offset from the head, a lost
 *   ankle where it was in the world, then eased to a relaxed place from the points' heading.
 *
 * No network and no solver here: the stage is tested on its own (tests/tracker-conditioning.test.ts).
 */
import { quat, vec3 } from 'gl-matrix';
import type { Body } from '../body/body-model.js';
import { forwardKinematics } from '../body/kinematics.js';
import { JOINT_COUNT, Joint, LIMB_JOINTS } from '../body/skeleton.js';
import { applyOffset, handOffset, headOffset, pointJoint, type Side } from './devices.js';
import { fivePointLateral } from '../body/heading.js';
import { copy, headingOf, multiply64, slerp64, WEIGHT } from './quat64.js';
import { IDENTITY_Q64, LOST_AT, PointState, RECOVER_AT, RECOVER_FOR, type HandTracking } from './point-state.js';
import { isFiniteNumber, MAX_TIME, pointsProblem, poseProblem, type FivePointFrame, type HandInput, type PointInput, type TrackerFrame } from './tracker-input.js';

export type { HandTracking } from './point-state.js';

export type TrackingStatus = { left: HandTracking; right: HandTracking; leftFoot: HandTracking; rightFoot: HandTracking };

export interface ConditioningOptions {
  /** Seconds a lost hand is held where it was (relative to the head) before easing. */
  holdSeconds?: number;
  /** Seconds a lost hand takes to ease to the relaxed pose. */
  relaxSeconds?: number;
  /** Seconds a found hand takes to blend back onto its tracker (also on a device switch). */
  recoverSeconds?: number;
  /** A head move longer than this (m) between frames, or a turn beyond `teleportTurnDegrees`, resets. */
  teleportDistance?: number;
  teleportTurnDegrees?: number;
  /** A gap between frames longer than this (s) starts a new stream. */
  maxGapSeconds?: number;
}

/** A found hand blends back no faster than this (m/s), however short recoverSeconds is. */
export const RECOVER_SPEED = 1.2;
/** Position numbers of the most points a model takes (five: head, wrists, ankles). */
export const MAX_POINT_NUMBERS = 15;

const SIDES: readonly Side[] = ['left', 'right'];
const POINT_TRACKING = ['left', 'right', 'leftFoot', 'rightFoot'] as const;
/** Why a frame's time is refused: not a finite number, or beyond MAX_TIME. */
function timeProblem(frame: { time: unknown }): string {
  const t = frame.time;
  if (!isFiniteNumber(t)) return `frame.time is ${String(t)}`;
  return `frame.time = ${t} s is beyond ${MAX_TIME} s (seconds within 1e9 of zero)`;
}

export class TrackerConditioner {
  /** Effective positions this frame: head joint, left, right wrist (and left, right ankle in five-point mode). */
  readonly positions = new Float64Array(MAX_POINT_NUMBERS);
  /** Effective rotations this frame: head, left, right wrist (five-point: head identity, wrists unused). */
  readonly rotations = new Float64Array(12);
  /** Whether this frame started a new stream (first frame, gap, teleport, recentre). */
  fresh = false;
  /** The last accepted frame's time (NaN before the first). */
  lastTime = Number.NaN;

  private readonly _hold: number;
  private readonly _relax: number;
  private readonly _recover: number;
  private readonly _teleport: number;
  /** cos(half the teleport turn): |q1 . q2| below it is a larger turn. */
  private readonly _teleportCos: number;
  private readonly _maxGap: number;
  /** Left, right wrist; left, right ankle (three-point mode uses the first two as hands). */
  private readonly _points = [new PointState(), new PointState(), new PointState(), new PointState()] as const;
  private readonly _head = new Float64Array(3);
  private readonly _headRot = new Float64Array([0, 0, 0, 1]);
  private readonly _lastHead = new Float64Array(3);
  private readonly _lastHeadRot = new Float64Array(4);
  private readonly _raw = new Float64Array(3);
  private readonly _rawRot = new Float64Array(4);
  private readonly _rawInv = new Float64Array(4);
  /** The blend back a point found now would start (`_recoveryCandidate`). */
  private readonly _candFrom = new Float64Array(3);
  private readonly _candTimes = new Float64Array(2);
  private readonly _candRot = new Float64Array(4);
  /** This frame's time, in a field: a double passed to a call V8 does not inline is boxed. */
  private _t = 0.5;
  // Body geometry for the relaxed places (setBody).
  private readonly _restShoulder = [new Float64Array(3), new Float64Array(3)];
  private readonly _restHip = [new Float64Array(3), new Float64Array(3)];
  private readonly _armLength = new Float64Array([0.55, 0.55]);
  /** Five-point mode: the body's left (x, z; unit) from the points. */
  private readonly _lateral = new Float64Array([1, 0]);
  /** The heading turn (cos, sin about +y) `_relaxedWrist` uses. */
  private readonly _turn = new Float64Array([1, 0]);
  /** Scratch: a relaxed place (and a relaxed hand's rotation). */
  private readonly _relaxAt = new Float64Array(3);
  private readonly _relaxRot = new Float64Array(4);
  private readonly _h = quat.create();
  private readonly _v = vec3.create();
  private readonly _q = quat.create();
  private readonly _q2 = quat.create();
  private readonly _s64 = new Float64Array(4);

  constructor(
    readonly fivePoint: boolean,
    body: Body,
    options: ConditioningOptions = {},
    /** Where each frame's tracking status is written (the pipeline's pose shares it). */
    readonly tracking: TrackingStatus = { left: 'relaxed', right: 'relaxed', leftFoot: 'relaxed', rightFoot: 'relaxed' },
  ) {
    this._hold = options.holdSeconds ?? 0.3;
    this._relax = options.relaxSeconds ?? 0.8;
    this._recover = options.recoverSeconds ?? 0.25;
    this._teleport = options.teleportDistance ?? 0.5;
    this._teleportCos = Math.cos(((options.teleportTurnDegrees ?? 60) * Math.PI) / 360);
    this._maxGap = options.maxGapSeconds ?? 0.5;
    this.setBody(body);
  }

  /** The rest shoulders, hips and arm lengths the relaxed places hang from. */
  setBody(body: Body): void {
    const rest = new Float64Array(4 * JOINT_COUNT);
    for (let j = 0; j < JOINT_COUNT; j++) rest[4 * j + 3] = 1;
    const pos = new Float64Array(3 * JOINT_COUNT);
    forwardKinematics(body.offsets, new Float64Array(3), rest, pos, new Float64Array(4 * JOINT_COUNT));
    const len = (j: number) => Math.hypot(body.offsets[3 * j]!, body.offsets[3 * j + 1]!, body.offsets[3 * j + 2]!);
    for (let s = 0; s < 2; s++) {
      const [shoulder, elbow, wrist] = LIMB_JOINTS[s]!;
      const hip = LIMB_JOINTS[2 + s]![0];
      for (let k = 0; k < 3; k++) {
        this._restShoulder[s]![k] = pos[3 * shoulder + k]! - pos[3 * Joint.head + k]!;
        this._restHip[s]![k] = pos[3 * hip + k]! - pos[3 * Joint.head + k]!;
      }
      this._armLength[s] = len(elbow) + len(wrist);
    }
  }

  /** Forget everything (a new session): the last frame and every hand's and point's state. */
  reset(): void {
    this.lastTime = Number.NaN;
    for (const p of this._points) p.forget();
  }

  /**
   * Take a frame: null when it is accepted (`positions`, `rotations`, `fresh` and `tracking` are
   * this frame's), else the reason it is refused (nothing changed).
   */
  condition(frame: TrackerFrame | FivePointFrame): string | null {
    // (No optional chaining here: V8 boxes the double that `frame?.time` reads.)
    if (frame === null || frame === undefined) return 'no frame (null or undefined)';
    const t = frame.time;
    // (One test, its message built elsewhere from the frame: a bigger function here stops V8
    // inlining the frame's reads, which then box the double.)
    if (typeof t !== 'number' || !(t <= MAX_TIME && t >= -MAX_TIME)) return timeProblem(frame);
    if (this.lastTime === this.lastTime && t <= this.lastTime) return `frame at ${t} s is not after the last frame (${this.lastTime} s): late or out of order`;
    if (!frame.head) return 'head not tracked: the pose is held';
    if (this.fivePoint) {
      // Positions of the joints (a device pose with its orientation moved to its joint first).
      const bad = pointsProblem(frame as FivePointFrame, this._points);
      if (bad) return bad;
      pointJoint(frame.head as PointInput, null, this._head, this._rawRot);
    } else {
      const f = frame as TrackerFrame;
      const head = f.head!;
      const bad = poseProblem('head', head) ?? (f.left ? poseProblem('left', f.left) : null) ?? (f.right ? poseProblem('right', f.right) : null);
      if (bad) return bad;
      applyOffset(head.position, head.orientation, headOffset(head.device ?? 'headset'), this._head, this._headRot);
    }
    let fresh = this.lastTime !== this.lastTime || t - this.lastTime > this._maxGap;
    if (!fresh) {
      // Squared distance and the quaternions' dot against precomputed bounds (no Math calls).
      const dx = this._head[0]! - this._lastHead[0]!, dy = this._head[1]! - this._lastHead[1]!, dz = this._head[2]! - this._lastHead[2]!;
      const d = this._headRot, e = this._lastHeadRot;
      let dot = d[0]! * e[0]! + d[1]! * e[1]! + d[2]! * e[2]! + d[3]! * e[3]!;
      if (dot < 0) dot = -dot;
      fresh = dx * dx + dy * dy + dz * dz > this._teleport * this._teleport || dot < this._teleportCos;
    }
    this.fresh = fresh;
    this._t = t;
    const p = this._points;
    if (this.fivePoint) {
      const f = frame as FivePointFrame;
      const feet = f.feet;
      this._point(0, f.left, fresh);
      this._point(1, f.right, fresh);
      this._point(2, feet ? feet.left : null, fresh);
      this._point(3, feet ? feet.right : null, fresh);
      this._relaxPoints();
      copy(this.positions, 9, p[2].pos, 3);
      copy(this.positions, 12, p[3].pos, 3);
    } else {
      const f = frame as TrackerFrame;
      this._hand(0, f.left, fresh);
      this._hand(1, f.right, fresh);
    }
    copy(this.positions, 0, this._head, 3);
    copy(this.rotations, 0, this._headRot, 4);
    for (let s = 0; s < 2; s++) {
      copy(this.positions, 3 + 3 * s, p[s]!.pos, 3);
      copy(this.rotations, 4 + 4 * s, p[s]!.rot, 4);
    }
    this.lastTime = t;
    copy(this._lastHead, 0, this._head, 3);
    copy(this._lastHeadRot, 0, this._headRot, 4);
    return null;
  }

  /** A relaxed hand: hanging beside its rest shoulder, turned by the head's heading `_h`. */
  private _relaxed(s: number, outPos: Float64Array, outRot: Float64Array): void {
    const side = s === 0 ? 1 : -1;
    const hy = this._h[1]!;
    const hw = this._h[3]!;
    this._turn[0] = hw * hw - hy * hy;
    this._turn[1] = 2 * hy * hw;
    this._relaxedWrist(s, outPos);
    // The T-pose hand points along +-x; hanging, it points down: a quarter turn about z,
    // (0, 0, -side sin(pi/4), cos(pi/4)), after the heading.
    const qz = -side * Math.SQRT1_2;
    const qw = Math.SQRT1_2;
    outRot[0] = hy * qz;
    outRot[1] = hy * qw;
    outRot[2] = hw * qz;
    outRot[3] = hw * qw;
  }

  /** A relaxed wrist: hanging beside its rest shoulder (from the head), turned by `_turn`. */
  private _relaxedWrist(s: number, out: Float64Array): void {
    const r = this._restShoulder[s]!;
    const vx = r[0]! + (s === 0 ? 0.04 : -0.04);
    const vz = r[2]! + 0.06;
    const c = this._turn[0]!;
    const sn = this._turn[1]!;
    out[0] = this._head[0]! + c * vx + sn * vz;
    out[1] = this._head[1]! + r[1]! - 0.96 * this._armLength[s]!;
    out[2] = this._head[2]! - sn * vx + c * vz;
  }

  /**
   * A tracked point this frame: the found pose `_raw` plus the offset left from a blend back
   * (`from`, decaying to zero with a smoothstep weight in times[WEIGHT]; zero once tracked). Run
   * on every tracked frame, not only while recovering: V8 runs a function it seldom calls in its
   * interpreter, which boxes every double it computes. True when the blend is done.
   */
  private _trackedPosition(st: PointState): boolean {
    let a = (this._t - st.times[RECOVER_AT]!) / st.times[RECOVER_FOR]!;
    a = a <= 0 ? 0 : a >= 1 ? 1 : a * a * (3 - 2 * a);
    st.times[WEIGHT] = a;
    for (let c = 0; c < 3; c++) st.pos[c] = this._raw[c]! + st.from[c]! * (1 - a);
    if (a < 1) return false;
    st.from.fill(0);
    return true;
  }

  /**
   * The blend back a point found on this frame would start (its offset from the substitute place,
   * its time and duration, no faster than RECOVER_SPEED; a hand's rotation offset too), computed
   * on every frame the point has input, so that this arithmetic runs hot: V8 runs code it seldom
   * calls in its interpreter, which boxes every double. `_startRecovery` only copies it.
   */
  private _recoveryCandidate(st: PointState, rotation: boolean): void {
    const f = this._candFrom;
    f[0] = st.pos[0]! - this._raw[0]!;
    f[1] = st.pos[1]! - this._raw[1]!;
    f[2] = st.pos[2]! - this._raw[2]!;
    const gap = Math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) / RECOVER_SPEED;
    this._candTimes[0] = this._t;
    this._candTimes[1] = this._recover > gap ? this._recover : gap;
    if (!rotation) return;
    const r = this._rawRot;
    const inv = this._rawInv;
    inv[0] = -r[0]!;
    inv[1] = -r[1]!;
    inv[2] = -r[2]!;
    inv[3] = r[3]!;
    multiply64(this._candRot, st.rot, inv); // rot * raw^-1: the substitute relative to the tracker
  }

  /** Start blending a found point back (the candidate of this frame; builtin copies only). */
  private _startRecovery(st: PointState, rotation: boolean): void {
    st.from.set(this._candFrom);
    st.times.set(this._candTimes, RECOVER_AT);
    if (rotation) st.fromRot.set(this._candRot);
    st.status = 'recovering';
  }

  /** A lost point this frame: how far it has eased (times[WEIGHT]: 0 while held) and its status. */
  private _lostStatus(st: PointState): HandTracking {
    const since = this._t - st.times[LOST_AT]!;
    let a = (since - this._hold) / this._relax;
    a = a <= 0 ? 0 : a >= 1 ? 1 : a * a * (3 - 2 * a);
    st.times[WEIGHT] = a;
    return since < this._hold ? 'held' : a < 1 ? 'easing' : 'relaxed';
  }

  private _hand(s: number, input: HandInput | null | undefined, fresh: boolean): void {
    const h = this._points[s]!;
    headingOf(this._h, this._headRot);
    if (input) {
      const device = input.device ?? 'controller';
      applyOffset(input.position, input.orientation, handOffset(device, SIDES[s]!, input.profile), this._raw, this._rawRot);
      this._recoveryCandidate(h, true);
      const switched = h.device !== null && h.device !== device;
      if (!fresh && h.everTracked && ((h.status !== 'tracked' && h.status !== 'recovering') || switched)) {
        // Blend back: the difference between the substitute (or the other device's) pose and
        // the tracker decays to zero, so the hand follows the tracker's motion meanwhile.
        this._startRecovery(h, true);
      } else if (fresh || !h.everTracked) {
        h.status = 'tracked';
        h.times[RECOVER_AT] = -Infinity;
        h.from.fill(0);
        copy(h.fromRot, 0, IDENTITY_Q64, 4);
      }
      h.device = device;
      h.everTracked = true;
      // The blend back, on every tracked frame (weight 1, no offset once done; see _trackedPosition).
      const done = this._trackedPosition(h);
      slerp64(this._s64, h.fromRot, 0, IDENTITY_Q64, 0, h.times);
      multiply64(h.rot, this._s64, this._rawRot);
      if (done) {
        h.status = 'tracked';
        copy(h.fromRot, 0, IDENTITY_Q64, 4);
      }
    } else if (!h.everTracked) {
      h.status = 'relaxed';
      this._relaxed(s, h.pos, h.rot);
    } else {
      if (h.status === 'tracked' || h.status === 'recovering') {
        h.status = 'held';
        h.times[LOST_AT] = this._t;
        // The hand relative to the heading of the head when it was last seen (the previous
        // frame's head), so it moves with the body from there.
        headingOf(this._q2, this._lastHeadRot);
        quat.invert(this._q2, this._q2);
        vec3.set(this._v, h.pos[0]! - this._lastHead[0]!, h.pos[1]! - this._lastHead[1]!, h.pos[2]! - this._lastHead[2]!);
        vec3.transformQuat(this._v, this._v, this._q2);
        copy(h.held, 0, this._v, 3);
        quat.multiply(this._q, this._q2, h.rot as unknown as quat);
        copy(h.heldRot, 0, this._q, 4);
      }
      this._relaxed(s, this._relaxAt, this._relaxRot);
      // The held pose in the world, from the current head.
      vec3.transformQuat(this._v, h.held as unknown as vec3, this._h);
      quat.multiply(this._q, this._h, h.heldRot as unknown as quat);
      h.status = this._lostStatus(h);
      const a = h.times[WEIGHT]!;
      for (let k = 0; k < 3; k++) h.pos[k] = this._head[k]! + this._v[k]! + (this._relaxAt[k]! - this._head[k]! - this._v[k]!) * a;
      copy(this._s64, 0, this._q, 4);
      slerp64(h.rot, this._s64, 0, this._relaxRot, 0, h.times);
    }
    this.tracking[SIDES[s]!] = h.status;
  }

  /**
   * Five-point mode's wrist or ankle `k` this frame: the point when tracked (blended back for a
   * while when just found); else its held place (a wrist at its offset from the head, an ankle
   * where it was in the world, moved with the head by a teleport or gap) and how far it has eased
   * from there (`_relaxPoints` then eases it).
   */
  private _point(k: number, p: PointInput | null | undefined, fresh: boolean): void {
    const s = this._points[k]!;
    if (p) {
      if (k < 2) pointJoint(p, SIDES[k]!, this._raw, this._rawRot);
      else copy(this._raw, 0, p.position, 3);
      this._recoveryCandidate(s, false);
      if (!fresh && s.everTracked && s.status !== 'tracked' && s.status !== 'recovering') this._startRecovery(s, false);
      else if (fresh || !s.everTracked) {
        s.status = 'tracked';
        s.times[RECOVER_AT] = -Infinity;
        s.from.fill(0);
      }
      s.everTracked = true;
      if (this._trackedPosition(s)) s.status = 'tracked';
    } else {
      // (A point never tracked is refused before this.)
      if (s.status === 'tracked' || s.status === 'recovering') {
        s.status = 'held';
        s.times[LOST_AT] = this._t;
        if (k < 2) for (let c = 0; c < 3; c++) s.held[c] = s.pos[c]! - this._lastHead[c]!;
        else copy(s.held, 0, s.pos, 3);
      }
      // A teleport or gap (on this frame or while lost) moves a held ankle with the head.
      if (fresh && k >= 2) for (let c = 0; c < 3; c++) s.held[c] = s.held[c]! + this._head[c]! - this._lastHead[c]!;
      s.status = this._lostStatus(s);
      for (let c = 0; c < 3; c++) s.pos[c] = k < 2 ? this._head[c]! + s.held[c]! : s.held[c]!;
    }
    this.tracking[POINT_TRACKING[k]!] = s.status;
  }

  /**
   * Five-point mode: each lost point eased from its held place toward its relaxed place, from
   * the head and the body's heading (the left-right direction of the points, the lost ones at
   * their held places): a wrist hanging below its rest shoulder, as in three-point mode; an ankle
   * at its rest hip's distance to the side of the head, below the head front to back, at the
   * height it was lost at.
   */
  private _relaxPoints(): void {
    const p = this._points;
    for (let k = 0; k < 4; k++) copy(this.positions, 3 + 3 * k, p[k]!.pos, 3);
    fivePointLateral(this.positions, this._lateral); // (where undefined, the last one stays)
    // The heading turn (about +y) takes the rest body's left, +x, to the lateral direction.
    const cx = this._lateral[0]!;
    const cz = this._lateral[1]!;
    this._turn[0] = cx;
    this._turn[1] = -cz;
    const head = this._head;
    const at = this._relaxAt;
    for (let k = 0; k < 4; k++) {
      const s = p[k]!;
      const a = s.times[WEIGHT]!;
      if (s.status === 'tracked' || s.status === 'recovering' || a <= 0) continue;
      if (k < 2) {
        this._relaxedWrist(k, at);
      } else {
        // An ankle straight below the head front to back, as a standing body balances.
        const hx = this._restHip[k - 2]![0]!;
        at[0] = head[0]! + cx * hx;
        at[1] = s.held[1]!;
        at[2] = head[2]! + cz * hx;
      }
      for (let c = 0; c < 3; c++) s.pos[c] = s.pos[c]! + (at[c]! - s.pos[c]!) * a;
    }
  }
}
