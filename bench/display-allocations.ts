/**
 * Allocations of the display update (`Manikin.update(frame, { network: false })`, then the avatar
 * posed), counted by V8's sampling heap profiler in steady state: the pipeline bench's figures
 * (bench/pipeline.ts) and the test that fails when the display update allocates again
 * (tests/display-allocations.test.ts, through bench/display-allocations-node.ts). Env-agnostic:
 * Node through the inspector, Chromium through bench/run.ts's DevTools session.
 */
import type { ManikinAvatar } from '../src/avatar/manikin-avatar.js';
import type { FivePointFrame, Manikin, TrackerFrame } from '../src/runtime/manikin.js';
import type { Track } from '../src/tracks/track-format.js';
import { TrackPlayer, TrackSample } from '../src/tracks/track-player.js';
import type { BenchEnv } from './ik.js';

const NO_NETWORK = Object.freeze({ network: false });
/** Frames run with the network (awaited) before a count, so that the pipeline has outputs. */
const PRIME = 300;

interface SampleNode {
  callFrame: { functionName: string; url: string; lineNumber: number };
  selfSize: number;
  children: SampleNode[];
}

type Sampling = (cmd: 'start' | 'stop') => Promise<unknown>;
declare global {
  interface Window {
    /** Set by bench/run.ts in Chromium: the page's heap sampling through the DevTools protocol. */
    __benchHeapSampling?: Sampling;
  }
}

/**
 * Start/stop of the V8 sampling heap profiler, including objects collected meanwhile (Node: the
 * inspector; Chromium: bench/run.ts's DevTools session, exposed to the page); null without one.
 */
function samplingSession(env: BenchEnv): Sampling | null {
  if (env === 'chromium') return typeof window !== 'undefined' && window.__benchHeapSampling ? window.__benchHeapSampling : null;
  let session: import('node:inspector/promises').Session | null = null;
  return async (cmd) => {
    if (cmd === 'start') {
      const { Session } = await import('node:inspector/promises');
      session = new Session();
      session.connect();
      await session.post('HeapProfiler.startSampling', SAMPLING);
      return null;
    }
    const { profile } = (await session!.post('HeapProfiler.stopSampling')) as unknown as { profile: { head: SampleNode } };
    session!.disconnect();
    return profile.head;
  };
}
export const SAMPLING = { samplingInterval: 64, includeObjectsCollectedByMajorGC: true, includeObjectsCollectedByMinorGC: true } as const;

function heapUsed(env: BenchEnv): number {
  if (env === 'node') return process.memoryUsage().heapUsed;
  const m = (performance as unknown as { memory?: { usedJSHeapSize: number } }).memory;
  return m ? m.usedJSHeapSize : Number.NaN;
}

/**
 * A 90 Hz stream resampled from a track, delivered as WebXR input is (`XRFrameReader`): one
 * frame object, its tracker poses in Float64Arrays overwritten for each frame (`frame(i)`), the
 * poses themselves precomputed. (A fresh object per frame would charge the runtime for the first
 * read of every new object, which a live session never pays.)
 */
export function streamFrames(track: Track, rate: number, count: number): { count: number; frame(i: number): TrackerFrame } {
  const player = new TrackPlayer(track);
  const s = new TrackSample();
  const t0 = track.times[0]!;
  const dur = track.times[track.frames - 1]! - t0;
  const poses = new Float64Array(21 * count);
  const keys = ['head', 'left', 'right'] as const;
  for (let i = 0; i < count; i++) {
    // Back and forth over the track (ping-pong), so the stream never jumps (a jump would reset).
    const u = (i / rate) % (2 * dur);
    const tt = t0 + (u <= dur ? u : 2 * dur - u);
    player.sample(s, tt);
    keys.forEach((k, j) => {
      poses.set(s.positions[k].subarray(0, 3), 21 * i + 7 * j);
      poses.set(s.rotations[k].subarray(0, 4), 21 * i + 7 * j + 3);
    });
  }
  const pose = (k: (typeof keys)[number]) => ({ position: new Float64Array(3), orientation: new Float64Array([0, 0, 0, 1]), device: track[k].device }) as never;
  const f: TrackerFrame = { time: 0, head: pose('head'), left: pose('left'), right: pose('right') };
  const trackers = [f.head!, f.left!, f.right!];
  return {
    count,
    frame(i: number): TrackerFrame {
      f.time = i / rate;
      for (let j = 0; j < 3; j++) {
        const p = trackers[j]!.position as Float64Array;
        const q = trackers[j]!.orientation as Float64Array;
        const o = 21 * i + 7 * j;
        p[0] = poses[o]!;
        p[1] = poses[o + 1]!;
        p[2] = poses[o + 2]!;
        q[0] = poses[o + 3]!;
        q[1] = poses[o + 4]!;
        q[2] = poses[o + 5]!;
        q[3] = poses[o + 6]!;
      }
      return f;
    },
  };
}

/**
 * Bytes `loop(from, to)` allocates per frame over `n` frames in steady state: WARM frames
 * unmeasured, then `count` sampling-profiler sessions of n frames one after the other (the last
 * is the figure; all are returned). Counted are the samples whose stack holds `loop` itself (by
 * its function name), not the page's rendering between the profiler's calls. Without a profiler
 * (a browser without the bench's DevTools session): the heap's growth.
 */
export async function countAllocations(env: BenchEnv, loop: (from: number, to: number) => void, warm: number, n: number, count: number, log: (l: string) => void): Promise<{ allocated: number; sessions: number[]; sites: string[] }> {
  loop(0, warm);
  const sampling = samplingSession(env);
  if (!sampling) {
    const before = heapUsed(env);
    loop(warm, warm + n);
    return { allocated: Math.max(0, (heapUsed(env) - before) / n), sessions: [], sites: [] };
  }
  const name = `${loop.name} `;
  const session = async (from: number, to: number) => {
    await sampling('start');
    loop(from, to);
    const profile = (await sampling('stop')) as SampleNode;
    const found: [number, string][] = [];
    const walk = (node: SampleNode, stack: string[]) => {
      const here = [...stack, `${node.callFrame.functionName || '(anonymous)'} ${node.callFrame.url.split('/').pop()}:${node.callFrame.lineNumber + 1}`];
      if (node.selfSize > 0 && here.some((f) => f.startsWith(name))) found.push([node.selfSize, here.slice(-3).join(' < ')]);
      for (const c of node.children) walk(c, here);
    };
    walk(profile, []);
    return found;
  };
  const bytes = (f: [number, string][]) => f.reduce((a, [b]) => a + b, 0);
  const found: [number, string][][] = [];
  for (let k = 0; k < count; k++) {
    const f = await session(warm + k * n, warm + (k + 1) * n);
    found.push(f);
    const top = [...f].sort((a, b) => b[0] - a[0]).slice(0, 2).map(([b, st]) => `${b} B: ${st}`);
    log(`bench: pipeline: ${loop.name}: profiling session ${k + 1}: ${(bytes(f) / n).toFixed(4)} B/frame ${top.join('; ')}`);
  }
  const sessions = found.map((f) => bytes(f) / n);
  const sites = found[count - 1]!.sort((a, b) => b[0] - a[0]).slice(0, 3).map(([b, st]) => `${b} B: ${st}`);
  return { allocated: sessions[count - 1]!, sessions, sites };
}

/** Frame `i` of a track of `frames` frames played forwards and back (0, 1, .., n-1, n-2, .., 1, 0, 1, ..): a stream that never jumps. */
export function pingPongFrame(i: number, frames: number): number {
  const k = i % (2 * frames - 2);
  return k < frames ? k : 2 * frames - 2 - k;
}

/**
 * Five-point frames at `rate` from a track's head, wrist and feet joints: one frame object, its
 * points overwritten for each frame; the track's frames back and forth, each held for as many
 * display frames as fall in it; the left ankle and the right wrist lost 2 s in every 5.
 */
export function fivePointStream(track: Track, rate: number): { frame(i: number): FivePointFrame } {
  const src = [track.head.positions, track.left.positions, track.right.positions, track.feet!.left.positions, track.feet!.right.positions].map((a) => Float64Array.from(a));
  const points = src.map(() => ({ position: new Float64Array(3) }));
  const f: FivePointFrame = { time: 0, head: points[0]!, left: points[1]!, right: points[2]!, feet: { left: points[3]!, right: points[4]! } };
  const fps = track.fps ?? 30;
  const n = track.frames;
  return {
    frame(i: number): FivePointFrame {
      f.time = i / rate;
      const j = pingPongFrame(Math.floor((i * fps) / rate), n);
      for (let p = 0; p < 5; p++) {
        const a = src[p]!;
        const o = points[p]!.position;
        o[0] = a[3 * j]!;
        o[1] = a[3 * j + 1]!;
        o[2] = a[3 * j + 2]!;
      }
      // The left ankle and right wrist lost for 2 s of every 5 (held, eased, relaxed, recovered):
      // the lost-point path is counted too.
      const lost = i % 450 >= 270;
      f.feet!.left = lost ? null : points[3]!;
      f.right = lost ? null : points[2]!;
      return f;
    },
  };
}


/** Per kind of display update: bytes a frame (the last session), each session's, the top sites. */
export interface AllocationCount {
  allocated: number;
  sessions: number[];
  sites: string[];
}

/**
 * The display update's allocations: three points with the hands tracked, three points with the
 * left hand lost 2 s in every 5 (held, eased, relaxed, recovered), five points (the left ankle
 * and the right wrist lost 2 s in every 5). `three` and `five` are pipelines that have network
 * outputs already (warmed with updateAsync); frames from `track` at 90 Hz.
 */
export async function countDisplayAllocations(o: {
  env: BenchEnv;
  three: Manikin;
  five: Manikin;
  avatar: ManikinAvatar;
  track: Track;
  log: (l: string) => void;
  frames?: number;
  warm?: number;
  sessions?: number;
}): Promise<{ tracked: AllocationCount; lostHand: AllocationCount; fivePoint: AllocationCount }> {
  const n = o.frames ?? 10_000;
  const WARM = o.warm ?? 5000;
  const SESSIONS = o.sessions ?? 3;
  const { three: m, five: m5, avatar } = o;
  const stream = streamFrames(o.track, 90, PRIME + SESSIONS * n + WARM);
  // A fresh stream whose network has run (the display update solves the body from its outputs;
  // without them it only takes the frame and keeps the pose). Then steady state: each loop
  // function first runs WARM frames unmeasured, so that it and what it calls are compiled before
  // the count (a function's first run boxes numbers while V8 has it in its interpreter).
  m.reset();
  for (let i = 0; i < PRIME; i++) await m.updateAsync(stream.frame(i));
  function loop(from = WARM, to = n + WARM): void {
    for (let i = PRIME + from; i < PRIME + to; i++) {
      m.update(stream.frame(i), NO_NETWORK);
      avatar.applyPose(m.pose);
      avatar.updateMatrixWorld(true);
    }
  }
  const tracked = await countAllocations(o.env, loop, WARM, n, SESSIONS, o.log);
  const leftPose = stream.frame(0).left;
  m.reset();
  for (let i = 0; i < PRIME; i++) await m.updateAsync(stream.frame(i));
  function loopLost(from = WARM, to = n + WARM): void {
    for (let i = PRIME + from; i < PRIME + to; i++) {
      const f = stream.frame(i);
      f.left = i % 450 >= 270 ? null : leftPose;
      m.update(f, NO_NETWORK);
      avatar.applyPose(m.pose);
      avatar.updateMatrixWorld(true);
    }
  }
  const lostHand = await countAllocations(o.env, loopLost, WARM, n, SESSIONS, o.log);
  stream.frame(0).left = leftPose;
  m.reset();
  const five = fivePointStream(o.track, 90);
  m5.reset();
  for (let i = 0; i < PRIME; i++) await m5.updateAsync(five.frame(i));
  function loopFive(from = WARM, to = n + WARM): void {
    for (let i = PRIME + from; i < PRIME + to; i++) {
      m5.update(five.frame(i), NO_NETWORK);
      avatar.applyPose(m5.pose);
      avatar.updateMatrixWorld(true);
    }
  }
  const fivePoint = await countAllocations(o.env, loopFive, WARM, n, SESSIONS, o.log);
  return { tracked, lostHand, fivePoint };
}
