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
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .body import DEFAULT_ANKLE_HEIGHT, DEFAULT_HEAD_TOP, DEFAULT_OFFSETS, JOINT_NAMES, Body, Joint
from .correction import CorrectionReport, correct
from .mocap.asf_amc import CMU_LICENCE, read_amc, read_asf
from .mocap.bvh import read_bvh, unit_for_hips_height
from .mocap.infer_map import INFERRED, detect_or_infer_joint_map
from .mocap.joint_maps import DETECT_ORDER, JointMap, apply_joint_map, load_joint_map
from .crate_solver import LimbSolverError
from .mocap.motion import MocapFileError, Motion
from .calibration import CorrectionError, calibrated_retarget, check_correction, guess_up_axis, level_head
from .retarget import CanonicalMotion, forward_kinematics, leading_reference_frames
from .rotations import matrix_to_quat
from .splits import EXTRA_DATASETS, SPLIT_NAMES, load_people, load_splits, person_of

BANDAI_LICENCE = ("CC-BY-NC-4.0", "Bandai-Namco-Research-Motiondataset, Bandai Namco Research Inc., CC BY-NC 4.0")
CMU_TRACK_LICENCE = ("CMU-mocap", CMU_LICENCE)
# Bump when the cached arrays would change for the same input files.
CACHE_VERSION = 5  # 3: torso clamped to its ranges; 4: the extra people, per-clip people, calibration measured where a map has none; 5: head levelled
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


# Farthest a mapped joint may be from the origin, metres (as the runtime's MAX_POSITION): beyond
# it a frame is corrupt or the unit wrong, and the correction's solver gets numbers it refuses.
MAX_POSITION = 1e4


def _check_pose(source: str, positions: np.ndarray, rotations: np.ndarray, unit_to_metres: float) -> None:
    """Every mapped joint finite and within MAX_POSITION metres, else a MocapFileError naming the frame."""
    if not np.isfinite(rotations).all():
        frame = int(np.flatnonzero(~np.isfinite(rotations).reshape(len(rotations), -1).all(axis=1))[0])
        raise MocapFileError(source, None, f"frame {frame}: a joint's rotation is not finite (a corrupt frame)")
    with np.errstate(over="ignore", invalid="ignore"):
        far = np.abs(positions * unit_to_metres)
    bad = ~(far <= MAX_POSITION)
    if bad.any():
        frame = int(np.flatnonzero(bad.any(axis=tuple(range(1, bad.ndim))))[0])
        worst = float(np.nanmax(np.where(np.isfinite(far[frame]), far[frame], np.inf)))
        raise MocapFileError(source, None, f"frame {frame}: a joint is {worst:.3g} m from the origin (beyond {MAX_POSITION:g} m: a corrupt frame or a wrong unit)")


def joint_map_of(path: str | Path, joint_map: str | None = None, asf: str | Path | None = None) -> JointMap:
    """The joint map `load_clip` uses for this file (see `_motion_and_map`)."""
    if joint_map:
        return load_joint_map(joint_map)
    return _motion_and_map(Path(path), asf, None)[1]


#: Presets an AMC's ASF skeleton is tried against (HDM05's bones have CMU's names).
ASF_PRESETS = ("cmu-asf",)


def _motion_and_map(path: Path, asf: str | Path | None, joint_map: str | None) -> tuple[Motion, JointMap]:
    """The file's motion and joint map: `joint_map` if given, else the first preset its joints fit
    (the BVH presets, or `cmu-asf` for an AMC with its ASF), else the map read off its names and
    hierarchy (`infer_map.detect_or_infer_joint_map`)."""
    if path.suffix.lower() == ".bvh":
        motion, presets = read_bvh(path, end_sites=True), DETECT_ORDER
    elif path.suffix.lower() == ".amc":
        if asf is None:
            raise ValueError(f"load_clip: {path.name} is an AMC motion: give its skeleton with --asf <file.asf>")
        motion, presets = read_amc(path, read_asf(asf)), ASF_PRESETS
    else:
        raise ValueError(f"load_clip: {path.name}: unsupported file type {path.suffix!r} (expected .bvh or .amc)")
    jm = load_joint_map(joint_map) if joint_map else detect_or_infer_joint_map(motion.skeleton, motion.source or path.name, presets)
    return motion, jm


def file_licence(path: str | Path, joint_map_name: str) -> tuple[str, str]:
    """(licence, attribution) of a mocap file's motion, from its type and the joint map it was
    read with: an AMC whose bones are CMU's (and HDM05's, the same names) is CMU's data, a BVH on
    Bandai's rig Bandai's; anything else is unknown."""
    if Path(path).suffix.lower() == ".amc":
        return CMU_TRACK_LICENCE if joint_map_name != INFERRED else ("unknown", "")
    return BANDAI_LICENCE if joint_map_name == "bandai" else ("unknown", "")


def read_mapped(path: str | Path, *, asf: str | Path | None = None, joint_map: str | None = None) -> tuple[Motion, JointMap, np.ndarray, np.ndarray, int]:
    """A mocap file read as every command reads it, before any retargeting: its motion (a BVH's
    up axis and unit read from the mapped pelvis), its joint map (as `_motion_and_map` picks it),
    the mapped joints' positions and rotations with a leading reference pose dropped, and how many
    frames that was. `load_clip` and `calibrate` both start here, so a rig is measured in the frame
    and unit it is converted in."""
    path = Path(path)
    motion, jm = _motion_and_map(path, asf, joint_map)
    if motion.positions.shape[0] == 0:
        raise MocapFileError(path.name, None, "has no frames (a header and no motion): nothing to convert")
    p, r = apply_joint_map(motion, jm)
    if path.suffix.lower() == ".bvh":
        # The up axis and the unit from the mapped pelvis (the reader's guess takes the first joint
        # with two children for the hips, which on a rig with a root on the floor is that root);
        # neither moves a position, both are the Motion's labels for the retargeting.
        up = guess_up_axis(p, path.name)
        axis = "xyz".index(up)
        unit = unit_for_hips_height(float(np.max(p[:, 0, axis] - motion.positions[:, :, axis].min(axis=1))))
        motion = replace(motion, up=up, unit_to_metres=unit)
    reference = leading_reference_frames(p, motion.fps, motion.unit_to_metres)
    return motion, jm, p[reference:], r[reference:], reference


def load_clip(path: str | Path, *, asf: str | Path | None = None, joint_map: str | None = None, accept_correction: bool = False) -> tuple[CanonicalMotion, CorrectionReport]:
    """One mocap file as a corrected canonical clip, and the correction report (with the
    calibration used, `report.calibration`). Without `joint_map` a BVH gets the preset whose
    joint names it has, an AMC (which needs its ASF skeleton) `cmu-asf`, else either gets a map
    read off its joint names and hierarchy (`_motion_and_map`; kept in
    `report.calibration["inferred_map"]`); a BVH's up axis, y or z, is read from where its body
    stands upright (`calibration.guess_up_axis`). Constants the map lacks are measured from the
    clip (`calibration`). Raises `calibration.CorrectionError` when the correction moved the body
    past its limits, unless `accept_correction`."""
    path = Path(path)
    motion, jm, p, r, reference = read_mapped(path, asf=asf, joint_map=joint_map)
    licence = file_licence(path, jm.name)
    labels = bandai_labels(path) if path.suffix.lower() == ".bvh" and jm.name == "bandai" else {}
    _check_pose(path.name, p, r, motion.unit_to_metres)
    c, calibration = calibrated_retarget(p, r, fps=motion.fps, unit_to_metres=motion.unit_to_metres, up=motion.up, right_side_roll=jm.right_side_roll,
                                         torso_neutral=jm.torso_neutral, foot_pitch=jm.foot_pitch, source=path.name, licence=licence[1], labels=labels)
    try:
        fixed, report = correct(c)
    except LimbSolverError as e:
        raise MocapFileError(path.name, None, f"the correction's limb solver refuses this motion ({e}): a degenerate skeleton (a bone of zero length, a joint on its parent) or a corrupt frame") from None
    fixed, level = level_head(fixed, jm.head_level)
    report.calibration = {"joint_map": jm.name, "unit_to_metres": motion.unit_to_metres, "up": motion.up, "reference_frames_dropped": reference, **calibration.as_dict(), **level}
    if jm.name == INFERRED:
        report.calibration["inferred_map"] = jm.to_json()
    if not accept_correction:
        try:
            check_correction(path.name, report.moved_mean, calibration)
        except CorrectionError as e:
            if jm.name != INFERRED:
                raise
            raise CorrectionError(f"{e} The joint map was read off the joint names (no preset fits): check it with `track --write-map map.json`, "
                                  "and give the corrected file with --map.") from None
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
    dataset: str  # "bandai", "cmu-02", or an extra set's ("cmu-daz", "cmu-mb", "hdm05")
    split: str
    person: str = ""  # who moves in it ("cmu:08", "hdm05:bd"); "" where the source does not say (Bandai)

    @property
    def skeleton(self) -> Path | None:
        """The ASF an AMC file is read with, else None."""
        if self.path.suffix.lower() != ".amc":
            return None
        return hdm05_skeleton(self.path) if self.dataset == "hdm05" else cmu_skeleton(self.path)

    @property
    def joint_map(self) -> str | None:
        """The preset a file is read with (None: detected from a BVH's joint names)."""
        return "hdm05" if self.dataset == "hdm05" else None


def source_files(bandai: Path | None, cmu: Path | None, extra: Path | None = None) -> list[SourceFile]:
    """Every mocap file of the Bandai folder (both sets), the CMU subject 02 folder and the extra
    set's folder (`cmu-daz/`, `cmu-mb-08-09/`, `hdm05/`), with its committed split. A file
    missing from the committed split tables is an error."""
    out: list[SourceFile] = []
    for dataset, root, pattern in (("bandai", bandai, "**/data/*.bvh"), ("cmu-02", cmu, "**/*.amc")):
        if root is None:
            continue
        table = load_splits(dataset)
        for p in sorted(Path(root).glob(pattern)):
            if p.name not in table:
                raise KeyError(f"source_files: {p.name} is not in training/splits/{dataset}.json")
            out.append(SourceFile(p, dataset, table[p.name], "cmu:02" if dataset == "cmu-02" else ""))
    if extra is not None:
        people = load_people()
        found = extra_files(extra)
        if not found:
            raise FileNotFoundError(f"source_files: no .bvh or .amc files under {extra}/{{{','.join(EXTRA_DATASETS)}}}")
        for rel in found:
            if rel not in people["files"]:
                raise KeyError(f"source_files: {rel} is not in training/splits/people.json (run `data splits --extra`)")
            person = people["files"][rel]
            out.append(SourceFile(Path(extra) / rel, person_of(rel)[0], people["people"][person], person))
    return out


def extra_files(extra: Path) -> list[str]:
    """The mocap files of the extra set, as paths relative to its folder."""
    root = Path(extra)
    return sorted(p.relative_to(root).as_posix() for folder in EXTRA_DATASETS for p in (root / folder).glob("**/*")
                  if p.suffix.lower() in (".bvh", ".amc"))


def _fingerprint(files: list[SourceFile], options: str = "") -> str:
    h = hashlib.sha256(f"v{CACHE_VERSION}:{options}".encode())
    for code in sorted(Path(__file__).parent.glob("**/*.py")):
        h.update(code.read_bytes())
    for f in files:
        # The file, and what else it is read with: its label files, or its ASF skeleton.
        deps = [f.path]
        if f.dataset == "bandai":
            deps += [f.path.with_suffix(".json"), *sorted((f.path.parent.parent / "cfg").glob("*.txt"))]
        elif f.skeleton is not None:
            deps.append(f.skeleton)
        for d in deps:
            if d.exists():
                st = d.stat()
                h.update(f"{d}:{st.st_size}:{st.st_mtime_ns}:{f.split}".encode())
    return h.hexdigest()


def hdm05_skeleton(amc: Path) -> Path:
    """The ASF of an HDM05 motion: `HDM_<actor>.asf` next to `HDM_<actor>_<motion>_<n>_120.amc`."""
    asf = amc.parent / ("_".join(amc.stem.split("_")[:2]) + ".asf")
    if not asf.exists():
        raise FileNotFoundError(f"hdm05_skeleton: {amc.name} has no {asf.name} beside it")
    return asf


def cmu_skeleton(amc: Path) -> Path:
    """The ASF of a CMU motion: `<subject>.asf` next to `<subject>_<nn>.amc`."""
    asf = amc.parent / f"{amc.stem.split('_')[0]}.asf"
    if not asf.exists():
        raise FileNotFoundError(f"cmu_skeleton: {amc.name} has no {asf.name} beside it")
    return asf


def build_cache(bandai: Path | None, cmu: Path | None, cache: Path, *, extra: Path | None = None, accept_correction: bool = False,
                skip_rejected: bool = False, accept_correction_in: tuple[str, ...] = (), progress: bool = True) -> dict:
    """Build (or reuse) the cache: per (dataset, split) an npz of all clips concatenated along
    time with clip boundaries, plus manifest.json with the figures. Returns the manifest.

    A clip whose correction moves the body past the limits (`calibration.check_correction`)
    fails the build, unless `accept_correction` (kept as corrected) or `skip_rejected` (left
    out, and listed in the manifest's `rejected` with the reason). `accept_correction_in` keeps
    such clips of the named splits only (e.g. "train": the corrected body is a pose the solver
    can reach, a fair training target, while the evaluation splits keep only the actors' own
    postures), listed in the manifest's `accepted` with the reason."""
    from tqdm import tqdm

    from .examples import FEATURE_LAYOUT, layout_json, make_example  # examples uses foot_contacts from here

    unknown = sorted(set(accept_correction_in) - set(SPLIT_NAMES))
    if unknown:
        raise ValueError(f"build_cache: accept_correction_in names no split: {', '.join(unknown)} (the splits: {', '.join(SPLIT_NAMES)})")
    files = source_files(bandai, cmu, extra)
    if not files:
        raise FileNotFoundError("build_cache: no mocap files found (give --bandai, --cmu and/or --extra folders)")
    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    manifest_path = cache / "manifest.json"
    accept_in = tuple(sorted(set(accept_correction_in)))
    fingerprint = _fingerprint(files, f"accept={accept_correction}:skip={skip_rejected}" + (f":accept_in={','.join(accept_in)}" if accept_in else ""))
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
    rejected, accepted = [], []
    for f in tqdm(files, desc="clips", unit="file", disable=not progress):
        try:
            clip, report = load_clip(f.path, asf=f.skeleton, joint_map=f.joint_map, accept_correction=accept_correction)
        except CorrectionError as e:
            entry = {"file": _clip_name(f), "dataset": f.dataset, "split": f.split, "reason": str(e).split(": the converted")[0]}
            if f.split in accept_in:
                clip, report = load_clip(f.path, asf=f.skeleton, joint_map=f.joint_map, accept_correction=True)
                accepted.append(entry)
            elif not skip_rejected:
                raise CorrectionError(f"build_cache: {e} (or pass --skip-rejected to leave such clips out)") from None
            else:
                rejected.append(entry)
                continue
        groups.setdefault((f.dataset, f.split), []).append((f, clip))
        moved_sum += np.array([report.moved_mean[n] for n in JOINT_NAMES]) * clip.frames
        moved_max = np.maximum(moved_max, [report.moved_max[n] for n in JOINT_NAMES])
        frames_total += clip.frames
        for limb, counts in report.limit_frames.items():
            acc = limit_frames.setdefault(limb, {})
            for k, v in counts.items():
                acc[k] = acc.get(k, 0) + v
    if not groups:
        raise CorrectionError(f"build_cache: the correction check rejected every clip ({len(rejected)}; the first: {rejected[0]['reason']}): "
                              "nothing to cache. Check the joint maps and units, or pass --accept-correction")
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
            names=np.array([_clip_name(f) for f, _ in clips]),
            content=np.array([_content(f, c) for f, c in clips]),
            people=np.array([f.person for f, _ in clips]),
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
                        "content": _content_table(clips), "people": _people_table(clips)})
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
        "rejected": rejected,
        "accepted": accepted,
        "reused": False,
    }
    manifest_path.write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def _clip_name(f: SourceFile) -> str:
    """A clip's name in the cache: the file name, with its group folder for the extra set (its
    Daz folders reuse names: salsa/03.bvh, martial/03.bvh)."""
    return f.path.name if f.dataset in ("bandai", "cmu-02") else f"{f.path.parent.name}/{f.path.name}"


def _content(f: SourceFile, c: CanonicalMotion) -> str:
    """A clip's content label: Bandai's own labels; HDM05's motion class from the file name;
    the Daz conversion's group folder; otherwise the dataset."""
    if "content" in c.labels:
        return c.labels["content"]
    if f.dataset == "hdm05":
        return f.path.stem.split("_")[2]
    if f.dataset == "cmu-daz" and f.path.parent.name in ("salsa", "martial", "indian"):
        return f.path.parent.name
    return "cmu" if f.dataset == "cmu-02" else f.dataset


def _people_table(clips) -> dict:
    out: dict[str, dict] = {}
    for f, c in clips:
        row = out.setdefault(f.person or "unnamed", {"clips": 0, "frames": 0, "hours": 0.0})
        row["clips"] += 1
        row["frames"] += c.frames
        row["hours"] += c.frames / c.fps / 3600
    return out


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
    by_dataset: dict[str, dict] = {}
    by_person: dict[str, dict] = {}
    for e in m["splits"]:
        key = e["split"] if e["dataset"] == "bandai" else f"{e['dataset']}-{e['split']}"
        row = by_split.setdefault(key, {"frames": 0, "hours": 0.0})
        row["frames"] += e["frames"]
        row["hours"] += e["hours"]
        by_dataset.setdefault(e["dataset"], {})[e["split"]] = {"clips": e["clips"], "frames": e["frames"], "hours": round(e["hours"], 4)}
        for person, p in e.get("people", {}).items():
            if person != "unnamed":
                by_person[person] = {"dataset": e["dataset"], "split": e["split"], "clips": p["clips"], "frames": p["frames"], "hours": round(p["hours"], 4)}
    return {"files": m["files"], "frames": m["frames"], "hours": round(sum(e["hours"] for e in m["splits"]), 4), "build_seconds": m["build_seconds"],
            "splits": by_split, "by_dataset_and_split": by_dataset, "rejected": m.get("rejected", []), "by_person": dict(sorted(by_person.items())),
            "by_split_and_content": {f"{e['dataset']}-{e['split']}": e["content"] for e in m["splits"]}, "correction": m["correction"]}
