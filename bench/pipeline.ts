/**
 * The pipeline benchmark: the network step (onnxruntime-web, wasm, one thread), the display
 * update (tracker poses in, limbs solved, the avatar posed), its allocations in steady state,
 * and the offline solve's throughput. Env-agnostic: run by bench/run.ts in Node and in Chromium.
 *
 * - network_step_ms: `NetworkModel.step` (one streaming step, awaited), over a sample track's
 *   frames at the model's rate, looped.
 * - display_update_ms: `Manikin.update(frame, { network: false })` + `ManikinAvatar.applyPose` +
 *   the avatar's `updateMatrixWorld`, for a 90 Hz stream resampled from the track (the limbs solved
 *   from the freshest tracker poses and the network outputs at hand). The 30 Hz network steps a
 *   live stream starts on a third of the frames are measured apart: `update_with_network_ms_*`
 *   (main-thread cost of a frame that starts a step, without proxy mode).
 * - allocated_bytes_per_frame: bytes allocated on the JS heap per display update in steady state:
 *   the V8 sampling heap profiler's estimate (a sample every 64 bytes on average, objects a
 *   collection freed included) over 10,000 frames, after 5,000 unmeasured ones, in the last of
 *   three profiling sessions one after the other (`allocated_bytes_per_frame_sessions`: the first
 *   also counts the recompilation that starting the profiler causes, and code V8 is still
 *   optimising can box numbers into the second); in Node through the inspector, in Chromium through a DevTools
 *   session bench/run.ts opens on the page; `allocation_sites` names the top three stacks.
 * - lost_hand_*: the same count with the left hand lost 2 s in every 5 (held, eased, relaxed,
 *   recovered).
 * - five_point_*: the display update p50 and the same allocation count for five-point mode
 *   (manikin-5p, FivePointFrame input streamed the same way from the track's head, wrist and feet
 *   joints, the left ankle and right wrist lost 2 s in every 5: held, eased, relaxed, recovered),
 *   `five_point_allocation_sites` its top three stacks.
 * - offline_frames_per_s: `Manikin.solveFrames` over the sample tracks with manikin-s (what
 *   `manikin solve --model manikin-s` runs).
 * - offline_l_*: the offline model (manikin-l, what `manikin solve` runs by default) on a
 *   60-second track at 30 fps (the walk track played forwards and back): `offline_l_frames_per_s`
 *   its `solveFrames` throughput, `offline_l_60s_ready_s` the time from the dropped file's text
 *   to a track ready to play in the demo (parse, then the demo's three solves: manikin-l, direct
 *   and the heuristic rig), medians of three runs.
 */
import { ManikinAvatar } from '../src/avatar/manikin-avatar.js';
import { heuristicMotion } from '../src/baselines/heuristic.js';
import { LimbSolver } from '../src/ik/limb-solver.js';
import { createManikin, type TrackerFrame } from '../src/runtime/manikin.js';
import { asset } from './assets.js';
import { parseTrack, stringifyTrack, type Track } from '../src/tracks/track-format.js';
import { trackBody, trackFrames } from '../src/tracks/track-frames.js';
import { countDisplayAllocations, fivePointStream, pingPongFrame, streamFrames } from './display-allocations.js';
import { median, percentile } from './harness.js';
import type { BenchEnv } from './ik.js';

const NO_NETWORK = Object.freeze({ network: false });

export interface PipelineFigures {
  env: BenchEnv;
  network_step_ms_p50: number;
  network_step_ms_p99: number;
  display_update_ms_p50: number;
  display_update_ms_p99: number;
  allocated_bytes_per_frame: number;
  /** The same over the first profiling session (which includes the recompilation its start causes). */
  allocated_bytes_per_frame_first_session: number;
  /** Each profiling session's figure, in order (the last is allocated_bytes_per_frame). */
  allocated_bytes_per_frame_sessions: number[];
  /** Five-point mode (manikin-5p): the display update p50 and the same allocation count. */
  five_point_display_update_ms_p50: number;
  five_point_allocated_bytes_per_frame: number;
  five_point_allocated_bytes_per_frame_sessions: number[];
  offline_frames_per_s: number;
  offline_l_frames_per_s: number;
  offline_l_60s_ready_s: number;
  offline_l_model: string;
  update_with_network_ms_p50: number;
  update_with_network_ms_p99: number;
  allocation_sites: string[];
  five_point_allocation_sites: string[];
  lost_hand_allocated_bytes_per_frame: number;
  lost_hand_allocated_bytes_per_frame_sessions: number[];
  lost_hand_allocation_sites: string[];
  model: string;
  model_parameters_note: string;
}

export async function runPipelineBench(o: { env: BenchEnv; samples?: number | undefined; log: (l: string) => void }): Promise<PipelineFigures> {
  const env = o.env;
  const track = parseTrack(new TextDecoder().decode(await asset(env, 'tracks/dataset-1_walk_active_001.track.json')));
  const cmu = parseTrack(new TextDecoder().decode(await asset(env, 'tracks/02_01.track.json')));
  const model = await asset(env, 'models/manikin-s.onnx');
  const m = await createManikin({ model, body: trackBody(track), ...(env === 'node' ? { solver: new URL('../src/ik/wasm-ik.wasm', import.meta.url) } : {}) });
  const avatar = await ManikinAvatar.load((await asset(env, 'avatar/manikin-avatar.glb')).slice().buffer as ArrayBuffer);
  avatar.setBody(m.body);

  // 1. The network step.
  o.log('bench: pipeline: network step');
  const frames30 = trackFrames(track);
  const pos = new Float32Array(9), rot = new Float32Array(12), ppos = new Float32Array(9), prot = new Float32Array(12);
  const fill = (f: TrackerFrame, p: Float32Array, r: Float32Array) => {
    p.set(f.head!.position as number[], 0); p.set(f.left!.position as number[], 3); p.set(f.right!.position as number[], 6);
    r.set(f.head!.orientation as number[], 0); r.set(f.left!.orientation as number[], 4); r.set(f.right!.orientation as number[], 8);
  };
  const { NetworkOutput } = await import('../src/runtime/network-model.js');
  const out = new NetworkOutput();
  const steps = o.samples ?? 1000;
  const stepMs: number[] = [];
  for (let i = 0; i < steps + 100; i++) {
    const f = frames30[i % frames30.length]!;
    const g = frames30[Math.max(0, (i % frames30.length) - 1)]!;
    fill(f, pos, rot);
    fill(g, ppos, prot);
    const t = performance.now();
    await m.network.step(pos, rot, ppos, prot, m.scale, out);
    if (i >= 100) stepMs.push(performance.now() - t);
  }
  m.network.reset();

  // 2. The display update, 90 Hz.
  o.log('bench: pipeline: display update');
  const n = 10_000;
  const WARM = 5000;
  const SESSIONS = 3;
  const stream = streamFrames(track, 90, SESSIONS * n + WARM);
  const warm = streamFrames(track, 90, 900);
  for (let i = 0; i < warm.count; i++) {
    const f = warm.frame(i);
    await m.updateAsync(f);
    avatar.applyPose(m.pose);
    avatar.updateMatrixWorld(true);
  }
  // With the network: frames that start a step (a third of them) measured apart.
  m.reset();
  const withNet: number[] = [];
  for (let i = 0; i < 900; i++) {
    const f = stream.frame(i);
    const t = performance.now();
    m.update(f);
    avatar.applyPose(m.pose);
    avatar.updateMatrixWorld(true);
    withNet.push(performance.now() - t);
    await m.settle();
  }
  const displayMs: number[] = [];
  for (let i = 900; i < 3900; i++) {
    const f = stream.frame(i);
    const t = performance.now();
    m.update(f, NO_NETWORK);
    avatar.applyPose(m.pose);
    avatar.updateMatrixWorld(true);
    displayMs.push(performance.now() - t);
  }

  // 3. The five-point display update (manikin-5p; FivePointFrame input, the same track's head,
  // wrist and ankle joints).
  o.log('bench: pipeline: five-point display update');
  const m5 = await createManikin({ mode: 'five-point', model: await asset(env, 'models/manikin-5p.onnx'), body: trackBody(track), ...(env === 'node' ? { solver: new URL('../src/ik/wasm-ik.wasm', import.meta.url) } : {}) });
  const five = fivePointStream(track, 90);
  for (let i = 0; i < 300; i++) await m5.updateAsync(five.frame(i));
  const fiveMs: number[] = [];
  for (let i = 300; i < 3300; i++) {
    const t = performance.now();
    m5.update(five.frame(i), NO_NETWORK);
    avatar.applyPose(m5.pose);
    avatar.updateMatrixWorld(true);
    fiveMs.push(performance.now() - t);
  }

  // 3a. Allocations of the display update, three-point (hands tracked; a hand lost) and five-point.
  o.log('bench: pipeline: allocations');
  const alloc = await countDisplayAllocations({ env, three: m, five: m5, avatar, track, log: o.log });
  const counted = alloc.tracked;
  const countedLost = alloc.lostHand;
  const countedFive = alloc.fivePoint;
  await m5.dispose();

  // 4. Offline solve throughput.
  o.log('bench: pipeline: offline solve');
  let frames = 0;
  const t0 = performance.now();
  for (let rep = 0; rep < 3; rep++) {
    for (const tr of [track, cmu]) {
      m.setBody(trackBody(tr));
      const solved = await m.solveFrames(trackFrames(tr));
      frames += solved.frames;
    }
  }
  const offline = frames / ((performance.now() - t0) / 1000);
  const info = m.network.info;
  await m.dispose();

  // 5. The offline model on a 60-second track: throughput, and ready to play in the demo.
  o.log('bench: pipeline: offline manikin-l, a 60 s track');
  const solverSource = env === 'node' ? { solver: new URL('../src/ik/wasm-ik.wasm', import.meta.url) } : {};
  const ml = await createManikin({ model: await asset(env, 'models/manikin-l.onnx'), outputTiming: 'latest', ...solverSource });
  const md = await createManikin({ model: await asset(env, 'models/direct.onnx'), outputTiming: 'latest', ...solverSource });
  const rig = await LimbSolver.load(solverSource.solver);
  const longText = stringifyTrack(pingPong(track, 60 * 30));
  await ml.solveFrames(trackFrames(track)); // warm
  const solveS: number[] = [];
  const readyS: number[] = [];
  let longFrames = 0;
  for (let rep = 0; rep < 3; rep++) {
    const t1 = performance.now();
    const long = parseTrack(longText);
    const body = trackBody(long);
    const lf = trackFrames(long);
    ml.setBody(body);
    const t2 = performance.now();
    const solved = await ml.solveFrames(lf);
    solveS.push((performance.now() - t2) / 1000);
    longFrames = solved.frames;
    md.setBody(body);
    await md.solveFrames(lf);
    heuristicMotion(rig, body, lf, 'hold', 'three-point');
    readyS.push((performance.now() - t1) / 1000);
  }
  const lInfo = ml.network.info;
  await ml.dispose();
  await md.dispose();
  rig.dispose();
  return {
    env,
    network_step_ms_p50: median(stepMs),
    network_step_ms_p99: percentile(stepMs, 99),
    display_update_ms_p50: median(displayMs),
    display_update_ms_p99: percentile(displayMs, 99),
    allocated_bytes_per_frame: counted.allocated,
    allocated_bytes_per_frame_first_session: counted.sessions[0] ?? counted.allocated,
    allocated_bytes_per_frame_sessions: counted.sessions,
    five_point_display_update_ms_p50: median(fiveMs),
    five_point_allocated_bytes_per_frame: countedFive.allocated,
    five_point_allocated_bytes_per_frame_sessions: countedFive.sessions,
    offline_frames_per_s: offline,
    offline_l_frames_per_s: longFrames / median(solveS),
    offline_l_60s_ready_s: median(readyS),
    offline_l_model: `${lInfo.name} (${lInfo.kind}, windows of ${lInfo.window} frames, ${lInfo.overlap} shared)`,
    update_with_network_ms_p50: median(withNet),
    update_with_network_ms_p99: percentile(withNet, 99),
    allocation_sites: counted.sites,
    five_point_allocation_sites: countedFive.sites,
    lost_hand_allocated_bytes_per_frame: countedLost.allocated,
    lost_hand_allocated_bytes_per_frame_sessions: countedLost.sessions,
    lost_hand_allocation_sites: countedLost.sites,
    model: info.name,
    model_parameters_note: `${info.kind}, GRU ${info.layers} x ${info.hidden}, ${info.fps} Hz`,
  };
}

/** `frames` frames at 30 fps of `track` played forwards and back (a long track from a short one; no ground truth). */
function pingPong(track: Track, frames: number): Track {
  const pick = (a: readonly number[], size: number) => Array.from({ length: frames * size }, (_, j) => a[size * pingPongFrame(Math.floor(j / size), track.frames) + (j % size)]!);
  const tracker = <T extends { positions: number[]; rotations: number[]; valid?: boolean[] }>(t: T): T => {
    const { valid: _valid, ...rest } = t;
    void _valid;
    return { ...rest, positions: pick(t.positions, 3), rotations: pick(t.rotations, 4) } as T;
  };
  const { groundTruth: _gt, feet: _feet, pelvis: _pelvis, ...rest } = track;
  void _gt, _feet, _pelvis;
  return { ...rest, frames, fps: 30, times: Array.from({ length: frames }, (_, i) => i / 30), head: tracker(track.head), left: tracker(track.left), right: tracker(track.right) };
}
