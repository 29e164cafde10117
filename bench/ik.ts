/**
 * The limb-solver benchmark: throughput and accuracy of the analytic wasm solver (one limb per
 * call and a whole batch per call) against three.js's CCDIKSolver on the same arm workload.
 *
 * Env-agnostic: no node: imports, so the same code runs under tsx in Node and in Chromium (via
 * Vite, see bench/browser-entry.ts). The caller may pass a loaded solver; otherwise it is loaded
 * with `LimbSolver.load()`, which finds the wasm module next to src/ik/limb-solver.ts in both.
 */
import { Bone, BufferGeometry, Float32BufferAttribute, Skeleton, SkinnedMesh, Uint16BufferAttribute } from 'three';
import { CCDIKSolver, type IK } from 'three/addons/animation/CCDIKSolver.js';
import { BODY_INPUT, BodyInput, BodyResult, INPUT, Joint, LIMB_JOINTS, LimbInput, LimbResult, LimbSolver, LimbState, OUTPUT, PARENTS, SolveFlags, createBody, forwardKinematics } from '../src/index.js';
import type { Body } from '../src/index.js';
import { measure, type TimingOptions } from './harness.js';

/**
 * CCDIKSolver iteration count used for the comparison: 1.
 * Reason: the three.js docs (JSDoc `@property {number} [iteration=1]` in
 * examples/jsm/animation/CCDIKSolver.js, and docs/examples/en/animations/CCDIKSolver.html:
 * "Default is 1") give 1, and neither the docs' code example nor the official example
 * webgl_animation_skinning_ik sets `iteration`, so both run with 1 (they call update() every
 * frame). Only an old source-header comment ("ik parameter example", removed in current three)
 * showed `iteration: 10`. Override with `--ccdik-iterations`.
 */
export const CCDIK_DOCUMENTED_ITERATIONS = 1;
/**
 * A second CCDIK figure with 10 iterations, the value the CCDIKSolver source header's
 * "ik parameter example" used in earlier three.js releases: what an app that wants the hand on
 * the target in one frame (instead of converging over several frames) would configure.
 */
export const CCDIK_CONVERGED_ITERATIONS = 10;

export type BenchEnv = 'node' | 'chromium';

export interface IkBenchOptions {
  env: BenchEnv;
  /** A loaded solver; loaded with LimbSolver.load() when absent. */
  solver?: LimbSolver | undefined;
  /** Number of arm solves in the workload (left and right arms alternately). */
  samples?: number | undefined;
  seed?: number | undefined;
  /** CCDIKSolver `iteration` for the timed CCDIK pass. */
  ccdikIterations?: number | undefined;
  timing?: TimingOptions | undefined;
  /** Progress lines (stderr in Node, console in the browser). */
  log?: ((line: string) => void) | undefined;
}

/** The figures printed as `{"ik": ...}`. */
export interface IkFigures {
  /**
   * The path the runtime runs: one whole-body solve a display frame (LimbSolver.solveBody, the
   * body assembly on, the four limbs' states carried), frames of a moving body; and per limb.
   */
  body_solves_per_s: number;
  body_limb_solves_per_s: number;
  limb_solves_per_s: number;
  batch_limb_solves_per_s: number;
  ccdik_limb_solves_per_s: number;
  max_end_error_m: number;
  ccdik_mean_end_error_m: number;
  ccdik_mean_iterations: number;
  ccdik_iterations_setting: number;
  speedup_vs_ccdik_single: number;
  speedup_vs_ccdik_batch: number;
  /** solveBatch, which copies input into module memory and output out of it. */
  batch_copying_limb_solves_per_s: number;
  ccdik_converged_iterations_setting: number;
  ccdik_converged_limb_solves_per_s: number;
  ccdik_converged_mean_end_error_m: number;
  ccdik_converged_max_end_error_m: number;
  ccdik_converged_mean_iterations: number;
  speedup_vs_ccdik_converged_single: number;
  speedup_vs_ccdik_converged_batch: number;
  /** The same solves with uniformly random wrist rotations (worst case: every solve clamps). */
  random_rotation_limb_solves_per_s: number;
  random_rotation_batch_limb_solves_per_s: number;
  env: BenchEnv;
  samples: number;
}

/** Figures that help read the main ones; shown in the table only. */
export interface IkDetails {
  batchFrames: number;
  batchLimbSolves: number;
  batchMaxEndError: number;
  batchMatchesSingle: boolean;
  /** Samples whose solve reported TARGET_FAR or TARGET_NEAR (should be 0: all targets are in reach). */
  outOfReach: number;
  /** CCDIK pass including the per-sample reset (rest pose, base, target, updateMatrixWorld). */
  ccdikWithResetPerS: number;
  ccdikResetOnlyPerS: number;
  ccdikMaxEndError: number;
  /** The wrapper's per-call JS work alone (copy 18 numbers in, 20 out, no wasm call). */
  copyInOutOnlyPerS: number;
  /** Per-limb cost of the batch call's copy-in/out alone (one big copy each way). */
  batchCopyOnlyPerS: number;
}

export interface IkBenchResult {
  figures: IkFigures;
  details: IkDetails;
}

export type Rng = () => number;

/** mulberry32: small, fast, deterministic (the soak's fault schedule uses it too). */
export function rngFrom(seed: number): Rng {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

function unitVector(rng: Rng, out: Float64Array | number[]): void {
  const z = 2 * rng() - 1;
  const phi = 2 * Math.PI * rng();
  const r = Math.sqrt(Math.max(0, 1 - z * z));
  out[0] = r * Math.cos(phi);
  out[1] = r * Math.sin(phi);
  out[2] = z;
}

/** A rotation about a random axis by an angle in [0, maxAngle]. */
function nearIdentity(rng: Rng, maxAngle: number, out: Float64Array): void {
  const axis = [0, 0, 0];
  unitVector(rng, axis);
  const h = 0.5 * maxAngle * rng();
  const s = Math.sin(h);
  out[0] = axis[0]! * s;
  out[1] = axis[1]! * s;
  out[2] = axis[2]! * s;
  out[3] = Math.cos(h);
}

/** A uniformly distributed unit quaternion (Shoemake). */
function uniformRotation(rng: Rng, out: Float64Array): void {
  const u1 = rng();
  const u2 = 2 * Math.PI * rng();
  const u3 = 2 * Math.PI * rng();
  const a = Math.sqrt(1 - u1);
  const b = Math.sqrt(u1);
  out[0] = a * Math.sin(u2);
  out[1] = a * Math.cos(u2);
  out[2] = b * Math.sin(u3);
  out[3] = b * Math.cos(u3);
}

function offset(body: Body, joint: number): [number, number, number] {
  const o = body.offsets;
  return [o[3 * joint]!, o[3 * joint + 1]!, o[3 * joint + 2]!];
}

/** Rest (T-pose) world position of `joint`, pelvis placed so the soles are at y = 0. */
function restPosition(body: Body, joint: number): [number, number, number] {
  let pelvisY = body.ankleHeight;
  for (let j = LIMB_JOINTS[2]![2]; j > 0; j = PARENTS[j]!) pelvisY -= body.offsets[3 * j + 1]!;
  const p: [number, number, number] = [0, pelvisY, 0];
  for (let j = joint; j > 0; j = PARENTS[j]!) {
    const o = offset(body, j);
    p[0] += o[0];
    p[1] += o[1];
    p[2] += o[2];
  }
  return p;
}

/**
 * One random solve for the limb in `slot`: parent rotation within 0.3 rad of identity, base at
 * its rest position +-2 cm, target in a random direction at a distance inside [minDistance,
 * maxDistance] (1% margin each end), a random end rotation and a swivel in [-pi, pi].
 */
function fillSample(rng: Rng, solver: LimbSolver, body: Body, slot: number, input: LimbInput, settle = true): void {
  const reach = solver.reach(slot);
  nearIdentity(rng, 0.3, input.parentRotation);
  const base = restPosition(body, LIMB_JOINTS[slot]![0]);
  for (let k = 0; k < 3; k++) input.basePosition[k] = base[k]! + 0.04 * (rng() - 0.5);
  const dir = [0, 0, 0];
  unitVector(rng, dir);
  const d = reach.minDistance + (reach.maxDistance - reach.minDistance) * (0.01 + 0.98 * rng());
  for (let k = 0; k < 3; k++) input.targetPosition[k] = input.basePosition[k]! + d * dir[k]!;
  uniformRotation(rng, input.targetRotation);
  input.swivel = Math.PI * (2 * rng() - 1);
  input.aim.fill(0);
  if (settle) settleIntoRange(solver, slot, input);
}

const settled = new LimbResult();
const q1 = new Float64Array(4);
const q2 = new Float64Array(4);
/**
 * Make the sample a pose a person can take: solve it once and ask for the wrist or ankle rotation
 * and the swivel that solve ended with (inside every range), so the timed solves see tracked-like
 * input instead of uniformly random hand rotations, most of which no wrist can take.
 */
function settleIntoRange(solver: LimbSolver, slot: number, input: LimbInput): void {
  solver.solveLimb(slot, input, settled);
  quatMultiply(input.parentRotation, settled.baseRotation, q1);
  quatMultiply(q1, settled.midRotation, q2);
  quatMultiply(q2, settled.endRotation, input.targetRotation);
  input.swivel = settled.swivel;
}

function quatMultiply(a: ArrayLike<number>, b: ArrayLike<number>, out: Float64Array): void {
  const [ax, ay, az, aw] = [a[0]!, a[1]!, a[2]!, a[3]!];
  const [bx, by, bz, bw] = [b[0]!, b[1]!, b[2]!, b[3]!];
  out[0] = aw * bx + ax * bw + ay * bz - az * by;
  out[1] = aw * by - ax * bz + ay * bw + az * bx;
  out[2] = aw * bz + ax * by - ay * bx + az * bw;
  out[3] = aw * bw - ax * bx - ay * by - az * bz;
}

export const DEFAULT_SEED = 0x6d616e69;

/** Numbers of a body frame the bench writes (the body input up to its assembly switches). */
const BODY_FRAME = BODY_INPUT.ROOT_FROM_HEAD;

/**
 * `n` whole-body inputs of a body turning and bending over time (head target, root yaw, torso
 * bends, wrist targets around the shoulders within reach, ankle targets near the legs' reach):
 * consecutive frames move a little, as display frames do.
 */
function makeBodyFrames(rng: Rng, solver: LimbSolver, body: Body, n: number): Float64Array[] {
  const rest = new Float64Array(88);
  for (let j = 0; j < 22; j++) rest[4 * j + 3] = 1;
  const pos = new Float64Array(66);
  forwardKinematics(body.offsets, [0, 0, 0], rest, pos, new Float64Array(88));
  const phase = [rng(), rng(), rng(), rng()].map((x) => 2 * Math.PI * x);
  const frames: Float64Array[] = [];
  for (let i = 0; i < n; i++) {
    const t = i / 90;
    const f = new Float64Array(BODY_FRAME);
    const yaw = 0.8 * Math.sin(0.7 * t + phase[0]!);
    f.set([0.3 * Math.sin(t), 1.6 + 0.05 * Math.sin(2 * t), 0.2 * Math.cos(t)], 0);
    const R = BODY_INPUT.LOCAL_ROTATIONS;
    for (let j = 0; j < 22; j++) f[R + 4 * j + 3] = 1;
    f.set([0, Math.sin(yaw / 2), 0, Math.cos(yaw / 2)], R);
    const bend = 0.15 * Math.sin(1.3 * t + phase[1]!);
    for (const j of [Joint.spine1, Joint.spine2, Joint.spine3]) f.set([Math.sin(bend / 2), 0, 0, Math.cos(bend / 2)], R + 4 * j);
    const c = Math.cos(yaw), sn = Math.sin(yaw);
    LIMB_JOINTS.forEach(([base], l) => {
      const at = BODY_INPUT.LIMBS + BODY_INPUT.LIMB_LEN * l;
      const reach = solver.reach(l).maxDistance;
      const a = 2.1 * t + phase[l]!;
      const d = l < 2 ? [0.5 * Math.cos(a) * (l === 0 ? 1 : -1), -0.6 + 0.4 * Math.sin(a), 0.5] : [0.05 * Math.sin(a), -1, 0.15 * Math.cos(a)];
      const k = (l < 2 ? 0.7 : 0.97) * reach / Math.hypot(d[0]!, d[1]!, d[2]!);
      // Around the rest joint below the head, turned with the root.
      const h = 3 * Joint.head;
      const x = pos[3 * base]! - pos[h]! + k * d[0]!, z = pos[3 * base + 2]! - pos[h + 2]! + k * d[2]!;
      f.set([f[0]! + c * x + sn * z, f[1]! + pos[3 * base + 1]! - pos[h + 1]! + k * d[1]!, f[2]! - sn * x + c * z], at);
      f.set([0, 0, 0, 1], at + BODY_INPUT.LIMB_TARGET_ROTATION);
      f[at + BODY_INPUT.LIMB_SWIVEL] = 0.3 * Math.sin(a);
      if (l >= 2) f.set([0, -0.4, 0.9], at + BODY_INPUT.LIMB_AIM);
    });
    frames.push(f);
  }
  return frames;
}

export interface Workload {
  /** Slot of each arm sample: 0, 1, 0, 1, ... */
  slots: Uint8Array;
  /** The arm solves. */
  inputs: LimbInput[];
  /** As many leg solves (slots 2, 3, 2, 3, ...), for the leg slots of the batch. */
  legs: LimbInput[];
}

/** The deterministic workload: `n` arm solves (left and right alternately) and `n` leg solves. */
export function makeWorkload(solver: LimbSolver, body: Body, n: number, seed: number, settle = true): Workload {
  const rng = rngFrom(seed);
  const slots = new Uint8Array(n);
  const inputs: LimbInput[] = [];
  const legs: LimbInput[] = [];
  for (let i = 0; i < n; i++) {
    slots[i] = i & 1;
    const input = new LimbInput();
    fillSample(rng, solver, body, i & 1, input, settle);
    inputs.push(input);
    const leg = new LimbInput();
    fillSample(rng, solver, body, 2 + (i & 1), leg, settle);
    legs.push(leg);
  }
  return { slots, inputs, legs };
}

function distance(a: ArrayLike<number>, ai: number, b: ArrayLike<number>, bi: number): number {
  const dx = a[ai]! - b[bi]!;
  const dy = a[ai + 1]! - b[bi + 1]!;
  const dz = a[ai + 2]! - b[bi + 2]!;
  return Math.sqrt(dx * dx + dy * dy + dz * dz);
}

/** A three.js arm: collar (the base's parent) -> shoulder -> elbow -> wrist, plus a target bone. */
interface CcdRig {
  mesh: SkinnedMesh;
  collar: Bone;
  shoulder: Bone;
  elbow: Bone;
  wrist: Bone;
  target: Bone;
  ik: IK;
  solver: CCDIKSolver;
}

const BONE = { collar: 0, shoulder: 1, elbow: 2, wrist: 3, target: 4 } as const;

function buildRig(upperArm: [number, number, number], forearm: [number, number, number], iteration: number): CcdRig {
  const collar = new Bone();
  const shoulder = new Bone();
  const elbow = new Bone();
  const wrist = new Bone();
  const target = new Bone();
  collar.add(shoulder);
  shoulder.add(elbow);
  elbow.position.set(...upperArm);
  elbow.add(wrist);
  wrist.position.set(...forearm);
  // A tiny skinned geometry: one triangle, every weight on bone 0.
  const geometry = new BufferGeometry();
  geometry.setAttribute('position', new Float32BufferAttribute([0, 0, 0, 0.01, 0, 0, 0, 0.01, 0], 3));
  geometry.setAttribute('skinIndex', new Uint16BufferAttribute([0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], 4));
  geometry.setAttribute('skinWeight', new Float32BufferAttribute([1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0], 4));
  const mesh = new SkinnedMesh(geometry);
  mesh.add(collar);
  mesh.add(target);
  mesh.bind(new Skeleton([collar, shoulder, elbow, wrist, target]));
  // No rotationMin/rotationMax or hinge `limitation` on either link: CCDIK runs unconstrained
  // ball joints, its cheapest and best-converging configuration (our solver does enforce the
  // elbow hinge and range of motion, so this favours CCDIK).
  const ik: IK = {
    target: BONE.target,
    effector: BONE.wrist,
    links: [{ index: BONE.elbow }, { index: BONE.shoulder }],
    iteration,
  };
  return { mesh, collar, shoulder, elbow, wrist, target, ik, solver: new CCDIKSolver(mesh, [ik]) };
}

/** Rest pose, base and parent rotation of the sample, target at the sample's target (world). */
function poseRig(rig: CcdRig, input: LimbInput): void {
  rig.shoulder.quaternion.identity();
  rig.elbow.quaternion.identity();
  const p = input.basePosition;
  const q = input.parentRotation;
  const t = input.targetPosition;
  rig.collar.position.set(p[0]!, p[1]!, p[2]!);
  rig.collar.quaternion.set(q[0]!, q[1]!, q[2]!, q[3]!);
  // The mesh sits at the origin unrotated, so the target bone's local position is its world one.
  rig.target.position.set(t[0]!, t[1]!, t[2]!);
  rig.collar.updateMatrixWorld(true);
  rig.target.updateMatrixWorld(true);
}

function sameRotation(a: Float64Array, bone: Bone, at: number): boolean {
  const q = bone.quaternion;
  return a[at] === q.x && a[at + 1] === q.y && a[at + 2] === q.z && a[at + 3] === q.w;
}

function keepRotation(a: Float64Array, bone: Bone, at: number): void {
  const q = bone.quaternion;
  a[at] = q.x;
  a[at + 1] = q.y;
  a[at + 2] = q.z;
  a[at + 3] = q.w;
}

const round = (x: number, digits: number) => Number(x.toPrecision(digits));

export async function runIkBench(options: IkBenchOptions): Promise<IkBenchResult> {
  const log = options.log ?? (() => {});
  const n = options.samples ?? 4096;
  if (!Number.isInteger(n) || n < 2 || n % 2 !== 0) throw new RangeError(`ik bench: samples must be an even integer >= 2, got ${n}`);
  const setting = options.ccdikIterations ?? CCDIK_DOCUMENTED_ITERATIONS;
  if (!Number.isInteger(setting) || setting < 1) throw new RangeError(`ik bench: ccdikIterations must be a positive integer, got ${setting}`);
  const timing = options.timing ?? {};
  const solver = options.solver ?? (await LimbSolver.load());
  const body = createBody({ height: 1.75 });
  solver.setBody(body);

  const { slots, inputs, legs } = makeWorkload(solver, body, n, options.seed ?? DEFAULT_SEED);
  const out = new LimbResult();

  // Accuracy of the single-limb path (untimed).
  let maxErr = 0;
  let outOfReach = 0;
  const single = new Float64Array(n * OUTPUT.LEN);
  for (let i = 0; i < n; i++) {
    const input = inputs[i]!;
    solver.solveLimb(slots[i]!, input, out);
    single.set(out.data, i * OUTPUT.LEN);
    maxErr = Math.max(maxErr, distance(out.endPosition, 0, input.targetPosition, 0));
    if (out.flags & (SolveFlags.TARGET_FAR | SolveFlags.TARGET_NEAR)) outOfReach++;
  }
  log(`ik: ${n} arm samples, max end error ${maxErr.toExponential(2)} m`);

  log('ik: timing solveLimb');
  const singleTime = measure(() => {
    for (let i = 0; i < n; i++) solver.solveLimb(slots[i]!, inputs[i]!, out);
  }, n, timing);

  // Batch: frame f holds arm samples 2f (left) and 2f+1 (right) and leg samples 2f, 2f+1.
  const frames = n / 2;
  const batchIn = new Float64Array(frames * 4 * INPUT.LEN);
  const batchOut = new Float64Array(frames * 4 * OUTPUT.LEN);
  for (let f = 0; f < frames; f++) {
    const at = f * 4 * INPUT.LEN;
    batchIn.set(inputs[2 * f]!.data, at);
    batchIn.set(inputs[2 * f + 1]!.data, at + INPUT.LEN);
    batchIn.set(legs[2 * f]!.data, at + 2 * INPUT.LEN);
    batchIn.set(legs[2 * f + 1]!.data, at + 3 * INPUT.LEN);
  }
  solver.solveBatch(frames, batchIn, batchOut);
  let batchErr = 0;
  let batchMatchesSingle = true; // and the in-place batch matches solveBatch
  for (let l = 0; l < frames * 4; l++) {
    batchErr = Math.max(batchErr, distance(batchOut, l * OUTPUT.LEN + OUTPUT.END_POSITION, batchIn, l * INPUT.LEN + INPUT.TARGET_POSITION));
    const f = l >> 2;
    const limb = l & 3;
    if (limb < 2) {
      const s = (2 * f + limb) * OUTPUT.LEN;
      for (let k = 0; k < OUTPUT.LEN; k++) if (batchOut[l * OUTPUT.LEN + k] !== single[s + k]) batchMatchesSingle = false;
    }
  }
  log(`ik: batch of ${frames} frames x 4 limbs, max end error ${batchErr.toExponential(2)} m, arms ${batchMatchesSingle ? 'match' : 'DIFFER from'} solveLimb`);

  log('ik: timing solveBatch (copying in and out)');
  const batchCopyingTime = measure(() => {
    solver.solveBatch(frames, batchIn, batchOut);
  }, frames * 4, timing);
  // The batch entry point for offline work: input and output in module memory, no copies.
  const batch = solver.createBatch(frames);
  batch.input.set(batchIn);
  batch.solve();
  for (let k = 0; k < batchOut.length; k++) if (batch.output[k] !== batchOut[k]) batchMatchesSingle = false;
  log('ik: timing LimbBatch.solve (in place)');
  const batchTime = measure(() => {
    batch.solve();
  }, frames * 4, timing);

  // What the wrapper does around each wasm call, without the call: copy in, copy out.
  const fakeMemory = new Float64Array(1 << 16);
  const inAt = 1024;
  const outAt = 2048;
  log('ik: timing the copy-in/out alone');
  const copyTime = measure(() => {
    for (let i = 0; i < n; i++) {
      fakeMemory.set(inputs[i]!.data, inAt);
      out.data.set(fakeMemory.subarray(outAt, outAt + OUTPUT.LEN));
    }
  }, n, timing);
  const fakeBatch = new Float64Array(batchIn.length + batchOut.length);
  const batchCopyTime = measure(() => {
    fakeBatch.set(batchIn, 0);
    batchOut.set(fakeBatch.subarray(batchIn.length, batchIn.length + batchOut.length));
  }, frames * 4, timing);

  const bodyFrames = makeBodyFrames(rngFrom((options.seed ?? DEFAULT_SEED) + 2), solver, body, 512);
  const bodyIn = new BodyInput();
  const bodyOut = new BodyResult();
  const states = [new LimbState(), new LimbState(), new LimbState(), new LimbState()] as const;
  bodyIn.rootFromHead = true;
  bodyIn.reachAssist = 'torso';
  bodyIn.kneeSoftness = 0.01;
  log('ik: timing solveBody (the runtime path: a whole body a frame, assembly on, states carried)');
  const bodyTime = measure(() => {
    for (const f of bodyFrames) {
      bodyIn.data.set(f); // (BODY_FRAME numbers: the assembly switches after them stay)
      solver.solveBody(bodyIn, bodyOut, states);
    }
  }, bodyFrames.length, timing);

  const ccd = runCcdik(body, slots, inputs, setting, timing, log);
  const ccdConverged = runCcdik(body, slots, inputs, CCDIK_CONVERGED_ITERATIONS, timing, log);
  const ccdPerS = ccd.perS;

  // The same workload with uniformly random wrist rotations (most outside any wrist's range,
  // so every solve clamps): the solver's worst case.
  const rough = makeWorkload(solver, body, n, (options.seed ?? DEFAULT_SEED) + 1, false);
  log('ik: timing solveLimb, random wrist rotations');
  const roughSingle = measure(() => {
    for (let i = 0; i < n; i++) solver.solveLimb(rough.slots[i]!, rough.inputs[i]!, out);
  }, n, timing);
  for (let f = 0; f < frames; f++) {
    const at = f * 4 * INPUT.LEN;
    batch.input.set(rough.inputs[2 * f]!.data, at);
    batch.input.set(rough.inputs[2 * f + 1]!.data, at + INPUT.LEN);
    batch.input.set(rough.legs[2 * f]!.data, at + 2 * INPUT.LEN);
    batch.input.set(rough.legs[2 * f + 1]!.data, at + 3 * INPUT.LEN);
  }
  log('ik: timing LimbBatch.solve, random wrist rotations');
  const roughBatch = measure(() => {
    batch.solve();
  }, frames * 4, timing);
  batch.dispose();

  const figures: IkFigures = {
    body_solves_per_s: Math.round(bodyTime.opsPerSec),
    body_limb_solves_per_s: Math.round(4 * bodyTime.opsPerSec),
    limb_solves_per_s: Math.round(singleTime.opsPerSec),
    batch_limb_solves_per_s: Math.round(batchTime.opsPerSec),
    ccdik_limb_solves_per_s: Math.round(ccdPerS),
    max_end_error_m: round(maxErr, 3),
    ccdik_mean_end_error_m: round(ccd.meanErr, 3),
    ccdik_mean_iterations: round(ccd.meanIterations, 4),
    ccdik_iterations_setting: setting,
    speedup_vs_ccdik_single: round(singleTime.opsPerSec / ccdPerS, 3),
    speedup_vs_ccdik_batch: round(batchTime.opsPerSec / ccdPerS, 3),
    batch_copying_limb_solves_per_s: Math.round(batchCopyingTime.opsPerSec),
    ccdik_converged_iterations_setting: CCDIK_CONVERGED_ITERATIONS,
    ccdik_converged_limb_solves_per_s: Math.round(ccdConverged.perS),
    ccdik_converged_mean_end_error_m: round(ccdConverged.meanErr, 3),
    ccdik_converged_max_end_error_m: round(ccdConverged.maxErr, 3),
    ccdik_converged_mean_iterations: round(ccdConverged.meanIterations, 4),
    speedup_vs_ccdik_converged_single: round(singleTime.opsPerSec / ccdConverged.perS, 3),
    speedup_vs_ccdik_converged_batch: round(batchTime.opsPerSec / ccdConverged.perS, 3),
    random_rotation_limb_solves_per_s: Math.round(roughSingle.opsPerSec),
    random_rotation_batch_limb_solves_per_s: Math.round(roughBatch.opsPerSec),
    env: options.env,
    samples: n,
  };
  const details: IkDetails = {
    batchFrames: frames,
    batchLimbSolves: frames * 4,
    batchMaxEndError: batchErr,
    batchMatchesSingle,
    outOfReach,
    ccdikWithResetPerS: ccd.withResetPerS,
    ccdikResetOnlyPerS: ccd.resetOnlyPerS,
    ccdikMaxEndError: ccd.maxErr,
    copyInOutOnlyPerS: Math.round(copyTime.opsPerSec),
    batchCopyOnlyPerS: Math.round(batchCopyTime.opsPerSec),
  };
  if (maxErr >= 1e-5) log(`ik: WARNING: max end error ${maxErr} m is not below 1e-5 m`);
  if (batchErr >= 1e-5) log(`ik: WARNING: batch max end error ${batchErr} m is not below 1e-5 m`);
  if (outOfReach > 0) log(`ik: WARNING: ${outOfReach} samples reported a target out of reach`);
  return { figures, details };
}

interface CcdikFigures {
  perS: number;
  meanErr: number;
  maxErr: number;
  meanIterations: number;
  withResetPerS: number;
  resetOnlyPerS: number;
}

/** CCDIKSolver on the arm samples with `setting` iterations: accuracy, sweeps used, speed. */
function runCcdik(body: Body, slots: Uint8Array, inputs: LimbInput[], setting: number, timing: TimingOptions, log: (line: string) => void): CcdikFigures {
  const n = inputs.length;
  // CCDIK: one rig per arm with the body's segment lengths.
  const rigs = [0, 1].map((slot) => {
    const [, mid, end] = LIMB_JOINTS[slot]!;
    return buildRig(offset(body, mid), offset(body, end), setting);
  });
  const rigOf = (i: number) => rigs[slots[i]!]!;

  let ccdErrSum = 0;
  let ccdErrMax = 0;
  for (let i = 0; i < n; i++) {
    const rig = rigOf(i);
    poseRig(rig, inputs[i]!);
    rig.solver.update();
    const e = distance(rig.wrist.matrixWorld.elements, 12, inputs[i]!.targetPosition, 0);
    ccdErrSum += e;
    ccdErrMax = Math.max(ccdErrMax, e);
  }
  const ccdMeanErr = ccdErrSum / n;
  log(`ik: CCDIK iteration ${setting}: mean end error ${ccdMeanErr.toExponential(2)} m, max ${ccdErrMax.toExponential(2)} m`);

  // Iterations CCDIK performs: one-sweep updates until a sweep rotates nothing (every link's
  // angle < 1e-5 rad, CCDIKSolver's own test, leaves the quaternions untouched) or the setting.
  for (const rig of rigs) rig.ik.iteration = 1;
  const kept = new Float64Array(8);
  let sweeps = 0;
  for (let i = 0; i < n; i++) {
    const rig = rigOf(i);
    poseRig(rig, inputs[i]!);
    for (let k = 1; k <= setting; k++) {
      keepRotation(kept, rig.shoulder, 0);
      keepRotation(kept, rig.elbow, 4);
      rig.solver.update();
      sweeps++;
      if (sameRotation(kept, rig.shoulder, 0) && sameRotation(kept, rig.elbow, 4)) break;
    }
  }
  for (const rig of rigs) rig.ik.iteration = setting;
  const meanIterations = sweeps / n;

  // Timed: update() alone = (reset + update) - (reset only), the reset being the rest pose,
  // base, target and updateMatrixWorld that each cold-started sample needs.
  log('ik: timing CCDIKSolver.update');
  const withReset = measure(() => {
    for (let i = 0; i < n; i++) {
      const rig = rigOf(i);
      poseRig(rig, inputs[i]!);
      rig.solver.update();
    }
  }, n, timing);
  const resetOnly = measure(() => {
    for (let i = 0; i < n; i++) poseRig(rigOf(i), inputs[i]!);
  }, n, timing);
  const updateSec = withReset.secPerOp - resetOnly.secPerOp;
  const ccdPerS = updateSec > 0 ? 1 / updateSec : withReset.opsPerSec;
  if (!(updateSec > 0)) log('ik: warning: the reset-only loop timed slower than reset + update; reporting reset + update');

  return {
    perS: ccdPerS,
    meanErr: ccdMeanErr,
    maxErr: ccdErrMax,
    meanIterations,
    withResetPerS: Math.round(withReset.opsPerSec),
    resetOnlyPerS: Math.round(resetOnly.opsPerSec),
  };
}
