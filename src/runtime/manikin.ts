/**
 * The solver pipeline: `createManikin(options)` loads the network (onnxruntime-web) and the wasm
 * limb solver; `update(frame)` takes one display frame of tracker poses and returns the body pose
 * in preallocated typed arrays. `Manikin` composes three stages, the data flowing one way:
 *
 *   frame -> TrackerConditioner (device offsets, refusals, streams, lost and found hands)
 *         -> NetworkScheduler   (ticks at the network's rate; live queue or offline sequences)
 *         -> PoseSolver         (outputs blended in time, one whole-body solve in the crate)
 *         -> ManikinPose
 *
 * - The network runs at its own rate (its training data's, 30 Hz) on tracker poses resampled to
 *   its ticks, asynchronously: a display frame never waits for it (`updateAsync` does, for
 *   offline use and tests).
 * - The limbs are solved on every display frame from the freshest tracker poses and the network
 *   outputs blended in time (`outputTiming`), so the hands are on the trackers on every frame
 *   whatever the display rate: where the predicted torso leaves a wrist out of reach, the torso
 *   bends within the spine's ranges and a collar turns (the crate's reach assist); a wrist no
 *   body could reach with the head where it is gets the arm pointing at it, fully extended.
 * - Bad input is refused with a reason and the last good pose kept; lost hands are held, then
 *   eased to a relaxed pose, and eased back when found; a teleport, recentre or long gap resets
 *   the network's state instead of making it flail.
 * - `mode: 'five-point'` (a five-point model, default manikin-5p): positions only of the head
 *   joint, both wrists and both ankles (`FivePointFrame`); with manikin-5p the hands and the feet
 *   are solved onto them on every frame, the network gives the rest; direct-5p, the baseline,
 *   predicts every rotation. A stream starts with all five points; a wrist or ankle lost after
 *   that is held, then eased to a relaxed place, and eased back when found.
 *
 * docs/runtime.md draws the stages and the crate's entry points.
 */
import { defaultBody, type Body } from '../body/body-model.js';
import { restHeadHeight } from '../body/kinematics.js';
import { JOINT_COUNT } from '../body/skeleton.js';
import { LimbSolver, type ReachAssist, type SolverSource } from '../ik/limb-solver.js';
import { calibrateBody } from './calibration.js';
import { describeSource, ModelLoadError, NetworkModel, OfflineModelError, type ModelSource, type NetworkModelOptions } from './network-model.js';
import { NetworkScheduler } from './network-scheduler.js';
import { PoseSolver } from './pose-solve.js';
import { SolvedMotion } from './solved-motion.js';
import { TrackerConditioner, type ConditioningOptions, type HandTracking, type TrackingStatus } from './tracker-conditioning.js';
import { poseProblem, type FivePointFrame, type HandInput, type HeadInput, type ManikinMode, type TrackerFrame } from './tracker-input.js';

export type { FeetInput, FivePointFrame, HandInput, HeadInput, ManikinMode, PointInput, TrackerFrame, TrackerPoseInput } from './tracker-input.js';
export { MAX_POSITION } from './tracker-input.js';
export { REACH_MAX_TURN } from '../ik/abi.js';
export type { HandTracking } from './tracker-conditioning.js';
export { SolvedMotion } from './solved-motion.js';
export { calibrateBody };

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
  readonly tracking: TrackingStatus = { left: 'relaxed' as HandTracking, right: 'relaxed', leftFoot: 'relaxed', rightFoot: 'relaxed' };
  constructor() {
    for (let j = 0; j < JOINT_COUNT; j++) this.localRotations[4 * j + 3] = 1;
  }
}

export interface ManikinOptions extends ConditioningOptions {
  /**
   * 'three-point': headset and two controllers or tracked hands, 6-DoF. 'five-point': positions
   * only of head, wrists and ankles (`FivePointFrame`), with a five-point model. Default: the
   * given model's kind, else 'three-point'; a mode that does not fit the model fails at load.
   */
  mode?: ManikinMode;
  /**
   * The ONNX model (URL, path URL or bytes); default: the bundled manikin-s (manikin-5p in
   * five-point mode). The offline manikin-l (bundled as models/manikin-l.onnx) solves recorded
   * tracks only: `solveFrames` works, `update` throws an OfflineModelError.
   */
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
  /**
   * What helps a wrist tracker the predicted torso leaves out of reach: 'torso' bends the torso
   * about the head joint within the spine's ranges, then turns a collar; 'collars' only turns a
   * collar (at most REACH_MAX_TURN); 'none' leaves the arm pointing at it. Default: 'torso' in
   * three-point mode; 'collars' in five-point mode, where the feet are trackers too and a bend,
   * which moves the hips, could take an ankle off its tracker.
   */
  reachAssist?: ReachAssist;
}

export class Manikin {
  readonly pose = new ManikinPose();
  readonly mode: ManikinMode;
  /** The stages, in the order the data flows. */
  readonly conditioner: TrackerConditioner;
  readonly scheduler: NetworkScheduler;
  readonly poseSolver: PoseSolver;
  private _body: Body;
  /** The display frame's time, in a field: a double passed to a call V8 does not inline is boxed. */
  private _solveTime = 0.5;

  private constructor(
    readonly network: NetworkModel,
    readonly solver: LimbSolver,
    options: ManikinOptions,
  ) {
    this.mode = network.info.fivePoint ? 'five-point' : 'three-point';
    this._body = options.body ?? defaultBody();
    this.conditioner = new TrackerConditioner(network.info.fivePoint, this._body, options, this.pose.tracking);
    this.scheduler = new NetworkScheduler(network, options.outputTiming ?? 'smooth');
    this.poseSolver = new PoseSolver(solver, network.info, this._body, options.reachAssist ?? (network.info.fivePoint ? 'collars' : 'torso'));
    this.setBody(this._body);
    if (network.info.offline) {
      // The offline model solves recorded tracks only. (Set here, not checked in `update`: a
      // check there stops V8 inlining the display path, which then boxes numbers.)
      const refuse = (): never => {
        throw new OfflineModelError(network.info.name);
      };
      this.update = refuse;
      this.updateAsync = refuse;
    }
  }

  /** Load the model and the solver (errors name the file at fault) and make a pipeline. */
  static async create(options: ManikinOptions = {}): Promise<Manikin> {
    const mode = options.mode;
    if (mode !== undefined && mode !== 'three-point' && mode !== 'five-point') throw new RangeError(`createManikin: mode must be 'three-point' or 'five-point', got ${String(mode)}`);
    // Bundled next to the compiled library (dist/models/, copied from public/models/ at build).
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
    return this.scheduler.scale;
  }

  /** Use `body` from now on (the solver's limbs, the network's input scale, the relaxed pose). */
  setBody(body: Body): void {
    this._body = body;
    this.solver.setBody(body);
    this.scheduler.scale = this.network.info.referenceHeight / restHeadHeight(body);
    this.conditioner.setBody(body);
    this.poseSolver.setBody(body);
  }

  /**
   * Start over, as for a new session: forget the last frame's time, the hands' tracking state
   * and the network's state (the body stays).
   */
  reset(): void {
    this._resetStream();
    this.conditioner.reset();
    this.pose.valid = false;
  }

  /** A fresh stream inside a session: the network's state, the schedule and the solver's continuity. */
  private _resetStream(): void {
    this.scheduler.reset();
    this.poseSolver.reset();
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
    if (this._ingest(frame, true)) {
      await this.settle();
      this._solveTime = frame.time;
      this._solve();
    }
    return this.pose;
  }

  /** Wait until every queued network step has run. */
  settle(): Promise<void> {
    return this.scheduler.settle();
  }

  /** Stage 1, then stage 2: the frame conditioned, and its network ticks run (or collected). */
  private _ingest(frame: TrackerFrame | FivePointFrame, network: boolean): boolean {
    const c = this.conditioner;
    const refused = c.condition(frame);
    const pose = this.pose;
    if (refused !== null) {
      pose.accepted = false;
      pose.reason = refused;
      pose.reset = false;
      return false;
    }
    pose.reset = false;
    if (c.fresh) this._resetStream();
    this.scheduler.frame(c, network);
    pose.accepted = true;
    pose.reason = null;
    return true;
  }

  /** Stage 3: the body at `_solveTime` from the outputs at hand and the conditioned trackers. */
  private _solve(): void {
    const pose = this.pose;
    const sc = this.scheduler;
    pose.time = this._solveTime;
    if (sc.count === 0) {
      // No network output yet (the very first frames): keep the last pose, mark it.
      pose.reason = sc.error ? `the network failed: ${sc.error.message}` : pose.valid ? null : 'waiting for the first network output';
      return;
    }
    const older = sc.count >= 2 ? sc.older : sc.newer;
    sc.blendAt(this._solveTime);
    this.poseSolver.solve(pose, older, sc.newer, sc.blend, this.conditioner.positions, this.conditioner.rotations);
    pose.valid = true;
  }

  /**
   * Solve a whole recording offline (the same stages as `update`, but the network runs each
   * stream segment in one call): the motion of every frame, with each refused frame holding the
   * last good pose and its reason. Resets the stream first and after.
   */
  async solveFrames(frames: readonly (TrackerFrame | FivePointFrame)[], onProgress?: (done: number, total: number) => void): Promise<SolvedMotion> {
    const n = frames.length;
    const out = new SolvedMotion(n);
    const c = this.conditioner;
    const sc = this.scheduler;
    this.reset();
    // Pass 1: the conditioned trackers of every frame, and the network's ticks collected.
    const np = 3 * this.network.info.points;
    const stride = np + 12;
    const eff = new Float64Array(stride * n);
    sc.collect();
    try {
      for (let i = 0; i < n; i++) {
        if (!this._ingest(frames[i]!, true)) {
          out.reasons[i] = this.pose.reason;
          continue;
        }
        out.accepted[i] = 1;
        eff.set(c.positions.subarray(0, np), stride * i);
        eff.set(c.rotations, stride * i + np);
        out.resets[i] = this.pose.reset ? 1 : 0;
      }
      // Pass 2: the network over each stream segment, from a zero state.
      await sc.runCollected();
      // Pass 3: each accepted frame solved with the outputs due by its time.
      this.poseSolver.reset();
      for (let i = 0; i < n; i++) {
        const accepted = out.accepted[i] === 1;
        if (accepted) {
          if (out.resets[i]) this.poseSolver.reset();
          const t = frames[i]!.time;
          sc.replayTo(t, out.resets[i] === 1);
          c.positions.set(eff.subarray(stride * i, stride * i + np));
          c.rotations.set(eff.subarray(stride * i + np, stride * (i + 1)));
          this._solveTime = t;
          this._solve();
        }
        out.store(i, frames[i]!.time, this.pose, accepted);
        if (onProgress && (i % 500 === 0 || i === n - 1)) onProgress(i + 1, n);
      }
    } finally {
      // Whatever happened, the pipeline leaves collect mode and starts a fresh stream.
      sc.endReplay();
      this.reset();
    }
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
    this.scheduler.abandon();
    await this.settle().catch(() => undefined);
    await this.network.dispose();
    this.solver.dispose();
  }
}

/** Load the model and the solver and make a pipeline (see `Manikin`). */
export function createManikin(options: ManikinOptions = {}): Promise<Manikin> {
  return Manikin.create(options);
}
