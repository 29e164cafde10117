/**
 * Forward kinematics of the 22-joint body in plain typed arrays (float64), the same arithmetic
 * as the Python and Rust sides: world rotation = parent world rotation * local, world position =
 * parent position + parent world rotation * rest offset. Allocation-free: callers pass buffers.
 */
import { quat, vec3 } from 'gl-matrix';
import type { Body } from './body-model.js';
import { JOINT_COUNT, Joint, PARENTS } from './skeleton.js';

const v = vec3.create();
const q = quat.create();
const pr = quat.create();

/**
 * World positions (22 x 3) and rotations (22 x 4) of `offsets` (22 x 3) for a root position and
 * 22 local rotations (the root's is its world rotation). `upTo` stops after that joint index
 * (joints are ordered parents first), for the torso-only pass.
 */
export function forwardKinematics(
  offsets: ArrayLike<number>,
  rootPosition: ArrayLike<number>,
  localRotations: ArrayLike<number>,
  outPositions: Float64Array,
  outRotations: Float64Array,
  upTo = JOINT_COUNT - 1,
): void {
  for (let k = 0; k < 3; k++) outPositions[k] = rootPosition[k]!;
  for (let k = 0; k < 4; k++) outRotations[k] = localRotations[k]!;
  for (let j = 1; j <= upTo; j++) {
    const p = PARENTS[j]!;
    quat.set(pr, outRotations[4 * p]!, outRotations[4 * p + 1]!, outRotations[4 * p + 2]!, outRotations[4 * p + 3]!);
    vec3.set(v, offsets[3 * j]!, offsets[3 * j + 1]!, offsets[3 * j + 2]!);
    vec3.transformQuat(v, v, pr);
    for (let k = 0; k < 3; k++) outPositions[3 * j + k] = outPositions[3 * p + k]! + v[k]!;
    quat.set(q, localRotations[4 * j]!, localRotations[4 * j + 1]!, localRotations[4 * j + 2]!, localRotations[4 * j + 3]!);
    quat.multiply(q, pr, q);
    for (let k = 0; k < 4; k++) outRotations[4 * j + k] = q[k]!;
  }
}

/**
 * Height of the head joint over the lower toe joint in the rest pose: the body size the network's
 * inputs are scaled by (Python `training_data.rest_head_height`; scale = the model's
 * reference height / this).
 */
export function restHeadHeight(body: Body): number {
  const y = new Float64Array(JOINT_COUNT);
  for (let j = 1; j < JOINT_COUNT; j++) y[j] = y[PARENTS[j]!]! + body.offsets[3 * j + 1]!;
  return y[Joint.head]! - Math.min(y[Joint.left_foot]!, y[Joint.right_foot]!);
}
