/**
 * The joint layout: the 22 SMPL body joints in SMPL order, their parents and the four limbs.
 * TypeScript copy of the one table kept in each language (Rust `wasm-ik/src/body.rs`, Python
 * `training/manikin_train/body.py`); `tests/vectors/body.json` keeps them identical.
 */

export const JOINT_NAMES = [
  'pelvis',
  'left_hip',
  'right_hip',
  'spine1',
  'left_knee',
  'right_knee',
  'spine2',
  'left_ankle',
  'right_ankle',
  'spine3',
  'left_foot',
  'right_foot',
  'neck',
  'left_collar',
  'right_collar',
  'head',
  'left_shoulder',
  'right_shoulder',
  'left_elbow',
  'right_elbow',
  'left_wrist',
  'right_wrist',
] as const;

export type JointName = (typeof JOINT_NAMES)[number];
export const JOINT_COUNT = JOINT_NAMES.length;

/** Joint index by name, so no code spells a bare joint number. */
export const Joint = Object.freeze(
  Object.fromEntries(JOINT_NAMES.map((name, i) => [name, i])) as { readonly [K in JointName]: number },
);

/** Parent of every joint (null for the root); the type forces it to cover every joint. */
const PARENT_OF: { readonly [K in JointName]: JointName | null } = {
  pelvis: null,
  left_hip: 'pelvis',
  right_hip: 'pelvis',
  spine1: 'pelvis',
  left_knee: 'left_hip',
  right_knee: 'right_hip',
  spine2: 'spine1',
  left_ankle: 'left_knee',
  right_ankle: 'right_knee',
  spine3: 'spine2',
  left_foot: 'left_ankle',
  right_foot: 'right_ankle',
  neck: 'spine3',
  left_collar: 'spine3',
  right_collar: 'spine3',
  head: 'neck',
  left_shoulder: 'left_collar',
  right_shoulder: 'right_collar',
  left_elbow: 'left_shoulder',
  right_elbow: 'right_shoulder',
  left_wrist: 'left_elbow',
  right_wrist: 'right_elbow',
};

/** Parent index of each joint, -1 for the root. */
export const PARENTS: readonly number[] = Object.freeze(
  JOINT_NAMES.map((name) => {
    const p = PARENT_OF[name];
    return p === null ? -1 : Joint[p];
  }),
);

export const LIMB_NAMES = ['left_arm', 'right_arm', 'left_leg', 'right_leg'] as const;
export type LimbName = (typeof LIMB_NAMES)[number];

/** (base, mid, end) joints of each limb, in solver order. */
export const LIMB_JOINTS: readonly (readonly [number, number, number])[] = Object.freeze([
  [Joint.left_shoulder, Joint.left_elbow, Joint.left_wrist],
  [Joint.right_shoulder, Joint.right_elbow, Joint.right_wrist],
  [Joint.left_hip, Joint.left_knee, Joint.left_ankle],
  [Joint.right_hip, Joint.right_knee, Joint.right_ankle],
] as const);
