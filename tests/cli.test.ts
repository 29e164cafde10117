import { execFileSync, spawnSync } from 'node:child_process';
import { copyFileSync, mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { Bone, Vector3 } from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { describe, expect, it } from 'vitest';
import { JOINT_NAMES } from '../src/index.js';

const ROOT = new URL('..', import.meta.url).pathname;
const CLI = join(ROOT, 'bin/manikin.js');
const TRACK = join(ROOT, 'public/tracks/dataset-1_walk_active_001.track.json');
const dir = mkdtempSync(join(tmpdir(), 'manikin-cli-'));

function manikin(...args: string[]): string {
  return execFileSync(process.execPath, [CLI, ...args], { cwd: ROOT, encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
}

describe('manikin solve', () => {
  const jsonOut = join(dir, 'walk.json');
  const bvhOut = join(dir, 'walk.bvh');

  it('writes the solved motion as JSON with the hands on the trackers', () => {
    const r = JSON.parse(manikin('solve', TRACK, '--out', jsonOut, '--quiet'));
    expect(r.frames).toBe(146);
    const motion = JSON.parse(readFileSync(jsonOut, 'utf8'));
    const track = JSON.parse(readFileSync(TRACK, 'utf8'));
    expect(motion.format).toBe('manikin-motion');
    expect(motion.jointNames).toEqual([...JOINT_NAMES]);
    expect(motion.worldPositions).toHaveLength(146 * 66);
    expect(motion.licence.id).toBe('CC-BY-NC-4.0');
    for (let i = 0; i < 146; i++) {
      const w = motion.worldPositions.slice(66 * i + 60, 66 * i + 63);
      const t = track.left.positions.slice(3 * i, 3 * i + 3);
      expect(Math.hypot(w[0] - t[0], w[1] - t[1], w[2] - t[2])).toBeLessThan(1e-4);
    }
  });

  it('writes BVH that re-imports (three.js BVHLoader) with the same joint positions', () => {
    manikin('solve', TRACK, '--out', bvhOut, '--quiet');
    const motion = JSON.parse(readFileSync(jsonOut, 'utf8'));
    const bvh = new BVHLoader().parse(readFileSync(bvhOut, 'utf8'));
    const root = bvh.skeleton.bones[0]!;
    const byName = new Map<string, Bone>(bvh.skeleton.bones.map((b) => [b.name, b]));
    const v = new Vector3();
    let worst = 0;
    for (const i of [0, 1, 37, 100, 145]) {
      // Pose the loaded skeleton at frame i from the clip's keyframes (no mixer: one frame each).
      for (const track of bvh.clip.tracks) {
        const [name, prop] = track.name.split('.') as [string, 'position' | 'quaternion'];
        const bone = byName.get(name)!;
        const n = prop === 'position' ? 3 : 4;
        (bone[prop] as { fromArray(a: ArrayLike<number>, o: number): unknown }).fromArray(track.values, n * i);
      }
      root.updateMatrixWorld(true);
      JOINT_NAMES.forEach((name, j) => {
        byName.get(name)!.getWorldPosition(v);
        const e = Math.hypot(v.x - motion.worldPositions[66 * i + 3 * j], v.y - motion.worldPositions[66 * i + 3 * j + 1], v.z - motion.worldPositions[66 * i + 3 * j + 2]);
        worst = Math.max(worst, e);
      });
    }
    expect(worst).toBeLessThan(1e-4);
  });

  it('writes a glTF of the avatar whose animation re-imports (GLTFLoader) with the same joint positions', async () => {
    const glbOut = join(dir, 'walk.glb');
    manikin('solve', TRACK, '--out', glbOut, '--quiet');
    const motion = JSON.parse(readFileSync(jsonOut, 'utf8'));
    const bytes = readFileSync(glbOut);
    const gltf = await new GLTFLoader().parseAsync(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength), '');
    expect(gltf.animations).toHaveLength(1);
    const clip = gltf.animations[0]!;
    // The pelvis's position, the 22 joints' rotations, and the 4 corrective helpers' (half their hinge's).
    expect(clip.tracks).toHaveLength(27);
    expect(clip.tracks.filter((t) => t.name.endsWith('_half.quaternion')).map((t) => t.name.split('_half')[0]).sort()).toEqual(['left_elbow', 'left_knee', 'right_elbow', 'right_knee']);
    let mesh = false;
    gltf.scene.traverse((o) => void ((o as { isSkinnedMesh?: boolean }).isSkinnedMesh && (mesh = true)));
    expect(mesh).toBe(true);
    const v = new Vector3();
    let worst = 0;
    for (const i of [0, 50, 145]) {
      for (const track of clip.tracks) {
        const [name, prop] = track.name.split('.') as [string, 'position' | 'quaternion'];
        const bone = gltf.scene.getObjectByName(name)!;
        (bone[prop] as { fromArray(a: ArrayLike<number>, o: number): unknown }).fromArray(track.values, (prop === 'position' ? 3 : 4) * i);
      }
      gltf.scene.updateMatrixWorld(true);
      JOINT_NAMES.forEach((name, j) => {
        gltf.scene.getObjectByName(name)!.getWorldPosition(v);
        worst = Math.max(worst, Math.hypot(v.x - motion.worldPositions[66 * i + 3 * j], v.y - motion.worldPositions[66 * i + 3 * j + 1], v.z - motion.worldPositions[66 * i + 3 * j + 2]));
      });
    }
    expect(worst).toBeLessThan(1e-4);
  });

  it('refuses a malformed track with the file and the reason, and an unknown output type', () => {
    const bad = join(dir, 'bad.json');
    writeFileSync(bad, '{"format": "manikin-track", "version": 1, "frames": 2}');
    const r = spawnSync(process.execPath, [CLI, 'solve', bad, '--out', join(dir, 'x.json')], { encoding: 'utf8' });
    expect(r.status).toBe(1);
    expect(r.stderr).toMatch(/bad\.json: .*(required|missing)/);
    const r2 = spawnSync(process.execPath, [CLI, 'solve', TRACK, '--out', join(dir, 'x.fbx')], { encoding: 'utf8' });
    expect(r2.status).toBe(1);
    expect(r2.stderr).toMatch(/unsupported output/);
    // An output folder that is not there: said before the solve, not after it.
    const r3 = spawnSync(process.execPath, [CLI, 'solve', TRACK, '--out', join(dir, 'no-such-folder', 'x.bvh')], { encoding: 'utf8' });
    expect(r3.status).toBe(1);
    expect(r3.stderr).toMatch(/^manikin: --out .*x\.bvh: the folder .*no-such-folder does not exist\n$/);
    expect(r3.stderr).not.toMatch(/frames/);
  });

  it('refuses a track whose times are all multiplied by 1e300 (still increasing) at once, naming the frame (it used to run on with no output)', () => {
    const dir = mkdtempSync(join(tmpdir(), 'manikin-times-'));
    const track = JSON.parse(readFileSync(TRACK, 'utf8'));
    track.times = track.times.map((t: number) => (t + 1) * 1e300);
    const path = join(dir, 'huge-times.json');
    writeFileSync(path, JSON.stringify(track));
    const r = spawnSync(process.execPath, [CLI, 'solve', path, '--out', join(dir, 'x.json'), '--quiet'], { encoding: 'utf8', timeout: 30_000 });
    expect(r.status, r.stderr).toBe(1);
    expect(r.stderr).toMatch(/huge-times\.json: \/times\/0: frame 0: time 1e\+300 s is beyond 1000000000 s/);
  });

  it('solves with manikin-l by default, manikin-s when asked, and refuses an unknown model name', () => {
    const dir = mkdtempSync(join(tmpdir(), 'manikin-model-'));
    for (const [args, model] of [[[], 'manikin-l'], [['--model', 'manikin-s'], 'manikin-s']] as const) {
      const out = join(dir, `${model}.json`);
      const r = spawnSync(process.execPath, [CLI, 'solve', TRACK, '--out', out, '--quiet', ...args], { encoding: 'utf8' });
      expect(r.status, r.stderr).toBe(0);
      expect(JSON.parse(readFileSync(out, 'utf8')).model).toBe(model);
    }
    const bad = spawnSync(process.execPath, [CLI, 'solve', TRACK, '--out', join(dir, 'x.json'), '--model', 'manikin-xl'], { encoding: 'utf8' });
    expect(bad.status).toBe(1);
    expect(bad.stderr).toMatch(/--model: unknown model "manikin-xl" \(the bundled manikin-l, manikin-s, direct, manikin-l5p, manikin-5p, direct-5p, or a path to an \.onnx file\)/);
  });

  it('refuses an unknown or empty model name in eval, naming the ones it knows', () => {
    for (const [models, message] of [
      ['nope', /--models: unknown model "nope" \(names: the bundled manikin-l, manikin-s, direct, manikin-l5p, manikin-5p, direct-5p, the baselines heuristic, heuristic-5p, or a path to an \.onnx file\)/],
      ['manikin-s,', /--models: an empty name in "manikin-s,"/],
    ] as const) {
      const r = spawnSync(process.execPath, [CLI, 'eval', TRACK, '--models', models], { encoding: 'utf8' });
      expect(r.status, models).toBe(1);
      expect(r.stderr).toMatch(message);
    }
    const r = spawnSync(process.execPath, [CLI, 'eval', TRACK, '--models', 'manikin-s', '--model-dir', dir], { encoding: 'utf8' });
    expect(r.status).toBe(1);
    expect(r.stderr).toMatch(/--models: no model "manikin-s" in .* \(no manikin-s\.onnx there\)/);
    // Names a URL would read as escapes (found by the fuzzer: "%" threw an untyped URIError).
    for (const [models, extra, message] of [
      ['%', [], /--models: unknown model "%"/],
      ['%', ['--model-dir', dir], /--models: no model "%" in .* \(no %\.onnx there\)/],
      ['a%zz#b?.onnx', [], /a%zz#b\?\.onnx/],
    ] as const) {
      const bad = spawnSync(process.execPath, [CLI, 'eval', TRACK, '--models', models, ...extra], { encoding: 'utf8', cwd: dir });
      expect(bad.status, `${models}: ${bad.stderr}`).toBe(1);
      expect(bad.stderr).toMatch(message);
      expect(bad.stderr).not.toMatch(/URIError|at .*\.js:\d+/);
    }
  });

  it('reads an .onnx model whose file name holds characters a URL would read otherwise (#, %, ?)', () => {
    const odd = mkdtempSync(join(tmpdir(), 'manikin-odd-'));
    copyFileSync(join(ROOT, 'public/models/manikin-s.onnx'), join(odd, 'm#1%20?.onnx'));
    const out = join(odd, 'out.json');
    const r = spawnSync(process.execPath, [CLI, 'solve', TRACK, '--out', out, '--quiet', '--model', join(odd, 'm#1%20?.onnx')], { encoding: 'utf8' });
    expect(r.status, r.stderr).toBe(0);
    expect(JSON.parse(readFileSync(out, 'utf8')).model).toBe('manikin-s');
  });

  it('solves a five-point track (--mode five-point: the offline manikin-l5p) with the wrists and ankles on its points', () => {
    const out = join(dir, 'walk-5p.json');
    const r = JSON.parse(manikin('solve', TRACK, '--mode', 'five-point', '--out', out, '--quiet'));
    expect(r.frames).toBe(146);
    expect(r.rejected).toBe(0);
    const motion = JSON.parse(readFileSync(out, 'utf8'));
    expect(motion.model).toBe('manikin-l5p');
    const track = JSON.parse(readFileSync(TRACK, 'utf8'));
    let ankles = 0;
    for (let i = 0; i < 146; i++) {
      const at = (j: number) => motion.worldPositions.slice(66 * i + 3 * j, 66 * i + 3 * j + 3);
      const gap = (a: number[], b: number[]) => Math.hypot(a[0]! - b[0]!, a[1]! - b[1]!, a[2]! - b[2]!);
      expect(gap(at(21), track.right.positions.slice(3 * i, 3 * i + 3))).toBeLessThan(1e-4);
      ankles += (gap(at(7), track.feet.left.positions.slice(3 * i, 3 * i + 3)) + gap(at(8), track.feet.right.positions.slice(3 * i, 3 * i + 3))) / (2 * 146);
    }
    expect(ankles).toBeLessThan(2e-3);
    // A track without feet cannot be solved in five-point mode: the reason, not a made-up pose.
    const noFeet = join(dir, 'no-feet.json');
    const { feet: _feet, ...rest } = track;
    void _feet;
    writeFileSync(noFeet, JSON.stringify(rest));
    const bad = spawnSync(process.execPath, [CLI, 'solve', noFeet, '--mode', 'five-point', '--out', join(dir, 'y.json')], { encoding: 'utf8' });
    expect(bad.status).toBe(1);
    expect(bad.stderr).toMatch(/no-feet\.json: has no feet entries/);
  });
});

describe('arguments and inputs the fuzzer found', () => {
  // (tests/fuzz/: both failed inside the code before, with no reason a user could act on.)
  it('refuses a body length no person has (it failed in the solver)', () => {
    const r = spawnSync(process.execPath, [CLI, 'body', '--height', '5e-324'], { encoding: 'utf8' });
    expect(r.status).toBe(1);
    expect(r.stderr).toMatch(/height must be a length in metres from 0\.5 to 2\.5 \(a person's\), got 5e-324/);
  });

  it('says which frame lacks a tracker when the heuristic scores a track with a lost hand (it threw an untyped error)', () => {
    const r = spawnSync(process.execPath, [CLI, 'eval', join(ROOT, 'tests/fixtures/tracks/valid-full.json'), '--models', 'heuristic'], { encoding: 'utf8' });
    expect(r.status).toBe(1);
    expect(r.stderr).toMatch(/manikin: eval: heuristic: frame 1 lacks a tracker \(the heuristic needs all three\) \("hand-made test fixture"\)/);
  });
});

describe('manikin eval', () => {
  // The second fixture: the five-point models, which read the tracks' feet entries.
  it.each(['python-eval.json', 'python-eval-5p.json'])('prints the Python eval JSON shape and agrees with the Python eval within 0.1 cm (%s)', (fixture) => {
    const expected = JSON.parse(readFileSync(new URL(`./fixtures/eval/${fixture}`, import.meta.url), 'utf8'));
    const tracks = expected.tracks.map((t: string) => join(ROOT, t));
    const got = JSON.parse(manikin('eval', ...tracks, '--models', expected.models.join(','), '--json', ...(expected.mirror_ensemble === false ? ['--no-mirror-ensemble'] : [])));
    expect(got.sequences).toBe(expected.result.sequences);
    expect(got.frames).toBe(expected.result.frames);
    for (const name of expected.models) {
      const a = got.models[name];
      const b = expected.result.models[name];
      expect(Object.keys(a).sort()).toEqual(Object.keys(b).sort());
      for (const k of ['MPJPE', 'U-PE', 'L-PE', 'H-PE', 'F-PE', 'GP']) expect(Math.abs(a[k] - b[k]), `${name} ${k}`).toBeLessThan(0.1);
      for (const k of ['MPJVE', 'FootSkate']) expect(Math.abs(a[k] - b[k]), `${name} ${k}`).toBeLessThan(0.1 * 30);
      expect(Math.abs(a.ROMViolationPct - b.ROMViolationPct)).toBeLessThan(1);
    }
  });
});
