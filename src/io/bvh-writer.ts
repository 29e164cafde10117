/**
 * Solved motion as BVH (Biovision hierarchy), for Blender, MotionBuilder and game engines: the
 * 22 joints with the body's rest offsets (metres, y up, the body facing +z), the pelvis with
 * position and rotation channels, every other joint with rotations, Euler order ZXY (channels
 * "Zrotation Xrotation Yrotation": R = Rz Rx Ry, three.js's 'ZXY'). The rest pose is the T-pose,
 * so the local rotations go out as they are. Leaf joints get an End Site.
 */
import { JOINT_COUNT, JOINT_NAMES, PARENTS } from '../body/skeleton.js';
import type { Body } from '../body/body-model.js';

const fmt = (x: number) => (Math.abs(x) < 5e-7 ? '0' : x.toFixed(6).replace(/0+$/, '').replace(/\.$/, ''));

/** Euler angles (degrees) of a unit quaternion for R = Rz(z) Rx(x) Ry(y). */
export function quatToEulerZXY(q: ArrayLike<number>, at = 0): [number, number, number] {
  const x = q[at]!, y = q[at + 1]!, z = q[at + 2]!, w = q[at + 3]!;
  // Rotation matrix elements used by the ZXY decomposition (three.js Euler.setFromRotationMatrix).
  const m11 = 1 - 2 * (y * y + z * z), m12 = 2 * (x * y - z * w);
  const m21 = 2 * (x * y + z * w), m22 = 1 - 2 * (x * x + z * z);
  const m31 = 2 * (x * z - y * w), m32 = 2 * (y * z + x * w), m33 = 1 - 2 * (x * x + y * y);
  const d = 180 / Math.PI;
  const ex = Math.asin(Math.max(-1, Math.min(1, m32)));
  let ey: number, ez: number;
  if (Math.abs(m32) < 0.9999999) {
    ey = Math.atan2(-m31, m33);
    ez = Math.atan2(-m12, m22);
  } else {
    ey = 0;
    ez = Math.atan2(m21, m11);
  }
  return [ez * d, ex * d, ey * d];
}

export interface BvhMotion {
  frames: number;
  fps: number;
  /** T x 3 pelvis positions. */
  rootPositions: ArrayLike<number>;
  /** T x 22 x 4 local rotations (the root's is its world rotation). */
  localRotations: ArrayLike<number>;
}

/** Extra bone for the End Site of each leaf joint (metres, in the joint's rest frame). */
function endSite(name: string, body: Body): [number, number, number] {
  if (name === 'head') return [0, body.headTop, 0];
  if (name === 'left_wrist') return [0.08, 0, 0];
  if (name === 'right_wrist') return [-0.08, 0, 0];
  return [0, 0, 0.04]; // the toes
}

export function motionToBvh(body: Body, motion: BvhMotion): string {
  const children: number[][] = Array.from({ length: JOINT_COUNT }, () => []);
  for (let j = 1; j < JOINT_COUNT; j++) children[PARENTS[j]!]!.push(j);
  const order: number[] = [];
  const lines: string[] = ['HIERARCHY'];
  const emit = (j: number, depth: number) => {
    const pad = '  '.repeat(depth);
    const name = JOINT_NAMES[j]!;
    const o = j === 0 ? [0, 0, 0] : [body.offsets[3 * j]!, body.offsets[3 * j + 1]!, body.offsets[3 * j + 2]!];
    lines.push(`${pad}${j === 0 ? 'ROOT' : 'JOINT'} ${name}`, `${pad}{`, `${pad}  OFFSET ${o.map(fmt).join(' ')}`);
    lines.push(`${pad}  CHANNELS ${j === 0 ? '6 Xposition Yposition Zposition Zrotation Xrotation Yrotation' : '3 Zrotation Xrotation Yrotation'}`);
    order.push(j);
    if (children[j]!.length === 0) {
      lines.push(`${pad}  End Site`, `${pad}  {`, `${pad}    OFFSET ${endSite(name, body).map(fmt).join(' ')}`, `${pad}  }`);
    }
    for (const c of children[j]!) emit(c, depth + 1);
    lines.push(`${pad}}`);
  };
  emit(0, 0);
  lines.push('MOTION', `Frames: ${motion.frames}`, `Frame Time: ${fmt(1 / motion.fps)}`);
  for (let t = 0; t < motion.frames; t++) {
    const row: string[] = [];
    for (const j of order) {
      if (j === 0) for (let k = 0; k < 3; k++) row.push(fmt(motion.rootPositions[3 * t + k]!));
      const [z, x, y] = quatToEulerZXY(motion.localRotations, 4 * (JOINT_COUNT * t + j));
      row.push(fmt(z), fmt(x), fmt(y));
    }
    lines.push(row.join(' '));
  }
  return lines.join('\n') + '\n';
}
