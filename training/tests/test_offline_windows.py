"""The offline model's windows (offline_windows.py): the plan, the blend, and no seam."""

import json
from pathlib import Path

import numpy as np
import pytest

from manikin_train.offline_windows import blend_windows, run_windowed, window_starts, window_weights
from manikin_train.rotations import quat_from_axis_angle, quat_to_matrix

VECTORS = Path(__file__).resolve().parents[2] / "tests" / "vectors" / "offline-windows.json"


def test_windows_cover_the_track_and_end_on_its_last_frame():
    assert window_starts(100, 240, 60) == [0]
    assert window_starts(240, 240, 60) == [0]
    assert window_starts(241, 240, 60) == [0, 1]
    assert window_starts(1000, 240, 60) == [0, 180, 360, 540, 720, 760]
    with pytest.raises(ValueError):
        window_starts(10, 20, 20)
    with pytest.raises(ValueError):
        window_starts(0, 20, 5)


def test_shared_vectors_match():
    """The plan and weights every language follows (tests/vectors/offline-windows.json)."""
    doc = json.loads(VECTORS.read_text())
    for case in doc["cases"]:
        starts, w = window_weights(case["frames"], case["window"], case["overlap"])
        assert starts == case["starts"]
        np.testing.assert_allclose(w, np.array(case["weights"]), atol=1e-12)


def test_blend_is_exact_where_windows_agree_and_keeps_units():
    """Windows that agree blend to the same values (rotations through quaternions of either
    sign; unit vectors normalized; positions averaged)."""
    t, window, overlap = 500, 120, 40
    starts, w = window_weights(t, window, overlap)
    angle = np.linspace(0, 3, t)
    q = quat_from_axis_angle(np.tile([0.0, 1.0, 0.0], (t, 1)), angle)
    pos = np.stack([np.sin(angle), angle, np.cos(angle)], -1)
    outs = {"root_rotation": [], "ankle_targets": [], "swivel_cos_sin": []}
    for k, s in enumerate(starts):
        qq = q[s : s + window] * (-1.0 if k % 2 else 1.0)  # the other sign in odd windows
        outs["root_rotation"].append(quat_to_matrix(qq))
        outs["ankle_targets"].append(pos[s : s + window])
        outs["swivel_cos_sin"].append(3.0 * np.stack([np.cos(angle), np.sin(angle)], -1)[s : s + window])
    got = blend_windows({k: np.stack(v) for k, v in outs.items()}, starts, w, t)
    np.testing.assert_allclose(got["root_rotation"], quat_to_matrix(q), atol=1e-12)
    np.testing.assert_allclose(got["ankle_targets"], pos, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(got["swivel_cos_sin"], axis=-1), 1.0, atol=1e-12)


def test_no_seam_where_windows_disagree():
    """Each window's outputs off by its own constant (a model that sees different context): the
    blend moves between them gradually, so the largest step from frame to frame at a window's
    border is no larger than one ramp step of the largest disagreement, and no frame jumps by
    the whole disagreement as a hard cut would."""
    t, window, overlap = 1000, 240, 60
    starts, w = window_weights(t, window, overlap)
    offsets = np.array([0.0, 0.05, -0.04, 0.03, 0.0, 0.05])
    x = np.stack([np.full((window, 1, 3), off) for off in offsets[: len(starts)]])

    def run_batch(windows, prev):
        return {"ankle_targets": x}

    got = run_windowed(run_batch, [np.zeros((t, 3, 3))], window, overlap)["ankle_targets"][:, 0, 0]
    steps = np.abs(np.diff(got))
    assert steps.max() <= 0.09 / (overlap + 1) + 1e-12
    assert steps.max() < 0.25 * 0.09



def test_windows_in_groups_give_the_same_blend():
    """A long track's windows run in groups of at most max_batch: the same outputs as one call."""
    rng = np.random.default_rng(0)
    t = 2000
    pos = rng.normal(size=(t, 3, 3))

    def run_batch(windows, prev):
        w = windows[0]
        return {"ankle_targets": w[:, :, :2] + prev[0][:, None, :2] * 0.5}

    a = run_windowed(run_batch, [pos], 120, 30)
    b = run_windowed(run_batch, [pos], 120, 30, max_batch=1)
    np.testing.assert_allclose(a["ankle_targets"], b["ankle_targets"], atol=1e-12)

CASES = [(1, 240, 60), (100, 240, 60), (241, 240, 60), (500, 120, 40), (37, 10, 3), (25, 10, 0)]


def write_vectors() -> None:
    """`python tests/test_offline_windows.py` (in training/) rewrites the shared vectors."""
    cases = []
    for frames, window, overlap in CASES:
        starts, w = window_weights(frames, window, overlap)
        cases.append({"frames": frames, "window": window, "overlap": overlap, "starts": starts, "weights": w.tolist()})
    about = ("The offline model's windows over a track: each window's first frame and its blend weight per frame "
             "(training/manikin_train/offline_windows.py, src/runtime/offline-windows.ts). Written by "
             "`python tests/test_offline_windows.py` in training/; read by both languages' tests.")
    VECTORS.write_text(json.dumps({"about": about, "cases": cases}) + "\n")


if __name__ == "__main__":
    write_vectors()
