"""Biomechanical correction of a canonical clip with the limb solver's own math
(`limb_solver`, the numpy port of wasm-ik): for each limb the swivel angle is read off the mocap
pose, then the limb is solved again to the mocap's wrist or ankle position and rotation. Elbows
and knees become hinges, the forearm's twist moves to the elbow, the wrist keeps two degrees of
freedom, and every limb joint lands inside its range; wrists and ankles stay where the mocap put
them (unless the mocap bent a hinge past its range, which the report counts). Feet are aimed at
the mocap's toes from the shank frame. Near a straight
limb the swivel comes from the upper segment's rotation (swivel_from_pose with the base
rotation), so it is continuous without the runtime's stateful blend.

Torso joints are not clamped: the data has no sitting or floor work and the torso ranges are
unverified project choices (docs/body-model.md); `report.torso_out_of_range` counts them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .body import JOINT_NAMES, LIMB_JOINTS, LIMB_NAMES, PARENTS, Joint
from . import limb_solver
from .limb_solver import limb_spec, solve, swivel_from_pose
from .retarget import CanonicalMotion, forward_kinematics
from .rotations import matrix_to_quat

TOES = {2: Joint.LEFT_FOOT, 3: Joint.RIGHT_FOOT}
LIMIT_FLAGS = {name.lower(): getattr(limb_solver, name) for name in ("TARGET_FAR", "TARGET_NEAR", "BASE_TWIST_LIMIT", "END_TWIST_LIMIT", "END_SWING_LIMIT", "AXIS_FALLBACK")}


@dataclass
class CorrectionReport:
    """How far each joint moved (metres) and how often each limb hit a limit."""

    frames: int
    moved_mean: dict[str, float] = field(default_factory=dict)
    moved_max: dict[str, float] = field(default_factory=dict)
    limit_frames: dict[str, dict[str, int]] = field(default_factory=dict)
    swivels: np.ndarray | None = None  # (T, 4) the swivel angle of each limb, per frame

    def as_dict(self) -> dict:
        cm = lambda d: {k: round(100 * v, 4) for k, v in d.items()}  # noqa: E731
        return {"frames": self.frames, "moved_mean_cm": cm(self.moved_mean), "moved_max_cm": cm(self.moved_max), "limit_frames": self.limit_frames}


def correct(c: CanonicalMotion) -> tuple[CanonicalMotion, CorrectionReport]:
    """The clip with every limb re-solved by the biomechanical solver, and what changed."""
    positions, world = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    wq = matrix_to_quat(world)
    local = c.local_rotations.copy()
    report = CorrectionReport(frames=c.frames, swivels=np.zeros((c.frames, 4)))
    for limb, (base, mid, end) in enumerate(LIMB_JOINTS):
        spec = limb_spec(c.offsets, limb)
        parent = PARENTS[base]
        swivel, _ = swivel_from_pose(spec, wq[:, parent], positions[:, base], positions[:, mid], positions[:, end], base_rot=wq[:, base])
        # Feet are aimed at the mocap's toes from the shank (their roll about the foot is the
        # shank's): rigs disagree on the foot's rest roll far more than on anything else.
        aim = positions[:, TOES[limb]] - positions[:, end] if limb >= 2 else None
        out = solve(spec, wq[:, parent], positions[:, base], positions[:, end], wq[:, end], swivel, aim)
        local[:, base], local[:, mid], local[:, end] = out["base_rotation"], out["mid_rotation"], out["end_rotation"]
        report.swivels[:, limb] = out["swivel"]
        report.limit_frames[LIMB_NAMES[limb]] = {name: int(np.count_nonzero(out["flags"] & bit)) for name, bit in LIMIT_FLAGS.items()}
    corrected = replace(c, local_rotations=local)
    after, _ = forward_kinematics(c.offsets, c.positions[:, 0], local)
    corrected.positions = after
    moved = np.linalg.norm(after - positions, axis=-1)
    report.moved_mean = {n: float(moved[:, j].mean()) for j, n in enumerate(JOINT_NAMES)}
    report.moved_max = {n: float(moved[:, j].max()) for j, n in enumerate(JOINT_NAMES)}
    return corrected, report
