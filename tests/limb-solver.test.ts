import { readFileSync } from 'node:fs';
import { quat, vec3 } from 'gl-matrix';
import { beforeAll, describe, expect, it } from 'vitest';
import {
  BodyInput, BodyResult, INPUT, Joint, LIMB_JOINTS, PARENTS, LimbInput, LimbResult, LimbSolver, LimbState, OUTPUT, STATE, SolveFlags,
  SolverError, SolverLoadError, createBody, defaultBody,
} from '../src/index.js';
import { num, readVectors } from './vectors.js';

interface Case {
  name: string;
  limb: number;
  spec: number[];
  stateful: boolean;
  frames: { input: number[]; output: Record<string, number[] | number> }[];
}
interface LimbVectors {
  cases: Case[];
  errors: { spec: number[]; input: number[]; cases: { kind: 'spec' | 'input'; set: [number, number | string][]; code: number }[] };
}

const v = readVectors<LimbVectors>('limb-solver.json');

/**
 * Independent check of a solve: forward kinematics of the returned local rotations (gl-matrix,
 * not the module) must land on the returned elbow/knee and wrist/ankle positions.
 */
function expectForwardKinematics(spec: number[], input: number[], out: LimbResult) {
  const q = (a: ArrayLike<number>) => quat.fromValues(a[0]!, a[1]!, a[2]!, a[3]!);
  const parent = q(input.slice(INPUT.PARENT_ROTATION, INPUT.PARENT_ROTATION + 4));
  const base = quat.multiply(quat.create(), parent, q(out.baseRotation));
  const mid = quat.multiply(quat.create(), base, q(out.midRotation));
  const b = vec3.fromValues(input[INPUT.BASE_POSITION]!, input[INPUT.BASE_POSITION + 1]!, input[INPUT.BASE_POSITION + 2]!);
  const m = vec3.add(vec3.create(), b, vec3.transformQuat(vec3.create(), vec3.fromValues(spec[0]!, spec[1]!, spec[2]!), base));
  const e = vec3.add(vec3.create(), m, vec3.transformQuat(vec3.create(), vec3.fromValues(spec[3]!, spec[4]!, spec[5]!), mid));
  expectClose(out.midPosition, m, 1e-6, 'FK midPosition');
  expectClose(out.endPosition, e, 1e-6, 'FK endPosition');
  if ((out.flags & (SolveFlags.TARGET_FAR | SolveFlags.TARGET_NEAR)) === 0) {
    expectClose(e, input.slice(INPUT.TARGET_POSITION, INPUT.TARGET_POSITION + 3), 1e-6, 'FK end on target');
  }
}
const wasmUrl = new URL('../src/ik/wasm-ik.wasm', import.meta.url);
let solver: LimbSolver;

beforeAll(async () => {
  solver = await LimbSolver.load();
});

function expectClose(got: ArrayLike<number>, want: ArrayLike<number>, tol: number, what: string) {
  expect(got.length, what).toBe(want.length);
  for (let i = 0; i < want.length; i++) expect(Math.abs(got[i]! - want[i]!), `${what}[${i}]`).toBeLessThanOrEqual(tol);
}

describe('LimbSolver runs the shared vectors through the wasm module', () => {
  it.each(v.cases.map((c) => [c.name, c] as const))('%s', (_, c) => {
    solver.setLimb(7, c.spec);
    const state = new LimbState();
    const out = new LimbResult();
    for (const f of c.frames) {
      solver.solveLimb(7, Float64Array.from(f.input), out, c.stateful ? state : undefined);
      const o = f.output;
      expectClose(out.baseRotation, o.baseRotation as number[], 1e-12, 'baseRotation');
      expectClose(out.midRotation, o.midRotation as number[], 1e-12, 'midRotation');
      expectClose(out.endRotation, o.endRotation as number[], 1e-12, 'endRotation');
      expectClose(out.midPosition, o.midPosition as number[], 1e-12, 'midPosition');
      expectClose(out.endPosition, o.endPosition as number[], 1e-12, 'endPosition');
      expect(out.swivel).toBeCloseTo(o.swivel as number, 12);
      expect(out.flags).toBe(o.flags);
      expectForwardKinematics(c.spec, f.input, out);
    }
  });

  it.each(v.errors.cases.map((c) => [c.code, c] as const))('error code %i names the bad input and leaves the output untouched', (code, c) => {
    const spec = Float64Array.from(v.errors.spec);
    const input = Float64Array.from(v.errors.input);
    for (const [i, x] of c.set) (c.kind === 'spec' ? spec : input)[i] = num(x)!;
    const out = new LimbResult();
    out.data.fill(7);
    const call = () => (c.kind === 'spec' ? solver.setLimb(6, spec) : solver.setLimb(6, v.errors.spec).solveLimb(6, input, out));
    expect(call).toThrowError(SolverError);
    try {
      call();
    } catch (err) {
      expect((err as SolverError).code).toBe(code);
      expect((err as Error).message).toMatch(c.kind === 'spec' ? /LimbSolver\.setLimb: spec/ : /LimbSolver\.solveLimb: input\.\w+ is not/);
    }
    expect(Array.from(out.data).every((x) => x === 7)).toBe(true);
  });
});

describe('the whole-body solve assembles the body as the crate vectors say', () => {
  const a = readVectors<{ bodies: number[][][]; cases: { body: number; input: number[]; output: number[] }[] }>('body-assembly.json');
  it(`runs all ${a.cases.length} body-assembly cases through the wasm module (root from the head, reach assist, soft knees)`, () => {
    const inp = new BodyInput();
    const out = new BodyResult();
    for (const [i, c] of a.cases.entries()) {
      const body = defaultBody();
      body.offsets.set(a.bodies[c.body]!.flat());
      solver.setBody(body);
      inp.data.set(c.input);
      solver.solveBody(inp, out);
      expectClose(out.data, c.output, 1e-9, `case ${i}`);
    }
    solver.setBody(defaultBody());
  });
});

describe('LimbSolver API', () => {
  it('loads from bytes, from a file URL and from a compiled module', async () => {
    const bytes = readFileSync(wasmUrl);
    for (const src of [bytes, wasmUrl, new WebAssembly.Module(bytes)]) {
      const s = await LimbSolver.load(src);
      expect(s.setBody(defaultBody()).reach(0).maxDistance).toBeCloseTo(0.2421 + 0.2386, 12);
      s.dispose();
    }
  });

  it('gives a clear error for a missing, corrupt or foreign module', async () => {
    await expect(LimbSolver.load(new URL('./no-such.wasm', wasmUrl))).rejects.toThrow(/LimbSolver\.load: could not read the wasm module at .*no-such\.wasm/);
    await expect(LimbSolver.load(new Uint8Array([0, 97, 115, 109, 9, 9]))).rejects.toThrow(/LimbSolver\.load: .* is not a valid WebAssembly module/);
    const empty = new Uint8Array([0, 97, 115, 109, 1, 0, 0, 0]);
    await expect(LimbSolver.load(empty)).rejects.toThrow(SolverLoadError);
    await expect(LimbSolver.load(empty)).rejects.toThrow(/the module is not wasm-ik: it lacks memory, ik_layout/);
  });

  it('solves a whole body with the hands and feet on reachable targets', () => {
    const body = createBody({ height: 1.8, forearm: 0.27 });
    solver.setBody(body);
    const inp = new BodyInput();
    const root = [0.1, 1.0, -0.2];
    inp.rootPosition.set(root);
    // Rest positions of the limb bases (all rotations identity), then targets inside each reach.
    const rest = (j: number): number[] => {
      const p = [...root];
      for (let k = j; k > 0; k = PARENTS[k]!) for (let a = 0; a < 3; a++) p[a]! += body.offsets[3 * k + a]!;
      return p;
    };
    const dirs = [[0.3, -0.5, 0.8], [-0.2, 0.1, 0.9], [0.1, -0.9, 0.2], [0, -0.95, -0.1]];
    const targets = LIMB_JOINTS.map(([base], l) => {
      const d = dirs[l]!;
      const n = Math.hypot(...d);
      const reach = 0.8 * solver.reach(l).maxDistance;
      return rest(base).map((x, a) => x + (reach * d[a]!) / n);
    });
    targets.forEach((t, l) => {
      inp.limbs[l]!.targetPosition.set(t);
      inp.limbs[l]!.swivel = 0.4;
    });
    inp.limbs[2]!.aim.set([0, -0.3, 1]);
    const out = solver.solveBody(inp, new BodyResult());
    LIMB_JOINTS.forEach(([, , end], l) => {
      expectClose(out.worldPositions.subarray(3 * end, 3 * end + 3), targets[l]!, 1e-9, `limb ${l}`);
      expect(out.flags[l]! & (SolveFlags.TARGET_FAR | SolveFlags.TARGET_NEAR)).toBe(0);
    });
    expectClose(out.worldPositions.subarray(0, 3), [0.1, 1.0, -0.2], 0, 'root');
    // The wrist's world position follows from the local rotations by forward kinematics.
    expect(out.localRotations.subarray(4 * Joint.spine1, 4 * Joint.spine1 + 4)).toEqual(Float64Array.from([0, 0, 0, 1]));
  });

  it('batch solving equals solving limb by limb, state included', () => {
    solver.setBody(defaultBody());
    const frames = 6;
    const input = new Float64Array(frames * 4 * INPUT.LEN);
    for (let f = 0; f < frames; f++)
      for (let l = 0; l < 4; l++) {
        const at = (f * 4 + l) * INPUT.LEN;
        input.set([0, 0, 0, 1], at + INPUT.PARENT_ROTATION);
        input.set([0.4 - 0.01 * f, l >= 2 ? -0.8 : 0.05 * f, 0.1], at + INPUT.TARGET_POSITION);
        input.set([0, 0, 0, 1], at + INPUT.TARGET_ROTATION);
        input[at + INPUT.SWIVEL] = 0.3 * f - l;
      }
    const output = new Float64Array(frames * 4 * OUTPUT.LEN);
    // Without state the batch solves arms and legs two at a time (SIMD lanes): same numbers.
    solver.solveBatch(frames, input, output);
    const one0 = new LimbResult();
    for (let i = 0; i < frames * 4; i++) {
      solver.solveLimb(i % 4, input.subarray(i * INPUT.LEN, (i + 1) * INPUT.LEN), one0);
      expect(Array.from(output.subarray(i * OUTPUT.LEN, (i + 1) * OUTPUT.LEN))).toEqual(Array.from(one0.data));
    }
    const state = new Float64Array(4 * STATE.LEN);
    solver.solveBatch(frames, input, output, state);
    const states = [0, 1, 2, 3].map(() => new LimbState());
    const one = new LimbResult();
    for (let f = 0; f < frames; f++)
      for (let l = 0; l < 4; l++) {
        const at = (f * 4 + l) * INPUT.LEN;
        solver.solveLimb(l, input.subarray(at, at + INPUT.LEN), one, states[l]);
        expect(Array.from(output.subarray((f * 4 + l) * OUTPUT.LEN, (f * 4 + l + 1) * OUTPUT.LEN))).toEqual(Array.from(one.data));
      }
  });

  it('solves a batch in module memory exactly like solveBatch', () => {
    solver.setBody(defaultBody());
    const frames = 5;
    const batch = solver.createBatch(frames);
    const input = new Float64Array(frames * 4 * INPUT.LEN);
    for (let i = 0; i < frames * 4; i++) {
      const at = i * INPUT.LEN;
      input.set([0, 0, 0, 1], at + INPUT.PARENT_ROTATION);
      input.set([0.3, -0.2 - 0.02 * i, 0.1], at + INPUT.TARGET_POSITION);
      input.set([0, 0, 0, 1], at + INPUT.TARGET_ROTATION);
      input[at + INPUT.SWIVEL] = 0.2 * i;
    }
    batch.input.set(input);
    batch.solve({ stateful: true });
    const output = new Float64Array(frames * 4 * OUTPUT.LEN);
    const state = new Float64Array(4 * STATE.LEN);
    solver.solveBatch(frames, input, output, state);
    expect(Array.from(batch.output)).toEqual(Array.from(output));
    expect(Array.from(batch.state)).toEqual(Array.from(state));
    batch.input[3 * INPUT.LEN + INPUT.SWIVEL] = Number.POSITIVE_INFINITY;
    expect(() => batch.solve()).toThrow('LimbSolver.solveBatch: frame 0, right_leg: input.swivel is not finite');
    batch.dispose();
    expect(() => batch.solve()).toThrow(/disposed/);
  });

  it('takes the two-lane SIMD path on poses inside the ranges and matches solveLimb bit for bit', () => {
    // The vectors' in-range poses of the default body: each solves with no flag, so the batch
    // solves each frame's arms and legs as f64x2 pairs (wasm-ik/src/pair.rs).
    solver.setBody(defaultBody());
    const inRange = (limb: number) => v.cases.filter((c) => c.limb === limb && c.name.startsWith('body0') && c.name.includes('inside the ranges'));
    const perLimb = [0, 1, 2, 3].map(inRange);
    const frames = Math.min(...perLimb.map((c) => c.length));
    expect(frames).toBeGreaterThanOrEqual(3);
    const batch = solver.createBatch(frames);
    for (let f = 0; f < frames; f++)
      for (let l = 0; l < 4; l++) batch.input.set(perLimb[l]![f]!.frames[0]!.input, (f * 4 + l) * INPUT.LEN);
    expect(batch.solve()).toBe(0);
    const one = new LimbResult();
    for (let f = 0; f < frames; f++)
      for (let l = 0; l < 4; l++) {
        const i = f * 4 + l;
        solver.solveLimb(l, batch.input.subarray(i * INPUT.LEN, (i + 1) * INPUT.LEN), one);
        expect(Array.from(batch.output.subarray(i * OUTPUT.LEN, (i + 1) * OUTPUT.LEN))).toEqual(Array.from(one.data));
      }
    batch.dispose();
  });

  it('names the joint or limb of a bad whole-body input', () => {
    solver.setBody(defaultBody());
    const inp = new BodyInput();
    inp.localRotations[4 * Joint.neck + 3] = 3;
    expect(() => solver.solveBody(inp, new BodyResult())).toThrow('LimbSolver.solveBody: localRotations of neck: a local rotation is not a finite unit quaternion');
    inp.localRotations[4 * Joint.neck + 3] = 1;
    inp.limbs[3]!.targetPosition[0] = Number.NaN;
    expect(() => solver.solveBody(inp, new BodyResult())).toThrow('LimbSolver.solveBody: right_leg: input.targetPosition is not finite or beyond 1e6 m');
    inp.limbs[3]!.targetPosition[0] = 0;
    inp.kneeSoftness = 0.5;
    expect(() => solver.solveBody(inp, new BodyResult())).toThrow('LimbSolver.solveBody: kneeSoftness: body input: rootFromHead is not 0 or 1, reachAssist is not 0, 1 or 2');
    inp.kneeSoftness = 0;
    inp.reachAssist = 'torso';
    inp.rootFromHead = false;
    expect(() => solver.solveBody(inp, new BodyResult())).toThrow('LimbSolver.solveBody: reachAssist: body input: rootFromHead is not 0 or 1, reachAssist is not 0, 1 or 2 (2 needs rootFromHead)');
    expect(() => solver.jointAngles(0, [0, 0, 0, 1], [0, 0, 0, 2], [0, 0, 0, 1])).toThrow('LimbSolver.jointAngles: mid rotation: a local rotation is not');
    expect(() => solver.jointAngles(0, [0, 0, 0, 1], [0, 0, 1], [0, 0, 0, 1])).toThrow(RangeError);
  });

  it('names the frame and limb of a bad batch item and writes nothing', () => {
    solver.setBody(defaultBody());
    const input = new Float64Array(3 * 4 * INPUT.LEN);
    for (let i = 0; i < 12; i++) {
      input[i * INPUT.LEN + 3] = 1;
      input[i * INPUT.LEN + INPUT.TARGET_ROTATION + 3] = 1;
    }
    input[(2 * 4 + 1) * INPUT.LEN + INPUT.TARGET_POSITION + 1] = Number.NaN;
    const output = new Float64Array(3 * 4 * OUTPUT.LEN).fill(5);
    expect(() => solver.solveBatch(3, input, output)).toThrow('LimbSolver.solveBatch: frame 2, right_arm: input.targetPosition is not finite or beyond 1e6 m');
    expect(output.every((x) => x === 5)).toBe(true);
  });

  it('round-trips a pose through swivelFromPose', () => {
    solver.setBody(defaultBody());
    const inp = new LimbInput();
    inp.basePosition.set([0.2, 1.4, 0]);
    inp.targetPosition.set([0.35, 1.15, 0.3]);
    inp.swivel = 0.7;
    const out = solver.solveLimb(0, inp, new LimbResult());
    const { swivel, flags } = solver.swivelFromPose(0, { parentRotation: [0, 0, 0, 1], basePosition: inp.basePosition, midPosition: out.midPosition, endPosition: out.endPosition });
    expect(flags).toBe(0);
    expect(swivel).toBeCloseTo(out.swivel, 9);
    const angles = solver.jointAngles(0, out.baseRotation, out.midRotation, out.endRotation);
    const r = solver.reach(0);
    expect(angles[1]).toBeGreaterThan(r.minFlexion);
    expect(angles[1]).toBeLessThan(r.maxFlexion);
  });

  it('rejects use after dispose and bad slots', async () => {
    const s = await LimbSolver.load();
    expect(() => s.reach(9)).toThrow(RangeError);
    expect(() => s.solveLimb(3, new LimbInput(), new LimbResult())).toThrow(/bad arguments/);
    s.dispose();
    expect(() => s.setBody(defaultBody())).toThrow(/disposed/);
  });
});
