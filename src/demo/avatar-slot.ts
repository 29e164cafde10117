/**
 * The demo's main avatar, either the bundled CC0 avatar (ManikinAvatar: it stretches to any
 * body) or one the user brought (HumanoidAvatar: a VRM or humanoid glTF, which keeps its own
 * proportions, scaled to the person). `fit(body)` returns the body the solver must use so that
 * the shown avatar's joints are the solved ones: the person's for the CC0 avatar, the brought
 * avatar's proportions at the person's height for the other.
 */
import type { Object3D } from 'three';
import { Vector3 } from 'three';
import { HumanoidAvatar } from '../avatar/humanoid-avatar.js';
import type { ManikinAvatar } from '../avatar/manikin-avatar.js';
import type { PoseLike } from '../avatar/retarget.js';
import { standingHeight, type Body } from '../body/body-model.js';
import { JOINT_NAMES } from '../body/skeleton.js';

export interface DemoAvatar {
  readonly object: Object3D;
  /** What the status line calls it. */
  readonly label: string;
  applyPose(pose: PoseLike): void;
  /** Fit to a person's body; returns the body the solver must use for this avatar. */
  fit(body: Body): Body;
  /** World positions (22 x 3) of the bones the joints drive (NaN where the rig has none). */
  jointPositions(): number[];
  /** Springs and expressions (VRM), once a display frame. */
  update(dt: number): void;
}

export function bundledAvatar(a: ManikinAvatar): DemoAvatar {
  const v = new Vector3();
  return {
    object: a,
    label: 'the CC0 avatar',
    applyPose: (p) => a.applyPose(p),
    fit: (body) => {
      a.setBody(body);
      return body;
    },
    jointPositions: () => {
      a.updateMatrixWorld(true);
      return a.bones.flatMap((b) => b.getWorldPosition(v).toArray());
    },
    update: () => undefined,
  };
}

export function broughtAvatar(a: HumanoidAvatar, name: string): DemoAvatar {
  const v = new Vector3();
  const kind = { 'vrm-1': 'VRM 1.0', 'vrm-0': 'VRM 0.x', manikin: 'glTF (manikin bones)', mixamo: 'glTF (Mixamo bones)', 'vrm-names': 'glTF (VRM bone names)', custom: 'glTF' }[a.kind];
  return {
    object: a,
    label: `${name} (${kind})`,
    applyPose: (p) => a.applyPose(p),
    fit: (body) => a.fitTo(standingHeight(body)),
    jointPositions: () => {
      a.updateMatrixWorld(true);
      return JOINT_NAMES.flatMap((j) => {
        const b = a.bone(j);
        return b ? b.getWorldPosition(v).toArray() : [Number.NaN, Number.NaN, Number.NaN];
      });
    },
    update: (dt) => a.update(dt),
  };
}
