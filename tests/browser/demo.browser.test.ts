import { fileURLToPath } from 'node:url';
import type { Browser } from 'playwright-core';
import { createServer, type ViteDevServer } from 'vite';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { OUTPUT_DIR, haveChromium, launchChromium } from './chromium.js';

const root = fileURLToPath(new URL('../..', import.meta.url));

describe.skipIf(!haveChromium)('demo page in headless Chromium', () => {
  let server: ViteDevServer;
  let browser: Browser;
  let url: string;

  beforeAll(async () => {
    server = await createServer({ root, logLevel: 'error', server: { port: 0, strictPort: false } });
    await server.listen();
    url = server.resolvedUrls!.local[0]!;
    browser = await launchChromium();
  });
  afterAll(async () => {
    await browser?.close();
    await server?.close();
  });

  it('loads the wasm solver, poses the body with the hand on its target and renders it', async () => {
    const page = await browser.newPage({ viewport: { width: 800, height: 600 } });
    const errors: string[] = [];
    page.on('console', (m) => m.type() === 'error' && errors.push(m.text()));
    page.on('pageerror', (e) => errors.push(e.message));
    await page.goto(url);
    await page.waitForFunction(() => (globalThis as { __manikinDemo?: unknown }).__manikinDemo !== undefined, undefined, { timeout: 30_000 });
    await page.waitForTimeout(500);
    const r = await page.evaluate(() => {
      const d = (globalThis as unknown as { __manikinDemo: { result: { worldPositions: Float64Array; flags: Float64Array } } }).__manikinDemo;
      return { wrist: Array.from(d.result.worldPositions.subarray(60, 63)), flags: Array.from(d.result.flags) };
    });
    expect(errors).toEqual([]);
    expect(r.wrist.every(Number.isFinite)).toBe(true);
    expect(r.wrist[1]).toBeGreaterThan(0.8);
    const shot = await page.screenshot({ path: fileURLToPath(new URL('demo.png', OUTPUT_DIR)) });
    // Pixel check: the figure and the floor make the picture far from one flat colour.
    const png = await page.evaluate(async (b64) => {
      const img = new Image();
      img.src = `data:image/png;base64,${b64}`;
      await img.decode();
      const c = document.createElement('canvas');
      c.width = img.width;
      c.height = img.height;
      const g = c.getContext('2d')!;
      g.drawImage(img, 0, 0);
      const d = g.getImageData(0, 0, c.width, c.height).data;
      let dark = 0;
      for (let i = 0; i < d.length; i += 4) if (d[i]! + d[i + 1]! + d[i + 2]! < 200) dark++;
      return dark;
    }, shot.toString('base64'));
    expect(png).toBeGreaterThan(200);
    await page.close();
  });
});
