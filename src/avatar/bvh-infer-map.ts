/**
 * A joint map for a humanoid BVH skeleton that no preset fits, read off its joint names and its
 * hierarchy: the Python importer's rule (`training/manikin_train/mocap/infer_map.py`, where the
 * rule is written out), checked against the same skeletons and maps by
 * tests/vectors/bvh-joint-maps.json. Written here because no library maps a bare BVH hierarchy.
 *
 * In short: names split into lower-case words (less the words every name starts with) give each
 * joint a side (`l`, `left`, `r`, `right`, ..., Motive's `LFArm`, ASF's `ltibia`) and a role; only the knee
 * (`leg`, `lowerleg`, `shin`, `calf`, `knee`, ...) and the elbow (`forearm`, `lowerarm`, `elbow`,
 * ...) are found by name, one per side; hip, ankle and toe, shoulder, wrist and collar are their
 * neighbours in the hierarchy (twist and roll helpers and End Sites skipped), the pelvis and the
 * chest are where the two sides' chains meet, the head is the joint named `head` below the chest
 * and the neck its parent.
 */
import type { BvhJointMap } from './bvh-track.js';

/** A source joint, or the point a fraction `t` along the bone a -> b (rotation a's). */
export type MapSource = string | { between: [string, string]; t: number };

/** The 22 SMPL joints' sources, by SMPL joint name (Python `JointMap.to_json` without constants). */
export type InferredJointMap = Record<string, MapSource>;

export interface SkeletonJoints {
  names: readonly string[];
  /** Parent index per joint, -1 for the root; parents before children. */
  parents: readonly number[];
  /** Rest offsets from the parent, in the file's units. */
  offsets: readonly (readonly [number, number, number])[];
}

/** No joint map could be read off the skeleton; `reason` says why. */
export class UnreadableSkeletonError extends Error {
  override readonly name = 'UnreadableSkeletonError';
  constructor(readonly reason: string) {
    super(`its joint map could not be read off the names and hierarchy: ${reason}`);
  }
}

/** The name an inferred map carries. */
export const INFERRED = 'inferred';

const LEFT = new Set(['l', 'left', 'lt', 'lft']);
const RIGHT = new Set(['r', 'right', 'rt', 'rgt']);
const NOISE = new Set(['joint', 'jnt', 'bip', 'bone', 'def', 'mixamorig', 'ctrl', 'j', 'b', 'end', 'c', 'center', 'centre', 'bend']);
const HELPER = new Set(['twist', 'roll']);
const KNEE = new Set(['leg', 'lowerleg', 'lowleg', 'loleg', 'shin', 'calf', 'knee', 'tibia', 'crus']);
const ELBOW = new Set(['forearm', 'lowerarm', 'lowarm', 'loarm', 'elbow', 'radius', 'ulna', 'farm']);
const TOE = new Set(['toe', 'toes', 'toebase', 'ball', 'foot']);
const HAND = new Set(['hand', 'wrist']);
const ANKLE = new Set(['foot', 'ankle']);
const PELVIS = new Set(['pelvis', 'hips', 'hip']);
/** Parts that a lower-case side letter may run into (`ltibia`, `rhumerus`). */
const SIDED_PARTS = new Set([...KNEE, ...ELBOW, ...TOE, ...HAND, 'femur', 'humerus', 'clavicle', 'hipjoint', 'fingers', 'thumb', 'collar', 'shoulder', 'thigh', 'hip', 'upperarm', 'arm', 'upleg']);
const WORD = /[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+/g;

/** A joint name as lower-case words: the namespace dropped, camelCase and separators split. */
export function nameWords(name: string): string[] {
  return casedWords(name).map((w) => w.toLowerCase());
}

const casedWords = (name: string): string[] => name.slice(name.lastIndexOf(':') + 1).match(WORD) ?? [];

/**
 * The leading words (at most two, lower case) that at least 80 % of the joint names start with and
 * that are never a whole name (`Skeleton_`, `Bip01 `, `CC_Base_`, `m_avg_`): Python `_common_prefix`.
 */
function commonPrefix(names: readonly string[]): string[] {
  const words = names.map((n) => casedWords(n).map((w) => w.toLowerCase()));
  const prefix: string[] = [];
  while (prefix.length < 2 && words.length > 2) {
    const k = prefix.length;
    const firsts = words.filter((w) => w.length > k + 1 && prefix.every((p, i) => w[i] === p)).map((w) => w[k]!);
    if (!firsts.length) break;
    const count = (x: string) => firsts.filter((f) => f === x).length;
    // The most frequent; among equals the first in sorted order, as Python's max over sorted().
    const top = [...new Set(firsts)].sort().reduce((a, b) => (count(b) > count(a) ? b : a));
    if (count(top) < 0.8 * words.length) break;
    prefix.push(top);
  }
  return prefix;
}

function sideAndRole(name: string, prefix: readonly string[]): { side: '' | 'left' | 'right'; role: string; helper: boolean } {
  let cased = casedWords(name);
  let k = 0;
  while (k < prefix.length && k < cased.length - 1 && cased[k]!.toLowerCase() === prefix[k]) k++;
  cased = cased.slice(k);
  const words = cased.map((w) => w.toLowerCase());
  const l = words.some((w) => LEFT.has(w));
  const r = words.some((w) => RIGHT.has(w));
  let side: '' | 'left' | 'right' = l && !r ? 'left' : r && !l ? 'right' : '';
  const first = cased[0];
  if (!l && !r && first && first.length >= 2 && first === first.toUpperCase() && /^[LR]/.test(first)) {
    // OptiTrack Motive's `LFArm`, `RUArm`: a capital side letter run into an abbreviation.
    side = first[0] === 'L' ? 'left' : 'right';
    words[0] = words[0]!.slice(1);
  } else if (!l && !r && words.length === 1 && /^[lr]/.test(words[0]!) && SIDED_PARTS.has(words[0]!.slice(1))) {
    // Vicon's and CMU's ASF names, `ltibia`, `rradius`: a lower-case side letter run into a part.
    side = words[0]![0] === 'l' ? 'left' : 'right';
    words[0] = words[0]!.slice(1);
  }
  const role = words.filter((w) => !LEFT.has(w) && !RIGHT.has(w) && !NOISE.has(w) && !/^\d+$/.test(w)).join('');
  return { side, role, helper: words.some((w) => HELPER.has(w)) };
}

/** Python sorts the role words it lists in a message; the first four. */
const shownRoles = (roles: Set<string>) => [...roles].sort().slice(0, 4).join(', ');

/** The 22 SMPL joints' sources read off the skeleton (see the module comment). */
export function inferJointMap(skeleton: SkeletonJoints): InferredJointMap {
  const { names, parents } = skeleton;
  const n = names.length;
  const prefix = commonPrefix(names);
  const info = names.map((nm) => sideAndRole(nm, prefix));
  const children: number[][] = names.map(() => []);
  for (let i = 0; i < n; i++) if (parents[i]! >= 0) children[parents[i]!]!.push(i);
  const end = names.map((nm, i) => i > 0 && parents[i]! >= 0 && nm.startsWith(`${names[parents[i]!]}_end`) && children[i]!.length === 0);
  const helper = info.map((x) => x.helper);
  const rest = names.map(() => [0, 0, 0]);
  for (let i = 0; i < n; i++) {
    const p = parents[i]!;
    for (let k = 0; k < 3; k++) rest[i]![k] = skeleton.offsets[i]![k]! + (p >= 0 ? rest[p]![k]! : 0);
  }
  const dist = (a: number, b: number) => Math.hypot(rest[a]![0]! - rest[b]![0]!, rest[a]![1]! - rest[b]![1]!, rest[a]![2]! - rest[b]![2]!);
  const fail = (msg: string): never => {
    throw new UnreadableSkeletonError(msg);
  };

  const onePerSide = (roles: Set<string>, label: string) => {
    const out: Record<'left' | 'right', number> = { left: -1, right: -1 };
    for (const s of ['left', 'right'] as const) {
      const hits = names.map((_, i) => i).filter((i) => info[i]!.side === s && roles.has(info[i]!.role) && !helper[i] && !end[i]);
      if (hits.length !== 1) {
        const shown = hits.map((i) => names[i]).join(', ') || 'none';
        fail(`expected one ${s} ${label} joint (named like ${shownRoles(roles)} with a side), found ${shown}`);
      }
      out[s] = hits[0]!;
    }
    return out;
  };
  const up = (i: number): number => {
    let p = parents[i]!;
    while (p >= 0 && helper[p]) p = parents[p]!;
    if (p < 0) fail(`${names[i]} has no parent joint`);
    return p;
  };
  const down = (start: number, prefer: Set<string>, label: string, endOk = false): number => {
    let i = start;
    const plain = (j: number) => children[j]!.filter((c) => !helper[c] && !end[c]);
    let kids = plain(i);
    for (let k = 0; kids.length === 0 && k < 4; k++) {
      const next = children[i]!.filter((c) => helper[c]);
      if (!next.length) break;
      i = next[0]!;
      kids = plain(i);
    }
    if (kids.length > 1) {
      const named = kids.filter((c) => prefer.has(info[c]!.role));
      if (named.length === 1) kids = named;
    }
    if (kids.length === 1) return kids[0]!;
    if (!kids.length && endOk) {
      const ends = children[i]!.filter((c) => end[c]);
      if (ends.length) return ends[0]!;
    }
    return fail(`the ${label} below ${names[i]}: ${kids.length ? `several children (${kids.map((c) => names[c]).join(', ')})` : 'no child joint'}`);
  };
  const chain = (i: number): number[] => {
    const out = [i];
    while (parents[out[out.length - 1]!]! >= 0) out.push(parents[out[out.length - 1]!]!);
    return out.reverse();
  };
  const meet = (a: number, b: number): number => {
    const ca = chain(a);
    const cb = chain(b);
    let last = -1;
    for (let k = 0; k < Math.min(ca.length, cb.length) && ca[k] === cb[k]; k++) last = ca[k]!;
    if (last < 0) fail(`${names[a]} and ${names[b]} share no ancestor`);
    return last;
  };
  const betweenPath = (top: number, bottom: number): number[] => {
    const c = chain(bottom);
    const at = c.indexOf(top);
    if (at < 0) fail(`${names[bottom]} does not hang below ${names[top]}`);
    return c.slice(at + 1, -1).filter((x) => !helper[x]);
  };
  const between = (a: number, b: number, t: number): MapSource => ({ between: [names[a]!, names[b]!], t });

  const knee = onePerSide(KNEE, 'knee');
  const elbow = onePerSide(ELBOW, 'elbow');
  const side = { left: {} as Record<string, number>, right: {} as Record<string, number> };
  let legs = 0;
  for (const s of ['left', 'right'] as const) {
    const hip = up(knee[s]);
    const ankle = down(knee[s], ANKLE, 'ankle');
    const toe = down(ankle, TOE, 'toe', true);
    const shoulder = up(elbow[s]);
    const wrist = down(elbow[s], HAND, 'wrist');
    side[s] = { hip, knee: knee[s], ankle, foot: toe, shoulder, elbow: elbow[s], wrist };
    legs += 0.5 * (dist(knee[s], hip) + dist(ankle, knee[s]));
  }
  const eps = 0.02 * legs;
  let pelvis = meet(side.left.hip!, side.right.hip!);
  let chest = meet(side.left.shoulder!, side.right.shoulder!);
  // The clavicles on the neck (3ds Max Biped): the chest is below it.
  if (info[chest]!.role.startsWith('neck') && parents[chest]! >= 0) chest = up(chest);
  // The legs on a branch beside the spine (Reallusion's CC_Base_Pelvis), or on the first spine
  // joint below a joint named pelvis (Biped).
  if (!chain(chest).includes(pelvis)) pelvis = meet(pelvis, chest);
  else if (!PELVIS.has(info[pelvis]!.role) && parents[pelvis]! >= 0 && PELVIS.has(info[up(pelvis)]!.role)) pelvis = up(pelvis);
  if (chest === pelvis || !chain(chest).includes(pelvis)) fail(`the shoulders' chains meet at ${names[chest]}, which is not above the hips' (${names[pelvis]})`);
  const collar = { left: -1, right: -1 };
  for (const s of ['left', 'right'] as const) {
    const sh = side[s].shoulder!;
    if (chest === side[s].hip || chest === sh) fail(`the ${s} shoulder (${names[sh]}) is where the shoulders' chains meet`);
    const c = up(sh);
    collar[s] = c !== chest && chain(c).includes(chest) ? c : -1;
  }
  const heads = names.map((_, i) => i).filter((i) => info[i]!.role === 'head' && info[i]!.side === '' && !end[i] && i !== chest && chain(i).includes(chest));
  if (!heads.length) fail(`no joint named head below ${names[chest]}`);
  const head = heads.reduce((a, b) => (chain(b).length < chain(a).length ? b : a));
  const neckPath = betweenPath(chest, head);

  const spine = betweenPath(pelvis, chest);
  let spine1: MapSource;
  let spine2: MapSource;
  if (spine.length === 0) [spine1, spine2] = [between(pelvis, chest, 1 / 3), between(pelvis, chest, 2 / 3)];
  else if (spine.length === 1) {
    const s0 = spine[0]!;
    if (dist(s0, pelvis) < eps) [spine1, spine2] = [between(s0, chest, 1 / 3), between(s0, chest, 2 / 3)];
    else [spine1, spine2] = [between(pelvis, s0, 0.5), names[s0]!];
  } else {
    const s0 = spine[0]!;
    spine1 = dist(s0, pelvis) < eps ? between(s0, spine[1]!, 0.5) : names[s0]!;
    spine2 = names[spine[spine.length - 1]!]!;
  }
  const neck: MapSource = neckPath.length ? names[neckPath[neckPath.length - 1]!]! : between(chest, head, 0.5);
  const collars: Record<'left' | 'right', MapSource> = { left: '', right: '' };
  for (const s of ['left', 'right'] as const) {
    const c = collar[s];
    const sh = side[s].shoulder!;
    if (c < 0) collars[s] = between(chest, sh, 0.25);
    else if (collar.left >= 0 && collar.right >= 0 && dist(collar.left, collar.right) < eps) collars[s] = between(c, sh, 0.1);
    else collars[s] = names[c]!;
  }
  const out: InferredJointMap = { pelvis: names[pelvis]!, spine1, spine2, spine3: names[chest]!, neck, head: names[head]! };
  for (const s of ['left', 'right'] as const) {
    const e = side[s];
    Object.assign(out, {
      [`${s}_hip`]: names[e.hip!]!,
      [`${s}_knee`]: names[e.knee!]!,
      [`${s}_ankle`]: names[e.ankle!]!,
      [`${s}_foot`]: names[e.foot!]!,
      [`${s}_collar`]: collars[s],
      [`${s}_shoulder`]: names[e.shoulder!]!,
      [`${s}_elbow`]: names[e.elbow!]!,
      [`${s}_wrist`]: names[e.wrist!]!,
    });
  }
  const used = Object.values(out).filter((v): v is string => typeof v === 'string');
  const twice = [...new Set(used.filter((v, i) => used.indexOf(v) !== i))].sort();
  if (twice.length) fail(`${twice.join(', ')} would stand for two SMPL joints`);
  return out;
}

/**
 * The joints a track needs from an inferred map, as a `BvhJointMap` named `inferred`. The right
 * side's roll is left 0 here; bvhToTrack measures it from the clip, as the Python importer does.
 */
export function bvhJointMapFrom(map: InferredJointMap): BvhJointMap {
  const name = (s: MapSource) => (typeof s === 'string' ? s : s.between[0]);
  const sideOf = (s: 'left' | 'right') => ({
    shoulder: name(map[`${s}_shoulder`]!),
    elbow: name(map[`${s}_elbow`]!),
    wrist: name(map[`${s}_wrist`]!),
    hip: name(map[`${s}_hip`]!),
    knee: name(map[`${s}_knee`]!),
    ankle: name(map[`${s}_ankle`]!),
    foot: name(map[`${s}_foot`]!),
  });
  return { name: INFERRED, head: name(map.head!), neck: name(map.neck!), hips: name(map.pelvis!), left: sideOf('left'), right: sideOf('right'), rightSideRoll: 0 };
}
