"""The networks: input features that do not depend on where the user stands or faces, a
streaming recurrent backbone, and the output heads of `manikin-s` and of the `direct` baseline.

Everything from raw tracker poses to world-frame outputs is inside the module, so the exported
ONNX graph takes what the runtime has (this frame's and the previous frame's tracker poses, the
body scale and the recurrent state) and gives what the solver needs; the browser re-implements
no feature code.

Features (per tracker: head, left wrist, right wrist), all in the heading frame: the rotation of
the head's twist about the vertical axis, at the head's horizontal position, floor height kept:
- rotation as 6D (first two columns of the matrix), 6;
- rotational velocity R_prev^T R as 6D, 6;
- position, times the body scale (training body height / user height), 3;
- velocity (m/s at the model rate), times the body scale, 3.
3 x 18 = 54 numbers a frame (docs/model.md, Input features; EgoPoser's head-relative frame).

Five-point models (`manikin-5p`, `direct-5p`, the MANIKIN paper's second task) take
positions only: head, left wrist, right wrist, left ankle, right ankle. Their heading frame comes
from the positions (`point_heading`: the horizontal direction from the right wrist and ankle to
the left ones), at the head's horizontal position; per point, position and velocity (6), plus
the heading's turn since the previous step (2): 5 x 6 + 2 = 32 numbers a frame. `manikin-5p`
predicts what positions cannot fix: pelvis rotation, torso, swivels, the world wrist rotations
and toe directions, foot contacts; the given ankles are the leg solver's targets.

Rotations come out as matrices (columns; the runtime turns them into quaternions with
gl-matrix). Outputs (`manikin`): pelvis world rotation, local rotations of the 7 torso joints, (cos, sin) of
the 4 swivels, ankle targets (world, in the user's size) and toe directions (world), foot-contact
probabilities. `direct`: pelvis world rotation and the local rotations of all 21 other joints.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from .body import JOINT_COUNT
from .offline_windows import run_windowed
from .torch_kinematics import quat_from_mat3

TRACKERS = 3
FEATURES_PER_TRACKER = 18
INPUT_FEATURES = TRACKERS * FEATURES_PER_TRACKER
TORSO_COUNT = 7
#: Five-point input: head, left wrist, right wrist, left ankle, right ankle (positions only).
POINTS = 5
FEATURES_PER_POINT = 6
POINT_FEATURES = POINTS * FEATURES_PER_POINT + 2
#: `manikin-l`: the offline model (issue: the paper's MANIKIN-L), manikin's outputs from a
#: bidirectional GRU that sees the window's future frames too.
MODEL_KINDS = ("manikin", "direct", "manikin-5p", "direct-5p", "manikin-l", "manikin-l5p")
TEMPORAL_KINDS = ("gru", "conv")


@dataclass(frozen=True)
class ModelConfig:
    kind: str = "manikin"
    hidden: int = 160
    layers: int = 2
    fps: float = 30.0
    #: Standing height (m) of the body the network sees (inputs are scaled to it).
    reference_height: float = 1.6715
    #: At a stream's start the runtime first runs this many steps on the first frame held still
    #: (the recurrent state settles before the first output is used); training does the same at
    #: the start of every window.
    prime_steps: int = 0
    #: Soft knees (m; `torch_kinematics.soften_reach`): training, eval and the runtime draw leg
    #: targets within this of full reach in. Five-point models, whose ankle targets are given,
    #: use less, so the feet stay on them.
    knee_softness: float = 0.01
    #: The offline kind's temporal layers: "gru" (bidirectional GRU, `layers` deep) or "conv"
    #: (non-causal temporal convolution: `layers` residual blocks of kernel 3, dilations 1, 2,
    #: 4, ..., so each frame sees 2**layers - 1 frames either side). Causal kinds use "gru".
    temporal: str = "gru"
    #: The offline kind runs a whole track in windows of this many frames, neighbours sharing
    #: `offline_overlap` of them, blended (offline_windows.py).
    offline_window: int = 240
    offline_overlap: int = 60
    #: Dropout in training (none in eval and export): between GRU layers or after each
    #: convolution, and on the head's input. 0 in every model before manikin-l's.
    dropout: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in MODEL_KINDS:
            raise ValueError(f"ModelConfig: kind must be one of {MODEL_KINDS}, got {self.kind!r}")
        if self.temporal not in TEMPORAL_KINDS:
            raise ValueError(f"ModelConfig: temporal must be one of {TEMPORAL_KINDS}, got {self.temporal!r}")
        if self.temporal != "gru" and not self.offline:
            raise ValueError(f"ModelConfig: temporal {self.temporal!r} sees the future: only the offline kind (manikin-l) can use it")
        if self.offline and self.prime_steps:
            raise ValueError("ModelConfig: the offline kind has no stream to prime (prime_steps must be 0)")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"ModelConfig: dropout must be in [0, 1), got {self.dropout}")
        if not 0 <= self.offline_overlap < self.offline_window:
            raise ValueError(f"ModelConfig: need 0 <= offline_overlap < offline_window, got {self.offline_overlap}, {self.offline_window}")

    @property
    def five_point(self) -> bool:
        """Positions of head, hands and feet in, no rotations (the `-5p` kinds)."""
        return self.kind.endswith("5p")

    @property
    def solver(self) -> bool:
        """Outputs go through the analytic limb solver (`manikin`, `manikin-5p`)."""
        return self.kind.startswith("manikin")

    @property
    def offline(self) -> bool:
        """Sees the future as well as the past (`manikin-l`, for recorded tracks): no streaming;
        run over windows of a whole track with no state carried between them."""
        return self.kind in ("manikin-l", "manikin-l5p")

    @property
    def bidirectional(self) -> bool:
        """The offline kind's bidirectional GRU."""
        return self.offline and self.temporal == "gru"

    @property
    def receptive_half(self) -> int | None:
        """Frames either side a frame's outputs depend on (conv), None where unbounded (GRU)."""
        return 2**self.layers - 1 if self.temporal == "conv" else None

    @property
    def input_features(self) -> int:
        return POINT_FEATURES if self.five_point else INPUT_FEATURES

    @property
    def outputs(self) -> int:
        return sum(n for _, n in self.output_layout)

    @property
    def output_layout(self) -> tuple[tuple[str, int], ...]:
        """The head's raw numbers, block by block in order: (name, count). `decode` and the
        training's output initialisation slice them by name (`output_slice`)."""
        if not self.solver:
            return (("local_rotations", JOINT_COUNT * 6),)
        ends = ("wrist_rotations", 2 * 6) if self.five_point else ("ankle_targets", 2 * 3)
        return (("rotations", 6 * (1 + TORSO_COUNT)), ("swivel_cos_sin", 4 * 2), ends, ("toe_directions", 2 * 3), ("contacts", 2))

    def output_slice(self, name: str) -> slice:
        """Where block `name` of `output_layout` lies in the head's raw numbers."""
        at = 0
        for block, n in self.output_layout:
            if block == name:
                return slice(at, at + n)
            at += n
        raise KeyError(f"ModelConfig: a {self.kind} model has no output block {name!r} (blocks: {', '.join(b for b, _ in self.output_layout)})")

    def as_dict(self) -> dict:
        return asdict(self)


def _quat_matrix_coefficients() -> torch.Tensor:
    """C (4, 4, 3, 3) with R(q)_kl = sum_ij C_ijkl q_i q_j for a unit quaternion (x, y, z, w)."""
    c = torch.zeros(4, 4, 3, 3)
    x, y, z, w = range(4)

    def add(k, l, i, j, v):
        c[i, j, k, l] += v

    # 1 - 2(y^2 + z^2) written as w^2 + x^2 - y^2 - z^2 (exact for unit q), etc.
    for k, (p, m1, m2) in enumerate(((x, y, z), (y, x, z), (z, x, y))):
        add(k, k, w, w, 1.0)
        add(k, k, p, p, 1.0)
        add(k, k, m1, m1, -1.0)
        add(k, k, m2, m2, -1.0)
    add(0, 1, x, y, 2.0), add(0, 1, z, w, -2.0)
    add(1, 0, x, y, 2.0), add(1, 0, z, w, 2.0)
    add(0, 2, x, z, 2.0), add(0, 2, y, w, 2.0)
    add(2, 0, x, z, 2.0), add(2, 0, y, w, -2.0)
    add(1, 2, y, z, 2.0), add(1, 2, x, w, -2.0)
    add(2, 1, y, z, 2.0), add(2, 1, x, w, 2.0)
    return c


_QC = _quat_matrix_coefficients()


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4), as one quadratic form (a
    handful of graph nodes in the exported model)."""
    outer = q[..., :, None] * q[..., None, :]  # (..., 4, 4)
    flat = outer.reshape(outer.shape[:-2] + (16,))
    return (flat @ _QC.to(q.dtype).reshape(16, 9)).reshape(q.shape[:-1] + (3, 3))


def heading_matrix(q_head: torch.Tensor) -> torch.Tensor:
    """The rotation about +y of the head rotation's twist about +y (its heading), (..., 3, 3)."""
    hq = q_head * torch.tensor([0.0, 1.0, 0.0, 1.0], dtype=q_head.dtype)
    hq = hq / hq.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    return quat_to_matrix(hq)


def matrix_to_6d(m: torch.Tensor) -> torch.Tensor:
    """First two columns (..., 6): column 0 then column 1."""
    return m[..., :, :2].transpose(-1, -2).reshape(m.shape[:-2] + (6,))


def quat_to_6d(q: torch.Tensor) -> torch.Tensor:
    return matrix_to_6d(quat_to_matrix(q))


def sixd_to_matrix(d: torch.Tensor) -> torch.Tensor:
    """Gram-Schmidt of two 3-vectors (..., 6) -> rotation matrix (..., 3, 3) (columns)."""
    a, b = d[..., :3], d[..., 3:]
    c0 = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    b = b - c0 * (c0 * b).sum(-1, keepdim=True)
    c1 = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    c2 = torch.linalg.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], dim=-1)


def matrix_to_quat(m: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (..., 4), w >= 0, of rotation matrices (..., 3, 3) (for the solver)."""
    q = quat_from_mat3(m[..., :, 0], m[..., :, 1], m[..., :, 2])
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return torch.where(q[..., 3:4] < 0, -q, q)


def tracker_features(pos, rot, prev_pos, prev_rot, scale, fps: float):
    """(B, T, 54) features of tracker positions (B, T, 3, 3) and rotations (B, T, 3, 4), given
    the poses one model step before the first frame (B, 3, 3|4) and the body scale (B,). Returns
    the features, the heading matrix (B, T, 3, 3) and the heading origin (B, T, 3)."""
    h = heading_matrix(rot[..., 0, :])
    ht = h.transpose(-1, -2)[..., None, :, :]  # (B, T, 1, 3, 3)
    origin = pos[..., 0, :] * torch.tensor([1.0, 0.0, 1.0], dtype=pos.dtype)
    s = scale[:, None, None, None]
    prev_p = torch.cat([prev_pos[:, None], pos[:, :-1]], dim=1)
    r = quat_to_matrix(torch.cat([prev_rot[:, None], rot], dim=1))  # (B, T + 1, 3, 3, 3)
    r_now, r_prev = r[:, 1:], r[:, :-1]
    p = (ht @ (pos - origin[..., None, :])[..., None])[..., 0] * s
    v = (ht @ (pos - prev_p)[..., None])[..., 0] * (s * fps)
    rf = matrix_to_6d(ht @ r_now)
    rv = matrix_to_6d(r_prev.transpose(-1, -2) @ r_now)
    feats = torch.cat([rf, rv, p, v], dim=-1)  # (B, T, 3, 18)
    return feats.flatten(-2), h, origin


#: Left and right sums closer than this (m, seen from above) give no lateral direction.
LATERAL_MIN = 1e-3


def point_lateral(pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The five-point rule for a body's left (the one definition in Python, shared with the
    TypeScript runtime's `fivePointLateral` by tests/vectors/heading.json): the horizontal unit
    direction (..., 2: x, z) from the right wrist and ankle to the left ones, summed, of five
    points (..., 5, 3: head, left and right wrist, left and right ankle), and whether it is
    defined (the sums more than LATERAL_MIN apart seen from above; where not, (1, 0)). When
    walking the arms swing against the legs, so the sum turns less than either."""
    lat = pos[..., 1, :] + pos[..., 3, :] - pos[..., 2, :] - pos[..., 4, :]
    lx, lz = lat[..., 0], lat[..., 2]
    n = (lx * lx + lz * lz).clamp_min(1e-12).sqrt()
    ok = n > LATERAL_MIN
    return torch.stack([torch.where(ok, lx / n, torch.ones_like(lx)), torch.where(ok, lz / n, torch.zeros_like(lz))], -1), ok


def point_heading(pos: torch.Tensor) -> torch.Tensor:
    """The rotation about +y (..., 3, 3) that turns -x (a body's left at rest, facing -z) to the
    five points' lateral direction (`point_lateral`); where it is undefined, the world's -z, so
    the frame stays a rotation."""
    lat, ok = point_lateral(pos)
    rx = torch.where(ok, -lat[..., 0], lat[..., 0])
    rz = torch.where(ok, -lat[..., 1], lat[..., 1])
    zero, one = torch.zeros_like(rx), torch.ones_like(rx)
    rows = [torch.stack([rx, zero, -rz], -1), torch.stack([zero, one, zero], -1), torch.stack([rz, zero, rx], -1)]
    return torch.stack(rows, dim=-2)


def point_features(pos, prev_pos, scale, fps: float):
    """(B, T, 32) features of five point positions (B, T, 5, 3), given the positions one model
    step before the first frame (B, 5, 3) and the body scale (B,). Returns the features, the
    heading matrix (B, T, 3, 3) and the heading origin (B, T, 3)."""
    prev_p = torch.cat([prev_pos[:, None], pos[:, :-1]], dim=1)
    h = point_heading(pos)
    h_prev = point_heading(prev_p)
    ht = h.transpose(-1, -2)[..., None, :, :]
    origin = pos[..., 0, :] * torch.tensor([1.0, 0.0, 1.0], dtype=pos.dtype)
    s = scale[:, None, None, None]
    p = (ht @ (pos - origin[..., None, :])[..., None])[..., 0] * s
    v = (ht @ (pos - prev_p)[..., None])[..., 0] * (s * fps)
    turn = h_prev.transpose(-1, -2) @ h  # the heading's turn since the previous step
    turn = torch.stack([turn[..., 0, 2], turn[..., 0, 0] - 1.0], dim=-1) * fps
    return torch.cat([torch.cat([p, v], dim=-1).flatten(-2), turn], dim=-1), h, origin


class TemporalConv(nn.Module):
    """Non-causal dilated convolutions over time (batch, time, hidden), residual, edges held
    (replicate padding: a window's first and last frames see the pose held still)."""

    def __init__(self, hidden: int, blocks: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(nn.Conv1d(hidden, hidden, 3, dilation=2**i, padding=2**i, padding_mode="replicate") for i in range(blocks))
        self.dropout = dropout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = x.transpose(1, 2)
        for conv in self.blocks:
            y = y + F.dropout(F.gelu(conv(y)), self.dropout, self.training)
        return y.transpose(1, 2)


class StreamingModel(nn.Module):
    """Features -> Linear -> GRU (state in and out) -> head, then outputs in the world frame."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.inp = nn.Sequential(nn.Linear(config.input_features, config.hidden), nn.GELU())
        directions = 2 if config.bidirectional else 1
        if config.temporal == "conv":
            self.conv = TemporalConv(config.hidden, config.layers, config.dropout)
            directions = 1
        else:
            self.gru = nn.GRU(config.hidden, config.hidden, num_layers=config.layers, batch_first=True, bidirectional=config.bidirectional,
                              dropout=config.dropout if config.layers > 1 else 0.0)
        self.head = nn.Sequential(nn.Linear(directions * config.hidden, config.hidden), nn.GELU(), nn.Linear(config.hidden, config.outputs))
        self.register_buffer("feature_mean", torch.zeros(config.input_features))
        self.register_buffer("feature_std", torch.ones(config.input_features))

    def initial_state(self, batch: int) -> torch.Tensor:
        if self.config.temporal == "conv":
            return torch.zeros(0, batch, self.config.hidden)  # no state: passed through unchanged
        directions = 2 if self.config.bidirectional else 1
        return torch.zeros(directions * self.config.layers, batch, self.config.hidden)

    def features(self, *inputs):
        """Features, heading and origin of the inputs: (pos, rot, prev_pos, prev_rot, scale) for
        three trackers, (pos, prev_pos, scale) for five points."""
        if self.config.five_point:
            return point_features(*inputs, self.config.fps)
        return tracker_features(*inputs, self.config.fps)

    def forward(self, *inputs):
        """`inputs`: (pos, rot, prev_pos, prev_rot, scale, state) for three trackers, (pos,
        prev_pos, scale, state) for five points; returns (outputs, state)."""
        *inputs, state = inputs
        scale = inputs[-1]
        feats, h, origin = self.features(*inputs)
        x = self.inp((feats - self.feature_mean) / self.feature_std)
        if self.config.temporal == "conv":
            y = self.conv(x)
        else:
            y, state = self.gru(x, state)
        if self.config.dropout:
            y = F.dropout(y, self.config.dropout, self.training)
        raw = self.head(y)
        return self.decode(raw, h, origin, scale), state

    @torch.no_grad()
    def run_offline(self, frames: list, scale: float, window: int | None = None, overlap: int | None = None, mirror_ensemble: bool = False) -> dict:
        """The offline kind over a whole sequence as it ships: `frames` ([positions, rotations]
        or [points], each (T, ...), numpy) in blended windows (offline_windows.py; the config's
        windows unless given); {output: (T, ...)} numpy. `mirror_ensemble`: each window and its
        mirror in one batch, their ensemble blended (mirror_ensemble.py, as the runtime)."""

        def batch(windows, prev):
            t = [torch.as_tensor(np.asarray(f), dtype=torch.float32) for f in windows + prev]
            out, _ = self(*t, torch.full((len(windows[0]),), scale, dtype=torch.float32), self.initial_state(len(windows[0])))
            return {k: v.numpy() for k, v in out.items()}

        cfg = self.config
        if mirror_ensemble:
            from .mirror_ensemble import ensemble_batch

            batch = ensemble_batch(batch)
        return run_windowed(batch, frames, window or cfg.offline_window, cfg.offline_overlap if overlap is None else overlap)

    def decode(self, raw, h, origin, scale) -> dict:
        """World-frame outputs from the head's raw numbers; rotations as matrices (..., 3, 3)."""
        b, t = raw.shape[:2]
        hm = h[..., None, :, :]
        if not self.config.solver:
            m = sixd_to_matrix(raw.reshape(b, t, JOINT_COUNT, 6))
            root = h @ m[..., 0, :, :]
            return {"root_rotation": root, "local_rotations": torch.cat([root[..., None, :, :], m[..., 1:, :, :]], dim=-3)}
        at = self.config.output_slice
        rots = sixd_to_matrix(raw[..., at("rotations")].reshape(b, t, 1 + TORSO_COUNT, 6))
        cs = raw[..., at("swivel_cos_sin")].reshape(b, t, 4, 2)
        cs = cs / cs.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        out = {"root_rotation": h @ rots[..., 0, :, :], "torso_rotations": rots[..., 1:, :, :], "swivel_cos_sin": cs}
        if self.config.five_point:
            # World wrist rotations; the ankles are the given feet.
            out["wrist_rotations"] = hm @ sixd_to_matrix(raw[..., at("wrist_rotations")].reshape(b, t, 2, 6))
        else:
            out["ankle_targets"] = (hm @ raw[..., at("ankle_targets")].reshape(b, t, 2, 3, 1))[..., 0] / scale[:, None, None, None] + origin[..., None, :]
        toes = raw[..., at("toe_directions")].reshape(b, t, 2, 3)
        out["toe_directions"] = (hm @ (toes / toes.norm(dim=-1, keepdim=True).clamp_min(1e-6))[..., None])[..., 0]
        out["contacts"] = torch.sigmoid(raw[..., at("contacts")])
        return out


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def flops_per_frame(config: ModelConfig) -> int:
    """Multiply-adds x 2 of one frame through the network (linear layers, GRU gates or
    convolutions)."""
    h = config.hidden
    if config.temporal == "conv":
        return 2 * (config.input_features * h + h * h + h * config.outputs + config.layers * 3 * h * h)
    directions = 2 if config.bidirectional else 1
    mac = config.input_features * h + directions * h * h + h * config.outputs
    for layer in range(config.layers):
        inputs = h if layer == 0 else directions * h
        mac += directions * 3 * (inputs * h + h * h)
    return 2 * mac


def load_model(path) -> StreamingModel:
    """A training checkpoint (`runs/<name>/best.pt`) as an eval-mode StreamingModel."""
    state = torch.load(path, weights_only=False)
    model = StreamingModel(ModelConfig(**state["config"]["model"]))
    model.load_state_dict(state["model"])
    model.eval()
    return model


__all__ = ["ModelConfig", "StreamingModel", "flops_per_frame", "heading_matrix", "load_model", "matrix_to_quat", "parameter_count", "point_features", "point_heading", "point_lateral", "LATERAL_MIN", "quat_to_6d", "quat_to_matrix", "sixd_to_matrix", "tracker_features"]
