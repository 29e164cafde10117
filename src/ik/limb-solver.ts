/**
 * Typed wrapper of the wasm-ik module (the analytic limb solver, Rust compiled to
 * wasm32-unknown-unknown). It owns the module's memory: it checks sizes, copies in, calls,
 * re-reads the memory view (memory may have grown) and copies out. Nothing else touches raw
 * memory. Calls reuse buffers allocated once, so solving allocates nothing per frame.
 */
import { BODY_INPUT, BODY_OUTPUT, INPUT, LAYOUT_CHECK, OUTPUT, REACH, SLOTS, SPEC, STATE, SWIVEL_INPUT_LEN } from './abi.js';
import { SolverError, SolverLoadError } from './solver-error.js';
import { readUrl } from '../io/read-url.js';
import type { Body } from '../body/body-model.js';
import { JOINT_COUNT, JOINT_NAMES, LIMB_NAMES } from '../body/skeleton.js';

interface Exports {
  memory: WebAssembly.Memory;
  ik_layout(which: number): number;
  ik_alloc(count: number): number;
  ik_free(ptr: number, count: number): void;
  ik_error_index(): number;
  ik_set_limb(slot: number, spec: number): number;
  ik_get_limb(slot: number, out: number): number;
  ik_limb_reach(slot: number, out: number): number;
  ik_set_body(offsets: number): number;
  ik_solve_limb(slot: number, input: number, output: number, state: number): number;
  ik_swivel_from_pose(slot: number, input: number, output: number): number;
  ik_solve_batch(frames: number, input: number, output: number, state: number): number;
  ik_solve_body(input: number, output: number, state: number): number;
  ik_joint_angles(slot: number, rotations: number, output: number): number;
}

const REQUIRED_EXPORTS = [
  'memory', 'ik_layout', 'ik_alloc', 'ik_free', 'ik_error_index', 'ik_set_limb', 'ik_get_limb', 'ik_limb_reach',
  'ik_set_body', 'ik_solve_limb', 'ik_swivel_from_pose', 'ik_solve_batch', 'ik_solve_body', 'ik_joint_angles',
] as const;

/** Where to load the module from: a URL (http(s), file or relative), its bytes, or a compiled module. */
export type SolverSource = URL | string | ArrayBuffer | ArrayBufferView | WebAssembly.Module;

/**
 * dst[0..n) = src[at..at+n): an element loop, since `dst.set(src.subarray(...))` makes a view
 * object on every call (allocation on the per-frame path).
 */
function copyFrom(dst: Float64Array, src: Float64Array, at: number, n: number): void {
  for (let i = 0; i < n; i++) dst[i] = src[at + i]!;
}

/** The batch item (frame, limb) named by the module's error index, if any. */
function batchItem(x: Exports): string | undefined {
  const i = x.ik_error_index();
  return i >= 0 ? `frame ${Math.floor(i / 4)}, ${LIMB_NAMES[i % 4]}` : undefined;
}

const ASSEMBLY_FIELDS = ['rootFromHead', 'reachAssist', 'kneeSoftness'] as const;

/**
 * The body assembly's help for wrist targets the torso leaves out of reach: 'none'; 'collars'
 * (a collar turns toward a wrist beyond reach, at most REACH_MAX_TURN); 'torso' (the torso bends
 * about the head joint within the spine's ranges, at most BEND_MAX, then the collars turn, toward a
 * wrist beyond reach or back from one nearer than full elbow flexion allows; needs rootFromHead).
 */
export type ReachAssist = 'none' | 'collars' | 'torso';
const REACH_VALUES: Readonly<Record<ReachAssist, number>> = { none: REACH.NONE, collars: REACH.COLLARS, torso: REACH.TORSO };

/** One limb's input in the flat layout, with named views onto it. */
export class LimbInput {
  readonly data = new Float64Array(INPUT.LEN);
  /** World rotation of the limb base's parent (collar for arms, pelvis for legs), (x, y, z, w). */
  readonly parentRotation = this.data.subarray(INPUT.PARENT_ROTATION, INPUT.PARENT_ROTATION + 4);
  readonly basePosition = this.data.subarray(INPUT.BASE_POSITION, INPUT.BASE_POSITION + 3);
  readonly targetPosition = this.data.subarray(INPUT.TARGET_POSITION, INPUT.TARGET_POSITION + 3);
  /** World rotation wanted for the end joint (wrist, ankle). */
  readonly targetRotation = this.data.subarray(INPUT.TARGET_ROTATION, INPUT.TARGET_ROTATION + 4);
  /** World direction for the foot's toe bone (legs); all zero to use targetRotation instead. */
  readonly aim = this.data.subarray(INPUT.AIM, INPUT.AIM + 3);
  constructor() {
    this.parentRotation[3] = 1;
    this.targetRotation[3] = 1;
  }
  get swivel(): number {
    return this.data[INPUT.SWIVEL]!;
  }
  set swivel(v: number) {
    this.data[INPUT.SWIVEL] = v;
  }
}

/** One limb's result, with named views. */
export class LimbResult {
  readonly data = new Float64Array(OUTPUT.LEN);
  /** Local rotations (relative to the parent joint, T-pose rest), (x, y, z, w). */
  readonly baseRotation = this.data.subarray(OUTPUT.BASE_ROTATION, OUTPUT.BASE_ROTATION + 4);
  readonly midRotation = this.data.subarray(OUTPUT.MID_ROTATION, OUTPUT.MID_ROTATION + 4);
  readonly endRotation = this.data.subarray(OUTPUT.END_ROTATION, OUTPUT.END_ROTATION + 4);
  /** World positions of the elbow/knee and the wrist/ankle. */
  readonly midPosition = this.data.subarray(OUTPUT.MID_POSITION, OUTPUT.MID_POSITION + 3);
  readonly endPosition = this.data.subarray(OUTPUT.END_POSITION, OUTPUT.END_POSITION + 3);
  /** Swivel of the solved pose (after range limits and continuity). */
  get swivel(): number {
    return this.data[OUTPUT.SWIVEL]!;
  }
  /** SolveFlags bits. */
  get flags(): number {
    return this.data[OUTPUT.FLAGS]!;
  }
}

/** Per-limb memory of the stateful variant (twist continuity of near-straight limbs). */
export class LimbState {
  readonly data = new Float64Array(STATE.LEN);
  reset(): this {
    this.data.fill(0);
    return this;
  }
}

/**
 * Whole-body input: root position (or, with rootFromHead, the head joint's target), 22 local
 * rotations (limb joints are solved), 4 limb targets, and the body assembly switches.
 */
export class BodyInput {
  readonly data = new Float64Array(BODY_INPUT.LEN);
  readonly rootPosition = this.data.subarray(0, 3);
  /** rootPosition is the head joint's target: the root goes where it puts the head there. */
  get rootFromHead(): boolean {
    return this.data[BODY_INPUT.ROOT_FROM_HEAD] === 1;
  }
  set rootFromHead(v: boolean) {
    this.data[BODY_INPUT.ROOT_FROM_HEAD] = v ? 1 : 0;
  }
  /** What helps a wrist target the torso leaves out of reach (ReachAssist). */
  get reachAssist(): ReachAssist {
    const v = this.data[BODY_INPUT.REACH_ASSIST];
    return v === REACH.TORSO ? 'torso' : v === REACH.COLLARS ? 'collars' : 'none';
  }
  set reachAssist(v: ReachAssist) {
    this.data[BODY_INPUT.REACH_ASSIST] = REACH_VALUES[v];
  }
  /** Soft knees (m; 0 off): leg targets within this of full reach are drawn in smoothly. */
  get kneeSoftness(): number {
    return this.data[BODY_INPUT.KNEE_SOFTNESS]!;
  }
  set kneeSoftness(v: number) {
    this.data[BODY_INPUT.KNEE_SOFTNESS] = v;
  }
  /** 22 x 4 local rotations; those of the limb joints are ignored (the solver sets them). */
  readonly localRotations = this.data.subarray(BODY_INPUT.LOCAL_ROTATIONS, BODY_INPUT.LOCAL_ROTATIONS + 4 * JOINT_COUNT);
  readonly limbs = LIMB_NAMES.map((_, l) => {
    const at = BODY_INPUT.LIMBS + l * BODY_INPUT.LIMB_LEN;
    const d = this.data;
    return {
      targetPosition: d.subarray(at + BODY_INPUT.LIMB_TARGET_POSITION, at + BODY_INPUT.LIMB_TARGET_POSITION + 3),
      targetRotation: d.subarray(at + BODY_INPUT.LIMB_TARGET_ROTATION, at + BODY_INPUT.LIMB_TARGET_ROTATION + 4),
      aim: d.subarray(at + BODY_INPUT.LIMB_AIM, at + BODY_INPUT.LIMB_AIM + 3),
      get swivel() {
        return d[at + BODY_INPUT.LIMB_SWIVEL]!;
      },
      set swivel(v: number) {
        d[at + BODY_INPUT.LIMB_SWIVEL] = v;
      },
    };
  });
  constructor() {
    for (let j = 0; j < JOINT_COUNT; j++) this.localRotations[4 * j + 3] = 1;
    for (const l of this.limbs) l.targetRotation[3] = 1;
  }
  /**
   * Set limb `limb`'s swivel (radians). The same as `limbs[limb].swivel = v`, for per-frame code:
   * V8 cannot inline the four limbs' accessor closures, and a double passed to a call it does not
   * inline is boxed (a heap allocation per call).
   */
  setSwivel(limb: number, v: number): void {
    this.data[BODY_INPUT.LIMBS + limb * BODY_INPUT.LIMB_LEN + BODY_INPUT.LIMB_SWIVEL] = v;
  }
}

export class BodyResult {
  readonly data = new Float64Array(BODY_OUTPUT.LEN);
  readonly localRotations = this.data.subarray(0, 4 * JOINT_COUNT);
  readonly worldPositions = this.data.subarray(BODY_OUTPUT.WORLD_POSITIONS, BODY_OUTPUT.WORLD_POSITIONS + 3 * JOINT_COUNT);
  readonly swivels = this.data.subarray(BODY_OUTPUT.SWIVELS, BODY_OUTPUT.SWIVELS + 4);
  readonly flags = this.data.subarray(BODY_OUTPUT.FLAGS, BODY_OUTPUT.FLAGS + 4);
  /** The root position used (the input's, or the one placed under the head target). */
  readonly rootPosition = this.data.subarray(BODY_OUTPUT.ROOT_POSITION, BODY_OUTPUT.ROOT_POSITION + 3);
}

export interface LimbReach {
  minDistance: number;
  maxDistance: number;
  minFlexion: number;
  maxFlexion: number;
}

/** Input of swivelFromPose (the inverse: a limb pose to its swivel angle). */
export interface LimbPoseInput {
  parentRotation: ArrayLike<number>;
  basePosition: ArrayLike<number>;
  midPosition: ArrayLike<number>;
  endPosition: ArrayLike<number>;
  /** World rotation of the base joint; used near a straight limb, where positions do not define the swivel. */
  baseRotation?: ArrayLike<number>;
}

const SWIVEL_FIELDS = ['parentRotation', 'basePosition', 'midPosition', 'endPosition', 'baseRotation'] as const;


async function compile(source: SolverSource): Promise<WebAssembly.Module> {
  if (source instanceof WebAssembly.Module) return source;
  let bytes: ArrayBuffer | ArrayBufferView;
  let where = 'the given bytes';
  if (source instanceof URL || typeof source === 'string') {
    where = String(source);
    try {
      bytes = await readUrl(source);
    } catch (err) {
      if (err instanceof SolverLoadError) throw err;
      throw new SolverLoadError(`could not read the wasm module at ${where}: ${(err as Error).message}`, { cause: err });
    }
  } else {
    bytes = source;
  }
  try {
    return await WebAssembly.compile(bytes as BufferSource);
  } catch (err) {
    throw new SolverLoadError(`${where} is not a valid WebAssembly module (${(err as Error).message})`, { cause: err });
  }
}

/**
 * The limb solver. `await LimbSolver.load()` finds the module next to this file (Vite and Node
 * both resolve it); pass a URL, bytes or a compiled module to load it from elsewhere.
 */
export class LimbSolver {
  private readonly _x: Exports;
  private _f64: Float64Array;
  // Buffers in module memory, allocated once (byte addresses).
  private readonly _spec: number;
  private readonly _in: number;
  private readonly _out: number;
  private readonly _state: number;
  private readonly _body: number;
  private readonly _bodyOut: number;
  private readonly _bodyState: number;
  private readonly _offsets: number;
  private readonly _small: number;
  private _batch = { ptr: 0, count: 0 };
  private readonly _batches = new Set<LimbBatch>();
  private _disposed = false;

  private constructor(exports: Exports) {
    this._x = exports;
    const alloc = (n: number) => {
      const p = exports.ik_alloc(n);
      if (p === 0) throw new SolverLoadError('the module could not allocate its buffers');
      return p;
    };
    this._spec = alloc(SPEC.LEN);
    this._in = alloc(INPUT.LEN);
    this._out = alloc(OUTPUT.LEN);
    this._state = alloc(STATE.LEN);
    this._body = alloc(BODY_INPUT.LEN);
    this._bodyOut = alloc(BODY_OUTPUT.LEN);
    this._bodyState = alloc(4 * STATE.LEN);
    this._offsets = alloc(3 * JOINT_COUNT);
    this._small = alloc(SWIVEL_INPUT_LEN + 8);
    this._f64 = new Float64Array(exports.memory.buffer);
  }

  static async load(source: SolverSource = new URL('./wasm-ik.wasm', import.meta.url)): Promise<LimbSolver> {
    const module = await compile(source);
    let instance: WebAssembly.Instance;
    try {
      instance = await WebAssembly.instantiate(module, {});
    } catch (err) {
      throw new SolverLoadError(`the module could not be instantiated (${(err as Error).message}); is it wasm-ik?`, { cause: err });
    }
    const x = instance.exports as Record<string, unknown>;
    const missing = REQUIRED_EXPORTS.filter((n) => !(n in x));
    if (missing.length > 0) throw new SolverLoadError(`the module is not wasm-ik: it lacks ${missing.join(', ')}`);
    const exports = x as unknown as Exports;
    LAYOUT_CHECK.forEach((len, i) => {
      const got = exports.ik_layout(i);
      if (got !== len) throw new SolverLoadError(`the module's layout ${i} has ${got} values, this wrapper expects ${len}: rebuild both from one version`);
    });
    return new LimbSolver(exports);
  }

  /** A view of module memory, renewed when memory has grown. */
  private _mem(): Float64Array {
    if (this._f64.buffer !== this._x.memory.buffer) this._f64 = new Float64Array(this._x.memory.buffer);
    return this._f64;
  }

  private _check(call: string, code: number, item?: string): number {
    if (code < 0) throw new SolverError(call, code, item);
    return code;
  }

  private _live(call: string) {
    if (this._disposed) throw new Error(`LimbSolver.${call}: the solver has been disposed`);
  }

  private _slot(call: string, slot: number) {
    if (!Number.isInteger(slot) || slot < 0 || slot >= SLOTS) throw new RangeError(`LimbSolver.${call}: slot must be an integer in [0, ${SLOTS - 1}], got ${slot}`);
  }

  /** Use `body` for solveBody and put its four limbs in slots 0-3 (left arm, right arm, left leg, right leg). */
  setBody(body: Body): this {
    this._live('setBody');
    if (body.offsets.length !== 3 * JOINT_COUNT) throw new RangeError(`LimbSolver.setBody: offsets must have ${3 * JOINT_COUNT} numbers, got ${body.offsets.length}`);
    this._mem().set(body.offsets, this._offsets / 8);
    this._check('setBody', this._x.ik_set_body(this._offsets));
    return this;
  }

  /** Put a limb spec (SPEC layout, see docs/solver-abi.md) in `slot`. */
  setLimb(slot: number, spec: ArrayLike<number>): this {
    this._live('setLimb');
    this._slot('setLimb', slot);
    if (spec.length !== SPEC.LEN) throw new RangeError(`LimbSolver.setLimb: spec must have ${SPEC.LEN} numbers, got ${spec.length}`);
    this._mem().set(spec, this._spec / 8);
    this._check('setLimb', this._x.ik_set_limb(slot, this._spec));
    return this;
  }

  /** A copy of the spec in `slot`. */
  limbSpec(slot: number, out = new Float64Array(SPEC.LEN)): Float64Array {
    this._live('limbSpec');
    this._slot('limbSpec', slot);
    this._check('limbSpec', this._x.ik_get_limb(slot, this._spec));
    out.set(this._mem().subarray(this._spec / 8, this._spec / 8 + SPEC.LEN));
    return out;
  }

  /** Distances the limb in `slot` reaches within its hinge range, and that range (radians). */
  reach(slot: number): LimbReach {
    this._live('reach');
    this._slot('reach', slot);
    this._check('reach', this._x.ik_limb_reach(slot, this._small));
    const m = this._mem();
    const o = this._small / 8;
    return { minDistance: m[o]!, maxDistance: m[o + 1]!, minFlexion: m[o + 2]!, maxFlexion: m[o + 3]! };
  }

  /**
   * Solve one limb with the spec in `slot`. Pass `state` for the stateful variant (one per limb,
   * kept across frames). Returns `out`; throws SolverError, leaving `out` untouched, on bad input.
   */
  solveLimb(slot: number, input: LimbInput | Float64Array, out: LimbResult, state?: LimbState): LimbResult {
    this._live('solveLimb');
    const data = input instanceof LimbInput ? input.data : input;
    if (data.length !== INPUT.LEN) throw new RangeError(`LimbSolver.solveLimb: input must have ${INPUT.LEN} numbers, got ${data.length}`);
    const m = this._mem();
    m.set(data, this._in / 8);
    let statePtr = 0;
    if (state) {
      m.set(state.data, this._state / 8);
      statePtr = this._state;
    }
    const r = this._x.ik_solve_limb(slot, this._in, this._out, statePtr);
    if (r < 0) {
      if (!Number.isInteger(slot) || slot < 0 || slot >= SLOTS) this._slot('solveLimb', slot);
      throw new SolverError('solveLimb', r);
    }
    const m2 = this._mem();
    copyFrom(out.data, m2, this._out / 8, OUTPUT.LEN);
    if (state) copyFrom(state.data, m2, this._state / 8, STATE.LEN);
    return out;
  }

  /** The swivel angle of a limb pose (world positions, optional base rotation) and its flags. */
  swivelFromPose(slot: number, pose: LimbPoseInput): { swivel: number; flags: number } {
    this._live('swivelFromPose');
    this._slot('swivelFromPose', slot);
    const m = this._mem();
    const o = this._small / 8;
    const sizes = [4, 3, 3, 3, 4] as const;
    let at = o;
    SWIVEL_FIELDS.forEach((f, i) => {
      const v = pose[f];
      const n = sizes[i]!;
      if (v === undefined) {
        m.fill(0, at, at + n);
      } else {
        if (v.length !== n) throw new RangeError(`LimbSolver.swivelFromPose: ${f} must have ${n} numbers, got ${v.length}`);
        m.set(v, at);
      }
      at += n;
    });
    m[at] = pose.baseRotation ? 1 : 0;
    this._check('swivelFromPose', this._x.ik_swivel_from_pose(slot, this._small, this._small + 8 * SWIVEL_INPUT_LEN));
    const m2 = this._mem();
    return { swivel: m2[o + SWIVEL_INPUT_LEN]!, flags: m2[o + SWIVEL_INPUT_LEN + 1]! };
  }

  /**
   * The whole body on one forward kinematics, with the body from setBody: the torso, the root
   * (placed under the head target with rootFromHead), the collars' reach assist, soft knees,
   * then all four limbs.
   */
  solveBody(input: BodyInput, out: BodyResult, states?: readonly [LimbState, LimbState, LimbState, LimbState]): BodyResult {
    this._live('solveBody');
    const m = this._mem();
    m.set(input.data, this._body / 8);
    if (states) for (let i = 0; i < 4; i++) m.set(states[i]!.data, this._bodyState / 8 + i * STATE.LEN);
    const r = this._x.ik_solve_body(this._body, this._bodyOut, states ? this._bodyState : 0);
    if (r < 0) {
      const at = this._x.ik_error_index();
      // -19 concerns a joint's local rotation, -21 an assembly field; the limb target codes name the limb.
      const item = r === -19 ? `localRotations of ${JOINT_NAMES[at]}` : r === -21 ? ASSEMBLY_FIELDS[at - BODY_INPUT.ROOT_FROM_HEAD] : r === -18 || at < 0 ? undefined : LIMB_NAMES[at];
      throw new SolverError('solveBody', r, item);
    }
    const m2 = this._mem();
    copyFrom(out.data, m2, this._bodyOut / 8, BODY_OUTPUT.LEN);
    if (states) for (let i = 0; i < 4; i++) copyFrom(states[i]!.data, m2, this._bodyState / 8 + i * STATE.LEN, STATE.LEN);
    return out;
  }

  /**
   * Solve `frames` x 4 limbs (slots 0-3 per frame) in one call: `input` is frames x 4 x INPUT.LEN,
   * `output` frames x 4 x OUTPUT.LEN, frame-major. `state` (4 x STATE.LEN) carries the stateful
   * variant through the frames in order. Returns the OR of all flags. All input is checked before
   * anything is written. The module buffer grows once to the largest batch seen.
   */
  solveBatch(frames: number, input: Float64Array, output: Float64Array, state?: Float64Array): number {
    this._live('solveBatch');
    if (!Number.isInteger(frames) || frames < 0) throw new RangeError(`LimbSolver.solveBatch: frames must be a non-negative integer, got ${frames}`);
    const nIn = frames * 4 * INPUT.LEN;
    const nOut = frames * 4 * OUTPUT.LEN;
    if (input.length < nIn) throw new RangeError(`LimbSolver.solveBatch: input must have ${nIn} numbers for ${frames} frames, got ${input.length}`);
    if (output.length < nOut) throw new RangeError(`LimbSolver.solveBatch: output must have ${nOut} numbers for ${frames} frames, got ${output.length}`);
    if (state && state.length !== 4 * STATE.LEN) throw new RangeError(`LimbSolver.solveBatch: state must have ${4 * STATE.LEN} numbers, got ${state.length}`);
    const need = nIn + nOut + 4 * STATE.LEN;
    if (this._batch.count < need) {
      if (this._batch.ptr) this._x.ik_free(this._batch.ptr, this._batch.count);
      const ptr = this._x.ik_alloc(need);
      if (ptr === 0) throw new RangeError(`LimbSolver.solveBatch: the module cannot allocate ${need} numbers for ${frames} frames`);
      this._batch = { ptr, count: need };
    }
    const pIn = this._batch.ptr;
    const pOut = pIn + 8 * nIn;
    const pState = pOut + 8 * nOut;
    const m = this._mem();
    m.set(input.subarray(0, nIn), pIn / 8);
    if (state) m.set(state, pState / 8);
    const r = this._x.ik_solve_batch(frames, pIn, pOut, state ? pState : 0);
    if (r < 0) throw new SolverError('solveBatch', r, batchItem(this._x));
    const m2 = this._mem();
    copyFrom(output, m2, pOut / 8, nOut);
    if (state) copyFrom(state, m2, pState / 8, 4 * STATE.LEN);
    return r;
  }

  /**
   * A batch of `frames` x 4 limb solves whose input, output and state live in module memory, for
   * offline work without copies: fill `batch.input`, call `batch.solve()`, read `batch.output`.
   */
  createBatch(frames: number): LimbBatch {
    this._live('createBatch');
    const batch = new LimbBatch(this._x, frames, () => this._live('LimbBatch.solve'));
    this._batches.add(batch);
    return batch;
  }

  /** Degrees of freedom [base twist, flexion, end twist, swing1, swing2] (radians) of local limb rotations. */
  jointAngles(slot: number, base: ArrayLike<number>, mid: ArrayLike<number>, end: ArrayLike<number>, out = new Float64Array(5)): Float64Array {
    this._live('jointAngles');
    this._slot('jointAngles', slot);
    const parts = { base, mid, end };
    for (const [name, q] of Object.entries(parts)) {
      if (q.length !== 4) throw new RangeError(`LimbSolver.jointAngles: ${name} must have 4 numbers, got ${q.length}`);
    }
    const m = this._mem();
    const o = this._small / 8;
    m.set(base, o);
    m.set(mid, o + 4);
    m.set(end, o + 8);
    const r = this._x.ik_joint_angles(slot, this._small, this._small + 8 * 12);
    if (r < 0) throw new SolverError('jointAngles', r, r === -19 ? `${Object.keys(parts)[this._x.ik_error_index()]} rotation` : undefined);
    out.set(this._mem().subarray(o + 12, o + 17));
    return out;
  }

  /** Free the module's buffers; the solver is unusable afterwards. */
  dispose(): void {
    if (this._disposed) return;
    const x = this._x;
    const bufs: [number, number][] = [
      [this._spec, SPEC.LEN], [this._in, INPUT.LEN], [this._out, OUTPUT.LEN], [this._state, STATE.LEN],
      [this._body, BODY_INPUT.LEN], [this._bodyOut, BODY_OUTPUT.LEN], [this._bodyState, 4 * STATE.LEN],
      [this._offsets, 3 * JOINT_COUNT], [this._small, SWIVEL_INPUT_LEN + 8],
    ];
    for (const [p, n] of bufs) x.ik_free(p, n);
    if (this._batch.ptr) x.ik_free(this._batch.ptr, this._batch.count);
    for (const b of this._batches) b.dispose();
    this._disposed = true;
  }
}

/**
 * Input, output and state of `frames` x 4 limb solves held in the solver's module memory (see
 * `LimbSolver.createBatch`). The views are renewed when module memory grows, so read
 * `batch.input` / `batch.output` again after creating other batches rather than keeping them.
 */
export class LimbBatch {
  readonly frames: number;
  private readonly _x: Exports;
  private readonly _ptr: number;
  private readonly _count: number;
  private readonly _check: () => void;
  private _buffer: ArrayBuffer | null = null;
  private _views: { input: Float64Array; output: Float64Array; state: Float64Array } | null = null;
  private _disposed = false;

  /** @internal Made by LimbSolver.createBatch. */
  constructor(exports: Exports, frames: number, check: () => void) {
    if (!Number.isInteger(frames) || frames <= 0) throw new RangeError(`LimbSolver.createBatch: frames must be a positive integer, got ${frames}`);
    this.frames = frames;
    this._x = exports;
    this._check = check;
    this._count = frames * 4 * (INPUT.LEN + OUTPUT.LEN) + 4 * STATE.LEN;
    this._ptr = exports.ik_alloc(this._count);
    if (this._ptr === 0) throw new RangeError(`LimbSolver.createBatch: the module cannot allocate ${frames} frames`);
    // Identity rotations, so an untouched item is a valid input.
    const input = this.input;
    for (let i = 0; i < frames * 4; i++) {
      input[i * INPUT.LEN + INPUT.PARENT_ROTATION + 3] = 1;
      input[i * INPUT.LEN + INPUT.TARGET_ROTATION + 3] = 1;
    }
  }

  private _v() {
    if (this._disposed) throw new Error('LimbBatch: the batch has been disposed');
    const buf = this._x.memory.buffer;
    if (this._views === null || this._buffer !== buf) {
      const at = this._ptr / 8;
      const nIn = this.frames * 4 * INPUT.LEN;
      const nOut = this.frames * 4 * OUTPUT.LEN;
      this._views = {
        input: new Float64Array(buf, this._ptr, nIn),
        output: new Float64Array(buf, 8 * (at + nIn), nOut),
        state: new Float64Array(buf, 8 * (at + nIn + nOut), 4 * STATE.LEN),
      };
      this._buffer = buf;
    }
    return this._views;
  }

  /** frames x 4 x INPUT.LEN, frame-major, limbs in slot order 0-3. */
  get input(): Float64Array {
    return this._v().input;
  }
  /** frames x 4 x OUTPUT.LEN. */
  get output(): Float64Array {
    return this._v().output;
  }
  /** 4 x STATE.LEN, carried through the frames by `solve({stateful: true})`. */
  get state(): Float64Array {
    return this._v().state;
  }

  /** Solve every frame with the specs in slots 0-3; returns the OR of all flags. */
  solve(options: { stateful?: boolean } = {}): number {
    this._check();
    const v = this._v();
    const r = this._x.ik_solve_batch(this.frames, v.input.byteOffset, v.output.byteOffset, options.stateful ? v.state.byteOffset : 0);
    if (r < 0) throw new SolverError('solveBatch', r, batchItem(this._x));
    return r;
  }

  dispose(): void {
    if (this._disposed) return;
    this._x.ik_free(this._ptr, this._count);
    this._disposed = true;
  }
}
