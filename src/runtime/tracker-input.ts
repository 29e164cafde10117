/**
 * What the runtime takes in: the tracker frames of both modes (three-point device poses,
 * five-point joint positions) and the checks that reject a bad one with its reason. The checks
 * run on every frame and allocate nothing when the input is good.
 */
import { hasDeviceOffset, type HandDevice, type HeadDevice } from './devices.js';

/** One tracker's pose as a device reports it. Quaternions are (x, y, z, w). */
export interface TrackerPoseInput {
  position: ArrayLike<number>;
  orientation: ArrayLike<number>;
}
export interface HeadInput extends TrackerPoseInput {
  /** 'headset' (a WebXR viewer pose; default) or 'mocap-head' (the head joint itself). */
  device?: HeadDevice;
}
export interface HandInput extends TrackerPoseInput {
  /** 'controller' (grip pose; default), 'hand' (WebXR hand tracking's wrist joint) or 'mocap-wrist'. */
  device?: HandDevice;
  /** WebXR input profile ids of a controller (XRInputSource.profiles). */
  profile?: readonly string[] | string;
}
/**
 * A point followed by position only (five-point mode: the head, wrist and ankle joints
 * themselves). A head or hand point that names a device with an offset ('headset',
 * 'controller', 'hand') and gives its orientation is moved to the joint as in three-point mode.
 */
export interface PointInput {
  position: ArrayLike<number>;
  orientation?: ArrayLike<number>;
  device?: HeadDevice | HandDevice;
  profile?: readonly string[] | string;
}
/** The feet's ankle joints (five-point mode); a track's `feet` entries. */
export interface FeetInput {
  left: PointInput | null;
  right: PointInput | null;
}
/** One display frame: time in seconds and the three trackers; null (or a missing hand) = not tracked. */
export interface TrackerFrame {
  time: number;
  head: HeadInput | null;
  left: HandInput | null;
  right: HandInput | null;
  /** The ankles, where a recording has them (used in five-point mode). */
  feet?: FeetInput | null;
}
/** One frame of five-point mode: positions of the head joint, both wrists and both ankles. */
export interface FivePointFrame {
  time: number;
  head: PointInput | null;
  left: PointInput | null;
  right: PointInput | null;
  feet: FeetInput | null;
}
export type ManikinMode = 'three-point' | 'five-point';

/**
 * Largest accepted |frame time| (s): 31 years. Beyond it a clock is wrong, and the network's
 * 30 Hz ticks no longer advance (at 1e300 s adding a tick period leaves a double unchanged: an
 * endless loop). A track's times are held to the same bound (track-format.ts).
 */
export const MAX_TIME = 1e9;
/** Largest accepted position coordinate (m): beyond it a pose is absurd, not a room. */
export const MAX_POSITION = 1e4;

/**
 * Number.isFinite without the call: V8 boxes a double passed to the Number.isFinite/isNaN
 * builtins on the per-frame path (seen as allocation in the pipeline benchmark); the runtime's
 * `x !== x` NaN tests are written out for the same reason.
 */
export function isFiniteNumber(x: unknown): x is number {
  return typeof x === 'number' && x - x === 0;
}

export function positionProblem(name: string, pos: ArrayLike<number>): string | null {
  for (let k = 0; k < 3; k++) {
    const x = pos[k]!;
    if (!isFiniteNumber(x)) return `${name}: position[${k}] is ${x}`;
    if (Math.abs(x) > MAX_POSITION) return `${name}: position[${k}] = ${x} m is beyond ${MAX_POSITION} m`;
  }
  return null;
}

/** What is wrong with a five-point point, or null; a missing one is wrong only where it is `needed`. */
export function pointProblem(name: string, p: PointInput | null | undefined, needed: boolean): string | null {
  if (!p) return needed ? `five-point: the ${name} is not tracked (a stream starts with all five points): the pose is held` : null;
  if (!p.position || p.position.length < 3) return `${name}: needs a position (3 numbers)`;
  if (hasDeviceOffset(p)) return poseProblem(name, p as TrackerPoseInput);
  return positionProblem(name, p.position);
}

/**
 * What is wrong with a five-point frame's points, or null (no allocation when nothing is): the
 * head is always needed, a wrist or ankle until it has been tracked (`seen`: left and right
 * wrist, left and right ankle).
 */
export function pointsProblem(frame: FivePointFrame, seen: readonly { readonly everTracked: boolean }[]): string | null {
  const feet = frame.feet;
  return (
    pointProblem('head', frame.head, true) ??
    pointProblem('left wrist', frame.left, !seen[0]!.everTracked) ??
    pointProblem('right wrist', frame.right, !seen[1]!.everTracked) ??
    pointProblem('left foot', feet ? feet.left : null, !seen[2]!.everTracked) ??
    pointProblem('right foot', feet ? feet.right : null, !seen[3]!.everTracked)
  );
}

export function poseProblem(name: string, p: TrackerPoseInput): string | null {
  const pos = p.position;
  const q = p.orientation;
  if (!pos || !q || pos.length < 3 || q.length < 4) return `${name}: needs a position (3 numbers) and an orientation (4 numbers) (positions only are five-point mode's input)`;
  const badPosition = positionProblem(name, pos);
  if (badPosition) return badPosition;
  let n2 = 0;
  for (let k = 0; k < 4; k++) {
    const x = q[k]!;
    if (!isFiniteNumber(x)) return `${name}: orientation[${k}] is ${x}`;
    n2 += x * x;
  }
  if (Math.abs(Math.sqrt(n2) - 1) > 0.01) return `${name}: orientation is not a unit quaternion (length ${Math.sqrt(n2).toFixed(4)})`;
  return null;
}
