/**
 * `tsx bench/display-allocations-node.ts [--frames N]`: the display update's allocations in
 * Node (bench/display-allocations.ts), as one JSON line on stdout: {tracked, lostHand,
 * fivePoint}, each {allocated, sessions, sites}. Run by tests/display-allocations.test.ts in its
 * own process, so the code runs as tsx loads it (the pipeline bench's way), not through the test
 * runner's module transform, whose import accessors stop V8 inlining and box numbers themselves.
 */
import { readFile } from 'node:fs/promises';
import { ManikinAvatar } from '../src/avatar/manikin-avatar.js';
import { createManikin } from '../src/runtime/manikin.js';
import { parseTrack } from '../src/tracks/track-format.js';
import { trackBody } from '../src/tracks/track-frames.js';
import { countDisplayAllocations } from './display-allocations.js';

const asset = (p: string) => readFile(new URL(`../public/${p}`, import.meta.url));
const at = process.argv.indexOf('--frames');
const frames = at > 0 ? Number(process.argv[at + 1]) : 4000;
const solver = new URL('../src/ik/wasm-ik.wasm', import.meta.url);
const track = parseTrack((await asset('tracks/dataset-1_walk_active_001.track.json')).toString('utf8'));
const three = await createManikin({ model: await asset('models/manikin-s.onnx'), solver, body: trackBody(track) });
const five = await createManikin({ mode: 'five-point', model: await asset('models/manikin-5p.onnx'), solver, body: trackBody(track) });
const glb = await asset('avatar/manikin-avatar.glb');
const avatar = await ManikinAvatar.load(glb.buffer.slice(glb.byteOffset, glb.byteOffset + glb.byteLength) as ArrayBuffer);
avatar.setBody(three.body);
const counts = await countDisplayAllocations({ env: 'node', three, five, avatar, track, log: (l) => process.stderr.write(`${l}\n`), frames, warm: frames });
await three.dispose();
await five.dispose();
process.stdout.write(`${JSON.stringify(counts)}\n`);
