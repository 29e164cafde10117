"""Correction invariants: wrists and ankles unmoved, every joint inside its range (torso clamped,
limbs re-solved), elbows and knees hinges."""

import numpy as np

from manikin_train.body import LIMB_JOINTS, LIMB_NAMES, Joint
from manikin_train.correction import correct
from manikin_train.crate_solver import joint_angles
from manikin_train.limb_spec import limb_spec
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
    # The synthetic torso is random, far past its ranges: it is clamped, so the head moves.
    assert sum(report.limit_frames["torso"].values()) > 0
    assert report.moved_max["head"] > 0


def test_torso_is_clamped_into_range_and_in_range_rotations_are_kept():
    from manikin_train.body import ROM
    from manikin_train.correction import ball_joint_out_of_range, clamp_ball_joint
    from manikin_train.retarget import TORSO_CHAIN
    from manikin_train.rotations import matrix_to_quat  # noqa: F401

    rng = np.random.default_rng(5)
    q = rng.normal(size=(4000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for j in TORSO_CHAIN:
        rom = ROM[j]
        out, changed = clamp_ball_joint(q, rom)
        assert not ball_joint_out_of_range(out, rom).any(), f"joint {j} left out of range"
        inside = ~ball_joint_out_of_range(q, rom)
        assert inside.any() and (changed == ~inside).all()
        np.testing.assert_array_equal(out[inside], np.where(q[:, 3:4] < 0, -q, q)[inside])
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
        # Clamping an out-of-range rotation twice changes nothing more.
        again, changed_again = clamp_ball_joint(out, rom)
        assert not changed_again.any() or np.abs(again - out).max() < 1e-9


def test_a_torso_past_its_range_is_clamped_and_the_hands_stay_on_the_mocap():
    from manikin_train.body import ROM
    from manikin_train.correction import ball_joint_out_of_range
    from manikin_train.retarget import TORSO_CHAIN

    rng = np.random.default_rng(12)
    pos, rot = synthetic_source(rng, frames=40)
    c = retarget(pos, rot, fps=30, unit_to_metres=1.0)
    # Bend spine2 forward 100 deg (its range allows 50) on every frame.
    half = np.radians(100) / 2
    bend = np.array([np.sin(half), 0, 0, np.cos(half)])
    from manikin_train.rotations import quat_multiply
    c.local_rotations[:, Joint.SPINE2] = quat_multiply(np.broadcast_to(bend, (40, 4)), c.local_rotations[:, Joint.SPINE2])
    before, _ = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    outside = int(ball_joint_out_of_range(c.local_rotations[:, Joint.SPINE2], ROM[Joint.SPINE2]).sum())
    fixed, report = correct(c)
    assert outside >= 35  # the synthetic source's own random torso leaves a few frames inside
    assert report.limit_frames["torso"]["spine2"] == outside
    for j in TORSO_CHAIN:
        assert not ball_joint_out_of_range(fixed.local_rotations[:, j], ROM[j]).any()
    assert report.moved_max["head"] > 0.05
    for limb, (_, _, end) in enumerate(LIMB_JOINTS):
        flags = report.limit_frames[LIMB_NAMES[limb]]
        ok = flags["target_far"] == 0 and flags["target_near"] == 0
        if ok:
            assert np.abs(fixed.positions[:, end] - before[:, end]).max() < 1e-6


def test_a_deep_squat_keeps_its_knees_with_the_hip_twist_measured_from_flexion():
    """HDM05 bd's squat (a clip the correction check used to reject, its knees moved 9.6 cm): the
    hips need far more than 40 degrees of twist measured from the straight-down rest, but stay
    within internal 45 / external 60 measured from 60 degrees of flexion, so the check passes and
    the knees stay near the actor's."""
    from pathlib import Path

    from manikin_train.dataset import load_clip
    from manikin_train.rotations import twist_angle

    fixtures = Path(__file__).parent / "fixtures" / "mocap"
    c, report = load_clip(fixtures / "HDM_bd_squat_60f.amc", asf=fixtures / "HDM_bd.asf", joint_map="hdm05")
    assert report.moved_mean["left_knee"] < 0.01 and report.moved_mean["right_knee"] < 0.03, report.moved_mean
    for limb in (2, 3):
        base, mid, end = LIMB_JOINTS[limb]
        spec = limb_spec(c.offsets, limb)
        from_rest = np.degrees(twist_angle(c.local_rotations[:, base], spec.o1n))
        assert np.abs(from_rest).max() > 75, f"limb {limb}: {np.abs(from_rest).max()}"
        twist = np.degrees(joint_angles(spec, c.local_rotations[:, base], c.local_rotations[:, mid], c.local_rotations[:, end])[:, 0])
        lo, hi = np.degrees(spec.ranges()[0])
        assert twist.min() >= lo - 1e-6 and twist.max() <= hi + 1e-6


def test_a_hip_is_clamped_with_its_twist_measured_from_the_reference():
    """clamp_ball_joint on a hip (augment's limb variation uses it): the swing from rest and the
    twist from the hip's reference both land in range; rotations inside come back unchanged."""
    from manikin_train.body import ROM
    from manikin_train.correction import _swing_twist, _twist_from_reference, ball_joint_out_of_range, clamp_ball_joint
    from manikin_train.rotations import quat_normalize

    rng = np.random.default_rng(5)
    for j in (Joint.LEFT_HIP, Joint.RIGHT_HIP):
        rom = ROM[j]
        q = quat_normalize(rng.normal(size=(400, 4)))
        out, changed = clamp_ball_joint(q, rom)
        assert not ball_joint_out_of_range(out, rom).any()
        inside = ~ball_joint_out_of_range(q, rom)
        assert inside.any() and changed.any()
        assert not changed[inside].any()
        tw = np.degrees(_twist_from_reference(out, rom))
        assert tw.min() >= rom.twist[0] - 1e-6 and tw.max() <= rom.twist[1] + 1e-6
        # The twist from rest alone would have called some of these outside +-40 inside now.
        rest = np.degrees(_swing_twist(out, rom)[1])
        assert np.abs(rest).max() > 45
