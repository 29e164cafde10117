/**
 * The mirror ensemble: the solver models (`manikin`, `manikin-l`, `manikin-5p`, `manikin-l5p`)
 * run on the trackers (or five points) as they are and reflected left-right in one batch, the mirrored run's outputs
 * reflected back and the two averaged before the limb solver places the body. A mirrored person
 * is another valid person (training sees every clip mirrored), so this is a test-time ensemble of
 * two guesses; it lowers the error on every evaluation set at twice the network's arithmetic in
 * one onnxruntime call (docs/RESULTS.md, "The mirror ensemble"). The same rule as
 * training/manikin_train/mirror_ensemble.py, held to it by tests/vectors/mirror-ensemble.json.
 *
 * The reflection is across x = 0: positions x -> -x, rotations (x, y, z, w) -> (x, -y, -z, w)
 * (M R M, M = diag(-1, 1, 1)), left and right trading places (the wrists' trackers, the five
 * points' wrists and ankles, the collars, the limbs' swivels, which keep their (cos, sin), the
 * ankle targets, the five-point kinds' wrist rotations, toe directions and contacts). The mean: rotations by the normalised sum of the two quaternions on one
 * hemisphere (w >= 0 after); (cos, sin), ankle targets, toe directions and contacts by their mean.
 * Plain loops over the output's arrays: nothing is allocated per frame.
 */
import type { ModelKind, NetworkOutput } from './network-model.js';

/** The kinds the ensemble applies to: the limb solver's outputs (not the direct baselines). */
export const MIRROR_ENSEMBLE_KINDS: readonly ModelKind[] = ['manikin', 'manikin-l', 'manikin-5p', 'manikin-l5p'];

/** Head, left wrist, right wrist (then left and right ankle) -> their places in the mirror. */
const POINT_SWAP = [0, 2, 1, 4, 3] as const;
/** Torso joints (spine1-3, neck, head, left collar, right collar). */
const TORSO_SWAP = [0, 1, 2, 3, 4, 6, 5] as const;
/** Limbs (left arm, right arm, left leg, right leg). */
const LIMB_SWAP = [1, 0, 3, 2] as const;

/**
 * Frame `t`'s `points` (3: the trackers, 5: and the ankles) of `pos` (3 numbers a point) and,
 * for three points, `rot` (4 a tracker) reflected into frame `u` of `outPos` and `outRot`
 * (five-point models take no rotations: `rot` is left alone).
 */
export function mirrorTrackers(pos: ArrayLike<number>, rot: ArrayLike<number>, t: number, outPos: Float32Array, outRot: Float32Array, u: number, points = 3): void {
  for (let i = 0; i < points; i++) {
    const j = POINT_SWAP[i]!;
    const p = 3 * (points * t + j);
    const op = 3 * (points * u + i);
    outPos[op] = -pos[p]!;
    outPos[op + 1] = pos[p + 1]!;
    outPos[op + 2] = pos[p + 2]!;
    if (points !== 3) continue;
    const q = 12 * t + 4 * j;
    const oq = 12 * u + 4 * i;
    outRot[oq] = rot[q]!;
    outRot[oq + 1] = -rot[q + 1]!;
    outRot[oq + 2] = -rot[q + 2]!;
    outRot[oq + 3] = rot[q + 3]!;
  }
}

/** Quaternion k of `a` averaged in place with the reflection of quaternion j of `b`. */
function meanQuat(a: Float32Array, k: number, b: Float32Array, j: number): void {
  const ak = 4 * k;
  const bj = 4 * j;
  const bx = b[bj]!;
  const by = -b[bj + 1]!;
  const bz = -b[bj + 2]!;
  const bw = b[bj + 3]!;
  const s = a[ak]! * bx + a[ak + 1]! * by + a[ak + 2]! * bz + a[ak + 3]! * bw < 0 ? -1 : 1;
  const x = a[ak]! + s * bx;
  const y = a[ak + 1]! + s * by;
  const z = a[ak + 2]! + s * bz;
  const w = a[ak + 3]! + s * bw;
  const n = Math.hypot(x, y, z, w);
  const f = (w < 0 ? -1 : 1) / (n > 1e-12 ? n : 1e-12);
  a[ak] = x * f;
  a[ak + 1] = y * f;
  a[ak + 2] = z * f;
  a[ak + 3] = w * f;
}

/**
 * `out` (the plain run's step) becomes the ensemble of it and `mirrored` (the mirrored track's
 * step, as the network gave it; left unchanged).
 */
export function ensembleInto(out: NetworkOutput, mirrored: NetworkOutput): NetworkOutput {
  meanQuat(out.rootRotation, 0, mirrored.rootRotation, 0);
  for (let k = 0; k < TORSO_SWAP.length; k++) meanQuat(out.torsoRotations, k, mirrored.torsoRotations, TORSO_SWAP[k]!);
  // The five-point kinds' wrist rotations (identity, unused, for the others).
  meanQuat(out.wristRotations, 0, mirrored.wristRotations, 1);
  meanQuat(out.wristRotations, 1, mirrored.wristRotations, 0);
  for (let l = 0; l < 4; l++) {
    const m = LIMB_SWAP[l]!;
    out.swivelCosSin[2 * l] = 0.5 * (out.swivelCosSin[2 * l]! + mirrored.swivelCosSin[2 * m]!);
    out.swivelCosSin[2 * l + 1] = 0.5 * (out.swivelCosSin[2 * l + 1]! + mirrored.swivelCosSin[2 * m + 1]!);
  }
  for (let s = 0; s < 2; s++) {
    const m = 1 - s;
    for (let c = 0; c < 3; c++) {
      const sign = c === 0 ? -1 : 1;
      out.ankleTargets[3 * s + c] = 0.5 * (out.ankleTargets[3 * s + c]! + sign * mirrored.ankleTargets[3 * m + c]!);
      out.toeDirections[3 * s + c] = 0.5 * (out.toeDirections[3 * s + c]! + sign * mirrored.toeDirections[3 * m + c]!);
    }
    out.contacts[s] = 0.5 * (out.contacts[s]! + mirrored.contacts[m]!);
  }
  return out;
}
