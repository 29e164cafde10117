/**
 * Soak: a simulated headset session at 90 Hz through the whole pipeline (Manikin.update, the
 * live manikin-s), streaming the bundled sample tracks end to end, with faults thrown at it on a
 * seeded schedule (one at a time, 3-12 s of normal tracking between them):
 *
 * - hand-lost (one hand, 0.1-10 s), hands-lost (both), head-lost (0.1-5 s);
 * - device-switch: a hand reported as a controller's grip or a tracked hand's wrist (its true
 *   device pose for the same wrist) for 1-10 s, then back;
 * - teleport (3-20 m and a turn) and recentre (a turn about the head): from then on;
 * - nan-pose (a NaN in a position or orientation), absurd-pose (a tracker 1e6 m away), 1-3 frames;
 * - time-repeat (2-5 frames with the last time), time-backwards (one frame 0.5 s back),
 *   tab-hidden (30 s with no frames);
 * - burst-10hz and burst-240hz (frames at 10 Hz or 240 Hz for 2 s).
 *
 * Figures: frames, faults, heap growth (used heap after a collection, after the first simulated
 * minute, a warm-up, and at the end), invalid poses outside faults (a pose that is not finite, not valid,
 * a joint over 3 m from the head, or a good frame refused), the longest recovery (from a fault's
 * end until the frame is accepted, both hands 'tracked' and both wrists within 1 cm of where the
 * trackers put them), and the update's step time p99 in the first and the last slice (10
 * simulated minutes each; halves for a session under 20 minutes; the warm-up minute left out). Each network step is run
 * before the next display frame (as on a device fast enough for the live model).
 */
import { quat, vec3 } from 'gl-matrix';
import { handOffset } from '../src/runtime/devices.js';
import { createManikin, type HandInput, type Manikin, type ManikinPose, type TrackerFrame } from '../src/runtime/manikin.js';
import { JOINT_COUNT, Joint } from '../src/body/skeleton.js';
import { parseTrack, type Track } from '../src/tracks/track-format.js';
import { TrackPlayer, TrackSample } from '../src/tracks/track-player.js';
import { trackBody } from '../src/tracks/track-frames.js';
import { percentile } from './harness.js';
import { rngFrom, type BenchEnv } from './ik.js';

export interface SoakFigures {
  minutes: number;
  frames: number;
  faults: number;
  faults_by_kind: Record<string, number>;
  heap_growth_bytes: number;
  heap_start_bytes: number;
  heap_end_bytes: number;
  invalid_outside_faults: number;
  max_recovery_s: number;
  max_recovery_fault: string;
  p99_ms_first_slice: number;
  p99_ms_last_slice: number;
  slice_minutes: number;
  seed: number;
  tracks: string[];
  env: BenchEnv;
}

const TRACKS = ['dataset-1_walk_active_001', 'dataset-2_wave-both-hands_active_007', '02_06', 'dataset-1_run_happy_001', '09_01', 'dataset-2_raise-up-both-hands_active_003', '02_03'];
const RATE = 90;
const WARMUP_FRAMES = RATE * 60;
const KINDS = ['hand-lost', 'hands-lost', 'head-lost', 'device-switch', 'teleport', 'recentre', 'nan-pose', 'absurd-pose', 'time-repeat', 'time-backwards', 'tab-hidden', 'burst-10hz', 'burst-240hz'] as const;
type Kind = (typeof KINDS)[number];

interface Fault {
  kind: Kind;
  start: number;
  end: number;
  side: 'left' | 'right';
  device: 'controller' | 'hand';
  /** time-repeat: frames with the same time. */
  count: number;
  /** teleport, recentre: the turn (radians) and the move (m). */
  turn: number;
  move: [number, number, number];
}

function schedule(seconds: number, seed: number): Fault[] {
  const r = rngFrom(seed); // the same schedule in Node and Chromium
  const between = (a: number, b: number) => a + (b - a) * r();
  const out: Fault[] = [];
  let t = 5;
  while (true) {
    t += between(3, 12);
    const kind = KINDS[Math.floor(r() * KINDS.length)]!;
    const length =
      kind === 'hand-lost' || kind === 'hands-lost' ? between(0.1, 10)
      : kind === 'head-lost' ? between(0.1, 5)
      : kind === 'device-switch' ? between(1, 10)
      : kind === 'burst-10hz' || kind === 'burst-240hz' ? 2
      : kind === 'tab-hidden' ? 30
      : kind === 'nan-pose' || kind === 'absurd-pose' || kind === 'time-repeat' ? 0.04
      : 0;
    if (t + length > seconds - 2) break;
    const far = kind === 'teleport' ? between(3, 20) : 0;
    const heading = r() * 2 * Math.PI;
    out.push({
      kind, start: t, end: t + length, side: r() < 0.5 ? 'left' : 'right', device: r() < 0.5 ? 'controller' : 'hand', count: 2 + Math.floor(r() * 4),
      turn: between(-Math.PI, Math.PI), move: [far * Math.cos(heading), 0, far * Math.sin(heading)],
    });
    t += length;
  }
  return out;
}

/**
 * What is wrong with a valid pose no body could take, or null: a value that is not finite, or a
 * joint over 3 m from the head (the soak's and the update fuzzer's check).
 */
export function absurdPose(p: ManikinPose): string | null {
  for (const a of [p.worldPositions, p.localRotations, p.rootPosition, p.rootRotation]) for (const x of a) if (!Number.isFinite(x)) return `a pose value is ${x}`;
  const h = 3 * Joint.head;
  const w = p.worldPositions;
  for (let j = 0; j < JOINT_COUNT; j++) {
    const d = Math.hypot(w[3 * j]! - w[h]!, w[3 * j + 1]! - w[h + 1]!, w[3 * j + 2]! - w[h + 2]!);
    if (d > 3) return `joint ${j} is ${d.toFixed(2)} m from the head`;
  }
  return null;
}

/** The used heap after a full collection (Node: the inspector; Chromium: bench/run.ts's DevTools session). */
declare global {
  interface Window {
    __benchHeapAfterGc?: () => Promise<number>;
  }
}
async function heapAfterGc(env: BenchEnv): Promise<number> {
  if (env === 'chromium') {
    if (typeof window === 'undefined' || !window.__benchHeapAfterGc) return Number.NaN;
    return window.__benchHeapAfterGc();
  }
  const { Session } = await import('node:inspector/promises');
  const s = new Session();
  s.connect();
  await s.post('HeapProfiler.collectGarbage');
  const { usedSize } = (await s.post('Runtime.getHeapUsage')) as unknown as { usedSize: number };
  s.disconnect();
  return usedSize;
}

export async function runSoakBench(o: { env: BenchEnv; minutes?: number | undefined; seed?: number | undefined; asset: (path: string) => Promise<Uint8Array>; log: (l: string) => void }): Promise<SoakFigures> {
  const minutes = o.minutes ?? 10;
  const seed = o.seed ?? 7;
  const seconds = minutes * 60;
  const tracks: Track[] = [];
  for (const name of TRACKS) tracks.push(parseTrack(new TextDecoder().decode(await o.asset(`tracks/${name}.track.json`))));
  const m: Manikin = await createManikin({ model: await o.asset('models/manikin-s.onnx'), body: trackBody(tracks[0]!), ...(o.env === 'node' ? { solver: new URL('../src/ik/wasm-ik.wasm', import.meta.url) } : {}) });
  const faults = schedule(seconds, seed);
  const byKind: Record<string, number> = {};
  for (const f of faults) byKind[f.kind] = (byKind[f.kind] ?? 0) + 1;

  // The world transform teleports and recentres build up: p' = R p + T.
  const worldRot = quat.create();
  const worldPos = vec3.create();
  const sample = new TrackSample();
  const head = { position: new Float64Array(3), orientation: new Float64Array(4), device: 'mocap-head' as const };
  const hands = { left: { position: new Float64Array(3), orientation: new Float64Array(4), device: 'mocap-wrist' } as HandInput, right: { position: new Float64Array(3), orientation: new Float64Array(4), device: 'mocap-wrist' } as HandInput };
  /** Where the wrists must be (the mocap wrists moved by the world transform). */
  const wrist = { left: new Float64Array(3), right: new Float64Array(3) };
  const q = quat.create();
  const v = vec3.create();
  const place = (pos: Float64Array, rot: Float64Array, outPos: Float64Array, outRot: Float64Array) => {
    vec3.transformQuat(v, pos as unknown as vec3, worldRot);
    vec3.add(v, v, worldPos);
    outPos.set(v as unknown as Float64Array);
    quat.multiply(q, worldRot, rot as unknown as quat);
    outRot.set(q as unknown as Float64Array);
  };
  /** A device's pose for the joint pose (jp, jq): the inverse of applyOffset. */
  const devicePose = (jp: Float64Array, jq: Float64Array, side: 'left' | 'right', device: 'controller' | 'hand', outPos: Float64Array, outRot: Float64Array) => {
    const off = handOffset(device, side);
    const inv = quat.invert(quat.create(), off.rotation as unknown as quat);
    const qd = quat.multiply(quat.create(), jq as unknown as quat, inv);
    const d = vec3.transformQuat(vec3.create(), off.position as unknown as vec3, qd);
    outPos.set([jp[0]! - d[0]!, jp[1]! - d[1]!, jp[2]! - d[2]!]);
    outRot.set(qd as unknown as Float64Array);
  };

  const sliceSeconds = minutes >= 20 ? 600 : seconds / 2;
  const slices = Math.ceil(seconds / sliceSeconds);
  const steps = Array.from({ length: slices }, () => new Float64Array(Math.ceil(sliceSeconds * 240) + 16));
  const stepCounts = new Int32Array(slices);

  let track = 0;
  let player = new TrackPlayer(tracks[0]!);
  m.setBody(trackBody(tracks[0]!));
  let trackStart = 0;
  let t = 0;
  let lastSent = Number.NaN;
  let frames = 0;
  let invalid = 0;
  let firstInvalid = '';
  let fi = 0; // the next fault
  let active: Fault | null = null;
  let repeatLeft = 0;
  let recovering: Fault | null = null;
  let maxRecovery = 0;
  let maxRecoveryFault = '';
  let heapStart = Number.NaN;

  while (t < seconds) {
    // Faults start and end on the simulated clock.
    if (active && t >= active.end) {
      recovering = active;
      active = null;
    }
    if (!active && fi < faults.length && t >= faults[fi]!.start) {
      active = faults[fi++]!;
      recovering = null;
      repeatLeft = active.count;
      if (active.kind === 'teleport' || active.kind === 'recentre') {
        // A turn about the head (p' = turn (p - h) + h on the world transform), and for a
        // teleport a move as well.
        const turn = quat.setAxisAngle(quat.create(), [0, 1, 0], active.turn);
        const h = vec3.clone(head.position as unknown as vec3);
        quat.multiply(worldRot, turn, worldRot);
        vec3.transformQuat(worldPos, vec3.sub(worldPos, worldPos, h), turn);
        vec3.add(worldPos, worldPos, h);
        vec3.add(worldPos, worldPos, active.move);
        recovering = active;
        active = null;
      } else if (active.kind === 'tab-hidden') {
        t = active.end;
        recovering = active;
        active = null;
      }
    }
    // The track clock: the tracks one after another, end to end.
    let tt = t - trackStart;
    if (tt > player.duration) {
      track = (track + 1) % tracks.length;
      player = new TrackPlayer(tracks[track]!);
      m.setBody(trackBody(tracks[track]!));
      trackStart = t;
      tt = 0;
    }
    player.sample(sample, player.start + tt);
    place(sample.positions.head, sample.rotations.head, head.position, head.orientation);
    for (const side of ['left', 'right'] as const) {
      place(sample.positions[side], sample.rotations[side], wrist[side], hands[side].orientation as Float64Array);
      (hands[side].position as Float64Array).set(wrist[side]);
      hands[side].device = 'mocap-wrist';
    }
    const frame: TrackerFrame = { time: t, head, left: hands.left, right: hands.right };
    const kind = active?.kind;
    if (kind === 'hand-lost') frame[active!.side] = null;
    else if (kind === 'hands-lost') frame.left = frame.right = null;
    else if (kind === 'head-lost') frame.head = null;
    else if (kind === 'device-switch') {
      const h = hands[active!.side];
      devicePose(wrist[active!.side], h.orientation as Float64Array, active!.side, active!.device, h.position as Float64Array, h.orientation as Float64Array);
      h.device = active!.device;
    } else if (kind === 'nan-pose') frame.head = { ...head, position: [head.position[0]!, Number.NaN, head.position[2]!] };
    else if (kind === 'absurd-pose') frame.right = { ...hands.right, position: [1e6, 1, 0] };
    else if (kind === 'time-repeat' && repeatLeft > 0 && lastSent === lastSent) {
      frame.time = lastSent;
      repeatLeft--;
    } else if (kind === 'time-backwards') frame.time = lastSent - 0.5;

    const t0 = performance.now();
    const pose = m.update(frame);
    const ms = performance.now() - t0;
    await m.scheduler.settle();
    frames++;
    // After a warm-up minute (compiled code, caches): the heap's start and the step times.
    if (frames === WARMUP_FRAMES) heapStart = await heapAfterGc(o.env);
    const slice = Math.min(slices - 1, Math.floor(t / sliceSeconds));
    if (frames > WARMUP_FRAMES && stepCounts[slice]! < steps[slice]!.length) steps[slice]![stepCounts[slice]!++] = ms;
    if (frame.time === frame.time) lastSent = Math.max(lastSent === lastSent ? lastSent : -Infinity, frame.time);

    // Checks.
    const inFault = active !== null;
    let bad = pose.valid ? absurdPose(pose) : frames > 1 ? 'no valid pose' : null;
    if (!inFault && !pose.accepted && !bad) bad = `a good frame was refused: ${pose.reason}`;
    if (bad && !inFault) {
      invalid++;
      if (!firstInvalid) firstInvalid = `t ${t.toFixed(2)} s: ${bad}`;
    }
    if (recovering && !inFault) {
      const near = (s: 'left' | 'right', j: number) => Math.hypot(pose.worldPositions[3 * j]! - wrist[s][0]!, pose.worldPositions[3 * j + 1]! - wrist[s][1]!, pose.worldPositions[3 * j + 2]! - wrist[s][2]!) <= 0.01;
      if (pose.accepted && pose.tracking.left === 'tracked' && pose.tracking.right === 'tracked' && near('left', Joint.left_wrist) && near('right', Joint.right_wrist)) {
        const took = Math.max(0, t - recovering.end);
        if (took > maxRecovery) {
          maxRecovery = took;
          maxRecoveryFault = `${recovering.kind} ending at ${recovering.end.toFixed(1)} s`;
        }
        recovering = null;
      }
    }
    const dt = kind === 'burst-10hz' ? 0.1 : kind === 'burst-240hz' ? 1 / 240 : 1 / RATE;
    t += dt;
    if (frames % (RATE * 60) === 0) o.log(`soak: ${(t / 60).toFixed(1)} of ${minutes} simulated minutes`);
  }
  await m.scheduler.settle();
  const heapEnd = await heapAfterGc(o.env);
  await m.dispose();
  if (firstInvalid) o.log(`soak: first invalid pose outside a fault: ${firstInvalid}`);
  return {
    minutes,
    frames,
    faults: faults.length,
    faults_by_kind: byKind,
    heap_growth_bytes: Math.round(heapEnd - heapStart),
    heap_start_bytes: heapStart,
    heap_end_bytes: heapEnd,
    invalid_outside_faults: invalid,
    max_recovery_s: Math.round(maxRecovery * 1000) / 1000,
    max_recovery_fault: maxRecoveryFault,
    p99_ms_first_slice: percentile(steps[0]!.subarray(0, stepCounts[0]), 99),
    p99_ms_last_slice: percentile(steps[slices - 1]!.subarray(0, stepCounts[slices - 1]), 99),
    slice_minutes: sliceSeconds / 60,
    seed,
    tracks: TRACKS,
    env: o.env,
  };
}
