/**
 * The reach benchmark: are the avatar's hands on the trackers wherever a body can reach?
 *
 * Cases are built from real poses (tests/fixtures/reach/poses.json: frames of every dataset,
 * HDM05's floor reaching, squats, high grabs and lying down included) perturbed within the joint
 * ranges: the pelvis turned and tilted, each spine, neck, head and collar joint turned within its
 * range, each arm's joints turned and kept where the solver's ranges allow. Forward kinematics
 * of the default adult body puts the head and wrist joints where the trackers are (mocap
 * devices: the joints themselves), so by construction a body with these proportions and ranges
 * reaches them with the head where it is.
 *
 * The live manikin-s streams the cases at 90 Hz: from one case to the next over MOVE_FRAMES, then
 * held HOLD_FRAMES; the last held frame is scored. On target: a wrist within 1 mm of its
 * tracker's wrist point. ROM violations: eval's definition (limb joints, src/eval/metrics.ts).
 * Time: `Manikin.update` per display frame (the network's steps run between frames). The same
 * cases run first with the collars-only reach assist (the runtime before the torso bend) for the
 * before figure.
 */
import { quat, vec3 } from 'gl-matrix';
import { defaultBody } from '../src/body/body-model.js';
import { forwardKinematics } from '../src/body/kinematics.js';
import { RANGE_OF_MOTION, type JointRom } from '../src/body/range-of-motion.js';
import { JOINT_COUNT, Joint, LIMB_JOINTS } from '../src/body/skeleton.js';
import { romViolations } from '../src/eval/metrics.js';
import type { ReachAssist } from '../src/ik/limb-solver.js';
import { createManikin, type HandInput, type Manikin } from '../src/runtime/manikin.js';
import { percentile } from './harness.js';
import { rngFrom, type BenchEnv, type Rng } from './ik.js';

export const REACH_FIXTURE = 'tests/fixtures/reach/poses.json';
const RATE = 90;
const MOVE_FRAMES = 18;
const HOLD_FRAMES = 27;
const ON_TARGET_M = 0.001;
const DEFAULT_CASES = 10_000;
/** Largest random turn (rad) per torso joint, per arm joint, and of the pelvis's tilt. */
const TORSO_TURN = 0.45;
const ARM_TURN = 0.6;
const PELVIS_TILT = 0.35;

export interface ReachFigures {
  cases: number;
  on_target_pct: number;
  worst_miss_m: number;
  rom_violation_pct: number;
  median_ms: number;
  p99_ms: number;
  /** The same cases with the collars-only reach assist (before the torso bend). */
  collars_only_on_target_pct: number;
  collars_only_worst_miss_m: number;
  by_dataset: Record<string, { cases: number; on_target_pct: number; worst_miss_m: number }>;
  poses: number;
  seed: number;
}

interface PoseFixture {
  datasets: { name: string; content: string[]; rotations: string }[];
}

/** Base64 (Node and browsers) to bytes. */
function fromBase64(s: string): Uint8Array {
  const bin = atob(s);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

/** The fixture's poses: 22 local rotations each (x, y, z, w; int16 / 32767, renormalised). */
export function decodePoses(json: string): { dataset: string; content: string; local: Float64Array }[] {
  const f = JSON.parse(json) as PoseFixture;
  const out: { dataset: string; content: string; local: Float64Array }[] = [];
  for (const d of f.datasets) {
    const bytes = fromBase64(d.rotations);
    const q = new Int16Array(bytes.buffer, bytes.byteOffset, bytes.byteLength / 2);
    const n = q.length / (4 * JOINT_COUNT);
    if (!Number.isInteger(n) || n !== d.content.length) throw new Error(`${REACH_FIXTURE}: ${d.name}: ${q.length} rotation values for ${d.content.length} poses`);
    for (let i = 0; i < n; i++) {
      const local = new Float64Array(4 * JOINT_COUNT);
      for (let j = 0; j < JOINT_COUNT; j++) {
        const at = 4 * (JOINT_COUNT * i + j);
        const norm = Math.hypot(q[at]!, q[at + 1]!, q[at + 2]!, q[at + 3]!) || 1;
        for (let k = 0; k < 4; k++) local[4 * j + k] = q[at + k]! / norm;
      }
      out.push({ dataset: d.name, content: d.content[i]!, local });
    }
  }
  return out;
}

/**
 * Swing-twist parts of a 3-DoF joint's local rotation (the parametrization of the crate's torso
 * bend, wasm-ik/src/bend.rs, and the data pipeline's torso clamp): twist angle about the bone,
 * swing quaternion components along the swing axis and twist x swing.
 */
function swingTwist(q: quat, rom: JointRom): [number, number, number] {
  const [tx, ty, tz] = rom.twistAxis;
  const s1 = rom.swingAxis;
  const s2 = vec3.cross(vec3.create(), rom.twistAxis as unknown as vec3, s1 as unknown as vec3);
  const c = q[3]! < 0 ? quat.scale(quat.create(), q, -1) : q;
  const tw = 2 * Math.atan2(c[0]! * tx + c[1]! * ty + c[2]! * tz, c[3]!);
  const twist = quat.setAxisAngle(quat.create(), rom.twistAxis as unknown as vec3, -tw);
  const sw = quat.multiply(quat.create(), c, twist);
  if (sw[3]! < 0) quat.scale(sw, sw, -1);
  return [tw, sw[0]! * s1[0] + sw[1]! * s1[1] + sw[2]! * s1[2], sw[0]! * s2[0]! + sw[1]! * s2[1]! + sw[2]! * s2[2]!];
}

/** Whether a ball joint's local rotation is within its range (bend.rs `ball_in_range`). */
export function ballInRange(q: quat, rom: JointRom): boolean {
  const [tw, a, b] = swingTwist(q, rom);
  const rad = (d: number) => (d * Math.PI) / 180;
  const half = (r: readonly [number, number]) => [Math.sin(rad(r[0]) / 2), Math.sin(rad(r[1]) / 2)] as const;
  const inside = (x: number, r: readonly [number, number]) => x >= r[0] - 1e-9 && x <= r[1] + 1e-9;
  return inside(tw, [rad(rom.twist[0]), rad(rom.twist[1])]) && inside(a, half(rom.swing1)) && inside(b, half(rom.swing2));
}

function randomTurn(rng: Rng, max: number, out: quat): quat {
  const v = vec3.fromValues(2 * rng() - 1, 2 * rng() - 1, 2 * rng() - 1);
  vec3.normalize(v, v);
  return quat.setAxisAngle(out, v, rng() * max);
}

const TORSO_JOINTS = [Joint.spine1, Joint.spine2, Joint.spine3, Joint.neck, Joint.head, Joint.left_collar, Joint.right_collar] as const;

/** One case: the pose perturbed within the ranges (in place), or false where the pose itself is outside them. */
function perturb(local: Float64Array, rng: Rng, inRom: (local: Float64Array) => boolean): boolean {
  const q = quat.create();
  const d = quat.create();
  const get = (j: number) => quat.set(q, local[4 * j]!, local[4 * j + 1]!, local[4 * j + 2]!, local[4 * j + 3]!);
  const put = (j: number, r: quat) => {
    for (let k = 0; k < 4; k++) local[4 * j + k] = r[k]!;
  };
  for (const j of TORSO_JOINTS) if (!ballInRange(get(j), RANGE_OF_MOTION[j]!)) return false;
  if (!inRom(local)) return false;
  // The pelvis: any heading, tilted.
  const heading = quat.setAxisAngle(quat.create(), [0, 1, 0], 2 * Math.PI * rng());
  const tilt = randomTurn(rng, PELVIS_TILT, quat.create());
  put(0, quat.normalize(q, quat.multiply(q, quat.multiply(d, heading, tilt), get(0))));
  // Torso joints: a turn, halved until the joint is within its range (none after three tries).
  for (const j of TORSO_JOINTS) {
    randomTurn(rng, TORSO_TURN, d);
    for (let t = 0; t < 4; t++) {
      const r = quat.multiply(quat.create(), get(j), d);
      if (ballInRange(r, RANGE_OF_MOTION[j]!)) {
        put(j, r);
        break;
      }
      quat.slerp(d, quat.create(), d, 0.5);
    }
  }
  // Arm joints likewise, against the solver's ranges (eval's ROM check over the whole pose).
  for (const l of [0, 1]) {
    for (const j of LIMB_JOINTS[l]!) {
      randomTurn(rng, ARM_TURN, d);
      const keep = local.slice(4 * j, 4 * j + 4);
      for (let t = 0; t < 4; t++) {
        put(j, quat.multiply(quat.create(), get(j), d));
        if (inRom(local)) break;
        local.set(keep, 4 * j);
        quat.slerp(d, quat.create(), d, 0.5);
      }
    }
  }
  return true;
}

export async function runReachBench(o: { env: BenchEnv; samples?: number | undefined; seed?: number | undefined; fixture: (path: string) => Promise<Uint8Array>; asset: (path: string) => Promise<Uint8Array>; log: (l: string) => void }): Promise<ReachFigures> {
  const cases = o.samples ?? DEFAULT_CASES;
  const seed = o.seed ?? 11;
  const poses = decodePoses(new TextDecoder().decode(await o.fixture(REACH_FIXTURE)));
  const body = defaultBody();
  const model = await o.asset('models/manikin-s.onnx');
  const solver = o.env === 'node' ? { solver: new URL('../src/ik/wasm-ik.wasm', import.meta.url) } : {};
  const make = (reachAssist: ReachAssist) => createManikin({ model, body, reachAssist, ...solver });

  // The cases, built once: the head and wrist joints of each perturbed pose.
  const rng = rngFrom(seed);
  const checker = await make('torso');
  const inRom = (local: Float64Array) => romViolations(checker.solver, local, 1)[0] === 0;
  const pos = new Float64Array(3 * JOINT_COUNT);
  const rot = new Float64Array(4 * JOINT_COUNT);
  const zero = new Float64Array(3);
  const built: { dataset: string; content: string; head: Float64Array; headRot: Float64Array; wrists: Float64Array; wristRots: Float64Array }[] = [];
  let skipped = 0;
  for (let i = 0; built.length < cases; i++) {
    if (i > 4 * cases) throw new Error(`reach: only ${built.length} of ${cases} cases could be built from ${poses.length} poses`);
    const p = poses[i % poses.length]!;
    const local = p.local.slice();
    if (!perturb(local, rng, inRom)) {
      skipped++;
      continue;
    }
    forwardKinematics(body.offsets, zero, local, pos, rot);
    // Stand it on the floor: the lowest ankle at the ankle height.
    const low = Math.min(pos[3 * Joint.left_ankle + 1]!, pos[3 * Joint.right_ankle + 1]!);
    const lift = body.ankleHeight - low;
    const head = new Float64Array([pos[3 * Joint.head]!, pos[3 * Joint.head + 1]! + lift, pos[3 * Joint.head + 2]!]);
    const wrists = new Float64Array(6);
    const wristRots = new Float64Array(8);
    for (const [s, j] of [[0, Joint.left_wrist], [1, Joint.right_wrist]] as const) {
      for (let k = 0; k < 3; k++) wrists[3 * s + k] = pos[3 * j + k]! + (k === 1 ? lift : 0);
      wristRots.set(rot.subarray(4 * j, 4 * j + 4), 4 * s);
    }
    built.push({ dataset: p.dataset, content: p.content, head, headRot: rot.slice(4 * Joint.head, 4 * Joint.head + 4), wrists, wristRots });
  }
  await checker.dispose();
  o.log(`reach: ${cases} cases from ${poses.length} poses (${skipped} draws outside the ranges skipped)`);

  const run = async (reachAssist: ReachAssist, timed: boolean) => {
    const m: Manikin = await make(reachAssist);
    const headIn = { position: new Float64Array(3), orientation: new Float64Array(4), device: 'mocap-head' as const };
    const hands = [0, 1].map(() => ({ position: new Float64Array(3), orientation: new Float64Array(4), device: 'mocap-wrist' })) as unknown as [HandInput, HandInput];
    const frame = { time: 0, head: headIn, left: hands[0], right: hands[1] };
    const times = timed ? new Float64Array(cases * (MOVE_FRAMES + HOLD_FRAMES)) : null;
    let nt = 0;
    let t = 0;
    const misses = new Float64Array(cases);
    let rom = 0;
    const qa = quat.create();
    const qb = quat.create();
    const setQ = (dst: Float64Array, a: Float64Array, b: Float64Array, w: number) => {
      quat.set(qa, a[0]!, a[1]!, a[2]!, a[3]!);
      quat.set(qb, b[0]!, b[1]!, b[2]!, b[3]!);
      quat.slerp(qa, qa, qb, w);
      dst.set(qa);
    };
    for (let c = 0; c < cases; c++) {
      const from = built[Math.max(0, c - 1)]!;
      const to = built[c]!;
      for (let f = 0; f < MOVE_FRAMES + HOLD_FRAMES; f++) {
        const w = c === 0 ? 1 : Math.min(1, (f + 1) / MOVE_FRAMES);
        for (let k = 0; k < 3; k++) headIn.position[k] = from.head[k]! + (to.head[k]! - from.head[k]!) * w;
        setQ(headIn.orientation, from.headRot, to.headRot, w);
        for (let s = 0; s < 2; s++) {
          const hp = hands[s]!.position as Float64Array;
          for (let k = 0; k < 3; k++) hp[k] = from.wrists[3 * s + k]! + (to.wrists[3 * s + k]! - from.wrists[3 * s + k]!) * w;
          setQ(hands[s]!.orientation as Float64Array, from.wristRots.subarray(4 * s, 4 * s + 4), to.wristRots.subarray(4 * s, 4 * s + 4), w);
        }
        frame.time = t;
        t += 1 / RATE;
        const t0 = performance.now();
        m.update(frame);
        if (times) times[nt++] = performance.now() - t0;
        // The network step the frame queued runs before the next frame (as a display loop's idle time).
        await m.settle();
      }
      const wp = m.pose.worldPositions;
      let miss = 0;
      for (const [s, j] of [[0, Joint.left_wrist], [1, Joint.right_wrist]] as const) {
        miss = Math.max(miss, Math.hypot(wp[3 * j]! - to.wrists[3 * s]!, wp[3 * j + 1]! - to.wrists[3 * s + 1]!, wp[3 * j + 2]! - to.wrists[3 * s + 2]!));
      }
      misses[c] = miss;
      if (miss > ON_TARGET_M && reachAssist === 'torso') {
        const f = m.pose.limbFlags;
        o.log(`reach: case ${c} (${to.dataset} ${to.content}) misses by ${miss.toFixed(4)} m; arm flags ${f[0]}, ${f[1]}; hands ${m.pose.tracking.left}/${m.pose.tracking.right}`);
      }
      if (romViolations(m.solver, m.pose.localRotations, 1)[0] !== 0) rom++;
      if (c % 2000 === 1999) o.log(`reach (${reachAssist}): ${c + 1} of ${cases} cases`);
    }
    await m.dispose();
    return { misses, rom, times: times ? times.subarray(0, nt) : null };
  };

  const summary = (misses: Float64Array, which: (c: number) => boolean = () => true) => {
    let n = 0;
    let on = 0;
    let worst = 0;
    for (let c = 0; c < cases; c++) {
      if (!which(c)) continue;
      n++;
      if (misses[c]! <= ON_TARGET_M) on++;
      worst = Math.max(worst, misses[c]!);
    }
    return { cases: n, on_target_pct: n ? (100 * on) / n : 0, worst_miss_m: worst };
  };

  o.log('reach: the collars-only reach assist (before the torso bend)');
  const before = await run('collars', false);
  o.log('reach: the runtime default (torso bend, then collars)');
  const after = await run('torso', true);
  const all = summary(after.misses);
  const byDataset: ReachFigures['by_dataset'] = {};
  for (const name of new Set(built.map((b) => b.dataset))) byDataset[name] = summary(after.misses, (c) => built[c]!.dataset === name);
  const sorted = after.times!;
  const b = summary(before.misses);
  return {
    cases,
    on_target_pct: all.on_target_pct,
    worst_miss_m: all.worst_miss_m,
    rom_violation_pct: (100 * after.rom) / cases,
    median_ms: percentile(sorted, 50),
    p99_ms: percentile(sorted, 99),
    collars_only_on_target_pct: b.on_target_pct,
    collars_only_worst_miss_m: b.worst_miss_m,
    by_dataset: byDataset,
    poses: poses.length,
    seed,
  };
}
