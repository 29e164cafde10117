/**
 * Solved motion as a glTF 2.0 binary (GLB): the avatar (public/avatar/manikin-avatar.glb) with one
 * animation, a quaternion track per joint and the pelvis' translation, sampled at the motion's
 * frames (LINEAR interpolation). Written with three.js's GLTFExporter; in Node, where FileReader
 * does not exist, a minimal one over Blob.arrayBuffer() stands in for the exporter's use of it.
 */
import { AnimationClip, Quaternion, QuaternionKeyframeTrack, VectorKeyframeTrack } from 'three';
import { setHalfTurn } from '../avatar/half-turn.js';
import { GLTFExporter } from 'three/examples/jsm/exporters/GLTFExporter.js';
import { JOINT_COUNT, JOINT_NAMES } from '../body/skeleton.js';
import type { Body } from '../body/body-model.js';
import { ManikinAvatar, type AvatarSource } from '../avatar/manikin-avatar.js';
import { HELPER_SUFFIX, HINGE_JOINTS } from '../avatar/retarget.js';

export interface GltfMotion {
  frames: number;
  times: ArrayLike<number>;
  rootPositions: ArrayLike<number>;
  localRotations: ArrayLike<number>;
}

function ensureFileReader(): void {
  const g = globalThis as unknown as { FileReader?: unknown };
  if (g.FileReader) return;
  class BlobReader {
    result: ArrayBuffer | null = null;
    onloadend: (() => void) | null = null;
    readAsArrayBuffer(blob: Blob): void {
      void blob.arrayBuffer().then((b) => {
        this.result = b;
        this.onloadend?.();
      });
    }
  }
  g.FileReader = BlobReader;
}

/** The clip of a solved motion, for a skeleton whose bones are named as the joints. */
export function motionClip(motion: GltfMotion, name = 'manikin'): AnimationClip {
  const t0 = motion.times[0] ?? 0;
  const times = Float32Array.from({ length: motion.frames }, (_, i) => motion.times[i]! - t0);
  const tracks = [new VectorKeyframeTrack('pelvis.position', times, Float32Array.from({ length: 3 * motion.frames }, (_, i) => motion.rootPositions[i]!))];
  for (let j = 0; j < JOINT_COUNT; j++) {
    const values = new Float32Array(4 * motion.frames);
    for (let i = 0; i < motion.frames; i++) for (let k = 0; k < 4; k++) values[4 * i + k] = motion.localRotations[4 * (JOINT_COUNT * i + j) + k]!;
    tracks.push(new QuaternionKeyframeTrack(`${JOINT_NAMES[j]}.quaternion`, times, values));
  }
  // The avatar's corrective helpers (half of each elbow's and knee's rotation, as ManikinAvatar.applyPose turns them).
  const half = new Quaternion();
  const q = new Quaternion();
  for (const joint of HINGE_JOINTS) {
    const j = JOINT_NAMES.indexOf(joint);
    const values = new Float32Array(4 * motion.frames);
    for (let i = 0; i < motion.frames; i++) {
      q.fromArray(motion.localRotations, 4 * (JOINT_COUNT * i + j));
      setHalfTurn(half, q).toArray(values, 4 * i);
    }
    tracks.push(new QuaternionKeyframeTrack(`${joint}${HELPER_SUFFIX}.quaternion`, times, values));
  }
  return new AnimationClip(name, times[motion.frames - 1] ?? 0, tracks);
}

/** GLB bytes: the avatar on `body` with the motion as its animation. */
export async function motionToGlb(body: Body, motion: GltfMotion, avatar?: AvatarSource): Promise<ArrayBuffer> {
  ensureFileReader();
  const a = await ManikinAvatar.load(avatar);
  a.setBody(body);
  const clip = motionClip(motion);
  const out = await new GLTFExporter().parseAsync(a, { binary: true, animations: [clip] });
  if (!(out instanceof ArrayBuffer)) throw new Error('motionToGlb: the exporter did not produce a binary glTF');
  return out;
}
