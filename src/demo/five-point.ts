/**
 * The demo's five-point targets: five spheres (head, wrists, ankles) drawn on the played track's
 * points, and, in "drag the targets" mode, moved with the mouse (three's DragControls) to pose
 * the body live through a five-point pipeline (`createManikin({ mode: 'five-point' })`): every
 * rendered frame is one `update` with the spheres' positions, so the hands and the feet are on
 * the spheres while the network (at its own rate) fills in the rest.
 */
import * as THREE from 'three';
import { DragControls } from 'three/examples/jsm/controls/DragControls.js';
import type { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import type { ManikinAvatar } from '../avatar/manikin-avatar.js';
import type { FivePointFrame, Manikin } from '../runtime/manikin.js';
import type { Track } from '../tracks/track-format.js';
import { applyOffset, handOffset, headOffset } from '../runtime/devices.js';

/** The five points in the network's order: head, left wrist, right wrist, left ankle, right ankle. */
export const POINT_NAMES = ['head', 'left wrist', 'right wrist', 'left foot', 'right foot'] as const;
const COLOURS = [0xe0a526, 0x2f7fd8, 0xd8452f, 0x2f7fd8, 0xd8452f];

const _inPos = new Float64Array(3);
const _inRot = new Float64Array(4);
const _rot = new Float64Array(4);
const _pos = new Float64Array(3);

/**
 * The five points of frame `i` of a track (x, y, z each), or null without `feet` entries: the
 * joints the runtime reads, so a headset or controller pose is moved to its joint by the device's
 * offset first (as `Manikin.update` does), and the spheres sit where the body's head and wrists go.
 */
export function trackPoints(track: Track, i: number, out: Float64Array): Float64Array | null {
  if (!track.feet) return null;
  const trackers = [
    [track.head, headOffset(track.head.device)],
    [track.left, handOffset(track.left.device, 'left', track.left.profile)],
    [track.right, handOffset(track.right.device, 'right', track.right.profile)],
  ] as const;
  trackers.forEach(([t, offset], k) => {
    for (let c = 0; c < 3; c++) _inPos[c] = t.positions[3 * i + c]!;
    for (let c = 0; c < 4; c++) _inRot[c] = t.rotations[4 * i + c]!;
    applyOffset(_inPos, _inRot, offset, _pos, _rot);
    out.set(_pos, 3 * k);
  });
  [track.feet.left.positions, track.feet.right.positions].forEach((p, k) => {
    for (let c = 0; c < 3; c++) out[3 * (3 + k) + c] = p[3 * i + c]!;
  });
  return out;
}

export class FivePointTargets {
  readonly group = new THREE.Group();
  readonly spheres: THREE.Mesh[];
  private readonly _drag: DragControls;
  private _posing = false;
  private _clock = 0;
  private readonly _frame: FivePointFrame;
  private readonly _points = new Float64Array(15);

  constructor(
    camera: THREE.Camera,
    dom: HTMLElement,
    orbit: OrbitControls,
    private readonly _live: Manikin,
    private readonly _avatar: ManikinAvatar,
  ) {
    this.spheres = COLOURS.map((c, k) => {
      const m = new THREE.Mesh(new THREE.SphereGeometry(k === 0 ? 0.05 : 0.04, 20, 14), new THREE.MeshStandardMaterial({ color: c, transparent: true, opacity: 0.8, depthTest: false }));
      m.renderOrder = 3;
      m.name = POINT_NAMES[k]!;
      this.group.add(m);
      return m;
    });
    this.group.visible = false;
    this._drag = new DragControls(this.spheres, camera, dom);
    this._drag.enabled = false;
    this._drag.addEventListener('dragstart', () => void (orbit.enabled = false));
    this._drag.addEventListener('dragend', () => void (orbit.enabled = true));
    const p = (k: number) => ({ position: this._points.subarray(3 * k, 3 * k + 3) });
    this._frame = { time: 0, head: p(0), left: p(1), right: p(2), feet: { left: p(3), right: p(4) } };
  }

  get posing(): boolean {
    return this._posing;
  }

  /** Put the spheres on frame `i` of `track` (false if it has no feet). */
  showTrackFrame(track: Track, i: number, offsetX = 0): boolean {
    if (!trackPoints(track, i, this._points)) return false;
    this.spheres.forEach((s, k) => s.position.set(this._points[3 * k]! + offsetX, this._points[3 * k + 1]!, this._points[3 * k + 2]!));
    return true;
  }

  /** Start or stop posing by dragging (the spheres stay where they are). */
  setPosing(on: boolean): void {
    this._posing = on;
    this._drag.enabled = on;
    if (on) {
      this._live.reset();
      this._clock = 0;
    }
  }

  /**
   * One rendered frame while posing: the live pipeline at `dt` seconds after the last, from the
   * spheres' positions; the avatar takes the pose. Returns the pose's reason when it was not used.
   */
  pose(dt: number): string | null {
    this._clock += Math.min(Math.max(dt, 1e-3), 0.1);
    for (let k = 0; k < 5; k++) {
      const p = this.spheres[k]!.position;
      this._points[3 * k] = p.x;
      this._points[3 * k + 1] = p.y;
      this._points[3 * k + 2] = p.z;
    }
    this._frame.time = this._clock;
    const pose = this._live.update(this._frame);
    if (pose.valid) this._avatar.applyPose(pose);
    return pose.accepted ? null : pose.reason;
  }
}
