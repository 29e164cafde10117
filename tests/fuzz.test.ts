/**
 * Fuzzing (tests/fuzz/targets.ts): a few hundred generated inputs per entry point here
 * (MANIKIN_FUZZ_RUNS sets the count; `npm run fuzz` runs 10,000 each), and every kept
 * regression input (tests/fixtures/fuzz/) replayed.
 */
import fc from 'fast-check';
import { describe, expect, it } from 'vitest';
import { TARGETS, emptyTally, fuzzProperty } from './fuzz/targets.js';

const RUNS = Number(process.env.MANIKIN_FUZZ_RUNS ?? 150);

describe.each(TARGETS.map((t) => [t.name, t] as const))('fuzz: %s', (_, target) => {
  it(`ends ${RUNS} generated inputs in a result or a typed error, each within 1 s`, async () => {
    await target.prepare?.();
    const tally = emptyTally();
    await fc.assert(fuzzProperty(target, tally), { numRuns: RUNS });
    expect(tally.result + tally.refused).toBe(RUNS);
  });

  it('ends every kept regression input in a result or a typed error', async () => {
    for (const [name, input] of target.regressions()) await expect(target.run(input), name).resolves.toMatch(/^(result|refused)$/);
  });
});
