/**
 * The neural network, run by onnxruntime-web (wasm backend). A model file is what
 * `python -m manikin_train export` writes: tracker poses in, world-frame outputs and the GRU
 * state out (training/manikin_train/export.py lists the tensors). This wrapper checks the file
 * at load (metadata, inputs and outputs, one trial run) so a missing or wrong model fails there,
 * not at the first frame, and keeps the recurrent state between streaming calls.
 *
 * Five-point models (`manikin-5p`, `direct-5p`) take the positions of head, wrists and ankles
 * only (`point_positions`, `prev_points`); `manikin-5p` predicts the world wrist rotations in
 * place of ankle targets (the ankles are given).
 *
 * The offline kind (`manikin-l`) sees past and future frames and has no state: `runSequence`
 * cuts a track into overlapping windows, runs them as one batch and blends them
 * (offline-windows.ts); it cannot stream (`step` throws).
 *
 * Rotations come out as row-major 3 x 3 matrices; `NetworkOutput` turns them into quaternions
 * with gl-matrix, once per network step.
 *
 * The solver kinds run with the mirror ensemble unless `mirrorEnsemble: false`: each step (each
 * window) also runs on the trackers (points) reflected left-right, in the same onnxruntime
 * call (batch 2), and the two runs' outputs are averaged (mirror-ensemble.ts).
 */
import { mat3, quat } from 'gl-matrix';
import { JOINT_NAMES, Joint } from '../body/skeleton.js';
import { MAX_KNEE_SOFTNESS } from '../ik/abi.js';
import type * as OrtNamespace from 'onnxruntime-web';
import { onnxMetadata } from './onnx-metadata.js';
import { readUrl } from '../io/read-url.js';
import { emptySequence, WindowBlend, windowPlan } from './offline-windows.js';
import { ensembleInto, MIRROR_ENSEMBLE_KINDS, mirrorTrackers } from './mirror-ensemble.js';

export type Ort = typeof OrtNamespace;
export type ModelKind = 'manikin' | 'direct' | 'manikin-5p' | 'direct-5p' | 'manikin-l' | 'manikin-l5p';
const KINDS: readonly ModelKind[] = ['manikin', 'direct', 'manikin-5p', 'direct-5p', 'manikin-l', 'manikin-l5p'];
/** A model file: a URL (http(s), file or relative), its bytes, or an already created session's bytes. */
export type ModelSource = URL | string | ArrayBuffer | ArrayBufferView;

/** What the model file says about itself (ONNX metadata written by the exporter). */
export interface ModelInfo {
  readonly name: string;
  readonly kind: ModelKind;
  readonly hidden: number;
  readonly layers: number;
  /** The rate the network was trained at; the runtime resamples tracker input to it. */
  readonly fps: number;
  /** Standing height of the body the network sees (inputs are scaled to it), metres. */
  readonly referenceHeight: number;
  readonly licence: string;
  readonly torsoJoints: readonly string[];
  /** Steps run on a stream's first frame held still before its first output (ModelConfig.prime_steps). */
  readonly primeSteps: number;
  /** Positions of head, wrists and ankles in, no rotations (the `-5p` kinds). */
  readonly fivePoint: boolean;
  /** The outputs go through the limb solver (`manikin`, `manikin-5p`); else all rotations are predicted. */
  readonly solver: boolean;
  /** Input points: 3 (head, wrists) or 5 (and ankles). */
  readonly points: number;
  /** Soft knees (m) the model was trained with (ModelConfig.knee_softness). */
  readonly kneeSoftness: number;
  /** Sees the future (`manikin-l`): recorded tracks only, in windows (`runSequence`), no streaming. */
  readonly offline: boolean;
  /** The offline kind's windows: frames per window, and frames neighbours share. */
  readonly window: number;
  readonly overlap: number;
}

/** A streaming step asked of the offline model. */
/**
 * onnxruntime-web's wasm module runs one inference at a time, all sessions together: a run
 * started while another session's run is in flight can block the thread on a lock that the
 * suspended first run never gets back to release (seen in Node: two pipelines, each with a step
 * in flight, hang the process with the CPU idle). So every run here waits for the one before.
 */
let lastRun: Promise<unknown> = Promise.resolve();
const ignore = () => {};
function runInTurn<T>(run: () => Promise<T>): Promise<T> {
  const next = lastRun.then(run, run);
  lastRun = next.then(ignore, ignore);
  return next;
}

export class OfflineModelError extends Error {
  override readonly name = 'OfflineModelError';
  constructor(readonly model: string) {
    super(`manikin model ${model} is the offline kind (manikin-l: it sees the future): it solves recorded tracks (solveFrames, \`manikin solve\`), not live frames; use manikin-s for live tracking`);
  }
}

export class ModelLoadError extends Error {
  override readonly name = 'ModelLoadError';
  constructor(readonly source: string, message: string) {
    super(`manikin model ${source}: ${message}`);
  }
}

export interface NetworkModelOptions {
  /** The onnxruntime-web module to use (default: `import('onnxruntime-web/wasm')`). */
  ort?: Ort;
  /** Run inference in a Web Worker (onnxruntime-web's proxy mode) so it never blocks rendering. */
  proxy?: boolean;
  /** wasm threads (1 unless the page is cross-origin isolated). */
  threads?: number;
  /**
   * The offline kind: windows per onnxruntime call (default 32, 4 minutes of a track at 30 fps;
   * a long track's windows run in groups so memory stays bounded; offline_windows.py MAX_BATCH).
   */
  windowBatch?: number;
  /**
   * Run the solver kinds (manikin, manikin-l, their five-point twins) with the mirror ensemble
   * (default true): each step also on the trackers (points) reflected left-right, the outputs averaged (mirror-ensemble.ts). Lower error on
   * every evaluation set for twice the network's arithmetic; false runs the network once.
   */
  mirrorEnsemble?: boolean;
}

const INPUTS = ['tracker_positions', 'tracker_rotations', 'prev_positions', 'prev_rotations', 'scale', 'state'] as const;
const POINT_INPUTS = ['point_positions', 'prev_points', 'scale', 'state'] as const;
const OUTPUTS: Record<ModelKind, readonly string[]> = {
  manikin: ['root_rotation', 'torso_rotations', 'swivel_cos_sin', 'ankle_targets', 'toe_directions', 'contacts', 'state_out'],
  direct: ['root_rotation', 'local_rotations', 'state_out'],
  'manikin-5p': ['root_rotation', 'torso_rotations', 'swivel_cos_sin', 'wrist_rotations', 'toe_directions', 'contacts', 'state_out'],
  'direct-5p': ['root_rotation', 'local_rotations', 'state_out'],
  'manikin-l': ['root_rotation', 'torso_rotations', 'swivel_cos_sin', 'ankle_targets', 'toe_directions', 'contacts'],
  'manikin-l5p': ['root_rotation', 'torso_rotations', 'swivel_cos_sin', 'wrist_rotations', 'toe_directions', 'contacts'],
};
/** The default knee softness of models whose metadata predates the field (torch_kinematics.KNEE_SOFTNESS). */
const DEFAULT_KNEE_SOFTNESS = 0.01;
/**
 * The torso joints the solver kinds predict, in their output order (training/examples.py
 * TORSO_JOINTS); a model file's `manikin.torso_joints` must name the same, or it is refused.
 */
export const TORSO_JOINTS = [Joint.spine1, Joint.spine2, Joint.spine3, Joint.neck, Joint.head, Joint.left_collar, Joint.right_collar] as const;
export const TORSO_COUNT = TORSO_JOINTS.length;
const DIRECT_JOINTS = 22;

/**
 * The model's input tensors over the given buffers, `batch` sequences of `frames` steps: the
 * three-point set (tracker positions and rotations) or the five-point one (point positions;
 * `rot` and `prevRot` unused); the offline kind takes no state.
 */
function makeFeeds(ort: Ort, info: ModelInfo, frames: number, pos: Float32Array, rot: Float32Array, prevPos: Float32Array, prevRot: Float32Array, scale: Float32Array, state: Float32Array | null, batch = 1): Record<string, OrtNamespace.Tensor> {
  const T = ort.Tensor;
  const p = info.points;
  const b = batch;
  const common: Record<string, OrtNamespace.Tensor> = { scale: new T('float32', scale, [b]) };
  if (state) common.state = new T('float32', state, [info.layers, b, info.hidden]);
  if (info.fivePoint) return { point_positions: new T('float32', pos, [b, frames, p, 3]), prev_points: new T('float32', prevPos, [b, p, 3]), ...common };
  return {
    tracker_positions: new T('float32', pos, [b, frames, 3, 3]),
    tracker_rotations: new T('float32', rot, [b, frames, 3, 4]),
    prev_positions: new T('float32', prevPos, [b, 3, 3]),
    prev_rotations: new T('float32', prevRot, [b, 3, 4]),
    ...common,
  };
}

let ortPromise: Promise<Ort> | undefined;
async function defaultOrt(): Promise<Ort> {
  ortPromise ??= import('onnxruntime-web/wasm') as unknown as Promise<Ort>;
  return ortPromise;
}

/** How a model source is named in errors: its URL or path, or its size. */
export function describeSource(source: ModelSource): string {
  if (source instanceof URL) return source.href;
  if (typeof source === 'string') return source;
  return `<${source.byteLength} bytes>`;
}

async function readSource(source: ModelSource): Promise<Uint8Array> {
  const what = describeSource(source);
  if (source instanceof ArrayBuffer) return new Uint8Array(source);
  if (ArrayBuffer.isView(source)) return new Uint8Array(source.buffer, source.byteOffset, source.byteLength);
  try {
    return new Uint8Array(await readUrl(source));
  } catch (e) {
    throw new ModelLoadError(what, `could not be read (${(e as Error).message})`);
  }
}

/** One network step's outputs in the world frame, as quaternions and vectors. */
export class NetworkOutput {
  /** Model time (s) of the step. */
  time = Number.NaN;
  readonly rootRotation = quat.create() as Float32Array;
  /** manikin: local rotations of the torso joints (training/examples.py TORSO_JOINTS order). */
  readonly torsoRotations = new Float32Array(4 * TORSO_COUNT);
  /** manikin: (cos, sin) of each limb's swivel. */
  readonly swivelCosSin = new Float32Array(8);
  /** manikin: the leg solver's targets (world). */
  readonly ankleTargets = new Float32Array(6);
  readonly toeDirections = new Float32Array(6);
  readonly contacts = new Float32Array(2);
  /** manikin-5p: world rotations of the left and right wrist. */
  readonly wristRotations = new Float32Array([0, 0, 0, 1, 0, 0, 0, 1]);
  /** direct: all 22 local rotations (the pelvis' is its world rotation). */
  readonly localRotations = new Float32Array(4 * DIRECT_JOINTS);

  copyFrom(o: NetworkOutput): this {
    this.time = o.time;
    this.rootRotation.set(o.rootRotation);
    this.torsoRotations.set(o.torsoRotations);
    this.swivelCosSin.set(o.swivelCosSin);
    this.ankleTargets.set(o.ankleTargets);
    this.toeDirections.set(o.toeDirections);
    this.contacts.set(o.contacts);
    this.wristRotations.set(o.wristRotations);
    this.localRotations.set(o.localRotations);
    return this;
  }
}

/** A model's knee softness (m): absent means the default; one the solver refuses fails the load. */
function kneeSoftness(v: unknown, what: string): number {
  if (v === undefined || v === null) return DEFAULT_KNEE_SOFTNESS;
  if (typeof v !== 'number' || !(v >= 0 && v <= MAX_KNEE_SOFTNESS)) throw new ModelLoadError(what, `metadata knee_softness is ${String(v)} (the solver takes 0 to ${MAX_KNEE_SOFTNESS} m)`);
  return v;
}

/** The metadata's torso joint names (a JSON list of strings). */
function torsoJointsOf(v: string | undefined, what: string): string[] {
  let names: unknown;
  try {
    names = JSON.parse(v ?? 'null');
  } catch {
    throw new ModelLoadError(what, 'has unreadable manikin.torso_joints metadata');
  }
  if (!Array.isArray(names) || !names.every((n) => typeof n === 'string')) throw new ModelLoadError(what, `metadata manikin.torso_joints is ${String(v)} (a list of joint names)`);
  return names as string[];
}

/** n numbers from `at` of `src` into `out` (a loop: no subarray view per network step). */
function copyAt(out: Float32Array, src: Float32Array, at: number, n: number): void {
  for (let i = 0; i < n; i++) out[i] = src[at + i]!;
}

const m3 = mat3.create();
const q4 = quat.create();
/** Row-major 3 x 3 at `at` of `src` into a unit quaternion (w >= 0) at `outAt` of `out`. */
function matrixToQuat(src: ArrayLike<number>, at: number, out: Float32Array, outAt: number): void {
  // gl-matrix mat3 is column-major: element (row r, column c) at 3c + r.
  for (let r = 0; r < 3; r++) for (let c = 0; c < 3; c++) m3[3 * c + r] = src[at + 3 * r + c]!;
  quat.fromMat3(q4, m3);
  quat.normalize(q4, q4);
  const s = q4[3] < 0 ? -1 : 1;
  for (let k = 0; k < 4; k++) out[outAt + k] = s * q4[k]!;
}

/** Outputs of a whole sequence (offline): frame-major arrays, T frames. */
export interface SequenceOutputs {
  frames: number;
  rootRotations: Float32Array; // T x 4
  torsoRotations: Float32Array; // T x 7 x 4
  swivelCosSin: Float32Array; // T x 4 x 2
  ankleTargets: Float32Array; // T x 2 x 3
  toeDirections: Float32Array; // T x 2 x 3
  contacts: Float32Array; // T x 2
  wristRotations: Float32Array; // T x 2 x 4 (manikin-5p)
  localRotations: Float32Array; // T x 22 x 4 (direct)
}

export class NetworkModel {
  private readonly _feeds: Record<string, OrtNamespace.Tensor>;
  private readonly _pos: Float32Array;
  private readonly _rot: Float32Array;
  private readonly _prevPos: Float32Array;
  private readonly _prevRot: Float32Array;
  private readonly _scale: Float32Array;
  private _state: Float32Array;
  private _disposed = false;
  /** Runs with the mirror ensemble (the option, for the kinds it applies to). */
  readonly mirrorEnsemble: boolean;
  /** Sequences a streaming step runs: 2 with the mirror ensemble (the track, its mirror), else 1. */
  private readonly _batch: number;
  private readonly _mirrored = new NetworkOutput();

  private constructor(
    private readonly _ort: Ort,
    private readonly _session: OrtNamespace.InferenceSession,
    readonly info: ModelInfo,
    private readonly _windowBatch = 32,
    mirrorEnsemble = true,
  ) {
    this.mirrorEnsemble = mirrorEnsemble && MIRROR_ENSEMBLE_KINDS.includes(info.kind);
    const b = (this._batch = this.mirrorEnsemble ? 2 : 1);
    this._pos = new Float32Array(3 * info.points * b);
    this._rot = new Float32Array(12 * b);
    this._prevPos = new Float32Array(3 * info.points * b);
    this._prevRot = new Float32Array(12 * b);
    this._scale = new Float32Array(b);
    this._state = new Float32Array(info.layers * info.hidden * b);
    this._feeds = makeFeeds(_ort, info, 1, this._pos, this._rot, this._prevPos, this._prevRot, this._scale, info.offline ? null : this._state, b);
  }

  /** Load and check a model; any problem is a ModelLoadError naming the file. */
  static async load(source: ModelSource, options: NetworkModelOptions = {}): Promise<NetworkModel> {
    const what = describeSource(source);
    const bytes = await readSource(source);
    if (bytes.byteLength < 16) throw new ModelLoadError(what, `is ${bytes.byteLength} bytes: not an ONNX model`);
    const info = NetworkModel._info(bytes, what);
    const ort = options.ort ?? (await defaultOrt());
    ort.env.wasm.numThreads = options.threads ?? 1;
    if (options.proxy) ort.env.wasm.proxy = true;
    let session: OrtNamespace.InferenceSession;
    try {
      session = await ort.InferenceSession.create(bytes, { executionProviders: ['wasm'], graphOptimizationLevel: 'all' });
    } catch (e) {
      throw new ModelLoadError(what, `is not a loadable ONNX model (${(e as Error).message})`);
    }
    const wb = options.windowBatch ?? 32;
    if (!(Number.isInteger(wb) && wb >= 1)) throw new RangeError(`NetworkModel: windowBatch must be a positive integer, got ${String(options.windowBatch)}`);
    const model = new NetworkModel(ort, session, info, wb, options.mirrorEnsemble ?? true);
    const missing = (info.fivePoint ? POINT_INPUTS : INPUTS).filter((n) => !(info.offline && n === 'state') && !session.inputNames.includes(n));
    const outs = OUTPUTS[info.kind].filter((n) => !session.outputNames.includes(n));
    if (missing.length || outs.length) {
      throw new ModelLoadError(what, `is not a manikin ${info.kind} model (missing inputs [${missing.join(', ')}], outputs [${outs.join(', ')}])`);
    }
    try {
      // One trial step so shape or operator problems show here, not on the first frame.
      model._setIdentityInput();
      const np = 3 * info.points;
      const pos = model._pos.subarray(0, np);
      const rot = model._rot.subarray(0, 12);
      if (info.offline) await model.runSequence(2, new Float32Array([...pos, ...pos]), new Float32Array([...rot, ...rot]), 1);
      else await model._runStep();
      model.reset();
    } catch (e) {
      throw new ModelLoadError(what, `failed a trial run (${(e as Error).message})`);
    }
    return model;
  }

  private static _info(bytes: Uint8Array, what: string): ModelInfo {
    let md: Record<string, string>;
    try {
      md = onnxMetadata(bytes);
    } catch (e) {
      throw new ModelLoadError(what, `is not an ONNX model (${(e as Error).message})`);
    }
    if (!md['manikin.config']) throw new ModelLoadError(what, 'has no manikin metadata (export it with `python -m manikin_train export`)');
    let cfg: Record<string, unknown>;
    try {
      cfg = JSON.parse(md['manikin.config']) as Record<string, unknown>;
    } catch {
      throw new ModelLoadError(what, 'has unreadable manikin.config metadata');
    }
    const kind = cfg.kind;
    if (!KINDS.includes(kind as ModelKind)) throw new ModelLoadError(what, `has unknown model kind ${String(kind)}`);
    const modelKind = kind as ModelKind;
    const fivePoint = modelKind.endsWith('5p');
    const offline = modelKind === 'manikin-l' || modelKind === 'manikin-l5p';
    const windowOf = (k: string, least: number, dflt: number) => {
      const v = cfg[k] ?? dflt;
      if (typeof v !== 'number' || !Number.isInteger(v) || v < least) throw new ModelLoadError(what, `metadata ${k} is ${String(v)}`);
      return v;
    };
    const window = offline ? windowOf('offline_window', 1, 240) : 0;
    const overlap = offline ? windowOf('offline_overlap', 0, 60) : 0;
    if (offline && overlap >= window) throw new ModelLoadError(what, `metadata offline_overlap ${overlap} is not below offline_window ${window}`);
    const solver = modelKind.startsWith('manikin');
    const torsoJoints = solver ? torsoJointsOf(md['manikin.torso_joints'], what) : [];
    const expected = TORSO_JOINTS.map((j) => JOINT_NAMES[j]!);
    if (solver && torsoJoints.join() !== expected.join()) {
      throw new ModelLoadError(what, `predicts the torso joints [${torsoJoints.join(', ')}]; this runtime's are [${expected.join(', ')}] (a model trained on another joint set would turn the wrong bones)`);
    }
    const num = (k: string) => {
      const v = cfg[k];
      if (typeof v !== 'number' || !Number.isFinite(v) || v <= 0) throw new ModelLoadError(what, `metadata ${k} is ${String(v)}`);
      return v;
    };
    return {
      name: md['manikin.name'] ?? 'model',
      kind: modelKind,
      hidden: num('hidden'),
      layers: num('layers'),
      fps: num('fps'),
      referenceHeight: num('reference_height'),
      licence: md['manikin.licence'] ?? 'unknown',
      torsoJoints,
      primeSteps: typeof cfg.prime_steps === 'number' && cfg.prime_steps >= 0 ? cfg.prime_steps : 0,
      fivePoint,
      solver,
      points: fivePoint ? 5 : 3,
      kneeSoftness: kneeSoftness(cfg.knee_softness, what),
      offline,
      window,
      overlap,
    };
  }

  /** Back to the start of a stream (zero recurrent state). */
  reset(): void {
    this._state.fill(0);
  }

  private _setIdentityInput(): void {
    this._pos.fill(0);
    this._prevPos.fill(0);
    this._rot.fill(0);
    this._prevRot.fill(0);
    for (let i = 0; i < 3; i++) {
      this._rot[4 * i + 3] = 1;
      this._prevRot[4 * i + 3] = 1;
    }
    for (let i = 0; i < this.info.points; i++) this._pos[3 * i + 1] = this._prevPos[3 * i + 1] = i < 3 ? 1.5 : 0.1;
    this._scale[0] = 1;
    this._fillMirror();
  }

  /** With the mirror ensemble, the step's second sequence: the first's trackers reflected. */
  private _fillMirror(): void {
    if (!this.mirrorEnsemble) return;
    const n = this.info.points;
    mirrorTrackers(this._pos, this._rot, 0, this._pos, this._rot, 1, n);
    mirrorTrackers(this._prevPos, this._prevRot, 0, this._prevPos, this._prevRot, 1, n);
    this._scale[1] = this._scale[0]!;
  }

  private async _runStep(): Promise<OrtNamespace.InferenceSession.OnnxValueMapType> {
    if (this._disposed) throw new Error('NetworkModel: disposed');
    if (this.info.offline) throw new OfflineModelError(this.info.name);
    return runInTurn(() => this._session.run(this._feeds));
  }

  /**
   * One streaming step: tracker poses now and one model step ago (head, left wrist, right
   * wrist, then for five points left and right ankle; positions 3 per point, rotations 12
   * numbers, unused by five-point models), the body scale (reference head height / the user's).
   * Writes `out` and advances the recurrent state.
   */
  async step(positions: ArrayLike<number>, rotations: ArrayLike<number>, prevPositions: ArrayLike<number>, prevRotations: ArrayLike<number>, scale: number, out: NetworkOutput): Promise<NetworkOutput> {
    const n = 3 * this.info.points;
    if (positions.length < n || prevPositions.length < n) throw new RangeError(`NetworkModel.step: a ${this.info.kind} model takes ${n} position numbers (${this.info.points} points), got ${positions.length}`);
    for (let i = 0; i < n; i++) {
      this._pos[i] = positions[i]!;
      this._prevPos[i] = prevPositions[i]!;
    }
    this._rot.set(rotations);
    this._prevRot.set(prevRotations);
    this._scale[0] = scale;
    this._fillMirror();
    const r = await this._runStep();
    this._state.set(r.state_out!.data as Float32Array);
    this._decode(r, 0, out);
    if (this.mirrorEnsemble) ensembleInto(out, this._decode(r, 1, this._mirrored));
    return out;
  }

  /**
   * The start of a stream: `primeSteps` steps on one frame held still (it is its own previous
   * frame), outputs discarded, so the recurrent state has settled when the first output is used.
   */
  async prime(positions: ArrayLike<number>, rotations: ArrayLike<number>, scale: number): Promise<void> {
    for (let i = 0; i < this.info.primeSteps; i++) await this.step(positions, rotations, positions, rotations, scale, this._scratch);
  }

  private readonly _scratch = new NetworkOutput();

  private _decode(r: OrtNamespace.InferenceSession.OnnxValueMapType, t: number, out: NetworkOutput): NetworkOutput {
    const root = r.root_rotation!.data as Float32Array;
    matrixToQuat(root, 9 * t, out.rootRotation, 0);
    if (!this.info.solver) {
      const loc = r.local_rotations!.data as Float32Array;
      for (let j = 0; j < DIRECT_JOINTS; j++) matrixToQuat(loc, 9 * (DIRECT_JOINTS * t + j), out.localRotations, 4 * j);
      return out;
    }
    const torso = r.torso_rotations!.data as Float32Array;
    for (let j = 0; j < TORSO_COUNT; j++) matrixToQuat(torso, 9 * (TORSO_COUNT * t + j), out.torsoRotations, 4 * j);
    copyAt(out.swivelCosSin, r.swivel_cos_sin!.data as Float32Array, 8 * t, 8);
    if (this.info.fivePoint) {
      const wr = r.wrist_rotations!.data as Float32Array;
      for (let s = 0; s < 2; s++) matrixToQuat(wr, 9 * (2 * t + s), out.wristRotations, 4 * s);
    } else {
      copyAt(out.ankleTargets, r.ankle_targets!.data as Float32Array, 6 * t, 6);
    }
    copyAt(out.toeDirections, r.toe_directions!.data as Float32Array, 6 * t, 6);
    copyAt(out.contacts, r.contacts!.data as Float32Array, 2 * t, 2);
    return out;
  }

  /**
   * A whole sequence in one call (offline), from a zero state: positions (T x 3 per point) and
   * rotations (T x 12; unused by five-point models) at the model's rate. The first frame serves
   * as its own previous frame.
   */
  async runSequence(frames: number, positions: Float32Array, rotations: Float32Array, scale: number): Promise<SequenceOutputs> {
    if (frames < 1) throw new RangeError('NetworkModel.runSequence: no frames');
    if (this._disposed) throw new Error('NetworkModel: disposed');
    if (this.info.offline) return this._runWindows(frames, positions, rotations, scale);
    // The stream's priming (see `prime`): the first frame repeated in front, outputs dropped.
    const p = this.info.primeSteps;
    const n = frames + p;
    const np = 3 * this.info.points;
    const b = this._batch;
    const pos = new Float32Array(np * n * b);
    const rot = new Float32Array(12 * n * b);
    for (let i = 0; i < p; i++) {
      pos.set(positions.subarray(0, np), np * i);
      rot.set(rotations.subarray(0, 12), 12 * i);
    }
    pos.set(positions.subarray(0, np * frames), np * p);
    rot.set(rotations.subarray(0, 12 * frames), 12 * p);
    const prevPos = new Float32Array(np * b);
    const prevRot = new Float32Array(12 * b);
    prevPos.set(positions.subarray(0, np));
    prevRot.set(rotations.subarray(0, 12));
    if (this.mirrorEnsemble) {
      for (let t = 0; t < n; t++) mirrorTrackers(pos, rot, t, pos, rot, n + t, this.info.points);
      mirrorTrackers(prevPos, prevRot, 0, prevPos, prevRot, 1, this.info.points);
    }
    const feeds = makeFeeds(this._ort, this.info, n, pos, rot, prevPos, prevRot, new Float32Array(b).fill(scale), new Float32Array(this.info.layers * this.info.hidden * b), b);
    const r = await runInTurn(() => this._session.run(feeds));
    const out = emptySequence(frames, !this.info.solver);
    const step = new NetworkOutput();
    for (let t = 0; t < frames; t++) {
      this._decode(r, t + p, step);
      if (this.mirrorEnsemble) ensembleInto(step, this._decode(r, n + t + p, this._mirrored));
      out.rootRotations.set(step.rootRotation, 4 * t);
      if (!this.info.solver) {
        out.localRotations.set(step.localRotations, 4 * DIRECT_JOINTS * t);
        continue;
      }
      out.torsoRotations.set(step.torsoRotations, 4 * TORSO_COUNT * t);
      out.swivelCosSin.set(step.swivelCosSin, 8 * t);
      out.ankleTargets.set(step.ankleTargets, 6 * t);
      out.toeDirections.set(step.toeDirections, 6 * t);
      out.contacts.set(step.contacts, 2 * t);
      out.wristRotations.set(step.wristRotations, 8 * t);
    }
    return out;
  }

  /**
   * The offline kind over a whole sequence: its windows (offline-windows.ts) as one batch, each
   * window's first frame preceded by the frame before it (the track's first frame for the
   * first window), the outputs blended.
   */
  private async _runWindows(frames: number, positions: Float32Array, rotations: Float32Array, scale: number): Promise<SequenceOutputs> {
    const { starts, length, weights } = windowPlan(frames, this.info.window, this.info.overlap);
    const np = 3 * this.info.points;
    const blend = new WindowBlend(frames, !this.info.solver);
    const step = new NetworkOutput();
    // With the mirror ensemble each group's windows are followed by their mirrors in the batch.
    const copies = this._batch;
    for (let g = 0; g < starts.length; g += this._windowBatch) {
      const b = Math.min(this._windowBatch, starts.length - g);
      const pos = new Float32Array(np * length * b * copies);
      const rot = new Float32Array(12 * length * b * copies);
      const prevPos = new Float32Array(np * b * copies);
      const prevRot = new Float32Array(12 * b * copies);
      for (let k = 0; k < b; k++) {
        const s = starts[g + k]!;
        pos.set(positions.subarray(np * s, np * (s + length)), np * length * k);
        rot.set(rotations.subarray(12 * s, 12 * (s + length)), 12 * length * k);
        const p = Math.max(s - 1, 0);
        prevPos.set(positions.subarray(np * p, np * (p + 1)), np * k);
        prevRot.set(rotations.subarray(12 * p, 12 * (p + 1)), 12 * k);
      }
      if (this.mirrorEnsemble) {
        for (let t = 0; t < length * b; t++) mirrorTrackers(pos, rot, t, pos, rot, length * b + t, this.info.points);
        for (let k = 0; k < b; k++) mirrorTrackers(prevPos, prevRot, k, prevPos, prevRot, b + k, this.info.points);
      }
      const feeds = makeFeeds(this._ort, this.info, length, pos, rot, prevPos, prevRot, new Float32Array(b * copies).fill(scale), null, b * copies);
      const r = await runInTurn(() => this._session.run(feeds));
      for (let k = 0; k < b; k++) {
        for (let i = 0; i < length; i++) {
          this._decode(r, k * length + i, step);
          if (this.mirrorEnsemble) ensembleInto(step, this._decode(r, (b + k) * length + i, this._mirrored));
          blend.add(starts[g + k]! + i, weights[(g + k) * length + i]!, step);
        }
      }
    }
    return blend.finish();
  }

  async dispose(): Promise<void> {
    if (this._disposed) return;
    this._disposed = true;
    await this._session.release();
  }
}
