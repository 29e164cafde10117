/** A track's recorded tracker poses as the runtime's frames (`Manikin.update`, `solveFrames`). */
import type { FeetInput, HandInput, HeadInput, PointInput, TrackerFrame } from '../runtime/manikin.js';
import type { Track } from './track-format.js';
import { createBody, defaultBody, type Body } from '../body/body-model.js';

/**
 * One TrackerFrame per recorded frame; an invalid (lost) tracker becomes null. A track with
 * `feet` entries gives each frame its `feet` too (what five-point mode reads; the head and
 * wrists are then read by position only). Poses are
 * Float64Array views (of one copy of each tracker's arrays), like the WebXR reader's: the
 * runtime's per-frame code then reads one kind of array, which V8 compiles to direct loads (a
 * load that meets several kinds of array can go generic and box every number it reads).
 */
export function trackFrames(track: Track): TrackerFrame[] {
  const out: TrackerFrame[] = [];
  const arrays = {
    head: [Float64Array.from(track.head.positions), Float64Array.from(track.head.rotations)],
    left: [Float64Array.from(track.left.positions), Float64Array.from(track.left.rotations)],
    right: [Float64Array.from(track.right.positions), Float64Array.from(track.right.rotations)],
  } as const;
  const feet = track.feet;
  const feetArrays = feet ? { left: Float64Array.from(feet.left.positions), right: Float64Array.from(feet.right.positions) } : null;
  const foot = (k: 'left' | 'right', i: number): PointInput | null => {
    if (feet![k].valid && feet![k].valid![i] === false) return null;
    return { position: feetArrays![k].subarray(3 * i, 3 * i + 3) };
  };
  for (let i = 0; i < track.frames; i++) {
    const pick = (k: 'head' | 'left' | 'right') => {
      const t = track[k];
      if (t.valid && t.valid[i] === false) return null;
      const [p, r] = arrays[k];
      return {
        position: p.subarray(3 * i, 3 * i + 3),
        orientation: r.subarray(4 * i, 4 * i + 4),
        device: t.device,
        ...(t.profile ? { profile: t.profile } : {}),
      };
    };
    const frame: TrackerFrame = { time: track.times[i]!, head: pick('head') as HeadInput | null, left: pick('left') as HandInput | null, right: pick('right') as HandInput | null };
    if (feet) frame.feet = { left: foot('left', i), right: foot('right', i) } satisfies FeetInput;
    out.push(frame);
  }
  return out;
}

/**
 * The track's body as the runtime's Body: its rest offsets when it has them, else the default
 * body made to its height and bone lengths (createBody).
 */
export function trackBody(track: Track): Body {
  const b = track.body;
  if (b.offsets && b.offsets.length === 66) {
    const d = defaultBody();
    return { offsets: Float64Array.from(b.offsets), ankleHeight: b.ankleHeight ?? d.ankleHeight, headTop: b.headTop ?? d.headTop };
  }
  return createBody({ height: b.height, ...(b.boneLengths ?? {}) });
}

/**
 * A track's frame rate: its nominal `fps`, else the mean rate of its `times` (a WebXR recording
 * has no nominal rate), else 30 for a single frame.
 */
export function trackRate(track: Pick<Track, 'fps' | 'frames' | 'times'>): number {
  if (track.fps !== undefined && track.fps > 0) return track.fps;
  const n = track.frames;
  const span = n > 1 ? track.times[n - 1]! - track.times[0]! : 0;
  return span > 0 ? (n - 1) / span : 30;
}
