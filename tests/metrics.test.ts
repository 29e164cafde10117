import { describe, expect, it } from 'vitest';
import { JOINT_COUNT, Joint } from '../src/body/skeleton.js';
import { frameErrors, sequenceMetrics } from '../src/eval/metrics.js';

describe('frameErrors', () => {
  it('gives one frame its mean joint distances (metres): MPJPE over the 22 joints, H-PE over the two wrists', () => {
    const gt = new Float64Array(3 * JOINT_COUNT);
    const pred = new Float64Array(3 * JOINT_COUNT);
    pred.set([0.03, 0.04, 0], 3 * Joint.left_wrist); // 5 cm off
    pred.set([0, 0, 0.22], 3 * Joint.head); // 22 cm off
    pred.set([0.1, 0, 0], 3 * Joint.left_knee); // 10 cm off
    pred.set([0, 0.08, 0], 3 * Joint.left_foot); // 8 cm off
    const e = frameErrors(pred, gt, 0);
    expect(e.mpjpe).toBeCloseTo((0.05 + 0.22 + 0.1 + 0.08) / JOINT_COUNT, 12);
    // The groups by hand: upper body 14 joints (head, wrist), lower body 8 (knee, foot), feet 4 (ankles, feet).
    expect(e.upperPe).toBeCloseTo((0.05 + 0.22) / 14, 12);
    expect(e.lowerPe).toBeCloseTo((0.1 + 0.08) / 8, 12);
    expect(e.handPe).toBeCloseTo(0.025, 12);
    expect(e.footPe).toBeCloseTo(0.02, 12);
  });

  it('agrees with sequenceMetrics: its MPJPE, U-PE, L-PE, H-PE and F-PE are the frames\' means, in cm', () => {
    let seed = 7;
    const rand = () => ((seed = (seed * 16807) % 2147483647) / 2147483647) - 0.5;
    for (const frames of [1, 4]) {
      const gt = Float64Array.from({ length: 3 * JOINT_COUNT * frames }, rand);
      const pred = gt.map((x) => x + 0.1 * rand());
      const seq = sequenceMetrics(pred, gt, frames, 30, new Uint8Array(2 * frames), null);
      const mean = { mpjpe: 0, upperPe: 0, lowerPe: 0, handPe: 0, footPe: 0 };
      for (let t = 0; t < frames; t++) {
        const e = frameErrors(pred, gt, t);
        for (const k of Object.keys(mean) as (keyof typeof mean)[]) mean[k] += (100 * e[k]) / frames;
      }
      expect(seq.MPJPE).toBeCloseTo(mean.mpjpe, 10);
      expect(seq['U-PE']).toBeCloseTo(mean.upperPe, 10);
      expect(seq['L-PE']).toBeCloseTo(mean.lowerPe, 10);
      expect(seq['H-PE']).toBeCloseTo(mean.handPe, 10);
      expect(seq['F-PE']).toBeCloseTo(mean.footPe, 10);
      // And MPJPE as a plain mean over every joint of every frame.
      let all = 0;
      for (let k = 0; k < pred.length; k += 3) all += 100 * Math.hypot(pred[k]! - gt[k]!, pred[k + 1]! - gt[k + 1]!, pred[k + 2]! - gt[k + 2]!);
      expect(seq.MPJPE).toBeCloseTo(all / (frames * JOINT_COUNT), 10);
      expect(seq.MPJPE).toBeGreaterThan(0);
    }
  });
});
