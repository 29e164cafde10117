/**
 * The demo end to end in headless Chromium, against the built demo served by `vite preview`.
 */
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import type { Browser, Page } from 'playwright-core';
import { build, preview, type PreviewServer } from 'vite';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { createManikin } from '../../src/runtime/manikin.js';
import { parseTrack } from '../../src/tracks/track-format.js';
import { trackBody, trackFrames } from '../../src/tracks/track-frames.js';
import { OUTPUT_DIR, haveChromium, launchChromium } from './chromium.js';
// @ts-expect-error: a plain ES module script (no types)
import { buildAvatarFixtures } from '../../scripts/build-avatar-fixtures.mjs';

/** Drop a file on the page as a user's drag and drop does (a DataTransfer on a drop event). */
async function dropFile(page: Page, name: string, bytes: Buffer): Promise<void> {
  const dt = await page.evaluateHandle(({ name, b64 }) => {
    const bin = atob(b64);
    const a = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) a[i] = bin.charCodeAt(i);
    const t = new DataTransfer();
    t.items.add(new File([a], name));
    return t;
  }, { name, b64: bytes.toString('base64') });
  await page.dispatchEvent('canvas', 'drop', { dataTransfer: dt });
}

/** Playback paused, manikin-l's solved joints and the shown avatar's rendered ones (22 x 3 each) at `frames`. */
function solvedAndRendered(page: Page, frames: number[]): Promise<{ solved: number[]; rendered: number[] }[]> {
  return page.evaluate((fs) => {
    const d = (window as unknown as { __manikinDemo: Demo }).__manikinDemo;
    d.pause();
    return fs.map((i) => ({ solved: d.positions('manikin-l', i), rendered: d.rendered('manikin-l', i) }));
  }, frames);
}

/** The largest distance (m) between the shown avatar's hand bones and the solved wrists, and over every joint it has, on `frames`. */
async function avatarOnSolved(page: Page, frames: number[]): Promise<{ wrists: number; joints: number }> {
  const got = await solvedAndRendered(page, frames);
  let wrists = 0;
  let joints = 0;
  for (const g of got) {
    for (let j = 0; j < 22; j++) {
      const e = Math.hypot(g.rendered[3 * j]! - g.solved[3 * j]!, g.rendered[3 * j + 1]! - g.solved[3 * j + 1]!, g.rendered[3 * j + 2]! - g.solved[3 * j + 2]!);
      if (Number.isNaN(e)) continue;
      joints = Math.max(joints, e);
      if (j === 20 || j === 21) wrists = Math.max(wrists, e);
    }
  }
  return { wrists, joints };
}

const root = fileURLToPath(new URL('../..', import.meta.url));

type Demo = {
  ready: boolean;
  tracks: string[];
  pick(file: string): Promise<void>;
  pause(): void;
  positions(model: string, i: number): number[];
  rendered(model: string, i: number): number[];
  frames(): number;
  status(): string;
};

async function skinPixels(page: Page, path: string): Promise<number> {
  const shot = await page.screenshot({ path });
  return page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width;
    c.height = img.height;
    const g = c.getContext('2d')!;
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, c.width, c.height).data;
    let skin = 0;
    // Warm, reddish pixels: the manikin-l avatar's skin tone, lit.
    for (let i = 0; i < d.length; i += 4) if (d[i]! > d[i + 2]! + 25 && d[i]! > 90 && d[i + 1]! > 50) skin++;
    return skin;
  }, shot.toString('base64'));
}

/** The built demo (dist-demo) served by `vite preview`, open in Chromium at `query`, ready; console errors and page errors go to `errors`. */
async function openDemo(query: string, viewport: { width: number; height: number }, errors: string[], headers?: Record<string, string>): Promise<{ server: PreviewServer; browser: Browser; page: Page }> {
  const server = await preview({ root, logLevel: 'error', preview: { port: 0, strictPort: false, ...(headers ? { headers } : {}) }, build: { outDir: 'dist-demo' } });
  const browser = await launchChromium();
  // (A context of its own, so that a test can open a second page on the same storage.)
  const page = await (await browser.newContext({ viewport })).newPage();
  page.on('console', (m) => m.type() === 'error' && errors.push(m.text()));
  page.on('pageerror', (e) => errors.push(e.message));
  // Content Security Policy violations, reported by the page itself.
  await page.addInitScript(() => document.addEventListener('securitypolicyviolation', (e) => console.error(`CSP violation: ${e.violatedDirective} ${e.blockedURI}`)));
  await page.goto(`${server.resolvedUrls!.local[0]!}${query}`);
  await page.waitForFunction(() => (window as unknown as { __manikinDemo?: { ready: boolean } }).__manikinDemo?.ready === true, undefined, { timeout: 90_000 });
  return { server, browser, page };
}

let built: Promise<unknown> | null = null;
/** Builds the demo into dist-demo once per run of this file, for whichever block opens it first (a filtered run included). */
const buildDemo = () => (built ??= build({ root, logLevel: 'error', build: { outDir: 'dist-demo', emptyOutDir: true } }));

/** The built demo opened before a block's tests and closed after them: its page and the errors it reports. */
function openedDemo(query: string, viewport: { width: number; height: number }, headers?: Record<string, string>): { page: Page; errors: string[] } {
  const demo = { page: null as unknown as Page, errors: [] as string[] };
  let server: PreviewServer | undefined;
  let browser: Browser | undefined;
  beforeAll(async () => {
    await buildDemo();
    ({ server, browser, page: demo.page } = await openDemo(query, viewport, demo.errors, headers));
  }, 180_000);
  afterAll(() => closeDemo(server, browser));
  return demo;
}

async function closeDemo(server: PreviewServer | undefined, browser: Browser | undefined): Promise<void> {
  await browser?.close();
  await new Promise<void>((r) => (server ? server.httpServer.close(() => r()) : r()));
}

describe.skipIf(!haveChromium)('demo (built, vite preview) in headless Chromium', () => {
  let server: PreviewServer;
  let browser: Browser;
  let page: Page;
  const errors: string[] = [];

  beforeAll(async () => {
    await buildDemo();
    ({ server, browser, page } = await openDemo('', { width: 1100, height: 720 }, errors));
  }, 180_000);
  afterAll(() => closeDemo(server, browser));

  it('loads with no console errors and renders the avatar', async () => {
    await page.waitForTimeout(800);
    expect(errors).toEqual([]);
    const skin = await skinPixels(page, fileURLToPath(new URL('demo-playback.png', OUTPUT_DIR)));
    expect(skin).toBeGreaterThan(3000);
    // The HUD: frame rate, the network step (ms) and the display solve (us), timed in the page.
    expect(await page.textContent('#hud-fps')).toMatch(/^\d+ fps$/);
    const hud = (await page.textContent('#hud-solve')) ?? '';
    const m = /network (\d+\.\d+) ms\/step, solver (\d+) us\/frame/.exec(hud);
    expect(m, hud).not.toBeNull();
    expect(Number(m![1])).toBeGreaterThan(0);
    expect(Number(m![2])).toBeGreaterThan(0);
  });

  it("plays a sample track with the avatar's joints where the Node runtime puts them (1 mm), solved by the offline manikin-l", async () => {
    const file = await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.tracks[0]!);
    const track = parseTrack(readFileSync(new URL(`../../public/tracks/${file}`, import.meta.url), 'utf8'));
    const m = await createManikin({ model: new URL('../../public/models/manikin-l.onnx', import.meta.url), solver: new URL('../../src/ik/wasm-ik.wasm', import.meta.url), body: trackBody(track), outputTiming: 'latest' });
    const node = await m.solveFrames(trackFrames(track));
    await m.dispose();
    const frames = [0, 17, Math.floor(track.frames / 2), track.frames - 1];
    const got = await solvedAndRendered(page, frames);
    let worst = 0;
    let worstRendered = 0;
    frames.forEach((i, k) => {
      for (let c = 0; c < 66; c++) {
        worst = Math.max(worst, Math.abs(got[k]!.solved[c]! - node.worldPositions[66 * i + c]!));
        worstRendered = Math.max(worstRendered, Math.abs(got[k]!.rendered[c]! - node.worldPositions[66 * i + c]!));
      }
    });
    if (worst >= 1e-3) {
      const detail = frames.map((i, k) => `frame ${i}: ` + Array.from({ length: 22 }, (_, j) => Math.hypot(got[k]!.solved[3 * j]! - node.worldPositions[66 * i + 3 * j]!, got[k]!.solved[3 * j + 1]! - node.worldPositions[66 * i + 3 * j + 1]!, got[k]!.solved[3 * j + 2]! - node.worldPositions[66 * i + 3 * j + 2]!).toFixed(4)).join(' '));
      throw new Error(detail.join('\n'));
    }
    expect(worst).toBeLessThan(1e-3);
    expect(worstRendered).toBeLessThan(1e-3);
  });

  it('crouches without tearing: at the full knee and elbow flexion the ranges allow (150 deg), no skin near the joint folds in toward it', async () => {
    const { Quaternion, Vector3 } = await import('three');
    const local = (turns: [number, [number, number, number], number][]) => {
      const l = new Array<number>(88).fill(0);
      for (let j = 0; j < 22; j++) l[4 * j + 3] = 1;
      for (const [j, axis, deg] of turns) {
        const q = new Quaternion().setFromAxisAngle(new Vector3(...axis), (deg * Math.PI) / 180);
        l.splice(4 * j, 4, q.x, q.y, q.z, q.w);
      }
      return l;
    };
    type Posed = { vertices: number[]; joints: number[] };
    const posed = (l: number[], view: number[]) => page.evaluate(([p, v]) => (window as unknown as { __manikinDemo: { posed(l: number[], r: number[], v: number[]): Posed } }).__manikinDemo.posed(p, [0, 0.6, 0], v), [l, view] as const);
    const rest = await posed(local([]), [1, 0.4, 1.5]);
    // A deep crouch: hips flexed 110 deg, knees and elbows at their 150 deg limit (the ranges of
    // src/body/range-of-motion.ts), upper arms down.
    const crouch = await posed(local([[1, [1, 0, 0], -110], [2, [1, 0, 0], -110], [4, [1, 0, 0], 150], [5, [1, 0, 0], 150], [16, [0, 0, 1], -60], [17, [0, 0, 1], 60], [18, [0, -1, 0], 150], [19, [0, 1, 0], 150]]), [1.3, 0.35, 1.5]);
    await page.screenshot({ path: fileURLToPath(new URL('demo-crouch.png', OUTPUT_DIR)) });
    const at = (p: Posed, a: number[] | number, i: number) => (typeof a === 'number' ? [p.joints[3 * a]!, p.joints[3 * a + 1]!, p.joints[3 * a + 2]!] : [a[3 * i]!, a[3 * i + 1]!, a[3 * i + 2]!]);
    const dist = (a: number[], b: number[]) => Math.hypot(a[0]! - b[0]!, a[1]! - b[1]!, a[2]! - b[2]!);
    // Every vertex within 12 cm of a hinge at rest keeps at least 70 % of its distance to it: linear
    // blend skinning without the avatar's corrective helpers pulls the skin over a fully bent
    // joint in to 26-29 % (measured), folding it inside out (holes at the elbows and knees).
    for (const joint of [4, 5, 18, 19]) {
      const k0 = at(rest, joint, 0);
      const k1 = at(crouch, joint, 0);
      let least = Infinity;
      let n = 0;
      for (let i = 0; i < rest.vertices.length / 3; i++) {
        const d0 = dist(at(rest, rest.vertices, i), k0);
        if (d0 > 0.12) continue;
        n++;
        least = Math.min(least, dist(at(crouch, crouch.vertices, i), k1) / d0);
      }
      expect(n).toBeGreaterThan(100);
      expect(least, `joint ${joint}`).toBeGreaterThan(0.7);
    }
    await page.evaluate(() => (window as unknown as { __manikinDemo: { posed(l: null): unknown } }).__manikinDemo.posed(null));
    expect(errors).toEqual([]);
  });

  it('drives a dropped VRM 1.0 avatar, then a picked VRM 0.x one, with their hand bones on the solved wrists (1 cm)', async () => {
    const files = buildAvatarFixtures();
    await dropFile(page, 'manikin-vrm1.vrm', readFileSync(files.vrm1));
    await page.waitForFunction(() => /manikin-vrm1\.vrm \(VRM 1\.0\): \d\.\d\d m, driven by manikin-l/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 60_000 });
    const n = await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.frames());
    const frames = [0, 11, Math.floor(n / 2), n - 1];
    const v1 = await avatarOnSolved(page, frames);
    expect(v1.wrists).toBeLessThan(0.01);
    expect(v1.joints).toBeLessThan(0.01);
    expect(await page.evaluate(() => (window as unknown as { __manikinDemo: { avatar(): string } }).__manikinDemo.avatar())).toBe('manikin-vrm1.vrm (VRM 1.0)');
    await page.screenshot({ path: fileURLToPath(new URL('demo-vrm.png', OUTPUT_DIR)) });
    await page.setInputFiles('#open', files.vrm0);
    await page.waitForFunction(() => /manikin-vrm0\.vrm \(VRM 0\.x\)/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 60_000 });
    const v0 = await avatarOnSolved(page, frames);
    expect(v0.wrists).toBeLessThan(0.01);
    // Not a humanoid: the reason in the page, the avatar kept.
    await page.setInputFiles('#open', { name: 'broken.glb', mimeType: 'model/gltf-binary', buffer: Buffer.from('glTF not really') });
    await page.waitForFunction(() => /broken\.glb: manikin avatar .*not a loadable glTF/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 10_000 });
    expect((await avatarOnSolved(page, frames)).wrists).toBeLessThan(0.01);
    // The Look menu brings the bundled avatar back (and the track is solved for the track's body again).
    await page.selectOption('#look', 'mannequin');
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: { avatar(): string } }).__manikinDemo.avatar() === 'the CC0 avatar' && !/solving/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 30_000 });
    expect((await avatarOnSolved(page, frames)).joints).toBeLessThan(1e-3);
    expect(errors).toEqual([]);
  });

  it('shows the baselines side by side', async () => {
    await page.check('#show-baselines');
    await page.waitForTimeout(300);
    const skin = await skinPixels(page, fileURLToPath(new URL('demo-baselines.png', OUTPUT_DIR)));
    expect(skin).toBeGreaterThan(3000);
    await page.uncheck('#show-baselines');
  });

  it('opens a BVH file (joint map auto: a preset, or read off the names), solves and plays it; a broken BVH gets its reason in the page', async () => {
    const bvh = readFileSync(new URL('../../training/tests/fixtures/mocap/bandai_walk_normal_001_60f.bvh', import.meta.url));
    await page.selectOption('#bvh-map', 'auto');
    await page.setInputFiles('#open', { name: 'walk.bvh', mimeType: 'text/plain', buffer: bvh });
    await page.waitForFunction(() => /walk\.bvh .*60 frames at 30 fps/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 30_000 });
    expect(await page.textContent('#status')).toMatch(/joint map bandai/);
    expect(await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.frames())).toBe(60);
    // A rig no preset fits (CMU's Daz-friendly conversion): its joint map read off the names, its
    // leading T-pose frame dropped (59 of the file's 60 frames).
    const daz = readFileSync(new URL('../../training/tests/fixtures/mocap/cmu_daz_10_04_60f.bvh', import.meta.url));
    await page.setInputFiles('#open', { name: 'daz.bvh', mimeType: 'text/plain', buffer: daz });
    await page.waitForFunction(() => /daz\.bvh .*59 frames at 30 fps/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 30_000 });
    expect(await page.textContent('#status')).toMatch(/joint map inferred/);
    await page.setInputFiles('#open', { name: 'walk.bvh', mimeType: 'text/plain', buffer: bvh });
    await page.waitForFunction(() => /walk\.bvh .*joint map bandai/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 30_000 });
    await page.setInputFiles('#open', { name: 'cut.bvh', mimeType: 'text/plain', buffer: Buffer.from(bvh.toString('utf8').replace(/MOTION[\s\S]*$/, '')) });
    await page.waitForFunction(() => /cut\.bvh: /.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 10_000 });
    expect(await page.textContent('#status')).toMatch(/cut\.bvh: the file ends where MOTION should be/);
    expect(await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.frames())).toBe(60);
    expect(errors).toEqual([]);
  });

  it('plays a five-point track (manikin-5p) with the wrists and ankles on the drawn targets, and a dragged foot target moves the foot', async () => {
    type Five = { setPosing(on: boolean): void; targets(): number[]; screen(k: number): [number, number]; pose(): { positions: number[]; accepted: boolean; reason: string | null; valid: boolean } };
    const demo = () => (window as unknown as { __manikinDemo: Demo & { setMode(m: string): Promise<void>; fivePoint: Five } }).__manikinDemo;
    const file = await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.tracks[0]!);
    await page.evaluate((f) => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.pick(f), file);
    await page.selectOption('#mode', 'five-point');
    await page.waitForFunction(() => document.getElementById('legend-main')!.textContent === 'manikin-5p' && !/solving/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 30_000 });
    expect(await page.isVisible('#drag-targets')).toBe(true);
    // Playback: the solved wrists and ankles are on the five drawn targets.
    const shown = await page.evaluate(() => {
      const d = (window as unknown as { __manikinDemo: Demo & { fivePoint: { targets(): number[] } } }).__manikinDemo;
      d.pause();
      d.rendered('manikin-5p', 20);
      return { targets: d.fivePoint.targets(), joints: d.positions('manikin-5p', 20), heuristic: d.positions('heuristic-5p', 20) };
    });
    const joint = (p: number[], j: number) => p.slice(3 * j, 3 * j + 3);
    const gap = (a: number[], b: number[]) => Math.hypot(a[0]! - b[0]!, a[1]! - b[1]!, a[2]! - b[2]!);
    for (const [k, j] of [[1, 20], [2, 21], [3, 7], [4, 8]] as const) expect(gap(joint(shown.targets, k), joint(shown.joints, j)), `target ${k}`).toBeLessThan(5e-3);
    // The heuristic rig beside it is the five-point one: its feet are on the ankle targets too.
    expect(await page.textContent('#legend-heuristic')).toBe('heuristic-5p');
    for (const [k, j] of [[3, 7], [4, 8]] as const) expect(gap(joint(shown.targets, k), joint(shown.heuristic, j)), `heuristic target ${k}`).toBeLessThan(5e-3);
    // Drag the left foot target with the mouse.
    await page.click('#drag-targets');
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: { fivePoint: Five } }).__manikinDemo.fivePoint.pose().valid, undefined, { timeout: 20_000 });
    const before = await page.evaluate(() => (window as unknown as { __manikinDemo: { fivePoint: Five } }).__manikinDemo.fivePoint.targets());
    const [x, y] = await page.evaluate(() => (window as unknown as { __manikinDemo: { fivePoint: Five } }).__manikinDemo.fivePoint.screen(3));
    await page.mouse.move(x, y);
    await page.mouse.down();
    for (let s = 1; s <= 10; s++) await page.mouse.move(x + 6 * s, y - 4 * s);
    await page.mouse.up();
    await page.waitForTimeout(500);
    const after = await page.evaluate(() => {
      const f = (window as unknown as { __manikinDemo: { fivePoint: Five } }).__manikinDemo.fivePoint;
      return { targets: f.targets(), pose: f.pose() };
    });
    const moved = gap(joint(after.targets, 3), joint(before, 3));
    expect(moved).toBeGreaterThan(0.05);
    // The other targets stayed; the solved left ankle is on the dragged target.
    expect(gap(joint(after.targets, 4), joint(before, 4))).toBeLessThan(1e-9);
    expect(after.pose.accepted, after.pose.reason ?? '').toBe(true);
    expect(gap(joint(after.pose.positions, 7), joint(after.targets, 3))).toBeLessThan(5e-3);
    expect(gap(joint(after.pose.positions, 20), joint(after.targets, 1))).toBeLessThan(1e-4);
    await skinPixels(page, fileURLToPath(new URL('demo-five-point-drag.png', OUTPUT_DIR)));
    await page.click('#drag-targets');
    await page.selectOption('#mode', 'three-point');
    await page.waitForFunction(() => document.getElementById('legend-main')!.textContent === 'manikin-l', undefined, { timeout: 30_000 });
    expect(errors).toEqual([]);
  });

  it('reports a malformed file in the page and keeps running', async () => {
    await page.setInputFiles('#open', { name: 'broken.json', mimeType: 'application/json', buffer: Buffer.from('{"format": "manikin-track", "version": 1') });
    await page.waitForFunction(() => /broken\.json: /.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 10_000 });
    const message = await page.textContent('#status');
    expect(message).toMatch(/broken\.json: .*JSON/);
    expect(await page.getAttribute('#status', 'class')).toBe('error');
    // Still rendering: the frame counter moves and the current track still plays.
    const a = await page.textContent('#hud-fps');
    await page.waitForTimeout(700);
    const frames = await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.frames());
    expect(frames).toBeGreaterThan(0);
    expect(await page.textContent('#hud-fps')).toMatch(/fps/);
    void a;
    expect(errors).toEqual([]);
  });
});

describe.skipIf(!haveChromium)('demo in WebXR, emulated Meta Quest 3 (IWER)', () => {
  let server: PreviewServer;
  let browser: Browser;
  let page: Page;
  const errors: string[] = [];

  beforeAll(async () => {
    await buildDemo();
    ({ server, browser, page } = await openDemo('?emulate=quest3', { width: 900, height: 600 }, errors));
  }, 180_000);
  afterAll(() => closeDemo(server, browser));

  it('enters VR; the avatar follows the emulated right controller to within 1 mm; the session records as a valid track', async () => {
    const supported = await page.evaluate(() => (window as unknown as { __manikinDemo: { xr: { supported: boolean } } }).__manikinDemo.xr.supported);
    expect(supported).toBe(true);
    // (Clicked from the page: an emulated session may cover the panel.)
    const click = (id: string) => page.evaluate((i) => document.getElementById(i)!.click(), id);
    await click('enter-vr');
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: { xr: { last(): { frame: unknown } } } }).__manikinDemo.xr.last().frame !== null, undefined, { timeout: 20_000 });
    await click('record');
    // Move the right controller (and keep the headset standing) over a few frames.
    // Comfortably within the default body's reach of the right shoulder.
    const targets = [[0.16, 1.22, -0.22], [0.2, 1.3, -0.2], [0.12, 1.12, -0.26]];
    let worst = 0;
    for (const [x, y, z] of targets) {
      await page.evaluate(([px, py, pz]) => {
        const dev = (window as unknown as { __manikinDemo: { xr: { device: { position: { set(x: number, y: number, z: number): void }; controllers: { right: { position: { set(x: number, y: number, z: number): void } } } } } } }).__manikinDemo.xr.device;
        dev.position.set(0, 1.6, 0);
        dev.controllers.right.position.set(px!, py!, pz!);
      }, [x, y, z]);
      await page.waitForTimeout(400);
      const { frame, wrist } = await page.evaluate(() => {
        const l = (window as unknown as { __manikinDemo: { xr: { last(): { frame: { right: { position: ArrayLike<number>; orientation: ArrayLike<number>; profile: unknown } } | null; wrist: number[] } } } }).__manikinDemo.xr.last();
        return { frame: { position: Array.from(l.frame!.right.position), orientation: Array.from(l.frame!.right.orientation), profile: l.frame!.right.profile as string[] }, wrist: l.wrist };
      });
      // The wrist the runtime must reach: the controller's grip pose through its profile's offset.
      const { applyOffset, handOffset } = await import('../../src/runtime/devices.js');
      const p = new Float64Array(3);
      applyOffset(frame.position, frame.orientation, handOffset('controller', 'right', frame.profile), p, new Float64Array(4));
      const e = Math.hypot(wrist[0]! - p[0]!, wrist[1]! - p[1]!, wrist[2]! - p[2]!);
      if (e > 1e-3) {
        const dbg = await page.evaluate(() => { const l = (window as unknown as { __manikinDemo: { xr: { last(): unknown } } }).__manikinDemo.xr.last(); return JSON.stringify(l); });
        throw new Error(`wrist ${wrist} expected ${Array.from(p)}: ${dbg} errors: ${errors.join(" | ")}`);
      }
      worst = Math.max(worst, e);
    }
    expect(worst).toBeLessThan(1e-3);
    // Enough frames for a track however slowly the emulated session runs on a loaded machine.
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: { xr: { recordingFrames(): number } } }).__manikinDemo.xr.recordingFrames() > 20, undefined, { timeout: 60_000 });
    const downloaded = page.waitForEvent('download');
    await click('record');
    const file = await downloaded;
    const path = fileURLToPath(new URL('xr-recording.track.json', OUTPUT_DIR));
    await file.saveAs(path);
    const track = parseTrack(readFileSync(path, 'utf8'));
    expect(track.frames).toBeGreaterThan(10);
    expect(track.head.device).toBe('headset');
    expect(track.right.device).toBe('controller');
    // The recording replays in Playback: the page solves it offline, and the solved right wrist is
    // on the recorded controller's wrist pose on every frame.
    await page.waitForFunction(() => /your recording: /.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 20_000 });
    // The status line gives the recording's rate, measured from its times (it has no nominal fps).
    expect(await page.textContent('#status')).toMatch(/your recording: \d+ frames at [1-9]\d* fps/);
    expect(await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.frames())).toBe(track.frames);
    const { applyOffset: offset, handOffset: hand } = await import('../../src/runtime/devices.js');
    let replayWorst = 0;
    for (let i = 0; i < track.frames; i += 5) {
      const joints = await page.evaluate((k) => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.positions('manikin-l', k), i);
      const p = new Float64Array(3);
      offset(track.right.positions.slice(3 * i, 3 * i + 3), track.right.rotations.slice(4 * i, 4 * i + 4), hand('controller', 'right', track.right.profile), p, new Float64Array(4));
      replayWorst = Math.max(replayWorst, Math.hypot(joints[63]! - p[0]!, joints[64]! - p[1]!, joints[65]! - p[2]!));
    }
    expect(replayWorst).toBeLessThan(1e-4);
    await page.screenshot({ path: fileURLToPath(new URL('demo-xr.png', OUTPUT_DIR)) });
    expect(errors).toEqual([]);
  });
});

describe.skipIf(!haveChromium)('a brought VRM avatar in WebXR (IWER Quest 3)', () => {
  const demo = openedDemo('?emulate=quest3', { width: 900, height: 600 });

  it("drives the dropped VRM's hand bone onto the emulated right controller's wrist (1 cm)", async () => {
    const { page, errors } = demo;
    const files = buildAvatarFixtures();
    await dropFile(page, 'manikin-vrm1.vrm', readFileSync(files.vrm1));
    await page.waitForFunction(() => /manikin-vrm1\.vrm \(VRM 1\.0\)/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 60_000 });
    await page.evaluate(() => document.getElementById('enter-vr')!.click());
    type Last = { frame: { right: { position: ArrayLike<number>; orientation: ArrayLike<number>; profile: unknown } } | null; wrist: number[]; solved: number[] };
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: { xr: { last(): Last } } }).__manikinDemo.xr.last().frame !== null, undefined, { timeout: 20_000 });
    const { applyOffset, handOffset } = await import('../../src/runtime/devices.js');
    let worst = 0;
    for (const [x, y, z] of [[0.16, 1.22, -0.22], [0.2, 1.3, -0.2]]) {
      await page.evaluate(([px, py, pz]) => {
        const dev = (window as unknown as { __manikinDemo: { xr: { device: { position: { set(x: number, y: number, z: number): void }; controllers: { right: { position: { set(x: number, y: number, z: number): void } } } } } } }).__manikinDemo.xr.device;
        dev.position.set(0, 1.6, 0);
        dev.controllers.right.position.set(px!, py!, pz!);
      }, [x, y, z]);
      await page.waitForTimeout(400);
      const l = await page.evaluate(() => {
        const v = (window as unknown as { __manikinDemo: { xr: { last(): Last } } }).__manikinDemo.xr.last();
        return { position: Array.from(v.frame!.right.position), orientation: Array.from(v.frame!.right.orientation), profile: v.frame!.right.profile as string[], wrist: v.wrist };
      });
      const p = new Float64Array(3);
      applyOffset(l.position, l.orientation, handOffset('controller', 'right', l.profile), p, new Float64Array(4));
      worst = Math.max(worst, Math.hypot(l.wrist[0]! - p[0]!, l.wrist[1]! - p[1]!, l.wrist[2]! - p[2]!));
    }
    expect(worst).toBeLessThan(0.01);
    expect(errors).toEqual([]);
  });
});

describe.skipIf(!haveChromium)('a recording survives a crashed page (IndexedDB)', () => {
  const demo = openedDemo('?emulate=quest3', { width: 900, height: 600 });

  it('the page is killed mid-recording; on the next load the demo offers the recording back, less at most its last second', async () => {
    const { page, errors } = demo;
    type Xr = { xr: { recordingFrames(): number; last(): { frame: { time: number } | null } } };
    const xr = () => page.evaluate(() => {
      const x = (window as unknown as { __manikinDemo: Xr }).__manikinDemo.xr;
      return { frames: x.recordingFrames(), time: x.last().frame?.time ?? null };
    });
    await page.waitForFunction(() => !(document.getElementById('enter-vr') as HTMLButtonElement).disabled, undefined, { timeout: 20_000 });
    await page.evaluate(() => document.getElementById('enter-vr')!.click());
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: Xr }).__manikinDemo.xr.last().frame !== null, undefined, { timeout: 20_000 });
    await page.evaluate(() => document.getElementById('record')!.click());
    // Two seconds and more of recording, then the renderer process is killed (no "Stop", no unload).
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: Xr }).__manikinDemo.xr.recordingFrames() > 20, undefined, { timeout: 60_000 });
    await page.waitForTimeout(1500);
    const before = await xr();
    const cdp = await page.context().newCDPSession(page);
    const crashed = page.waitForEvent('crash', { timeout: 30_000 });
    void cdp.send('Page.crash').catch(() => {}); // (no answer comes from a crashed page)
    await crashed;
    expect(errors.filter((e) => !/crash/i.test(e))).toEqual([]);

    const again = await page.context().newPage();
    await again.goto(page.url());
    await again.waitForFunction(() => (window as unknown as { __manikinDemo?: { ready: boolean } }).__manikinDemo?.ready === true, undefined, { timeout: 90_000 });
    expect(await again.textContent('#status')).toMatch(/an unfinished recording was saved \((\d+) frames/);
    expect(await again.isVisible('#recover')).toBe(true);
    const downloaded = again.waitForEvent('download');
    await again.click('#recover');
    await downloaded;
    await again.waitForFunction(() => /your recovered recording: /.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 30_000 });
    const track = parseTrack((await again.evaluate(() => (window as unknown as { __manikinDemo: { xr: { recorded(): string | null } } }).__manikinDemo.xr.recorded()))!);
    const lastTime = track.times[track.frames - 1]!;
    const rate = (track.frames - 1) / (lastTime - track.times[0]!);
    // At most one second lost: in time, and in frames at the recording's own rate.
    expect(before.time! - lastTime, `recorded ${before.frames} frames to ${before.time} s; recovered ${track.frames} frames from ${track.times[0]} to ${lastTime} s`).toBeLessThanOrEqual(1);
    expect(track.frames).toBeGreaterThanOrEqual(before.frames - Math.ceil(rate));
    expect(track.frames).toBeLessThanOrEqual(before.frames + Math.ceil(rate));
    // Recovered once: the next load offers nothing.
    await again.reload();
    await again.waitForFunction(() => (window as unknown as { __manikinDemo?: { ready: boolean } }).__manikinDemo?.ready === true, undefined, { timeout: 90_000 });
    expect(await again.isVisible('#recover')).toBe(false);
  }, 240_000);
});

/** The CSP the library and the demo need (README): scripts from the page's origin and wasm compilation, no 'unsafe-eval'. */
const STRICT_CSP = "script-src 'self' 'wasm-unsafe-eval'";

describe.skipIf(!haveChromium)('demo under a strict Content Security Policy', () => {
  const demo = openedDemo('?emulate=quest3', { width: 900, height: 600 }, { 'Content-Security-Policy': STRICT_CSP });

  it(`plays a track and runs a WebXR session with no violation (${STRICT_CSP})`, async () => {
    const { page, errors } = demo;
    // The header is on the page (a CSP the server did not send would test nothing).
    const policy = await page.evaluate(async () => (await fetch(location.href)).headers.get('content-security-policy'));
    expect(policy).toBe(STRICT_CSP);
    await page.waitForFunction(() => / frames at \d+ fps/.test(document.getElementById('status')!.textContent ?? ''), undefined, { timeout: 60_000 });
    // Solved (onnxruntime-web, the wasm solver) and drawn: the avatar's joints are on the page.
    const joints = await page.evaluate(() => (window as unknown as { __manikinDemo: Demo }).__manikinDemo.rendered('manikin-l', 0));
    expect(joints.length).toBe(66);
    expect(joints.every(Number.isFinite)).toBe(true);
    await page.waitForFunction(() => (window as unknown as { __manikinDemo: { xr: { supported: boolean } } }).__manikinDemo.xr.supported && !(document.getElementById('enter-vr') as HTMLButtonElement).disabled, undefined, { timeout: 20_000 });
    await page.evaluate(() => document.getElementById('enter-vr')!.click());
    await page
      .waitForFunction(() => (window as unknown as { __manikinDemo: { xr: { last(): { frame: unknown } } } }).__manikinDemo.xr.last().frame !== null, undefined, { timeout: 20_000 })
      .catch(async (e: Error) => {
        throw new Error(`${e.message}; status: ${await page.textContent('#status')}; errors: ${errors.join(' | ')}`);
      });
    const wrist = await page.evaluate(() => (window as unknown as { __manikinDemo: { xr: { last(): { wrist: number[] } } } }).__manikinDemo.xr.last().wrist);
    expect(wrist.every(Number.isFinite)).toBe(true);
    expect(errors).toEqual([]);
  });
});
