/**
 * The `manikin` command line's arguments (commander): `solve` (track -> motion JSON, BVH or
 * glTF), `eval` (metrics on tracks with ground truth, the same JSON as `python -m manikin_train
 * eval`), `body` (the body model). bin/manikin.js runs it; the fuzz tests run it in-process.
 */
import { Command, InvalidArgumentError, Option } from 'commander';
import { readFileSync } from 'node:fs';
import { createBody, standingHeight, type BodyOptions } from '../body/body-model.js';
import { JOINT_NAMES, LIMB_NAMES } from '../body/skeleton.js';
import { LimbSolver } from '../ik/limb-solver.js';
import { evalTrackFiles, solveTrackFile, type SolveOptions } from './commands.js';

export interface ProgramIO {
  /** Results (stdout). */
  print(line: string): void;
  /** Progress (stderr). */
  progress(text: string): void;
  /** Throw commander's errors instead of exiting, and send its messages here (tests, fuzzing). */
  commanderOutput?: (text: string) => void;
}

const STDIO: ProgramIO = { print: (line) => console.log(line), progress: (text) => process.stderr.write(text) };

/** A length option, within the bounds a track's body is held to (schemas/track.schema.json). */
function length(name: string, max: number, min = 0) {
  return (value: string): number => {
    const v = Number(value);
    if (!Number.isFinite(v) || !(v > 0) || v < min || v > max) throw new InvalidArgumentError(`${name} must be a length in metres ${min > 0 ? `from ${min}` : 'above 0'} to ${max} (a person's), got ${value}`);
    return v;
  };
}

export function manikinProgram(io: ProgramIO = STDIO): Command {
  const pkg = JSON.parse(readFileSync(new URL('../../package.json', import.meta.url), 'utf8')) as { description: string; version: string };
  const program = new Command('manikin').description(pkg.description).version(pkg.version);
  if (io.commanderOutput) {
    // Set before the subcommands are added, which inherit it.
    program.exitOverride().configureOutput({ writeOut: io.commanderOutput, writeErr: io.commanderOutput });
  }

  program
    .command('body')
    .description('print the body model for a height and optional segment lengths (metres)')
    .option('--height <m>', 'standing height', length('height', 2.5, 0.5), 1.6715)
    .option('--upper-arm <m>', 'shoulder to elbow', length('upper-arm', 1))
    .option('--forearm <m>', 'elbow to wrist', length('forearm', 1))
    .option('--thigh <m>', 'hip to knee', length('thigh', 1))
    .option('--shank <m>', 'knee to ankle', length('shank', 1))
    .option('--torso <m>', 'pelvis to neck along the spine', length('torso', 1))
    .option('--json', 'print JSON')
    .action(async (o: Record<string, number | boolean | undefined>) => {
      const opts: BodyOptions = { height: o.height as number };
      for (const k of ['upperArm', 'forearm', 'thigh', 'shank', 'torso'] as const) if (o[k] !== undefined) opts[k] = o[k] as number;
      const body = createBody(opts);
      const solver = await LimbSolver.load();
      try {
        solver.setBody(body);
        const limbs = Object.fromEntries(LIMB_NAMES.map((n, l) => [n, solver.reach(l)]));
        const offsets = Object.fromEntries(JOINT_NAMES.map((n, j) => [n, Array.from(body.offsets.subarray(3 * j, 3 * j + 3))]));
        const out = { standingHeight: standingHeight(body), ankleHeight: body.ankleHeight, headTop: body.headTop, offsets, limbs };
        if (o.json) {
          io.print(JSON.stringify(out, null, 2));
        } else {
          io.print(`standing height ${out.standingHeight.toFixed(4)} m`);
          for (const [n, r] of Object.entries(limbs)) io.print(`${n.padEnd(10)} reach ${r.minDistance.toFixed(4)}..${r.maxDistance.toFixed(4)} m, flexion ${((r.minFlexion * 180) / Math.PI).toFixed(0)}..${((r.maxFlexion * 180) / Math.PI).toFixed(0)} deg`);
        }
      } finally {
        solver.dispose();
      }
    });

  program
    .command('solve')
    .description('solve a track (tracker poses) into full-body motion')
    .argument('<track>', 'a track file (docs/track-format.md)')
    .requiredOption('--out <file>', 'motion.json (joint rotations and positions per frame), motion.bvh, or motion.glb (the avatar with the motion as its animation)')
    .option('--model <name|file.onnx>', 'the network: a bundled one (manikin-l, manikin-s, direct, manikin-l5p, manikin-5p, direct-5p) or an .onnx file (default: manikin-l, the offline model that sees the whole recording; manikin-l5p, its five-point twin, with --mode five-point)')
    .addOption(new Option('--mode <mode>', "three-point: headset and hands (6-DoF); five-point: the head, wrist and feet positions only (the track's feet entries)").choices(['three-point', 'five-point']))
    .option('--no-mirror-ensemble', 'run the network once a step, without the mirror ensemble (the solver models also run on the trackers reflected left-right, the two averaged: docs/runtime.md)')
    .option('--quiet', 'no progress on stderr')
    .action(async (track: string, o: { out: string; model?: string; mode?: 'three-point' | 'five-point'; quiet?: boolean; mirrorEnsemble: boolean }) => {
      let last = 0;
      const onProgress = o.quiet
        ? undefined
        : (done: number, total: number) => {
            const now = Date.now();
            if (now - last > 250 || done === total) {
              io.progress(`\rmanikin solve: ${done}/${total} frames`);
              last = now;
            }
            if (done === total) io.progress('\n');
          };
      const options: SolveOptions = {};
      if (o.model !== undefined) options.model = o.model;
      if (o.mode !== undefined) options.mode = o.mode;
      if (!o.mirrorEnsemble) options.mirrorEnsemble = false;
      if (onProgress) options.onProgress = onProgress;
      const r = await solveTrackFile(track, o.out, options);
      io.print(JSON.stringify({ out: r.out, frames: r.frames, rejected: r.rejected, framesPerSecond: Math.round(r.frames / r.seconds) }));
    });

  program
    .command('eval')
    .description('metrics of the shipped runtime on tracks with ground truth (defined in docs/model.md, Evaluation)')
    .argument('<tracks...>', 'track files with groundTruth')
    .option('--models <names>', 'comma-separated: manikin-l, manikin-s, direct, manikin-l5p, manikin-5p, direct-5p, heuristic, heuristic-5p, or .onnx paths', 'manikin-s')
    .option('--model-dir <dir>', 'where named models are (default: the bundled ones)')
    .option('--json', 'print JSON (the same shape as the Python eval)')
    .option('--no-mirror-ensemble', 'run the solver models once a step, without the mirror ensemble (as the Python eval\'s --no-mirror-ensemble)')
    .action(async (tracks: string[], o: { models: string; modelDir?: string; json?: boolean; mirrorEnsemble: boolean }) => {
      const r = await evalTrackFiles(tracks, o.models.split(','), o.modelDir, o.mirrorEnsemble);
      if (o.json) io.print(JSON.stringify(r, null, 1));
      else for (const [name, m] of Object.entries(r.models)) io.print(`${name.padEnd(12)} ` + Object.entries(m).map(([k, v]) => `${k} ${v.toFixed(3)}`).join(' '));
    });
  return program;
}
