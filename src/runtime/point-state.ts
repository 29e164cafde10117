/**
 * The lost-tracking state of one wrist or ankle (a hand in three-point mode), kept by the
 * TrackerConditioner (runtime/tracker-conditioning.ts), which says how a point is held, eased,
 * relaxed and blended back.
 */
import type { HandDevice } from './devices.js';

export type HandTracking = 'tracked' | 'held' | 'easing' | 'relaxed' | 'recovering';

export const IDENTITY_Q64 = new Float64Array([0, 0, 0, 1]);
/** Indices into a state's `times`. */
export const LOST_AT = 0;
export const RECOVER_AT = 1;
export const RECOVER_FOR = 2;
/** `times` before anything is lost or found. */
const FRESH_TIMES: readonly number[] = [-Infinity, -Infinity, 0.25, 0];

/**
 * Lost-tracking state of a wrist or an ankle. `times` is [lost at (s), recovering from (s),
 * recovering for (s), this frame's weight (0..1): how far a lost point has eased from its held
 * place to its relaxed one, or a found one blended back], in a typed array: doubles in object
 * fields and doubles passed to calls are boxed on the per-frame path.
 */
export class PointState {
  status: HandTracking = 'relaxed';
  everTracked = false;
  readonly times = Float64Array.from(FRESH_TIMES);
  /** Held: a wrist's offset from the head (five-point) or the hand's in the heading frame; an ankle's world position. */
  readonly held = new Float64Array(3);
  /** Held hand: heading^-1 * wrist rotation. */
  readonly heldRot = new Float64Array(4);
  /** Recovering: the substitute's offset from the found pose, decaying to zero (and its rotation). */
  readonly from = new Float64Array(3);
  readonly fromRot = new Float64Array([0, 0, 0, 1]);
  /** The effective pose this frame. */
  readonly pos = new Float64Array(3);
  readonly rot = new Float64Array([0, 0, 0, 1]);
  /** Three-point hands: the device last seen (a switch blends as a recovery). */
  device: HandDevice | null = null;

  forget(): void {
    this.status = 'relaxed';
    this.device = null;
    this.times.set(FRESH_TIMES);
    this.from.fill(0);
    this.fromRot.set(IDENTITY_Q64);
    this.everTracked = false;
  }
}

