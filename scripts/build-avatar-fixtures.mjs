#!/usr/bin/env node
/**
 * Test avatars built from the CC0 avatar (public/avatar/manikin-avatar.glb) for the avatar
 * loader's tests, with no network: `node scripts/build-avatar-fixtures.mjs [outDir]` (default
 * tests/.generated/avatars/, git-ignored; the tests build them on first use).
 *
 * - manikin-vrm1.vrm: VRM 1.0 (`VRMC_vrm`), the bones renamed as VRoid names them
 *   (J_Bip_C_Hips, ...), so only the extension's humanoid map says which is which; faces +z.
 * - manikin-vrm0.vrm: VRM 0.x (`VRM`), the same turned half a turn to face -z, as VRM 0.x is.
 * - manikin-mixamo.glb: plain glTF, Mixamo names ("mixamorig:Hips", ...), in an A-pose (upper arms
 *   40 degrees down in the nodes' rest rotations; the skin's bind pose stays the T-pose, so the
 *   mesh shows the A-pose at rest) and in centimetres (an "Armature" node scaled 0.01), as Mixamo
 *   exports often are.
 *
 * Only the glTF JSON changes, and for the Mixamo file the inverse bind matrices (scaled for the
 * centimetre armature); mesh and weights are the CC0 avatar's. The outputs are CC0 1.0 as well.
 */
import { mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..');
const SOURCE = join(ROOT, 'public', 'avatar', 'manikin-avatar.glb');
export const AVATAR_FIXTURES = join(ROOT, 'tests', '.generated', 'avatars');

/** joint -> [VRM humanoid bone, VRoid node name, Mixamo name] */
export const BONES = {
  pelvis: ['hips', 'J_Bip_C_Hips', 'Hips'],
  left_hip: ['leftUpperLeg', 'J_Bip_L_UpperLeg', 'LeftUpLeg'],
  right_hip: ['rightUpperLeg', 'J_Bip_R_UpperLeg', 'RightUpLeg'],
  spine1: ['spine', 'J_Bip_C_Spine', 'Spine'],
  left_knee: ['leftLowerLeg', 'J_Bip_L_LowerLeg', 'LeftLeg'],
  right_knee: ['rightLowerLeg', 'J_Bip_R_LowerLeg', 'RightLeg'],
  spine2: ['chest', 'J_Bip_C_Chest', 'Spine1'],
  left_ankle: ['leftFoot', 'J_Bip_L_Foot', 'LeftFoot'],
  right_ankle: ['rightFoot', 'J_Bip_R_Foot', 'RightFoot'],
  spine3: ['upperChest', 'J_Bip_C_UpperChest', 'Spine2'],
  left_foot: ['leftToes', 'J_Bip_L_ToeBase', 'LeftToeBase'],
  right_foot: ['rightToes', 'J_Bip_R_ToeBase', 'RightToeBase'],
  neck: ['neck', 'J_Bip_C_Neck', 'Neck'],
  left_collar: ['leftShoulder', 'J_Bip_L_Shoulder', 'LeftShoulder'],
  right_collar: ['rightShoulder', 'J_Bip_R_Shoulder', 'RightShoulder'],
  head: ['head', 'J_Bip_C_Head', 'Head'],
  left_shoulder: ['leftUpperArm', 'J_Bip_L_UpperArm', 'LeftArm'],
  right_shoulder: ['rightUpperArm', 'J_Bip_R_UpperArm', 'RightArm'],
  left_elbow: ['leftLowerArm', 'J_Bip_L_LowerArm', 'LeftForeArm'],
  right_elbow: ['rightLowerArm', 'J_Bip_R_LowerArm', 'RightForeArm'],
  left_wrist: ['leftHand', 'J_Bip_L_Hand', 'LeftHand'],
  right_wrist: ['rightHand', 'J_Bip_R_Hand', 'RightHand'],
};
export const A_POSE_DEG = 40;
const GENERATOR = 'manikin-web scripts/build-avatar-fixtures.mjs';

function readGlb(path) {
  const b = readFileSync(path);
  if (b.toString('latin1', 0, 4) !== 'glTF' || b.readUInt32LE(4) !== 2) throw new Error(`${path}: not a glTF 2 binary`);
  const n = b.readUInt32LE(12);
  const doc = JSON.parse(b.toString('utf8', 20, 20 + n));
  const m = b.readUInt32LE(20 + n);
  return { doc, bin: Buffer.from(b.subarray(28 + n, 28 + n + m)) };
}

function writeGlb(path, doc, bin) {
  let js = Buffer.from(JSON.stringify(doc), 'utf8');
  js = Buffer.concat([js, Buffer.alloc((4 - (js.length % 4)) % 4, 0x20)]);
  const data = Buffer.concat([bin, Buffer.alloc((4 - (bin.length % 4)) % 4)]);
  const head = Buffer.alloc(12);
  head.write('glTF', 0, 'latin1');
  head.writeUInt32LE(2, 4);
  head.writeUInt32LE(12 + 8 + js.length + 8 + data.length, 8);
  const chunk = (len, kind) => {
    const c = Buffer.alloc(8);
    c.writeUInt32LE(len, 0);
    c.write(kind, 4, 'latin1');
    return c;
  };
  writeFileSync(path, Buffer.concat([head, chunk(js.length, 'JSON'), js, chunk(data.length, 'BIN\0'), data]));
}

const nodeIndex = (doc) => Object.fromEntries(doc.nodes.map((n, i) => [n.name, i]).filter(([name]) => name in BONES));
const clone = (x) => JSON.parse(JSON.stringify(x));
const sceneRoot = (doc) => doc.scenes[doc.scene ?? 0].nodes[0];

function rename(doc, column, prefix = '') {
  const idx = nodeIndex(doc);
  for (const [joint, names] of Object.entries(BONES)) doc.nodes[idx[joint]].name = prefix + names[column];
  return idx;
}

function vrm1(src) {
  const d = clone(src);
  const idx = rename(d, 1);
  d.extensionsUsed = [...(d.extensionsUsed ?? []), 'VRMC_vrm'];
  d.extensions = {
    VRMC_vrm: {
      specVersion: '1.0',
      meta: {
        name: 'manikin test avatar (VRM 1.0)', version: '1', authors: ['manikin-web'], licenseUrl: 'https://vrm.dev/licenses/1.0/', otherLicenseUrl: 'https://creativecommons.org/publicdomain/zero/1.0/',
        avatarPermission: 'everyone', commercialUsage: 'corporation', allowRedistribution: true, modification: 'allowModificationRedistribution',
      },
      humanoid: { humanBones: Object.fromEntries(Object.entries(BONES).map(([j, [vrm]]) => [vrm, { node: idx[j] }])) },
    },
  };
  d.asset.generator = GENERATOR;
  return d;
}

function vrm0(src) {
  const d = clone(src);
  const idx = rename(d, 1);
  d.nodes[sceneRoot(d)].rotation = [0, 1, 0, 0];
  d.extensionsUsed = [...(d.extensionsUsed ?? []), 'VRM'];
  d.extensions = {
    VRM: {
      exporterVersion: GENERATOR,
      specVersion: '0.0',
      meta: {
        title: 'manikin test avatar (VRM 0.x)', version: '1', author: 'manikin-web', allowedUserName: 'Everyone', violentUssageName: 'Allow',
        sexualUssageName: 'Allow', commercialUssageName: 'Allow', licenseName: 'CC0',
      },
      humanoid: { humanBones: Object.entries(BONES).map(([j, [vrm]]) => ({ bone: vrm, node: idx[j], useDefaultValues: true })) },
      firstPerson: { firstPersonBone: idx.head, firstPersonBoneOffset: { x: 0, y: 0.06, z: 0 }, meshAnnotations: [], lookAtTypeName: 'Bone' },
      blendShapeMaster: { blendShapeGroups: [] },
      secondaryAnimation: { boneGroups: [], colliderGroups: [] },
      materialProperties: [],
    },
  };
  d.asset.generator = GENERATOR;
  return d;
}

function mixamo(src, bin) {
  const d = clone(src);
  const idx = rename(d, 2, 'mixamorig:');
  // Upper arms down into an A-pose (the left arm lies along +x: a turn about -z; the right about +z).
  const h = (A_POSE_DEG * Math.PI) / 360;
  d.nodes[idx.left_shoulder].rotation = [0, 0, -Math.sin(h), Math.cos(h)];
  d.nodes[idx.right_shoulder].rotation = [0, 0, Math.sin(h), Math.cos(h)];
  // Centimetres: joint translations x 100 under an armature scaled 0.01.
  // (Every skin joint: the 22 and the corrective helpers at the elbows and knees.)
  for (const k of d.skins[0].joints) d.nodes[k].translation = (d.nodes[k].translation ?? [0, 0, 0]).map((v) => 100 * v);
  const root = sceneRoot(d);
  const armature = d.nodes.length;
  d.nodes.push({ name: 'Armature', scale: [0.01, 0.01, 0.01], children: [idx.pelvis] });
  d.nodes[root].children = [armature, ...d.nodes[root].children.filter((k) => k !== idx.pelvis)];
  // Each joint's bind world matrix gains the armature's scale (world = T(p) S(0.01)), so its
  // inverse is S(100) times the old one: rows 0-2 of every column (column-major float32) x 100.
  const acc = d.accessors[d.skins[0].inverseBindMatrices];
  const at = (d.bufferViews[acc.bufferView].byteOffset ?? 0) + (acc.byteOffset ?? 0);
  const out = Buffer.from(bin);
  for (let m = 0; m < acc.count; m++) {
    for (let col = 0; col < 4; col++) {
      for (let row = 0; row < 3; row++) {
        const k = at + 4 * (16 * m + 4 * col + row);
        out.writeFloatLE(100 * out.readFloatLE(k), k);
      }
    }
  }
  d.asset.generator = GENERATOR;
  return { doc: d, bin: out };
}

/** Write the three fixtures into `outDir`; returns their paths. */
export function buildAvatarFixtures(outDir = AVATAR_FIXTURES) {
  const { doc, bin } = readGlb(SOURCE);
  mkdirSync(outDir, { recursive: true });
  const m = mixamo(doc, bin);
  const files = { vrm1: join(outDir, 'manikin-vrm1.vrm'), vrm0: join(outDir, 'manikin-vrm0.vrm'), mixamo: join(outDir, 'manikin-mixamo.glb') };
  writeGlb(files.vrm1, vrm1(doc), bin);
  writeGlb(files.vrm0, vrm0(doc), bin);
  writeGlb(files.mixamo, m.doc, m.bin);
  return files;
}

if (process.argv[1] && resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const files = buildAvatarFixtures(process.argv[2] ? resolve(process.argv[2]) : AVATAR_FIXTURES);
  for (const f of Object.values(files)) process.stdout.write(`${f}\n`);
}
