/**
 * Two pipelines (two onnxruntime sessions) whose network steps overlap: a three-point and a
 * five-point one updated in turn, without waiting between them. Run in a child process by
 * tests/two-pipelines.test.ts, which fails it if it does not finish (it used to hang for ever).
 * Prints the frames both accepted.
 */
import { readFileSync } from 'node:fs';
import { createManikin } from '../../src/runtime/manikin.js';
import type { FivePointFrame } from '../../src/runtime/tracker-input.js';
import { parseTrack } from '../../src/tracks/track-format.js';
import { trackBody, trackFrames } from '../../src/tracks/track-frames.js';

const track = parseTrack(readFileSync(new URL('../../public/tracks/02_06.track.json', import.meta.url), 'utf8'));
const frames = trackFrames(track);
const solver = new URL('../../src/ik/wasm-ik.wasm', import.meta.url);
const body = trackBody(track);
const [three, five] = await Promise.all([
  createManikin({ model: new URL('../../public/models/manikin-s.onnx', import.meta.url), solver, body }),
  createManikin({ model: new URL('../../public/models/manikin-5p.onnx', import.meta.url), solver, body }),
]);
let accepted = 0;
for (let i = 0; i < 120; i++) {
  const f = frames[i]!;
  three.update(f);
  five.update({ ...f, feet: f.feet ?? null } as FivePointFrame);
  if (three.pose.accepted && five.pose.accepted) accepted++;
  if (i % 10 === 9) await new Promise((r) => setTimeout(r, 1));
}
await Promise.all([three.scheduler.settle(), five.scheduler.settle()]);
console.log(JSON.stringify({ accepted, threeValid: three.pose.valid, fiveValid: five.pose.valid }));
process.exit(0);
