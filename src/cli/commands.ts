/**
 * The `manikin` command line's work (program.ts parses the arguments): `solve` turns a track
 * into solved motion (JSON, BVH), `eval` scores the shipped runtime on tracks with ground truth.
 * Runs in Node with the same runtime code as the browser.
 */
import { existsSync, statSync } from 'node:fs';
import { readFile, writeFile } from 'node:fs/promises';
import { dirname, extname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { JOINT_NAMES } from '../body/skeleton.js';
import { evaluateTracks, HEURISTICS, type EvalResult } from '../eval/evaluate.js';
import { motionToBvh } from '../io/bvh-writer.js';
import { createManikin, type ManikinMode, type ManikinOptions, type SolvedMotion } from '../runtime/manikin.js';
import { parseTrack, TrackFormatError, type Track } from '../tracks/track-format.js';
import { trackBody, trackFrames, trackRate } from '../tracks/track-frames.js';

/** A command's input is wrong (a file, a flag's value): the message names it and says why. */
export class CliError extends Error {
  override name = 'CliError';
}

export const MOTION_FORMAT = 'manikin-motion';
export const MOTION_VERSION = 1;

export async function readTrackFile(path: string): Promise<Track> {
  let text: string;
  try {
    text = await readFile(path, 'utf8');
  } catch (e) {
    throw new CliError(`${path}: cannot be read (${(e as NodeJS.ErrnoException).code ?? (e as Error).message})`);
  }
  try {
    return parseTrack(text);
  } catch (e) {
    if (!(e instanceof TrackFormatError)) throw e;
    throw new CliError(`${path}: ${e.message}`);
  }
}

export interface SolveOptions {
  /**
   * A bundled model's name (manikin-l, manikin-s, direct, manikin-l5p, manikin-5p, direct-5p) or a
   * path to an .onnx file. Default: manikin-l, the offline model (it sees the whole recording); manikin-l5p
   * with `mode: 'five-point'`.
   */
  model?: string;
  /** 'five-point': solve from the track's head, wrist and feet positions (default model manikin-l5p, the offline five-point model). */
  mode?: ManikinMode;
  /** false: run the network once per step, without the mirror ensemble (NetworkModelOptions.mirrorEnsemble). */
  mirrorEnsemble?: boolean;
  onProgress?: (done: number, total: number) => void;
}

/** The motion JSON `solve --out x.json` writes. */
export function motionJson(track: Track, solved: SolvedMotion, model: string) {
  const rejected: { frame: number; reason: string }[] = [];
  solved.reasons.forEach((r, i) => {
    if (r) rejected.push({ frame: i, reason: r });
  });
  const round = (a: ArrayLike<number>) => Array.from(a, (x) => Math.round(x * 1e6) / 1e6);
  return {
    format: MOTION_FORMAT,
    version: MOTION_VERSION,
    model,
    source: track.source,
    licence: track.licence,
    fps: track.fps ?? null,
    frames: solved.frames,
    jointNames: [...JOINT_NAMES],
    times: Array.from(solved.times),
    rootPositions: round(solved.rootPositions),
    localRotations: round(solved.localRotations),
    worldPositions: round(solved.worldPositions),
    rejected,
    body: track.body,
  };
}

export async function solveTrackFile(trackPath: string, outPath: string, options: SolveOptions = {}): Promise<{ frames: number; rejected: number; seconds: number; out: string }> {
  const ext = extname(outPath).toLowerCase();
  if (!['.json', '.bvh', '.glb'].includes(ext)) throw new CliError(`--out ${outPath}: unsupported output; use .json (motion), .bvh or .glb (the avatar with the motion)`);
  // Checked before the solve, which can take a while on a long track.
  const folder = dirname(resolve(outPath));
  if (!existsSync(folder) || !statSync(folder).isDirectory()) throw new CliError(`--out ${outPath}: the folder ${folder} does not exist`);
  const track = await readTrackFile(trackPath);
  const body = trackBody(track);
  const mopts: ManikinOptions = { body, outputTiming: 'latest' };
  mopts.model = modelUrl(options.model ?? (options.mode === 'five-point' ? 'manikin-l5p' : 'manikin-l'), '--model');
  if (options.mode) mopts.mode = options.mode;
  if (options.mirrorEnsemble === false) mopts.network = { mirrorEnsemble: false };
  const m = await createManikin(mopts);
  if (m.mode === 'five-point' && !track.feet) {
    await m.dispose();
    throw new CliError(`${trackPath}: has no feet entries; five-point mode solves from the head, wrist and feet positions`);
  }
  const start = performance.now();
  const solved = await m.solveFrames(trackFrames(track), options.onProgress);
  const seconds = (performance.now() - start) / 1000;
  const modelName = m.network.info.name;
  await m.dispose();
  if (ext === '.json') await writeFile(outPath, JSON.stringify(motionJson(track, solved, modelName)) + '\n');
  else if (ext === '.glb') {
    const { motionToGlb } = await import('../io/gltf-writer.js');
    await writeFile(outPath, new Uint8Array(await motionToGlb(body, solved)));
  } else {
    const fps = trackRate(track);
    await writeFile(outPath, motionToBvh(body, { frames: solved.frames, fps, rootPositions: solved.rootPositions, localRotations: solved.localRotations }));
  }
  return { frames: solved.frames, rejected: solved.reasons.filter((r) => r).length, seconds, out: outPath };
}

/** The networks bundled with the package (dist/models). */
export const BUNDLED_MODELS: readonly string[] = Object.freeze(['manikin-l', 'manikin-s', 'direct', 'manikin-l5p', 'manikin-5p', 'direct-5p']);

/**
 * A path to a file, relative to the working folder, as a URL: `pathToFileURL` escapes what a URL
 * would read otherwise (`#` a fragment, `?` a query, `%` an escape), so every name means its file.
 */
const pathUrl = (file: string) => pathToFileURL(resolve(file));
/** A bundled model (dist/models/<name>.onnx). */
const bundledUrl = (name: string) => new URL(`../models/${name}.onnx`, import.meta.url);

/** A bundled model's name, or a path to an .onnx file (relative to the working folder), as a URL. */
export function modelUrl(name: string, flag: string): URL {
  if (name.endsWith('.onnx')) return pathUrl(name);
  if (!BUNDLED_MODELS.includes(name)) throw new CliError(`${flag}: unknown model "${name}" (the bundled ${BUNDLED_MODELS.join(', ')}, or a path to an .onnx file)`);
  return bundledUrl(name);
}

export async function evalTrackFiles(paths: readonly string[], models: readonly string[], modelDir?: string, mirrorEnsemble = true): Promise<EvalResult> {
  const sources: Record<string, URL | null> = {};
  const known = `the bundled ${BUNDLED_MODELS.join(', ')}, the baselines ${HEURISTICS.join(', ')}, or a path to an .onnx file`;
  for (const name of models) {
    if (!name) throw new CliError(`--models: an empty name in "${models.join(',')}" (names: ${known})`);
    if (HEURISTICS.includes(name)) sources[name] = null;
    else if (name.endsWith('.onnx')) sources[name] = pathUrl(name);
    else {
      const unknown = () => new CliError(`--models: unknown model "${name}" (names: ${known})`);
      if (!modelDir && !BUNDLED_MODELS.includes(name)) throw unknown();
      const url = modelDir ? pathUrl(join(modelDir, `${name}.onnx`)) : bundledUrl(name);
      if (!existsSync(fileURLToPath(url))) throw modelDir ? new CliError(`--models: no model "${name}" in ${modelDir} (no ${name}.onnx there)`) : unknown();
      sources[name] = url;
    }
  }
  const tracks = await Promise.all(paths.map(readTrackFile));
  return evaluateTracks(tracks, sources, mirrorEnsemble ? {} : { network: { mirrorEnsemble: false } });
}
