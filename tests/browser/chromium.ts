/** Headless Chromium for the browser tests (Debian's chromium, driven by playwright-core). */
import { existsSync, mkdirSync } from 'node:fs';
import { chromium, type Browser } from 'playwright-core';

export const CHROMIUM = process.env.CHROMIUM_PATH ?? '/usr/bin/chromium';
/** CI sets MANIKIN_REQUIRE_BROWSER=1 so that a missing browser fails instead of skipping. */
export const haveChromium = existsSync(CHROMIUM);
if (!haveChromium && process.env.MANIKIN_REQUIRE_BROWSER === '1') {
  throw new Error(`browser tests: ${CHROMIUM} not found (apt-get install chromium)`);
}
if (!haveChromium) console.warn(`browser tests skipped: ${CHROMIUM} not found (apt-get install chromium)`);

export function launchChromium(): Promise<Browser> {
  return chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ['--no-sandbox', '--disable-background-networking', '--disable-component-update', '--no-first-run', '--disable-sync'],
  });
}

export const OUTPUT_DIR = new URL('../../test-results/', import.meta.url);
mkdirSync(OUTPUT_DIR, { recursive: true });
