/**
 * WebXR in: the tracker poses of an XRFrame as the runtime's TrackerFrame, and a recorder that
 * captures them into a track.
 *
 * - head: the viewer pose (`XRFrame.getViewerPose`), device 'headset';
 * - a hand with `XRInputSource.hand`: its `wrist` joint pose (`XRFrame.getJointPose`), device
 *   'hand' (WebXR hand tracking gives the wrist directly);
 * - else a controller: its grip pose (`XRFrame.getPose(gripSpace)`), device 'controller', with the
 *   source's profile ids (the grip-to-wrist offset depends on them, see devices.ts).
 * A tracker the frame has no pose for (lost, emulated, out of view) is null.
 *
 * `XRFrameReader.read` reuses one TrackerFrame and its arrays: nothing is allocated here per frame
 * (the browser's pose objects are its own).
 */
import type { HandDevice, HeadDevice } from './devices.js';
import type { TrackerFrame } from './manikin.js';
import { TrackRecorder } from '../tracks/track-recorder.js';

interface Slot {
  position: Float64Array;
  orientation: Float64Array;
  device: HandDevice | HeadDevice;
  profile: readonly string[] | string;
}

function slot(device: HandDevice | HeadDevice): Slot {
  return { position: new Float64Array(3), orientation: new Float64Array([0, 0, 0, 1]), device, profile: [] };
}

function copyPose(s: Slot, t: XRRigidTransform): void {
  const p = t.position;
  const o = t.orientation;
  s.position[0] = p.x;
  s.position[1] = p.y;
  s.position[2] = p.z;
  s.orientation[0] = o.x;
  s.orientation[1] = o.y;
  s.orientation[2] = o.z;
  s.orientation[3] = o.w;
}

export class XRFrameReader {
  private readonly _head = slot('headset');
  private readonly _hands = { left: slot('controller'), right: slot('controller') };
  /** The frame `read` fills (its trackers are these slots, or null). */
  readonly frame: TrackerFrame = { time: 0, head: null, left: null, right: null };

  /**
   * The poses of `xrFrame` in `space` (the session's reference space, e.g. 'local-floor') at
   * `timeMs` (the requestAnimationFrame time), into `this.frame`.
   */
  read(xrFrame: XRFrame, space: XRReferenceSpace, timeMs: number): TrackerFrame {
    const f = this.frame;
    f.time = timeMs / 1000;
    const viewer = xrFrame.getViewerPose(space);
    if (viewer) {
      copyPose(this._head, viewer.transform);
      f.head = this._head as TrackerFrame['head'];
    } else f.head = null;
    f.left = null;
    f.right = null;
    for (const source of xrFrame.session.inputSources) {
      const side = source.handedness;
      if (side !== 'left' && side !== 'right') continue;
      const s = this._hands[side];
      let pose: XRPose | XRJointPose | undefined | null = null;
      if (source.hand) {
        const wrist = source.hand.get('wrist');
        pose = wrist && xrFrame.getJointPose ? xrFrame.getJointPose(wrist, space) : null;
        s.device = 'hand';
      } else if (source.gripSpace) {
        pose = xrFrame.getPose(source.gripSpace, space);
        s.device = 'controller';
        s.profile = source.profiles;
      }
      if (!pose) continue;
      copyPose(s, pose.transform);
      f[side] = s as TrackerFrame['left'];
    }
    return f;
  }
}

/**
 * Records an XR session's tracker poses into a track: `capture(frame)` after each
 * `XRFrameReader.read` (lost trackers are stored as invalid with the last pose), `toTrack(...)`
 * at the end. The devices are the ones seen first (a track stores one device per tracker).
 */
export class XRTrackRecorder {
  private _recorder: TrackRecorder | null = null;
  private readonly _last = { head: slot('headset'), left: slot('controller'), right: slot('controller') };

  get frames(): number {
    return this._recorder?.frames ?? 0;
  }

  /** The recorder (made on the first captured frame, when the devices are known). */
  get recorder(): TrackRecorder | null {
    return this._recorder;
  }

  capture(frame: TrackerFrame): boolean {
    if (!frame.head) return false;
    if (!this._recorder) {
      const dev = (t: TrackerFrame['left']) => (t?.device ?? 'controller') as HandDevice;
      const prof = (t: TrackerFrame['left']) => (t && typeof t.profile !== 'string' && t.profile?.length ? t.profile[0] : typeof t?.profile === 'string' ? t.profile : undefined);
      const lp = prof(frame.left);
      const rp = prof(frame.right);
      this._recorder = new TrackRecorder({ head: 'headset', left: dev(frame.left), right: dev(frame.right), ...(lp ? { leftProfile: lp } : {}), ...(rp ? { rightProfile: rp } : {}) });
    }
    const pick = (k: 'head' | 'left' | 'right') => {
      const t = frame[k];
      const last = this._last[k];
      if (t) {
        for (let i = 0; i < 3; i++) last.position[i] = t.position[i]!;
        for (let i = 0; i < 4; i++) last.orientation[i] = t.orientation[i]!;
      }
      return { position: last.position, rotation: last.orientation, valid: t !== null };
    };
    try {
      this._recorder.push(frame.time, pick('head'), pick('left'), pick('right'));
      return true;
    } catch {
      return false;
    }
  }

  toTrack(info: Parameters<TrackRecorder['toTrack']>[0]): ReturnType<TrackRecorder['toTrack']> {
    if (!this._recorder) throw new Error('XRTrackRecorder.toTrack: nothing has been recorded');
    return this._recorder.toTrack(info);
  }
}
