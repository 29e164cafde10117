/**
 * From what a device reports to the joint the network and the solver use.
 *
 * Frames (WebXR, right-handed, y up, metres). The body's rest pose faces +z with its left on +x;
 * every joint's rest rotation is the identity. So at rest:
 * - the head joint (SMPL's, at the base of the skull) looks along +z, while a WebXR viewer pose
 *   looks along -z: the head joint is the viewer pose turned half a turn about its y axis and
 *   moved back and down from between the eyes;
 * - a controller's grip space (WebXR: origin at the centre of the fist, -Z toward the thumb along
 *   the held rod, +X out of the back of the right hand and out of the palm of the left) is not the
 *   wrist: the wrist sits behind the fist toward the forearm (+Y of the grip space);
 * - a tracked hand's `wrist` joint (WebXR Hand Input: -Z toward the fingers, +Y out of the back of
 *   the hand) is at the wrist: only its axes differ;
 * - motion-capture devices ('mocap-head', 'mocap-wrist') are the joints themselves.
 *
 * The offsets are estimates from hand proportions (a fist's centre about 7.5 cm from the wrist
 * joint), not measurements of a particular user; `ControllerProfile` lets an app supply its own.
 */

export type HeadDevice = 'headset' | 'mocap-head';
export type HandDevice = 'controller' | 'hand' | 'mocap-wrist';
export type Side = 'left' | 'right';

/** A rigid offset: the joint's pose in the device's frame. */
export interface DeviceOffset {
  /** Joint position in the device frame (m). */
  readonly position: readonly [number, number, number];
  /** Joint rotation in the device frame (x, y, z, w). */
  readonly rotation: readonly [number, number, number, number];
}

/** A controller profile: the wrist's pose in the grip space of each hand. */
export interface ControllerProfile {
  /** WebXR input profile ids it applies to (XRInputSource.profiles, most specific first). */
  readonly ids: readonly string[];
  readonly left: DeviceOffset;
  readonly right: DeviceOffset;
}

const S = Math.SQRT1_2;

/**
 * Wrist frame from grip axes. Right hand, rest pose (arm along -x, palm down): grip +X (back of
 * the hand) = +y, grip -Z (thumb) = +z, grip +Y = +x (toward the elbow). The rotation taking
 * the wrist frame to the grip frame has columns (grip axes in wrist coordinates)
 * [[0,1,0],[1,0,0],[0,0,-1]]; the wrist in grip coordinates is its inverse (the same matrix).
 * Left hand (arm along +x, palm down): grip +X (out of the palm) = -y, -Z = +z, +Y = -x.
 */
const GRIP_TO_WRIST_RIGHT: DeviceOffset['rotation'] = [S, S, 0, 0]; // matrix [[0,1,0],[1,0,0],[0,0,-1]]
const GRIP_TO_WRIST_LEFT: DeviceOffset['rotation'] = [S, -S, 0, 0]; // matrix [[0,-1,0],[-1,0,0],[0,0,-1]]

function gripOffset(back: number, toElbow: number): { left: DeviceOffset; right: DeviceOffset } {
  return {
    // Right: +Y of the grip is toward the elbow, +X out of the back of the hand.
    right: { position: [back, toElbow, 0], rotation: GRIP_TO_WRIST_RIGHT },
    // Left: +Y is toward the elbow too (grip +Y = -x world at rest), the back of the hand is -X.
    left: { position: [-back, toElbow, 0], rotation: GRIP_TO_WRIST_LEFT },
  };
}

/** Meta Quest Touch controllers (Quest 2, 3, Pro): the grip origin sits slightly forward in the fist. */
export const META_QUEST_TOUCH: ControllerProfile = Object.freeze({
  ids: ['meta-quest-touch-plus', 'meta-quest-touch-pro', 'oculus-touch-v3', 'oculus-touch-v2', 'oculus-touch'],
  ...gripOffset(0.01, 0.085),
});

/** Any other controller: the WebXR grip space's definition only. */
export const GENERIC_CONTROLLER: ControllerProfile = Object.freeze({ ids: ['generic-trigger', 'generic'], ...gripOffset(0.01, 0.075) });

export const CONTROLLER_PROFILES: readonly ControllerProfile[] = Object.freeze([META_QUEST_TOUCH, GENERIC_CONTROLLER]);

/**
 * WebXR hand tracking's wrist joint to the body's wrist. Right, rest: -Z (fingers) = -x, +Y (back)
 * = +y, so +X = -z: columns [[0,0,1],[0,1,0],[-1,0,0]] (a quarter turn about y); left: -Z = +x,
 * +X = +z: a quarter turn the other way.
 */
export const HAND_WRIST: { readonly left: DeviceOffset; readonly right: DeviceOffset } = Object.freeze({
  right: { position: [0, 0, 0], rotation: [0, -S, 0, S] },
  left: { position: [0, 0, 0], rotation: [0, S, 0, S] },
});

/**
 * Headset viewer pose to the head joint: half a turn about y (the viewer looks along -z), and
 * the joint 9 cm behind and 7 cm below the point between the eyes (viewer frame: +z is back).
 */
export const HEADSET_TO_HEAD: DeviceOffset = Object.freeze({ position: [0, -0.07, 0.09] as const, rotation: [0, 1, 0, 0] as const });

/** The profile for an input source's profile ids (the first that matches), else the generic one. */
function profileOf(id: string): ControllerProfile | null {
  for (let k = 0; k < CONTROLLER_PROFILES.length; k++) if (CONTROLLER_PROFILES[k]!.ids.includes(id)) return CONTROLLER_PROFILES[k]!;
  return null;
}

export function controllerProfile(ids: readonly string[] | string | undefined): ControllerProfile {
  // (No array made for a single id, nor an iterator: this runs every frame for each controller.)
  if (typeof ids === 'string') return profileOf(ids) ?? GENERIC_CONTROLLER;
  if (ids) for (let i = 0; i < ids.length; i++) {
    const p = profileOf(ids[i]!);
    if (p) return p;
  }
  return GENERIC_CONTROLLER;
}

/**
 * Joint pose from a device pose: position' = p + q * offset.position, rotation' = q *
 * offset.rotation. Writes (outPosition, outRotation) (any array types; float64 recommended).
 */
export function applyOffset(
  position: ArrayLike<number>,
  rotation: ArrayLike<number>,
  offset: DeviceOffset,
  outPosition: Float64Array,
  outRotation: Float64Array,
): void {
  // Written out on locals rather than through gl-matrix: its functions are shared by every
  // caller with every kind of array, so inlined here their element loads can be generic, and
  // V8 boxes each number such a load reads (this runs for every tracker every frame).
  // (The same operations, in the same order, as quat.normalize, vec3.transformQuat, quat.multiply.)
  let len = rotation[0]! * rotation[0]! + rotation[1]! * rotation[1]! + rotation[2]! * rotation[2]! + rotation[3]! * rotation[3]!;
  if (len > 0) len = 1 / Math.sqrt(len);
  const x = rotation[0]! * len, y = rotation[1]! * len, z = rotation[2]! * len, w = rotation[3]! * len;
  // position' = p + q * offset.position
  const o = offset.position;
  const vx = o[0]!, vy = o[1]!, vz = o[2]!;
  let tx = y * vz - z * vy, ty = z * vx - x * vz, tz = x * vy - y * vx;
  tx = tx + tx;
  ty = ty + ty;
  tz = tz + tz;
  outPosition[0] = position[0]! + (vx + w * tx + y * tz - z * ty);
  outPosition[1] = position[1]! + (vy + w * ty + z * tx - x * tz);
  outPosition[2] = position[2]! + (vz + w * tz + x * ty - y * tx);
  // rotation' = q * offset.rotation, normalized
  const r = offset.rotation;
  const bx = r[0]!, by = r[1]!, bz = r[2]!, bw = r[3]!;
  const qx = x * bw + w * bx + y * bz - z * by;
  const qy = y * bw + w * by + z * bx - x * bz;
  const qz = z * bw + w * bz + x * by - y * bx;
  const qw = w * bw - x * bx - y * by - z * bz;
  let n = qx * qx + qy * qy + qz * qz + qw * qw;
  if (n > 0) n = 1 / Math.sqrt(n);
  outRotation[0] = qx * n;
  outRotation[1] = qy * n;
  outRotation[2] = qz * n;
  outRotation[3] = qw * n;
}

const IDENTITY: DeviceOffset = Object.freeze({ position: [0, 0, 0] as const, rotation: [0, 0, 0, 1] as const });

/** The offset for a hand device of a side (controller profile ids only matter for controllers). */
export function handOffset(device: HandDevice, side: Side, profile?: readonly string[] | string): DeviceOffset {
  if (device === 'mocap-wrist') return IDENTITY;
  if (device === 'hand') return HAND_WRIST[side];
  return controllerProfile(profile)[side];
}

/**
 * Whether a five-point head or hand input is a device pose (with an offset to its joint: it names
 * a device other than a mocap joint and gives its orientation), not the joint itself.
 */
export function hasDeviceOffset(p: { readonly device?: string; readonly orientation?: ArrayLike<number> }): boolean {
  const d = p.device;
  return d !== undefined && d !== 'mocap-head' && d !== 'mocap-wrist' && p.orientation !== undefined;
}

/**
 * A five-point head (`side` null) or wrist point's joint position into `outPosition`: a device pose
 * with its orientation moved by the device's offset (`outRotation` takes the joint's rotation), or
 * the point itself.
 */
export function pointJoint(
  p: { readonly position: ArrayLike<number>; readonly device?: string; readonly orientation?: ArrayLike<number>; readonly profile?: readonly string[] | string },
  side: Side | null,
  outPosition: Float64Array,
  outRotation: Float64Array,
): void {
  if (!hasDeviceOffset(p)) {
    for (let c = 0; c < 3; c++) outPosition[c] = p.position[c]!;
    return;
  }
  const offset = side === null ? headOffset(p.device as HeadDevice) : handOffset(p.device as HandDevice, side, p.profile);
  applyOffset(p.position, p.orientation!, offset, outPosition, outRotation);
}

export function headOffset(device: HeadDevice): DeviceOffset {
  return device === 'headset' ? HEADSET_TO_HEAD : IDENTITY;
}
