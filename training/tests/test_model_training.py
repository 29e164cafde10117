"""The networks: feature invariance, export parity with onnxruntime, metric definitions on
hand-made cases, the heuristic baseline, and a tiny end-to-end training run whose loss goes down."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from manikin_train.augment import rotate_yaw  # noqa: E402
from manikin_train.body import Body, Joint  # noqa: E402
from manikin_train.dataset import load_clip  # noqa: E402
from manikin_train.evaluate import predict_sequence, tracks_frame_set  # noqa: E402
from manikin_train.metrics import pop_list, rom_violations, sequence_metrics, summarize  # noqa: E402
from manikin_train.model import ModelConfig, StreamingModel, matrix_to_quat, point_features, quat_to_matrix, sixd_to_matrix, tracker_features  # noqa: E402
from manikin_train.train import TrainConfig, train  # noqa: E402
from manikin_train.training_data import frame_set  # noqa: E402
from test_pipeline import BANDAI  # noqa: E402


@pytest.fixture(scope="module")
def clip():
    c, _ = load_clip(BANDAI)
    return c


@pytest.fixture(scope="module")
def trained(tmp_path_factory, clip):
    """A tiny run of each model kind on the fixture clip (seconds)."""
    fs = frame_set([clip, clip], 1.6715)
    out = {}
    for kind in ("manikin", "direct", "manikin-5p", "direct-5p"):
        run = tmp_path_factory.mktemp(kind)
        cfg = TrainConfig(name=kind, model=ModelConfig(kind=kind, hidden=24, layers=1), run_dir=str(run), window=20, batch=4,
                          steps_per_epoch=15, epochs=4, validation_clips=1, seed=3)
        summary = train(cfg, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
        out[kind] = (cfg, summary, run)
    return fs, out


def _yaw(angle):
    return np.array([0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2)])


def test_quaternion_matrix_helpers_round_trip():
    rng = np.random.default_rng(0)
    q = torch.as_tensor(rng.normal(size=(50, 4)))
    q = q / q.norm(dim=-1, keepdim=True)
    m = quat_to_matrix(q)
    assert torch.allclose(m @ m.transpose(-1, -2), torch.eye(3, dtype=m.dtype).expand_as(m), atol=1e-12)
    back = matrix_to_quat(m)
    q = torch.where(q[..., 3:4] < 0, -q, q)
    assert torch.allclose(back, q, atol=1e-9)
    six = m[..., :, :2].transpose(-1, -2).reshape(50, 6)
    assert torch.allclose(sixd_to_matrix(six), m, atol=1e-9)


def test_features_do_not_depend_on_where_the_user_stands_or_faces(clip):
    fs = frame_set([clip], 1.6715)
    ex = fs.clip(0)
    pos = torch.as_tensor(ex["tracker_positions"], dtype=torch.float64)[None]
    rot = torch.as_tensor(ex["tracker_rotations"], dtype=torch.float64)[None]
    f0, _, _ = tracker_features(pos, rot, pos[:, 0], rot[:, 0], torch.ones(1, dtype=torch.float64), 30.0)
    for angle, shift in ((0.7, (2.0, 0.0, -3.0)), (-2.9, (-1.5, 0.0, 0.4))):
        q = torch.as_tensor(_yaw(angle))
        from manikin_train.torch_kinematics import qmul, qrot

        pos2 = qrot(q, pos) + torch.tensor(shift, dtype=torch.float64)
        rot2 = qmul(q.expand_as(rot), rot)
        f1, _, _ = tracker_features(pos2, rot2, pos2[:, 0], rot2[:, 0], torch.ones(1, dtype=torch.float64), 30.0)
        assert torch.allclose(f0, f1, atol=1e-9)


def test_five_point_features_do_not_depend_on_where_the_user_stands_or_faces(clip):
    from manikin_train.torch_kinematics import qrot

    fs = frame_set([clip], 1.6715)
    ex = fs.clip(0)
    pts = torch.as_tensor(np.concatenate([ex["tracker_positions"], ex["ankle_targets"]], axis=1), dtype=torch.float64)[None]
    f0, _, _ = point_features(pts, pts[:, 0], torch.ones(1, dtype=torch.float64), 30.0)
    assert f0.shape[-1] == 32 and torch.isfinite(f0).all()
    for angle, shift in ((0.7, (2.0, 0.0, -3.0)), (-2.9, (-1.5, 0.0, 0.4))):
        q = torch.as_tensor(_yaw(angle))
        pts2 = qrot(q, pts) + torch.tensor(shift, dtype=torch.float64)
        f1, _, _ = point_features(pts2, pts2[:, 0], torch.ones(1, dtype=torch.float64), 30.0)
        assert torch.allclose(f0, f1, atol=1e-9)
    # Left and right on top of each other (no side to face): still a rotation, finite features.
    same = pts.clone()
    same[..., 2, :], same[..., 4, :] = same[..., 1, :], same[..., 3, :]
    f, h, _ = point_features(same, same[:, 0], torch.ones(1, dtype=torch.float64), 30.0)
    assert torch.isfinite(f).all()
    assert torch.allclose(h @ h.transpose(-1, -2), torch.eye(3, dtype=h.dtype).expand_as(h), atol=1e-12)


def test_a_turned_and_moved_track_gives_the_same_body_turned_and_moved(trained, clip):
    """The whole model + solver: within 1 mm, as the issue asks."""
    fs, runs = trained
    from manikin_train.model import load_model
    from manikin_train.evaluate import TorchModel

    _, _, run = runs["manikin"]
    model = TorchModel(run / "best.pt")
    turned = rotate_yaw(clip, 1.1)
    turned.positions = turned.positions + np.array([1.3, 0.0, -0.8])
    fs2 = frame_set([clip, turned], 1.6715)
    a, _ = predict_sequence(model, fs2.clip(0), fs2.offsets[0], float(fs2.scale[0]))
    b, _ = predict_sequence(model, fs2.clip(1), fs2.offsets[1], float(fs2.scale[1]))
    from manikin_train.rotations import quat_rotate

    a_moved = quat_rotate(_yaw(1.1), a) + np.array([1.3, 0.0, -0.8])
    assert np.abs(a_moved - b).max() < 1e-3
    assert load_model(run / "best.pt").config.kind == "manikin"
    # The same for the five-point model (its heading comes from the positions).
    five = TorchModel(runs["manikin-5p"][2] / "best.pt")
    a, _ = predict_sequence(five, fs2.clip(0), fs2.offsets[0], float(fs2.scale[0]))
    b, _ = predict_sequence(five, fs2.clip(1), fs2.offsets[1], float(fs2.scale[1]))
    assert np.abs(quat_rotate(_yaw(1.1), a) + np.array([1.3, 0.0, -0.8]) - b).max() < 1e-3


def test_tiny_training_run_lowers_the_loss_and_resumes(trained):
    fs, runs = trained
    for kind, (cfg, summary, run) in runs.items():
        log = [__import__("json").loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
        assert len(log) == 4 and summary["epochs"] == 4
        assert log[-1]["train"]["total"] < 0.7 * log[0]["train"]["total"], kind
        assert (run / "checkpoint.pt").exists() and (run / "best.pt").exists()
    # Resuming a finished run trains no more and keeps the history.
    cfg, summary, run = runs["manikin"]
    again = train(cfg, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    assert again["epochs"] == 4 and again["final"] == summary["final"]


def test_a_finetune_stage_continues_the_run_with_its_own_weights(tmp_path, clip):
    """The config's `finetune` stage runs after the main one in the same run folder: its epochs
    are logged as stage 1 with the `pop` term, best.pt comes from it, the summary's minutes are
    the whole run's, and resuming the finished run trains no more."""
    import json

    fs = frame_set([clip, clip], 1.6715)
    cfg = TrainConfig(name="ft", model=ModelConfig(kind="manikin", hidden=16, layers=1), run_dir=str(tmp_path), window=12, batch=2,
                      steps_per_epoch=4, epochs=2, validation_clips=1, seed=5, finetune={"epochs": 2, "lr": 1e-4, "weights": {"pop": 10.0}})
    summary = train(cfg, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert [e["stage"] for e in log] == [0, 0, 1, 1]
    assert "pop" not in log[0]["train"] and "pop" in log[2]["train"]
    assert summary["epochs"] == 4 and len(summary["stage_minutes"]) == 2
    assert abs(sum(summary["stage_minutes"]) - summary["minutes"]) < 0.02
    best = __import__("torch").load(tmp_path / "best.pt", weights_only=False)
    assert best["epoch"] in (3, 4)
    again = train(cfg, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    assert again["epochs"] == 4 and again["final"] == summary["final"]
    # A stage appended to the finished run's config resumes it into that stage, its weights over
    # the stage before.
    more = TrainConfig(**{**cfg.__dict__, "finetune": [cfg.finetune, {"epochs": 1, "lr": 1e-4, "weights": {"pop_start": 5.0}}]})
    longer = train(more, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert [e["stage"] for e in log] == [0, 0, 1, 1, 2]
    weights = {**cfg.weights, "pop": 10.0, "pop_start": 5.0}
    terms = {k: v for k, v in log[4]["train"].items() if k != "total"}
    assert "pop_start" in terms and log[4]["train"]["total"] == pytest.approx(sum(weights[k] * v for k, v in terms.items()), rel=1e-5)
    assert longer["epochs"] == 5 and len(longer["stage_minutes"]) == 3
    assert __import__("torch").load(tmp_path / "best.pt", weights_only=False)["epoch"] == 5
    # Each stage boundary's state is kept, for trying other later stages on the same earlier ones.
    boundaries = [__import__("torch").load(tmp_path / f"stage-{k}-start.pt", weights_only=False) for k in (1, 2)]
    assert [(b["epoch"], b["stage"], b["stage_step"]) for b in boundaries] == [(2, 1, 0), (4, 2, 0)]
    with pytest.raises(ValueError, match="finetune"):
        train(TrainConfig(**{**cfg.__dict__, "run_dir": str(tmp_path / "bad"), "finetune": {"speed": 1}}), train_set=fs, val_set=fs, progress=False, log=lambda *_: None)


def test_ema_validates_and_keeps_the_averaged_weights_and_resumes_them(tmp_path, clip):
    """With `ema`, best.pt holds the moving average of the steps' weights (not the last step's),
    the checkpoint carries the average so a resumed run goes on from it, and the validation figure
    logged is the average's."""
    from manikin_train.train import validate
    from manikin_train.training_data import limb_specs

    fs = frame_set([clip, clip], 1.6715)
    cfg = TrainConfig(name="ema", model=ModelConfig(kind="manikin", hidden=16, layers=1), run_dir=str(tmp_path), window=12, batch=2,
                      steps_per_epoch=5, epochs=2, validation_clips=1, seed=5, ema=0.9)
    train(cfg, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    best = torch.load(tmp_path / "best.pt", weights_only=False)
    assert ckpt["ema"]["n_averaged"].item() == 10
    averaged = {k[len("module."):]: v for k, v in ckpt["ema"].items() if k.startswith("module.")}
    assert averaged.keys() == ckpt["model"].keys() == best["model"].keys()
    name = "gru.weight_hh_l0"
    assert not torch.equal(averaged[name], ckpt["model"][name])  # the average is not the last step
    model = StreamingModel(cfg.model)
    model.load_state_dict(averaged)
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert validate(model, fs, limb_specs(fs.offsets), 1)["MPJPE"] == pytest.approx(log[-1]["val"]["MPJPE"], rel=1e-6)
    if best["epoch"] == 2:
        assert torch.equal(best["model"][name], averaged[name])
    # One more epoch resumes the average (11..15 steps averaged), not a fresh copy of the model.
    longer = TrainConfig(**{**cfg.__dict__, "epochs": 3})
    train(longer, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=False)["ema"]["n_averaged"].item() == 15
    with pytest.raises(ValueError, match="ema"):
        train(TrainConfig(**{**cfg.__dict__, "run_dir": str(tmp_path / "bad"), "ema": 1.5}), train_set=fs, val_set=fs, progress=False, log=lambda *_: None)


def test_the_pop_hinge_counts_a_mid_joint_step_beyond_the_ground_truths():
    import torch

    from manikin_train.train import MIDS, pop_excess

    gt = torch.zeros(1, 3, 22, 3, dtype=torch.float64)
    gt[0, 1:, MIDS[2], 0] = 0.01  # the left knee steps 1 cm, then stays
    wp = gt.clone()
    wp[0, 1:, MIDS[2], 0] = 0.10  # ... and predicted 10 cm: 9 cm over, 7 past the 2 cm margin
    wp[0, 2, MIDS[0], 1] = 0.015  # a left elbow step of 1.5 cm passes
    e = pop_excess(wp, gt)
    assert e.shape == (1, 2, 4)
    assert torch.allclose(e, torch.tensor([[[0.0, 0.0, 7.0, 0.0], [0.0, 0.0, 0.0, 0.0]]], dtype=torch.float64))


def test_the_hand_reach_term_is_the_solved_wrists_distance_from_their_trackers():
    import torch

    from manikin_train.train import WRISTS, hand_miss

    wp = torch.zeros(1, 2, 22, 3, dtype=torch.float64)
    trackers = torch.zeros(1, 2, 3, 3, dtype=torch.float64)
    trackers[0, :, 1:] = 0.3
    wp[0, :, WRISTS] = 0.3  # both hands on their trackers ...
    wp[0, 1, WRISTS[1], 2] = 0.3 - 0.04  # ... but the right one 4 cm short on the second frame
    wp.requires_grad_(True)
    m = hand_miss(wp, trackers)
    assert torch.allclose(m, torch.tensor([[[0.0, 0.0], [0.0, 4.0]]], dtype=torch.float64), atol=1e-3)  # (a 1e-4 cm floor keeps the gradient finite)
    m.sum().backward()
    assert torch.isfinite(wp.grad).all() and wp.grad[0, 1, WRISTS[1], 2] < 0  # pulls the wrist toward the tracker


def test_the_stage_independent_loss_terms_weigh_to_the_same_total(clip):
    """A compiled training step computes every term whatever the stage's weights (one compile for
    every stage) and weighs them outside: the same total and gradients as the stage's own terms."""
    from dataclasses import replace

    import torch

    from manikin_train.train import gather_windows, limb_specs, loss_terms, losses, make_solver, network_inputs, predict_pose, primed, weighted_losses

    fs = frame_set([clip, clip], 1.6715)
    cfg = TrainConfig(model=ModelConfig(kind="manikin", hidden=24, layers=1))
    torch.manual_seed(0)
    model = StreamingModel(cfg.model)
    batch = gather_windows(fs, np.array([0, 1]), np.array([5, 9]), 12)
    out, _ = model(*primed(*network_inputs(cfg.model, batch), 0), batch["scale"], model.initial_state(2))
    solver = make_solver(limb_specs(fs.offsets), np.array([0, 1]), fs.offsets, cfg.model.knee_softness)
    wp, _ = predict_pose(cfg.model, out, solver, batch["tracker_positions"], batch["tracker_rotations"], batch["feet"])
    for weights in (cfg.weights, {**cfg.weights, "pop": 30.0, "pop_start": 5.0}, {**cfg.weights, "hand_reach": 20.0}):
        own = losses(replace(cfg, weights=weights), out, wp, batch)
        every = weighted_losses(weights, loss_terms(cfg.model, out, wp, batch, None))
        assert set(own) <= set(every) and {"pop", "pop_start", "hand_reach"} <= set(every)
        assert torch.allclose(own["total"], every["total"], rtol=1e-6, atol=1e-6)
        g_own = torch.autograd.grad(own["total"], model.head[-1].bias, retain_graph=True)[0]
        g_every = torch.autograd.grad(every["total"], model.head[-1].bias, retain_graph=True)[0]
        assert torch.allclose(g_own, g_every, rtol=1e-5, atol=1e-7)


def test_the_model_card_names_each_fine_tuning_stage(trained, tmp_path):
    from manikin_train.export import export_onnx, model_card
    from manikin_train.model import load_model

    _, runs = trained
    _, summary, run = runs["manikin"]
    model = load_model(run / "best.pt")
    path = export_onnx(model, tmp_path / "m.onnx")
    summary = {**summary, "stage_minutes": [1.0, 0.5, 0.25]}
    card = model_card("m", model, summary, None, path, [{"weights": {"pop": 30.0}}, {"weights": {"pop_start": 5.0}}])
    assert "fine-tuning with loss weights pop 30; then pop_start 5" in card
    card = model_card("m", model, {**summary, "stage_minutes": [1.0, 0.5]}, None, path, {"weights": {"pop": 30.0}})
    assert "fine-tuning with loss weights pop 30)" in card


def test_onnx_export_matches_torch(trained, tmp_path):
    pytest.importorskip("onnxruntime")
    from manikin_train.export import check_parity, export_onnx
    from manikin_train.model import load_model

    _, runs = trained
    for kind, (_, _, run) in runs.items():
        model = load_model(run / "best.pt")
        path = export_onnx(model, tmp_path / f"{kind}.onnx")
        assert check_parity(model, path) < 1e-4
        import onnx

        m = onnx.load(str(path))
        assert m.opset_import[0].version >= 17
        meta = {p.key: p.value for p in m.metadata_props}
        assert meta["manikin.kind"] == kind and "state" in [i.name for i in m.graph.input] and "state_out" in [o.name for o in m.graph.output]


def test_cards_only_without_the_run_rewrites_just_the_metrics_table(tmp_path):
    from manikin_train.export import export_run

    results, out = tmp_path / "results", tmp_path / "models"
    results.mkdir()
    out.mkdir()
    (out / "m.md").write_text("# m\n\nintro\n\n| set | MPJPE | Pops |\n|---|---|---|\n| old (1 sequences, 2 frames) | 9.000 | 1.000 |\n\nafter\n")
    (results / "eval-people-test.json").write_text(json.dumps({"tracks": ["people-test"], "result": {"sequences": 3, "frames": 40, "models": {"m": {"MPJPE": 1.5, "Pops": 0.0}, "other": {"MPJPE": 2.0, "Pops": 1.0}}}}))
    got = export_run("m", tmp_path / "no-run", out, results_dir=results, cards_only=True)
    assert got["metrics_only"]
    assert (out / "m.md").read_text() == "# m\n\nintro\n\n| set | MPJPE | Pops |\n|---|---|---|\n| people-test (3 sequences, 40 frames) | 1.500 | 0.000 |\n\nafter\n"
    with pytest.raises(FileNotFoundError, match="no card"):
        export_run("absent", tmp_path / "no-run", out, results_dir=results, cards_only=True)


def test_export_refuses_a_run_that_left_people_out(trained, tmp_path):
    import shutil

    from manikin_train.export import export_run

    _, runs = trained
    _, _, run = next(iter(runs.values()))
    fold = tmp_path / "fold"
    shutil.copytree(run, fold)
    config = json.loads((fold / "config.json").read_text()) if (fold / "config.json").exists() else {}
    (fold / "config.json").write_text(json.dumps({**config, "holdout_people": ["hdm05:mm"]}))
    with pytest.raises(ValueError, match="left hdm05:mm out of training"):
        export_run("manikin-s", fold, tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("temporal", ["gru", "conv"])
def test_offline_export_runs_windows_like_torch(temporal, tmp_path, clip):
    """manikin-l exports without state (a window starts from zero inside the graph), its ONNX
    outputs match torch's on a batch of windows, and the eval's ONNX runner (blended windows
    through onnxruntime) gives the torch runner's outputs on a track of several windows."""
    pytest.importorskip("onnxruntime")
    import onnx

    from manikin_train.evaluate import OnnxModel, TorchModel
    from manikin_train.export import check_parity, export_onnx

    torch.manual_seed(1)
    model = StreamingModel(ModelConfig(kind="manikin-l", temporal=temporal, hidden=16, layers=2, offline_window=24, offline_overlap=8)).eval()
    path = export_onnx(model, tmp_path / "l.onnx")
    assert check_parity(model, path) < 1e-4
    m = onnx.load(str(path))
    assert [i.name for i in m.graph.input] == ["tracker_positions", "tracker_rotations", "prev_positions", "prev_rotations", "scale"]
    assert "state_out" not in [o.name for o in m.graph.output]
    ckpt = tmp_path / "l.pt"
    torch.save({"config": {"model": model.config.as_dict()}, "model": model.state_dict()}, ckpt)
    fs = frame_set([clip], 1.6715)
    ex = fs.clip(0)
    frames = [np.asarray(ex["tracker_positions"], dtype=np.float64), np.asarray(ex["tracker_rotations"], dtype=np.float64)]
    t = len(frames[0])
    assert t > 2 * 24  # several windows
    a = OnnxModel(path).run(frames, 1.0)
    b = TorchModel(ckpt).run(frames, 1.0)
    for k in b:
        assert a[k].shape == b[k].shape == (1, t) + b[k].shape[2:]
        assert float((a[k] - b[k]).abs().max()) < 1e-4, k


def test_offline_five_point_exports_and_runs_windows(tmp_path, clip):
    """manikin-l5p: five-point inputs (no state), manikin-5p's outputs, the same runs in ONNX and torch."""
    pytest.importorskip("onnxruntime")
    import onnx

    from manikin_train.evaluate import OnnxModel, TorchModel
    from manikin_train.export import check_parity, export_onnx

    torch.manual_seed(2)
    model = StreamingModel(ModelConfig(kind="manikin-l5p", hidden=16, layers=1, offline_window=24, offline_overlap=8)).eval()
    assert model.config.five_point and model.config.offline and model.config.bidirectional
    path = export_onnx(model, tmp_path / "l5p.onnx")
    assert check_parity(model, path) < 1e-4
    m = onnx.load(str(path))
    assert [i.name for i in m.graph.input] == ["point_positions", "prev_points", "scale"]
    assert "wrist_rotations" in [o.name for o in m.graph.output] and "state_out" not in [o.name for o in m.graph.output]
    ckpt = tmp_path / "l5p.pt"
    torch.save({"config": {"model": model.config.as_dict()}, "model": model.state_dict()}, ckpt)
    ex = frame_set([clip], 1.6715).clip(0)
    points = np.concatenate([ex["tracker_positions"], ex["joint_positions"][:, [7, 8]]], axis=1).astype(np.float64)
    a = OnnxModel(path).run([points], 1.0)
    b = TorchModel(ckpt).run([points], 1.0)
    for k in b:
        assert float((a[k] - b[k]).abs().max()) < 1e-4, k


def test_hands_are_on_the_trackers_for_manikin(trained):
    fs, runs = trained
    from manikin_train.evaluate import TorchModel

    from manikin_train.limb_spec import limb_spec

    # With the mirror ensemble (the default) and without: the tiny model's torso differs, and so
    # how many frames leave the hands in reach; wherever they are in reach, they are reached.
    for mirror, least in ((False, 20), (True, 1)):
        model = TorchModel(runs["manikin"][2] / "best.pt", mirror_ensemble=mirror)
        ex = fs.clip(0)
        wp, _ = predict_sequence(model, ex, fs.offsets[0], float(fs.scale[0]))
        # Wherever the predicted shoulder leaves the wrist tracker in reach, the hand is on it.
        checked = 0
        for k, shoulder in enumerate((int(Joint.LEFT_SHOULDER), int(Joint.RIGHT_SHOULDER))):
            d_max = limb_spec(fs.offsets[0], k).d_max
            reach = np.linalg.norm(ex["tracker_positions"][:, 1 + k] - wp[:, shoulder], axis=-1)
            # (The reach assist brings a shoulder to 1e-4 inside full reach.)
            ok = reach < d_max * (1 - 1e-5)
            miss = np.linalg.norm(wp[:, 20 + k] - ex["tracker_positions"][:, 1 + k], axis=-1)
            if ok.any():
                assert miss[ok].max() < 1e-5
            checked += int(ok.sum())
        assert checked >= least, mirror


def test_hands_and_feet_are_on_their_points_for_manikin_5p(trained):
    """Five points: the wrists and the ankles are solved onto the given positions wherever the
    predicted shoulder and hip leave them in reach (the soft knees draw an ankle in only within
    the model's knee_softness of full reach)."""
    fs, runs = trained
    from manikin_train.evaluate import TorchModel
    from manikin_train.limb_spec import limb_spec

    model = TorchModel(runs["manikin-5p"][2] / "best.pt")
    assert model.config["kind"] == "manikin-5p"
    ex = fs.clip(0)
    wp, _ = predict_sequence(model, ex, fs.offsets[0], float(fs.scale[0]))
    soft = model.config["knee_softness"]
    checked = 0
    for limb, (base, end, target) in enumerate(((16, 20, ex["tracker_positions"][:, 1]), (17, 21, ex["tracker_positions"][:, 2]),
                                                (1, 7, ex["ankle_targets"][:, 0]), (2, 8, ex["ankle_targets"][:, 1]))):
        d_max = limb_spec(fs.offsets[0], limb).d_max
        reach = np.linalg.norm(target - wp[:, base], axis=-1)
        ok = reach < (d_max * (1 - 1e-5) if limb < 2 else d_max - soft)
        miss = np.linalg.norm(wp[:, end] - target, axis=-1)
        if ok.any():
            assert miss[ok].max() < 1e-5, limb
        checked += int(ok.sum())
    assert checked > 40
    with pytest.raises(ValueError, match="feet"):
        predict_sequence(model, {**ex, "ankle_targets": np.full_like(ex["ankle_targets"], np.nan)}, fs.offsets[0], float(fs.scale[0]))


def _still(frames=20, offset=(0.0, 0.0, 0.0)):
    body = np.asarray(Body.default().offsets)
    from manikin_train.retarget import forward_kinematics

    rot = np.zeros((frames, 22, 4))
    rot[..., 3] = 1.0
    root = np.tile([0.0, 0.95, 0.0], (frames, 1))
    wp, _ = forward_kinematics(body, root, rot)
    return body, wp, rot


def test_metrics_on_hand_made_cases():
    body, gt, rot = _still()
    pred = gt + np.array([0.03, 0.0, 0.04])  # 5 cm everywhere
    m = sequence_metrics(pred, gt, 30.0, contacts=np.zeros((20, 2), bool), offsets=body, local_rotations=rot)
    assert abs(m["MPJPE"] - 5.0) < 1e-9 and abs(m["H-PE"] - 5.0) < 1e-9 and abs(m["L-PE"] - 5.0) < 1e-9
    assert m["MPJVE"] < 1e-9 and m["Jitter"] < 1e-9 and m["Pops"] == 0 and m["ROMViolationPct"] == 0.0
    # A cubic path x = a t^3: jerk 6a everywhere, so jitter = 6a / 100 (10^2 m/s^3).
    t = np.arange(20) / 30.0
    a = 2.0
    cubic = gt.copy()
    cubic[..., 0] += a * t[:, None] ** 3
    m = sequence_metrics(cubic, gt, 30.0, contacts=np.zeros((20, 2), bool), offsets=body, local_rotations=rot)
    assert abs(m["Jitter"] - 6 * a / 100) < 1e-6
    # Feet 2 cm under the floor: GP 2.
    low = gt.copy()
    low[..., 1] -= gt[:, [7, 8, 10, 11], 1].min() + 0.02
    m = sequence_metrics(low, low, 30.0, contacts=np.zeros((20, 2), bool), offsets=body, local_rotations=rot)
    assert abs(m["GP"] - 2.0) < 1e-9
    # An elbow that jumps 10 cm on one frame: one pop in 19 steps.
    pop = gt.copy()
    pop[10:, int(Joint.LEFT_ELBOW)] += [0.0, 0.1, 0.0]
    m = sequence_metrics(pop, gt, 30.0, contacts=np.zeros((20, 2), bool), offsets=body, local_rotations=rot)
    assert m["Pops"] == 1
    assert abs(summarize([m])["Pops"] - 1e5 / 19) < 1e-6
    # Listed where it is: the step into frame 10, the left elbow alone, 10 cm against a still truth.
    listed = pop_list(pop, gt)
    assert [p["frame"] for p in listed] == [10] and list(listed[0]["joints"]) == ["left_elbow"]
    assert listed[0]["joints"]["left_elbow"] == {"step": 10.0, "truth_step": 0.0, "error": 10.0}
    assert pop_list(gt, gt) == []
    # A toe sliding 1 cm a frame while planted: FootSkate 30 cm/s.
    slide = gt.copy()
    slide[:, int(Joint.LEFT_FOOT), 0] += np.arange(20) * 0.01
    planted = np.zeros((20, 2), bool)
    planted[:, 0] = True
    m = sequence_metrics(slide, gt, 30.0, contacts=planted, offsets=body, local_rotations=rot)
    assert abs(m["FootSkate"] - 30.0) < 1e-9


def test_rom_violations_flag_a_backward_elbow_and_a_sideways_knee():
    body, _, rot = _still(4)
    bad = rot.copy()
    half = math.radians(30) / 2
    bad[1, int(Joint.LEFT_ELBOW)] = [0.0, math.sin(half), 0.0, math.cos(half)]  # hyperextension (flexion is about -y)
    bad[2, int(Joint.RIGHT_KNEE)] = [0.0, 0.0, math.sin(half), math.cos(half)]  # about z: not the hinge
    flags = rom_violations(body, bad)
    assert list(flags) == [False, True, True, False]


def test_heuristic_baseline_stands_under_the_head_and_reaches_the_hands(clip):
    from manikin_train.heuristic import heuristic_pose

    fs = frame_set([clip], 1.6715)
    ex = fs.clip(0)
    wp, local = heuristic_pose(fs.offsets[0], ex["tracker_positions"], ex["tracker_rotations"])
    assert np.abs(wp[:, int(Joint.HEAD)] - ex["tracker_positions"][:, 0]).max() < 1e-9
    assert np.isfinite(wp).all() and np.isfinite(local).all()
    feet = wp[:, [int(Joint.LEFT_ANKLE), int(Joint.RIGHT_ANKLE)], 1]
    assert feet.min() > 0.0


def test_five_point_heuristic_faces_the_body_and_reaches_the_ankles(clip):
    """heuristic-5p from the head, wrist and ankle positions alone: the heading it reads off the
    line across the body follows the pelvis's (mean error under 20 deg on the walk fixture), the
    head joint is on its point, the ankles on theirs wherever the leg reaches, and turning the
    points about the vertical turns the body with them."""
    from manikin_train.heuristic import five_point_heading, heuristic_pose_5p
    from manikin_train.rotations import quat_rotate

    fs = frame_set([clip], 1.6715)
    ex = fs.clip(0)
    points = np.concatenate([ex["tracker_positions"], ex["ankle_targets"]], axis=1)
    wp, local = heuristic_pose_5p(fs.offsets[0], points)
    assert np.isfinite(wp).all() and np.isfinite(local).all()
    assert np.abs(wp[:, int(Joint.HEAD)] - points[:, 0]).max() < 1e-9
    ankles = [int(Joint.LEFT_ANKLE), int(Joint.RIGHT_ANKLE)]
    err = np.linalg.norm(wp[:, ankles] - points[:, 3:], axis=-1)
    assert np.median(err) < 1e-6
    # The pelvis's heading in the ground truth: its +z turned about y.
    gt_fwd = quat_rotate(ex["joint_rotations"][:, 0], np.broadcast_to([0.0, 0.0, 1.0], (len(points), 3)))
    fwd = quat_rotate(five_point_heading(points), np.broadcast_to([0.0, 0.0, 1.0], (len(points), 3)))
    yaw = np.degrees(np.angle(np.exp(1j * (np.arctan2(fwd[:, 0], fwd[:, 2]) - np.arctan2(gt_fwd[:, 0], gt_fwd[:, 2])))))
    assert np.abs(yaw).mean() < 20.0, np.abs(yaw).mean()
    # Turned 90 deg about +y (x -> -z, z -> x) about the origin: the same body, turned.
    turn = np.array([0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)])
    turned = quat_rotate(np.broadcast_to(turn, points.shape[:-1] + (4,)), points)
    wp2, _ = heuristic_pose_5p(fs.offsets[0], turned)
    np.testing.assert_allclose(wp2, quat_rotate(np.broadcast_to(turn, wp.shape[:-1] + (4,)), wp), atol=1e-6)


def test_tracks_with_ground_truth_evaluate_like_the_split(tmp_path, clip):
    from manikin_train.dataset import BANDAI_LICENCE, clip_to_track
    from manikin_train.track_format import write_track

    path = tmp_path / "t.json"
    write_track(path, clip_to_track(clip, BANDAI_LICENCE))
    fs = tracks_frame_set([path], 30.0, 1.6715)
    direct = frame_set([clip], 1.6715)
    np.testing.assert_allclose(fs.arrays["tracker_positions"], direct.arrays["tracker_positions"], atol=1e-6)
    np.testing.assert_allclose(fs.arrays["joint_positions"], direct.arrays["joint_positions"], atol=1e-6)
    np.testing.assert_allclose(fs.scale, direct.scale, atol=1e-6)


@pytest.mark.parametrize("entry", ["left", "feet"])
def test_a_track_with_lost_tracking_is_refused_by_the_python_eval(tmp_path, clip, entry):
    from manikin_train.dataset import BANDAI_LICENCE, clip_to_track
    from manikin_train.track_format import write_track

    track = clip_to_track(clip, BANDAI_LICENCE)
    valid = [True] * clip.frames
    valid[7] = valid[8] = False
    (track["feet"]["right"] if entry == "feet" else track["left"])["valid"] = valid
    path = tmp_path / "t.json"
    write_track(path, track)
    where = "/feet/right" if entry == "feet" else "/left"
    with pytest.raises(ValueError, match=f"{where} is not tracked in 2 frame\\(s\\), the first at frame 7"):
        tracks_frame_set([path], 30.0, 1.6715)


@pytest.mark.parametrize("name", ["python-eval.json", "python-eval-5p.json"])
def test_the_committed_eval_fixture_is_what_the_python_eval_prints_today(name):
    """tests/fixtures/eval/python-eval*.json (the TypeScript eval's agreement test; the second
    for the five-point models) must not go stale: the Python eval of the shipped models on its
    tracks gives the same figures."""
    import json
    from pathlib import Path

    from manikin_train.evaluate import evaluate, tracks_frame_set

    repo = Path(__file__).resolve().parents[2]
    fixture = json.loads((repo / "tests" / "fixtures" / "eval" / name).read_text())
    fs = tracks_frame_set([repo / t for t in fixture["tracks"]], 30.0, 1.6715)
    got = evaluate(fixture["models"], fs, mirror_ensemble=fixture.get("mirror_ensemble", True))
    assert got["sequences"] == fixture["result"]["sequences"] and got["frames"] == fixture["result"]["frames"]
    for name in fixture["models"]:
        for k, v in fixture["result"]["models"][name].items():
            assert abs(got["models"][name][k] - v) < 1e-6, (name, k)


def test_eval_stands_alone_from_the_training_loop():
    """evaluate builds the body with pose_assembly and loads checkpoints with model.load_model:
    importing it does not import train."""
    import subprocess
    import sys

    code = "import sys, manikin_train.evaluate; sys.exit('manikin_train.train' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_manikin_l_sees_the_future_and_trains(tmp_path, clip):
    """The offline kind: a bidirectional GRU, so an output depends on later frames (manikin's
    does not), and a tiny run of it lowers the loss like the others."""
    fs = frame_set([clip, clip], 1.6715)
    torch.manual_seed(0)
    outs = {}
    for kind in ("manikin", "manikin-l"):
        model = StreamingModel(ModelConfig(kind=kind, hidden=16, layers=1)).eval()
        ex = fs.clip(0)
        pos = torch.as_tensor(ex["tracker_positions"][None, :30], dtype=torch.float32)
        rot = torch.as_tensor(ex["tracker_rotations"][None, :30], dtype=torch.float32)
        late = pos.clone()
        late[:, 20:, :, 1] += 0.3  # only frames 20 on change
        with torch.no_grad():
            a, _ = model(pos, rot, pos[:, 0], rot[:, 0], torch.ones(1), model.initial_state(1))
            b, _ = model(late, rot, late[:, 0], rot[:, 0], torch.ones(1), model.initial_state(1))
        outs[kind] = float((a["swivel_cos_sin"][:, :10] - b["swivel_cos_sin"][:, :10]).abs().max())
    assert outs["manikin"] == 0.0
    assert outs["manikin-l"] > 1e-6
    cfg = TrainConfig(name="manikin-l", model=ModelConfig(kind="manikin-l", hidden=24, layers=1), run_dir=str(tmp_path), window=20, batch=4,
                      steps_per_epoch=15, epochs=4, validation_clips=1, seed=3)
    train(cfg, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    log = [__import__("json").loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert log[-1]["train"]["total"] < 0.7 * log[0]["train"]["total"]


def test_manikin_l_conv_sees_its_receptive_field_and_trains(tmp_path, clip):
    """The offline kind's temporal convolution: frame t's outputs depend on frames within
    `receptive_half` of it and on no others; it has no state; a tiny run lowers the loss."""
    fs = frame_set([clip, clip], 1.6715)
    torch.manual_seed(0)
    config = ModelConfig(kind="manikin-l", temporal="conv", hidden=16, layers=3)
    assert config.receptive_half == 7 and not config.bidirectional
    model = StreamingModel(config).eval()
    ex = fs.clip(0)
    pos = torch.as_tensor(ex["tracker_positions"][None, :40], dtype=torch.float32)
    rot = torch.as_tensor(ex["tracker_rotations"][None, :40], dtype=torch.float32)
    late = pos.clone()
    late[:, 20:, :, 1] += 0.3
    with torch.no_grad():
        a, sa = model(pos, rot, pos[:, 0], rot[:, 0], torch.ones(1), model.initial_state(1))
        b, _ = model(late, rot, late[:, 0], rot[:, 0], torch.ones(1), model.initial_state(1))
    change = (a["swivel_cos_sin"] - b["swivel_cos_sin"]).abs().amax(dim=(0, 2, 3))
    assert float(change[: 20 - 7].max()) == 0.0
    assert float(change[20 - 7]) > 1e-6
    assert sa.numel() == 0
    with pytest.raises(ValueError, match="only the offline kind"):
        ModelConfig(kind="manikin", temporal="conv")
    cfg = TrainConfig(name="manikin-lc", model=config, run_dir=str(tmp_path), window=20, batch=4, steps_per_epoch=15, epochs=4, validation_clips=1, seed=3)
    train(cfg, train_set=fs, val_set=fs, progress=False, log=lambda *_: None)
    log = [__import__("json").loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert log[-1]["train"]["total"] < 0.7 * log[0]["train"]["total"]
