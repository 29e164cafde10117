import { Quaternion, Vector3 } from 'three';
import { describe, expect, it } from 'vitest';
import { setHalfTurn } from '../src/avatar/half-turn.js';

describe('setHalfTurn (the corrective helpers\' half of a hinge rotation)', () => {
  it('is slerp from the identity by 1/2, for large, tiny and zero turns and either sign of q', () => {
    const axis = new Vector3();
    const q = new Quaternion();
    const want = new Quaternion();
    const got = new Quaternion();
    const twice = new Quaternion();
    let seed = 7;
    const rand = (): number => ((seed = (seed * 16807) % 2147483647) / 2147483647);
    for (const angle of [0, 1e-9, 1e-4, 0.01, 0.05, 0.0628, 0.07, 0.5, 1.5, 2.6, 3.1]) {
      for (let k = 0; k < 20; k++) {
        axis.set(rand() - 0.5, rand() - 0.5, rand() - 0.5).normalize();
        q.setFromAxisAngle(axis, angle);
        if (k % 2) q.set(-q.x, -q.y, -q.z, -q.w); // the same rotation, the other sign
        want.slerpQuaternions(new Quaternion(), q, 0.5);
        setHalfTurn(got, q);
        expect(Math.abs(got.dot(want)), `angle ${angle}`).toBeCloseTo(1, 12);
        expect(got.length()).toBeCloseTo(1, 14);
        expect(got.w).toBeGreaterThanOrEqual(0);
        // Two halves make the whole turn.
        twice.copy(got).multiply(got);
        expect(Math.abs(twice.dot(q))).toBeCloseTo(1, 12);
      }
    }
    // In place.
    q.setFromAxisAngle(new Vector3(1, 0, 0), 1.2);
    setHalfTurn(q, q);
    expect(q.angleTo(new Quaternion())).toBeCloseTo(0.6, 12);
  });
});
