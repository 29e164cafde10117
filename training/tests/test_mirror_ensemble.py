"""The mirror ensemble (`mirror_ensemble.py`): its reflection of the trackers and of the outputs
is what the data pipeline gives for a mirrored clip (checked on the ground truth, so a swapped
side or a wrong sign would fail here), reflecting twice is the identity, the mean is the
normalised quaternion sum, and a model run with it is the mean of its two runs. The cases in
tests/vectors/mirror-ensemble.json are read by the TypeScript runtime's test too; regenerate them
with `python tests/test_mirror_ensemble.py` (from training/) after changing the rule on purpose."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from manikin_train import mirror_ensemble as me  # noqa: E402
from manikin_train.augment import mirror  # noqa: E402
from manikin_train.dataset import load_clip  # noqa: E402
from manikin_train.model import matrix_to_quat, quat_to_matrix  # noqa: E402
from manikin_train.training_data import frame_set  # noqa: E402

VECTORS = Path(__file__).resolve().parents[2] / "tests" / "vectors" / "mirror-ensemble.json"
KEYS = ("root_rotation", "torso_rotations", "swivel_cos_sin", "ankle_targets", "toe_directions", "contacts")
FIVE_KEYS = ("root_rotation", "torso_rotations", "wrist_rotations", "swivel_cos_sin", "toe_directions", "contacts")


def _truth(fs) -> dict:
    a = fs.arrays
    return {"root_rotation": quat_to_matrix(torch.as_tensor(a["root_rotation"], dtype=torch.float64)),
            "torso_rotations": quat_to_matrix(torch.as_tensor(a["torso_rotations"], dtype=torch.float64)),
            **{k: torch.as_tensor(a[k], dtype=torch.float64) for k in ("swivel_cos_sin", "ankle_targets", "toe_directions")},
            "contacts": torch.as_tensor(a["contacts"], dtype=torch.float64)}


@pytest.fixture(scope="module")
def clip_sets():
    from test_pipeline import BANDAI

    clip, _ = load_clip(BANDAI)
    return frame_set([clip], 1.6715), frame_set([mirror(clip)], 1.6715)


def test_the_reflection_is_what_the_pipeline_gives_for_a_mirrored_clip(clip_sets):
    fs, fm = clip_sets
    pos, rot = me.mirror_trackers(fs.arrays["tracker_positions"], fs.arrays["tracker_rotations"])
    assert np.abs(pos - fm.arrays["tracker_positions"]).max() < 1e-6
    assert np.abs(np.abs((rot * fm.arrays["tracker_rotations"]).sum(-1)) - 1).max() < 1e-6
    # The five points (the trackers and the ankles) likewise.
    points = np.concatenate([fs.arrays["tracker_positions"], fs.arrays["ankle_targets"]], axis=1)
    mirrored = np.concatenate([fm.arrays["tracker_positions"], fm.arrays["ankle_targets"]], axis=1)
    assert np.abs(me.mirror_points(points) - mirrored).max() < 1e-6
    # The mirrored clip's ground truth reflected back is the clip's own; the wrists' world
    # rotations (what the five-point kinds predict) are the wrist trackers'.
    back, own = me.mirror_outputs({**_truth(fm), "wrist_rotations": _wrists(fm)}), {**_truth(fs), "wrist_rotations": _wrists(fs)}
    for k in KEYS + ("wrist_rotations",):
        assert (back[k] - own[k]).abs().max() < 1e-5, k


def _wrists(fs):
    return quat_to_matrix(torch.as_tensor(fs.arrays["tracker_rotations"][:, 1:], dtype=torch.float64))


def test_reflecting_twice_is_the_identity_and_a_mirror_symmetric_pair_averages_to_itself():
    rng = np.random.default_rng(5)
    out = _random_outputs(rng, 6)
    twice = me.mirror_outputs(me.mirror_outputs(out))
    for k in KEYS:
        assert (twice[k] - torch.as_tensor(out[k])).abs().max() < 1e-12, k
    same = me.average(out, {k: v.numpy() for k, v in me.mirror_outputs(out).items()})
    for k in KEYS:
        assert (same[k] - torch.as_tensor(out[k])).abs().max() < 1e-9, k


def test_the_mean_rotation_is_the_normalised_quaternion_sum_on_one_hemisphere():
    # Two turns about y by 20 and 60 degrees average to 40, whichever sign the quaternions have.
    def turn(deg):
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        return torch.tensor([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=torch.float64)
    m = me._mean_rotation(turn(20)[None], turn(60)[None])[0]
    assert (m - turn(40)).abs().max() < 1e-12
    m = me._mean_rotation(turn(170)[None], turn(-170)[None])[0]  # across the half turn
    assert (m - turn(180)).abs().max() < 1e-12


@pytest.mark.parametrize("kind", ["manikin", "manikin-5p", "manikin-l", "manikin-l5p"])
def test_a_model_with_the_ensemble_is_the_mean_of_its_two_runs(tmp_path, clip_sets, kind):
    from manikin_train.evaluate import OnnxModel, TorchModel
    from manikin_train.export import export_onnx
    from manikin_train.model import ModelConfig, StreamingModel

    torch.manual_seed(0)
    offline = kind.startswith("manikin-l")
    extra = {"offline_window": 40, "offline_overlap": 10} if offline else {"prime_steps": 3}
    net = StreamingModel(ModelConfig(kind=kind, hidden=16, layers=1, **extra))
    path = export_onnx(net, tmp_path / "m.onnx")
    torch.save({"model": net.state_dict(), "config": {"model": net.config.as_dict()}}, tmp_path / "m.pt")
    fs, _ = clip_sets
    a = fs.arrays
    frames = [np.concatenate([a["tracker_positions"], a["ankle_targets"]], axis=1).astype(np.float64)] if "5p" in kind else \
        [a["tracker_positions"].astype(np.float64), a["tracker_rotations"].astype(np.float64)]
    keys = FIVE_KEYS if "5p" in kind else KEYS
    for runner in (OnnxModel, TorchModel):
        source = path if runner is OnnxModel else tmp_path / "m.pt"
        on, off = runner(source), runner(source, mirror_ensemble=False)
        assert on.mirror_ensemble and not off.mirror_ensemble
        got = on.run(frames, 1.0)
        plain = off.run(frames, 1.0)
        mirrored = off.run(me.mirror_frames(frames), 1.0)
        # The offline kind averages each window with its mirror before the windows are blended
        # (as the runtime does), which is not the mean of the two blended runs where windows
        # overlap; where one window holds the frames alone (the first 20 of the 60 here) it is.
        want = me.average({k: v[0] for k, v in plain.items()}, {k: v[0] for k, v in mirrored.items()})
        # The blend also keeps (cos, sin) and toe directions unit vectors: compared as directions.
        alone = slice(0, 20) if offline else slice(None)
        unit = (lambda v: v / v.norm(dim=-1, keepdim=True)) if offline else (lambda v: v)  # noqa: E731
        for k in keys:
            g, w = (unit(got[k][0]), unit(want[k])) if k in ("swivel_cos_sin", "toe_directions") else (got[k][0], want[k])
            assert (g[alone] - w[alone]).abs().max() < 1e-5, (runner.__name__, k)
        assert (got["toe_directions"] - plain["toe_directions"]).abs().max() > 1e-4  # it did something


def _random_outputs(rng, frames: int) -> dict:
    def rotations(*shape):
        q = rng.normal(size=shape + (4,))
        return quat_to_matrix(torch.as_tensor(q / np.linalg.norm(q, axis=-1, keepdims=True))).numpy()
    ang = rng.uniform(-np.pi, np.pi, (frames, 4))
    toes = rng.normal(size=(frames, 2, 3))
    return {"root_rotation": rotations(frames), "torso_rotations": rotations(frames, 7), "wrist_rotations": rotations(frames, 2),
            "swivel_cos_sin": np.stack([np.cos(ang), np.sin(ang)], -1), "ankle_targets": rng.normal(size=(frames, 2, 3)),
            "toe_directions": toes / np.linalg.norm(toes, axis=-1, keepdims=True), "contacts": rng.uniform(size=(frames, 2))}


def _cases() -> dict:
    rng = np.random.default_rng(20261224)
    pos = rng.normal(size=(5, 3, 3))
    q = rng.normal(size=(5, 3, 4))
    rot = q / np.linalg.norm(q, axis=-1, keepdims=True)
    mp, mr = me.mirror_trackers(pos, rot)
    points = rng.normal(size=(5, 5, 3))
    plain, mirrored = _random_outputs(rng, 5), _random_outputs(rng, 5)
    avg = me.average(plain, mirrored)
    quats = lambda m: matrix_to_quat(torch.as_tensor(m)).numpy()  # noqa: E731
    as_q = lambda d: {**{k: np.asarray(d[k]).tolist() for k in KEYS[2:]}, "root_rotation": quats(d["root_rotation"]).tolist(),  # noqa: E731
                      "torso_rotations": quats(d["torso_rotations"]).tolist(), "wrist_rotations": quats(d["wrist_rotations"]).tolist()}
    return {"about": "The mirror ensemble (training/manikin_train/mirror_ensemble.py; src/runtime/mirror-ensemble.ts): trackers reflected, and the "
                     "ensemble of a frame's outputs (plain) and its mirrored track's (mirrored, as the network gave them). Quaternions (x, y, z, w), w >= 0.",
            "trackers": {"positions": pos.tolist(), "rotations": rot.tolist(), "mirrored_positions": mp.tolist(), "mirrored_rotations": mr.tolist()},
            "points": {"positions": points.tolist(), "mirrored_positions": me.mirror_points(points).tolist()},
            "outputs": {"plain": as_q(plain), "mirrored": as_q(mirrored), "ensemble": as_q({k: v.numpy() for k, v in avg.items()})}}


def _close(a, b, path="") -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, str):
        assert a == b, path
    else:
        assert np.allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12), f"{path}: regenerate with python tests/test_mirror_ensemble.py"


def test_the_shared_vectors_are_current():
    _close(json.loads(VECTORS.read_text()), json.loads(json.dumps(_cases())))


if __name__ == "__main__":
    VECTORS.write_text(json.dumps(_cases(), indent=1) + "\n")
    print(f"wrote {VECTORS}")
