#!/usr/bin/env node
// The manikin command line: `solve` (track -> motion JSON or BVH), `eval` (metrics on tracks with
// ground truth, the same JSON as `python -m manikin_train eval`), `body` (the body model).
import { Command, InvalidArgumentError, Option } from 'commander';
import { readFileSync } from 'node:fs';
import { JOINT_NAMES, LIMB_NAMES, LimbSolver, createBody, standingHeight } from '../dist/index.js';
import { evalTrackFiles, solveTrackFile } from '../dist/cli/commands.js';

const pkg = JSON.parse(readFileSync(new URL('../package.json', import.meta.url), 'utf8'));

function length(name) {
  return (value) => {
    const v = Number(value);
    if (!Number.isFinite(v) || v <= 0) throw new InvalidArgumentError(`${name} must be a positive length in metres`);
    return v;
  };
}

const program = new Command('manikin').description(pkg.description).version(pkg.version);

program
  .command('body')
  .description('print the body model for a height and optional segment lengths (metres)')
  .option('--height <m>', 'standing height', length('height'), 1.6715)
  .option('--upper-arm <m>', 'shoulder to elbow', length('upper-arm'))
  .option('--forearm <m>', 'elbow to wrist', length('forearm'))
  .option('--thigh <m>', 'hip to knee', length('thigh'))
  .option('--shank <m>', 'knee to ankle', length('shank'))
  .option('--torso <m>', 'pelvis to neck along the spine', length('torso'))
  .option('--json', 'print JSON')
  .action(async (o) => {
    const opts = { height: o.height };
    for (const k of ['upperArm', 'forearm', 'thigh', 'shank', 'torso']) if (o[k] !== undefined) opts[k] = o[k];
    const body = createBody(opts);
    const solver = await LimbSolver.load();
    solver.setBody(body);
    const limbs = Object.fromEntries(LIMB_NAMES.map((n, l) => [n, solver.reach(l)]));
    solver.dispose();
    const offsets = Object.fromEntries(JOINT_NAMES.map((n, j) => [n, Array.from(body.offsets.subarray(3 * j, 3 * j + 3))]));
    const out = { standingHeight: standingHeight(body), ankleHeight: body.ankleHeight, headTop: body.headTop, offsets, limbs };
    if (o.json) {
      console.log(JSON.stringify(out, null, 2));
    } else {
      console.log(`standing height ${out.standingHeight.toFixed(4)} m`);
      for (const [n, r] of Object.entries(limbs)) console.log(`${n.padEnd(10)} reach ${r.minDistance.toFixed(4)}..${r.maxDistance.toFixed(4)} m, flexion ${(r.minFlexion * 180 / Math.PI).toFixed(0)}..${(r.maxFlexion * 180 / Math.PI).toFixed(0)} deg`);
    }
  });

program
  .command('solve')
  .description('solve a track (tracker poses) into full-body motion')
  .argument('<track>', 'a track file (docs/track-format.md)')
  .requiredOption('--out <file>', 'motion.json (joint rotations and positions per frame), motion.bvh, or motion.glb (the avatar with the motion as its animation)')
  .option('--model <name|file.onnx>', 'the network: a bundled one (manikin-l, manikin-s, direct, manikin-5p, direct-5p) or an .onnx file (default: manikin-l, the offline model that sees the whole recording; manikin-5p with --mode five-point)')
  .addOption(new Option('--mode <mode>', "three-point: headset and hands (6-DoF); five-point: the head, wrist and feet positions only (the track's feet entries)").choices(['three-point', 'five-point']))
  .option('--quiet', 'no progress on stderr')
  .action(async (track, o) => {
    let last = 0;
    const onProgress = o.quiet ? undefined : (done, total) => {
      const now = Date.now();
      if (now - last > 250 || done === total) {
        process.stderr.write(`\rmanikin solve: ${done}/${total} frames`);
        last = now;
      }
      if (done === total) process.stderr.write('\n');
    };
    const r = await solveTrackFile(track, o.out, { model: o.model, mode: o.mode, onProgress });
    console.log(JSON.stringify({ out: r.out, frames: r.frames, rejected: r.rejected, framesPerSecond: Math.round(r.frames / r.seconds) }));
  });

program
  .command('eval')
  .description("metrics of the shipped runtime on tracks with ground truth (defined in docs/model.md, Evaluation)")
  .argument('<tracks...>', 'track files with groundTruth')
  .option('--models <names>', 'comma-separated: manikin-l, manikin-s, direct, manikin-5p, direct-5p, heuristic, heuristic-5p, or .onnx paths', 'manikin-s')
  .option('--model-dir <dir>', 'where named models are (default: the bundled ones)')
  .option('--json', 'print JSON (the same shape as the Python eval)')
  .action(async (tracks, o) => {
    const r = await evalTrackFiles(tracks, o.models.split(','), o.modelDir);
    if (o.json) console.log(JSON.stringify(r, null, 1));
    else for (const [name, m] of Object.entries(r.models)) console.log(`${name.padEnd(12)} ` + Object.entries(m).map(([k, v]) => `${k} ${v.toFixed(3)}`).join(' '));
  });

program.parseAsync().catch((err) => {
  console.error(`manikin: ${err.message}`);
  process.exit(1);
});
