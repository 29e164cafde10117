import { describe, expect, it } from 'vitest';
import { TrackPlayer, TrackRecorder, TrackSample, parseTrack, stringifyTrack } from '../src/index.js';

const info = {
  body: { height: 1.75, boneLengths: { upperArm: 0.29, forearm: 0.26, thigh: 0.42, shank: 0.42, torso: 0.5 } },
  source: { name: 'recorder test' },
  licence: { id: 'CC0-1.0', attribution: '' },
};

function pose(t: number, dx: number) {
  const a = 0.3 * t;
  return { position: [dx + 0.1 * t, 1.2, 0.3], rotation: [0, Math.sin(a / 2), 0, Math.cos(a / 2)] };
}

describe('TrackRecorder', () => {
  it('records frames into a valid track that plays back what was recorded', () => {
    const rec = new TrackRecorder({ head: 'headset', left: 'controller', right: 'hand', leftProfile: 'meta-quest-touch-plus' });
    for (let i = 0; i < 2000; i++) {
      const t = i / 90;
      rec.push(t, pose(t, 0), { ...pose(t, 0.2), valid: i !== 7 }, pose(t, -0.2));
    }
    const track = parseTrack(stringifyTrack(rec.toTrack(info)));
    expect(track.frames).toBe(2000);
    expect(track.left.profile).toBe('meta-quest-touch-plus');
    expect(track.left.valid?.[7]).toBe(false);
    expect(track.right.valid).toBeUndefined();
    const s = new TrackPlayer(track).sample(new TrackSample(), 1000 / 90);
    expect(s.positions.left[0]).toBeCloseTo(0.2 + (0.1 * 1000) / 90, 12);
  });

  it('refuses a bad frame with a reason and keeps what it had', () => {
    const rec = new TrackRecorder({ head: 'headset', left: 'controller', right: 'controller' });
    rec.push(0, pose(0, 0), pose(0, 0.2), pose(0, -0.2));
    expect(() => rec.push(0, pose(0, 0), pose(0, 0.2), pose(0, -0.2))).toThrow(/does not come after/);
    expect(() => rec.push(1, { position: [Number.NaN, 0, 0], rotation: [0, 0, 0, 1] }, pose(1, 0.2), pose(1, -0.2))).toThrow(/head.position must be 3 finite numbers/);
    expect(() => rec.push(1, pose(1, 0), { position: [0, 0, 0], rotation: [0, 0, 0, 2] }, pose(1, -0.2))).toThrow(/left.rotation must be a unit quaternion/);
    expect(rec.frames).toBe(1);
    expect(rec.toTrack(info).frames).toBe(1);
    expect(() => new TrackRecorder({ head: 'headset', left: 'hand', right: 'hand' }).toTrack(info)).toThrow(/nothing has been recorded/);
  });
});

describe('trackRate', () => {
  it("is the nominal fps, else the mean rate of the times (a WebXR recording's), else 30", async () => {
    const { trackRate } = await import('../src/tracks/track-frames.js');
    expect(trackRate({ fps: 120, frames: 3, times: [0, 1, 2] })).toBe(120);
    expect(trackRate({ frames: 523, times: Array.from({ length: 523 }, (_, i) => i / 72) })).toBeCloseTo(72, 9);
    expect(trackRate({ frames: 1, times: [5] })).toBe(30);
  });
});
