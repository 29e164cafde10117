"""Retargeting reproduces the source's global joint positions exactly and expresses rotations
against the canonical T-pose."""

import numpy as np
import pytest

from manikin_train.body import DEFAULT_OFFSETS, JOINT_COUNT, JOINT_NAMES, PARENTS, Joint
from manikin_train.retarget import forward_kinematics, retarget
from manikin_train.rotations import quat_to_matrix


def random_rotations(rng, shape, scale=1.0):
    q = rng.normal(size=shape + (4,))
    q[..., 3] += 1.0 / max(scale, 1e-9)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_to_matrix(q)


def synthetic_source(rng, frames=30, up="y", unit=1.0):
    """A rigid source rig in its own conventions: each bone runs along its parent's local +x
    (like the Bandai rig), with random local rotations; returns global positions and rotations."""
    offsets = np.zeros((JOINT_COUNT, 3))
    for j in range(1, JOINT_COUNT):
        length = np.linalg.norm(DEFAULT_OFFSETS[j]) / unit
        offsets[j] = rng.normal(size=3) * 0.2 * length + np.array([length, 0, 0])
    local = random_rotations(rng, (frames, JOINT_COUNT), scale=0.7)
    pos = np.zeros((frames, JOINT_COUNT, 3))
    rot = np.zeros((frames, JOINT_COUNT, 3, 3))
    pos[:, 0] = rng.normal(size=(frames, 3)) / unit
    rot[:, 0] = local[:, 0]
    for j in range(1, JOINT_COUNT):
        p = PARENTS[j]
        pos[:, j] = pos[:, p] + np.einsum("tij,j->ti", rot[:, p], offsets[j])
        rot[:, j] = rot[:, p] @ local[:, j]
    return pos, rot


@pytest.mark.parametrize("up,unit", [("y", 1.0), ("y", 0.01), ("z", 0.0254 / 0.45)])
def test_positions_are_reproduced_exactly(up, unit):
    rng = np.random.default_rng(3)
    pos, rot = synthetic_source(rng, up=up, unit=unit)
    c = retarget(pos, rot, fps=30, unit_to_metres=unit, up=up)
    fk, _ = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    assert np.abs(fk - c.positions).max() < 1e-9
    # The canonical positions are the source's, converted (axes, units, floor).
    a = np.eye(3) if up == "y" else np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    expect = unit * np.einsum("ij,tkj->tki", a, pos)
    expect[..., 1] -= c.floor_height
    assert np.abs(expect - c.positions).max() < 1e-9


def test_limbs_rest_in_the_t_pose_and_keep_their_lengths():
    rng = np.random.default_rng(4)
    pos, rot = synthetic_source(rng)
    c = retarget(pos, rot, fps=30, unit_to_metres=1.0)
    for j in (Joint.LEFT_ELBOW, Joint.LEFT_WRIST, Joint.RIGHT_ELBOW, Joint.LEFT_KNEE, Joint.RIGHT_ANKLE):
        d = np.asarray(DEFAULT_OFFSETS[j]) / np.linalg.norm(DEFAULT_OFFSETS[j])
        o = c.offsets[j]
        assert np.allclose(o / np.linalg.norm(o), d)
        bone = np.linalg.norm(c.positions[:, j] - c.positions[:, PARENTS[j]], axis=-1)
        assert np.allclose(bone, np.linalg.norm(o))


def test_the_floor_is_under_the_feet():
    rng = np.random.default_rng(5)
    pos, rot = synthetic_source(rng, frames=200)
    c = retarget(pos, rot, fps=30, unit_to_metres=1.0)
    lowest = c.positions[:, [Joint.LEFT_FOOT, Joint.RIGHT_FOOT], 1].min(axis=1)
    legs = np.linalg.norm(c.offsets[Joint.LEFT_KNEE]) + np.linalg.norm(c.offsets[Joint.LEFT_ANKLE])
    default_legs = np.linalg.norm(DEFAULT_OFFSETS[Joint.LEFT_KNEE]) + np.linalg.norm(DEFAULT_OFFSETS[Joint.LEFT_ANKLE])
    # The foot joints sit on average their clearance above the sole: 5% of frames lower.
    assert np.percentile(lowest, 5) == pytest.approx(0.008 * legs / default_legs, abs=1e-12)


def test_bad_input_is_refused_clearly():
    rng = np.random.default_rng(6)
    pos, rot = synthetic_source(rng)
    pos[3, 5, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite source pose"):
        retarget(pos, rot, fps=30, unit_to_metres=1.0)
    with pytest.raises(ValueError, match="up must be"):
        retarget(pos, rot, fps=30, unit_to_metres=1.0, up="x")


def test_torso_neutral_makes_the_measured_posture_identity_and_keeps_positions():
    from manikin_train.retarget import TORSO_CHAIN, measure_torso_neutral

    rng = np.random.default_rng(8)
    pos, rot = synthetic_source(rng, frames=40)
    plain = retarget(pos, rot, fps=30, unit_to_metres=1.0)
    neutral = measure_torso_neutral([plain])
    calibrated = retarget(pos, rot, fps=30, unit_to_metres=1.0, torso_neutral=neutral)
    again = measure_torso_neutral([calibrated])
    for j in TORSO_CHAIN:
        assert abs(again[JOINT_NAMES[j]][3]) > 1 - 1e-9
    fk, _ = forward_kinematics(calibrated.offsets, calibrated.positions[:, 0], calibrated.local_rotations)
    assert np.abs(fk - plain.positions).max() < 1e-9
    # Limbs keep their T-pose rest directions.
    assert np.allclose(calibrated.offsets[Joint.LEFT_ELBOW], plain.offsets[Joint.LEFT_ELBOW])
