/**
 * The avatar: an Object3D holding the CC0 MakeHuman skinned mesh (public/avatar/manikin-avatar.glb,
 * built by scripts/build_avatar.py) whose skeleton is the runtime's 22 joints in the T-pose with
 * identity rotations (plus a corrective helper at each elbow and knee, turned by half the
 * hinge's rotation), dressed as a mannequin or in its skin (`setLook`). A pose therefore goes onto the bones as it is: each bone's local
 * rotation is the joint's, the pelvis bone sits at the root position, the other bones at the
 * body's rest offsets (`setBody` stretches the mesh to a calibrated body). No allocation per frame:
 * the bones' `rotation` (Euler angles) is not recomputed from each quaternion set (three.js does
 * that on every `quaternion.set` through the quaternion's change callback, and it allocates in
 * Chromium); read `bone.quaternion`. Setting `bone.rotation` still sets the quaternion.
 *
 * For other rigs (Mixamo, VRM, any A-pose humanoid) use `retarget` (./retarget.ts).
 */
import { Bone, BufferAttribute, Color, MeshStandardMaterial, Object3D, SkinnedMesh, type ColorRepresentation, type Material } from 'three';
import { setHalfTurn } from './half-turn.js';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import type { Body } from '../body/body-model.js';
import { JOINT_COUNT, JOINT_NAMES } from '../body/skeleton.js';
import { HELPER_SUFFIX, type PoseLike } from './retarget.js';
import { readUrl } from '../io/read-url.js';

export type AvatarSource = URL | string | ArrayBuffer;

export class AvatarLoadError extends Error {
  override readonly name = 'AvatarLoadError';
  constructor(readonly source: string, message: string) {
    super(`manikin avatar ${source}: ${message}`);
  }
}


/**
 * How the avatar looks: 'mannequin' (the default) a clothed, stylised mannequin - shirt, trousers,
 * shoes, a plain matte head and hands - painted from the skin weights (each vertex takes its
 * bones' colours in their weights' proportions, so the edges follow the joints smoothly);
 * 'skin' the CC0 mesh's own skin material.
 */
export type AvatarLook = 'mannequin' | 'skin';

/** The mannequin's colours. */
export interface MannequinColours {
  shirt?: ColorRepresentation;
  trousers?: ColorRepresentation;
  shoes?: ColorRepresentation;
  /** Head, neck, forearms and hands. */
  bare?: ColorRepresentation;
}

const MANNEQUIN_DEFAULTS: Required<MannequinColours> = { shirt: 0x4f7cac, trousers: 0x3b4252, shoes: 0x24262b, bare: 0xd8cfc4 };

/** Which garment each bone of the avatar's skin wears (the corrective helpers as their hinge's parent side). */
const GARMENT: Readonly<Record<string, keyof MannequinColours>> = {
  pelvis: 'trousers', left_hip: 'trousers', right_hip: 'trousers', left_knee: 'trousers', right_knee: 'trousers', left_knee_half: 'trousers', right_knee_half: 'trousers',
  left_ankle: 'shoes', right_ankle: 'shoes', left_foot: 'shoes', right_foot: 'shoes',
  spine1: 'shirt', spine2: 'shirt', spine3: 'shirt', left_collar: 'shirt', right_collar: 'shirt', left_shoulder: 'shirt', right_shoulder: 'shirt', left_elbow_half: 'shirt', right_elbow_half: 'shirt',
  neck: 'bare', head: 'bare', left_elbow: 'bare', right_elbow: 'bare', left_wrist: 'bare', right_wrist: 'bare',
};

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
  /**
   * Corrective helpers: a bone at an elbow or knee, under its parent, turned by half the hinge's
   * local rotation, so the skin around a fully bent joint blends rotations at most half the
   * flexion apart and does not fold inside out (scripts/build_avatar.py).
   */
  private readonly _helpers: { bone: Bone; joint: number }[] = [];
  /** The mesh's own (skin) material, for the 'skin' look. */
  private readonly _skin: Material | Material[];
  /** The mannequin's material, made on the first `setLook('mannequin')` and kept for the next. */
  private _mannequin: MeshStandardMaterial | null = null;
  /** Its vertex colours (the geometry's 'color' attribute while dressed), repainted by each later call. */
  private _mannequinColours: BufferAttribute | null = null;
  private _look: AvatarLook = 'skin';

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
    JOINT_NAMES.forEach((name, joint) => {
      const h = scene.getObjectByName(name + HELPER_SUFFIX);
      if (h && (h as Bone).isBone) this._helpers.push({ bone: h as Bone, joint });
    });
    // The pose is set as quaternions every frame; the Euler copy three.js keeps is not wanted.
    const noEulerSync = () => undefined;
    for (const b of bones) b.quaternion._onChange(noEulerSync);
    for (const h of this._helpers) h.bone.quaternion._onChange(noEulerSync);
    this.mesh = mesh;
    // The bones move the mesh far from its bind-pose bounds: never cull it on stale bounds.
    (mesh as SkinnedMesh).frustumCulled = false;
    this._skin = (mesh as SkinnedMesh).material;
    this.add(scene);
  }

  /** The current look (`setLook`). */
  get look(): AvatarLook {
    return this._look;
  }

  /**
   * Dress the avatar: 'mannequin' (shirt, trousers, shoes; `colours` to choose them) or 'skin'
   * (the mesh's own material). `load` applies `options.look`, 'mannequin' unless asked. A later
   * call repaints the same material and colour buffer (nothing made anew, nothing to dispose).
   */
  setLook(look: AvatarLook, colours: MannequinColours = {}): void {
    this._look = look;
    if (look === 'skin') {
      this.mesh.material = this._skin;
      return;
    }
    const c = { ...MANNEQUIN_DEFAULTS, ...colours };
    const palette = { shirt: new Color(c.shirt), trousers: new Color(c.trousers), shoes: new Color(c.shoes), bare: new Color(c.bare) };
    const bones = this.mesh.skeleton.bones.map((b) => palette[GARMENT[b.name] ?? 'bare']);
    const g = this.mesh.geometry;
    const si = g.attributes.skinIndex!;
    const sw = g.attributes.skinWeight!;
    const n = g.attributes.position!.count;
    // Repainted in place on a later call (the same buffer, uploaded again), not a new one.
    this._mannequinColours ??= new BufferAttribute(new Float32Array(3 * n), 3);
    const colour = this._mannequinColours.array as Float32Array;
    for (let i = 0; i < n; i++) {
      let r = 0;
      let gr = 0;
      let bl = 0;
      for (let k = 0; k < 4; k++) {
        const w = sw.getComponent(i, k);
        if (!w) continue;
        const b = bones[si.getComponent(i, k)]!;
        r += w * b.r;
        gr += w * b.g;
        bl += w * b.b;
      }
      colour[3 * i] = r;
      colour[3 * i + 1] = gr;
      colour[3 * i + 2] = bl;
    }
    this._mannequinColours.needsUpdate = true;
    g.setAttribute('color', this._mannequinColours);
    this._mannequin ??= new MeshStandardMaterial({ vertexColors: true, roughness: 0.8, metalness: 0 });
    this.mesh.material = this._mannequin;
  }

  /** Load the avatar GLB (default: the one bundled with the library), dressed as `options.look` (default 'mannequin'). */
  static async load(source: AvatarSource = new URL('./manikin-avatar.glb', import.meta.url), options: { look?: AvatarLook; colours?: MannequinColours } = {}): Promise<ManikinAvatar> {
    const { what, bytes } = await readAvatar(source);
    let scene: Object3D;
    try {
      scene = (await new GLTFLoader().parseAsync(bytes, '')).scene;
    } catch (e) {
      throw new AvatarLoadError(what, `is not a loadable glTF (${(e as Error).message})`);
    }
    let avatar: ManikinAvatar;
    try {
      avatar = new ManikinAvatar(scene);
    } catch (e) {
      throw new AvatarLoadError(what, `is not a manikin avatar (${(e as Error).message})`);
    }
    avatar.setLook(options.look ?? 'mannequin', options.colours);
    return avatar;
  }

  /** The mesh's material(s), to restyle. */
  get materials(): Material[] {
    return Array.isArray(this.mesh.material) ? this.mesh.material : [this.mesh.material];
  }

  /** Bone offsets of `body` (a calibrated user): the mesh stretches segment by segment. */
  setBody(body: Body): void {
    for (let j = 1; j < JOINT_COUNT; j++) this.bones[j]!.position.set(body.offsets[3 * j]!, body.offsets[3 * j + 1]!, body.offsets[3 * j + 2]!);
    for (const h of this._helpers) h.bone.position.copy(this.bones[h.joint]!.position);
  }

  /** Put a pose (ManikinPose or any { rootPosition, localRotations }) on the bones. */
  applyPose(pose: PoseLike): void {
    const q = pose.localRotations;
    for (let j = 0; j < JOINT_COUNT; j++) this.bones[j]!.quaternion.set(q[4 * j]!, q[4 * j + 1]!, q[4 * j + 2]!, q[4 * j + 3]!);
    for (let i = 0; i < this._helpers.length; i++) {
      const h = this._helpers[i]!;
      setHalfTurn(h.bone.quaternion, this.bones[h.joint]!.quaternion);
    }
    const r = pose.rootPosition;
    this.bones[0]!.position.set(r[0]!, r[1]!, r[2]!);
  }
}
