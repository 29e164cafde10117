"""The body assembly's torch twin (root under the head target, the collars' reach assist, soft
knees: pose_assembly.root_from_head, torch_kinematics.reach_collar and soften_reach inside
BodySolver.pose) against the crate's whole-body solves in tests/vectors/body-assembly.json,
sample by sample."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from manikin_train.body import JOINT_COUNT  # noqa: E402
from manikin_train.examples import TORSO_JOINTS  # noqa: E402
from manikin_train.pose_assembly import root_from_head, torso_local  # noqa: E402
from manikin_train.torch_kinematics import BodySolver  # noqa: E402

VECTORS = Path(__file__).resolve().parents[2] / "tests" / "vectors" / "body-assembly.json"
# body_input / body_output layouts (docs/solver-abi.md).
LOCAL, LIMBS, LIMB_LEN, ROOT_FROM_HEAD, REACH_ASSIST, KNEE_SOFTNESS = 3, 91, 11, 135, 136, 137
OUT_WORLD, OUT_ROOT = 88, 162
DOC = json.loads(VECTORS.read_text())


@pytest.mark.parametrize("i", range(len(DOC["cases"])))
def test_torch_twin_assembles_the_body_as_the_crate(i):
    case = DOC["cases"][i]
    x = np.asarray(case["input"], dtype=np.float64)
    y = np.asarray(case["output"], dtype=np.float64)
    assert x[ROOT_FROM_HEAD] == 1.0
    offsets = np.asarray(DOC["bodies"][case["body"]], dtype=np.float64)
    solver = BodySolver(offsets, dtype=torch.float64, reach_assist=bool(x[REACH_ASSIST]), knee_softness=float(x[KNEE_SOFTNESS]))
    t = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float64))[None, None]  # noqa: E731
    local = x[LOCAL:LOCAL + 4 * JOINT_COUNT].reshape(JOINT_COUNT, 4)
    limbs = x[LIMBS:LIMBS + 4 * LIMB_LEN].reshape(4, LIMB_LEN)
    root_q = t(local[0])
    torso_q = t(local[[int(j) for j in TORSO_JOINTS]])
    root = root_from_head(solver.offsets, root_q, torso_local(root_q, torso_q), t(x[:3]))
    wp, _, _ = solver.pose(root, root_q, torso_q, TORSO_JOINTS, t(limbs[:2, 0:3]), t(limbs[:2, 3:7]), t(limbs[:, 7]), t(limbs[2:, 0:3]), t(limbs[2:, 8:11]))
    np.testing.assert_allclose(root[0, 0].numpy(), y[OUT_ROOT:OUT_ROOT + 3], atol=1e-12)
    want = y[OUT_WORLD:OUT_WORLD + 3 * JOINT_COUNT].reshape(JOINT_COUNT, 3)
    err = np.linalg.norm(wp[0, 0].numpy() - want, axis=-1)
    assert err.max() < 1e-7, f"case {i}: joint {int(err.argmax())} off by {err.max():.2e} m"


def test_the_vectors_exercise_every_rule():
    """Some cases turn a collar, some soften a leg, some have the assist off."""
    collars_turned = softened = assist_off = 0
    for case in DOC["cases"]:
        x, y = np.asarray(case["input"]), np.asarray(case["output"])
        assist_off += x[REACH_ASSIST] == 0.0
        collars = y[4 * 13:4 * 15].reshape(2, 4)
        given = x[LOCAL + 4 * 13:LOCAL + 4 * 15].reshape(2, 4)
        collars_turned += int(np.abs(np.abs((collars * given).sum(-1)) - 1.0).max() > 1e-9)
        ankles = y[OUT_WORLD + 3 * 7:OUT_WORLD + 3 * 9].reshape(2, 3)
        targets = x[LIMBS + 2 * LIMB_LEN:LIMBS + 4 * LIMB_LEN].reshape(2, LIMB_LEN)[:, :3]
        softened += int(x[KNEE_SOFTNESS] > 0 and np.linalg.norm(ankles - targets, axis=-1).max() > 1e-6)
    assert collars_turned >= 5 and softened >= 5 and assist_off >= 3
