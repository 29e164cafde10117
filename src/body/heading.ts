/**
 * The five-point rule for a body's left: the horizontal unit direction from the right wrist and
 * ankle to the left ones, summed (when walking the arms swing against the legs, so the sum turns
 * less than either). The one definition in TypeScript, used by the runtime's lost-point places
 * and the heuristic-5p baseline; Python's is `model.point_lateral` (baked into the five-point
 * networks' inputs), and tests/vectors/heading.json holds both to the same numbers.
 */

/** Left and right sums closer than this (m, seen from above) give no lateral direction. */
export const LATERAL_MIN = 1e-3;

/**
 * The lateral direction of five points (`points`: 15 numbers, head, left and right wrist, left
 * and right ankle) into `out` (x, z; unit); false, and `out` untouched, where it is undefined
 * (the caller keeps its last one).
 */
export function fivePointLateral(points: ArrayLike<number>, out: Float64Array): boolean {
  const lx = points[3]! + points[9]! - points[6]! - points[12]!;
  const lz = points[5]! + points[11]! - points[8]! - points[14]!;
  const n = Math.sqrt(lx * lx + lz * lz);
  if (!(n > LATERAL_MIN)) return false;
  out[0] = lx / n;
  out[1] = lz / n;
  return true;
}
