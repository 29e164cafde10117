/**
 * The flat layouts of the wasm-ik boundary (mirrors `wasm-ik/src/limb.rs`, `skeleton.rs` and
 * `ffi.rs`; the loader checks the lengths against the module). Every buffer is a run of f64;
 * quaternions are (x, y, z, w). Documented in docs/solver-abi.md.
 */

export const SPEC = {
  MID_OFFSET: 0,
  END_OFFSET: 3,
  HINGE_AXIS: 6,
  HINGE_RANGE: 9,
  BASE_TWIST: 11,
  END_TWIST: 13,
  SWING_AXIS: 15,
  SWING1: 18,
  SWING2: 20,
  SWIVEL_AXIS: 22,
  SWIVEL_ZERO: 25,
  SWIVEL_SIGN: 28,
  TWIST_AT_MID: 29,
  AIM_OFFSET: 30,
  LEN: 33,
} as const;

export const INPUT = {
  PARENT_ROTATION: 0,
  BASE_POSITION: 4,
  TARGET_POSITION: 7,
  TARGET_ROTATION: 10,
  SWIVEL: 14,
  AIM: 15,
  LEN: 18,
} as const;

export const OUTPUT = {
  BASE_ROTATION: 0,
  MID_ROTATION: 4,
  END_ROTATION: 8,
  MID_POSITION: 12,
  END_POSITION: 15,
  SWIVEL: 18,
  FLAGS: 19,
  LEN: 20,
} as const;

export const STATE = { SIDE: 0, VALID: 3, LEN: 4 } as const;

export const BODY_INPUT = {
  ROOT_POSITION: 0,
  LOCAL_ROTATIONS: 3,
  LIMBS: 91,
  LIMB_TARGET_POSITION: 0,
  LIMB_TARGET_ROTATION: 3,
  LIMB_SWIVEL: 7,
  LIMB_AIM: 8,
  LIMB_LEN: 11,
  /** 1: ROOT_POSITION is the head joint's target (the root is placed under it); 0: the root's. */
  ROOT_FROM_HEAD: 135,
  /** 1: the collars' reach assist; 0: none. */
  REACH_ASSIST: 136,
  /** Soft knees: distance (m) from full reach where leg targets start being drawn in; 0: off. */
  KNEE_SOFTNESS: 137,
  LEN: 138,
} as const;

export const BODY_OUTPUT = {
  LOCAL_ROTATIONS: 0,
  WORLD_POSITIONS: 88,
  SWIVELS: 154,
  FLAGS: 158,
  /** The root used (placed under the head target when ROOT_FROM_HEAD). */
  ROOT_POSITION: 162,
  LEN: 165,
} as const;

/**
 * Body assembly constants of the crate (wasm-ik/src/skeleton.rs), for documentation and checks:
 * the reach assist turns a collar at most REACH_MAX_TURN (rad), aiming REACH_MARGIN inside full
 * reach; soft knees stop KNEE_LEAST_GAP (m) short of full reach; KNEE_SOFTNESS at most
 * MAX_KNEE_SOFTNESS (m).
 */
export const REACH_MAX_TURN = (35 * Math.PI) / 180;
export const MAX_KNEE_SOFTNESS = 0.2;

/** Input of swivelFromPose: parent rotation 4, base 3, mid 3, end 3, base rotation 4, has base rotation 1. */
export const SWIVEL_INPUT_LEN = 18;
export const SLOTS = 8;

/** Flag bits a solve returns. */
export const SolveFlags = Object.freeze({
  /** Target beyond reach: the limb points at it, fully extended. */
  TARGET_FAR: 1,
  /** Target closer than full flexion allows: the limb points at it, fully flexed. */
  TARGET_NEAR: 2,
  /** Base twist hit its range; the limb was rotated about its axis (end effector unmoved). */
  BASE_TWIST_LIMIT: 4,
  /** Forearm pronation/supination or ankle twist hit its range. */
  END_TWIST_LIMIT: 8,
  /** Wrist or ankle swing hit its range. */
  END_SWING_LIMIT: 16,
  /** Target on the base joint: the limb axis fell back to the swivel reference axis. */
  AXIS_FALLBACK: 32,
  /** swivelFromPose only: no usable elbow/knee direction; swivel reported as 0. */
  SWIVEL_UNDEFINED: 64,
  /** Stateful solve kept a near-straight limb's twist continuous with the previous frame. */
  CONTINUITY_BLEND: 128,
});

/** `ik_layout(i)` must return LAYOUT_CHECK[i]. */
export const LAYOUT_CHECK = [SPEC.LEN, INPUT.LEN, OUTPUT.LEN, STATE.LEN, BODY_INPUT.LEN, BODY_OUTPUT.LEN, 22, SLOTS, SWIVEL_INPUT_LEN] as const;

/** What each negative return code means, naming the input it refers to. */
export const ERROR_MESSAGES: Readonly<Record<number, string>> = Object.freeze({
  [-1]: 'spec has a number that is not finite or beyond 1e6',
  [-2]: 'spec.midOffset has zero length',
  [-3]: 'spec.endOffset has zero length',
  [-4]: 'spec.hingeAxis has zero length',
  [-5]: 'spec.hingeAxis is parallel to the end segment, so the hinge cannot bend the limb',
  [-6]: 'spec has a range with min > max, a range outside [-pi, pi], or a hinge range that misses the flexion side',
  [-7]: 'spec swivel reference is invalid (zero n0, t0 parallel to n0, or sign not +1/-1)',
  [-8]: 'spec.swingAxis is zero or parallel to the end segment',
  [-10]: 'input.parentRotation is not a finite unit quaternion',
  [-11]: 'input.basePosition is not finite or beyond 1e6 m',
  [-12]: 'input.targetPosition is not finite or beyond 1e6 m',
  [-13]: 'input.targetRotation is not a finite unit quaternion',
  [-14]: 'input.swivel is not finite or beyond 1e6 rad',
  [-15]: 'input.aim is not finite or beyond 1e6',
  [-16]: 'input.midPosition is not finite or beyond 1e6 m',
  [-17]: 'input.baseRotation is not a finite unit quaternion',
  [-18]: 'input.rootPosition is not finite or beyond 1e6 m',
  [-19]: 'a local rotation is not a finite unit quaternion',
  [-20]: 'body offsets are not finite or give a degenerate limb',
  [-21]: 'body input: rootFromHead or reachAssist is not 0 or 1, or kneeSoftness is outside [0, 0.2] m',
  [-30]: 'bad arguments (unknown slot, no body set, a buffer outside the module memory, or output overlapping input)',
});
