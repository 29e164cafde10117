"""Correction invariants: wrists and ankles unmoved, every limb joint inside its range, elbows and
knees hinges."""

import numpy as np

from manikin_train.body import LIMB_JOINTS, LIMB_NAMES, Joint
from manikin_train.correction import correct
from manikin_train.limb_solver import joint_angles, limb_spec
from manikin_train.retarget import forward_kinematics, retarget
from test_retarget import synthetic_source


def test_end_effectors_stay_and_limbs_land_in_range():
    rng = np.random.default_rng(11)
    pos, rot = synthetic_source(rng, frames=60)
    c = retarget(pos, rot, fps=30, unit_to_metres=1.0)
    fixed, report = correct(c)
    before, _ = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    after, _ = forward_kinematics(fixed.offsets, fixed.positions[:, 0], fixed.local_rotations)
    assert np.abs(after - fixed.positions).max() < 1e-9
    for limb, (base, mid, end) in enumerate(LIMB_JOINTS):
        spec = limb_spec(c.offsets, limb)
        moved = np.linalg.norm(after[:, end] - before[:, end], axis=-1)
        # The solver keeps the end on the mocap's end unless the mocap bent the hinge past its range.
        clamped = report.limit_frames[LIMB_NAMES[limb]]
        if clamped["target_near"] == 0 and clamped["target_far"] == 0:
            assert moved.max() < 1e-6, f"limb {limb} end moved {moved.max()}"
        angles = joint_angles(spec, fixed.local_rotations[:, base], fixed.local_rotations[:, mid], fixed.local_rotations[:, end])
        ranges = spec.ranges()
        for k in range(5):
            assert np.all(angles[:, k] >= ranges[k][0] - 1e-9) and np.all(angles[:, k] <= ranges[k][1] + 1e-9), f"limb {limb} dof {k}"
        # The bases and everything above them are untouched.
        assert np.abs(after[:, base] - before[:, base]).max() < 1e-12
    assert np.abs(after[:, Joint.HEAD] - before[:, Joint.HEAD]).max() < 1e-12
    assert set(report.moved_max) and report.moved_max["left_wrist"] < 0.05
