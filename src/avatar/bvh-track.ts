/**
 * A BVH motion as a track (tracks/track-format.ts): the head and wrist joints become mocap
 * trackers, so the runtime solves the body from them like any recorded session. three.js's
 * BVHLoader parses the file; a joint map names the source joints.
 *
 * The conversion is the Python importer's (`training/manikin_train/mocap/bvh.py`, `retarget.py`)
 * for the parts a track needs: position channels replace the offset (as the Python reader; three's
 * BVHLoader adds them, which is undone here), positions scaled to metres (the unit guess of the
 * Python reader: the candidate unit that stands the hips nearest 0.95 m high), y up, a leading
 * reference pose (a T-pose frame) dropped, the floor under
 * the toes (5th percentile less the foot clearance); each tracker's rotation is the source joint's
 * world rotation times a constant correction that turns the canonical T-pose bone direction into
 * the source's (the elbow->wrist bone for a wrist, neck->head for the head, averaged over the clip
 * in the parent's frame, shortest arc), with the right side rolled half a turn about the bone where
 * the rig mirrors its left side's frames (Bandai), and the head's times the rig's neutral torso
 * posture. The trackers are the source joints themselves; the Python importer rebuilds them by
 * forward kinematics of its canonical body (median bone lengths) after clamping the torso to its
 * range of motion, so the two agree to about a centimetre (tests/bvh-track.test.ts). No ground truth.
 */
import { mat3, quat, vec3 } from 'gl-matrix';
import * as THREE from 'three';
import { BVHLoader } from 'three/addons/loaders/BVHLoader.js';
import { BodyError, createBody, defaultBody, standingHeight, type Body } from '../body/body-model.js';
import { Joint } from '../body/skeleton.js';
import { checkBvhStructure } from './bvh-structure.js';
import { INFERRED, UnreadableSkeletonError, bvhJointMapFrom, inferJointMap, type SkeletonJoints } from './bvh-infer-map.js';
import { TRACK_FORMAT, TRACK_VERSION, TrackFormatError, validateTrack, type Track } from '../tracks/track-format.js';

/**
 * A leading reference pose: many BVH conversions (CMU's MotionBuilder- and Daz-friendly ones among
 * them) start with a T-pose frame, some held or blending out over a few frames, and the body then
 * jumps into the motion. A jump is a step on which a joint moves faster than
 * LEADING_REFERENCE_SPEED (m/s): the first step, or one over LEADING_REFERENCE_JUMP times faster
 * than the step before. Within the first LEADING_REFERENCE_SECONDS, the frames up to the last jump
 * and the fast steps straight after it go: the Python importer's
 * `retarget.leading_reference_frames`, the same rule and constants.
 */
const LEADING_REFERENCE_SPEED = 15;
const LEADING_REFERENCE_JUMP = 3;
const LEADING_REFERENCE_SECONDS = 0.5;

/** How many leading frames of `positions` (per joint, 3 per frame, in the file's units) are a reference pose. */
export function leadingReferenceFrames(positions: readonly Float64Array[], frames: number, fps: number, unitToMetres: number): number {
  if (frames < 3) return 0;
  const n = Math.min(frames - 1, Math.max(1, Math.floor(LEADING_REFERENCE_SECONDS * fps)));
  const steps = new Float64Array(Math.min(n + 1, frames - 1));
  for (let i = 0; i < steps.length; i++) {
    let step = 0;
    for (const p of positions) step = Math.max(step, Math.hypot(p[3 * i + 3]! - p[3 * i]!, p[3 * i + 4]! - p[3 * i + 1]!, p[3 * i + 5]! - p[3 * i + 2]!));
    steps[i] = step * unitToMetres * fps;
  }
  let k = 0;
  for (let t = 0; t < n; t++) {
    if (steps[t]! > LEADING_REFERENCE_SPEED && (t === 0 || steps[t]! > LEADING_REFERENCE_JUMP * steps[t - 1]!)) k = t + 1;
  }
  while (k > 0 && k < Math.min(n, steps.length) && steps[k]! > LEADING_REFERENCE_SPEED) k++;
  return frames - k >= 2 ? k : 0;
}

/** Upright frames (hips-to-neck within this many degrees of vertical) for levelling the head, widest last. */
const UPRIGHT_DEG = [25, 45, 60] as const;
const MIN_UPRIGHT_FRAMES = 10;

/**
 * Turns the head's correction `c` (in place) so that over the clip's upright frames the head
 * faces the way the shoulders face with its up vertical, as a headset's frame does when its
 * wearer looks ahead: the Python importer's `calibration.level_head` (there the mean is the
 * quaternions' principal eigenvector, here their sign-aligned normalized sum; for rotations as
 * close together as a clip's they agree to a fraction of a degree). Leaves `c` when fewer than
 * MIN_UPRIGHT_FRAMES frames are upright.
 */
function levelHead(c: quat, headWorld: Float64Array, at: (n: string, i: number) => Float64Array, map: BvhJointMap, frames: number): void {
  const spine = vec3.create();
  const left = vec3.create();
  const fwd = vec3.create();
  const l2 = vec3.create();
  const up = vec3.fromValues(0, 1, 0);
  const h = quat.create();
  const t = quat.create();
  const rel = quat.create();
  const m = mat3.create();
  for (const angle of UPRIGHT_DEG) {
    const sum = [0, 0, 0, 0];
    let n = 0;
    const cos = Math.cos((angle * Math.PI) / 180);
    for (let i = 0; i < frames; i++) {
      const a = at(map.hips, i);
      const b = at(map.neck, i);
      vec3.set(spine, b[0]! - a[0]!, b[1]! - a[1]!, b[2]! - a[2]!);
      if (!(spine[1] > cos * vec3.length(spine))) continue;
      const ls = at(map.left.shoulder, i);
      const rs = at(map.right.shoulder, i);
      vec3.set(left, ls[0]! - rs[0]!, ls[1]! - rs[1]!, ls[2]! - rs[2]!);
      vec3.cross(fwd, left, up);
      if (vec3.length(fwd) < 1e-9) continue;
      vec3.normalize(fwd, fwd);
      vec3.cross(l2, up, fwd);
      // Columns left, up, forward: the level frame facing the shoulders' way.
      mat3.set(m, l2[0], l2[1], l2[2], up[0], up[1], up[2], fwd[0], fwd[1], fwd[2]);
      quat.normalize(t, quat.fromMat3(t, m));
      quat.multiply(h, headWorld.subarray(4 * i, 4 * i + 4) as unknown as quat, c);
      quat.multiply(rel, quat.conjugate(h, quat.normalize(h, h)), t);
      const sign = n > 0 && rel[0] * sum[0]! + rel[1] * sum[1]! + rel[2] * sum[2]! + rel[3] * sum[3]! < 0 ? -1 : 1;
      for (let k = 0; k < 4; k++) sum[k] = sum[k]! + sign * rel[k]!;
      n++;
    }
    if (n >= MIN_UPRIGHT_FRAMES) {
      const d = quat.normalize(quat.create(), sum as unknown as quat);
      quat.multiply(c, c, d);
      return;
    }
  }
}

/** Length units a BVH may be in, metres per unit (the Python reader's `UNIT_CANDIDATES`). */
export const UNIT_CANDIDATES: Readonly<Record<string, number>> = { m: 1, cm: 0.01, mm: 0.001, in: 0.0254, 'cmu-0.45in': 0.0254 / 0.45 };
const TYPICAL_HIPS_HEIGHT = 0.95;

/** The unit of `UNIT_CANDIDATES` nearest (by ratio) to hips standing `TYPICAL_HIPS_HEIGHT` high. */
export function guessUnitToMetres(hipsHeight: number): number {
  if (!(hipsHeight > 0 && Number.isFinite(hipsHeight))) return 1;
  let best = 1;
  let bestErr = Infinity;
  for (const u of Object.values(UNIT_CANDIDATES)) {
    const err = Math.abs(Math.log((hipsHeight * u) / TYPICAL_HIPS_HEIGHT));
    if (err < bestErr) [best, bestErr] = [u, err];
  }
  return best;
}

/** Source joint names for the joints a track needs (left side; `right` derives the right). */
export interface BvhJointMap {
  name: string;
  head: string;
  neck: string;
  hips: string;
  left: { shoulder: string; elbow: string; wrist: string; hip: string; knee: string; ankle: string; foot: string };
  right: { shoulder: string; elbow: string; wrist: string; hip: string; knee: string; ankle: string; foot: string };
  /** Degrees the right side's frames turn about their bones (`JointMap.right_side_roll`). */
  rightSideRoll: number;
  /**
   * The rig's neutral torso posture (`JointMap.torso_neutral`): local rotations (x, y, z, w) of
   * spine1, spine2, spine3, neck and head that the canonical frames take as identity.
   */
  torsoNeutral?: readonly (readonly [number, number, number, number])[];
}

function sided(
  name: string,
  centre: { head: string; neck: string; hips: string },
  left: BvhJointMap['left'],
  rightOf: (s: string) => string,
  rightSideRoll = 0,
  torsoNeutral?: BvhJointMap['torsoNeutral'],
): BvhJointMap {
  const right = Object.fromEntries(Object.entries(left).map(([k, v]) => [k, rightOf(v)])) as BvhJointMap['right'];
  return { name, ...centre, left, right, rightSideRoll, ...(torsoNeutral ? { torsoNeutral } : {}) };
}

/** Python `joint_maps._BANDAI_TORSO_NEUTRAL` (spine1, spine2, spine3, neck, head). */
const BANDAI_TORSO_NEUTRAL = [
  [-0.113127, 0.113127, 0.012966, 0.987034],
  [0.094077, 0.621877, 0.108643, 0.769815],
  [0.043687, -0.714935, 0.048179, 0.696159],
  [-0.094086, 0.799651, 0.173093, 0.567225],
  [0.004713, -0.021146, 0.028908, 0.999347],
] as const;
/** Python `retarget.FOOT_CLEARANCE` and `FLOOR_PERCENTILE`. */
const FOOT_CLEARANCE = 0.008;
const FLOOR_PERCENTILE = 5;

/** The presets of `training/manikin_train/mocap/joint_maps.py` that apply to BVH files. */
export const BVH_JOINT_MAPS: Readonly<Record<'bandai' | 'cmu-bvh' | 'mixamo', BvhJointMap>> = Object.freeze({
  bandai: sided(
    'bandai',
    { head: 'Head', neck: 'Neck', hips: 'Hips' },
    { shoulder: 'UpperArm_L', elbow: 'LowerArm_L', wrist: 'Hand_L', hip: 'UpperLeg_L', knee: 'LowerLeg_L', ankle: 'Foot_L', foot: 'Toes_L' },
    (s) => `${s.slice(0, -2)}_R`,
    180,
    BANDAI_TORSO_NEUTRAL,
  ),
  'cmu-bvh': sided(
    'cmu-bvh',
    { head: 'Head', neck: 'Neck1', hips: 'Hips' },
    { shoulder: 'LeftArm', elbow: 'LeftForeArm', wrist: 'LeftHand', hip: 'LeftUpLeg', knee: 'LeftLeg', ankle: 'LeftFoot', foot: 'LeftToeBase' },
    (s) => s.replace('Left', 'Right'),
  ),
  mixamo: sided(
    'mixamo',
    { head: 'mixamorig:Head', neck: 'mixamorig:Neck', hips: 'mixamorig:Hips' },
    { shoulder: 'mixamorig:LeftArm', elbow: 'mixamorig:LeftForeArm', wrist: 'mixamorig:LeftHand', hip: 'mixamorig:LeftUpLeg', knee: 'mixamorig:LeftLeg', ankle: 'mixamorig:LeftFoot', foot: 'mixamorig:LeftToeBase' },
    (s) => s.replace('Left', 'Right'),
  ),
});
export type BvhJointMapName = keyof typeof BVH_JOINT_MAPS;

export class BvhTrackError extends Error {
  override readonly name = 'BvhTrackError';
}

export interface BvhTrackOptions {
  /**
   * A preset name, a map, or 'auto' (default): the first preset whose joints are all present,
   * else a map read off the joint names and hierarchy (bvh-infer-map.ts).
   */
  jointMap?: BvhJointMapName | BvhJointMap | 'auto';
  /** The source's name (shown and stored in the track). */
  name?: string;
  licence?: { id: string; attribution: string };
}

function mapJoints(map: BvhJointMap): string[] {
  return [map.head, map.neck, map.hips, ...Object.values(map.left), ...Object.values(map.right)];
}

const strip = (n: string) => n.slice(n.lastIndexOf(':') + 1);

/** Find a bone: the exact name, else the one bone whose name matches after namespace prefixes. */
function resolver(bones: THREE.Bone[]): (name: string) => THREE.Bone | null {
  const exact = new Map(bones.map((b) => [b.name, b]));
  return (name) => {
    const e = exact.get(name);
    if (e) return e;
    const hits = bones.filter((b) => strip(b.name) === strip(name));
    return hits.length === 1 ? hits[0]! : null;
  };
}

/** End Sites (three's BVHLoader names them all `ENDSITE`) as the Python reader names them: `<parent>_end`. */
function nameEndSites(bones: THREE.Bone[], ends: Set<THREE.Bone>): void {
  const taken = new Set(bones.filter((b) => !ends.has(b)).map((b) => b.name));
  for (const b of bones) {
    if (!ends.has(b) || !(b.parent instanceof THREE.Bone)) continue;
    const base = `${b.parent.name}_end`;
    let name = base;
    for (let k = 2; taken.has(name); k++) name = `${base}${k}`;
    b.name = name;
    taken.add(name);
  }
}

/** The bones' names, parents and rest offsets (BVHLoader lists parents before children). */
function skeletonOf(bones: THREE.Bone[]): SkeletonJoints {
  return {
    names: bones.map((b) => b.name),
    parents: bones.map((b) => (b.parent instanceof THREE.Bone ? bones.indexOf(b.parent) : -1)),
    offsets: bones.map((b) => [b.position.x, b.position.y, b.position.z] as const),
  };
}

/** Python `calibration._UPRIGHT_COS`, `_UP_MOST` and `_UP_FEW` (see guessUpAxis). */
const UPRIGHT_COS = 0.7;
const UP_MOST = 0.5;
const UP_FEW = 0.05;

/**
 * The source's up axis, 'y' or 'z': 'z' where the hips-to-head line stands upright along z in
 * over half the frames and along y in under 5 %, else 'y'; throws for a body upright along -y,
 * -z or x in most frames and never along y or z (Python `calibration.guess_up_axis`, which uses
 * the SMPL pelvis; here the hips joint of the map, the same joint on every preset).
 */
function guessUpAxis(map: BvhJointMap, at: (n: string, i: number) => Float64Array, frames: number, source: string): 'y' | 'z' {
  const axes = { y: [0, 1, 0], z: [0, 0, 1], '-y': [0, -1, 0], '-z': [0, 0, -1], x: [1, 0, 0], '-x': [-1, 0, 0] } as const;
  const count: Record<keyof typeof axes, number> = { y: 0, z: 0, '-y': 0, '-z': 0, x: 0, '-x': 0 };
  let n = 0;
  for (let i = 0; i < frames; i++) {
    const a = at(map.hips, i);
    const b = at(map.head, i);
    const d = [b[0]! - a[0]!, b[1]! - a[1]!, b[2]! - a[2]!];
    const size = Math.hypot(d[0]!, d[1]!, d[2]!);
    if (!(size > 0)) continue;
    n++;
    for (const [k, ax] of Object.entries(axes) as [keyof typeof axes, readonly number[]][]) {
      if ((d[0]! * ax[0]! + d[1]! * ax[1]! + d[2]! * ax[2]!) / size > UPRIGHT_COS) count[k]++;
    }
  }
  if (n === 0 || count.y / n >= UP_FEW) return 'y';
  if (count.z / n > UP_MOST) return 'z';
  const other = (['-y', '-z', 'x', '-x'] as const).reduce((a, b) => (count[b] > count[a] ? b : a));
  if (count[other] / n > UP_MOST && count.z / n < UP_FEW) {
    throw new BvhTrackError(`${source}: the body stands upright along ${other} in ${Math.round((100 * count[other]) / n)} % of its frames and never along y or z: only y-up and z-up sources are read (re-export it with y or z up)`);
  }
  return 'y';
}

/** Python `calibration._BENT_SINE`: an elbow counts as bent where sin(angle) exceeds this. */
const BENT_SINE = 0.5;

/** Whether, over the bent-elbow frames, the right hand's canonical +y points against the elbow's hinge on average. */
function rightHandAgainstHinge(map: BvhJointMap, at: (n: string, i: number) => Float64Array, wristWorld: Float64Array, c: quat, frames: number): boolean {
  const upper = vec3.create();
  const fore = vec3.create();
  const hinge = vec3.create();
  const y = vec3.create();
  const r = quat.create();
  let sum = 0;
  let n = 0;
  for (let i = 0; i < frames; i++) {
    const s = at(map.right.shoulder, i);
    const e = at(map.right.elbow, i);
    const w = at(map.right.wrist, i);
    vec3.set(upper, e[0]! - s[0]!, e[1]! - s[1]!, e[2]! - s[2]!);
    vec3.set(fore, w[0]! - e[0]!, w[1]! - e[1]!, w[2]! - e[2]!);
    vec3.cross(hinge, upper, fore);
    const size = vec3.length(hinge);
    if (!(size > BENT_SINE * vec3.length(upper) * vec3.length(fore))) continue;
    quat.multiply(r, wristWorld.subarray(4 * i, 4 * i + 4) as unknown as quat, c);
    vec3.transformQuat(y, vec3.set(y, 0, 1, 0), quat.normalize(r, r));
    sum += vec3.dot(y, hinge) / size;
    n++;
  }
  return n > 0 && sum / n < 0;
}

/** Convert BVH text to a track (no ground truth). Throws BvhTrackError with the reason. */
export function bvhToTrack(text: string, options: BvhTrackOptions = {}): Track {
  const source = options.name ?? 'BVH';
  const structure = checkBvhStructure(text, (message) => new BvhTrackError(`${source}: ${message}`));
  const dt = structure.frameTime;
  // The rate as the Python reader snaps it (0.0333333 s -> 30 fps); times from it, not from
  // BVHLoader's float32 key times.
  const rate = 1 / dt;
  const fps = Math.abs(rate - Math.round(rate)) < 0.01 ? Math.round(rate) : rate;
  let parsed: { skeleton: THREE.Skeleton; clip: THREE.AnimationClip };
  try {
    parsed = new BVHLoader().parse(text);
  } catch (e) {
    throw new BvhTrackError(`${source}: the BVH file could not be parsed (${(e as Error).message})`);
  }
  const bones = parsed.skeleton.bones;
  if (bones.length !== structure.nodes.length) throw new BvhTrackError(`${source}: three's BVHLoader read ${bones.length} joints and End Sites, the hierarchy has ${structure.nodes.length}`);
  const ends = new Set(bones.filter((_, k) => structure.nodes[k] === null));
  // Per joint (BVHLoader: a position and a quaternion track per joint, in bone order, End Sites
  // left out) its tracks, and what comes off its position track: BVHLoader's position tracks are
  // offset + channels (a joint without position channels gets its offset) and its bones start at
  // their offsets, while a position channel replaces the offset's component, so the offset comes
  // off where the joint has the channel.
  const jointBones = bones.filter((b) => !ends.has(b));
  if (parsed.clip.tracks.length !== 2 * jointBones.length) throw new BvhTrackError(`${source}: three's BVHLoader made ${parsed.clip.tracks.length} tracks for ${jointBones.length} joints`);
  const joints = jointBones.map((b, j) => {
    const axes = structure.positionChannels[j]!;
    const off = new THREE.Vector3(axes[0] ? b.position.x : 0, axes[1] ? b.position.y : 0, axes[2] ? b.position.z : 0);
    return { b, p: parsed.clip.tracks[2 * j]!, q: parsed.clip.tracks[2 * j + 1]!, off };
  });
  // The whole names from the file (BVHLoader keeps a name's first word).
  const seen = new Set<string>();
  bones.forEach((b, k) => {
    const name = structure.nodes[k];
    if (name === null || name === undefined) return;
    if (seen.has(name)) throw new BvhTrackError(`${source}: two joints are named "${name}": a joint map could not tell them apart`);
    seen.add(name);
    b.name = name;
  });
  nameEndSites(bones, ends);
  const find = resolver(bones);
  const want = options.jointMap ?? 'auto';
  let map: BvhJointMap | undefined;
  if (want === 'auto') {
    map = Object.values(BVH_JOINT_MAPS).find((m) => mapJoints(m).every((n) => find(n)));
    if (!map) {
      try {
        map = bvhJointMapFrom(inferJointMap(skeletonOf(bones)));
      } catch (e) {
        if (!(e instanceof UnreadableSkeletonError)) throw e;
        const near = Object.values(BVH_JOINT_MAPS).map((m) => `${m.name} (missing ${mapJoints(m).filter((n) => !find(n)).slice(0, 3).join(', ')})`);
        throw new BvhTrackError(`${source}: no joint map fits this skeleton: ${near.join('; ')}; and none could be read off its names and hierarchy: ${e.reason}`);
      }
    }
  } else {
    map = typeof want === 'string' ? BVH_JOINT_MAPS[want] : want;
    const missing = mapJoints(map).filter((n) => !find(n));
    if (missing.length) throw new BvhTrackError(`${source}: joint map "${map.name}" needs joints this file lacks: ${missing.join(', ')}`);
  }
  const bone = (n: string) => find(n)!;

  // Per-frame local poses straight from the clip's tracks.
  let frames = parsed.clip.tracks[0]?.times.length ?? 0;
  if (frames < 2) throw new BvhTrackError(`${source}: the BVH file has no frames`);
  for (const t of parsed.clip.tracks) {
    if (t.times.length !== frames) throw new BvhTrackError(`${source}: ${t.name} has ${t.times.length} frames, not ${frames}`);
    for (const v of t.values) if (!Number.isFinite(v)) throw new BvhTrackError(`${source}: ${t.name} has a value that is not a number (a short or malformed frame line?)`);
  }
  const root = bones[0]!;
  const pose = (i: number) => {
    for (const j of joints) {
      j.b.position.fromArray(j.p.values, 3 * i).sub(j.off);
      j.b.quaternion.fromArray(j.q.values, 4 * i);
    }
    root.updateMatrixWorld(true);
  };

  // World positions and rotations of the mapped joints, every frame.
  const names = { head: map.head, neck: map.neck, lw: map.left.wrist, rw: map.right.wrist, le: map.left.elbow, re: map.right.elbow };
  const needed = [...new Set(mapJoints(map))];
  const world = new Map(needed.map((n) => [n, { p: new Float64Array(3 * frames), q: new Float64Array(4 * frames) }]));
  const v = new THREE.Vector3();
  const q = new THREE.Quaternion();
  const s = new THREE.Vector3();
  const lowest = new Float64Array(frames); // the lowest joint of any kind per frame (for the units)
  const lowestZ = new Float64Array(frames); // the same along z, for a z-up source
  for (let i = 0; i < frames; i++) {
    pose(i);
    lowest[i] = Infinity;
    lowestZ[i] = Infinity;
    for (const b of bones) {
      b.getWorldPosition(v);
      lowest[i] = Math.min(lowest[i]!, v.y);
      lowestZ[i] = Math.min(lowestZ[i]!, v.z);
    }
    for (const n of needed) {
      bone(n).matrixWorld.decompose(v, q, s);
      const w = world.get(n)!;
      v.toArray(w.p, 3 * i);
      q.toArray(w.q, 4 * i);
    }
  }
  const at = (n: string, i: number) => world.get(n)!.p.subarray(3 * i, 3 * i + 3);
  // A z-up source (the Python importer's `calibration.guess_up_axis`) is turned y-up once here:
  // (x, y, z) -> (x, z, -y), -90 deg about x.
  const up = guessUpAxis(map, at, frames, source);
  if (up === 'z') {
    const turn = quat.setAxisAngle(quat.create(), [1, 0, 0], -Math.PI / 2);
    for (const w of world.values()) {
      for (let i = 0; i < frames; i++) {
        const y = w.p[3 * i + 1]!;
        w.p[3 * i + 1] = w.p[3 * i + 2]!;
        w.p[3 * i + 2] = -y;
        const q4 = w.q.subarray(4 * i, 4 * i + 4) as unknown as quat;
        quat.multiply(q4, turn, q4);
      }
    }
    lowest.set(lowestZ);
  }

  // Units: the candidate that puts the hips nearest 0.95 m above the lowest joint at their
  // highest over the clip (the Python reader's guess_unit_to_metres).
  let hipsHeight = 0;
  for (let i = 0; i < frames; i++) hipsHeight = Math.max(hipsHeight, at(map.hips, i)[1]! - lowest[i]!);
  const unit = guessUnitToMetres(hipsHeight);
  // A leading reference pose (a T-pose frame, or a few frames blending out of it) is dropped, as
  // the Python importer drops it.
  const reference = leadingReferenceFrames([...world.values()].map((w) => w.p), frames, fps, unit);
  if (reference > 0) {
    for (const w of world.values()) {
      w.p = w.p.slice(3 * reference);
      w.q = w.q.slice(4 * reference);
    }
    frames -= reference;
  }
  const times = Array.from({ length: frames }, (_, i) => i / fps);

  // Corrections: canonical bone direction (the default body's offset) to the source's, in the
  // parent joint's frame, averaged over the clip.
  const def = defaultBody();
  const dir = (j: number) => vec3.normalize(vec3.create(), vec3.fromValues(def.offsets[3 * j]!, def.offsets[3 * j + 1]!, def.offsets[3 * j + 2]!));
  const correction = (parent: string, child: string, canonical: vec3, roll: number): quat => {
    const mean = vec3.create();
    const d = vec3.create();
    const inv = quat.create();
    const wp = world.get(parent)!;
    for (let i = 0; i < frames; i++) {
      const a = at(parent, i);
      const b = at(child, i);
      vec3.set(d, b[0]! - a[0]!, b[1]! - a[1]!, b[2]! - a[2]!);
      quat.invert(inv, wp.q.subarray(4 * i, 4 * i + 4) as unknown as quat);
      vec3.transformQuat(d, d, inv);
      vec3.add(mean, mean, vec3.normalize(d, d));
    }
    if (vec3.length(mean) < 1e-9) throw new BvhTrackError(`${source}: the ${parent} -> ${child} bone has no direction`);
    vec3.normalize(mean, mean);
    const c = quat.rotationTo(quat.create(), canonical, mean);
    if (roll) quat.multiply(c, c, quat.setAxisAngle(quat.create(), canonical, (roll * Math.PI) / 180));
    return c;
  };
  const cHead = correction(names.neck, names.head, dir(Joint.head), 0);
  // The head frame turned by the neutral torso (C_head = N_head^T ... N_spine1^T).
  if (map.torsoNeutral) {
    const n = quat.create();
    for (let k = map.torsoNeutral.length - 1; k >= 0; k--) {
      quat.conjugate(n, quat.normalize(n, map.torsoNeutral[k] as unknown as quat));
      quat.multiply(cHead, cHead, n);
    }
  }
  levelHead(cHead, world.get(names.head)!.q, at, map, frames);
  // Floor: the toes' 5th percentile low point less the foot clearance (scaled by the legs).
  const lows: number[] = [];
  for (let i = 0; i < frames; i++) lows.push(Math.min(at(map.left.foot, i)[1]!, at(map.right.foot, i)[1]!) * unit);
  lows.sort((a, b) => a - b);
  const pct = ((lows.length - 1) * FLOOR_PERCENTILE) / 100;
  const lo = Math.floor(pct);
  const percentile = lows[lo]! + (lows[Math.min(lo + 1, lows.length - 1)]! - lows[lo]!) * (pct - lo);
  const cLeft = correction(names.le, names.lw, dir(Joint.left_wrist), 0);
  let cRight = correction(names.re, names.rw, dir(Joint.right_wrist), map.rightSideRoll);
  // A map read off the names has no roll: measured as the Python importer measures it
  // (`calibration.measure_right_side_roll`): with the elbow bent, the canonical right hand's +y
  // points along the hinge (upper arm x forearm); a mirrored rig's points against it.
  if (map.name === INFERRED && rightHandAgainstHinge(map, at, world.get(names.rw)!.q, cRight, frames)) {
    cRight = correction(names.re, names.rw, dir(Joint.right_wrist), 180);
  }

  const tracker = (n: string, c: quat) => {
    const w = world.get(n)!;
    const positions: number[] = new Array(3 * frames);
    const rotations: number[] = new Array(4 * frames);
    const r = quat.create();
    for (let i = 0; i < frames; i++) {
      for (let k = 0; k < 3; k++) positions[3 * i + k] = w.p[3 * i + k]! * unit - (k === 1 ? floor : 0);
      quat.multiply(r, w.q.subarray(4 * i, 4 * i + 4) as unknown as quat, c);
      quat.normalize(r, r);
      for (let k = 0; k < 4; k++) rotations[4 * i + k] = r[k]!;
    }
    return { positions, rotations };
  };

  // Body: the clip's mean segment lengths; height from the head's height above the lowest joint.
  const meanLength = (a: string, b: string) => {
    let sum = 0;
    for (let i = 0; i < frames; i++) sum += vec3.distance(at(a, i) as unknown as vec3, at(b, i) as unknown as vec3);
    return (sum / frames) * unit;
  };
  const both = (k: 'shoulder' | 'elbow' | 'hip' | 'knee', k2: 'elbow' | 'wrist' | 'knee' | 'ankle') => (meanLength(map.left[k], map.left[k2]) + meanLength(map.right[k], map.right[k2])) / 2;
  const boneLengths = { upperArm: both('shoulder', 'elbow'), forearm: both('elbow', 'wrist'), thigh: both('hip', 'knee'), shank: both('knee', 'ankle'), torso: 0 };
  const defLegs = Math.hypot(...def.offsets.subarray(3 * Joint.left_knee, 3 * Joint.left_knee + 3)) + Math.hypot(...def.offsets.subarray(3 * Joint.left_ankle, 3 * Joint.left_ankle + 3));
  const floor = percentile - (FOOT_CLEARANCE * (boneLengths.thigh + boneLengths.shank)) / defLegs;
  // Standing height: the default body's, scaled by the legs and the torso up to the head.
  let headUp = 0;
  for (let i = 0; i < frames; i++) headUp += at(map.head, i)[1]! * unit - floor;
  const headAboveFloor = headUp / frames;
  const height = (headAboveFloor * standingHeight(def)) / (standingHeight(def) - def.headTop);
  boneLengths.torso = meanLength(map.hips, map.neck);
  let body: Body;
  try {
    body = createBody({ height, ...boneLengths });
  } catch (e) {
    if (e instanceof BodyError) throw new BvhTrackError(`${source}: the skeleton gives no plausible body (${e.message}): wrong offsets or units?`);
    throw e;
  }
  const track = {
    format: TRACK_FORMAT,
    version: TRACK_VERSION,
    frames,
    fps,
    times,
    head: { device: 'mocap-head', ...tracker(names.head, cHead) },
    left: { device: 'mocap-wrist', ...tracker(names.lw, cLeft) },
    right: { device: 'mocap-wrist', ...tracker(names.rw, cRight) },
    body: { height, boneLengths, offsets: Array.from(body.offsets), ankleHeight: body.ankleHeight, headTop: body.headTop },
    floorHeight: 0, // positions are moved so that the floor is at y = 0
    source: { name: `${source} (BVH, joint map ${map.name})` },
    licence: options.licence ?? { id: 'unknown', attribution: `${source}: the file's own licence applies` },
  };
  try {
    return validateTrack(track);
  } catch (e) {
    // A body or pose no person has (a body 4 cm tall: wrong units or offsets in the file).
    if (e instanceof TrackFormatError) throw new BvhTrackError(`${source}: the converted track is not a plausible body or motion: ${e.message}`);
    throw e;
  }
}
