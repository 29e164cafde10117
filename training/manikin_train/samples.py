"""The sample tracks the demo and the tests bundle (`public/tracks/`): a few clips of the Bandai
test split, of CMU subject 02 and of a people-test person (CMU 09), converted with ground truth,
each with its licence. One long clip (CMU 02_06, 19 s, taken at 30 fps to keep the file small)
spans several of the offline model's windows: the demo plays it and tests/offline-model.test.ts
looks for seams at its window borders.

`python -m manikin_train samples [--out public/tracks]` writes them and `index.json` from the
built cache (`data build`), so they are the corrected clips the evaluation scores.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from .dataset import BANDAI_LICENCE, CMU_TRACK_LICENCE, clip_to_track
from .track_format import write_track
from .training_data import clips_from_npz

#: (dataset-split cache file, clip file name, title[, every k-th frame]) of each sample, in picker order.
SAMPLE_CLIPS: tuple[tuple, ...] = (
    ("bandai-test", "dataset-1_walk_active_001.bvh", "Walk (Bandai, active)"),
    ("bandai-test", "dataset-1_run_happy_001.bvh", "Run (Bandai, happy)"),
    ("bandai-test", "dataset-2_wave-both-hands_active_007.bvh", "Wave both hands (Bandai)"),
    ("bandai-test", "dataset-2_raise-up-both-hands_active_003.bvh", "Raise both hands (Bandai)"),
    ("cmu-02-test", "02_01.amc", "Walk (CMU subject 02, 02_01)"),
    ("cmu-02-test", "02_03.amc", "Run (CMU subject 02, 02_03)"),
    ("cmu-mb-test", "cmu-mb-08-09/09_01.bvh", "Run (CMU subject 09, MotionBuilder BVH rig; a person no model trained on)"),
    ("cmu-02-test", "02_06.amc", "Long clip (CMU subject 02, 02_06, 19 s at 30 fps)", 4),
)
DECIMALS = 5


def write_samples(cache: Path, out: Path) -> list[dict]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    by_file: dict[str, dict] = {}
    index = []
    for split, name, title, *every in SAMPLE_CLIPS:
        if split not in by_file:
            by_file[split] = {c.source: c for c in clips_from_npz(Path(cache) / f"{split}.npz")}
        clips = by_file[split]
        if name not in clips:
            # Bandai clip names carry a style; take the first of the content if the exact one is absent.
            raise KeyError(f"samples: {name} is not in {split} (available: {sorted(clips)[:8]}...)")
        clip = clips[name]
        if every:
            k = every[0]
            clip = replace(clip, fps=clip.fps / k, positions=clip.positions[::k], local_rotations=clip.local_rotations[::k], labels=dict(clip.labels))
        licence = CMU_TRACK_LICENCE if split.startswith("cmu") else BANDAI_LICENCE
        clip.licence = licence[0]
        file = Path(name).stem + ".track.json"  # (names are unique across the samples)
        write_track(out / file, clip_to_track(clip, licence), decimals=DECIMALS)
        index.append({"file": file, "title": title, "dataset": split, "frames": clip.frames, "fps": clip.fps,
                      "content": clip.labels.get("content", ""), "licence": licence[0], "attribution": licence[1]})
    (out / "index.json").write_text(json.dumps({"tracks": index}, indent=1) + "\n")
    return index
