"""The five-point lateral rule (`model.point_lateral`, the one Python definition, used by the
five-point networks' inputs and the heuristic-5p baseline) against tests/vectors/heading.json,
which the TypeScript runtime's `fivePointLateral` reads too. Regenerate the file with
`python tests/test_heading_vectors.py` (from training/) after changing the rule on purpose."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from manikin_train.heuristic import five_point_heading  # noqa: E402
from manikin_train.model import LATERAL_MIN, point_lateral  # noqa: E402

VECTORS = Path(__file__).resolve().parents[2] / "tests" / "vectors" / "heading.json"


def _cases() -> list[dict]:
    rng = np.random.default_rng(20261217)
    cases = []
    for k in range(40):
        yaw = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        rest = np.array([[0, 1.6, 0], [0.3, 1.0, 0.1], [-0.3, 1.0, 0.1], [0.1, 0.08, 0], [-0.1, 0.08, 0]])
        rest[1:, 2] += rng.normal(0, 0.15, 4)  # arms and legs swinging
        rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        points = rest @ rot.T + [rng.uniform(-2, 2), 0, rng.uniform(-2, 2)]
        cases.append(points)
    # Left and right sums within and beyond LATERAL_MIN of each other seen from above.
    for gap in (0.0, 0.5e-3, 0.9e-3, 1.1e-3, 2e-3):
        p = np.array([[0, 1.6, 0], [0.2, 1.2, 0.0], [-0.2, 1.2, 0.0], [0.0, 0.1, 0.0], [0.0, 0.1, 0.0]])
        p[1, 0] = p[2, 0] = 0.0
        p[1, 0] += gap
        cases.append(p)
    out = []
    for p in cases:
        lat, ok = point_lateral(torch.as_tensor(p, dtype=torch.float64))
        out.append({"points": p.tolist(), "lateral": lat.tolist() if bool(ok) else None})
    return out


def write() -> None:
    doc = {"about": f"Five-point lateral rule: points = head, left wrist, right wrist, left ankle, right ankle (m); lateral = the horizontal unit (x, z) of (left wrist + left ankle) - (right wrist + right ankle), null where its length is at most {LATERAL_MIN} m. Written by training/tests/test_heading_vectors.py from manikin_train.model.point_lateral.",
           "cases": _cases()}
    VECTORS.write_text(json.dumps(doc, indent=1) + "\n")


def test_point_lateral_matches_the_vectors():
    doc = json.loads(VECTORS.read_text())
    assert len(doc["cases"]) >= 40
    for i, c in enumerate(doc["cases"]):
        lat, ok = point_lateral(torch.as_tensor(c["points"], dtype=torch.float64))
        if c["lateral"] is None:
            assert not bool(ok), f"case {i}"
        else:
            assert bool(ok), f"case {i}"
            np.testing.assert_allclose(lat.numpy(), c["lateral"], atol=1e-12, err_msg=f"case {i}")
    assert sum(c["lateral"] is None for c in doc["cases"]) >= 2


def test_heuristic_heading_faces_along_the_lateral_rule():
    doc = json.loads(VECTORS.read_text())
    pts = np.array([c["points"] for c in doc["cases"]])
    q = five_point_heading(pts)
    for i, c in enumerate(doc["cases"]):
        if c["lateral"] is None:
            continue
        yaw = 2 * np.arctan2(q[i, 1], q[i, 3])
        left = np.array([np.cos(yaw), -np.sin(yaw)])  # the heading turns +x (the rest left) to here
        np.testing.assert_allclose(left, c["lateral"], atol=1e-12, err_msg=f"case {i}")


if __name__ == "__main__":
    write()
