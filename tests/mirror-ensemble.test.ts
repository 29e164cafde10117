// The mirror ensemble (src/runtime/mirror-ensemble.ts) against the shared vectors that Python's
// mirror_ensemble.py writes (tests/vectors/mirror-ensemble.json), and NetworkModel with it: a
// step (and a sequence) is the ensemble of the model run once on the trackers and once on their
// mirror, in one onnxruntime call with two streams' states.
import { describe, expect, it } from 'vitest';
import { ensembleInto, mirrorTrackers } from '../src/runtime/mirror-ensemble.js';
import { NetworkModel, NetworkOutput } from '../src/runtime/network-model.js';
import { sequenceStep } from '../src/runtime/network-scheduler.js';
import { readVectors } from './vectors.js';

type Outputs = {
  root_rotation: number[][];
  torso_rotations: number[][][];
  wrist_rotations: number[][][];
  swivel_cos_sin: number[][][];
  ankle_targets: number[][][];
  toe_directions: number[][][];
  contacts: number[][];
};
const v = readVectors<{
  trackers: { positions: number[][][]; rotations: number[][][]; mirrored_positions: number[][][]; mirrored_rotations: number[][][] };
  points: { positions: number[][][]; mirrored_positions: number[][][] };
  outputs: { plain: Outputs; mirrored: Outputs; ensemble: Outputs };
}>('mirror-ensemble.json');

function stepOf(o: Outputs, t: number): NetworkOutput {
  const s = new NetworkOutput();
  s.rootRotation.set(o.root_rotation[t]!);
  s.torsoRotations.set(o.torso_rotations[t]!.flat());
  s.wristRotations.set(o.wrist_rotations[t]!.flat());
  s.swivelCosSin.set(o.swivel_cos_sin[t]!.flat());
  s.ankleTargets.set(o.ankle_targets[t]!.flat());
  s.toeDirections.set(o.toe_directions[t]!.flat());
  s.contacts.set(o.contacts[t]!);
  return s;
}

function expectClose(a: ArrayLike<number>, b: ArrayLike<number>, tol: number, what: string): void {
  expect(a.length, what).toBe(b.length);
  for (let i = 0; i < a.length; i++) expect(Math.abs(a[i]! - b[i]!), `${what}[${i}]`).toBeLessThan(tol);
}

function sameStep(a: NetworkOutput, b: NetworkOutput, tol: number, what: string): void {
  expectClose(a.rootRotation, b.rootRotation, tol, `${what} root`);
  expectClose(a.torsoRotations, b.torsoRotations, tol, `${what} torso`);
  expectClose(a.wristRotations, b.wristRotations, tol, `${what} wrists`);
  expectClose(a.swivelCosSin, b.swivelCosSin, tol, `${what} swivel`);
  expectClose(a.ankleTargets, b.ankleTargets, tol, `${what} ankles`);
  expectClose(a.toeDirections, b.toeDirections, tol, `${what} toes`);
  expectClose(a.contacts, b.contacts, tol, `${what} contacts`);
}

describe('mirror ensemble', () => {
  it("reflects the trackers as the shared vectors' do", () => {
    const t = v.trackers;
    const frames = t.positions.length;
    const pos = new Float32Array(9 * frames);
    const rot = new Float32Array(12 * frames);
    for (let f = 0; f < frames; f++) mirrorTrackers(t.positions.flat(2), t.rotations.flat(2), f, pos, rot, f);
    expectClose(pos, t.mirrored_positions.flat(2), 1e-6, 'positions');
    expectClose(rot, t.mirrored_rotations.flat(2), 1e-6, 'rotations');
    const five = v.points;
    const points = new Float32Array(15 * frames);
    const untouched = new Float32Array(12);
    for (let f = 0; f < frames; f++) mirrorTrackers(five.positions.flat(2), [], f, points, untouched, f, 5);
    expectClose(points, five.mirrored_positions.flat(2), 1e-6, 'five points');
    expect(Array.from(untouched)).toEqual(new Array(12).fill(0));
  });

  it("averages a step and its mirrored track's step as the shared vectors' ensemble", () => {
    const o = v.outputs;
    for (let t = 0; t < o.plain.root_rotation.length; t++) {
      const mirrored = stepOf(o.mirrored, t);
      const before = Float32Array.from(mirrored.torsoRotations);
      const got = ensembleInto(stepOf(o.plain, t), mirrored);
      sameStep(got, stepOf(o.ensemble, t), 1e-6, `frame ${t}`);
      expect(Array.from(mirrored.torsoRotations)).toEqual(Array.from(before)); // the mirrored step is left as it was
    }
  });

  const MODEL = new URL('../public/models/manikin-s.onnx', import.meta.url);

  it('runs a manikin-s step as the ensemble of two single runs, the trackers and their mirror', async () => {
    const [on, off] = await Promise.all([NetworkModel.load(MODEL), NetworkModel.load(MODEL, { mirrorEnsemble: false })]);
    const offM = await NetworkModel.load(MODEL, { mirrorEnsemble: false });
    expect([on.mirrorEnsemble, off.mirrorEnsemble]).toEqual([true, false]);
    const pos = [0.1, 1.6, 0.2, 0.35, 1.1, 0.4, -0.3, 1.0, 0.35];
    const rot = [0, 0.2, 0, 0.98, 0.1, 0.1, 0.3, 0.94, -0.2, 0.1, 0, 0.97];
    const norm = (q: number[]) => q.map((x, i) => x / Math.hypot(...q.slice(4 * Math.floor(i / 4), 4 * Math.floor(i / 4) + 4)));
    const r = norm(rot);
    const mp = new Float32Array(9);
    const mr = new Float32Array(12);
    mirrorTrackers(pos, r, 0, mp, mr, 0);
    const got = new NetworkOutput();
    const a = new NetworkOutput();
    const b = new NetworkOutput();
    for (let k = 0; k < 3; k++) {
      // A few steps: the two streams' states are carried apart.
      const p = pos.map((x, i) => x + 0.02 * k * (i % 3 === 0 ? 1 : 0));
      const pm = new Float32Array(9);
      mirrorTrackers(p, r, 0, pm, mr, 0);
      await on.step(p, r, p, r, 1.05, got);
      await off.step(p, r, p, r, 1.05, a);
      await offM.step(pm, mr, pm, mr, 1.05, b);
      sameStep(got, ensembleInto(a, b), 2e-5, `step ${k}`);
    }
    // A whole sequence (runSequence, batch 2) agrees with its single runs too.
    on.reset();
    const seq = await on.runSequence(2, Float32Array.from([...pos, ...pos]), Float32Array.from([...r, ...r]), 1.0);
    const one = await off.runSequence(2, Float32Array.from([...pos, ...pos]), Float32Array.from([...r, ...r]), 1.0);
    const mirrored = await off.runSequence(2, Float32Array.from([...mp, ...mp]), Float32Array.from([...mr, ...mr]), 1.0);
    const s1 = sequenceStep(one, 1, 0, true);
    const s2 = sequenceStep(mirrored, 1, 0, true);
    ensembleInto(s1, s2);
    expectClose(seq.ankleTargets.subarray(6, 12), s1.ankleTargets, 2e-5, 'sequence ankles');
    expectClose(seq.torsoRotations.subarray(28, 56), s1.torsoRotations, 2e-5, 'sequence torso');
    await Promise.all([on.dispose(), off.dispose(), offM.dispose()]);
  });

  it('runs a manikin-5p step as the ensemble of its two single runs (the five points and their mirror)', async () => {
    const url = new URL('../public/models/manikin-5p.onnx', import.meta.url);
    const [on, off, offM] = await Promise.all([NetworkModel.load(url), NetworkModel.load(url, { mirrorEnsemble: false }), NetworkModel.load(url, { mirrorEnsemble: false })]);
    expect(on.mirrorEnsemble).toBe(true);
    const pos = [0.1, 1.6, 0.2, 0.35, 1.1, 0.4, -0.3, 1.0, 0.35, 0.15, 0.1, 0.05, -0.12, 0.1, 0.3];
    const rot = new Array(12).fill(0);
    const pm = new Float32Array(15);
    mirrorTrackers(pos, rot, 0, pm, new Float32Array(12), 0, 5);
    const [got, a, b] = [new NetworkOutput(), new NetworkOutput(), new NetworkOutput()];
    for (let k = 0; k < 2; k++) {
      await on.step(pos, rot, pos, rot, 1.0, got);
      await off.step(pos, rot, pos, rot, 1.0, a);
      await offM.step(pm, rot, pm, rot, 1.0, b);
      sameStep(got, ensembleInto(a, b), 2e-5, `step ${k}`);
    }
    await Promise.all([on.dispose(), off.dispose(), offM.dispose()]);
  });

  it('is off for the kinds it does not apply to (the direct baselines)', async () => {
    for (const name of ['direct', 'direct-5p']) {
      const m = await NetworkModel.load(new URL(`../public/models/${name}.onnx`, import.meta.url));
      expect(m.mirrorEnsemble, name).toBe(false);
      await m.dispose();
    }
  });
});
