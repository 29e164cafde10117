"""Biomechanical correction of a canonical clip with the limb solver itself (the wasm-ik crate,
through `crate_solver`): for each limb the swivel angle is read off the mocap
pose, then the limb is solved again to the mocap's wrist or ankle position and rotation. Elbows
and knees become hinges, the forearm's twist moves to the elbow, the wrist keeps two degrees of
freedom, and every limb joint lands inside its range; wrists and ankles stay where the mocap put
them (unless the mocap bent a hinge past its range, which the report counts). Feet are aimed at
the mocap's toes from the shank frame. Near a straight
limb the swivel comes from the upper segment's rotation (swivel_from_pose with the base
rotation), so it is continuous without the runtime's stateful blend.

Torso joints (spine1-3, neck, head, collars) are clamped first, each to its range in the
solver's swing-twist parametrization (`clamp_ball_joint`; ranges and sources in
docs/body-model.md), relative to each rig's neutral posture (retarget's `torso_neutral`). The limbs
are then solved from the clamped torso to the mocap's own wrist and ankle poses, keeping each
limb's swivel as measured in the mocap's own parent frame, so end effectors stay put even where
the torso moved. The head moves where its chain was clamped; the report says how much
(`moved_mean` / `moved_max`) and how many frames each torso joint was clamped
(`limit_frames["torso"]`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .body import JOINT_NAMES, LIMB_JOINTS, LIMB_NAMES, PARENTS, ROM, Joint
from . import crate_solver
from .crate_solver import LIMB_BASES, LIMB_ENDS, LIMB_PARENTS, body_specs, set_limb_rotations, solve_limbs, swivel_from_pose
from .retarget import TORSO_CHAIN, CanonicalMotion, forward_kinematics
from .rotations import matrix_to_quat, quat_conjugate, quat_multiply, quat_rotate, twist_angle

TOES = {2: Joint.LEFT_FOOT, 3: Joint.RIGHT_FOOT}
LIMIT_FLAGS = {name.lower(): getattr(crate_solver, name) for name in ("TARGET_FAR", "TARGET_NEAR", "BASE_TWIST_LIMIT", "END_TWIST_LIMIT", "END_SWING_LIMIT", "AXIS_FALLBACK")}


@dataclass
class CorrectionReport:
    """How far each joint moved (metres) and how often each limb hit a limit."""

    frames: int
    moved_mean: dict[str, float] = field(default_factory=dict)
    moved_max: dict[str, float] = field(default_factory=dict)
    limit_frames: dict[str, dict[str, int]] = field(default_factory=dict)
    swivels: np.ndarray | None = None  # (T, 4) the swivel angle of each limb, per frame
    calibration: dict | None = None  # the rig calibration the clip was retargeted with (dataset.load_clip)

    def as_dict(self) -> dict:
        cm = lambda d: {k: round(100 * v, 4) for k, v in d.items()}  # noqa: E731
        out = {"frames": self.frames, "moved_mean_cm": cm(self.moved_mean), "moved_max_cm": cm(self.moved_max), "limit_frames": self.limit_frames}
        if self.calibration is not None:
            out["calibration"] = self.calibration
        return out


_IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _swing_twist(q: np.ndarray, rom):
    """q (N, 4) with w >= 0, its twist angle about `rom.twist_axis` from the rest pose and its
    swing's components along the two swing axes, plus the axes (t, s1, s2)."""
    t = np.asarray(rom.twist_axis, float)
    s1 = np.asarray(rom.swing_axis, float)
    s2 = np.cross(t, s1)
    q = np.where(q[:, 3:4] < 0, -q, q)
    tw = 2 * np.arctan2(q[:, :3] @ t, q[:, 3])
    sw = quat_multiply(q, np.concatenate([-np.sin(tw / 2)[:, None] * t, np.cos(tw / 2)[:, None]], axis=1))
    sw = np.where(sw[:, 3:4] < 0, -sw, sw)
    return q, tw, sw[:, :3] @ s1, sw[:, :3] @ s2, (t, s1, s2)


def _has_twist_reference(rom) -> bool:
    """Whether `rom.twist` limits the twist from a reference orientation (the hips), not from rest."""
    return tuple(rom.twist_reference) != _IDENTITY


def _twist_from_reference(q: np.ndarray, rom) -> np.ndarray:
    """(N,) the twist of a joint with a twist reference (the hips) that `rom.twist` limits: that
    of `q * reference^-1` about `reference * twist_axis` (docs/body-model.md, "The hip's twist");
    the swing stays measured from rest."""
    ref = np.asarray(rom.twist_reference, float)
    axis = quat_rotate(ref, np.asarray(rom.twist_axis, float))
    return twist_angle(quat_multiply(q, np.broadcast_to(quat_conjugate(ref), q.shape)), axis)


def ball_joint_out_of_range(q: np.ndarray, rom) -> np.ndarray:
    """(N,) bool: local rotations (N, 4) of a 3-DoF joint outside its range, in the solver's
    parametrization: q = swing * twist, the twist about `rom.twist_axis` against `rom.twist`
    (measured from `rom.twist_reference`), the swing's quaternion components along
    `rom.swing_axis` and `twist_axis x swing_axis` against the sines of half `rom.swing1` and
    `rom.swing2`."""
    q, tw, a, b, _ = _swing_twist(q, rom)
    if _has_twist_reference(rom):
        tw = _twist_from_reference(q, rom)
    # A tolerance like the solver's LIMIT_TOLERANCE, so a clamped rotation (on the boundary) is in.
    outside = lambda x, r: (x < r[0] - 1e-9) | (x > r[1] + 1e-9)  # noqa: E731
    return outside(np.degrees(tw), rom.twist) | outside(a, np.sin(np.radians(rom.swing1) / 2)) | outside(b, np.sin(np.radians(rom.swing2) / 2))


def clamp_ball_joint(q: np.ndarray, rom) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (N, 4) of a 3-DoF joint projected into its range (the parametrization of
    `ball_joint_out_of_range`: the twist angle clamped, then each swing quaternion component), and
    the (N,) mask of rotations that changed. Rotations already inside are returned bit for bit.
    With a twist reference the swing is clamped first, its rest twist kept, and then the twist
    from the reference by a turn about the bone (which leaves the swing from rest as it is)."""
    q, tw, a, b, (t, s1, s2) = _swing_twist(q, rom)
    referenced = _has_twist_reference(rom)
    tw_c = tw if referenced else np.clip(tw, *np.radians(rom.twist))
    a_c = np.clip(a, *np.sin(np.radians(rom.swing1) / 2))
    b_c = np.clip(b, *np.sin(np.radians(rom.swing2) / 2))
    changed = (tw_c != tw) | (a_c != a) | (b_c != b)
    w = np.sqrt(np.maximum(0.0, 1.0 - a_c**2 - b_c**2))
    swing = np.concatenate([a_c[:, None] * s1 + b_c[:, None] * s2, w[:, None]], axis=1)
    twist = np.concatenate([np.sin(tw_c / 2)[:, None] * t, np.cos(tw_c / 2)[:, None]], axis=1)
    out = quat_multiply(swing, twist)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    out = np.where(changed[:, None], out, q)
    if referenced:
        # Post-multiplying by a turn about the bone adds its angle to the twist from the reference.
        tr = _twist_from_reference(out, rom)
        tr_c = np.clip(tr, *np.radians(rom.twist))
        turn = tr_c != tr
        d = tr_c - tr
        fix = quat_multiply(out, np.concatenate([np.sin(d / 2)[:, None] * t, np.cos(d / 2)[:, None]], axis=1))
        fix /= np.linalg.norm(fix, axis=1, keepdims=True)
        out = np.where(turn[:, None], fix, out)
        changed = changed | turn
    return out, changed


def correct(c: CanonicalMotion) -> tuple[CanonicalMotion, CorrectionReport]:
    """The clip with the torso clamped to its ranges and every limb re-solved by the
    biomechanical solver onto the mocap's wrists and ankles, and what changed."""
    positions, world = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    wq = matrix_to_quat(world)
    local = c.local_rotations.copy()
    report = CorrectionReport(frames=c.frames)
    report.limit_frames["torso"] = {}
    for j in TORSO_CHAIN:
        local[:, j], changed = clamp_ball_joint(local[:, j], ROM[j])
        report.limit_frames["torso"][JOINT_NAMES[j]] = int(changed.sum())
    clamped_positions, clamped_world = forward_kinematics(c.offsets, c.positions[:, 0], local)
    clamped_wq = matrix_to_quat(clamped_world)
    specs = body_specs(c.offsets)
    swivel = np.stack([swivel_from_pose(specs[limb], wq[:, PARENTS[base]], positions[:, base], positions[:, mid], positions[:, end], base_rot=wq[:, base])[0]
                       for limb, (base, mid, end) in enumerate(LIMB_JOINTS)], axis=1)
    # Feet are aimed at the mocap's toes from the shank (their roll about the foot is the
    # shank's): rigs disagree on the foot's rest roll far more than on anything else.
    aim = np.zeros((c.frames, 4, 3))
    for limb, toe in TOES.items():
        aim[:, limb] = positions[:, toe] - positions[:, LIMB_ENDS[limb]]
    out = solve_limbs(specs, clamped_wq[:, LIMB_PARENTS], clamped_positions[:, LIMB_BASES], positions[:, LIMB_ENDS], wq[:, LIMB_ENDS], swivel, aim)
    set_limb_rotations(local, out)
    report.swivels = out["swivel"].copy()
    for limb, name in enumerate(LIMB_NAMES):
        report.limit_frames[name] = {flag: int(np.count_nonzero(out["flags"][:, limb] & bit)) for flag, bit in LIMIT_FLAGS.items()}
    corrected = replace(c, local_rotations=local)
    after, _ = forward_kinematics(c.offsets, c.positions[:, 0], local)
    corrected.positions = after
    moved = np.linalg.norm(after - positions, axis=-1)
    report.moved_mean = {n: float(moved[:, j].mean()) for j, n in enumerate(JOINT_NAMES)}
    report.moved_max = {n: float(moved[:, j].max()) for j, n in enumerate(JOINT_NAMES)}
    return corrected, report
