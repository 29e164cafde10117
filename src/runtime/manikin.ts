/**
 * The solver pipeline: `createManikin(options)` loads the network (onnxruntime-web) and the wasm
 * limb solver; `update(frame)` takes one display frame of tracker poses and returns the body pose
 * in preallocated typed arrays.
 *
 * - The network runs at its own rate (its training data's, 30 Hz) on tracker poses resampled to
 *   its ticks, asynchronously: a display frame never waits for it (`updateAsync` does, for
 *   offline use and tests).
 * - The limbs are solved on every display frame from the freshest tracker poses and the network
 *   outputs blended in time (`outputTiming`), so the hands are on the trackers on every frame
 *   whatever the display rate.
 * - Bad input is rejected with a reason and the last good pose kept; lost hands are held, then
 *   eased to a relaxed pose, and eased back when found; a teleport, recentre or long gap resets
 *   the network's state instead of making it flail.
 * - `mode: 'five-point'` (a five-point model, default manikin-5p): positions only of the head
 *   joint, both wrists and both ankles (`FivePointFrame`: full-body trackers, keyframed or
 *   sketched end-effector paths, marker data); with manikin-5p the hands and the feet are solved
 *   onto them on every frame, the network gives the rest (torso, swivels, wrist rotations, toe
 *   directions); direct-5p, the baseline, predicts every rotation (no solver).
 *   A stream starts with all five points; a wrist or ankle lost after that is held (a wrist
 *   where it was relative to the head, an ankle where it was in the world), then eased to a
 *   relaxed place (a wrist hanging by its shoulder, an ankle under the head at hip width, from
 *   the head and the points' heading), and eased back when found, as lost hands are in
 *   three-point mode.
 */
import { quat, vec3 } from 'gl-matrix';
import { defaultBody, type Body } from '../body/body-model.js';
import { forwardKinematics, restHeadHeight } from '../body/kinematics.js';
import { JOINT_COUNT, Joint, LIMB_JOINTS, PARENTS } from '../body/skeleton.js';
import { BodyInput, BodyResult, LimbSolver, LimbState, type SolverSource } from '../ik/limb-solver.js';
import { applyOffset, handOffset, headOffset, pointJoint, type HandDevice, type Side } from './devices.js';
import { describeSource, ModelLoadError, NetworkModel, NetworkOutput, TORSO_COUNT, type ModelSource, type NetworkModelOptions, type SequenceOutputs } from './network-model.js';
import { calibrateBody } from './calibration.js';
import { isFiniteNumber, pointsProblem, poseProblem, type FivePointFrame, type HandInput, type HeadInput, type ManikinMode, type PointInput, type TrackerFrame } from './tracker-input.js';

export type { FeetInput, FivePointFrame, HandInput, HeadInput, ManikinMode, PointInput, TrackerFrame, TrackerPoseInput } from './tracker-input.js';
export { MAX_POSITION } from './tracker-input.js';
export { calibrateBody };

export type HandTracking = 'tracked' | 'held' | 'easing' | 'relaxed' | 'recovering';

/** The body pose of a frame, in buffers reused for every frame. */
export class ManikinPose {
  readonly rootPosition = new Float64Array(3);
  readonly rootRotation = new Float64Array([0, 0, 0, 1]);
  /** 22 x 4 local rotations against the T-pose (the root's is its world rotation). */
  readonly localRotations = new Float64Array(4 * JOINT_COUNT);
  /** 22 x 3 world joint positions. */
  readonly worldPositions = new Float64Array(3 * JOINT_COUNT);
  /** Limb solver flags (SolveFlags bits) of left arm, right arm, left leg, right leg. */
  readonly limbFlags = new Float64Array(4);
  /** Predicted foot-contact probability (left, right). */
  readonly contacts = new Float64Array(2);
  time = Number.NaN;
  /** Whether this frame was used; when false `reason` says why and the pose is the last good one. */
  accepted = false;
  reason: string | null = 'no frame yet';
  /** The network state was reset on this frame (teleport, recentre, gap, or the first frame). */
  reset = false;
  /** Whether any pose has been produced yet. */
  valid = false;
  /** The hands' tracking; in five-point mode also the feet's (three-point mode leaves them 'relaxed': the network places the feet). */
  readonly tracking: { left: HandTracking; right: HandTracking; leftFoot: HandTracking; rightFoot: HandTracking } = { left: 'relaxed', right: 'relaxed', leftFoot: 'relaxed', rightFoot: 'relaxed' };
  constructor() {
    for (let j = 0; j < JOINT_COUNT; j++) this.localRotations[4 * j + 3] = 1;
  }
}

export interface ManikinOptions {
  /**
   * 'three-point': headset and two controllers or tracked hands, 6-DoF. 'five-point': positions
   * only of head, wrists and ankles (`FivePointFrame`), with a five-point model. Default: the
   * given model's kind, else 'three-point'; a mode that does not fit the model fails at load.
   */
  mode?: ManikinMode;
  /** The ONNX model (URL, path URL or bytes); default: the bundled manikin-s (manikin-5p in five-point mode). */
  model?: ModelSource;
  /** The wasm limb solver; default: the bundled wasm-ik.wasm. */
  solver?: SolverSource;
  /** The user's body (createBody); default: the default adult. `calibrate` replaces it. */
  body?: Body;
  network?: NetworkModelOptions;
  /**
   * How display frames use the network's outputs: 'smooth' (default) blends the last two outputs
   * over one network period (one period of latency for the torso and legs, no 30 Hz steps);
   * 'latest' uses the newest output as it is (what the Python evaluation does).
   */
  outputTiming?: 'smooth' | 'latest';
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

/** Largest collar turn (rad) of the reach assist, and how far inside full reach it aims. */
export const REACH_MAX_TURN = (35 * Math.PI) / 180;
export const REACH_MARGIN = 1e-4;
/**
 * Soft knees (Python `torch_kinematics.soften_reach`): an ankle target within s (m; the model's
 * `kneeSoftness`, KNEE_SOFTNESS for manikin-s) of the leg's full reach, or beyond it, is drawn
 * toward the hip along d -> d_max - s exp(-(d - (d_max - s)) / s), and at most to
 * KNEE_LEAST_GAP short of full reach. Near straight, the knee's distance from the hip-ankle line
 * changes without bound per unit of target distance, so a hard stop turns a centimetre of
 * target into a knee that snaps.
 */
export const KNEE_SOFTNESS = 0.01;
export const KNEE_LEAST_GAP = 0.001;
/** Position numbers of the most points a model takes (five: head, wrists, ankles). */
const MAX_POINT_NUMBERS = 15;

/** Seconds by which a network tick may fall after a frame and still run on it. */
const TICK_SLACK = 1e-4;

const TORSO_JOINTS = [Joint.spine1, Joint.spine2, Joint.spine3, Joint.neck, Joint.head, Joint.left_collar, Joint.right_collar] as const;
const SIDES: readonly Side[] = ['left', 'right'];
const IDENTITY_Q64 = new Float64Array([0, 0, 0, 1]);
/** A found hand blends back no faster than this (m/s), however short recoverSeconds is. */
const RECOVER_SPEED = 1.2;

/** dst[at..at+n) = src[0..n): an element loop (no view objects on the per-frame path). */
function copy(dst: Float64Array | Float32Array, at: number, src: ArrayLike<number>, n: number): void {
  for (let i = 0; i < n; i++) dst[at + i] = src[i]!;
}

/** Heading (twist about +y) of a rotation, as a quaternion. */
function headingOf(out: quat, q: ArrayLike<number>): quat {
  const y = q[1]!;
  const w = q[3]!;
  const n = Math.sqrt(y * y + w * w); // (Math.hypot allocates its arguments in V8)
  if (n < 1e-9) return quat.identity(out);
  // Element writes, not quat.set: deep in the inlined per-frame path V8 may not inline a call,
  // and then boxes each double argument (a heap allocation).
  out[0] = 0;
  out[1] = y / n;
  out[2] = 0;
  out[3] = w / n;
  return out;
}

/** HandState and PointState `times` before anything is lost or found (see PointState.times). */
const FRESH_TIMES: readonly number[] = [-Infinity, -Infinity, 0.25, 0];

/** Per-hand state of the lost-tracking and device-switch logic. */
class HandState {
  status: HandTracking = 'relaxed';
  device: HandDevice | null = null;
  /** As PointState.times. */
  readonly times = Float64Array.from(FRESH_TIMES);
  readonly heldLocal = new Float64Array(3); // wrist - head, in the heading frame
  readonly heldLocalRot = new Float64Array(4); // heading^-1 * wrist rotation
  readonly fromPos = new Float64Array(3);
  readonly fromRot = new Float64Array(4);
  readonly pos = new Float64Array(3); // effective wrist pose this frame
  readonly rot = new Float64Array([0, 0, 0, 1]);
  everTracked = false;

  forget(): void {
    this.status = 'relaxed';
    this.device = null;
    this.times.set(FRESH_TIMES);
    this.everTracked = false;
  }
}

/** Per-point state of five-point mode's lost-tracking logic (a wrist or an ankle: positions only). */
class PointState {
  status: HandTracking = 'relaxed';
  /**
   * [lost at (s), recovering from (s), recovering for (s), this frame's weight (0..1): how far a
   * lost point has eased from its held place to its relaxed one, or a found one blended back]: in
   * a typed array, as doubles in object fields and doubles passed to calls are boxed on the
   * per-frame path (seen by the pipeline bench).
   */
  readonly times = Float64Array.from(FRESH_TIMES);
  everTracked = false;
  /** Held: a wrist's offset from the head, an ankle's world position. */
  readonly held = new Float64Array(3);
  /** Recovering: the substitute's offset from the found point, decaying to zero. */
  readonly from = new Float64Array(3);
  /** The effective position this frame. */
  readonly pos = new Float64Array(3);

  forget(): void {
    this.status = 'relaxed';
    this.times.set(FRESH_TIMES);
    this.everTracked = false;
  }
}

const POINT_TRACKING = ['left', 'right', 'leftFoot', 'rightFoot'] as const;
/** Indices into PointState.times. */
const LOST_AT = 0;
const RECOVER_AT = 1;
const RECOVER_FOR = 2;
const WEIGHT = 3;

export class Manikin {
  readonly pose = new ManikinPose();
  private _body: Body;
  private _scale = 1;
  private readonly _timing: 'smooth' | 'latest';
  private readonly _hold: number;
  private readonly _relax: number;
  private readonly _recover: number;
  private readonly _teleport: number;
  private readonly _teleportTurn: number;
  /** cos(half the teleport turn): |q1 . q2| below it is a larger turn. */
  private readonly _teleportCos: number;
  private readonly _maxGap: number;
  private readonly _period: number;
  readonly mode: ManikinMode;
  private readonly _fivePoint: boolean;
  /** Position numbers the network takes per step (9, or 15 for five points). */
  private readonly _np: number;
  private readonly _softness: number;
  /** Five-point mode: this frame's ankles (left, right). */
  private readonly _feet = new Float64Array(6);
  /** Five-point mode: the wrists' and ankles' tracking (left, right wrist; left, right ankle). */
  private readonly _points = [new PointState(), new PointState(), new PointState(), new PointState()] as const;

  // Trackers after device offsets: head joint and the two effective wrists.
  private readonly _head = new Float64Array(3);
  private readonly _headRot = new Float64Array([0, 0, 0, 1]);
  private readonly _hands = [new HandState(), new HandState()] as const;
  private readonly _raw = new Float64Array(3);
  private readonly _rawRot = new Float64Array(4);
  private _lastTime = Number.NaN;
  // Times handed to the per-frame methods through fields, not arguments: V8 boxes a double passed
  // to a call it does not inline (a heap allocation per call); a double field is stored in place.
  private _frameTime = 0.5;
  private _solveTime = 0.5;
  private readonly _lastHead = new Float64Array(3);
  private readonly _lastHeadRot = new Float64Array(4);
  // The previous frame's effective tracker poses (for resampling to network ticks).
  private readonly _prevPos = new Float64Array(MAX_POINT_NUMBERS);
  private readonly _prevRot = new Float64Array(12);
  private readonly _curPos = new Float64Array(MAX_POINT_NUMBERS);
  private readonly _curRot = new Float64Array(12);

  // Network scheduling.
  private _nextTick = Number.NaN;
  private readonly _tickPos = new Float32Array(MAX_POINT_NUMBERS);
  /** The tick's interpolation weight, at [WEIGHT] (slerp64 reads it there). */
  private readonly _tickWeight = new Float64Array(WEIGHT + 1);
  private readonly _tickRot = new Float32Array(12);
  private readonly _lastTickPos = new Float32Array(MAX_POINT_NUMBERS);
  private readonly _lastTickRot = new Float32Array(12);
  private _haveLastTick = false;
  private readonly _queuePos = [new Float32Array(MAX_POINT_NUMBERS), new Float32Array(MAX_POINT_NUMBERS)];
  private readonly _queueRot = [new Float32Array(12), new Float32Array(12)];
  private readonly _queuePrevPos = [new Float32Array(MAX_POINT_NUMBERS), new Float32Array(MAX_POINT_NUMBERS)];
  private readonly _queuePrevRot = [new Float32Array(12), new Float32Array(12)];
  private readonly _queueTime = new Float64Array(2);
  private _queued = 0;
  private _busy: Promise<void> | null = null;
  private _epoch = 0;
  private _networkError: Error | null = null;
  private readonly _stepOut = new NetworkOutput();
  private readonly _outA = new NetworkOutput();
  private readonly _outB = new NetworkOutput();
  private _outputs = 0;
  private _collect: TickCollector | null = null;
  private _primeNext = true;
  private readonly _firstPos = new Float32Array(MAX_POINT_NUMBERS);
  private readonly _firstRot = new Float32Array(12);
  private readonly _firstPrevPos = new Float32Array(MAX_POINT_NUMBERS);
  private readonly _firstPrevRot = new Float32Array(12);

  // Solve buffers.
  private readonly _in = new BodyInput();
  private readonly _res = new BodyResult();
  private readonly _states = [new LimbState(), new LimbState(), new LimbState(), new LimbState()] as const;
  private readonly _fkPos = new Float64Array(3 * JOINT_COUNT);
  private readonly _fkRot = new Float64Array(4 * JOINT_COUNT);
  private readonly _local = new Float64Array(4 * JOINT_COUNT);
  private readonly _zero = new Float64Array(3);
  private readonly _restShoulder = [new Float64Array(3), new Float64Array(3)];
  private readonly _restHip = [new Float64Array(3), new Float64Array(3)];
  /** Five-point mode: the body's left (x, z; unit) from the points, for the relaxed places. */
  private readonly _lateral = new Float64Array([1, 0]);
  private _armLength = [0.55, 0.55];
  private readonly _reach = [0.55, 0.55, 0.8, 0.8];

  private constructor(
    readonly network: NetworkModel,
    readonly solver: LimbSolver,
    options: ManikinOptions,
  ) {
    this._timing = options.outputTiming ?? 'smooth';
    this._hold = options.holdSeconds ?? 0.3;
    this._relax = options.relaxSeconds ?? 0.8;
    this._recover = options.recoverSeconds ?? 0.25;
    this._teleport = options.teleportDistance ?? 0.5;
    this._teleportTurn = ((options.teleportTurnDegrees ?? 60) * Math.PI) / 180;
    this._teleportCos = Math.cos(this._teleportTurn / 2);
    this._maxGap = options.maxGapSeconds ?? 0.5;
    this._period = 1 / network.info.fps;
    this.mode = network.info.fivePoint ? 'five-point' : 'three-point';
    this._fivePoint = network.info.fivePoint;
    this._np = 3 * network.info.points;
    this._softness = network.info.kneeSoftness;
    this._body = options.body ?? defaultBody();
    this.setBody(this._body);
  }

  /** Load the model and the solver (errors name the file at fault) and make a pipeline. */
  static async create(options: ManikinOptions = {}): Promise<Manikin> {
    // Bundled next to the compiled library (dist/models/, copied from public/models/ at build).
    const mode = options.mode;
    if (mode !== undefined && mode !== 'three-point' && mode !== 'five-point') throw new RangeError(`createManikin: mode must be 'three-point' or 'five-point', got ${String(mode)}`);
    // (Each URL a literal `new URL(..., import.meta.url)`, so bundlers such as Vite emit both files.)
    const model = options.model ?? (mode === 'five-point' ? new URL('../models/manikin-5p.onnx', import.meta.url) : new URL('../models/manikin-s.onnx', import.meta.url));
    const [network, solver] = await Promise.all([NetworkModel.load(model, options.network), LimbSolver.load(options.solver)]);
    if (mode !== undefined && network.info.fivePoint !== (mode === 'five-point')) {
      const what = describeSource(model);
      solver.dispose();
      await network.dispose();
      throw new ModelLoadError(what, `is a ${network.info.fivePoint ? 'five' : 'three'}-point model (kind ${network.info.kind}); mode '${mode}' needs a ${mode} model (${mode === 'five-point' ? 'manikin-5p or direct-5p' : 'manikin-s or direct'})`);
    }
    return new Manikin(network, solver, options);
  }

  get body(): Body {
    return this._body;
  }

  /** The network's input scale: the model's reference height over the body's rest head height. */
  get scale(): number {
    return this._scale;
  }

  /** Use `body` from now on (the solver's limbs, the network's input scale, the relaxed pose). */
  setBody(body: Body): void {
    this._body = body;
    this.solver.setBody(body);
    this._scale = this.network.info.referenceHeight / restHeadHeight(body);
    const rest = new Float64Array(4 * JOINT_COUNT);
    for (let j = 0; j < JOINT_COUNT; j++) rest[4 * j + 3] = 1;
    forwardKinematics(body.offsets, this._zero, rest, this._fkPos, this._fkRot);
    for (let s = 0; s < 2; s++) {
      const [shoulder, elbow, wrist] = LIMB_JOINTS[s]!;
      for (let k = 0; k < 3; k++) this._restShoulder[s]![k] = this._fkPos[3 * shoulder + k]! - this._fkPos[3 * Joint.head + k]!;
      const hip = LIMB_JOINTS[2 + s]![0];
      for (let k = 0; k < 3; k++) this._restHip[s]![k] = this._fkPos[3 * hip + k]! - this._fkPos[3 * Joint.head + k]!;
      const len = (j: number) => Math.hypot(body.offsets[3 * j]!, body.offsets[3 * j + 1]!, body.offsets[3 * j + 2]!);
      this._armLength[s] = len(elbow) + len(wrist);
      this._reach[s] = this.solver.reach(s).maxDistance;
    }
    for (let l = 2; l < 4; l++) this._reach[l] = this.solver.reach(l).maxDistance;
  }

  /**
   * Start over, as for a new session: forget the last frame's time, the hands' tracking state
   * and the network's state (the body stays).
   */
  reset(): void {
    this._resetStream();
    this._lastTime = Number.NaN;
    for (const h of this._hands) h.forget();
    for (const p of this._points) p.forget();
    this.pose.valid = false;
  }

  /** A fresh stream inside a session: the network's state, the schedule and the solver's continuity. */
  private _resetStream(): void {
    this._epoch++;
    this.network.reset();
    this._primeNext = true;
    this._nextTick = Number.NaN;
    this._haveLastTick = false;
    this._queued = 0;
    this._outputs = 0;
    for (let i = 0; i < 4; i++) this._states[i]!.reset();
    this.pose.reset = true;
  }

  /**
   * A display frame: solve with whatever network output is ready (never waits). With
   * `{ network: false }` no network step is started for this frame (the body is solved from the
   * outputs at hand; the steps it skipped are not run later): for extra frames an app renders
   * between network ticks, and for measuring the display path alone.
   */
  update(frame: TrackerFrame | FivePointFrame, options?: { network?: boolean }): ManikinPose {
    if (this._ingest(frame, options === undefined || options.network !== false)) {
      this._solveTime = frame.time;
      this._solve();
    }
    return this.pose;
  }

  /** A frame, after the network has run every tick due by its time (offline use, tests). */
  async updateAsync(frame: TrackerFrame | FivePointFrame): Promise<ManikinPose> {
    if (this._ingest(frame)) {
      await this.settle();
      this._solveTime = frame.time;
      this._solve();
    }
    return this.pose;
  }

  /** Wait until every queued network step has run. */
  async settle(): Promise<void> {
    while (this._busy) await this._busy;
    if (this._networkError) {
      const e = this._networkError;
      this._networkError = null;
      throw e;
    }
  }

  // ---------------------------------------------------------------------------------------
  // Input.

  private _reject(reason: string): false {
    this.pose.accepted = false;
    this.pose.reason = reason;
    this.pose.reset = false;
    return false;
  }

  private _ingest(frame: TrackerFrame | FivePointFrame, network = true): boolean {
    // (No optional chaining here: V8 boxes the double that `frame?.time` reads, a heap
    // allocation per frame: docs/RESULTS.md, Pipeline.)
    if (frame === null || frame === undefined) return this._reject('no frame (null or undefined)');
    const t = frame.time;
    if (!isFiniteNumber(t)) return this._reject(`frame.time is ${String(t)}`);
    if (this._lastTime === this._lastTime && t <= this._lastTime) return this._reject(`frame at ${t} s is not after the last frame (${this._lastTime} s): late or out of order`);
    if (!frame.head) return this._reject('head not tracked: the pose is held');
    if (this._fivePoint) {
      // Positions of the joints (a device pose with its orientation moved to its joint first); no
      // heading from the head's orientation.
      const bad = pointsProblem(frame as FivePointFrame, this._points);
      if (bad) return this._reject(bad);
      const head = frame.head as PointInput;
      pointJoint(head, null, this._head, this._rawRot);
    } else {
      const f = frame as TrackerFrame;
      const head = f.head!;
      const bad = poseProblem('head', head) ?? (f.left ? poseProblem('left', f.left) : null) ?? (f.right ? poseProblem('right', f.right) : null);
      if (bad) return this._reject(bad);
      applyOffset(head.position, head.orientation, headOffset(head.device ?? 'headset'), this._head, this._headRot);
    }
    this.pose.reset = false;
    // A new stream on the first frame, after a gap, a teleport or a recentre.
    let fresh = this._lastTime !== this._lastTime || t - this._lastTime > this._maxGap;
    if (!fresh) {
      // Squared distance and the quaternions' dot against precomputed bounds: no Math calls
      // here (V8 boxes the doubles of builtin calls on this per-frame path).
      const dx = this._head[0]! - this._lastHead[0]!, dy = this._head[1]! - this._lastHead[1]!, dz = this._head[2]! - this._lastHead[2]!;
      const d = this._headRot, e = this._lastHeadRot;
      let dot = d[0]! * e[0]! + d[1]! * e[1]! + d[2]! * e[2]! + d[3]! * e[3]!;
      if (dot < 0) dot = -dot;
      fresh = dx * dx + dy * dy + dz * dz > this._teleport * this._teleport || dot < this._teleportCos;
    }
    if (fresh) this._resetStream();
    this._frameTime = t;
    if (this._fivePoint) {
      const f = frame as FivePointFrame;
      const feet = f.feet;
      this._point(0, f.left, fresh);
      this._point(1, f.right, fresh);
      this._point(2, feet ? feet.left : null, fresh);
      this._point(3, feet ? feet.right : null, fresh);
      this._relaxPoints();
      for (let s = 0; s < 2; s++) {
        const h = this._hands[s]!;
        copy(h.pos, 0, this._points[s]!.pos, 3);
        h.status = this._points[s]!.status;
        h.everTracked = true;
      }
      copy(this._feet, 0, this._points[2]!.pos, 3);
      copy(this._feet, 3, this._points[3]!.pos, 3);
      copy(this._curPos, 9, this._feet, 6);
    } else {
      const f = frame as TrackerFrame;
      for (let s = 0; s < 2; s++) this._hand(s, f[SIDES[s]!], fresh);
    }
    // Effective tracker poses for the network.
    copy(this._curPos, 0, this._head, 3);
    copy(this._curRot, 0, this._headRot, 4);
    for (let s = 0; s < 2; s++) {
      copy(this._curPos, 3 + 3 * s, this._hands[s]!.pos, 3);
      copy(this._curRot, 4 + 4 * s, this._hands[s]!.rot, 4);
    }
    if (network) this._schedule(t, fresh);
    else if (fresh || this._nextTick !== this._nextTick) this._nextTick = t;
    else while (this._nextTick <= t + TICK_SLACK) this._nextTick += this._period;
    this._lastTime = t;
    copy(this._lastHead, 0, this._head, 3);
    copy(this._lastHeadRot, 0, this._headRot, 4);
    copy(this._prevPos, 0, this._curPos, this._np);
    copy(this._prevRot, 0, this._curRot, 12);
    this.pose.accepted = true;
    this.pose.reason = null;
    return true;
  }

  private readonly _h = quat.create();
  private readonly _hInv = quat.create();
  private readonly _v = vec3.create();
  private readonly _q = quat.create();
  private readonly _q2 = quat.create();
  private readonly _s64 = new Float64Array(4);
  /** The heading turn (cos, sin about +y) `_relaxedWrist` uses. */
  private readonly _turn = new Float64Array([1, 0]);
  private readonly _relaxAt = new Float64Array(3);

  /**
   * The relaxed pose of a hand: hanging beside the body, relative to the head's heading `_h`
   * (0, hy, 0, hw). Written out on numbers (no gl-matrix calls with computed arguments: V8 boxes
   * a double passed to a call it does not inline, and this runs on every frame a hand is lost).
   */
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
   * The blend back this frame: its weight into times[WEIGHT] (smoothstep, 0 to 1) and `pos` =
   * `_raw` + from (1 - weight); true when it is done. (smoothstep written out: a double passed to
   * a call V8 does not inline is boxed.)
   */
  private _recoverPosition(times: Float64Array, from: Float64Array, pos: Float64Array): boolean {
    let a = (this._frameTime - times[RECOVER_AT]!) / times[RECOVER_FOR]!;
    a = a <= 0 ? 0 : a >= 1 ? 1 : a * a * (3 - 2 * a);
    times[WEIGHT] = a;
    for (let c = 0; c < 3; c++) pos[c] = this._raw[c]! + from[c]! * (1 - a);
    return a >= 1;
  }

  /** A lost hand or point this frame: how far it has eased (times[WEIGHT]: 0 while held) and its status. */
  private _lostStatus(times: Float64Array): HandTracking {
    const since = this._frameTime - times[LOST_AT]!;
    let a = (since - this._hold) / this._relax;
    a = a <= 0 ? 0 : a >= 1 ? 1 : a * a * (3 - 2 * a);
    times[WEIGHT] = a;
    return since < this._hold ? 'held' : a < 1 ? 'easing' : 'relaxed';
  }

  private _hand(s: number, input: HandInput | null | undefined, fresh: boolean): void {
    const t = this._frameTime;
    const h = this._hands[s]!;
    headingOf(this._h, this._headRot);
    quat.invert(this._hInv, this._h);
    if (input) {
      const device = input.device ?? 'controller';
      applyOffset(input.position, input.orientation, handOffset(device, SIDES[s]!, input.profile), this._raw, this._rawRot);
      const switched = h.device !== null && h.device !== device;
      if (!fresh && h.everTracked && (h.status !== 'tracked' && h.status !== 'recovering' || switched)) {
        // Blend back: the difference between the substitute (or the other device's) pose and
        // the tracker decays to zero, so the hand follows the tracker's motion meanwhile.
        // (Inline, not a helper: a function run only when a hand is found stays in V8's
        // interpreter, which boxes every double it computes.)
        h.times[RECOVER_AT] = t;
        for (let c = 0; c < 3; c++) h.fromPos[c] = h.pos[c]! - this._raw[c]!;
        const gap = Math.sqrt(h.fromPos[0]! * h.fromPos[0]! + h.fromPos[1]! * h.fromPos[1]! + h.fromPos[2]! * h.fromPos[2]!);
        h.times[RECOVER_FOR] = this._recover > gap / RECOVER_SPEED ? this._recover : gap / RECOVER_SPEED;
        quat.invert(this._q, this._rawRot as unknown as quat);
        quat.multiply(this._q, h.rot as unknown as quat, this._q);
        for (let k = 0; k < 4; k++) h.fromRot[k] = this._q[k]!;
        h.status = 'recovering';
      } else if (fresh || !h.everTracked) {
        h.status = 'tracked';
      }
      h.device = device;
      h.everTracked = true;
      if (h.status === 'recovering') {
        const done = this._recoverPosition(h.times, h.fromPos, h.pos);
        // (slerp64: gl-matrix's shared slerp, met with both kinds of typed array, boxes)
        slerp64(this._s64, h.fromRot, 0, IDENTITY_Q64, 0, h.times);
        quat.multiply(this._q, this._s64 as unknown as quat, this._rawRot as unknown as quat);
        quat.normalize(this._q, this._q);
        for (let k = 0; k < 4; k++) h.rot[k] = this._q[k]!;
        if (done) h.status = 'tracked';
      } else {
        copy(h.pos, 0, this._raw, 3);
        copy(h.rot, 0, this._rawRot, 4);
      }
    } else {
      if (!h.everTracked) {
        h.status = 'relaxed';
        this._relaxed(s, h.pos, h.rot);
      } else {
        if (h.status === 'tracked' || h.status === 'recovering') {
          h.status = 'held';
          h.times[LOST_AT] = t;
          // Remember the hand relative to the head's heading when it was last seen (the
          // previous frame's head), so it moves with the body from there.
          headingOf(this._q2, this._lastHeadRot);
          quat.invert(this._q2, this._q2);
          vec3.set(this._v, h.pos[0]! - this._lastHead[0]!, h.pos[1]! - this._lastHead[1]!, h.pos[2]! - this._lastHead[2]!);
          vec3.transformQuat(this._v, this._v, this._q2);
          for (let k = 0; k < 3; k++) h.heldLocal[k] = this._v[k]!;
          quat.multiply(this._q, this._q2, h.rot as unknown as quat);
          for (let k = 0; k < 4; k++) h.heldLocalRot[k] = this._q[k]!;
        }
        this._relaxed(s, h.fromPos, h.fromRot); // the relaxed pose (into the scratch from*)
        // Held pose in the world, from the current head.
        vec3.transformQuat(this._v, h.heldLocal as unknown as vec3, this._h);
        quat.multiply(this._q, this._h, h.heldLocalRot as unknown as quat);
        h.status = this._lostStatus(h.times);
        const a = h.times[WEIGHT]!;
        for (let k = 0; k < 3; k++) h.pos[k] = this._head[k]! + this._v[k]! + (h.fromPos[k]! - this._head[k]! - this._v[k]!) * a;
        for (let k = 0; k < 4; k++) this._s64[k] = this._q[k]!;
        slerp64(h.rot, this._s64, 0, h.fromRot, 0, h.times);
      }
    }
    this.pose.tracking[SIDES[s]!] = h.status;
  }

  /**
   * Five-point mode's wrist or ankle `k` (left, right wrist; left, right ankle) this frame: the
   * point when it is tracked (blended back for a while when just found); else its held place (a
   * wrist at its offset from the head, an ankle where it was in the world, moved with the head by
   * a teleport or gap) and how far it has eased from there (`_relaxPoints` then eases it).
   */
  private _point(k: number, p: PointInput | null | undefined, fresh: boolean): void {
    const t = this._frameTime;
    const s = this._points[k]!;
    const st = s.times;
    if (p) {
      if (k < 2) pointJoint(p, SIDES[k]!, this._raw, this._rawRot);
      else copy(this._raw, 0, p.position, 3);
      if (!fresh && s.everTracked && s.status !== 'tracked' && s.status !== 'recovering') {
        // (Inline as in `_hand`.)
        st[RECOVER_AT] = t;
        for (let c = 0; c < 3; c++) s.from[c] = s.pos[c]! - this._raw[c]!;
        const gap = Math.sqrt(s.from[0]! * s.from[0]! + s.from[1]! * s.from[1]! + s.from[2]! * s.from[2]!);
        st[RECOVER_FOR] = this._recover > gap / RECOVER_SPEED ? this._recover : gap / RECOVER_SPEED;
        s.status = 'recovering';
      } else if (fresh || !s.everTracked) {
        s.status = 'tracked';
      }
      s.everTracked = true;
      if (s.status === 'recovering') {
        if (this._recoverPosition(st, s.from, s.pos)) s.status = 'tracked';
      } else {
        copy(s.pos, 0, this._raw, 3);
      }
    } else {
      // (A point never tracked is rejected before this.)
      if (s.status === 'tracked' || s.status === 'recovering') {
        s.status = 'held';
        st[LOST_AT] = t;
        if (k < 2) for (let c = 0; c < 3; c++) s.held[c] = s.pos[c]! - this._lastHead[c]!;
        else copy(s.held, 0, s.pos, 3);
      }
      // A teleport or gap (on this frame or while lost) moves a held ankle with the head.
      if (fresh && k >= 2) for (let c = 0; c < 3; c++) s.held[c] = s.held[c]! + this._head[c]! - this._lastHead[c]!;
      s.status = this._lostStatus(st);
      for (let c = 0; c < 3; c++) s.pos[c] = k < 2 ? this._head[c]! + s.held[c]! : s.held[c]!;
    }
    this.pose.tracking[POINT_TRACKING[k]!] = s.status;
  }

  /**
   * Five-point mode: each lost point eased from its held place toward its relaxed place, from
   * the head and the body's heading (the left-right direction of the points, the lost ones at
   * their held places), so it needs no solved pose: a wrist hanging below its rest shoulder, as
   * in three-point mode; an ankle at its rest hip's distance to the side of the head, below the
   * head front to back, at the height it was lost at.
   */
  private _relaxPoints(): void {
    const p = this._points;
    const lx = p[0].pos[0]! + p[2].pos[0]! - p[1].pos[0]! - p[3].pos[0]!;
    const lz = p[0].pos[2]! + p[2].pos[2]! - p[1].pos[2]! - p[3].pos[2]!;
    const n = Math.sqrt(lx * lx + lz * lz);
    if (n > 1e-3) {
      this._lateral[0] = lx / n;
      this._lateral[1] = lz / n;
    }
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

  // ---------------------------------------------------------------------------------------
  // The network, at its own rate.

  private _schedule(t: number, fresh: boolean): void {
    if (fresh || this._nextTick !== this._nextTick) this._nextTick = t;
    const t0 = this._lastTime;
    // A tick up to TICK_SLACK after the frame counts as due (frame times in files are rounded).
    while (this._nextTick <= t + TICK_SLACK) {
      const w = fresh || t0 !== t0 || t <= t0 ? 1 : Math.min(1, (this._nextTick - t0) / (t - t0));
      for (let i = 0; i < this._np; i++) this._tickPos[i] = this._prevPos[i]! + (this._curPos[i]! - this._prevPos[i]!) * w;
      // (slerp64 on offsets: no subarray views, no gl-matrix slerp shared with Float32 arrays.)
      this._tickWeight[WEIGHT] = w;
      for (let k = 0; k < 3; k++) {
        slerp64(this._s64, this._prevRot, 4 * k, this._curRot, 4 * k, this._tickWeight);
        for (let c = 0; c < 4; c++) this._tickRot[4 * k + c] = this._s64[c]!;
      }
      if (!this._haveLastTick) {
        this._lastTickPos.set(this._tickPos);
        this._lastTickRot.set(this._tickRot);
        this._haveLastTick = true;
      }
      this._enqueue(this._nextTick);
      this._lastTickPos.set(this._tickPos);
      this._lastTickRot.set(this._tickRot);
      this._nextTick += this._period;
      fresh = false;
    }
    if (!this._collect) this._pump();
  }

  private _enqueue(time: number): void {
    if (this._collect) {
      this._collect.push(time, this._tickPos, this._tickRot, this._epoch);
      return;
    }
    // At most two pending steps; a third replaces the newest (inference that cannot keep up
    // skips ticks instead of falling further behind).
    const i = this._queued < 2 ? this._queued++ : 1;
    this._queuePos[i]!.set(this._tickPos);
    this._queueRot[i]!.set(this._tickRot);
    this._queuePrevPos[i]!.set(this._lastTickPos);
    this._queuePrevRot[i]!.set(this._lastTickRot);
    this._queueTime[i] = time;
  }

  private _pump(): void {
    if (this._busy || this._queued === 0) return;
    const epoch = this._epoch;
    const time = this._queueTime[0]!;
    // A stream's first step is preceded by the model's priming steps on that frame.
    // (The queue shifts below, before the priming ends: the first step's inputs are copied.)
    let run: Promise<NetworkOutput>;
    if (this._primeNext && this.network.info.primeSteps > 0) {
      this._firstPos.set(this._queuePos[0]!);
      this._firstRot.set(this._queueRot[0]!);
      this._firstPrevPos.set(this._queuePrevPos[0]!);
      this._firstPrevRot.set(this._queuePrevRot[0]!);
      const scale = this._scale;
      run = this.network.prime(this._firstPos, this._firstRot, scale).then(() => this.network.step(this._firstPos, this._firstRot, this._firstPrevPos, this._firstPrevRot, scale, this._stepOut));
    } else {
      run = this.network.step(this._queuePos[0]!, this._queueRot[0]!, this._queuePrevPos[0]!, this._queuePrevRot[0]!, this._scale, this._stepOut);
    }
    this._primeNext = false;
    // Shift the queue (the step above copied its inputs already).
    if (this._queued === 2) {
      this._queuePos[0]!.set(this._queuePos[1]!);
      this._queueRot[0]!.set(this._queueRot[1]!);
      this._queuePrevPos[0]!.set(this._queuePrevPos[1]!);
      this._queuePrevRot[0]!.set(this._queuePrevRot[1]!);
      this._queueTime[0] = this._queueTime[1]!;
    }
    this._queued--;
    this._busy = run.then(
      (out) => {
        this._busy = null;
        if (epoch === this._epoch) {
          out.time = time;
          this._outA.copyFrom(this._outB);
          this._outB.copyFrom(out);
          this._outputs++;
        }
        this._pump();
      },
      (e: unknown) => {
        this._busy = null;
        this._networkError = e instanceof Error ? e : new Error(String(e));
      },
    );
  }

  // ---------------------------------------------------------------------------------------
  // The solve, every display frame.

  private _blend(t: number): number {
    if (this._outputs < 2) return 1;
    if (this._timing === 'latest') return 1;
    return smoothstepLinear((t - this._outB.time) / this._period);
  }

  /** The body at `_solveTime`. */
  private _solve(): void {
    const t = this._solveTime;
    const pose = this.pose;
    pose.time = t;
    if (this._outputs === 0) {
      // No network output yet (the very first frames): keep the last pose, mark it.
      pose.reason = this._networkError ? `the network failed: ${this._networkError.message}` : pose.valid ? null : 'waiting for the first network output';
      return;
    }
    const a = this._blend(t);
    const A = this._outputs >= 2 ? this._outA : this._outB;
    const B = this._outB;
    const local = this._local;
    local.fill(0);
    for (let j = 0; j < JOINT_COUNT; j++) local[4 * j + 3] = 1;
    slerpInto(local, 0, A.rootRotation, 0, B.rootRotation, 0, a, this._q);
    if (!this.network.info.solver) {
      for (let j = 1; j < JOINT_COUNT; j++) slerpInto(local, 4 * j, A.localRotations, 4 * j, B.localRotations, 4 * j, a, this._q);
      this._placeRoot(local);
      forwardKinematics(this._body.offsets, pose.rootPosition, local, this._fkPos, this._fkRot);
      pose.localRotations.set(local);
      pose.worldPositions.set(this._fkPos);
      pose.limbFlags.fill(0);
    } else {
      for (let k = 0; k < TORSO_COUNT; k++) slerpInto(local, 4 * TORSO_JOINTS[k]!, A.torsoRotations, 4 * k, B.torsoRotations, 4 * k, a, this._q);
      this._placeRoot(local);
      this._reachAssist(local);
      const inp = this._in;
      inp.rootPosition.set(pose.rootPosition);
      inp.localRotations.set(local);
      for (let l = 0; l < 4; l++) {
        const limb = inp.limbs[l]!;
        const c = A.swivelCosSin[2 * l]! + (B.swivelCosSin[2 * l]! - A.swivelCosSin[2 * l]!) * a;
        const s = A.swivelCosSin[2 * l + 1]! + (B.swivelCosSin[2 * l + 1]! - A.swivelCosSin[2 * l + 1]!) * a;
        inp.setSwivel(l, Math.atan2(s, c));
        if (l < 2) {
          const h = this._hands[l]!;
          limb.targetPosition.set(h.pos);
          // Five points: the wrist rotation is the network's (the points have none).
          if (this._fivePoint) slerpInto(limb.targetRotation, 0, A.wristRotations, 4 * l, B.wristRotations, 4 * l, a, this._q);
          else limb.targetRotation.set(h.rot);
          limb.aim.fill(0);
        } else {
          const k = l - 2;
          let n = 0;
          for (let c3 = 0; c3 < 3; c3++) {
            limb.targetPosition[c3] = this._fivePoint ? this._feet[3 * k + c3]! : A.ankleTargets[3 * k + c3]! + (B.ankleTargets[3 * k + c3]! - A.ankleTargets[3 * k + c3]!) * a;
            const d = A.toeDirections[3 * k + c3]! + (B.toeDirections[3 * k + c3]! - A.toeDirections[3 * k + c3]!) * a;
            limb.aim[c3] = d;
            n += d * d;
          }
          n = Math.sqrt(n) || 1;
          for (let c3 = 0; c3 < 3; c3++) limb.aim[c3] = limb.aim[c3]! / n;
          this._softenReach(l, limb.targetPosition);
          limb.targetRotation.fill(0);
          limb.targetRotation[3] = 1;
        }
      }
      this.solver.solveBody(inp, this._res, this._states);
      pose.localRotations.set(this._res.localRotations);
      pose.worldPositions.set(this._res.worldPositions);
      pose.limbFlags.set(this._res.flags);
      for (let k = 0; k < 2; k++) pose.contacts[k] = A.contacts[k]! + (B.contacts[k]! - A.contacts[k]!) * a;
    }
    for (let k = 0; k < 4; k++) pose.rootRotation[k] = local[k]!;
    pose.valid = true;
  }

  /** Soft knees (the model's knee softness) on the target of leg `l`, about its hip (FK of `_placeRoot`). */
  private _softenReach(l: number, target: Float64Array): void {
    const base = LIMB_JOINTS[l]![0];
    const dMax = this._reach[l]!;
    const root = this.pose.rootPosition;
    const fp = this._fkPos;
    const v = this._va;
    for (let k = 0; k < 3; k++) v[k] = target[k]! - root[k]! - fp[3 * base + k]!;
    const d = vec3.length(v);
    const soft = this._softness;
    const knee = dMax - soft;
    if (!(soft > 0) || !(d > knee) || !(d > 1e-12)) return;
    const dn = Math.min(dMax - soft * Math.exp(-(d - knee) / soft), dMax - KNEE_LEAST_GAP);
    const r = dn / d;
    for (let k = 0; k < 3; k++) target[k] = root[k]! + fp[3 * base + k]! + v[k]! * r;
  }

  private readonly _va = vec3.create();
  private readonly _vb = vec3.create();
  private readonly _vn = vec3.create();
  /**
   * Reach assist (Python `torch_kinematics.reach_collar`): where the torso leaves a wrist target
   * beyond the arm's reach, the collar turns (about its joint, at most 35 deg) in the plane of
   * collar, shoulder and target until the shoulder is within reach, as a reaching person's
   * shoulder girdle does. Uses the FK of `_placeRoot` (root at the origin).
   */
  private _reachAssist(local: Float64Array): void {
    const fp = this._fkPos;
    const root = this.pose.rootPosition;
    for (let s = 0; s < 2; s++) {
      const c = Joint.left_collar + s;
      const sh = LIMB_JOINTS[s]![0];
      const w = this._hands[s]!.pos;
      const a = this._va;
      const b = this._vb;
      let d2 = 0;
      for (let k = 0; k < 3; k++) {
        a[k] = fp[3 * sh + k]! - fp[3 * c + k]!;
        b[k] = w[k]! - root[k]! - fp[3 * c + k]!;
        const dk = w[k]! - root[k]! - fp[3 * sh + k]!;
        d2 += dk * dk;
      }
      const want = this._reach[s]! * (1 - REACH_MARGIN);
      const r = vec3.length(a);
      const bigL = vec3.length(b);
      vec3.cross(this._vn, a, b);
      const sinN = vec3.length(this._vn);
      if (!(Math.sqrt(d2) > want && sinN > 1e-9 && r > 1e-6 && bigL > 1e-6)) continue;
      const phi0 = Math.atan2(sinN, vec3.dot(a, b));
      const cosPhi = Math.min(1 - 1e-7, Math.max(-1 + 1e-7, (bigL * bigL + r * r - want * want) / (2 * r * bigL)));
      const theta = Math.min(REACH_MAX_TURN, Math.max(0, phi0 - Math.acos(cosPhi)));
      if (theta <= 0) continue;
      // The turn (axis vn / sinN, angle theta) times the collar's world rotation, then the
      // parent's inverse in front: the collar's new local rotation. Written out on locals, the
      // same operations as gl-matrix's setAxisAngle, multiply and normalize: those functions are
      // shared by every caller with every kind of array, and through them this branch (taken on
      // every frame an arm reaches past the torso) boxed numbers (about 24 B a frame, measured
      // by the pipeline bench in five-point mode).
      const fr = this._fkRot;
      const k = Math.sin(theta / 2) / sinN;
      const tx = this._vn[0]! * k, ty = this._vn[1]! * k, tz = this._vn[2]! * k, tw = Math.cos(theta / 2);
      const cx = fr[4 * c]!, cy = fr[4 * c + 1]!, cz = fr[4 * c + 2]!, cw = fr[4 * c + 3]!;
      const wx = tx * cw + tw * cx + ty * cz - tz * cy;
      const wy = ty * cw + tw * cy + tz * cx - tx * cz;
      const wz = tz * cw + tw * cz + tx * cy - ty * cx;
      const ww = tw * cw - tx * cx - ty * cy - tz * cz;
      const p = PARENTS[c]!;
      const px = -fr[4 * p]!, py = -fr[4 * p + 1]!, pz = -fr[4 * p + 2]!, pw = fr[4 * p + 3]!;
      const lx = px * ww + pw * wx + py * wz - pz * wy;
      const ly = py * ww + pw * wy + pz * wx - px * wz;
      const lz = pz * ww + pw * wz + px * wy - py * wx;
      const lw = pw * ww - px * wx - py * wy - pz * wz;
      let n = lx * lx + ly * ly + lz * lz + lw * lw;
      n = n > 0 ? (lw < 0 ? -1 : 1) / Math.sqrt(n) : 1;
      local[4 * c] = lx * n;
      local[4 * c + 1] = ly * n;
      local[4 * c + 2] = lz * n;
      local[4 * c + 3] = lw * n;
    }
  }

  /** Root position so the head joint (FK of root rotation + torso) is on the head tracker. */
  private _placeRoot(local: Float64Array): void {
    forwardKinematics(this._body.offsets, this._zero, local, this._fkPos, this._fkRot, Joint.right_shoulder);
    for (let k = 0; k < 3; k++) this.pose.rootPosition[k] = this._head[k]! - this._fkPos[3 * Joint.head + k]!;
  }

  /**
   * Solve a whole recording offline (same pipeline as `update`, frame by frame, but the network
   * runs each stream segment in one call): the motion of every frame, with each rejected frame
   * holding the last good pose and its reason. Resets the stream first and after.
   */
  async solveFrames(frames: readonly (TrackerFrame | FivePointFrame)[], onProgress?: (done: number, total: number) => void): Promise<SolvedMotion> {
    const n = frames.length;
    const out = new SolvedMotion(n);
    this.reset();
    // Pass 1: tracker poses after offsets and the lost-hand rules, and the network's ticks.
    const np = this._np;
    const stride = np + 12;
    const ticks = new TickCollector(np);
    const eff = new Float64Array(stride * n);
    const ok = new Uint8Array(n);
    this._collect = ticks;
    try {
      for (let i = 0; i < n; i++) {
        ok[i] = this._ingest(frames[i]!) ? 1 : 0;
        if (!ok[i]) {
          out.reasons[i] = this.pose.reason;
          continue;
        }
        eff.set(this._curPos.subarray(0, np), stride * i);
        eff.set(this._curRot, stride * i + np);
        out.resets[i] = this.pose.reset ? 1 : 0;
      }
    } finally {
      this._collect = null;
    }
    // Pass 2: the network over each segment (ticks between resets), from a zero state.
    const outputs: NetworkOutput[] = [];
    for (const seg of ticks.segments()) {
      const r = await this.network.runSequence(seg.count, ticks.positions.subarray(np * seg.start, np * (seg.start + seg.count)), ticks.rotations.subarray(12 * seg.start, 12 * (seg.start + seg.count)), this._scale);
      for (let k = 0; k < seg.count; k++) outputs.push(sequenceStep(r, k, ticks.times[seg.start + k]!, this.network.info.solver));
    }
    // Pass 3: each accepted frame solved with the outputs due by its time.
    let next = 0;
    let epochStart = 0;
    this._resetStream();
    for (let i = 0; i < n; i++) {
      if (ok[i]) {
        if (out.resets[i]) {
          for (const st of this._states) st.reset();
          this._outputs = 0;
          epochStart = next;
        }
        const t = frames[i]!.time;
        while (next < outputs.length && outputs[next]!.time <= t + TICK_SLACK && (next === epochStart || outputs[next]!.time > outputs[next - 1]!.time)) {
          this._outA.copyFrom(this._outB);
          this._outB.copyFrom(outputs[next]!);
          this._outputs++;
          next++;
        }
        this._curPos.set(eff.subarray(stride * i, stride * i + np));
        this._curRot.set(eff.subarray(stride * i + np, stride * (i + 1)));
        this._head.set(this._curPos.subarray(0, 3));
        if (this._fivePoint) this._feet.set(this._curPos.subarray(9, 15));
        for (let s2 = 0; s2 < 2; s2++) {
          this._hands[s2]!.pos.set(this._curPos.subarray(3 + 3 * s2, 6 + 3 * s2));
          this._hands[s2]!.rot.set(this._curRot.subarray(4 + 4 * s2, 8 + 4 * s2));
        }
        this._solveTime = t;
        this._solve();
      }
      out.store(i, frames[i]!.time, this.pose, ok[i] === 1);
      if (onProgress && (i % 500 === 0 || i === n - 1)) onProgress(i + 1, n);
    }
    this.reset();
    return out;
  }

  /**
   * Calibrate from one sample of the user standing straight with the arms out to the sides
   * (T-pose): standing height from the head joint's height over the floor (y = floorHeight),
   * arm length from the wrist-to-wrist span. Sets and returns the body; throws a RangeError
   * naming what is implausible.
   */
  calibrate(sample: { head: HeadInput; left: HandInput; right: HandInput }, floorHeight = 0): Body {
    for (const [name, p] of [['head', sample.head], ['left', sample.left], ['right', sample.right]] as const) {
      const bad = p ? poseProblem(name, p) : `${name}: missing`;
      if (bad) throw new RangeError(`calibrate: ${bad}`);
    }
    const body = calibrateBody(sample, floorHeight);
    this.setBody(body);
    return body;
  }

  async dispose(): Promise<void> {
    this._epoch++;
    await this.settle().catch(() => undefined);
    await this.network.dispose();
    this.solver.dispose();
  }
}

/** Network ticks gathered by an offline solve, split into segments at stream resets. */
class TickCollector {
  positions: Float32Array;
  rotations = new Float32Array(12 * 1024);
  times = new Float64Array(1024);
  epochs = new Int32Array(1024);
  count = 0;
  /** `np`: position numbers per tick (9, or 15 for five points). */
  constructor(readonly np: number) {
    this.positions = new Float32Array(np * 1024);
  }
  push(time: number, pos: Float32Array, rot: Float32Array, epoch: number): void {
    if (this.count === this.times.length) {
      const grow = <T extends Float32Array | Float64Array | Int32Array>(a: T): T => {
        const b = new (a.constructor as new (n: number) => T)(a.length * 2);
        b.set(a);
        return b;
      };
      this.positions = grow(this.positions);
      this.rotations = grow(this.rotations);
      this.times = grow(this.times);
      this.epochs = grow(this.epochs);
    }
    this.positions.set(pos.subarray(0, this.np), this.np * this.count);
    this.rotations.set(rot, 12 * this.count);
    this.times[this.count] = time;
    this.epochs[this.count] = epoch;
    this.count++;
  }
  *segments(): Generator<{ start: number; count: number }> {
    let start = 0;
    for (let i = 1; i <= this.count; i++) {
      if (i === this.count || this.epochs[i] !== this.epochs[start]) {
        if (i > start) yield { start, count: i - start };
        start = i;
      }
    }
  }
}

function sequenceStep(r: SequenceOutputs, k: number, time: number, solver: boolean): NetworkOutput {
  const o = new NetworkOutput();
  o.time = time;
  o.rootRotation.set(r.rootRotations.subarray(4 * k, 4 * k + 4));
  if (!solver) {
    o.localRotations.set(r.localRotations.subarray(88 * k, 88 * k + 88));
    return o;
  }
  o.torsoRotations.set(r.torsoRotations.subarray(4 * TORSO_COUNT * k, 4 * TORSO_COUNT * (k + 1)));
  o.swivelCosSin.set(r.swivelCosSin.subarray(8 * k, 8 * k + 8));
  o.ankleTargets.set(r.ankleTargets.subarray(6 * k, 6 * k + 6));
  o.toeDirections.set(r.toeDirections.subarray(6 * k, 6 * k + 6));
  o.contacts.set(r.contacts.subarray(2 * k, 2 * k + 2));
  o.wristRotations.set(r.wristRotations.subarray(8 * k, 8 * k + 8));
  return o;
}

/** A solved recording: per frame, the pose (frame-major arrays) and whether it was accepted. */
export class SolvedMotion {
  readonly times: Float64Array;
  readonly rootPositions: Float64Array;
  readonly localRotations: Float64Array;
  readonly worldPositions: Float64Array;
  readonly accepted: Uint8Array;
  readonly resets: Uint8Array;
  readonly reasons: (string | null)[];
  constructor(readonly frames: number) {
    this.times = new Float64Array(frames);
    this.rootPositions = new Float64Array(3 * frames);
    this.localRotations = new Float64Array(4 * JOINT_COUNT * frames);
    this.worldPositions = new Float64Array(3 * JOINT_COUNT * frames);
    this.accepted = new Uint8Array(frames);
    this.resets = new Uint8Array(frames);
    this.reasons = new Array<string | null>(frames).fill(null);
  }
  store(i: number, time: number, pose: ManikinPose, accepted: boolean): void {
    this.times[i] = time;
    this.rootPositions.set(pose.rootPosition, 3 * i);
    this.localRotations.set(pose.localRotations, 4 * JOINT_COUNT * i);
    this.worldPositions.set(pose.worldPositions, 3 * JOINT_COUNT * i);
    this.accepted[i] = accepted ? 1 : 0;
  }
}

function smoothstepLinear(x: number): number {
  return x <= 0 ? 0 : x >= 1 ? 1 : x;
}

const slerpA = quat.create();
const slerpB = quat.create();
/** out[at..at+4] = slerp(a[ai..], b[bi..], w), through module scratch (no allocation). */
function slerpInto(out: Float64Array, at: number, a: ArrayLike<number>, ai: number, b: ArrayLike<number>, bi: number, w: number, tmp: quat): void {
  if (w >= 1) {
    for (let k = 0; k < 4; k++) out[at + k] = b[bi + k]!;
    return;
  }
  quat.set(slerpA, a[ai]!, a[ai + 1]!, a[ai + 2]!, a[ai + 3]!);
  quat.set(slerpB, b[bi]!, b[bi + 1]!, b[bi + 2]!, b[bi + 3]!);
  quat.slerp(tmp, slerpA, slerpB, w);
  for (let k = 0; k < 4; k++) out[at + k] = tmp[k]!;
}

/**
 * out = slerp(a[ai..ai+4], b[bi..bi+4], times[WEIGHT]) (a hand's weight this frame, or a network
 * tick's), all Float64Arrays (out may be a or b): gl-matrix's quat.slerp written out, because that
 * shared function, met with Float32 and Float64 arrays on the lost-hand path, boxed the numbers it
 * read (docs/RESULTS.md, Pipeline); offsets rather than subarray views, which allocate.
 */
function slerp64(out: Float64Array, a: Float64Array, ai: number, b: Float64Array, bi: number, times: Float64Array): void {
  const w = times[WEIGHT]!; // (in an array: a double argument is boxed where the call is not inlined)
  const ax = a[ai]!, ay = a[ai + 1]!, az = a[ai + 2]!, aw = a[ai + 3]!;
  let bx = b[bi]!, by = b[bi + 1]!, bz = b[bi + 2]!, bw = b[bi + 3]!;
  let cos = ax * bx + ay * by + az * bz + aw * bw;
  if (cos < 0) {
    cos = -cos;
    bx = -bx;
    by = -by;
    bz = -bz;
    bw = -bw;
  }
  let s0 = 1 - w;
  let s1 = w;
  if (1 - cos > 1e-6) {
    const om = Math.acos(cos);
    const so = Math.sin(om);
    s0 = Math.sin((1 - w) * om) / so;
    s1 = Math.sin(w * om) / so;
  }
  out[0] = s0 * ax + s1 * bx;
  out[1] = s0 * ay + s1 * by;
  out[2] = s0 * az + s1 * bz;
  out[3] = s0 * aw + s1 * bw;
}

/** Load the model and the solver and make a pipeline (see `Manikin`). */
export function createManikin(options: ManikinOptions = {}): Promise<Manikin> {
  return Manikin.create(options);
}
