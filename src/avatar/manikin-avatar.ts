/**
 * The avatar: an Object3D holding the CC0 MakeHuman skinned mesh (public/avatar/manikin-avatar.glb,
 * built by scripts/build_avatar.py) whose skeleton is exactly the runtime's 22 joints in the
 * T-pose with identity rotations. A pose therefore goes onto the bones as it is: each bone's local
 * rotation is the joint's, the pelvis bone sits at the root position, the other bones at the
 * body's rest offsets (`setBody` stretches the mesh to a calibrated body). No allocation per frame:
 * the bones' `rotation` (Euler angles) is not recomputed from each quaternion set (three.js does
 * that on every `quaternion.set` through the quaternion's change callback, and it allocates in
 * Chromium); read `bone.quaternion`. Setting `bone.rotation` still sets the quaternion.
 *
 * For other rigs (Mixamo, VRM, any A-pose humanoid) use `retarget` (./retarget.ts).
 */
import { Bone, Object3D, SkinnedMesh, type Material } from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import type { Body } from '../body/body-model.js';
import { JOINT_COUNT, JOINT_NAMES } from '../body/skeleton.js';
import type { PoseLike } from './retarget.js';
import { readUrl } from '../io/read-url.js';

export type AvatarSource = URL | string | ArrayBuffer;

export class AvatarLoadError extends Error {
  override readonly name = 'AvatarLoadError';
  constructor(readonly source: string, message: string) {
    super(`manikin avatar ${source}: ${message}`);
  }
}


/** An avatar file's bytes and what errors call it; AvatarLoadError where it cannot be read. */
export async function readAvatar(source: AvatarSource): Promise<{ what: string; bytes: ArrayBuffer }> {
  const what = source instanceof ArrayBuffer ? `<${source.byteLength} bytes>` : String(source);
  try {
    return { what, bytes: source instanceof ArrayBuffer ? source : await readUrl(source) };
  } catch (e) {
    throw new AvatarLoadError(what, `could not be read (${(e as Error).message})`);
  }
}

export class ManikinAvatar extends Object3D {
  /** The 22 bones in joint order. */
  readonly bones: readonly Bone[];
  readonly mesh: SkinnedMesh;

  private constructor(scene: Object3D) {
    super();
    this.name = 'ManikinAvatar';
    const bones: Bone[] = [];
    for (const name of JOINT_NAMES) {
      const b = scene.getObjectByName(name);
      if (!b || !(b as Bone).isBone) throw new Error(`no bone "${name}"`);
      bones.push(b as Bone);
    }
    let mesh: SkinnedMesh | null = null;
    scene.traverse((o) => {
      if ((o as SkinnedMesh).isSkinnedMesh && !mesh) mesh = o as SkinnedMesh;
    });
    if (!mesh) throw new Error('no skinned mesh');
    this.bones = bones;
    // The pose is set as quaternions every frame; the Euler copy three.js keeps is not wanted.
    const noEulerSync = () => undefined;
    for (const b of bones) b.quaternion._onChange(noEulerSync);
    this.mesh = mesh;
    // The bones move the mesh far from its bind-pose bounds: never cull it on stale bounds.
    (mesh as SkinnedMesh).frustumCulled = false;
    this.add(scene);
  }

  /** Load the avatar GLB (default: the one bundled with the library). */
  static async load(source: AvatarSource = new URL('./manikin-avatar.glb', import.meta.url)): Promise<ManikinAvatar> {
    const { what, bytes } = await readAvatar(source);
    let scene: Object3D;
    try {
      scene = (await new GLTFLoader().parseAsync(bytes, '')).scene;
    } catch (e) {
      throw new AvatarLoadError(what, `is not a loadable glTF (${(e as Error).message})`);
    }
    try {
      return new ManikinAvatar(scene);
    } catch (e) {
      throw new AvatarLoadError(what, `is not a manikin avatar (${(e as Error).message})`);
    }
  }

  /** The mesh's material(s), to restyle. */
  get materials(): Material[] {
    return Array.isArray(this.mesh.material) ? this.mesh.material : [this.mesh.material];
  }

  /** Bone offsets of `body` (a calibrated user): the mesh stretches segment by segment. */
  setBody(body: Body): void {
    for (let j = 1; j < JOINT_COUNT; j++) this.bones[j]!.position.set(body.offsets[3 * j]!, body.offsets[3 * j + 1]!, body.offsets[3 * j + 2]!);
  }

  /** Put a pose (ManikinPose or any { rootPosition, localRotations }) on the bones. */
  applyPose(pose: PoseLike): void {
    const q = pose.localRotations;
    for (let j = 0; j < JOINT_COUNT; j++) this.bones[j]!.quaternion.set(q[4 * j]!, q[4 * j + 1]!, q[4 * j + 2]!, q[4 * j + 3]!);
    const r = pose.rootPosition;
    this.bones[0]!.position.set(r[0]!, r[1]!, r[2]!);
  }
}
