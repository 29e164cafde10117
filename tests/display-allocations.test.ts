// The display update (manikin.update without a network step, then the avatar posed) must not
// allocate per frame: V8's sampling heap profiler over thousands of frames in steady state
// (bench/display-allocations.ts, as the pipeline bench counts it), in a child process run by tsx
// as the bench runs (the test runner's module transform turns imports into accessors that stop
// V8 inlining, and then it boxes numbers of its own). A regression that boxes numbers on the
// per-frame path again allocates tens of bytes a frame; the profiler's noise is under a byte.
import { spawnSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import type { AllocationCount } from '../bench/display-allocations.js';

/**
 * Largest bytes per frame allowed in the quietest of the three profiling sessions: under one
 * boxed number (16 B) every four frames. What remains is per event, not per frame: a hand or
 * point found again runs its blend-back set-up once, in V8's interpreter (about 1 KB), which the
 * loops with a hand lost 2 s in every 5 spread to about 2 B a frame.
 */
const MAX_BYTES_PER_FRAME = 4;

describe('the display update allocates nothing per frame', () => {
  it('three points (hands tracked; a hand lost 2 s in every 5) and five points (a wrist and an ankle lost)', () => {
    const root = fileURLToPath(new URL('..', import.meta.url));
    // Optimisation on the main thread (--no-concurrent-recompilation): on a busy machine a
    // background compile would leave code unoptimised, and boxing, into the counted sessions.
    const run = spawnSync(process.execPath, ['--no-concurrent-recompilation', '--import', 'tsx', 'bench/display-allocations-node.ts', '--frames', '6000'], { cwd: root, encoding: 'utf8' });
    expect(run.status, `bench/display-allocations-node.ts failed: ${(run.stderr ?? '').slice(-2000)}`).toBe(0);
    const counts = JSON.parse(run.stdout.trim().split('\n').pop()!) as Record<'tracked' | 'lostHand' | 'fivePoint', AllocationCount>;
    for (const [kind, c] of Object.entries(counts)) {
      expect(c.sessions.length, kind).toBe(3);
      expect(Math.min(...c.sessions), `${kind}: bytes per frame by session ${c.sessions.join(', ')}; top sites: ${c.sites.join(' | ')}`).toBeLessThan(MAX_BYTES_PER_FRAME);
    }
  }, 300_000);
});
