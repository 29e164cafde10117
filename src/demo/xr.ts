/**
 * The demo's WebXR mode: "Enter VR" (immersive-vr, local-floor; webxr-polyfill where
 * navigator.xr is missing), the user's own body from first person and in a mirror, the live
 * pipeline driven by the headset and the controllers or tracked hands, a calibration step
 * (squeeze a controller standing straight with the arms out), and recording the session as a
 * track. `?emulate=quest3` installs IWER's Meta Quest 3 emulation (development and tests).
 */
import * as THREE from 'three';
import { Reflector } from 'three/examples/jsm/objects/Reflector.js';
import type { DemoAvatar } from './avatar-slot.js';
import type { Manikin } from '../runtime/manikin.js';
import { XRFrameReader, XRTrackRecorder } from '../runtime/webxr.js';
import type { Track } from '../tracks/track-format.js';
import { RecordingSaver, RecordingStore, type RecordingInfo } from '../tracks/recording-store.js';
import { standingHeight, torsoLength, type Body } from '../body/body-model.js';
import { Joint } from '../body/skeleton.js';

export interface XRMode {
  /** Whether an immersive-vr session can be offered. */
  supported: boolean;
  enter(): Promise<void>;
  calibrate(): string;
  startRecording(): void;
  /** Frames captured so far by the recording in progress (0 when none). */
  recordingFrames(): number;
  stopRecording(): Track | null;
  /** The latest frame the reader produced and the pose solved from it (for the tests). */
  last(): { frame: ReturnType<XRFrameReader['read']> | null; wrist: number[] | null; solved: number[]; accepted: boolean; reason: string | null; valid: boolean; debug: unknown };
  device?: unknown;
}

/** The track format's body fields of a runtime Body. */
function trackBodyOf(b: Body) {
  const len = (j: number) => Math.sqrt(b.offsets[3 * j]! ** 2 + b.offsets[3 * j + 1]! ** 2 + b.offsets[3 * j + 2]! ** 2);
  return {
    height: standingHeight(b),
    boneLengths: { upperArm: len(Joint.left_elbow), forearm: len(Joint.left_wrist), thigh: len(Joint.left_knee), shank: len(Joint.left_ankle), torso: torsoLength(b) },
    offsets: Array.from(b.offsets),
    ankleHeight: b.ankleHeight,
    headTop: b.headTop,
  };
}

export async function setupXR(renderer: THREE.WebGLRenderer, scene: THREE.Scene, manikin: Manikin, avatar: () => DemoAvatar, onStatus: (s: string, error?: boolean) => void): Promise<XRMode> {
  let device: unknown;
  if (new URLSearchParams(location.search).get('emulate') === 'quest3') {
    const iwer = await import('iwer');
    const d = new iwer.XRDevice(iwer.metaQuest3);
    d.installRuntime({ forceInstall: true } as never);
    device = d;
  } else if (!('xr' in navigator)) {
    const { default: WebXRPolyfill } = (await import('webxr-polyfill')) as unknown as { default: new () => unknown };
    new WebXRPolyfill();
  }
  const xr = (navigator as Navigator & { xr?: XRSystem }).xr;
  const supported = !!xr && (await xr.isSessionSupported('immersive-vr').catch(() => false));
  renderer.xr.enabled = true;
  renderer.xr.setReferenceSpaceType('local-floor');

  const mirror = new Reflector(new THREE.PlaneGeometry(1.6, 2.2), { textureWidth: 1024, textureHeight: 1408, color: 0xb8c4cc });
  mirror.position.set(0, 1.1, -1.6);
  mirror.visible = false;
  scene.add(mirror);

  const reader = new XRFrameReader();
  let recorder: XRTrackRecorder | null = null;
  let saver: RecordingSaver | null = null;
  const recordingInfo = (): RecordingInfo => ({
    body: trackBodyOf(manikin.body),
    source: { name: 'manikin-web demo recording' },
    licence: { id: 'CC0-1.0', attribution: 'recorded with the manikin-web demo' },
  });
  let lastFrame: ReturnType<XRFrameReader['read']> | null = null;
  let inXR = false;
  const wrist = new THREE.Vector3();

  renderer.xr.addEventListener('sessionstart', () => {
    inXR = true;
    // Under IWER's emulation three's Reflector stops the emulated frame loop (seen in headless
    // Chromium); the mirror is for real headsets. `?mirror=0` turns it off anywhere.
    const q = new URLSearchParams(location.search);
    mirror.visible = q.get('mirror') !== '0' && q.get('emulate') === null;
    avatar().object.position.set(0, 0, 0);
    // The live body (playback may have left a track's), as the shown avatar needs it.
    manikin.setBody(avatar().fit(manikin.body));
    manikin.reset();
    onStatus('in VR: squeeze a controller standing straight with the arms out to calibrate');
    const session = renderer.xr.getSession()!;
    session.addEventListener('squeeze', () => onStatus(calibrate()));
  });
  renderer.xr.addEventListener('sessionend', () => {
    inXR = false;
    mirror.visible = false;
  });

  function calibrate(): string {
    const f = lastFrame;
    if (!f?.head || !f.left || !f.right) return 'calibration needs the headset and both hands tracked';
    try {
      // The person's measurements; a brought avatar keeps its proportions at the person's height.
      const body = avatar().fit(manikin.calibrate({ head: f.head, left: f.left, right: f.right }));
      manikin.setBody(body);
      return `calibrated: ${body.offsets.length / 3} joints, standing height from the head's height`;
    } catch (e) {
      return (e as Error).message;
    }
  }

  /** Called from the demo's frame loop with the XR frame (when in VR). */
  const onFrame = (time: number, frame: XRFrame | undefined): boolean => {
    if (!inXR || !frame) return false;
    const space = renderer.xr.getReferenceSpace();
    if (!space) return false;
    lastFrame = reader.read(frame, space, time);
    const pose = manikin.update(lastFrame);
    if (pose.valid) avatar().applyPose(pose);
    recorder?.capture(lastFrame);
    saver?.frameAdded();
    return true;
  };
  (renderer.xr as unknown as { manikinOnFrame?: typeof onFrame }).manikinOnFrame = onFrame;

  return {
    supported,
    device,
    async enter() {
      if (!xr) throw new Error('WebXR is not available in this browser');
      const session = await xr.requestSession('immersive-vr', { requiredFeatures: ['local-floor'], optionalFeatures: ['hand-tracking'] });
      await renderer.xr.setSession(session as unknown as XRSession);
    },
    calibrate,
    /** Frames captured so far by the recording in progress (0 when none). */
    recordingFrames: () => (recorder ? recorder.frames : 0),
    startRecording() {
      recorder = new XRTrackRecorder();
      const r = recorder;
      onStatus('recording...');
      // Saved as it goes (IndexedDB), so that a crash or a closed tab keeps all but the frames of the
      // write in flight (the last 0.25 s on an idle page; 0.4-0.7 s at 3 frames a second on a starved one).
      saver = null;
      void RecordingStore.open()
        .then((store) => {
          if (recorder !== r) return;
          saver = new RecordingSaver(store, () => r.recorder, recordingInfo, (e) => onStatus(`recording: not saved as it goes (${e.message}); it is kept in memory until Stop`, true));
        })
        .catch((e: Error) => onStatus(`recording... (${e.message})`, true));
    },
    stopRecording() {
      const s = saver;
      saver = null;
      if (!recorder || recorder.frames === 0) {
        recorder = null;
        void s?.finish();
        return null;
      }
      const track = recorder.toTrack(recordingInfo());
      recorder = null;
      void s?.finish();
      return track;
    },
    last: () => {
      const j = avatar().jointPositions();
      wrist.fromArray(j, 3 * Joint.right_wrist);
      const p = manikin.pose;
      const internals = manikin as unknown as { _outputs: number; _queued: number; _busy: unknown; _nextTick: number; _lastTime: number };
      return { frame: lastFrame, wrist: lastFrame ? wrist.toArray() : null, solved: Array.from(p.worldPositions.subarray(63, 66)), accepted: p.accepted, reason: p.reason, valid: p.valid,
        debug: [internals._outputs, internals._queued, !!internals._busy, internals._nextTick, internals._lastTime, inXR, renderer.xr.isPresenting, performance.now() / 1000] };
    },
  };
}
