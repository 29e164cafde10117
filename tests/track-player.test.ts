import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { TrackPlayer, TrackSample, parseTrack } from '../src/index.js';

const track = parseTrack(readFileSync(new URL('./fixtures/tracks/valid-full.json', import.meta.url), 'utf8'));

describe('TrackPlayer', () => {
  it('samples the recorded frames exactly and interpolates between them', () => {
    const player = new TrackPlayer(track);
    const s = new TrackSample();
    for (let i = 0; i < track.frames; i++) {
      player.sample(s, track.times[i]);
      expect(s.frame).toBe(i);
      for (let k = 0; k < 3; k++) expect(s.positions.left[k]).toBeCloseTo(track.left.positions[3 * i + k]!, 12);
      const q = track.left.rotations.slice(4 * i, 4 * i + 4);
      const dot = q.reduce((a, x, k) => a + x * s.rotations.left[k]!, 0);
      expect(Math.abs(dot)).toBeCloseTo(1, 12);
    }
    const t = 0.5 * (track.times[1]! + track.times[2]!);
    player.sample(s, t);
    expect(s.frame).toBe(1);
    expect(s.fraction).toBeCloseTo(0.5, 12);
    for (let k = 0; k < 3; k++) expect(s.positions.head[k]).toBeCloseTo(0.5 * (track.head.positions[3 + k]! + track.head.positions[6 + k]!), 12);
    expect(Math.hypot(...s.rotations.head)).toBeCloseTo(1, 12);
  });

  it('plays, pauses, seeks and changes speed on its own clock', () => {
    const player = new TrackPlayer(track);
    player.advance(0.1);
    expect(player.time).toBe(track.times[0]);
    player.play().advance(0.01);
    expect(player.time).toBeCloseTo(track.times[0]! + 0.01, 12);
    player.speed = 2;
    player.advance(0.01);
    expect(player.time).toBeCloseTo(track.times[0]! + 0.03, 12);
    player.advance(1e6);
    expect(player.time).toBe(player.end);
    expect(player.playing).toBe(false);
    player.loop = true;
    player.seek(player.end + 0.25 * player.duration);
    expect(player.time).toBeCloseTo(player.start + 0.25 * player.duration, 9);
    player.loop = false;
    player.seek(-1e9);
    expect(player.time).toBe(player.start);
    expect(() => player.seek(Number.NaN)).toThrow(/TrackPlayer.seek: time must be finite/);
  });

  it('reports lost tracking from the track', () => {
    const lost = structuredClone(track);
    lost.left.valid = lost.times.map(() => true);
    lost.right.valid = lost.times.map((_, i) => i !== 2);
    const s = new TrackSample();
    const player = new TrackPlayer(lost);
    player.sample(s, lost.times[2]);
    expect(s.valid.right).toBe(false);
    expect(s.valid.left).toBe(true);
    player.sample(s, 0.5 * (lost.times[1]! + lost.times[2]!));
    expect(s.valid.right).toBe(false);
    player.sample(s, lost.times[1]);
    expect(s.valid.right).toBe(true);
  });
});
