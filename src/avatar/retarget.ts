/**
 * Drive any humanoid three.js skeleton from the runtime's body pose through a bone-name map.
 *
 * The runtime's rotations are against a T-pose whose joints all have identity world rotation
 * (the body faces +z, its left on +x). A rig's bind pose may be anything (often an A-pose), its
 * bones' axes anything, its proportions and size its own. At construction the retargeter finds,
 * for each mapped bone, the rig's own T-pose: each limb segment of the bind pose turned onto the
 * runtime's T-pose direction (children inheriting the parent's turn; torso and head kept), which
 * gives the bone's world rotation T_j when the runtime's joint has identity. Each frame then
 * sets world(bone) = world(joint) * T_j, expressed in the bone's parent frame (unmapped bones in
 * between keep their bind rotation), and moves the hips to the pelvis, scaled by the rig's hip
 * height over the body's. Everything is preallocated: `apply` allocates nothing.
 */
import { Bone, Matrix4, Object3D, Quaternion, Vector3, type Skeleton } from 'three';
import { setHalfTurn } from './half-turn.js';
import { DEFAULT_OFFSETS } from '../body/body-model.js';
import { JOINT_COUNT, JOINT_NAMES, PARENTS, type JointName } from '../body/skeleton.js';

/** Name suffix of this project's corrective helper bones (`left_knee_half`: half the knee's turn; scripts/build_avatar.py). */
export const HELPER_SUFFIX = '_half';
/** The joints that have a corrective helper in this project's avatar. */
export const HINGE_JOINTS: readonly JointName[] = ['left_knee', 'right_knee', 'left_elbow', 'right_elbow'];

/** Bone per joint: a bone name (matched exactly, or after a "prefix:" or "prefix_"), or the bone itself. */
export type BoneMap = Partial<Record<JointName, string | Object3D>>;

/** Mixamo rigs ("mixamorig:" prefixes are matched too). */
export const MIXAMO_BONES: BoneMap = Object.freeze({
  pelvis: 'Hips', left_hip: 'LeftUpLeg', right_hip: 'RightUpLeg', spine1: 'Spine', left_knee: 'LeftLeg', right_knee: 'RightLeg',
  spine2: 'Spine1', left_ankle: 'LeftFoot', right_ankle: 'RightFoot', spine3: 'Spine2', left_foot: 'LeftToeBase', right_foot: 'RightToeBase',
  neck: 'Neck', left_collar: 'LeftShoulder', right_collar: 'RightShoulder', head: 'Head', left_shoulder: 'LeftArm', right_shoulder: 'RightArm',
  left_elbow: 'LeftForeArm', right_elbow: 'RightForeArm', left_wrist: 'LeftHand', right_wrist: 'RightHand',
});

/** VRM humanoid bone names (VRM 1.0 `humanoid.humanBones` keys; name the nodes after them or pass your own map). */
export const VRM_BONES: BoneMap = Object.freeze({
  pelvis: 'hips', left_hip: 'leftUpperLeg', right_hip: 'rightUpperLeg', spine1: 'spine', left_knee: 'leftLowerLeg', right_knee: 'rightLowerLeg',
  spine2: 'chest', left_ankle: 'leftFoot', right_ankle: 'rightFoot', spine3: 'upperChest', left_foot: 'leftToes', right_foot: 'rightToes',
  neck: 'neck', left_collar: 'leftShoulder', right_collar: 'rightShoulder', head: 'head', left_shoulder: 'leftUpperArm', right_shoulder: 'rightUpperArm',
  left_elbow: 'leftLowerArm', right_elbow: 'rightLowerArm', left_wrist: 'leftHand', right_wrist: 'rightHand',
});

/** This project's own avatar (public/avatar/manikin-avatar.glb): bones named as the joints. */
export const MANIKIN_BONES: BoneMap = Object.freeze(Object.fromEntries(JOINT_NAMES.map((n) => [n, n])) as BoneMap);

/** What `apply` needs of a pose: the runtime's ManikinPose has it. */
export interface PoseLike {
  rootPosition: ArrayLike<number>;
  localRotations: ArrayLike<number>;
}

export interface RetargetOptions {
  /** Bone names per joint; required: pelvis, hips, knees, ankles, shoulders, elbows, wrists. */
  map: BoneMap;
  /** Rest pelvis height of the runtime's body over the floor (m), for the root scale; default: the default body's. */
  bodyPelvisHeight?: number;
}

const REQUIRED: readonly JointName[] = ['pelvis', 'left_hip', 'right_hip', 'left_knee', 'right_knee', 'left_ankle', 'right_ankle',
  'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow', 'left_wrist', 'right_wrist'];

/** The child joint whose direction a joint's segment follows in the T-pose. */
const SEGMENT_CHILD: Partial<Record<JointName, JointName>> = {
  left_hip: 'left_knee', right_hip: 'right_knee', left_knee: 'left_ankle', right_knee: 'right_ankle', left_ankle: 'left_foot', right_ankle: 'right_foot',
  left_shoulder: 'left_elbow', right_shoulder: 'right_elbow', left_elbow: 'left_wrist', right_elbow: 'right_wrist',
};

/** The bone `name` names in `root` (exactly, else by `boneNameMatches`), or the bone given. */
export function findBone(root: Object3D | Skeleton, name: string | Object3D): Bone | null {
  if (typeof name !== 'string') return name as Bone;
  const bones: Bone[] = 'bones' in root ? root.bones : [];
  if (!('bones' in root)) root.traverse((o) => (o as Bone).isBone && bones.push(o as Bone));
  return bones.find((b) => b.name === name) ?? bones.find((b) => boneNameMatches(b.name, name)) ?? null;
}

/**
 * Whether a rig's bone name is `name` after a prefix: "prefix:" or "prefix_", or Mixamo's
 * "mixamorig" as three.js's glTF loader leaves it (it drops the ':' from node names).
 */
function boneNameMatches(boneName: string, name: string): boolean {
  return boneName === name || boneName.endsWith(`:${name}`) || boneName.endsWith(`_${name}`) || boneName.replace(/^mixamorig\d*/, '') === name;
}

/** The runtime body's rest (T-pose) joint positions relative to the pelvis. */
function restPositions(): Float64Array {
  const p = new Float64Array(3 * JOINT_COUNT);
  for (let j = 1; j < JOINT_COUNT; j++) for (let k = 0; k < 3; k++) p[3 * j + k] = p[3 * PARENTS[j]! + k]! + DEFAULT_OFFSETS[j]![k]!;
  return p;
}

export class Retargeter {
  private readonly _bones: (Bone | null)[] = [];
  /** World rotation of each mapped bone when its joint has identity (the rig's T-pose). */
  private readonly _tpose: Quaternion[] = [];
  /** Bones to update, parents first, with their joint (or -1: keep the bind rotation). */
  private readonly _order: { bone: Bone; joint: number; parent: number; bindLocal: Quaternion }[] = [];
  /** Corrective helpers (this project's avatar and rigs built from it: `<joint>_half`): half their joint's turn from its bind pose. */
  private readonly _helpers: { bone: Bone; of: Bone; ofBindInverse: Quaternion; bindLocal: Quaternion }[] = [];
  private readonly _q3 = new Quaternion();
  private readonly _world: Quaternion[] = [];
  private readonly _jointWorld: Quaternion[] = Array.from({ length: JOINT_COUNT }, () => new Quaternion());
  private readonly _hips: Bone;
  private readonly _hipsHeight: number;
  private _rootScale: number;
  /** The rig's T-pose joint offsets in the runtime's frame (its own units of `root`), 22 x 3. */
  private readonly _restOffsets = new Float64Array(3 * JOINT_COUNT);
  private readonly _parentInverse = new Matrix4();
  private readonly _q = new Quaternion();
  private readonly _q2 = new Quaternion();
  private readonly _v = new Vector3();
  /** Rotation from the runtime's frame into the rig's (a half turn when the rig faces -z). */
  private readonly _facing = new Quaternion();
  private readonly _facingInv = new Quaternion();

  constructor(readonly root: Object3D, options: RetargetOptions) {
    root.updateMatrixWorld(true);
    const missing: string[] = [];
    for (let j = 0; j < JOINT_COUNT; j++) {
      const name = JOINT_NAMES[j]!;
      const boneName = options.map[name];
      const bone = boneName ? findBone(root, boneName) : null;
      if (!bone && REQUIRED.includes(name)) missing.push(`${name} (${typeof boneName === 'string' ? boneName : 'not in the map'})`);
      this._bones.push(bone);
    }
    if (missing.length) throw new Error(`retarget: the rig has no bone for ${missing.join(', ')}`);
    this._hips = this._bones[0]!;
    // Everything is measured in the frame of `root`, so the app may move and turn the rig.
    const rootInv = root.getWorldQuaternion(new Quaternion()).invert();
    const wp = (j: number) => root.worldToLocal(this._bones[j]!.getWorldPosition(new Vector3()));
    // Facing: the rig's left hip should be on +x of its right one in the runtime's frame.
    const lr = wp(1).sub(wp(2));
    if (lr.x < 0) this._facing.set(0, 1, 0, 0);
    this._facingInv.copy(this._facing).invert();
    // T-pose world rotation of each mapped bone.
    const rest = restPositions();
    const turn: Quaternion[] = Array.from({ length: JOINT_COUNT }, () => new Quaternion());
    for (let j = 0; j < JOINT_COUNT; j++) {
      const parentTurn = j > 0 ? turn[PARENTS[j]!]! : new Quaternion();
      const name = JOINT_NAMES[j]!;
      const childName = SEGMENT_CHILD[name];
      turn[j]!.copy(parentTurn);
      const bone = this._bones[j];
      if (childName && bone) {
        const c = JOINT_NAMES.indexOf(childName);
        const childBone = this._bones[c];
        if (childBone) {
          // The rig's segment direction (in the runtime's frame) and the T-pose's.
          const a = wp(c).sub(wp(j)).applyQuaternion(this._facingInv).applyQuaternion(parentTurn).normalize();
          const b = new Vector3(rest[3 * c]! - rest[3 * j]!, rest[3 * c + 1]! - rest[3 * j + 1]!, rest[3 * c + 2]! - rest[3 * j + 2]!).normalize();
          turn[j]!.setFromUnitVectors(a, b).multiply(parentTurn);
        }
      }
      const t = new Quaternion();
      if (bone) {
        bone.getWorldQuaternion(t).premultiply(rootInv);
        // In the runtime's frame: facing^-1 * bind; turned; back: T = facing * turn * facing^-1 * bind.
        t.premultiply(this._facingInv).premultiply(turn[j]!).premultiply(this._facing);
      }
      this._tpose.push(t);
    }
    // The rig's own T-pose offsets: each joint's bind offset from its runtime parent turned as
    // its parent's segment is (what the runtime's forward kinematics must use to land the joints
    // where the rig's bones go); an unmapped joint gets the default body's offset scaled to the
    // rig (spine3 missing: zero, its parent's bone carries the upper chest).
    const size = wp(0).y - Math.min(wp(JOINT_NAMES.indexOf('left_ankle')).y, wp(JOINT_NAMES.indexOf('right_ankle')).y);
    const defaultSize = -rest[3 * JOINT_NAMES.indexOf('left_ankle') + 1]!;
    const spine2 = JOINT_NAMES.indexOf('spine2');
    const spine3 = JOINT_NAMES.indexOf('spine3');
    for (let j = 1; j < JOINT_COUNT; j++) {
      // Measured from the parent's bone; from the chest's where the rig has no upper chest.
      let p = PARENTS[j]!;
      if (p === spine3 && !this._bones[p]) p = PARENTS[p]!;
      let v: Vector3;
      if (this._bones[j] && this._bones[p]) v = wp(j).sub(wp(p)).applyQuaternion(this._facingInv).applyQuaternion(turn[p]!);
      else if (j === spine3 && !this._bones[j]) v = new Vector3();
      else v = new Vector3(DEFAULT_OFFSETS[j]![0], DEFAULT_OFFSETS[j]![1], DEFAULT_OFFSETS[j]![2]).multiplyScalar(size / defaultSize);
      this._restOffsets.set([v.x, v.y, v.z], 3 * j);
    }
    // Bones to visit, parents first: every bone under the hips' parent.
    const bones: Bone[] = [];
    this._hips.traverse((o) => (o as Bone).isBone && bones.push(o as Bone));
    const index = new Map<Bone, number>();
    // A rig without an upper chest: its chest bone turns with the runtime's spine3 (whose offset
    // is zero in restOffsets), so the neck and collars hang where the runtime puts them.
    const chestCarries = !this._bones[spine3] && this._bones[spine2];
    if (chestCarries) this._tpose[spine3]!.copy(this._tpose[spine2]!);
    bones.forEach((b, i) => {
      index.set(b, i);
      this._world.push(new Quaternion());
      const j = this._bones.indexOf(b);
      this._order.push({ bone: b, joint: chestCarries && j === spine2 ? spine3 : j, parent: b === this._hips ? -1 : index.get(b.parent as Bone) ?? -1, bindLocal: b.quaternion.clone() });
      const helped = j < 0 && b.name.endsWith(HELPER_SUFFIX) ? JOINT_NAMES.indexOf(b.name.slice(0, -HELPER_SUFFIX.length) as JointName) : -1;
      const of = helped >= 0 ? this._bones[helped] : null;
      if (of && of.parent === b.parent) this._helpers.push({ bone: b, of, ofBindInverse: of.quaternion.clone().invert(), bindLocal: b.quaternion.clone() });
    });
    // Root scale: the rig's hip height over the body's pelvis height.
    this._hipsHeight = size;
    this._rootScale = size / (options.bodyPelvisHeight ?? defaultSize);
  }

  /** The rig's T-pose offsets (22 x 3, runtime frame, the units of `root`): a body with its proportions. */
  get restOffsets(): Float64Array {
    return this._restOffsets;
  }

  /** The bone `joint` drives, or null where the rig has none. */
  boneOf(joint: JointName): Bone | null {
    return this._bones[JOINT_NAMES.indexOf(joint)] ?? null;
  }

  /** Hip height over the ankles of the rig at rest, in the units of `root`. */
  get hipsHeight(): number {
    return this._hipsHeight;
  }

  /** The body's pelvis height over its ankles (m), as `bodyPelvisHeight`: sets the root scale. */
  setBodyPelvisHeight(height: number): void {
    this._rootScale = this._hipsHeight / height;
  }

  /** Pose the rig: world rotation of every mapped bone from the pose, the hips at the pelvis. */
  apply(pose: PoseLike): void {
    const lr = pose.localRotations;
    // The runtime's world rotations (FK of the local rotations), in the rig's frame.
    for (let j = 0; j < JOINT_COUNT; j++) {
      const w = this._jointWorld[j]!;
      w.set(lr[4 * j]!, lr[4 * j + 1]!, lr[4 * j + 2]!, lr[4 * j + 3]!);
      if (j > 0) w.premultiply(this._jointWorld[PARENTS[j]!]!);
    }
    const hipsParent = this._hips.parent!;
    hipsParent.updateWorldMatrix(true, false);
    // The hips' parent's rotation in the root's frame.
    this.root.getWorldQuaternion(this._q).invert();
    hipsParent.getWorldQuaternion(this._q2).premultiply(this._q);
    for (let i = 0; i < this._order.length; i++) {
      const o = this._order[i]!;
      const parentWorld = o.parent < 0 ? this._q2 : this._world[o.parent]!;
      const world = this._world[i]!;
      if (o.joint >= 0) {
        // facing * joint world * facing^-1 * T
        world.copy(this._facing).multiply(this._jointWorld[o.joint]!).multiply(this._facingInv).multiply(this._tpose[o.joint]!);
        o.bone.quaternion.copy(this._q.copy(parentWorld).invert().multiply(world));
      } else {
        o.bone.quaternion.copy(o.bindLocal);
        world.copy(parentWorld).multiply(o.bindLocal);
      }
    }
    // Helpers: half their joint's turn from its bind pose (both are children of the same bone).
    for (let i = 0; i < this._helpers.length; i++) {
      const h = this._helpers[i]!;
      this._q3.copy(h.of.quaternion).multiply(h.ofBindInverse);
      setHalfTurn(h.bone.quaternion, this._q3).multiply(h.bindLocal);
    }
    // Hips: the pelvis position (in the root's frame), scaled to the rig, in the hips' parent frame.
    const rp = pose.rootPosition;
    this._v.set(rp[0]!, rp[1]!, rp[2]!).applyQuaternion(this._facing).multiplyScalar(this._rootScale).applyMatrix4(this.root.matrixWorld);
    this._parentInverse.copy(hipsParent.matrixWorld).invert();
    this._hips.position.copy(this._v.applyMatrix4(this._parentInverse));
  }
}

/** A retargeter for `root` (a rig's scene or any Object3D holding its bones) with `map`. */
export function retarget(root: Object3D, map: BoneMap, options: Omit<RetargetOptions, 'map'> = {}): Retargeter {
  return new Retargeter(root, { ...options, map });
}
