"""`python -m manikin_train eval --models manikin-s,direct,heuristic <split or tracks> --json`.

Runs the shipped ONNX models (`public/models/<name>.onnx`, through onnxruntime, exactly what the
browser runs) or a checkpoint (`path/to/best.pt`), and the `heuristic` baseline, each as it is
used: the real-time models online (each sequence streamed from a zero recurrent state, so every
frame sees only the past), the offline `manikin-l` over the whole sequence in blended windows
(offline_windows.py), as `manikin solve` and the demo's playback run it; the solver models with
the mirror ensemble, as the runtime runs them by default (mirror_ensemble.py;
`--no-mirror-ensemble` runs them once). The body
is each sequence's own (the solver uses it; the network sees inputs scaled to its reference
body). Sequences at a rate that is a whole multiple of the model's (CMU's 120 fps) are taken
every k-th frame; other rates are resampled (positions linearly, rotations by normalized lerp).

Prints {"models": {name: metrics}, "sequences": n, "frames": n, "by_content": {name: {label:
metrics}}} with the metrics of `metrics.py`.

Five-point models (`manikin-5p`, `direct-5p`, and the `heuristic-5p` baseline) see the head,
wrist and ankle positions only: the splits' ankles, or a track's `feet` entries (a track without
them cannot score a five-point model).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from .body import JOINT_COUNT
from .abi import BODY_INPUT, BODY_OUTPUT, REACH
from .crate_solver import new_state, solve_body
from .examples import TORSO_JOINTS
from .heuristic import heuristic_pose, heuristic_pose_5p
from . import mirror_ensemble
from .metrics import pop_list, sequence_metrics, summarize
from .mirror_ensemble import applies as mirror_ensemble_kind
from .model import ModelConfig, load_model, matrix_to_quat
from .offline_windows import run_windowed
from .pose_assembly import predict_pose
from .torch_kinematics import BodySolver
from .training_data import FrameSet, concat_frame_sets, eval_set, frame_set, people_set, rest_head_height, select_people

REPO = Path(__file__).resolve().parents[2]
MODELS_DIR = REPO / "public" / "models"
SPLITS = {"bandai-test": ("bandai", "test"), "bandai-validation": ("bandai", "validation"), "cmu-02": ("cmu-02", "test"),
          "people-test": ("people", "test"), "people-validation": ("people", "validation"), "people-train": ("people", "train")}


class OnnxModel:
    """A shipped model run by onnxruntime (one thread, as in the browser)."""

    def __init__(self, path: Path, mirror_ensemble: bool = True) -> None:
        import onnxruntime as ort

        if not Path(path).exists():
            raise FileNotFoundError(f"eval: model file {path} not found (train and export it first)")
        so = ort.SessionOptions()
        so.intra_op_num_threads = 1
        so.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        meta = self.session.get_modelmeta().custom_metadata_map
        self.config = json.loads(meta["manikin.config"])
        self.kind = self.config["kind"]
        self.model_config = ModelConfig(**self.config)
        self.outputs = json.loads(meta["manikin.outputs"])
        self.inputs = json.loads(meta["manikin.inputs"])
        self.mirror_ensemble = mirror_ensemble and mirror_ensemble_kind(self.kind)

    def run(self, frames: list[np.ndarray], scale: float) -> dict:
        """Outputs over a whole sequence of `frames` ([positions, rotations] or [points], each
        (T, ...)): streamed from a zero state after the priming steps, or (the offline kind) in
        blended windows."""
        c = self.config
        if self.model_config.offline:
            def batch(windows, prev):
                arrays = windows + prev + [np.full(len(windows[0]), scale)]
                got = self.session.run(None, {n: a.astype(np.float32) for n, a in zip(self.inputs, arrays)})
                return dict(zip(self.outputs, got))
            run = mirror_ensemble.ensemble_batch(batch) if self.mirror_ensemble else batch
            return _as_torch(run_windowed(run, frames, self.model_config.offline_window, self.model_config.offline_overlap))
        p = int(c.get("prime_steps", 0))
        seqs = _streams(frames, self.mirror_ensemble)
        seqs = [_prime_inputs(f, p) for f in seqs]
        arrays = [np.stack(k) for k in zip(*seqs)]
        arrays = arrays + [a[:, 0] for a in arrays] + [np.full(len(seqs), scale), np.zeros((c["layers"], len(seqs), c["hidden"]))]
        got = self.session.run(None, {n: a.astype(np.float32) for n, a in zip(self.inputs, arrays)})
        return _joined({n: torch.as_tensor(v[:, p:], dtype=torch.float64) for n, v in zip(self.outputs, got) if n != "state_out"})


class TorchModel:
    def __init__(self, path: Path, mirror_ensemble: bool = True) -> None:
        self.model = load_model(path)
        self.config = self.model.config.as_dict()
        self.kind = self.config["kind"]
        self.model_config = self.model.config
        self.mirror_ensemble = mirror_ensemble and mirror_ensemble_kind(self.kind)

    @torch.no_grad()
    def run(self, frames: list[np.ndarray], scale: float) -> dict:
        cfg = self.model_config
        if cfg.offline:
            return _as_torch(self.model.run_offline(frames, scale, cfg.offline_window, cfg.offline_overlap, mirror_ensemble=self.mirror_ensemble))
        steps = int(self.config.get("prime_steps", 0))
        seqs = [_prime_inputs(f, steps) for f in _streams(frames, self.mirror_ensemble)]
        t = [torch.as_tensor(np.stack(k), dtype=torch.float32) for k in zip(*seqs)]
        out, _ = self.model(*t, *[f[:, 0] for f in t], torch.full((len(seqs),), scale, dtype=torch.float32), self.model.initial_state(len(seqs)))
        return _joined({k: v[:, steps:].double() for k, v in out.items()})


def _streams(frames: list[np.ndarray], mirrored: bool) -> list[list[np.ndarray]]:
    """The sequences a streaming model runs as one batch: the track, and with the mirror ensemble
    the track reflected (`mirror_ensemble.mirror_trackers`)."""
    frames = [np.asarray(f) for f in frames]
    return [frames, mirror_ensemble.mirror_frames(frames)] if mirrored else [frames]


def _joined(out: dict) -> dict:
    """A batch of one as it is; of two (the track and its mirror), their ensemble, as a batch of one."""
    if next(iter(out.values())).shape[0] == 1:
        return out
    return {k: v[None] for k, v in mirror_ensemble.average({k: v[0] for k, v in out.items()}, {k: v[1] for k, v in out.items()}).items()}


def _as_torch(outputs: dict) -> dict:
    """Blended offline outputs (T, ...) as the streaming runners return them: (1, T, ...) float64."""
    return {k: torch.as_tensor(v, dtype=torch.float64)[None] for k, v in outputs.items()}


def _prime_inputs(frames: list[np.ndarray], steps: int) -> list[np.ndarray]:
    """`steps` copies of the first frame in front (the stream's priming, ModelConfig.prime_steps)."""
    if steps <= 0:
        return list(frames)
    return [np.concatenate([np.repeat(f[:1], steps, axis=0), f]) for f in frames]


#: The learning-free baselines, by name: three-point and five-point (`heuristic.py`).
HEURISTICS = ("heuristic", "heuristic-5p")


def resolve_model(name: str, mirror_ensemble: bool = True):
    """A model by name (a shipped one), ONNX file or run checkpoint (.pt); `mirror_ensemble`
    (the runtime's default) runs the kinds it applies to with it (`mirror_ensemble.py`)."""
    if name in HEURISTICS:
        return name
    p = Path(name)
    if p.suffix == ".pt":
        return TorchModel(p, mirror_ensemble)
    if p.suffix == ".onnx":
        return OnnxModel(p, mirror_ensemble)
    return OnnxModel(MODELS_DIR / f"{name}.onnx", mirror_ensemble)


def predict_sequence(model, ex: dict, offsets: np.ndarray, scale: float, reach_assist: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, 22, 3) and local rotations (T, 22, 4) of one sequence, as the runtime
    builds them: for the solver models the crate's whole-body solve frame by frame with the
    limbs' state (`solved_body`), for the direct ones forward kinematics (float64).
    `manikin-5p` is given the ankles (`ex["ankle_targets"]`) and predicts the wrist rotations the
    arms are solved with."""
    pos = np.asarray(ex["tracker_positions"], dtype=np.float64)
    rot = np.asarray(ex["tracker_rotations"], dtype=np.float64)
    rot = rot / np.linalg.norm(rot, axis=-1, keepdims=True)
    if model == "heuristic":
        return heuristic_pose(offsets, pos, rot)
    if model == "heuristic-5p" or model.model_config.five_point:
        if "ankle_targets" not in ex or not np.isfinite(ex["ankle_targets"]).all():
            raise ValueError(f"eval: {getattr(model, 'kind', model)} needs the feet's positions (a track's `feet` entries)")
        feet = np.asarray(ex["ankle_targets"], dtype=np.float64)
        points = np.concatenate([pos, feet], axis=1)
        if model == "heuristic-5p":
            return heuristic_pose_5p(offsets, points)
    cfg: ModelConfig = model.model_config
    if cfg.five_point:
        out = model.run([points], scale)
        # What the model predicted stands in for the rotations it was not given.
        if cfg.solver:
            rot = rot.copy()
            rot[:, 1:] = matrix_to_quat(out["wrist_rotations"])[0].numpy()
            out["ankle_targets"] = torch.as_tensor(feet)[None]
    else:
        out = model.run([pos, rot], scale)
    if not cfg.solver:
        solver = BodySolver(offsets, dtype=torch.float64, knee_softness=cfg.knee_softness)
        with torch.no_grad():
            wp, local = predict_pose(cfg, out, solver, torch.as_tensor(pos)[None], torch.as_tensor(rot)[None])
        return wp[0].numpy(), local[0].numpy()
    # The runtime's default reach assist: the torso bend in three-point mode, the collars only in
    # five-point mode (its ankle trackers must stay reached; the bend moves the hips).
    reach = REACH_ASSISTS[reach_assist] if reach_assist else REACH.COLLARS if cfg.five_point else REACH.TORSO
    return solved_body(offsets, out, pos, rot, cfg.knee_softness, reach)


#: `reachAssist` names (the runtime's) -> the crate's REACH_ASSIST values.
REACH_ASSISTS = {"none": REACH.NONE, "collars": REACH.COLLARS, "torso": REACH.TORSO}


def solved_body(offsets: np.ndarray, out: dict, pos: np.ndarray, rot: np.ndarray, knee_softness: float, reach_assist: float = REACH.TORSO) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, 22, 3) and local rotations (T, 22, 4) of a solver model's outputs (batch
    of one), as the runtime's display update builds them (`PoseSolver`): one whole-body solve of
    the crate a frame, in order with the limbs' state: the root under the head tracker, the
    reach assist (the torso bends, the collars turn), the arms to the wrist trackers (`rot`: their
    rotations), the legs to the softened ankle targets along the toe directions."""
    bi, bo = BODY_INPUT, BODY_OUTPUT
    t = len(pos)
    local = np.zeros((t, JOINT_COUNT, 4))
    local[..., 3] = 1.0
    local[:, 0] = matrix_to_quat(out["root_rotation"])[0].numpy()
    local[:, [int(j) for j in TORSO_JOINTS]] = matrix_to_quat(out["torso_rotations"])[0].numpy()
    cs = out["swivel_cos_sin"][0].numpy()
    swivel = np.arctan2(cs[..., 1], cs[..., 0])
    ankles = np.asarray(out["ankle_targets"][0], dtype=np.float64)
    toes = np.asarray(out["toe_directions"][0], dtype=np.float64)
    norm = np.linalg.norm(toes, axis=-1, keepdims=True)
    toes = toes / np.where(norm > 0, norm, 1.0)
    x = np.zeros((t, bi.LEN))
    x[:, bi.ROOT_POSITION : bi.ROOT_POSITION + 3] = pos[:, 0]
    x[:, bi.LOCAL_ROTATIONS : bi.LOCAL_ROTATIONS + 4 * JOINT_COUNT] = local.reshape(t, -1)
    for limb in range(4):
        at = bi.LIMBS + limb * bi.LIMB_LEN
        tp, tr = at + bi.LIMB_TARGET_POSITION, at + bi.LIMB_TARGET_ROTATION
        if limb < 2:
            x[:, tp : tp + 3] = pos[:, 1 + limb]
            x[:, tr : tr + 4] = rot[:, 1 + limb]
        else:
            x[:, tp : tp + 3] = ankles[:, limb - 2]
            x[:, tr + 3] = 1.0
            x[:, at + bi.LIMB_AIM : at + bi.LIMB_AIM + 3] = toes[:, limb - 2]
        x[:, at + bi.LIMB_SWIVEL] = swivel[:, limb]
    x[:, bi.ROOT_FROM_HEAD] = 1.0
    x[:, bi.REACH_ASSIST] = reach_assist
    x[:, bi.KNEE_SOFTNESS] = knee_softness
    y = solve_body(offsets, x, state=new_state(4))
    wp = y[:, bo.WORLD_POSITIONS : bo.WORLD_POSITIONS + 3 * JOINT_COUNT].reshape(t, JOINT_COUNT, 3)
    lr = y[:, bo.LOCAL_ROTATIONS : bo.LOCAL_ROTATIONS + 4 * JOINT_COUNT].reshape(t, JOINT_COUNT, 4)
    return wp, lr


def _nlerp(a, b, w):
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    q = a * (1 - w) + b * w
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def tracks_frame_set(paths: list[Path], fps: float, reference_height: float) -> FrameSet:
    """Tracks with ground truth (the track format) as a FrameSet at the model's rate."""
    from .track_format import read_track

    keys = ("tracker_positions", "tracker_rotations", "joint_positions", "joint_rotations", "contacts", "ankle_targets")
    arrays: dict[str, list] = {k: [] for k in keys}
    lengths, offsets, names, content = [], [], [], []
    for path in paths:
        tr = read_track(path)
        gt = tr.get("groundTruth")
        if not gt:
            raise ValueError(f"eval: {path} has no groundTruth (needed to score it)")
        times = np.asarray(tr["times"], dtype=np.float64)
        n = len(times)
        # Lost tracking is the runtime's to handle (held, eased, rejected: `manikin eval` runs
        # it); this eval scores fully tracked tracks only, rather than reading stale poses.
        entries = [(k, tr[k]) for k in ("head", "left", "right")] + [(f"feet/{k}", tr["feet"][k]) for k in ("left", "right") if "feet" in tr]
        for k, entry in entries:
            lost = [i for i, v in enumerate(entry.get("valid") or []) if v is False]
            if lost:
                raise ValueError(f"eval: {path}: /{k} is not tracked in {len(lost)} frame(s), the first at frame {lost[0]}; "
                                 "this eval scores fully tracked tracks only (`manikin eval` runs the runtime's lost-tracking rules)")
        tp = np.stack([np.asarray(tr[k]["positions"], dtype=np.float64).reshape(n, 3) for k in ("head", "left", "right")], axis=1)
        tq = np.stack([np.asarray(tr[k]["rotations"], dtype=np.float64).reshape(n, 4) for k in ("head", "left", "right")], axis=1)
        # The five-point task's feet (the ankles); NaN where a track has none (a five-point model refuses it).
        if "feet" in tr:
            ft = np.stack([np.asarray(tr["feet"][k]["positions"], dtype=np.float64).reshape(n, 3) for k in ("left", "right")], axis=1)
        else:
            ft = np.full((n, 2, 3), np.nan)
        jp = np.asarray(gt["positions"], dtype=np.float64).reshape(n, JOINT_COUNT, 3)
        jr = np.asarray(gt["localRotations"], dtype=np.float64).reshape(n, JOINT_COUNT, 4)
        c = gt.get("contacts")
        ct = np.stack([np.asarray(c["left"], dtype=bool), np.asarray(c["right"], dtype=bool)], axis=1) if c else np.zeros((n, 2), dtype=bool)
        src_fps = float(tr["fps"]) if tr.get("fps") else ((n - 1) / (times[-1] - times[0]) if n > 1 else fps)
        k = src_fps / fps
        if abs(k - round(k)) < 1e-3 and round(k) >= 1:
            idx = np.arange(0, n, int(round(k)))
            tp, tq, jp, jr, ct, ft = tp[idx], tq[idx], jp[idx], jr[idx], ct[idx], ft[idx]
        else:
            t_new = np.arange(times[0], times[-1] + 1e-9, 1.0 / fps)
            i = np.clip(np.searchsorted(times, t_new, side="right") - 1, 0, n - 2)
            w = ((t_new - times[i]) / (times[i + 1] - times[i]))[:, None, None]
            tp = tp[i] * (1 - w) + tp[i + 1] * w
            ft = ft[i] * (1 - w) + ft[i + 1] * w
            tq = _nlerp(tq[i], tq[i + 1], w)
            jp = jp[i] * (1 - w) + jp[i + 1] * w
            jr = _nlerp(jr[i], jr[i + 1], w)
            ct = ct[i] & ct[i + 1]
        for key, a in zip(keys, (tp, tq, jp, jr, ct, ft)):
            arrays[key].append(a)
        lengths.append(len(tp))
        offsets.append(np.asarray(tr["body"]["offsets"], dtype=np.float64).reshape(JOINT_COUNT, 3))
        names.append(Path(path).name)
        content.append(str(tr.get("labels", {}).get("content", "track")))
    lengths = np.array(lengths)
    offs = np.stack(offsets)
    return FrameSet({k: np.concatenate(v) for k, v in arrays.items()}, np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths, offs,
                    np.array([reference_height / rest_head_height(o) for o in offs]), names, content, fps)


def evaluate(models: list[str], fs: FrameSet, *, progress: bool = False, reach_assist: str | None = None, mirror_ensemble: bool = True,
             pops: bool = False) -> dict:
    """Each model's metrics on `fs` (`summarize`), by content and, for sets of several datasets or
    people, by each; `pops` adds `result["pops"][model]`: every pop frame (`metrics.pop_list`)
    with its sequence's name, to see where a model's pops are."""
    from tqdm import tqdm

    resolved = {name: resolve_model(name, mirror_ensemble) for name in models}
    result: dict = {"models": {}, "sequences": fs.clips, "frames": int(fs.lengths.sum()), "by_content": {}}
    if pops:
        result["pops"] = {}
    # Sets of several datasets or people (people-test) are also broken down by each.
    breakdowns = {out: getattr(fs, key) for key, out in (("datasets", "by_dataset"), ("people", "by_person")) if len(set(getattr(fs, key))) > 1}
    for out in breakdowns:
        result[out] = {}
    for name, model in resolved.items():
        per_seq, by_content = [], {}
        if pops:
            result["pops"][name] = []
        groups: dict[str, dict[str, list]] = {key: {} for key in breakdowns}
        for i in tqdm(range(fs.clips), desc=name, unit="seq", disable=not progress):
            ex = fs.clip(i)
            wp, local = predict_sequence(model, ex, fs.offsets[i], float(fs.scale[i]), reach_assist)
            m = sequence_metrics(wp, ex["joint_positions"], fs.fps, contacts=ex["contacts"], offsets=fs.offsets[i], local_rotations=local)
            per_seq.append(m)
            if pops:
                result["pops"][name].extend({"sequence": fs.names[i], **p} for p in pop_list(wp, ex["joint_positions"]))
            by_content.setdefault(fs.content[i], []).append(m)
            for key, labels in breakdowns.items():
                groups[key].setdefault(labels[i], []).append(m)
        result["models"][name] = summarize(per_seq)
        result["by_content"][name] = {k: summarize(v) for k, v in sorted(by_content.items())}
        for out, g in groups.items():
            result[out][name] = {k: {**summarize(v), "sequences": len(v)} for k, v in sorted(g.items())}
    return result


def evaluation_set(target: list[str], cache: Path, fps: float = 30.0, reference_height: float = 1.6715, people: list[str] | None = None) -> FrameSet:
    """Split names (bandai-test, bandai-validation, cmu-02, people-test, people-validation,
    people-train: the shipped models' extra training people; several together) or track files;
    `people` keeps only those people's clips (e.g. a fold held out of a run by `holdout_people`)."""
    if target and all(t in SPLITS for t in target):
        sets = []
        for name in target:
            dataset, split = SPLITS[name]
            sets.append(people_set(cache, split, fps, reference_height) if dataset == "people" else eval_set(cache, dataset, split, fps, reference_height))
        fs = concat_frame_sets(sets)
    else:
        fs = tracks_frame_set([Path(t) for t in target], fps, reference_height)
    return select_people(fs, people) if people else fs


__all__ = ["evaluate", "evaluation_set", "predict_sequence", "resolve_model", "tracks_frame_set", "frame_set"]
