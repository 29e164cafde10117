"""The `heuristic` baseline: no learning, what a typical web avatar rig does with three trackers.

- Pelvis: upright, turned to the head's heading, below the head: at the rest pelvis height, or
  lower when the head comes down (crouching), behind the head by the rest pose's offset.
- Spine: the pelvis-to-head bend spread evenly over spine1, spine2 and spine3; the head joint
  takes the headset's rotation; neck and collars stay at rest. The root is then placed so the
  head joint is on the headset.
- Arms: analytic two-bone IK to the wrist trackers with a fixed elbow pole (down and back in the
  pelvis frame); the wrist takes the tracker's rotation.
- Legs: the ankles straight under the hips at standing ankle height, toes along the heading,
  knees bent toward a pole in front.

`heuristic-5p` (`heuristic_pose_5p`) is the same rig on the five-point task's positions only (head,
wrists, ankles): the heading from the line across the body (left minus right, hands plus feet:
a stride turns the feet's line one way and the swinging arms' the other), the head and the
wrists turned to it (no orientations are given), and the legs reaching the given ankles with the
same knee pole, what a typical rig does with position-only full-body trackers.

Limbs are placed with the project's limb solver (the swivel read off the pole-rule elbow), so
hands land on the trackers; the pole rule, not the solver, decides where elbows and knees go.
"""

from __future__ import annotations

import numpy as np

from .body import PARENTS, Joint
from .crate_solver import LIMB_BASES, LIMB_PARENTS, body_specs, set_limb_rotations, solve_limbs, swivel_from_pose
from .limb_spec import LimbSpec
from .retarget import forward_kinematics
from .rotations import matrix_to_quat, quat_conjugate, quat_from_rotation_arc, quat_multiply, quat_rotate

ARM_POLE = np.array([0.0, -1.0, -0.6])  # down and back, pelvis frame (the body faces +z)
KNEE_POLE = np.array([0.0, 0.0, 1.0])
SPINE = (Joint.SPINE1, Joint.SPINE2, Joint.SPINE3)


def _heading(q: np.ndarray) -> np.ndarray:
    h = np.zeros_like(q)
    h[:, 1], h[:, 3] = q[:, 1], q[:, 3]
    return h / np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-9)


def _slerp_identity(q: np.ndarray, t: float) -> np.ndarray:
    q = np.where(q[:, 3:4] < 0, -q, q)
    angle = 2 * np.arccos(np.clip(q[:, 3], -1, 1))
    axis = q[:, :3] / np.maximum(np.linalg.norm(q[:, :3], axis=1, keepdims=True), 1e-12)
    h = angle * t / 2
    return np.concatenate([axis * np.sin(h)[:, None], np.cos(h)[:, None]], axis=1)


def _rest_positions(offsets: np.ndarray) -> np.ndarray:
    p = np.zeros((len(offsets), 3))
    for j in range(1, len(offsets)):
        p[j] = p[PARENTS[j]] + offsets[j]
    return p


def _pole_elbow(base, target, l1, l2, pole):
    """Mid-joint positions of two-bone IK toward `pole` (law of cosines)."""
    d = target - base
    dist = np.linalg.norm(d, axis=1)
    dist_c = np.clip(dist, abs(l1 - l2) + 1e-6, l1 + l2 - 1e-6)
    n = d / np.maximum(dist, 1e-9)[:, None]
    a = (l1 * l1 - l2 * l2 + dist_c**2) / (2 * dist_c)
    h = np.sqrt(np.maximum(l1 * l1 - a * a, 0.0))
    side = pole - n * np.sum(pole * n, axis=1, keepdims=True)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-9)
    return base + n * a[:, None] + side * h[:, None]


def heuristic_pose(offsets: np.ndarray, tracker_positions: np.ndarray, tracker_rotations: np.ndarray, ankle_height: float | None = None,
                   ankles: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, 22, 3) and local rotations (T, 22, 4) from trackers (T, 3, 3|4); the
    legs reach `ankles` (T, 2, 3) where given, else stand under the hips."""
    off = np.asarray(offsets, dtype=np.float64)
    tp = np.asarray(tracker_positions, dtype=np.float64)
    tq = np.asarray(tracker_rotations, dtype=np.float64)
    tq = tq / np.linalg.norm(tq, axis=-1, keepdims=True)
    t = tp.shape[0]
    rest = _rest_positions(off)
    floor_to_pelvis = -min(rest[int(Joint.LEFT_FOOT), 1], rest[int(Joint.RIGHT_FOOT), 1])
    head_rest = rest[int(Joint.HEAD)]
    h = _heading(tq[:, 0])
    head = tp[:, 0]
    # Pelvis guess: below the head, at most at standing height.
    pelvis = head - quat_rotate(h, np.broadcast_to(head_rest, (t, 3)))
    pelvis[:, 1] = np.minimum(floor_to_pelvis, head[:, 1] - 0.75 * head_rest[1])
    want = quat_rotate(quat_conjugate(h), head - pelvis)  # pelvis frame
    bend = quat_from_rotation_arc(np.broadcast_to(head_rest / np.linalg.norm(head_rest), (t, 3)), want / np.linalg.norm(want, axis=1, keepdims=True))
    local = np.zeros((t, 22, 4))
    local[..., 3] = 1.0
    local[:, 0] = h
    third = _slerp_identity(bend, 1.0 / 3.0)
    for j in SPINE:
        local[:, int(j)] = third
    # Head joint takes the headset's rotation.
    _, wr = forward_kinematics(off, np.zeros((t, 3)), local)
    neck_world = matrix_to_quat(wr[:, int(Joint.NECK)])
    local[:, int(Joint.HEAD)] = quat_multiply(quat_conjugate(neck_world), tq[:, 0])
    wp0, _ = forward_kinematics(off, np.zeros((t, 3)), local)
    root = head - wp0[:, int(Joint.HEAD)]
    wp, wr = forward_kinematics(off, root, local)
    wq = matrix_to_quat(wr)
    ankle_y = ankle_height if ankle_height is not None else floor_to_pelvis + rest[int(Joint.LEFT_ANKLE), 1]
    specs = body_specs(off)
    target = np.zeros((t, 4, 3))
    target_rot = np.zeros((t, 4, 4))
    target_rot[..., 3] = 1.0
    aim = np.zeros((t, 4, 3))
    swivel = np.zeros((t, 4))
    for limb, base in enumerate(LIMB_BASES):
        if limb < 2:
            target[:, limb], target_rot[:, limb] = tp[:, 1 + limb], tq[:, 1 + limb]
            pole = quat_rotate(h, np.broadcast_to(ARM_POLE, (t, 3)))
        else:
            if ankles is not None:
                target[:, limb] = np.asarray(ankles, dtype=np.float64)[:, limb - 2]
            else:
                target[:, limb] = wp[:, base]
                target[:, limb, 1] = ankle_y
            aim[:, limb] = quat_rotate(h, np.broadcast_to([0.0, -0.45, 1.0], (t, 3)))
            pole = quat_rotate(h, np.broadcast_to(KNEE_POLE, (t, 3)))
        spec = LimbSpec.from_flat(specs[limb])
        elbow = _pole_elbow(wp[:, base], target[:, limb], spec.l1, spec.l2, pole)
        swivel[:, limb], _ = swivel_from_pose(spec, wq[:, PARENTS[base]], wp[:, base], elbow, target[:, limb])
    set_limb_rotations(local, solve_limbs(specs, wq[:, LIMB_PARENTS], wp[:, LIMB_BASES], target, target_rot, swivel, aim))
    wp, _ = forward_kinematics(off, root, local)
    return wp, local


def five_point_heading(points: np.ndarray) -> np.ndarray:
    """(T, 4) heading quaternions (about +y) of five-point frames (T, 5, 3: head, left and right
    wrist, left and right ankle): facing along left x up, the left from `model.point_lateral`
    (hands and feet summed). A frame where it is undefined keeps the frame before's heading (the
    first: +z)."""
    import torch

    from .model import point_lateral

    lat, ok = point_lateral(torch.as_tensor(np.asarray(points, dtype=np.float64)))
    lat, ok = lat.numpy(), ok.numpy()
    # forward = left x up = (-left_z, 0, left_x)
    yaw = np.arctan2(-lat[:, 1], lat[:, 0])
    last = 0.0
    for i in range(len(yaw)):
        if ok[i]:
            last = yaw[i]
        else:
            yaw[i] = last
    q = np.zeros((len(yaw), 4))
    q[:, 1], q[:, 3] = np.sin(yaw / 2), np.cos(yaw / 2)
    return q


def heuristic_pose_5p(offsets: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`heuristic-5p`: the rig from five-point frames (T, 5, 3: head, left and right wrist, left
    and right ankle joints), positions only."""
    p = np.asarray(points, dtype=np.float64)
    h = five_point_heading(p)
    rot = np.repeat(h[:, None], 3, axis=1)
    return heuristic_pose(offsets, p[:, :3], rot, ankles=p[:, 3:5])


__all__ = ["five_point_heading", "heuristic_pose", "heuristic_pose_5p"]
