"""From mocap files to corrected canonical clips, tracks and the training cache.

`load_clip` reads one file (BVH, or AMC with its ASF), maps it to the 22 joints, retargets it
and corrects it. `clip_to_track` turns a clip into a track (the track format of
docs/track-format.md) with ground truth. `build_cache` does every file of the Bandai and CMU
folders into compressed npz files per split under the cache folder (git-ignored): the corrected
clips and their training examples (`examples.make_example`: tracker signals and labels, in
`examples.FEATURE_LAYOUT`), reusing them while the inputs and this code are unchanged;
`cache_stats` reads the figures back.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .body import DEFAULT_ANKLE_HEIGHT, DEFAULT_HEAD_TOP, DEFAULT_OFFSETS, JOINT_NAMES, Body, Joint
from .correction import CorrectionReport, correct
from .mocap.asf_amc import CMU_LICENCE, read_amc, read_asf
from .mocap.bvh import read_bvh
from .mocap.joint_maps import load_joint_map, apply_joint_map
from .retarget import CanonicalMotion, forward_kinematics, retarget
from .rotations import matrix_to_quat
from .splits import SPLIT_NAMES, load_splits

BANDAI_LICENCE = ("CC-BY-NC-4.0", "Bandai-Namco-Research-Motiondataset, Bandai Namco Research Inc., CC BY-NC 4.0")
CMU_TRACK_LICENCE = ("CMU-mocap", CMU_LICENCE)
# Bump when the cached arrays would change for the same input files.
CACHE_VERSION = 3  # 3: torso clamped to its ranges
# Foot contact: the toe joint below this height (m) and slower than this (m/s).
CONTACT_HEIGHT = 0.06
CONTACT_SPEED = 0.25


def bandai_labels(bvh: Path) -> dict:
    """Content and style names of a Bandai file, from its JSON label and the set's cfg lists."""
    label = bvh.with_suffix(".json")
    if not label.exists():
        return {}
    ids = json.loads(label.read_text())
    cfg = bvh.parent.parent / "cfg"
    out = {}
    for key in ("content", "style"):
        names = (cfg / f"{key}_label.txt").read_text().split()
        out[key] = names[ids[key]].split("_", 1)[1]
    return out


def load_clip(path: str | Path, *, asf: str | Path | None = None, joint_map: str | None = None) -> tuple[CanonicalMotion, CorrectionReport]:
    """One mocap file as a corrected canonical clip, and the correction report. BVH uses the
    `bandai` joint map unless told otherwise; AMC needs its ASF skeleton and uses `cmu-asf`."""
    path = Path(path)
    if path.suffix.lower() == ".bvh":
        motion = read_bvh(path)
        jm = load_joint_map(joint_map or "bandai")
        licence = BANDAI_LICENCE if jm.name == "bandai" else ("unknown", "")
        labels = bandai_labels(path) if jm.name == "bandai" else {}
    elif path.suffix.lower() == ".amc":
        if asf is None:
            raise ValueError(f"load_clip: {path.name} is an AMC motion: give its skeleton with --asf <file.asf>")
        motion = read_amc(path, read_asf(asf))
        jm = load_joint_map(joint_map or "cmu-asf")
        licence, labels = CMU_TRACK_LICENCE, {}
    else:
        raise ValueError(f"load_clip: {path.name}: unsupported file type {path.suffix!r} (expected .bvh or .amc)")
    p, r = apply_joint_map(motion, jm)
    c = retarget(p, r, fps=motion.fps, unit_to_metres=motion.unit_to_metres, up=motion.up, right_side_roll=jm.right_side_roll, torso_neutral=jm.torso_neutral, source=path.name, licence=licence[1], labels=labels)
    fixed, report = correct(c)
    fixed.licence = licence[1]
    return fixed, report


def clip_body(c: CanonicalMotion) -> Body:
    """The clip's body: its rest offsets, with sole and head-top lengths scaled from the default."""
    legs = np.linalg.norm(c.offsets[Joint.LEFT_KNEE]) + np.linalg.norm(c.offsets[Joint.LEFT_ANKLE])
    default_legs = np.linalg.norm(DEFAULT_OFFSETS[Joint.LEFT_KNEE]) + np.linalg.norm(DEFAULT_OFFSETS[Joint.LEFT_ANKLE])
    head = np.linalg.norm(c.offsets[Joint.HEAD])
    return Body(
        offsets=tuple(tuple(float(x) for x in o) for o in c.offsets),
        ankle_height=float(DEFAULT_ANKLE_HEIGHT * legs / default_legs),
        head_top=float(DEFAULT_HEAD_TOP * head / np.linalg.norm(DEFAULT_OFFSETS[Joint.HEAD])),
    )


def foot_contacts(c: CanonicalMotion) -> np.ndarray:
    """(T, 2) bool: left and right toe joints low and slow (a heuristic label)."""
    toes = c.positions[:, [Joint.LEFT_FOOT, Joint.RIGHT_FOOT]]
    speed = np.zeros(toes.shape[:2])
    if c.frames > 1:
        v = np.linalg.norm(np.diff(toes, axis=0), axis=-1) * c.fps
        speed[1:] = v
        speed[0] = v[0]
    return (toes[..., 1] < CONTACT_HEIGHT) & (speed < CONTACT_SPEED)


def clip_to_track(c: CanonicalMotion, licence: tuple[str, str]) -> dict:
    """A track of what a headset and two wrist trackers would have seen, with ground truth."""
    from .track_format import body_fields, make_track

    _, world = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    wq = matrix_to_quat(world)
    tracker = lambda j: (c.positions[:, j], wq[:, j])  # noqa: E731
    times = np.arange(c.frames) / c.fps
    return make_track(
        times,
        tracker(Joint.HEAD),
        tracker(Joint.LEFT_WRIST),
        tracker(Joint.RIGHT_WRIST),
        devices=("mocap-head", "mocap-wrist", "mocap-wrist"),
        fps=c.fps,
        feet={"left": c.positions[:, Joint.LEFT_ANKLE], "right": c.positions[:, Joint.RIGHT_ANKLE]},
        ground_truth={"positions": c.positions, "local_rotations": c.local_rotations, "contacts": foot_contacts(c)},
        body=body_fields(clip_body(c)),
        floor_height=0.0,
        source={"name": c.source, "file": c.source},
        licence=licence,
        labels={k: str(v) for k, v in c.labels.items()},
    )


@dataclass
class SourceFile:
    path: Path
    dataset: str  # "bandai" or "cmu-02"
    split: str


def source_files(bandai: Path | None, cmu: Path | None) -> list[SourceFile]:
    """Every mocap file of the Bandai folder (both sets) and the CMU subject 02 folder, with its
    committed split. A file missing from the committed split table is an error."""
    out: list[SourceFile] = []
    for dataset, root, pattern in (("bandai", bandai, "**/data/*.bvh"), ("cmu-02", cmu, "**/*.amc")):
        if root is None:
            continue
        table = load_splits(dataset)
        for p in sorted(Path(root).glob(pattern)):
            if p.name not in table:
                raise KeyError(f"source_files: {p.name} is not in training/splits/{dataset}.json")
            out.append(SourceFile(p, dataset, table[p.name]))
    return out


def _fingerprint(files: list[SourceFile]) -> str:
    h = hashlib.sha256(f"v{CACHE_VERSION}".encode())
    for code in sorted(Path(__file__).parent.glob("**/*.py")):
        h.update(code.read_bytes())
    for f in files:
        # The file, and what else it is read with: its label files, or its ASF skeleton.
        deps = [f.path]
        if f.dataset == "bandai":
            deps += [f.path.with_suffix(".json"), *sorted((f.path.parent.parent / "cfg").glob("*.txt"))]
        else:
            deps.append(cmu_skeleton(f.path))
        for d in deps:
            if d.exists():
                st = d.stat()
                h.update(f"{d}:{st.st_size}:{st.st_mtime_ns}:{f.split}".encode())
    return h.hexdigest()


def cmu_skeleton(amc: Path) -> Path:
    """The ASF of a CMU motion: `<subject>.asf` next to `<subject>_<nn>.amc`."""
    asf = amc.parent / f"{amc.stem.split('_')[0]}.asf"
    if not asf.exists():
        raise FileNotFoundError(f"cmu_skeleton: {amc.name} has no {asf.name} beside it")
    return asf


def build_cache(bandai: Path | None, cmu: Path | None, cache: Path, *, progress: bool = True) -> dict:
    """Build (or reuse) the cache: per (dataset, split) an npz of all clips concatenated along
    time with clip boundaries, plus manifest.json with the figures. Returns the manifest."""
    from tqdm import tqdm

    from .examples import FEATURE_LAYOUT, layout_json, make_example  # examples uses foot_contacts from here

    files = source_files(bandai, cmu)
    if not files:
        raise FileNotFoundError("build_cache: no mocap files found (give --bandai and/or --cmu folders)")
    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    manifest_path = cache / "manifest.json"
    fingerprint = _fingerprint(files)
    if manifest_path.exists():
        manifest = json.loads(manifest_path.read_text())
        present = all((cache / f"{e['dataset']}-{e['split']}{suffix}.npz").exists() for e in manifest.get("splits", []) for suffix in ("", "-examples"))
        if manifest.get("fingerprint") == fingerprint and present:
            manifest["reused"] = True
            return manifest
        manifest_path.unlink()  # a build that stops half way leaves no manifest to trust
    for stale in cache.glob("*.npz"):
        stale.unlink()
    start = time.time()
    groups: dict[tuple[str, str], list] = {}
    moved_sum = np.zeros(len(JOINT_NAMES))
    moved_max = np.zeros(len(JOINT_NAMES))
    limit_frames: dict[str, dict[str, int]] = {}
    frames_total = 0
    for f in tqdm(files, desc="clips", unit="file", disable=not progress):
        asf = cmu_skeleton(f.path) if f.dataset == "cmu-02" else None
        clip, report = load_clip(f.path, asf=asf)
        groups.setdefault((f.dataset, f.split), []).append((f, clip))
        moved_sum += np.array([report.moved_mean[n] for n in JOINT_NAMES]) * clip.frames
        moved_max = np.maximum(moved_max, [report.moved_max[n] for n in JOINT_NAMES])
        frames_total += clip.frames
        for limb, counts in report.limit_frames.items():
            acc = limit_frames.setdefault(limb, {})
            for k, v in counts.items():
                acc[k] = acc.get(k, 0) + v
    entries = []
    for (dataset, split), clips in sorted(groups.items()):
        lengths = np.array([c.frames for _, c in clips])
        np.savez_compressed(
            cache / f"{dataset}-{split}.npz",
            positions=np.concatenate([c.positions for _, c in clips]).astype(np.float32),
            local_rotations=np.concatenate([c.local_rotations for _, c in clips]).astype(np.float32),
            offsets=np.stack([c.offsets for _, c in clips]).astype(np.float32),
            contacts=np.concatenate([foot_contacts(c) for _, c in clips]),
            clip_lengths=lengths,
            fps=np.array([c.fps for _, c in clips]),
            names=np.array([f.path.name for f, _ in clips]),
            content=np.array([_content(f, c) for f, c in clips]),
        )
        examples = [make_example(c) for _, c in clips]
        per_frame = [k for k, v in FEATURE_LAYOUT.items() if v["per_frame"]]
        per_clip = [k for k, v in FEATURE_LAYOUT.items() if not v["per_frame"]]
        np.savez_compressed(
            cache / f"{dataset}-{split}-examples.npz",
            clip_lengths=lengths,
            layout=np.array(layout_json()),
            **{k: np.concatenate([e[k] for e in examples]) for k in per_frame},
            **{k: np.stack([e[k] for e in examples]) for k in per_clip},
        )
        entries.append({"dataset": dataset, "split": split, "clips": len(clips), "frames": int(lengths.sum()),
                        "hours": float(sum(c.frames / c.fps for _, c in clips) / 3600),
                        "content": _content_table(clips)})
    manifest = {
        "fingerprint": fingerprint,
        "cache_version": CACHE_VERSION,
        "build_seconds": round(time.time() - start, 1),
        "files": len(files),
        "frames": frames_total,
        "splits": entries,
        "correction": {
            "moved_mean_cm": {n: round(100 * moved_sum[j] / frames_total, 4) for j, n in enumerate(JOINT_NAMES)},
            "moved_max_cm": {n: round(100 * moved_max[j], 4) for j, n in enumerate(JOINT_NAMES)},
            "limit_frames": limit_frames,
        },
        "reused": False,
    }
    manifest_path.write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def _content(f: SourceFile, c: CanonicalMotion) -> str:
    return c.labels.get("content", "cmu" if f.dataset == "cmu-02" else "unlabelled")


def _content_table(clips) -> dict:
    out: dict[str, dict] = {}
    for f, c in clips:
        key = _content(f, c)
        row = out.setdefault(key, {"clips": 0, "frames": 0, "hours": 0.0})
        row["clips"] += 1
        row["frames"] += c.frames
        row["hours"] += c.frames / c.fps / 3600
    return out


def cache_stats(cache: Path) -> dict:
    """The figures of a built cache (what `data stats --json` prints)."""
    path = Path(cache) / "manifest.json"
    if not path.exists():
        raise FileNotFoundError(f"cache_stats: {path} not found: build the cache with `python -m manikin_train data build`")
    m = json.loads(path.read_text())
    by_split = {s: {"frames": 0, "hours": 0.0} for s in SPLIT_NAMES}
    for e in m["splits"]:
        key = e["split"] if e["dataset"] == "bandai" else f"{e['dataset']}-{e['split']}"
        row = by_split.setdefault(key, {"frames": 0, "hours": 0.0})
        row["frames"] += e["frames"]
        row["hours"] += e["hours"]
    return {"files": m["files"], "frames": m["frames"], "hours": round(sum(e["hours"] for e in m["splits"]), 4), "build_seconds": m["build_seconds"],
            "splits": by_split, "by_split_and_content": {f"{e['dataset']}-{e['split']}": e["content"] for e in m["splits"]}, "correction": m["correction"]}
