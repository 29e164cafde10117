/**
 * A solved recording, the one shape every offline solve returns (`Manikin.solveFrames`, the
 * heuristic baseline's `heuristicMotion`): per frame the pose (frame-major arrays), whether the
 * frame was accepted, whether it started a stream, and why it was refused.
 */
import { JOINT_COUNT } from '../body/skeleton.js';

/** A frame's pose as `store` reads it (ManikinPose, HeuristicRig). */
export interface FramePose {
  readonly rootPosition: ArrayLike<number>;
  readonly localRotations: ArrayLike<number>;
  readonly worldPositions: ArrayLike<number>;
}

export class SolvedMotion {
  readonly times: Float64Array;
  /** frames x 3. */
  readonly rootPositions: Float64Array;
  /** frames x 22 x 4 local rotations (the root's is its world rotation). */
  readonly localRotations: Float64Array;
  /** frames x 22 x 3 world joint positions. */
  readonly worldPositions: Float64Array;
  readonly accepted: Uint8Array;
  readonly resets: Uint8Array;
  readonly reasons: (string | null)[];
  constructor(readonly frames: number) {
    this.times = new Float64Array(frames);
    this.rootPositions = new Float64Array(3 * frames);
    this.localRotations = new Float64Array(4 * JOINT_COUNT * frames);
    this.worldPositions = new Float64Array(3 * JOINT_COUNT * frames);
    this.accepted = new Uint8Array(frames);
    this.resets = new Uint8Array(frames);
    this.reasons = new Array<string | null>(frames).fill(null);
  }
  store(i: number, time: number, pose: FramePose, accepted: boolean): void {
    this.times[i] = time;
    this.rootPositions.set(pose.rootPosition, 3 * i);
    this.localRotations.set(pose.localRotations, 4 * JOINT_COUNT * i);
    this.worldPositions.set(pose.worldPositions, 3 * JOINT_COUNT * i);
    this.accepted[i] = accepted ? 1 : 0;
  }
}
