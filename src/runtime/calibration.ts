/** A body from a T-pose calibration sample: the height from the head, the arms from the wrists' span. */
import { createBody, defaultBody, standingHeight, type Body } from '../body/body-model.js';
import { Joint, PARENTS } from '../body/skeleton.js';
import { applyOffset, handOffset, headOffset } from './devices.js';
import type { HandInput, HeadInput } from './tracker-input.js';

/** The body of a T-pose calibration sample (see Manikin.calibrate). */
export function calibrateBody(sample: { head: HeadInput; left: HandInput; right: HandInput }, floorHeight = 0): Body {
  const head = new Float64Array(3);
  const headRot = new Float64Array(4);
  const l = new Float64Array(3);
  const r = new Float64Array(3);
  const rot = new Float64Array(4);
  applyOffset(sample.head.position, sample.head.orientation, headOffset(sample.head.device ?? 'headset'), head, headRot);
  applyOffset(sample.left.position, sample.left.orientation, handOffset(sample.left.device ?? 'controller', 'left', sample.left.profile), l, rot);
  applyOffset(sample.right.position, sample.right.orientation, handOffset(sample.right.device ?? 'controller', 'right', sample.right.profile), r, rot);
  const base = defaultBody();
  const measured = head[1]! - floorHeight;
  // The head joint over the sole is the standing height less the head's top.
  const height = (measured / (standingHeight(base) - base.headTop)) * standingHeight(base);
  if (!(height > 1.0 && height < 2.4)) throw new RangeError(`calibrate: the head joint is ${measured.toFixed(3)} m over the floor, a standing height of ${height.toFixed(2)} m: stand straight on the floor`);
  for (const [name, w] of [['left', l], ['right', r]] as const) {
    const dy = Math.abs(w[1]! - (head[1]! - 0.2));
    if (dy > 0.35) throw new RangeError(`calibrate: the ${name} wrist is ${(w[1]! - head[1]!).toFixed(2)} m from head height: hold the arms out to the sides`);
  }
  const scaled = createBody({ height });
  const span = Math.hypot(l[0]! - r[0]!, l[1]! - r[1]!, l[2]! - r[2]!);
  const shoulders = Math.abs(shoulderX(scaled, 0) - shoulderX(scaled, 1));
  const arm = (span - shoulders) / 2;
  const len = (j: number) => Math.hypot(scaled.offsets[3 * j]!, scaled.offsets[3 * j + 1]!, scaled.offsets[3 * j + 2]!);
  const upper = len(Joint.left_elbow);
  const fore = len(Joint.left_wrist);
  const k = arm / (upper + fore);
  if (!(k > 0.75 && k < 1.3)) throw new RangeError(`calibrate: a ${span.toFixed(2)} m wrist-to-wrist span gives arms ${(100 * (k - 1)).toFixed(0)}% off the proportions of a ${height.toFixed(2)} m body: hold the arms straight out`);
  return createBody({ height, upperArm: upper * k, forearm: fore * k });
}

function shoulderX(b: Body, side: number): number {
  let x = 0;
  for (let j = side === 0 ? Joint.left_shoulder : Joint.right_shoulder; j > 0; j = PARENTS[j]!) x += b.offsets[3 * j]!;
  return x;
}
