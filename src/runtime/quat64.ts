/**
 * Small float64 quaternion helpers for the per-frame stages, written on array elements and
 * offsets: gl-matrix's shared functions, met there with both Float32 and Float64 arrays, boxed the
 * numbers they read (a heap allocation per call, seen by the pipeline bench), and subarray views
 * allocate. Everything else uses gl-matrix.
 */
import { quat } from 'gl-matrix';

/** Index of the weight in a `times` array that `slerp64` reads (see PointState.times). */
export const WEIGHT = 3;

/** dst[at..at+n) = src[0..n): an element loop (no view objects on the per-frame path). */
export function copy(dst: Float64Array | Float32Array, at: number, src: ArrayLike<number>, n: number): void {
  for (let i = 0; i < n; i++) dst[at + i] = src[i]!;
}

/** Heading (twist about +y) of a rotation, as a quaternion (identity for a rotation with none). */
export function headingOf(out: quat, q: ArrayLike<number>): quat {
  const y = q[1]!;
  const w = q[3]!;
  const n = Math.sqrt(y * y + w * w); // (Math.hypot allocates its arguments in V8)
  if (n < 1e-9) return quat.identity(out);
  // Element writes, not quat.set: deep in the inlined per-frame path V8 may not inline a call,
  // and then boxes each double argument.
  out[0] = 0;
  out[1] = y / n;
  out[2] = 0;
  out[3] = w / n;
  return out;
}

const slerpA = quat.create();
const slerpB = quat.create();
/** out[at..at+4] = slerp(a[ai..], b[bi..], w), through module scratch (no allocation). */
export function slerpInto(out: Float64Array, at: number, a: ArrayLike<number>, ai: number, b: ArrayLike<number>, bi: number, w: number, tmp: quat): void {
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
 * out = slerp(a[ai..ai+4], b[bi..bi+4], times[WEIGHT]), all Float64Arrays (out may be a or b):
 * gl-matrix's quat.slerp written out; the weight read from an array because a double argument is
 * boxed where the call is not inlined.
 */
export function slerp64(out: Float64Array, a: Float64Array, ai: number, b: Float64Array, bi: number, times: Float64Array): void {
  const w = times[WEIGHT]!;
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

/** out = normalize(a * b), all Float64Arrays (gl-matrix's scratch quaternions are float32). */
export function multiply64(out: Float64Array, a: Float64Array, b: Float64Array): void {
  const ax = a[0]!, ay = a[1]!, az = a[2]!, aw = a[3]!;
  const bx = b[0]!, by = b[1]!, bz = b[2]!, bw = b[3]!;
  const x = ax * bw + aw * bx + ay * bz - az * by;
  const y = ay * bw + aw * by + az * bx - ax * bz;
  const z = az * bw + aw * bz + ax * by - ay * bx;
  const w = aw * bw - ax * bx - ay * by - az * bz;
  const n = Math.sqrt(x * x + y * y + z * z + w * w);
  const k = n > 0 ? 1 / n : 1;
  out[0] = x * k;
  out[1] = y * k;
  out[2] = z * k;
  out[3] = w * k;
}
