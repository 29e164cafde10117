"""`python -m manikin_train train --config <file.json>`: training with a fixed seed, a progress
bar, checkpoints (resumed when the run folder has one), validation each epoch and a run log.

Losses (all L1, docs/model.md, Training), on the body the runtime would build: the torso by forward
kinematics, the root placed so that the head joint is on the headset, the limbs by the
differentiable analytic solver (`torch_kinematics.BodySolver`) with the hands on the wrist
trackers. Terms: world joint positions after the solver (cm), velocities at frame gaps 1, 3 and
5 (cm per frame), root and torso rotations (6D), swivel (cos, sin), ankle targets (cm) and toe
directions, foot contact (binary cross-entropy on the predicted probability), foot skate (the
predicted feet's horizontal motion while the ground-truth foot is planted, cm per frame) and floor
penetration (cm below y = 0). `direct` predicts every local rotation and is trained on positions
(by forward kinematics, root from the head), velocities, rotations and the foot terms.
The five-point kinds (`manikin-5p`, `direct-5p`) see the ground-truth ankles as their feet input
(with the same position noise as the trackers, no rotations); `manikin-5p` puts them through the
leg solver and learns the wrist rotations (6D) in place of ankle targets.

A `pop` term (weight 0 unless a config sets it) penalises an elbow or knee that moves more than
POP_MARGIN_M farther between consecutive frames than the ground truth's does (a hinge, cm): the
flips and snaps that eval's Pops counts at 5 cm, including the step out of a primed stream start;
`pop_start` (weight 0 unless set) is the same hinge on that first step alone, since a window's
start is one step in sixty of the `pop` mean. `hand_reach` (weight 0 unless set) is the distance
of each solved wrist from its tracker, zero wherever the torso leaves the hand in reach.

A config may add a `finetune` stage (its own minutes, learning rate, steps per epoch and loss
weights over the main ones), or a list of them (each one's weights over the stage before), that
continue the same run, optimiser and log after the main stage ends; best.pt is then the best
validation epoch of the last stage, and the summary's minutes are the whole run's. Appending a
stage to a finished run's config and training again resumes it into that stage.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from .body import Joint
from .model import ModelConfig, StreamingModel, matrix_to_6d, parameter_count, quat_to_6d
from .pose_assembly import predict_pose
from .torch_kinematics import BodySolver, TorchLimbSpec
from .training_data import FrameSet, WindowSampler, concat_frame_sets, eval_set, limb_specs, select_people, training_variants

FEET = [int(Joint.LEFT_ANKLE), int(Joint.RIGHT_ANKLE), int(Joint.LEFT_FOOT), int(Joint.RIGHT_FOOT)]
TOES = [int(Joint.LEFT_FOOT), int(Joint.RIGHT_FOOT)]
MIDS = [int(Joint.LEFT_ELBOW), int(Joint.RIGHT_ELBOW), int(Joint.LEFT_KNEE), int(Joint.RIGHT_KNEE)]
WRISTS = [int(Joint.LEFT_WRIST), int(Joint.RIGHT_WRIST)]
#: Step excess (m) over the ground truth's that the `pop` term lets pass.
POP_MARGIN_M = 0.02


@dataclass
class TrainConfig:
    name: str = "manikin-s"
    model: ModelConfig = field(default_factory=ModelConfig)
    seed: int = 1
    cache: str = ".cache/manikin-data"
    run_dir: str = "runs/manikin-s"
    window: int = 60
    batch: int = 32
    lr: float = 2e-3
    weight_decay: float = 1e-4
    steps_per_epoch: int = 300
    epochs: int = 40
    max_minutes: float = 55.0
    threads: int = 0
    validation_clips: int = 96
    noise_position_m: float = 0.002
    noise_rotation_deg: float = 1.0
    weights: dict = field(default_factory=lambda: {"position": 1.0, "velocity": 1.0, "rotation": 2.0, "swivel": 2.0, "ankle": 1.0, "toe": 2.0,
                                                   "contact": 0.5, "skate": 1.0, "floor": 1.0, "swivel_angle": 1.0, "pop": 0.0, "pop_start": 0.0, "hand_reach": 0.0})
    #: Optional later stages: {"minutes", "lr", "steps_per_epoch", "epochs", "weights"} over the
    #: stage before, one dict or a list of them.
    finetune: dict | list = field(default_factory=dict)
    #: Train the extra people's training split too, with the new-people variants
    #: (`training_data.training_variants`), sampled by `dataset_shares`.
    breadth: bool = False
    #: Share of the training windows per dataset ("bandai", "extra"); {} = by length.
    dataset_shares: dict = field(default_factory=dict)
    #: Within each dataset share, the windows per person: "length" (by frames) or "sqrt" (by
    #: the square root of a person's frames; `training_data.WindowSampler`).
    person_weighting: str = "length"
    #: Validation sets, the best epoch chosen on their clips together: "bandai-validation",
    #: "people-validation".
    validation: list = field(default_factory=lambda: ["bandai-validation"])
    #: Training people ("cmu:08", "hdm05:mm", ...) left out of training and validated on with
    #: the validation sets: a fold of the training people, so that recipes can be compared on
    #: more unseen people than people-validation has (docs/experiments.md). [] for a shipped model.
    holdout_people: list = field(default_factory=list)
    #: The new-people variants also get other arm poses and crouching (`augment.perturb_limbs`).
    limb_perturbation: bool = False
    #: New-people variants drawn per Bandai clip (twice as many per extra clip): more draws of
    #: the same augmentations (`training_data.training_variants`); 1 = the shipped recipe.
    new_people_variants: int = 1
    #: One fixed random offset per training window for each tracker, in its own frame (a
    #: headset worn differently, a controller gripped another way): `augment.DEVICE_OFFSET_SIGMAS`.
    device_offsets: bool = False
    #: Start from an exported model's weights (an ONNX path, relative to the repository), e.g.
    #: the shipped model: its training minutes (`manikin.training_minutes`) count into this run's.
    init_from: str = ""
    #: Run network, solver and losses as one `torch.compile`d function (inductor, CPU): 1.76x the
    #: frames a second of the plain step at batch 64 x 60, after about 10 minutes of compiling
    #: that count into the run's minutes (docs/RESULTS.md, profile-step --compile).
    compile: bool = False
    #: Decay per step of an exponential moving average of the weights (torch's AveragedModel;
    #: 0 = none). With it, validation, best.pt and so the export are the average's weights;
    #: the optimiser still steps the model's own. 0.998 averages over about the last 500 steps.
    ema: float = 0.0

    @classmethod
    def load(cls, path: Path, **overrides) -> "TrainConfig":
        doc = json.loads(Path(path).read_text())
        model = ModelConfig(**doc.pop("model", {}))
        weights = {**cls().weights, **doc.pop("weights", {})}
        unknown = set(doc) - {f for f in cls.__dataclass_fields__}
        if unknown:
            raise ValueError(f"TrainConfig: unknown keys {sorted(unknown)} in {path}")
        cfg = cls(**doc, model=model, weights=weights)
        return replace(cfg, **overrides) if overrides else cfg

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["model"] = self.model.as_dict()
        return d


def _tensor(a, dtype=torch.float32):
    return torch.as_tensor(np.ascontiguousarray(a), dtype=dtype)


def gather_windows(fs: FrameSet, clip_idx: np.ndarray, first: np.ndarray, length: int) -> dict:
    idx = first[:, None] + np.arange(length)[None]
    batch = {k: _tensor(v[idx], torch.float32) for k, v in fs.arrays.items()}
    batch["prev_positions"] = _tensor(fs.arrays["tracker_positions"][first - 1])
    batch["prev_rotations"] = _tensor(fs.arrays["tracker_rotations"][first - 1])
    # The five-point task's feet: the ankles (the same numbers as the ankle_targets labels).
    batch["feet"] = batch["ankle_targets"].clone()
    batch["prev_feet"] = _tensor(fs.arrays["ankle_targets"][first - 1])
    batch["scale"] = _tensor(fs.scale[clip_idx])
    return batch


def network_inputs(config: ModelConfig, batch: dict) -> tuple[list, list]:
    """(per-frame inputs, the frame before them) of the model: [tracker positions, rotations]
    for three trackers, [head, wrist and ankle positions (B, T, 5, 3)] for five points."""
    if config.five_point:
        return ([torch.cat([batch["tracker_positions"], batch["feet"]], dim=-2)],
                [torch.cat([batch["prev_positions"], batch["prev_feet"]], dim=-2)])
    return [batch["tracker_positions"], batch["tracker_rotations"]], [batch["prev_positions"], batch["prev_rotations"]]


def primed(frames: list, prevs: list, steps: int) -> list:
    """The model's inputs (frames, then prevs) with `steps` copies of the first frame in front
    (the first frame held still, its own previous frame), as the runtime primes a stream;
    outputs of those steps are dropped."""
    if steps <= 0:
        return [*frames, *prevs]
    return [torch.cat([f[:, :1].expand(-1, steps, *f.shape[2:]), f], dim=1) for f in frames] + [f[:, 0] for f in frames]


def drop_primed(out: dict, steps: int) -> dict:
    return {k: v[:, steps:] for k, v in out.items()} if steps > 0 else out


def add_noise(batch: dict, rng: torch.Generator, pos_sigma: float, rot_sigma_deg: float, *, five_point: bool = False) -> dict:
    """Device noise on the inputs: the tracker positions and rotations, or for five points the
    tracker and feet positions (the rotations there are the wrist labels, left clean)."""
    if pos_sigma <= 0 and rot_sigma_deg <= 0:
        return batch
    out = dict(batch)
    p = batch["tracker_positions"]
    out["tracker_positions"] = p + torch.randn(p.shape, generator=rng) * pos_sigma
    if five_point:
        out["feet"] = batch["feet"] + torch.randn(batch["feet"].shape, generator=rng) * pos_sigma
        return out
    q = batch["tracker_rotations"]
    rv = torch.randn(q.shape[:-1] + (3,), generator=rng) * math.radians(rot_sigma_deg)
    ang = rv.norm(dim=-1, keepdim=True)
    dq = torch.cat([rv * 0.5, torch.ones_like(ang)], dim=-1)  # small-angle quaternion
    dq = dq / dq.norm(dim=-1, keepdim=True)
    from .torch_kinematics import qmul

    out["tracker_rotations"] = qmul(dq, q)
    return out


def add_device_offsets(batch: dict, rng: torch.Generator) -> dict:
    """Per window and tracker one fixed offset in the tracker's own frame (`augment.device_offset`,
    its sigmas), on every frame of the window and the frame before it: p' = p + R t, R' = R dq."""
    from .augment import DEVICE_OFFSET_SIGMAS
    from .torch_kinematics import qmul, qnormalize, qrot

    pos_sigma = torch.tensor(DEVICE_OFFSET_SIGMAS["position_m"], dtype=torch.float32)
    rot_sigma = torch.tensor([math.radians(x) for x in DEVICE_OFFSET_SIGMAS["rotation_deg"]], dtype=torch.float32)
    q = batch["tracker_rotations"]
    b, n = q.shape[0], q.shape[2]
    shift = torch.randn((b, 1, n, 3), generator=rng) * pos_sigma[None, None, :, None]
    rv = torch.randn((b, 1, n, 3), generator=rng) * rot_sigma[None, None, :, None]
    ang = rv.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    dq = torch.cat([rv / ang * torch.sin(ang / 2), torch.cos(ang / 2)], dim=-1)
    out = dict(batch)
    for pk, qk, d, t in (("tracker_positions", "tracker_rotations", dq, shift), ("prev_positions", "prev_rotations", dq[:, 0], shift[:, 0])):
        rot = batch[qk]
        out[pk] = batch[pk] + qrot(rot, t.expand(rot.shape[:-1] + (3,)))
        out[qk] = qnormalize(qmul(rot, d.expand(rot.shape)))
    return out


def rot_l1(m, q):
    """L1 between predicted rotation matrices (..., 3, 3) and label quaternions (..., 4), in 6D."""
    return (matrix_to_6d(m) - quat_to_6d(q)).abs().mean()


def losses(cfg: TrainConfig, out: dict, wp: torch.Tensor, batch: dict) -> dict:
    """The weighted total of the config's terms (`loss_terms`), and each term (detached)."""
    return weighted_losses(cfg.weights, loss_terms(cfg.model, out, wp, batch, cfg.weights))


def weighted_losses(weights: dict, terms: dict) -> dict:
    total = sum(weights.get(k, 0.0) * v for k, v in terms.items())
    return {"total": total, **{k: v.detach() for k, v in terms.items()}}


def loss_terms(model_cfg: ModelConfig, out: dict, wp: torch.Tensor, batch: dict, weights: dict | None = None) -> dict:
    """Every loss term (undetached). The optional terms (`hand_reach`, `pop`, `pop_start`) are
    computed where `weights` gives them a weight, and always with `weights=None`: a compiled
    training step then does not depend on the stage's weights (one compile for every stage)."""
    gt = batch["joint_positions"]
    cm = 100.0
    terms = {"position": (wp - gt).abs().mean() * cm}
    vel = 0.0
    for g in (1, 3, 5):
        vel = vel + ((wp[:, g:] - wp[:, :-g]) - (gt[:, g:] - gt[:, :-g])).abs().mean() * cm
    terms["velocity"] = vel / 3
    if not model_cfg.solver:
        terms["rotation"] = rot_l1(out["local_rotations"][..., 1:, :, :], batch["joint_rotations"][..., 1:, :]) + rot_l1(out["root_rotation"], batch["root_rotation"])
    else:
        terms["rotation"] = rot_l1(out["root_rotation"], batch["root_rotation"]) + rot_l1(out["torso_rotations"], batch["torso_rotations"])
        terms["swivel"] = (out["swivel_cos_sin"] - batch["swivel_cos_sin"]).abs().mean()
        # The wrapped angle too: its gradient does not vanish half a turn away, where (cos, sin)
        # L1 alone lets a limb settle with its swivel flipped (the twist limit then hides it).
        cs = out["swivel_cos_sin"]
        d = torch.atan2(cs[..., 1], cs[..., 0]) - batch["swivel"]
        terms["swivel_angle"] = torch.atan2(torch.sin(d), torch.cos(d)).abs().mean()
        if model_cfg.five_point:
            terms["rotation"] = terms["rotation"] + rot_l1(out["wrist_rotations"], batch["tracker_rotations"][..., 1:, :])
        else:
            terms["ankle"] = (out["ankle_targets"] - batch["ankle_targets"]).abs().mean() * cm
        terms["toe"] = (out["toe_directions"] - batch["toe_directions"]).abs().mean()
        c = batch["contacts"].float()
        p = out["contacts"].clamp(1e-6, 1 - 1e-6)
        terms["contact"] = -(c * torch.log(p) + (1 - c) * torch.log(1 - p)).mean()
    planted = batch["contacts"][:, 1:].float()  # (B, T-1, 2)
    feet_v = (wp[:, 1:, TOES] - wp[:, :-1, TOES])[..., [0, 2]].norm(dim=-1)
    terms["skate"] = (feet_v * planted).sum() / planted.sum().clamp_min(1.0) * cm
    terms["floor"] = torch.relu(-wp[..., FEET, 1]).mean() * cm
    if weights is None or weights.get("hand_reach", 0.0):
        terms["hand_reach"] = hand_miss(wp, batch["tracker_positions"]).mean()
    if weights is None or weights.get("pop", 0.0) or weights.get("pop_start", 0.0):
        excess = pop_excess(wp, gt)
        terms["pop"] = excess.mean()
        # The first step of a window is the step out of its primed start.
        terms["pop_start"] = excess[:, 0].mean()
    return terms


def forward_terms(model: StreamingModel, batch: dict, solver, weights: dict | None = None) -> dict:
    """One training step's forward pass: the network over the windows (primed), the body, every
    loss term (`loss_terms`). With `weights=None` nothing in it depends on the stage (the stages
    differ in learning rate and weights), so a compiled step compiles once for the whole run;
    `profile-step --compile` compiles the same function."""
    mc = model.config
    out, _ = model(*primed(*network_inputs(mc, batch), mc.prime_steps), batch["scale"], model.initial_state(batch["scale"].shape[0]))
    out = drop_primed(out, mc.prime_steps)
    wp, _ = predict_pose(mc, out, solver, batch["tracker_positions"], batch["tracker_rotations"], batch["feet"])
    return loss_terms(mc, out, wp, batch, weights)


def finetune_stages(finetune: dict | list | None) -> list[dict]:
    """A config's `finetune` (one stage's dict, a list of them, or nothing) as its list of stages."""
    stages = [finetune] if isinstance(finetune, dict) else list(finetune or [])
    return [st for st in stages if st]


def hand_miss(wp: torch.Tensor, trackers: torch.Tensor) -> torch.Tensor:
    """(B, T, 2): cm between each solved wrist and its tracker (the solver's target), 0 wherever
    the torso leaves it in reach: the `hand_reach` term, which pulls the torso (and the collar's
    reach assist) toward a hand it left out of reach."""
    d = wp[:, :, WRISTS] - trackers[:, :, 1:3]
    return (d * d).sum(-1).clamp_min(1e-12).sqrt() * 100.0


def pop_excess(wp: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """(B, T-1, 4): cm by which each step of an elbow or knee (left, right elbow; left, right
    knee) is longer than the ground truth's step plus POP_MARGIN_M, else 0 (the `pop` hinge)."""
    dp, dg = wp[:, 1:, MIDS] - wp[:, :-1, MIDS], gt[:, 1:, MIDS] - gt[:, :-1, MIDS]
    step_p = (dp * dp).sum(-1).clamp_min(1e-12).sqrt()
    step_g = (dg * dg).sum(-1).clamp_min(1e-12).sqrt()
    return torch.relu(step_p - step_g - POP_MARGIN_M) * 100.0


def learning_rate(base: float, progress: float, warmup: float = 0.03, floor: float = 0.02) -> float:
    """Linear warm-up over the first `warmup` of the run, then cosine decay to `floor` x base."""
    if progress < warmup:
        return base * max(progress / warmup, 0.05)
    p = min(1.0, (progress - warmup) / (1 - warmup))
    return base * (floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * p)))


def make_solver(specs: list, clip_idx: np.ndarray, offsets: np.ndarray, knee_softness: float) -> BodySolver:
    s = BodySolver.__new__(BodySolver)
    s.knee_softness = knee_softness
    s.offsets = _tensor(offsets[clip_idx])[:, None]
    s.limbs = [TorchLimbSpec.stack([specs[c][limb] for c in clip_idx], row_dims=1, dtype=torch.float32) for limb in range(4)]
    return s


@torch.no_grad()
def validate(model: StreamingModel, fs: FrameSet, specs: list, clips: int) -> dict:
    """MPJPE, H-PE and F-PE (cm) over whole clips, streamed from a zero state (online)."""
    model.eval()
    errs, hands, feet = [], [], []
    for i in range(min(clips, fs.clips)):
        b = clip_batch(fs.clip(i))
        if model.config.offline:
            out = _offline_outputs(model, b, float(fs.scale[i]))
        else:
            pin = primed(*network_inputs(model.config, b), model.config.prime_steps)
            out, _ = model(*pin, _tensor(fs.scale[i : i + 1]), model.initial_state(1))
            out = drop_primed(out, model.config.prime_steps)
        wp, _ = predict_pose(model.config, out, make_solver(specs, np.array([i]), fs.offsets, model.config.knee_softness), b["tracker_positions"], b["tracker_rotations"], b["feet"])
        ex = fs.clip(i)
        e = (wp[0] - _tensor(ex["joint_positions"])).norm(dim=-1) * 100
        errs.append(float(e.mean()))
        hands.append(float(e[:, [int(Joint.LEFT_WRIST), int(Joint.RIGHT_WRIST)]].mean()))
        feet.append(float(e[:, FEET].mean()))
    model.train()
    return {"MPJPE": float(np.mean(errs)), "H-PE": float(np.mean(hands)), "F-PE": float(np.mean(feet))}


def _offline_outputs(model: StreamingModel, b: dict, scale: float) -> dict:
    """The offline kind over a whole clip as it runs when shipped: blended windows."""
    frames = [x[0].numpy() for x in network_inputs(model.config, b)[0]]
    return {k: _tensor(v)[None] for k, v in model.run_offline(frames, scale).items()}


def clip_batch(ex: dict) -> dict:
    """One whole clip as a batch of one, its first frame standing in for the frame before."""
    b = {k: _tensor(ex[k])[None] for k in ("tracker_positions", "tracker_rotations", "joint_positions", "ankle_targets")}
    b["feet"] = b["ankle_targets"]
    for k, prev in (("tracker_positions", "prev_positions"), ("tracker_rotations", "prev_rotations"), ("feet", "prev_feet")):
        b[prev] = b[k][:, 0]
    return b


def feature_statistics(model: StreamingModel, fs: FrameSet, sampler: WindowSampler, batches: int = 20) -> None:
    feats = []
    for _ in range(batches):
        c, first = sampler.sample(64)
        b = gather_windows(fs, c, first, sampler.length)
        frames, prevs = network_inputs(model.config, b)
        f, _, _ = model.features(*frames, *prevs, b["scale"])
        feats.append(f.reshape(-1, f.shape[-1]))
    f = torch.cat(feats)
    model.feature_mean.copy_(f.mean(0))
    model.feature_std.copy_(f.std(0).clamp_min(1e-3))


def train(cfg: TrainConfig, *, train_set: FrameSet | None = None, val_set: FrameSet | None = None, progress: bool = True, log=print) -> dict:
    """Train (or resume) the run in `cfg.run_dir`; returns the final log entry."""
    from tqdm import tqdm

    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    run = Path(cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.json").write_text(json.dumps(cfg.as_dict(), indent=1) + "\n")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    train_set = training_set(cfg, train_set, progress=progress)
    if val_set is None:
        val_set = validation_set(cfg)
    specs = limb_specs(train_set.offsets)
    val_specs = limb_specs(val_set.offsets)
    sampler = WindowSampler(train_set, cfg.window, rng, cfg.dataset_shares or None, cfg.person_weighting)
    model = StreamingModel(cfg.model)
    prior_minutes = 0.0
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    step = 0
    ckpt = run / "checkpoint.pt"
    epoch, elapsed, history = 0, 0.0, []
    stage, stage_elapsed, stage_step = 0, 0.0, 0
    if ckpt.exists():
        state = torch.load(ckpt, weights_only=False)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        epoch, elapsed, history, step = state["epoch"], state["elapsed"], state["history"], state["step"]
        stage, stage_elapsed, stage_step = state.get("stage", 0), state.get("stage_elapsed", elapsed), state.get("stage_step", step)
        rng.bit_generator.state = state["numpy_rng"]
        gen.set_state(state["torch_rng"])
        sampler.rng = rng
        log(f"resumed {run} at epoch {epoch}, stage {stage} ({elapsed / 60:.1f} min so far)")
    elif cfg.init_from:
        from .export import model_from_onnx, onnx_training_minutes

        source = REPO_ROOT / cfg.init_from
        if not source.exists():
            base = Path(cfg.init_from).stem
            raise FileNotFoundError(f"train: init_from {cfg.init_from} not found: train configs/{base}.json and export it there "
                                    f"(`python -m manikin_train export --models {base} --runs runs --out runs`)")
        start = model_from_onnx(source)
        if start.config.as_dict() != cfg.model.as_dict():
            raise ValueError(f"train: init_from {cfg.init_from} is a {start.config.as_dict()} model, the config asks for {cfg.model.as_dict()}")
        model.load_state_dict(start.state_dict())
        elapsed = prior_minutes = 60.0 * onnx_training_minutes(source)
        log(f"{cfg.name}: starting from {cfg.init_from} ({prior_minutes / 60:.1f} min of training in it)")
    else:
        feature_statistics(model, train_set, sampler)
        if cfg.model.solver:
            # Swivel outputs start at the data's mean direction (the limb's usual side).
            with torch.no_grad():
                mean_cs = torch.as_tensor(train_set.arrays["swivel_cos_sin"].reshape(-1, 8).mean(0))
                model.head[-1].bias[cfg.model.output_slice("swivel_cos_sin")] = mean_cs * 2.0
    averaged = None
    if cfg.ema:
        if not 0.0 < cfg.ema < 1.0:
            raise ValueError(f"TrainConfig: ema must be in (0, 1), got {cfg.ema}")
        from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

        averaged = AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(cfg.ema), use_buffers=True)
        if ckpt.exists():
            if "ema" not in state:
                raise ValueError(f"train: {ckpt} was trained without `ema`; resume it with the config it was started with")
            averaged.load_state_dict(state["ema"])
    judged = averaged.module if averaged is not None else model  # what is validated and saved as best.pt
    log(f"{cfg.name}: {parameter_count(model):,} parameters, {train_set.clips} training clips ({int(train_set.lengths.sum()):,} frames)")
    stages = [cfg]
    for ft in finetune_stages(cfg.finetune):
        ft = dict(ft)
        stages.append(replace(cfg, lr=ft.pop("lr", cfg.lr), steps_per_epoch=ft.pop("steps_per_epoch", cfg.steps_per_epoch),
                              max_minutes=ft.pop("minutes", cfg.max_minutes), epochs=ft.pop("epochs", cfg.epochs),
                              weights={**stages[-1].weights, **ft.pop("weights", {})}))
        if ft:
            raise ValueError(f"TrainConfig: unknown finetune keys {sorted(ft)}")

    def snapshot() -> dict:
        """Everything a resume needs, at the current epoch, stage and stage progress."""
        return {"model": model.state_dict(), "optimizer": opt.state_dict(), "step": step, "epoch": epoch, "elapsed": elapsed,
                "stage": stage, "stage_elapsed": stage_elapsed, "stage_step": stage_step,
                "history": history, "numpy_rng": rng.bit_generator.state, "torch_rng": gen.get_state(), "config": cfg.as_dict(),
                **({"ema": averaged.state_dict()} if averaged is not None else {})}

    step_terms = torch.compile(forward_terms) if cfg.compile else forward_terms

    lr = cfg.lr
    stage_stopped = "epochs" if epoch >= cfg.epochs else "time"
    while stage < len(stages):
        sc = stages[stage]
        best = min((h["val"]["MPJPE"] for h in history if h.get("stage", 0) == stage), default=math.inf)
        total_steps = sc.epochs * sc.steps_per_epoch
        stage_epochs = sum(1 for h in history if h.get("stage", 0) == stage)
        # An epoch starts only if it can end within the stage's minutes (as long as the last one
        # took): the time budget is a bound, not a point after which one more epoch runs.
        last_dt = 0.0
        while stage_epochs < sc.epochs and stage_elapsed + last_dt <= sc.max_minutes * 60:
            t0 = time.time()
            sums: dict[str, float] = {}
            bar = tqdm(range(sc.steps_per_epoch), desc=f"epoch {epoch + 1}" + (f" (stage {stage + 1})" if stage else f"/{sc.epochs}"), unit="step", disable=not progress, leave=False)
            for _ in bar:
                # Warm-up, then cosine decay over whichever runs out first: the steps or the minutes.
                frac = max(stage_step / total_steps, (stage_elapsed + time.time() - t0) / (sc.max_minutes * 60))
                lr = learning_rate(sc.lr, frac)
                for g in opt.param_groups:
                    g["lr"] = lr
                c, first = sampler.sample(sc.batch)
                batch = gather_windows(train_set, c, first, sc.window)
                if sc.device_offsets and not sc.model.five_point:
                    batch = add_device_offsets(batch, gen)
                batch = add_noise(batch, gen, sc.noise_position_m, sc.noise_rotation_deg, five_point=sc.model.five_point)
                solver = make_solver(specs, c, train_set.offsets, sc.model.knee_softness)
                ls = weighted_losses(sc.weights, step_terms(model, batch, solver, None if cfg.compile else sc.weights))
                opt.zero_grad(set_to_none=True)
                ls["total"].backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
                opt.step()
                if averaged is not None:
                    averaged.update_parameters(model)
                step += 1
                stage_step += 1
                for k, v in ls.items():
                    sums[k] = sums.get(k, 0.0) + float(v.detach())
                bar.set_postfix(loss=f"{float(ls['total'].detach()):.3f}", pos=f"{float(ls['position']):.2f}cm")
            epoch += 1
            stage_epochs += 1
            val = validate(judged, val_set, val_specs, sc.validation_clips)
            dt = time.time() - t0
            last_dt = dt
            elapsed += dt
            stage_elapsed += dt
            entry = {"epoch": epoch, "stage": stage, "minutes": round(elapsed / 60, 2), "lr": lr, "step": step,
                     "train": {k: v / sc.steps_per_epoch for k, v in sums.items()}, "val": val}
            history.append(entry)
            with (run / "log.jsonl").open("a") as f:
                f.write(json.dumps(entry) + "\n")
            log(f"epoch {epoch}: loss {entry['train']['total']:.3f} train position {entry['train']['position']:.2f} cm, validation MPJPE {val['MPJPE']:.2f} cm H-PE {val['H-PE']:.3f} cm F-PE {val['F-PE']:.3f} cm ({entry['minutes']:.1f} min)")
            _save(run / "checkpoint.pt", snapshot())
            if val["MPJPE"] < best:
                best = val["MPJPE"]
                torch.save({"model": judged.state_dict(), "config": cfg.as_dict(), "epoch": epoch, "elapsed": elapsed, "val": val}, run / "best.pt")
        stage_stopped = "epochs" if stage_epochs >= sc.epochs else "time"
        stage += 1
        if stage < len(stages):
            stage_elapsed, stage_step = 0.0, 0
            log(f"{cfg.name}: stage {stage} stopped by {stage_stopped}; fine-tuning ({stages[stage].max_minutes:g} min)")
            _save(run / "checkpoint.pt", snapshot())
            # The state at the stage boundary, kept: a copy of the run with it as its checkpoint.pt
            # tries other later stages on the same earlier ones.
            _save(run / f"stage-{stage}-start.pt", snapshot())
    best = min((h["val"]["MPJPE"] for h in history if h.get("stage", 0) == len(stages) - 1), default=math.inf)
    final = history[-1] if history else {}
    stage_minutes = [round(sum(h["minutes"] - p for h, p in _stage_gaps(history, k)), 2) for k in range(len(stages))]
    summary = {"name": cfg.name, "epochs": epoch, "minutes": round(elapsed / 60, 2), "stage_minutes": stage_minutes, "final": final, "best_val_MPJPE": best,
               "stopped_by": stage_stopped}
    (run / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


REPO_ROOT = Path(__file__).resolve().parent.parent.parent


def training_set(cfg: TrainConfig, given: FrameSet | None = None, *, progress: bool = False) -> FrameSet:
    """The windows' source: `given` or the cached training variants, less `cfg.holdout_people`."""
    fs = given if given is not None else training_variants(Path(cfg.cache), cfg.seed, cfg.model.reference_height, breadth=cfg.breadth, fps=cfg.model.fps, progress=progress,
                                                                         limbs=cfg.limb_perturbation, new_people=cfg.new_people_variants)
    return select_people(fs, cfg.holdout_people, keep=False) if cfg.holdout_people else fs


def validation_set(cfg: TrainConfig) -> FrameSet:
    """The config's validation sets' clips together (`cfg.validation`), and the held-out training
    people's clips as captured (`cfg.holdout_people`)."""
    from .training_data import people_set

    sets = []
    for name in cfg.validation:
        if name == "people-validation":
            sets.append(people_set(Path(cfg.cache), "validation", cfg.model.fps, cfg.model.reference_height))
        elif name == "bandai-validation":
            sets.append(eval_set(Path(cfg.cache), "bandai", "validation", cfg.model.fps, cfg.model.reference_height))
        else:
            raise ValueError(f"TrainConfig: unknown validation set {name!r} (expected bandai-validation, people-validation)")
    if cfg.holdout_people:
        sets.append(select_people(people_set(Path(cfg.cache), "train", cfg.model.fps, cfg.model.reference_height), cfg.holdout_people))
    return concat_frame_sets(sets)


def _save(path: Path, state: dict) -> None:
    """Write a checkpoint atomically (a crash mid-write leaves the previous one)."""
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def _stage_gaps(history: list, stage: int):
    """(entry, minutes at the previous entry) for the epochs of `stage`."""
    prev = 0.0
    for h in history:
        if h.get("stage", 0) == stage:
            yield h, prev
        prev = h["minutes"]
