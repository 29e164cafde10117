"""`python -m manikin_train export`: trained checkpoints to ONNX (opset 17) with the recurrent
state as an explicit input and output, metadata for the runtime, and a model card each.

Graph inputs (B sequences of T frames; the runtime streams B = T = 1):
  tracker_positions (B, T, 3, 3) float32  world positions of head, left wrist, right wrist (m)
  tracker_rotations (B, T, 3, 4) float32  world rotations (x, y, z, w)
  prev_positions    (B, 3, 3)    float32  the poses one model step before the first frame
  prev_rotations    (B, 3, 4)    float32
  scale             (B,)         float32  reference head height / the user's (training.rest_head_height)
  state             (layers, B, hidden) float32  the GRU state (zeros at the start)
Outputs (`manikin`; rotations as 3 x 3 matrices, columns): root_rotation (B, T, 3, 3),
torso_rotations (B, T, 7, 3, 3), swivel_cos_sin (B, T, 4, 2), ankle_targets (B, T, 2, 3),
toe_directions (B, T, 2, 3), contacts (B, T, 2), state_out. (`direct`): root_rotation,
local_rotations (B, T, 22, 3, 3), state_out.

Five-point kinds take point_positions (B, T, 5, 3) (head, left wrist, right wrist, left ankle,
right ankle, m), prev_points (B, 5, 3), scale and state. Outputs (`manikin-5p`): root_rotation,
torso_rotations, swivel_cos_sin, wrist_rotations (B, T, 2, 3, 3) (world, left and right),
toe_directions, contacts, state_out; the leg solver's ankle targets are the given ankles.
(`direct-5p`): as `direct`.

The offline kind (`manikin-l`) has no state: its inputs are the first five above for B windows
of a track (offline_windows.py cuts and blends them), its outputs manikin's without state_out;
a window starts from a zero state inside the graph (bidirectional GRU) or has none (conv).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .examples import TORSO_JOINTS, layout_json
from .model import ModelConfig, StreamingModel, flops_per_frame, load_model, parameter_count
from .train import finetune_stages

INPUT_NAMES = ["tracker_positions", "tracker_rotations", "prev_positions", "prev_rotations", "scale", "state"]
POINT_INPUT_NAMES = ["point_positions", "prev_points", "scale", "state"]
OUTPUT_NAMES = {
    "manikin": ["root_rotation", "torso_rotations", "swivel_cos_sin", "ankle_targets", "toe_directions", "contacts", "state_out"],
    "direct": ["root_rotation", "local_rotations", "state_out"],
    "manikin-5p": ["root_rotation", "torso_rotations", "swivel_cos_sin", "wrist_rotations", "toe_directions", "contacts", "state_out"],
    "direct-5p": ["root_rotation", "local_rotations", "state_out"],
}


OUTPUT_NAMES["manikin-l"] = OUTPUT_NAMES["manikin"][:-1]
OUTPUT_NAMES["manikin-l5p"] = OUTPUT_NAMES["manikin-5p"][:-1]


def input_names(model: StreamingModel) -> list[str]:
    names = POINT_INPUT_NAMES if model.config.five_point else INPUT_NAMES
    return names[:-1] if model.config.offline else names


OPSET = 17


class _Exported(nn.Module):
    def __init__(self, model: StreamingModel) -> None:
        super().__init__()
        self.model = model

    def forward(self, *inputs):
        if self.model.config.offline:
            out, _ = self.model(*inputs, None)
            return tuple(out[n] for n in OUTPUT_NAMES[self.model.config.kind])
        out, state_out = self.model(*inputs)
        names = OUTPUT_NAMES[self.model.config.kind][:-1]
        return tuple(out[n] for n in names) + (state_out,)


def example_inputs(model: StreamingModel, batch: int = 1, frames: int = 4, seed: int = 0) -> tuple:
    args = _example_inputs(model, batch, frames, seed)
    return args[:-1] if model.config.offline else args


def _example_inputs(model: StreamingModel, batch: int, frames: int, seed: int) -> tuple:
    g = torch.Generator().manual_seed(seed)
    pos = torch.randn(batch, frames, 3, 3, generator=g) * 0.3 + torch.tensor([0.0, 1.4, 0.0])
    if model.config.five_point:
        pos = torch.randn(batch, frames, 5, 3, generator=g) * 0.3 + torch.tensor([0.0, 0.8, 0.0])
        return (pos, pos[:, 0].clone(), torch.ones(batch), torch.zeros(model.config.layers, batch, model.config.hidden))
    rot = torch.randn(batch, frames, 3, 4, generator=g)
    rot = rot / rot.norm(dim=-1, keepdim=True)
    return (pos, rot, pos[:, 0].clone(), rot[:, 0].clone(), torch.ones(batch), torch.zeros(model.config.layers, batch, model.config.hidden))


def export_onnx(model: StreamingModel, path: Path, *, metadata: dict | None = None) -> Path:
    import onnx

    model.eval()
    wrapper = _Exported(model)
    args = example_inputs(model)
    names = OUTPUT_NAMES[model.config.kind]
    inputs = input_names(model)
    frames_inputs = 1 if model.config.five_point else 2
    stateful = not model.config.offline
    dyn = {n: ({0: "batch", 1: "frames"} if k < frames_inputs else {0: "batch"}) for k, n in enumerate(inputs[:-1] if stateful else inputs)}
    for n in names[:-1] if stateful else names:
        dyn[n] = {0: "batch", 1: "frames"}
    if stateful:
        dyn["state"] = {1: "batch"}
        dyn["state_out"] = {1: "batch"}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(wrapper, args, str(path), input_names=inputs, output_names=names, dynamic_axes=dyn, opset_version=OPSET, dynamo=False)
    m = onnx.load(str(path))
    meta = {
        "manikin.kind": model.config.kind,
        "manikin.config": json.dumps(model.config.as_dict()),
        "manikin.layout": layout_json(),
        "manikin.torso_joints": json.dumps([j.name.lower() for j in TORSO_JOINTS]),
        "manikin.inputs": json.dumps(inputs),
        "manikin.outputs": json.dumps(names),
        **{f"manikin.{k}": (v if isinstance(v, str) else json.dumps(v)) for k, v in (metadata or {}).items()},
    }
    del m.metadata_props[:]
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, str(path))
    return path


def check_parity(model: StreamingModel, path: Path, *, frames: int = 50, batch: int = 2) -> float:
    """Largest |onnxruntime - torch| over every output on random inputs (several frames, then a
    second call continuing from the returned state)."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    args = example_inputs(model, batch=batch, frames=frames, seed=3)
    worst = 0.0
    with torch.no_grad():
        ref = _Exported(model)(*args)
    names = input_names(model)
    got = sess.run(None, {n: a.numpy() for n, a in zip(names, args)})
    for r, g in zip(ref, got):
        worst = max(worst, float(np.abs(r.numpy() - g).max()))
    if model.config.offline:
        return worst
    # Continue from the state (streaming, one frame).
    k = 1 if model.config.five_point else 2
    args2 = tuple(a[:, -1:] for a in args[:k]) + tuple(a[:, -2] for a in args[:k]) + (args[-2], ref[-1])
    with torch.no_grad():
        ref2 = _Exported(model)(*args2)
    got2 = sess.run(None, {n: a.numpy() for n, a in zip(names, args2)})
    for r, g in zip(ref2, got2):
        worst = max(worst, float(np.abs(r.numpy() - g).max()))
    return worst


def _training_data(run_config: dict) -> list[str]:
    """The card's data lines for a run's config."""
    out = []
    if run_config.get("breadth"):
        shares = run_config.get("dataset_shares") or {}
        mix = ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items()) or "by length"
        if run_config.get("person_weighting", "length") == "sqrt":
            mix += " (within each, the people by the square root of their frames)"
        n = run_config.get("new_people_variants", 1)
        draws = f", {n} times as many" if n != 1 else ""
        out.append("- data: Bandai-Namco-Research-Motiondataset (sets 1 and 2, file split `training/splits/bandai.json`) and the training "
                   "people of the extra set (`training/splits/people.json`: CMU subjects on the Daz and MotionBuilder BVH rigs, HDM05 actors), "
                   f"windows drawn {mix}; corrected and augmented as in docs/data-pipeline.md and docs/model.md (new-people variants{draws}{', their limbs perturbed' if run_config.get('limb_perturbation') else ''}, device offsets)")
    else:
        out.append("- data: Bandai-Namco-Research-Motiondataset (sets 1 and 2), training split `training/splits/bandai.json`, "
                   "corrected and augmented as in docs/data-pipeline.md")
    if run_config.get("init_from"):
        out.append(f"- started from `{run_config['init_from']}` (the Bandai-only recipe `configs/{run_config.get('name', '')}-bandai.json`); "
                   "its training minutes are counted in the time below")
    if run_config.get("ema"):
        out.append(f"- weights: the exponential moving average of the training steps' weights (decay {run_config['ema']:g} a step), "
                   "validated and exported in place of the last step's")
    return out


def _backbone(cfg: ModelConfig) -> str:
    if cfg.temporal == "conv":
        return f"{cfg.layers} residual non-causal temporal convolutions (kernel 3, dilations 1 to {2 ** (cfg.layers - 1)}: {cfg.receptive_half} frames either side)"
    if cfg.bidirectional:
        return f"bidirectional GRU {cfg.layers} x {cfg.hidden} per direction (each window from a zero state)"
    return f"GRU {cfg.layers} x {cfg.hidden} (state passed in and out)"


def model_card(name: str, model: StreamingModel, summary: dict, metrics: dict | None, onnx_path: Path, finetune: dict | list | None = None,
               run_config: dict | None = None, mirror_ensemble: bool = False) -> str:
    cfg = model.config
    run_config = run_config or {}
    tuned = "; then ".join(", ".join(f"{k} {v:g}" for k, v in st.get("weights", {}).items()) or "the main weights" for st in finetune_stages(finetune)) or "the main weights"
    lines = [
        f"# {name}",
        "",
        f"`{onnx_path.name}`: ONNX opset {OPSET}, float32, {onnx_path.stat().st_size / 1024:.0f} KiB. Inputs, outputs and their frames: "
        "`training/manikin_train/export.py` and docs/model.md.",
        "",
        "## Architecture",
        "",
        f"- kind: `{cfg.kind}` ({'network outputs through the analytic limb solver' if cfg.solver else 'all 22 joint rotations, forward kinematics, no solver'})",
        (f"- input: positions only of head, wrists and ankles, 5 x 6 features (heading-frame position, velocity) + the heading's turn (2), scaled to a {cfg.reference_height} m reference body"
         if cfg.five_point else
         f"- input: 3 trackers x 18 features (heading-frame 6D rotation, rotational velocity, position, velocity), scaled to a {cfg.reference_height} m reference body"),
        f"- backbone: Linear({cfg.input_features}, {cfg.hidden}) + GELU, {_backbone(cfg)}, MLP head to {cfg.outputs} numbers",
        *([f"- offline: sees past and future; a track runs in windows of {cfg.offline_window} frames, {cfg.offline_overlap} shared by neighbours and blended "
           "(`training/manikin_train/offline_windows.py`); for recorded tracks, not live streaming"] if cfg.offline else []),
        f"- parameters: {parameter_count(model):,}",
        f"- FLOPs per frame: {flops_per_frame(cfg):,} (multiply-adds x 2)",
        f"- rate: {cfg.fps:g} frames per second (the runtime resamples tracker input to it)",
        "",
        "## Training",
        "",
        *_training_data(run_config),
        f"- training time: {summary.get('minutes', '?')} minutes on a 2-core CPU ({summary.get('epochs', '?')} epochs, stopped by {summary.get('stopped_by', '?')}"
        + (f"; stages {' + '.join(f'{m:g}' for m in summary['stage_minutes'])} min: the main stage, then fine-tuning with loss weights {tuned}" if len(summary.get("stage_minutes", [])) > 1 else "") + ")",
        f"- final training loss: {summary.get('final', {}).get('train', {}).get('total', float('nan')):.4f}; validation MPJPE {summary.get('final', {}).get('val', {}).get('MPJPE', float('nan')):.3f} cm",
        f"- command (in `training/`): `python -m manikin_train train --config configs/{name}.json`",
        "",
        "## Licence",
        "",
        "The weights are trained on the Bandai Namco Research Motion Dataset and are licensed **CC BY-NC 4.0** "
        "(non-commercial use, with attribution): \"Bandai-Namco-Research-Motiondataset\" by Bandai Namco Research Inc., "
        "https://github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset. The code is MIT.",
        "",
    ]
    if run_config.get("breadth"):
        lines[-1:-1] = ["", "They are also trained on CMU Graphics Lab Motion Capture Database clips (mocap.cs.cmu.edu: free for research; may be "
                        "included in products, not resold as data) and on HDM05 (free for research use; M. Mueller, T. Roeder, M. Clausen, "
                        "B. Eberhardt, B. Krueger, A. Weber: Documentation Mocap Database HDM05, Universitaet Bonn, CG-2007-2): "
                        "for research and non-commercial use."]
    if metrics:
        lines += ["## Metrics", "", metrics_note(cfg, mirror_ensemble), ""]
        lines += metrics_table(metrics) + [""]
    return "\n".join(lines)


def metrics_note(cfg: ModelConfig, mirror_ensemble: bool) -> str:
    """The line above a card's metrics table: units, sets, and how the model was run for them."""
    from .mirror_ensemble import applies

    note = ("`python -m manikin_train eval` (cm; MPJVE cm/s; Jitter 10^2 m/s^3; FootSkate cm/s; Pops per 100,000 frames). "
            "bandai-test is of the actors the model trained on (seen actors); cmu-02 and people-test are people it never saw.")
    if cfg.offline:
        note += " Scored as it is used: offline, each whole sequence in the windows above (the real-time models stream online)."
    if applies(cfg.kind) and mirror_ensemble:
        note += (" With the mirror ensemble, as the runtime runs it by default: each step (window) also on the trackers reflected "
                 "left-right, the two runs' outputs averaged (docs/runtime.md).")
    return note


def metrics_table(metrics: dict) -> list[str]:
    """A card's metrics table: one row per evaluation set."""
    keys = list(next(iter(metrics.values())).keys())
    return ["| set | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"] + [f"| {split} | " + " | ".join(f"{row[k]:.3f}" for k in keys) + " |"
                                                                                 for split, row in metrics.items()]


def refresh_card_metrics(name: str, out_dir: Path, results_dir: Path) -> Path:
    """The existing card's metrics table rewritten from `results_dir` (for a shipped model whose
    run is not on this machine: the rest of the card stays as its export wrote it)."""
    card = Path(out_dir) / f"{name}.md"
    metrics = card_metrics(name, results_dir)
    if not card.exists() or not metrics:
        raise FileNotFoundError(f"export --cards-only: no run for {name} here and {'no card ' + str(card) if not card.exists() else 'no eval results for it in ' + str(results_dir)}")
    lines = card.read_text().split("\n")
    head = next((i for i, line in enumerate(lines) if line.startswith("| set |")), None)
    if head is None:
        raise ValueError(f"export --cards-only: {card} has no metrics table to rewrite")
    end = next((i for i in range(head, len(lines)) if not lines[i].startswith("|")), len(lines))
    onnx_file = Path(out_dir) / f"{name}.onnx"
    if onnx_file.exists():  # the note above the table says how the model was scored
        meta = onnx_metadata(onnx_file)
        note = next((i for i in range(head) if lines[i].startswith("`python -m manikin_train eval`")), None)
        if note is not None and "manikin.config" in meta:
            lines[note] = metrics_note(ModelConfig(**json.loads(meta["manikin.config"])), scored_with_mirror_ensemble(results_dir))
    card.write_text("\n".join(lines[:head] + metrics_table(metrics) + lines[end:]))
    return card


def scored_with_mirror_ensemble(results_dir: Path) -> bool:
    """Whether the `eval-<set>.json` tables were made with the mirror ensemble (eval's default)."""
    return any(json.loads(f.read_text()).get("mirror_ensemble", False) for f in Path(results_dir).glob("eval-*.json"))


def card_metrics(name: str, results_dir: Path) -> dict | None:
    """The model's rows of every `eval-<set>.json` in `results_dir` (written by `eval --save`)."""
    rows = {}
    for f in sorted(Path(results_dir).glob("eval-*.json")):
        doc = json.loads(f.read_text())
        m = doc["result"]["models"].get(name)
        if m:
            # The set as `eval` names it (a split, else the file's name: eval-<set>.json).
            tracks = doc.get("tracks") or []
            label = tracks[0] if len(tracks) == 1 and not str(tracks[0]).endswith(".json") else f.stem[5:]
            rows[f"{label} ({doc['result']['sequences']} sequences, {doc['result']['frames']} frames)"] = m
    return rows or None


def export_run(name: str, run_dir: Path, out_dir: Path, *, results_dir: Path | None = None, cards_only: bool = False,
               offline_window: tuple[int, int] | None = None) -> dict:
    ckpt = Path(run_dir) / "best.pt"
    if cards_only and results_dir and not ckpt.exists():
        card = refresh_card_metrics(name, out_dir, results_dir)
        return {"name": name, "card": str(card), "metrics_only": True}
    model = load_model(ckpt)
    if offline_window:
        if not model.config.offline:
            raise ValueError(f"export: --offline-window is for the offline kind; {name} is {model.config.kind}")
        model.config = replace(model.config, offline_window=offline_window[0], offline_overlap=offline_window[1])
    summary = json.loads((Path(run_dir) / "summary.json").read_text()) if (Path(run_dir) / "summary.json").exists() else {}
    run_config = json.loads((Path(run_dir) / "config.json").read_text()) if (Path(run_dir) / "config.json").exists() else {}
    if run_config.get("holdout_people"):
        raise ValueError(f"export: {run_dir} left {', '.join(run_config['holdout_people'])} out of training (holdout_people, a fold that compares "
                         "recipes); ship the run of the same recipe trained on all the training people")
    path = Path(out_dir) / f"{name}.onnx"
    worst = None
    if not cards_only:
        path = export_onnx(model, path, metadata={"name": name, "licence": "CC-BY-NC-4.0" + ("; CMU and HDM05 data: research and non-commercial use" if run_config.get("breadth") else ""),
                           "training_minutes": summary.get("minutes"), "parameters": parameter_count(model), "flops_per_frame": flops_per_frame(model.config)})
        worst = check_parity(model, path)
    metrics = card_metrics(name, results_dir) if results_dir else None
    mirrored = scored_with_mirror_ensemble(results_dir) if results_dir else False
    (Path(out_dir) / f"{name}.md").write_text(model_card(name, model, summary, metrics, path, run_config.get("finetune"), run_config, mirrored))
    return {"name": name, "onnx": str(path), "parity_max_abs": worst, "parameters": parameter_count(model)}


def onnx_metadata(path: Path) -> dict[str, str]:
    """An exported model's metadata (`manikin.*` keys), read without its weights' external data."""
    import onnx

    return {p.key: p.value for p in onnx.load(str(path), load_external_data=False).metadata_props}


def onnx_training_minutes(path: Path) -> float:
    """The training minutes an exported model's metadata records (0 if none)."""
    return float(onnx_metadata(path).get("manikin.training_minutes", 0.0))


def model_from_onnx(path: Path) -> StreamingModel:
    """The torch model of an exported streaming model (its config from the ONNX metadata, its
    weights from the initializers), so that a shipped model can be trained further (a `train`
    config's `init_from`). The inverse of `export_onnx`: linear weights come back transposed,
    GRU gates from ONNX's (z, r, h) order to torch's (r, z, n), and each layer's bias split into
    its input and hidden halves. `tests/test_model_training.py` checks the round trip."""
    import onnx
    from onnx import numpy_helper

    m = onnx.load(str(path))
    meta = {p.key: p.value for p in m.metadata_props}
    if "manikin.config" not in meta:
        raise ValueError(f"model_from_onnx: {path} has no manikin.config metadata (not a model this project exported)")
    model = StreamingModel(ModelConfig(**json.loads(meta["manikin.config"])))
    init = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    by_node_input = {}
    for node in m.graph.node:
        for k, name in enumerate(node.input):
            if name in init:
                by_node_input.setdefault(node.op_type, []).append((name, k))
    state = {}
    for key in ("feature_mean", "feature_std", "inp.0.bias", "head.0.bias", "head.2.bias"):
        state[key] = init[f"model.{key}"]
    matmuls = [init[n] for n, _ in by_node_input.get("MatMul", [])]
    linear = ["inp.0.weight", "head.0.weight", "head.2.weight"]
    if len(matmuls) != len(linear):
        raise ValueError(f"model_from_onnx: {path}: expected {len(linear)} MatMul weights, found {len(matmuls)}")
    for key, w in zip(linear, matmuls):
        state[key] = w.T
    grus = [n for n in m.graph.node if n.op_type == "GRU"]
    if len(grus) != model.config.layers:
        raise ValueError(f"model_from_onnx: {path}: expected {model.config.layers} GRU layers, found {len(grus)}")
    h = model.config.hidden
    order = np.concatenate([np.arange(h, 2 * h), np.arange(0, h), np.arange(2 * h, 3 * h)])  # (z, r, h) -> (r, z, n)
    for layer, node in enumerate(grus):
        w, r, b = (init[node.input[k]] for k in (1, 2, 3))
        state[f"gru.weight_ih_l{layer}"] = w[0][order]
        state[f"gru.weight_hh_l{layer}"] = r[0][order]
        state[f"gru.bias_ih_l{layer}"] = b[0][: 3 * h][order]
        state[f"gru.bias_hh_l{layer}"] = b[0][3 * h :][order]
    model.load_state_dict({k: torch.as_tensor(np.ascontiguousarray(v)) for k, v in state.items()})
    model.eval()
    return model
