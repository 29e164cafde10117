"""Training data for the networks: the cached corrected clips (`dataset.build_cache`) turned into
examples for several body variants, concatenated along time, and windows sampled from them.

Variants of each training clip: as captured, mirrored left-right, and one randomly rescaled
body (overall factor and per-segment factors, `augment.random_clip_augment` without yaw) of the
captured or mirrored clip; with `breadth` (the extra people's training split in the mix) each
clip also gets one variant aimed at new people: another random body across the adult range
(0.8-1.2 overall, segments exp(N(0, 0.08))), played 0.8-1.25x as fast (`augment.time_warp`) and
with its torso smoothly bent and twisted (`augment.perturb_torso`; with `limb_perturbation`, its
arms posed otherwise and a crouch, `augment.perturb_limbs`); the extra clips (120 fps
mostly) are brought to the model's rate by `time_warp` and get the same variants plus a second
new-people one (`new_people` times each: more draws of the same augmentations, each one new).
Each variant is re-run through forward kinematics and `examples.make_example`, so trackers and
labels stay consistent. Rotation about the vertical axis
needs no variant: the network's features do not depend on it (model.tracker_features). Tracker
noise is added per batch (`noise`). The variants are cached next to the clips and rebuilt when
the clip cache or the seed changes.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .augment import mirror, perturb_limbs, perturb_torso, random_clip_augment, time_warp
from .body import PARENTS
from .examples import make_example
from .limb_spec import limb_spec
from .retarget import CanonicalMotion, forward_kinematics
from .splits import EXTRA_DATASETS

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
    """The clips of a cache file (`<dataset>-<split>.npz`), each labelled with its content,
    dataset and person."""
    dataset = Path(path).stem.rsplit("-", 1)[0]
    with np.load(path) as z:  # each z[key] decompresses the whole array: read each once
        d = {k: z[k] for k in ("positions", "local_rotations", "offsets", "clip_lengths", "fps", "names", "content", "people")}
    out = []
    at = 0
    for i, n in enumerate(d["clip_lengths"]):
        n = int(n)
        out.append(CanonicalMotion(fps=float(d["fps"][i]), positions=d["positions"][at : at + n].astype(np.float64),
                                   local_rotations=d["local_rotations"][at : at + n].astype(np.float64), offsets=d["offsets"][i].astype(np.float64),
                                   floor_height=0.0, source=str(d["names"][i]),
                                   labels={"content": str(d["content"][i]), "dataset": dataset, "person": str(d["people"][i])}))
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
    #: Per clip, the dataset it comes from ("bandai", "cmu-daz", ...) and who moves in it.
    datasets: list[str] = field(default_factory=list)
    people: list[str] = field(default_factory=list)

    @property
    def clips(self) -> int:
        return len(self.lengths)

    def clip(self, i: int) -> dict[str, np.ndarray]:
        s, n = int(self.starts[i]), int(self.lengths[i])
        return {k: v[s : s + n] for k, v in self.arrays.items()}


def frame_set(clips: list[CanonicalMotion], reference_height: float) -> FrameSet:
    """Examples of `clips` concatenated; each clip's `labels` may name its "dataset" and "person"."""
    exs = [example_arrays(c) for c in clips]
    lengths = np.array([c.frames for c in clips])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    offsets = np.stack([c.offsets for c in clips]).astype(np.float64)
    scale = np.array([reference_height / rest_head_height(o) for o in offsets])
    arrays = {k: np.concatenate([e[k] for e in exs]) for k in PER_FRAME}
    return FrameSet(arrays, starts, lengths, offsets, scale, [c.source for c in clips], [c.labels.get("content", "") for c in clips], clips[0].fps if clips else 30.0,
                    [c.labels.get("dataset", "") for c in clips], [c.labels.get("person", "") for c in clips])


def save_frame_set(fs: FrameSet, path: Path, meta: dict) -> None:
    np.savez(path, **{f"a_{k}": v for k, v in fs.arrays.items()}, starts=fs.starts, lengths=fs.lengths, offsets=fs.offsets, scale=fs.scale,
             names=np.array(fs.names), content=np.array(fs.content), fps=np.array(fs.fps), meta=np.array(json.dumps(meta)),
             datasets=np.array(fs.datasets), people=np.array(fs.people))


def load_frame_set(path: Path) -> tuple[FrameSet, dict]:
    d = np.load(path)
    arrays = {k[2:]: d[k] for k in d.files if k.startswith("a_")}
    fs = FrameSet(arrays, d["starts"], d["lengths"], d["offsets"], d["scale"], [str(x) for x in d["names"]], [str(x) for x in d["content"]], float(d["fps"]),
                  [str(x) for x in d["datasets"]], [str(x) for x in d["people"]])
    return fs, json.loads(str(d["meta"]))


#: The extra set's datasets (cache files `<dataset>-<split>.npz`).
EXTRA_SETS = tuple(dataset for dataset, _ in EXTRA_DATASETS.values())


def new_people_variant(c: CanonicalMotion, rng: np.random.Generator, fps: float, limbs: bool = False) -> CanonicalMotion:
    """One variant aimed at people the data lacks: a random body across the adult range, a
    mirror with probability 1/2, 0.8-1.25x speed (brought to `fps`) and a smoothly bent torso;
    with `limbs` also other arm poses and crouching (`augment.perturb_limbs`)."""
    out = random_clip_augment(c, rng, yaw=False, mirror_p=0.5, scale_range=(0.8, 1.2), segment_sigma=0.08)
    out = time_warp(out, float(np.exp(rng.uniform(np.log(0.8), np.log(1.25)))), fps)
    out = perturb_torso(out, rng)
    return perturb_limbs(out, rng) if limbs else out


def training_variants(cache: Path, seed: int, reference_height: float, *, breadth: bool = False, fps: float = 30.0, progress: bool = True,
                      limbs: bool = False, new_people: int = 1) -> FrameSet:
    """The training split's variants (see the module docstring), built once and cached.
    `breadth` adds the extra people's training split and the new-people variants; `limbs`
    perturbs their limbs too; `new_people` draws that many new-people variants per Bandai clip
    and twice that per extra clip (each kind and count cached apart, so all can be kept)."""
    if not isinstance(new_people, int) or new_people < 1:
        raise ValueError(f"training_variants: new_people must be a whole number of at least 1, not {new_people!r}")
    from tqdm import tqdm

    cache = Path(cache)
    manifest = json.loads((cache / "manifest.json").read_text())
    key = hashlib.sha256(f"{manifest['fingerprint']}:{seed}:{reference_height}:{breadth}:{fps}:v2".encode()).hexdigest()[:16]
    prefix = ("train-variants-limbs-" if limbs else "train-variants-") + (f"x{new_people}-" if new_people != 1 else "")
    path = cache / f"{prefix}{key}.npz"
    if path.exists():
        return load_frame_set(path)[0]
    rng = np.random.default_rng(seed)
    base = clips_from_npz(cache / "bandai-train.npz")
    extra = [c for d in EXTRA_SETS if breadth and (cache / f"{d}-train.npz").exists() for c in clips_from_npz(cache / f"{d}-train.npz")]
    out = []
    for c in tqdm(base + extra, desc="variants", unit="clip", disable=not progress):
        own = time_warp(c, 1.0, fps) if c.fps != fps else c
        out.append(own)
        out.append(mirror(own))
        out.append(random_clip_augment(own, rng, yaw=False, mirror_p=0.5, scale_range=(0.85, 1.15), segment_sigma=0.06))
        if breadth:
            for _ in range(new_people * (2 if c.labels.get("dataset") in EXTRA_SETS else 1)):
                out.append(new_people_variant(c, rng, fps, limbs))
    fs = frame_set([c for c in out if c.frames > 1], reference_height)
    for stale in cache.glob(f"{prefix}*.npz"):
        if re.fullmatch(re.escape(prefix) + r"[0-9a-f]{16}\.npz", stale.name):  # the same kind and count, another key
            stale.unlink()
    save_frame_set(fs, path, {"seed": seed, "clips": len(out), "breadth": breadth})
    return fs


def eval_set(cache: Path, dataset: str, split: str, fps: float, reference_height: float) -> FrameSet:
    clips = [resample(c, fps) for c in clips_from_npz(Path(cache) / f"{dataset}-{split}.npz")]
    return frame_set(clips, reference_height)


def people_set(cache: Path, split: str, fps: float, reference_height: float) -> FrameSet:
    """The extra people of one split (`people-test`, `people-validation`, `people-train`): every clip of the
    extra datasets' `split` in the cache, at `fps` (a 30 fps clip as it is, 120 fps every 4th frame)."""
    clips = [resample(c, fps) for d in EXTRA_SETS if (Path(cache) / f"{d}-{split}.npz").exists() for c in clips_from_npz(Path(cache) / f"{d}-{split}.npz")]
    if not clips:
        raise FileNotFoundError(f"people_set: no {split} clips of {', '.join(EXTRA_SETS)} in {cache}: build the cache with --extra")
    return frame_set(clips, reference_height)


def gather_clips(order: list[tuple[FrameSet, int]]) -> FrameSet:
    """One frame set of the clips `order` names ((set, clip index) pairs), in that order; a
    label a set lacks (an empty list) is "" for its clips."""
    clips = [fs.clip(i) for fs, i in order]
    lengths = np.array([fs.lengths[i] for fs, i in order])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    first = order[0][0]
    pick = lambda attr: [getattr(fs, attr)[i] if getattr(fs, attr) else "" for fs, i in order]  # noqa: E731
    return FrameSet({key: np.concatenate([c[key] for c in clips]) for key in first.arrays}, starts, lengths, np.stack([fs.offsets[i] for fs, i in order]),
                    np.array([fs.scale[i] for fs, i in order]), pick("names"), pick("content"), first.fps, pick("datasets"), pick("people"))


def concat_frame_sets(sets: list[FrameSet]) -> FrameSet:
    """Clips of several frame sets in one, alternating between the sets (so that a validation
    that reads the first N clips sees each set)."""
    if len(sets) == 1:
        return sets[0]
    return gather_clips([(s, i) for i in range(max(s.clips for s in sets)) for s in sets if i < s.clips])


def select_people(fs: FrameSet, people: list[str] | set[str], *, keep: bool = True) -> FrameSet:
    """The clips of `fs` whose person (`fs.people`) is among `people` (`keep`), or not among them."""
    wanted = set(people)
    idx = [i for i in range(fs.clips) if (fs.people[i] in wanted) == keep] if fs.people else ([] if keep else list(range(fs.clips)))
    if not idx:
        raise ValueError(f"select_people: no clips {'of' if keep else 'outside'} {', '.join(sorted(wanted))} (people here: {', '.join(sorted(set(fs.people)))})")
    return gather_clips([(fs, i) for i in idx])


def limb_specs(offsets: np.ndarray) -> list:
    """The four LimbSpecs of each body (C, 22, 3) -> list of C lists."""
    return [[limb_spec(o, k) for k in range(4)] for o in np.asarray(offsets)]


#: How a group's windows are shared among its people (`WindowSampler`'s `person_weighting`).
PERSON_WEIGHTINGS = ("length", "sqrt")


class WindowSampler:
    """Random windows of `length` frames from the clips that long: chance by length, and with
    `dataset_shares` ({dataset or "extra": share}) each dataset's clips together get that share
    of the windows (the extra datasets together under "extra"), chance by length within it.
    `person_weighting` "sqrt" shares each group's windows among its people (`fs.people`; clips
    without one count as one person) by the square root of their frames, chance by length within
    a person: a person with 100 times the frames gets 10 times the windows, not 100."""

    def __init__(self, fs: FrameSet, length: int, rng: np.random.Generator, dataset_shares: dict | None = None, person_weighting: str = "length") -> None:
        if person_weighting not in PERSON_WEIGHTINGS:
            raise ValueError(f"WindowSampler: person_weighting {person_weighting!r} is not one of {PERSON_WEIGHTINGS}")
        self.fs = fs
        self.length = length
        self.rng = rng
        ok = np.nonzero(fs.lengths >= length + 1)[0]
        if len(ok) == 0:
            raise ValueError(f"WindowSampler: no clip has {length + 1} frames")
        self.clips = ok
        w = (fs.lengths[ok] - length).astype(np.float64)
        group = np.array(["extra" if fs.datasets[i] in EXTRA_SETS else fs.datasets[i] for i in ok]) if fs.datasets else np.full(len(ok), "")
        if person_weighting == "sqrt":
            person = np.array([f"{group[k]}/{fs.people[i] if fs.people else ''}" for k, i in enumerate(ok)])
            for who in np.unique(person):
                m = person == who
                w[m] *= np.sqrt(w[m].sum()) / w[m].sum()
        if dataset_shares:
            shares = {g: float(dataset_shares.get(g, 0.0)) for g in np.unique(group)}
            if sum(shares.values()) <= 0:
                raise ValueError(f"WindowSampler: dataset_shares {dataset_shares} gives no weight to the training set's datasets {sorted(shares)}")
            for g, share in shares.items():
                m = group == g
                w[m] *= share / w[m].sum()
        self.p = w / w.sum()

    def sample(self, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """(clip index (B,), first frame index into the arrays (B,)); the frame before it is the
        window's `prev` (a window never starts on a clip's first frame)."""
        c = self.rng.choice(self.clips, size=batch, p=self.p)
        off = self.rng.integers(1, self.fs.lengths[c] - self.length + 1)
        return c, self.fs.starts[c] + off
