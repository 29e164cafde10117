"""Training data for the networks: the cached corrected clips (`dataset.build_cache`) turned into
examples for several body variants, concatenated along time, and windows sampled from them.

Variants of each training clip: as captured, mirrored left-right, and one randomly rescaled
body (overall factor and per-segment factors, `augment.random_clip_augment` without yaw) of the
captured or mirrored clip; each variant is re-run through forward kinematics and
`examples.make_example`, so trackers and labels stay consistent. Rotation about the vertical axis
needs no variant: the network's features do not depend on it (model.tracker_features). Tracker
noise is added per batch (`noise`). The variants are cached next to the clips and rebuilt when
the clip cache or the seed changes.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .augment import mirror, random_clip_augment
from .body import PARENTS
from .examples import make_example
from .limb_solver import limb_spec
from .retarget import CanonicalMotion, forward_kinematics

PER_FRAME = ("tracker_positions", "tracker_rotations", "root_rotation", "root_position", "torso_rotations", "swivel", "swivel_cos_sin",
             "ankle_targets", "toe_directions", "contacts", "joint_positions", "joint_rotations")


def rest_head_height(offsets: np.ndarray) -> float:
    """Height (m) of the head joint over the lower toe joint in the rest pose: the body size the
    network's inputs are scaled by (the runtime computes the same from the user's body)."""
    off = np.asarray(offsets, dtype=np.float64)
    y = np.zeros(len(off))
    for j in range(1, len(off)):
        y[j] = y[PARENTS[j]] + off[j][1]
    return float(y[15] - min(y[10], y[11]))


def clips_from_npz(path: Path) -> list[CanonicalMotion]:
    with np.load(path) as z:  # each z[key] decompresses the whole array: read each once
        d = {k: z[k] for k in ("positions", "local_rotations", "offsets", "clip_lengths", "fps", "names", "content")}
    out = []
    at = 0
    for i, n in enumerate(d["clip_lengths"]):
        n = int(n)
        out.append(CanonicalMotion(fps=float(d["fps"][i]), positions=d["positions"][at : at + n].astype(np.float64),
                                   local_rotations=d["local_rotations"][at : at + n].astype(np.float64), offsets=d["offsets"][i].astype(np.float64),
                                   floor_height=0.0, source=str(d["names"][i]), labels={"content": str(d["content"][i])}))
        at += n
    return out


def resample(clip: CanonicalMotion, fps: float) -> CanonicalMotion:
    """A clip at a lower rate that divides its own (CMU's 120 fps to the model's 30): every k-th frame."""
    k = clip.fps / fps
    if abs(k - round(k)) > 1e-9 or round(k) < 1:
        raise ValueError(f"resample: {clip.fps} fps is not a whole multiple of {fps}")
    k = int(round(k))
    if k == 1:
        return clip
    return CanonicalMotion(fps=fps, positions=clip.positions[::k], local_rotations=clip.local_rotations[::k], offsets=clip.offsets,
                           floor_height=clip.floor_height, source=clip.source, licence=clip.licence, labels=dict(clip.labels))


def example_arrays(clip: CanonicalMotion) -> dict[str, np.ndarray]:
    ex = make_example(clip)
    wp, wr = forward_kinematics(clip.offsets, clip.positions[:, 0], clip.local_rotations)
    ex["joint_positions"] = wp.astype(np.float32)
    ex["joint_rotations"] = clip.local_rotations.astype(np.float32)
    return ex


@dataclass
class FrameSet:
    """Examples of many clips concatenated along time: `arrays[name]` (N, ...), `starts` and
    `lengths` per clip, `offsets` (C, 22, 3) and `scale` (C,) per clip, `names`, `content`."""

    arrays: dict[str, np.ndarray]
    starts: np.ndarray
    lengths: np.ndarray
    offsets: np.ndarray
    scale: np.ndarray
    names: list[str]
    content: list[str]
    fps: float

    @property
    def clips(self) -> int:
        return len(self.lengths)

    def clip(self, i: int) -> dict[str, np.ndarray]:
        s, n = int(self.starts[i]), int(self.lengths[i])
        return {k: v[s : s + n] for k, v in self.arrays.items()}


def frame_set(clips: list[CanonicalMotion], reference_height: float) -> FrameSet:
    exs = [example_arrays(c) for c in clips]
    lengths = np.array([c.frames for c in clips])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    offsets = np.stack([c.offsets for c in clips]).astype(np.float64)
    scale = np.array([reference_height / rest_head_height(o) for o in offsets])
    arrays = {k: np.concatenate([e[k] for e in exs]) for k in PER_FRAME}
    return FrameSet(arrays, starts, lengths, offsets, scale, [c.source for c in clips], [c.labels.get("content", "") for c in clips], clips[0].fps if clips else 30.0)


def save_frame_set(fs: FrameSet, path: Path, meta: dict) -> None:
    np.savez(path, **{f"a_{k}": v for k, v in fs.arrays.items()}, starts=fs.starts, lengths=fs.lengths, offsets=fs.offsets, scale=fs.scale,
             names=np.array(fs.names), content=np.array(fs.content), fps=np.array(fs.fps), meta=np.array(json.dumps(meta)))


def load_frame_set(path: Path) -> tuple[FrameSet, dict]:
    d = np.load(path)
    arrays = {k[2:]: d[k] for k in d.files if k.startswith("a_")}
    fs = FrameSet(arrays, d["starts"], d["lengths"], d["offsets"], d["scale"], [str(x) for x in d["names"]], [str(x) for x in d["content"]], float(d["fps"]))
    return fs, json.loads(str(d["meta"]))


def training_variants(cache: Path, seed: int, reference_height: float, *, progress: bool = True) -> FrameSet:
    """The training split's variants (see the module docstring), built once and cached."""
    from tqdm import tqdm

    cache = Path(cache)
    manifest = json.loads((cache / "manifest.json").read_text())
    key = hashlib.sha256(f"{manifest['fingerprint']}:{seed}:{reference_height}:v1".encode()).hexdigest()[:16]
    path = cache / f"train-variants-{key}.npz"
    if path.exists():
        return load_frame_set(path)[0]
    rng = np.random.default_rng(seed)
    base = clips_from_npz(cache / "bandai-train.npz")
    out = []
    for c in tqdm(base, desc="variants", unit="clip", disable=not progress):
        out.append(c)
        out.append(mirror(c))
        out.append(random_clip_augment(c, rng, yaw=False, mirror_p=0.5, scale_range=(0.85, 1.15), segment_sigma=0.06))
    fs = frame_set(out, reference_height)
    for stale in cache.glob("train-variants-*.npz"):
        stale.unlink()
    save_frame_set(fs, path, {"seed": seed, "clips": len(out)})
    return fs


def eval_set(cache: Path, dataset: str, split: str, fps: float, reference_height: float) -> FrameSet:
    clips = [resample(c, fps) for c in clips_from_npz(Path(cache) / f"{dataset}-{split}.npz")]
    return frame_set(clips, reference_height)


def limb_specs(offsets: np.ndarray) -> list:
    """The four LimbSpecs of each body (C, 22, 3) -> list of C lists."""
    return [[limb_spec(o, k) for k in range(4)] for o in np.asarray(offsets)]


class WindowSampler:
    """Random windows of `length` frames from the clips that long (chance by length)."""

    def __init__(self, fs: FrameSet, length: int, rng: np.random.Generator) -> None:
        self.fs = fs
        self.length = length
        self.rng = rng
        ok = np.nonzero(fs.lengths >= length + 1)[0]
        if len(ok) == 0:
            raise ValueError(f"WindowSampler: no clip has {length + 1} frames")
        self.clips = ok
        w = (fs.lengths[ok] - length).astype(np.float64)
        self.p = w / w.sum()

    def sample(self, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """(clip index (B,), first frame index into the arrays (B,)); the frame before it is the
        window's `prev` (a window never starts on a clip's first frame)."""
        c = self.rng.choice(self.clips, size=batch, p=self.p)
        off = self.rng.integers(1, self.fs.lengths[c] - self.length + 1)
        return c, self.fs.starts[c] + off
