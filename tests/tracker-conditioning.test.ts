// The first stage on its own (no network, no solver): refusals, streams, lost and found hands.
import { quat } from 'gl-matrix';
import { describe, expect, it } from 'vitest';
import { defaultBody } from '../src/body/body-model.js';
import { applyOffset, handOffset, headOffset } from '../src/runtime/devices.js';
import { RECOVER_SPEED, TrackerConditioner } from '../src/runtime/tracker-conditioning.js';
import type { FivePointFrame, TrackerFrame } from '../src/runtime/tracker-input.js';

const pose = (x: number, y: number, z: number, q: ArrayLike<number> = [0, 0, 0, 1]) => ({ position: [x, y, z], orientation: Array.from(q) });
/** A standing user at (x, z), hands out in front; `lost` hands omitted. */
function frame(t: number, x = 0, opts: { left?: boolean; right?: boolean; yaw?: number } = {}): TrackerFrame {
  const q = quat.setAxisAngle(quat.create(), [0, 1, 0], opts.yaw ?? 0);
  return {
    time: t,
    head: pose(x, 1.6, 0, q),
    left: opts.left === false ? null : pose(x + 0.25, 1.1, 0.3),
    right: opts.right === false ? null : pose(x - 0.25, 1.1, 0.3),
  };
}
const dist = (a: ArrayLike<number>, ai: number, b: ArrayLike<number>, bi = 0) => Math.hypot(a[ai]! - b[bi]!, a[ai + 1]! - b[bi + 1]!, a[ai + 2]! - b[bi + 2]!);

describe('TrackerConditioner', () => {
  it('moves each device pose to its joint (the device offsets)', () => {
    const c = new TrackerConditioner(false, defaultBody());
    const f = frame(0);
    expect(c.condition(f)).toBeNull();
    const head = new Float64Array(3), headRot = new Float64Array(4), w = new Float64Array(3), wr = new Float64Array(4);
    applyOffset(f.head!.position, f.head!.orientation, headOffset('headset'), head, headRot);
    expect(dist(c.positions, 0, head)).toBeLessThan(1e-12);
    applyOffset(f.left!.position, f.left!.orientation, handOffset('controller', 'left'), w, wr);
    expect(dist(c.positions, 3, w)).toBeLessThan(1e-12);
    for (let k = 0; k < 4; k++) expect(c.rotations[4 + k]).toBeCloseTo(wr[k]!, 12);
    expect(c.tracking.left).toBe('tracked');
  });

  it('refuses bad frames with their reason and changes nothing', () => {
    const c = new TrackerConditioner(false, defaultBody());
    expect(c.condition(frame(1))).toBeNull();
    const before = Float64Array.from(c.positions);
    expect(c.condition(null as never)).toMatch(/no frame/);
    expect(c.condition({ ...frame(2), time: Number.NaN })).toMatch(/frame.time is NaN/);
    // An absurd clock (a tick period added to 1e300 s leaves it unchanged): refused, not looped on.
    expect(c.condition({ ...frame(2), time: 1e300 })).toMatch(/frame.time = 1e\+300 s is beyond 1000000000 s/);
    expect(c.condition(frame(1))).toMatch(/not after the last frame/);
    expect(c.condition({ ...frame(2), head: null })).toMatch(/head not tracked/);
    expect(c.condition({ ...frame(2), left: pose(Number.NaN, 0, 0) })).toMatch(/left/);
    expect(c.condition({ ...frame(2), right: pose(0, 0, 0, [0, 0, 0, 3]) })).toMatch(/right/);
    expect(Array.from(c.positions)).toEqual(Array.from(before));
    expect(c.lastTime).toBe(1);
  });

  it('starts a new stream on the first frame, after a gap, a teleport and a sudden turn', () => {
    const c = new TrackerConditioner(false, defaultBody(), { maxGapSeconds: 0.5, teleportDistance: 0.5, teleportTurnDegrees: 60 });
    const fresh = (f: TrackerFrame) => (c.condition(f), c.fresh);
    expect(fresh(frame(0))).toBe(true);
    expect(fresh(frame(0.1))).toBe(false);
    expect(fresh(frame(0.7))).toBe(true); // a 0.6 s gap
    expect(fresh(frame(0.8, 0.4))).toBe(false); // 0.4 m
    expect(fresh(frame(0.9, 1.0))).toBe(true); // 0.6 m
    expect(fresh(frame(1.0, 1.0, { yaw: (50 * Math.PI) / 180 }))).toBe(false);
    expect(fresh(frame(1.1, 1.0, { yaw: (-20 * Math.PI) / 180 }))).toBe(true); // a 70 degree turn
  });

  it('holds a lost hand with the head, eases it to hanging, and blends it back no faster than RECOVER_SPEED', () => {
    const c = new TrackerConditioner(false, defaultBody(), { holdSeconds: 0.3, relaxSeconds: 0.8, recoverSeconds: 0.25 });
    const dt = 1 / 90;
    let t = 0;
    for (; t < 0.5; t += dt) c.condition(frame(t));
    const seen = Float64Array.from(c.positions.subarray(3, 6));
    // Lost while the user steps 10 cm to the side: held relative to the head.
    c.condition(frame(t, 0.1, { left: false }));
    expect(c.tracking.left).toBe('held');
    expect(dist(c.positions, 3, [seen[0]! + 0.1, seen[1]!, seen[2]!])).toBeLessThan(1e-6);
    const statuses = new Set<string>();
    let last = Float64Array.from(c.positions.subarray(3, 6));
    let biggest = 0;
    for (t += dt; t < 2; t += dt) {
      c.condition(frame(t, 0.1, { left: false }));
      statuses.add(c.tracking.left);
      biggest = Math.max(biggest, dist(c.positions, 3, last));
      last = Float64Array.from(c.positions.subarray(3, 6));
    }
    expect([...statuses]).toEqual(['held', 'easing', 'relaxed']);
    expect(c.positions[4]).toBeLessThan(1.1); // hanging, below where it was held
    expect(biggest).toBeLessThan(0.02); // eased, not jumped
    // Found again: blends back from the relaxed place.
    c.condition(frame(t, 0.1));
    expect(c.tracking.left).toBe('recovering');
    const gap = dist(last, 0, [0.35, 1.1, 0.3]);
    let steps = 0;
    for (t += dt; c.tracking.left === 'recovering'; t += dt, steps++) {
      const before = Float64Array.from(c.positions.subarray(3, 6));
      c.condition(frame(t, 0.1));
      expect(dist(c.positions, 3, before)).toBeLessThan(0.05);
    }
    expect(steps * dt).toBeGreaterThanOrEqual(Math.max(0.25, gap / RECOVER_SPEED) - 2 * dt);
    expect(c.tracking.left).toBe('tracked');
    expect(c.tracking.right).toBe('tracked');
  });

  it('hangs a hand that was never tracked beside the body, turned with the head', () => {
    const c = new TrackerConditioner(false, defaultBody());
    c.condition(frame(0, 0, { right: false, yaw: Math.PI / 2 }));
    expect(c.tracking.right).toBe('relaxed');
    // A headset looks along its -z (WebXR's view direction): turned a quarter about +y it looks
    // along -x, and the body's right is toward -z.
    expect(c.positions[8]).toBeLessThan(-0.1);
    expect(c.positions[7]).toBeLessThan(1.1);
  });

  it('five points: holds a lost ankle where it was in the world and moves it with a teleport', () => {
    const c = new TrackerConditioner(true, defaultBody(), { maxGapSeconds: 0.1, holdSeconds: 0.3 });
    const p = (x: number, y: number, z: number) => ({ position: [x, y, z] });
    const five = (t: number, x: number, ankle: boolean): FivePointFrame => ({
      time: t,
      head: p(x, 1.6, 0),
      left: p(x + 0.3, 1.0, 0.1),
      right: p(x - 0.3, 1.0, 0.1),
      feet: { left: ankle ? p(x + 0.1, 0.08, 0) : null, right: p(x - 0.1, 0.08, 0) },
    });
    expect(c.condition(five(0, 0, true))).toBeNull();
    const ankle = Float64Array.from(c.positions.subarray(9, 12));
    c.condition(five(0.05, 0.05, false));
    expect(c.tracking.leftFoot).toBe('held');
    expect(dist(c.positions, 9, ankle)).toBeLessThan(1e-12); // in the world, not with the head
    c.condition(five(0.1, 0.4, false)); // (within the teleport distance)
    expect(dist(c.positions, 9, ankle)).toBeLessThan(1e-12);
    c.condition(five(0.25, 2.4, false)); // a gap: a new stream 2 m away, still within the hold
    expect(c.fresh).toBe(true);
    expect(c.positions[9]).toBeCloseTo(ankle[0]! + 2.0, 9);
  });

  it('five points: refuses a stream that starts without all five points', () => {
    const c = new TrackerConditioner(true, defaultBody());
    const r = c.condition({ time: 0, head: { position: [0, 1.6, 0] }, left: { position: [0.3, 1, 0] }, right: { position: [-0.3, 1, 0] }, feet: { left: null, right: { position: [0, 0.1, 0] } } });
    expect(r).toMatch(/left/);
  });
});
