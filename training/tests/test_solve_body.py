"""crate_solver.solve_body, the crate's whole-body solve as eval runs it (the runtime's display
update): the shared vectors reproduced, the reach assist's torso bend (REACH.TORSO) reaching a
wrist the given torso leaves out of reach with the spine within its ranges, refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from manikin_train.abi import BODY_INPUT, BODY_OUTPUT, REACH
from manikin_train.body import DEFAULT_OFFSETS, JOINT_COUNT, LIMB_JOINTS, ROM, Joint
from manikin_train.correction import ball_joint_out_of_range
from manikin_train.crate_solver import LimbSolverError, new_state, solve_body
from manikin_train.retarget import forward_kinematics
from manikin_train.rotations import quat_from_axis_angle

VECTORS = Path(__file__).resolve().parents[2] / "tests" / "vectors" / "body-assembly.json"
OFFSETS = np.asarray(DEFAULT_OFFSETS, dtype=np.float64)
WORLD = slice(BODY_OUTPUT.WORLD_POSITIONS, BODY_OUTPUT.WORLD_POSITIONS + 3 * JOINT_COUNT)
LOCAL_OUT = slice(BODY_OUTPUT.LOCAL_ROTATIONS, BODY_OUTPUT.LOCAL_ROTATIONS + 4 * JOINT_COUNT)


def test_the_shared_vectors_are_reproduced():
    doc = json.loads(VECTORS.read_text())
    for case in doc["cases"]:
        got = solve_body(doc["bodies"][case["body"]], np.asarray([case["input"]]))
        np.testing.assert_allclose(got[0], case["output"], atol=1e-12)


def _input(local: np.ndarray, head: np.ndarray, wrists: np.ndarray, reach: float) -> np.ndarray:
    x = np.zeros(BODY_INPUT.LEN)
    x[:3] = head
    x[BODY_INPUT.LOCAL_ROTATIONS : BODY_INPUT.LOCAL_ROTATIONS + 4 * JOINT_COUNT] = local.ravel()
    for limb in range(4):
        at = BODY_INPUT.LIMBS + limb * BODY_INPUT.LIMB_LEN
        x[at : at + 3] = wrists[limb] if limb < 2 else head + np.array([0.1 if limb == 2 else -0.1, -1.4, 0.0])
        x[at + BODY_INPUT.LIMB_TARGET_ROTATION + 3] = 1.0
    x[BODY_INPUT.ROOT_FROM_HEAD] = 1.0
    x[BODY_INPUT.REACH_ASSIST] = reach
    x[BODY_INPUT.KNEE_SOFTNESS] = 0.01
    return x


def test_the_torso_bends_until_the_wrists_are_on_targets_an_upright_torso_leaves_out_of_reach():
    # The truth: spine and neck flexed, arms hanging; given: an upright torso.
    truth = np.zeros((JOINT_COUNT, 4))
    truth[:, 3] = 1.0
    for j, deg in ((Joint.SPINE1, 40), (Joint.SPINE2, 35), (Joint.SPINE3, 25), (Joint.NECK, 30)):
        truth[int(j)] = quat_from_axis_angle([1.0, 0.0, 0.0], np.radians(deg))
    truth[int(Joint.LEFT_SHOULDER)] = quat_from_axis_angle([0.0, 0.0, 1.0], -1.2)
    truth[int(Joint.RIGHT_SHOULDER)] = quat_from_axis_angle([0.0, 0.0, 1.0], 1.2)
    wp, _ = forward_kinematics(OFFSETS, np.array([[0.0, 0.9, 0.0]]), truth[None])
    head = wp[0, int(Joint.HEAD)]
    wrists = wp[0, [LIMB_JOINTS[0][2], LIMB_JOINTS[1][2]]]
    upright = np.zeros((JOINT_COUNT, 4))
    upright[:, 3] = 1.0
    x = np.stack([_input(upright, head, wrists, REACH.COLLARS), _input(upright, head, wrists, REACH.TORSO)])
    y = solve_body(OFFSETS, x, state=new_state(4))
    miss = lambda row: np.linalg.norm(y[row, WORLD].reshape(JOINT_COUNT, 3)[[LIMB_JOINTS[0][2], LIMB_JOINTS[1][2]]] - wrists, axis=-1).max()  # noqa: E731
    assert miss(0) > 0.05
    assert miss(1) < 1e-6
    local = y[1, LOCAL_OUT].reshape(JOINT_COUNT, 4)
    for j in (Joint.SPINE1, Joint.SPINE2, Joint.SPINE3, Joint.HEAD):
        assert not ball_joint_out_of_range(local[int(j)][None], ROM[int(j)])[0]
    np.testing.assert_allclose(y[1, WORLD].reshape(JOINT_COUNT, 3)[int(Joint.HEAD)], head, atol=1e-9)


def test_bad_rows_are_refused_with_their_frame():
    upright = np.zeros((JOINT_COUNT, 4))
    upright[:, 3] = 1.0
    good = _input(upright, np.array([0.0, 1.6, 0.0]), np.zeros((2, 3)), REACH.TORSO)
    bad = good.copy()
    bad[BODY_INPUT.ROOT_FROM_HEAD] = 0.0  # the torso bend needs the root placed from the head
    with pytest.raises(LimbSolverError, match=r"AssemblyInvalid.*row 1"):
        solve_body(OFFSETS, np.stack([good, bad]))
    with pytest.raises(LimbSolverError, match="must be"):
        solve_body(OFFSETS, good)


def test_eval_runs_the_runtime_reach_assist_and_the_one_asked_for():
    """eval's default for a three-point solver model is the torso bend (as the runtime); with
    reach_assist='collars' it is the runtime before it: the hands reach at least as well with the bend."""
    from manikin_train.evaluate import evaluate, tracks_frame_set

    repo = Path(__file__).resolve().parents[2]
    fs = tracks_frame_set([repo / "public" / "tracks" / "02_06.track.json"], 30.0, 1.6715)
    default = evaluate(["manikin-s"], fs)["models"]["manikin-s"]
    torso = evaluate(["manikin-s"], fs, reach_assist="torso")["models"]["manikin-s"]
    collars = evaluate(["manikin-s"], fs, reach_assist="collars")["models"]["manikin-s"]
    assert default == torso
    assert torso["H-PE"] <= collars["H-PE"] + 1e-9
    with pytest.raises(KeyError):
        evaluate(["manikin-s"], fs, reach_assist="elbows")
