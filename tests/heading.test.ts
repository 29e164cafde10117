// The five-point lateral rule in TypeScript (src/body/heading.ts) against the shared vectors that
// Python's model.point_lateral writes (tests/vectors/heading.json), case by case.
import { describe, expect, it } from 'vitest';
import { fivePointLateral } from '../src/body/heading.js';
import { readVectors } from './vectors.js';

const v = readVectors<{ cases: { points: number[][]; lateral: number[] | null }[] }>('heading.json');

describe('fivePointLateral', () => {
  it(`gives the shared vectors' lateral direction, or none, on all ${v.cases.length} cases`, () => {
    for (const [i, c] of v.cases.entries()) {
      const out = Float64Array.from([7, 7]);
      const ok = fivePointLateral(c.points.flat(), out);
      expect(ok, `case ${i}`).toBe(c.lateral !== null);
      if (c.lateral) for (let k = 0; k < 2; k++) expect(Math.abs(out[k]! - c.lateral[k]!), `case ${i}`).toBeLessThan(1e-12);
      else expect(Array.from(out)).toEqual([7, 7]);
    }
  });
});
