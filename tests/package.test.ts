/**
 * The package as a user gets it: `npm pack`, install the tarball into a scratch project, import
 * it in Node (solving a frame with the bundled model and solver), and build a Vite app against it
 * whose output carries the model and wasm assets the library resolves with
 * `new URL(..., import.meta.url)`.
 */
import { execFileSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, readdirSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';

const ROOT = new URL('..', import.meta.url).pathname;
const npm = (args: string[], cwd: string) => execFileSync('npm', args, { cwd, encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, npm_config_audit: 'false', npm_config_fund: 'false' } });

describe('npm package', () => {
  it('packs, installs, imports in Node and builds with Vite with its assets', { timeout: 300_000 }, () => {
    const dir = mkdtempSync(join(tmpdir(), 'manikin-pack-'));
    // (dist/ is built once for all test files by tests/build-lib.setup.ts.)
    const packed = JSON.parse(npm(['pack', '--json', '--ignore-scripts', '--pack-destination', dir], ROOT)) as { filename: string; files: { path: string }[] }[];
    const files = packed[0]!.files.map((f) => f.path);
    for (const f of ['dist/index.js', 'dist/ik/wasm-ik.wasm', 'dist/models/manikin-s.onnx', 'dist/models/manikin-5p.onnx', 'dist/avatar/manikin-avatar.glb', 'bin/manikin.js', 'schemas/track.schema.json']) expect(files).toContain(f);
    const app = join(dir, 'app');
    mkdirSync(join(app, 'src'), { recursive: true });
    const vite = JSON.parse(readFileSync(join(ROOT, 'node_modules/vite/package.json'), 'utf8')).version as string;
    writeFileSync(join(app, 'package.json'), JSON.stringify({ name: 'scratch', private: true, type: 'module', dependencies: { 'manikin-web': `file:${join(dir, packed[0]!.filename)}`, vite } }));
    npm(['install', '--prefer-offline', '--no-audit', '--no-fund', '--ignore-scripts'], app);

    // Node: the bundled model and solver load from the installed package and solve a frame.
    writeFileSync(join(app, 'node-check.mjs'), `
      import { createManikin, JOINT_NAMES } from 'manikin-web';
      const m = await createManikin();
      const frame = { time: 0, head: { position: [0, 1.6, 0], orientation: [0, 1, 0, 0] },
        left: { position: [0.3, 1.0, 0.1], orientation: [0, 0, 0, 1] }, right: { position: [-0.3, 1.0, 0.1], orientation: [0, 0, 0, 1] } };
      const p = await m.updateAsync(frame);
      console.log(JSON.stringify({ joints: JOINT_NAMES.length, accepted: p.accepted, model: m.network.info.name, y: p.worldPositions[1] }));
    `);
    const out = JSON.parse(execFileSync(process.execPath, ['node-check.mjs'], { cwd: app, encoding: 'utf8' }));
    expect(out).toMatchObject({ joints: 22, accepted: true });
    expect(out.y).toBeGreaterThan(0.5);
    // And the CLI it installs.
    const body = JSON.parse(execFileSync(process.execPath, [join(app, 'node_modules/.bin/manikin'), 'body', '--height', '1.8', '--json'], { cwd: app, encoding: 'utf8' }));
    expect(body.standingHeight).toBeCloseTo(1.8, 6);

    // Vite: a page that makes a pipeline with the package's defaults.
    writeFileSync(join(app, 'index.html'), '<!doctype html><script type="module" src="/src/main.js"></script>');
    writeFileSync(join(app, 'src/main.js'), `import { createManikin } from 'manikin-web';\ncreateManikin().then((m) => console.log(m.network.info.name));\n`);
    writeFileSync(join(app, 'vite.config.js'), `export default { build: { target: 'es2022' }, optimizeDeps: { exclude: ['onnxruntime-web'] } };\n`);
    execFileSync(process.execPath, [join(app, 'node_modules/vite/bin/vite.js'), 'build', '--logLevel', 'error'], { cwd: app, encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
    const assets = readdirSync(join(app, 'dist/assets'));
    expect(assets.some((a) => /^manikin-s-.*\.onnx$/.test(a)), assets.join(', ')).toBe(true);
    expect(assets.some((a) => /^manikin-5p-.*\.onnx$/.test(a)), assets.join(', ')).toBe(true);
    expect(assets.some((a) => /^wasm-ik-.*\.wasm$/.test(a)), assets.join(', ')).toBe(true);
    expect(assets.some((a) => /^ort-wasm.*\.wasm$/.test(a)), assets.join(', ')).toBe(true);
  });
});
