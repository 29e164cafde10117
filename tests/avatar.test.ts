import { readFileSync } from 'node:fs';
import { Bone, Group, Quaternion, Skeleton, Vector3 } from 'three';
import { beforeAll, describe, expect, it } from 'vitest';
import { Joint, JOINT_NAMES, PARENTS, createBody, parseTrack, type JointName } from '../src/index.js';
import { ManikinAvatar, AvatarLoadError } from '../src/avatar/manikin-avatar.js';
import { MIXAMO_BONES, VRM_BONES, retarget, type BoneMap } from '../src/avatar/retarget.js';
import { createManikin, type ManikinPose } from '../src/runtime/manikin.js';
import { trackBody, trackFrames } from '../src/tracks/track-frames.js';

const GLB = new URL('../public/avatar/manikin-avatar.glb', import.meta.url);
const walk = parseTrack(readFileSync(new URL('../public/tracks/dataset-1_walk_active_001.track.json', import.meta.url), 'utf8'));
const poses: { rootPosition: Float64Array; localRotations: Float64Array; worldPositions: Float64Array }[] = [];

beforeAll(async () => {
  const m = await createManikin({ model: new URL('../public/models/manikin-s.onnx', import.meta.url), solver: new URL('../src/ik/wasm-ik.wasm', import.meta.url), body: trackBody(walk) });
  const solved = await m.solveFrames(trackFrames(walk));
  for (const i of [0, 40, 90, 140]) {
    poses.push({
      rootPosition: solved.rootPositions.slice(3 * i, 3 * i + 3),
      localRotations: solved.localRotations.slice(88 * i, 88 * i + 88),
      worldPositions: solved.worldPositions.slice(66 * i, 66 * i + 66),
    });
  }
  await m.dispose();
});

const v = new Vector3();

describe('ManikinAvatar', () => {
  it('loads the CC0 mesh and puts every bone on its joint', async () => {
    const avatar = await ManikinAvatar.load(GLB);
    expect(avatar.bones.map((b) => b.name)).toEqual([...JOINT_NAMES]);
    expect(avatar.mesh.geometry.attributes.position!.count).toBeGreaterThan(10000);
    avatar.setBody(trackBody(walk));
    for (const pose of poses) {
      avatar.applyPose(pose);
      avatar.updateMatrixWorld(true);
      for (let j = 0; j < 22; j++) {
        avatar.bones[j]!.getWorldPosition(v);
        expect(v.distanceTo(new Vector3().fromArray(pose.worldPositions, 3 * j))).toBeLessThan(1e-6);
      }
      // The skinned surface follows: the vertex nearest the wrist in the bind pose stays near it.
      const pos = avatar.mesh.geometry.attributes.position!;
      let best = -1;
      let bestD = Infinity;
      const bindWrist = new Vector3(0.7, 1.4, 0); // rough: beside the right of the T-pose
      for (let i = 0; i < pos.count; i++) {
        const d = v.fromBufferAttribute(pos, i).distanceTo(bindWrist);
        if (d < bestD) [best, bestD] = [i, d];
      }
      // (SkinnedMesh.getVertexPosition applies the bone transforms.)
      const skinned = avatar.mesh.getVertexPosition(best, new Vector3()).applyMatrix4(avatar.mesh.matrixWorld);
      const wrist = new Vector3().fromArray(pose.worldPositions, 3 * Joint.left_wrist);
      expect(skinned.distanceTo(wrist)).toBeLessThan(0.2);
    }
  });

  it('is dressed as a mannequin by default (shirt, trousers, shoes from the skin weights) and can wear its skin', async () => {
    const avatar = await ManikinAvatar.load(GLB, { colours: { shirt: 0xff0000, trousers: 0x0000ff, shoes: 0x00ff00, bare: 0xffffff } });
    expect(avatar.look).toBe('mannequin');
    const mat = avatar.mesh.material as { vertexColors?: boolean };
    expect(mat.vertexColors).toBe(true);
    const colour = avatar.mesh.geometry.attributes.color!;
    const pos = avatar.mesh.geometry.attributes.position!;
    // The vertex nearest a point of the rest pose takes that garment's colour.
    const nearest = (x: number, y: number, z: number) => {
      let best = 0;
      let bd = Infinity;
      for (let i = 0; i < pos.count; i++) {
        const d = Math.hypot(pos.getX(i) - x, pos.getY(i) - y, pos.getZ(i) - z);
        if (d < bd) [best, bd] = [i, d];
      }
      return [colour.getX(best), colour.getY(best), colour.getZ(best)];
    };
    // (Near the garment's edge a vertex blends two colours: within 0.1 of the garment's.)
    const near = (got: number[], want: number[]) => got.forEach((c, k) => expect(Math.abs(c - want[k]!)).toBeLessThan(0.1));
    avatar.updateMatrixWorld(true);
    const at = (j: number) => avatar.bones[j]!.getWorldPosition(new Vector3());
    const chest = at(Joint.spine3);
    const shin = at(Joint.left_knee).lerp(at(Joint.left_ankle), 0.5);
    const toe = at(Joint.left_foot);
    const hand = at(Joint.left_wrist).add(new Vector3(0.06, 0, 0));
    near(nearest(chest.x, chest.y, chest.z + 0.15), [1, 0, 0]);
    near(nearest(shin.x, shin.y, shin.z + 0.05), [0, 0, 1]);
    near(nearest(toe.x, toe.y, toe.z), [0, 1, 0]);
    near(nearest(hand.x, hand.y, hand.z), [1, 1, 1]);
    avatar.setLook('skin');
    expect((avatar.mesh.material as { name: string }).name).toBe('skin');
    // Dressed again in other colours: the same material and colour buffer, repainted.
    avatar.setLook('mannequin', { shirt: 0x00ff00 });
    expect(avatar.mesh.material).toBe(mat);
    expect(avatar.mesh.geometry.attributes.color).toBe(colour);
    expect((colour as { version: number }).version).toBeGreaterThan(0);
    near(nearest(chest.x, chest.y, chest.z + 0.15), [0, 1, 0]);
    avatar.setLook('skin');
    // The corrective helpers turn by half their hinge's rotation.
    const pose = poses[1]!;
    avatar.applyPose(pose);
    const knee = new Quaternion().fromArray(pose.localRotations, 4 * Joint.left_knee);
    const helper = avatar.getObjectByName('left_knee_half')!.quaternion;
    expect(helper.angleTo(new Quaternion()) * 2).toBeCloseTo(knee.angleTo(new Quaternion()), 6);
  });

  it('says what is wrong with a bad file', async () => {
    await expect(ManikinAvatar.load(new URL('./nope.glb', import.meta.url))).rejects.toThrow(/could not be read/);
    await expect(ManikinAvatar.load(new TextEncoder().encode('glTF? no').buffer as ArrayBuffer)).rejects.toThrow(AvatarLoadError);
  });
});

/**
 * A humanoid rig unlike the runtime's body: another naming, an A-pose (arms 40 deg down, legs
 * apart), its own bone axes (every bone's local frame turned), longer arms and shorter legs.
 */
function aPoseRig(map: BoneMap, prefix: string, facingMinusZ = false): { root: Group; bones: Map<JointName, Bone> } {
  const body = createBody({ height: 1.8, upperArm: 0.36, forearm: 0.31, thigh: 0.4, shank: 0.38 });
  const root = new Group();
  const bones = new Map<JointName, Bone>();
  const world: Vector3[] = [];
  // A-pose: the runtime's T-pose with the arms turned 40 deg down about z and the legs 8 deg out.
  const down = (side: number) => new Quaternion().setFromAxisAngle(new Vector3(0, 0, 1), -side * (40 * Math.PI) / 180);
  const out = (side: number) => new Quaternion().setFromAxisAngle(new Vector3(0, 0, 1), side * (8 * Math.PI) / 180);
  const turn = new Quaternion().setFromAxisAngle(new Vector3(1, 1, 0).normalize(), 0.7); // arbitrary bone axes
  for (let j = 0; j < 22; j++) {
    const name = JOINT_NAMES[j]!;
    const bone = new Bone();
    bone.name = prefix + map[name]!;
    let o = new Vector3(body.offsets[3 * j], body.offsets[3 * j + 1], body.offsets[3 * j + 2]);
    if (j === 0) o = new Vector3(0, 0.92, 0);
    const side = name.startsWith('left') ? 1 : -1;
    if (/(elbow|wrist)$/.test(name)) o.applyQuaternion(down(side));
    if (/(knee|ankle)$/.test(name)) o.applyQuaternion(out(side));
    if (/_foot$/.test(name)) o.applyQuaternion(out(side));
    const p = j === 0 ? o.clone() : world[PARENTS[j]!]!.clone().add(o);
    world.push(p);
    bones.set(name, bone);
  }
  // Bones with turned local frames: world rotation `turn` for all, positions as above.
  for (let j = 0; j < 22; j++) {
    const bone = bones.get(JOINT_NAMES[j]!)!;
    bone.quaternion.copy(j === 0 ? turn : new Quaternion());
    if (j === 0) bone.position.copy(world[0]!);
    else {
      const parent = bones.get(JOINT_NAMES[PARENTS[j]!]!)!;
      parent.add(bone);
      bone.position.copy(world[j]!.clone().sub(world[PARENTS[j]!]!).applyQuaternion(turn.clone().invert()));
    }
  }
  const armature = new Group();
  armature.add(bones.get('pelvis')!);
  if (facingMinusZ) armature.quaternion.setFromAxisAngle(new Vector3(0, 1, 0), Math.PI);
  root.add(armature);
  new Skeleton([...bones.values()]);
  return { root, bones };
}

function direction(a: Vector3, b: Vector3): Vector3 {
  return b.clone().sub(a).normalize();
}

describe('retarget', () => {
  const segments: [JointName, JointName][] = [
    ['left_shoulder', 'left_elbow'], ['left_elbow', 'left_wrist'], ['right_shoulder', 'right_elbow'], ['right_elbow', 'right_wrist'],
    ['left_hip', 'left_knee'], ['left_knee', 'left_ankle'], ['right_hip', 'right_knee'], ['right_knee', 'right_ankle'],
  ];

  for (const [label, map, prefix, minusZ] of [['Mixamo', MIXAMO_BONES, 'mixamorig:', false], ['VRM (facing -z)', VRM_BONES, '', true]] as const) {
    it(`drives a differently proportioned A-pose ${label} rig: limbs point where the body's do`, () => {
      const { root, bones } = aPoseRig(map, prefix, minusZ);
      const r = retarget(root, map);
      for (const pose of poses as unknown as ManikinPose[]) {
        r.apply(pose);
        root.updateMatrixWorld(true);
        for (const [a, b] of segments) {
          const ja = JOINT_NAMES.indexOf(a);
          const jb = JOINT_NAMES.indexOf(b);
          const want = direction(new Vector3().fromArray(pose.worldPositions, 3 * ja), new Vector3().fromArray(pose.worldPositions, 3 * jb));
          if (minusZ) want.applyAxisAngle(new Vector3(0, 1, 0), Math.PI);
          const got = direction(root.worldToLocal(bones.get(a)!.getWorldPosition(new Vector3())), root.worldToLocal(bones.get(b)!.getWorldPosition(new Vector3())));
          expect((Math.acos(Math.min(1, got.dot(want))) * 180) / Math.PI, `${a}->${b}`).toBeLessThan(0.5);
        }
        // The hips follow the pelvis, scaled to the rig's leg length.
        const hips = root.worldToLocal(bones.get('pelvis')!.getWorldPosition(new Vector3()));
        expect(hips.y / pose.rootPosition[1]!).toBeGreaterThan(0.8);
        expect(hips.y / pose.rootPosition[1]!).toBeLessThan(1.25);
      }
    });
  }

  it('names the bones a rig lacks', () => {
    const { root } = aPoseRig(MIXAMO_BONES, 'mixamorig:');
    expect(() => retarget(root, { ...MIXAMO_BONES, left_elbow: 'NoSuchBone' })).toThrow(/left_elbow \(NoSuchBone\)/);
  });
});
