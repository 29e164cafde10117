/** manikin-web/three: the three.js binding (the avatar and retargeting onto any humanoid rig). */
export { ManikinAvatar, AvatarLoadError } from './manikin-avatar.js';
export type { AvatarLook, AvatarSource, MannequinColours } from './manikin-avatar.js';
export { HumanoidAvatar, loadAvatar } from './humanoid-avatar.js';
export type { AvatarKind } from './humanoid-avatar.js';
export { MANIKIN_BONES, MIXAMO_BONES, VRM_BONES, Retargeter, retarget } from './retarget.js';
export type { BoneMap, PoseLike, RetargetOptions } from './retarget.js';
export { BVH_JOINT_MAPS, BvhTrackError, bvhToTrack } from './bvh-track.js';
export type { BvhJointMap, BvhJointMapName, BvhTrackOptions } from './bvh-track.js';
export { UnreadableSkeletonError, bvhJointMapFrom, inferJointMap } from './bvh-infer-map.js';
export type { InferredJointMap, MapSource, SkeletonJoints } from './bvh-infer-map.js';
