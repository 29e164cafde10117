import type { Quaternion } from 'three';

/**
 * `out` = half the rotation `q` (slerp from the identity by 1/2), for the corrective helper bones
 * at elbows and knees: (1 + q) / |1 + q| with q taken on the identity's side (w >= 0).
 *
 * Written out rather than three's `slerpQuaternions`, which takes another branch (lerp, then
 * normalize) for turns under about 3.6 deg: a branch first met mid-stream, when an elbow or knee
 * straightens, runs unoptimised and boxes numbers (12-30 B a display frame, measured by
 * tests/display-allocations.test.ts). This has one path and allocates nothing. `out` may be `q`.
 */
export function setHalfTurn(out: Quaternion, q: Quaternion): Quaternion {
  const sign = q.w < 0 ? -1 : 1;
  const x = sign * q.x, y = sign * q.y, z = sign * q.z, w = sign * q.w + 1;
  const k = 1 / Math.sqrt(x * x + y * y + z * z + w * w);
  return out.set(x * k, y * k, z * k, w * k);
}
