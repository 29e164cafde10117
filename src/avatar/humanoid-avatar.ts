/**
 * Bring your own avatar: any humanoid glTF or VRM driven by the runtime's pose.
 *
 * `loadAvatar(source)` reads a `.vrm` (VRM 1.0 or 0.x, through @pixiv/three-vrm, an optional peer
 * dependency loaded on first use) or a `.glb`/`.gltf`, and finds its bones: a VRM's humanoid map,
 * else the first bone-name map that fits (this project's own names, Mixamo's with or without
 * "mixamorig:", VRM's bone names). `HumanoidAvatar.fromVRM(vrm)` and
 * `HumanoidAvatar.fromScene(scene, map?)` do the same for a model the app loaded itself.
 *
 * The body: the avatar's own proportions (its bones' T-pose offsets, its mesh's floor and head
 * top), scaled uniformly to the user (`fitTo`). The solver then places the avatar's own joints,
 * so its hands are on the controllers and its head on the headset, and it keeps its looks (a
 * body with the user's proportions would put the trackers where a differently built avatar's
 * hands are not). `fitTo` returns that body for `Manikin.setBody` and scales the avatar to it.
 */
import { Box3, Object3D, Vector3, type Bone } from 'three';
import { GLTFLoader, type GLTF } from 'three/examples/jsm/loaders/GLTFLoader.js';
import type { VRM } from '@pixiv/three-vrm';
import { standingHeight, type Body } from '../body/body-model.js';
import { JOINT_COUNT, JOINT_NAMES, Joint, type JointName } from '../body/skeleton.js';
import { AvatarLoadError, readAvatar, type AvatarSource } from './manikin-avatar.js';
import { MANIKIN_BONES, MIXAMO_BONES, Retargeter, VRM_BONES, findBone, type BoneMap, type PoseLike } from './retarget.js';

export type AvatarKind = 'vrm-1' | 'vrm-0' | 'manikin' | 'mixamo' | 'vrm-names' | 'custom';

/** VRM humanoid bone of each joint (the same names as VRM_BONES). */
const VRM_HUMAN_BONES = VRM_BONES as Readonly<Record<JointName, string>>;

const NAME_MAPS: readonly [AvatarKind, BoneMap][] = [['manikin', MANIKIN_BONES], ['mixamo', MIXAMO_BONES], ['vrm-names', VRM_BONES]];

export class HumanoidAvatar extends Object3D {
  readonly retargeter: Retargeter;
  /** The avatar's own body at its own size (metres), before `fitTo`. */
  readonly ownBody: Body;
  private _body: Body;

  private constructor(
    readonly kind: AvatarKind,
    readonly model: Object3D,
    map: BoneMap,
    /** The VRM, for VRM avatars (springs and expressions: `update`). */
    readonly vrm: VRM | null = null,
  ) {
    super();
    this.name = `HumanoidAvatar(${kind})`;
    this.add(model);
    model.updateMatrixWorld(true);
    this.retargeter = new Retargeter(model, { map });
    // Skinned meshes move far from their bind-pose bounds: never cull them on stale bounds.
    model.traverse((o) => {
      if ((o as { isSkinnedMesh?: boolean }).isSkinnedMesh) o.frustumCulled = false;
    });
    this.ownBody = this._measureBody();
    this._body = this.ownBody;
  }

  /**
   * A VRM (1.0 or 0.x) loaded with three-vrm's VRMLoaderPlugin; its raw bones are driven
   * directly. A VRM 0.x model faces -z: turn its scene half a turn first (three-vrm's
   * `VRMUtils.rotateVRM0(vrm)`; `loadAvatar` does), so it faces the way the runtime's body does.
   */
  static fromVRM(vrm: VRM): HumanoidAvatar {
    const map: BoneMap = {};
    for (const j of JOINT_NAMES) {
      const node = vrm.humanoid.getRawBoneNode(VRM_HUMAN_BONES[j] as Parameters<VRM['humanoid']['getRawBoneNode']>[0]);
      if (node) map[j] = node;
    }
    // The pose goes onto the raw bones: three-vrm must not copy its normalized rig over them.
    vrm.humanoid.autoUpdateHumanBones = false;
    const kind: AvatarKind = vrm.meta?.metaVersion === '0' ? 'vrm-0' : 'vrm-1';
    return new HumanoidAvatar(kind, vrm.scene, map, vrm);
  }

  /** Any humanoid glTF scene: `map`, or the first of this project's, Mixamo's or VRM's bone names that fits. */
  static fromScene(scene: Object3D, map?: BoneMap): HumanoidAvatar {
    if (map) return new HumanoidAvatar('custom', scene, map);
    for (const [kind, m] of NAME_MAPS) {
      if (Object.values(m).every((name) => typeof name !== 'string' || findBone(scene, name) !== null || name.includes('Toe') || name.includes('oes'))) {
        return new HumanoidAvatar(kind, scene, m);
      }
    }
    const names: string[] = [];
    scene.traverse((o) => (o as Bone).isBone && names.length < 12 && names.push(o.name));
    throw new Error(`no known humanoid bone names (this project's, Mixamo's or VRM's); its first bones: ${names.join(', ') || 'none'}. Pass a bone map (HumanoidAvatar.fromScene(scene, map))`);
  }

  /** The body the avatar is fitted to (`fitTo`; at first its own). */
  get body(): Body {
    return this._body;
  }

  /**
   * Scale the avatar uniformly to a standing height (m; default: its own) and return the body
   * with its proportions at that height, for `Manikin.setBody`.
   */
  fitTo(height = standingHeight(this.ownBody)): Body {
    const k = height / standingHeight(this.ownBody);
    if (!(k > 0) || !Number.isFinite(k)) throw new RangeError(`HumanoidAvatar.fitTo: height ${height} m`);
    const offsets = Float64Array.from(this.ownBody.offsets, (v) => v * k);
    this._body = { offsets, ankleHeight: this.ownBody.ankleHeight * k, headTop: this.ownBody.headTop * k };
    this.scale.setScalar(k);
    this.retargeter.setBodyPelvisHeight(k * this.retargeter.hipsHeight);
    return this._body;
  }

  /** Put a pose (ManikinPose or any { rootPosition, localRotations }) on the bones. */
  applyPose(pose: PoseLike): void {
    this.retargeter.apply(pose);
  }

  /** Advance the VRM's springs, expressions and look-at by `dt` seconds (no-op for plain glTF). */
  update(dt: number): void {
    this.vrm?.update(dt);
  }

  /** The bone a joint drives (for example 'left_wrist'), or null where the rig has none. */
  bone(joint: JointName): Object3D | null {
    return this.retargeter.boneOf(joint);
  }

  /** The own body: the rig's T-pose offsets (in metres of the model), the mesh's floor and head top. */
  private _measureBody(): Body {
    const offsets = Float64Array.from(this.retargeter.restOffsets);
    const box = new Box3().setFromObject(this.model);
    const inv = this.model.matrixWorld.clone().invert();
    const y = (j: number) => {
      const b = this.retargeter.boneOf(JOINT_NAMES[j]!);
      return b ? b.getWorldPosition(new Vector3()).applyMatrix4(inv).y : Number.NaN;
    };
    // Positions in the model's frame (a scaled armature inside it is accounted for).
    const ankle = Math.min(y(Joint.left_ankle), y(Joint.right_ankle));
    const body: Body = { offsets, ankleHeight: Math.max(1e-3, ankle - box.min.y), headTop: Math.max(1e-3, box.max.y - y(Joint.head)) };
    for (let k = 0; k < 3 * JOINT_COUNT; k++) if (!Number.isFinite(offsets[k]!)) throw new Error('the rig gives a non-finite bone offset');
    return body;
  }
}

/** Whether bytes are a VRM: a glTF binary whose JSON declares VRMC_vrm or VRM. */
function declaresVrm(bytes: ArrayBuffer): boolean {
  const b = new Uint8Array(bytes);
  if (b.length < 20 || String.fromCharCode(b[0]!, b[1]!, b[2]!, b[3]!) !== 'glTF') return false;
  const n = new DataView(bytes).getUint32(12, true);
  const json = new TextDecoder().decode(b.subarray(20, 20 + Math.min(n, b.length - 20)));
  return /"extensionsUsed"\s*:\s*\[[^\]]*"(VRMC_vrm|VRM)"/.test(json);
}

/**
 * Load an avatar (URL, path or bytes): VRM 1.0 / 0.x through @pixiv/three-vrm, any other glTF by
 * its bone names (or `options.map`). Errors name the source and what is wrong.
 */
export async function loadAvatar(source: AvatarSource, options: { map?: BoneMap } = {}): Promise<HumanoidAvatar> {
  const { what, bytes } = await readAvatar(source);
  const loader = new GLTFLoader();
  const vrm = declaresVrm(bytes);
  let rotateVrm0: ((v: VRM) => void) | null = null;
  if (vrm) {
    let plugin: typeof import('@pixiv/three-vrm');
    try {
      plugin = await import('@pixiv/three-vrm');
    } catch {
      throw new AvatarLoadError(what, 'is a VRM: install @pixiv/three-vrm (npm install @pixiv/three-vrm) to load it');
    }
    loader.register((parser) => new plugin.VRMLoaderPlugin(parser));
    rotateVrm0 = plugin.VRMUtils.rotateVRM0;
  }
  let gltf: GLTF;
  try {
    gltf = await loader.parseAsync(bytes, '');
  } catch (e) {
    throw new AvatarLoadError(what, `is not a loadable glTF (${(e as Error).message})`);
  }
  try {
    const v = gltf.userData.vrm as VRM | undefined;
    if (vrm && !v) throw new Error('declares VRM but three-vrm found no VRM in it');
    if (v && rotateVrm0) rotateVrm0(v);
    return v && !options.map ? HumanoidAvatar.fromVRM(v) : HumanoidAvatar.fromScene(gltf.scene, options.map);
  } catch (e) {
    throw new AvatarLoadError(what, `is not a humanoid avatar this can drive (${(e as Error).message})`);
  }
}
