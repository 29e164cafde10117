"""Command line: `python -m manikin_train <command>`.

  track <mocap file> [--asf skeleton.asf] [--map preset|file.json] --out track.json
  data build [--bandai DIR] [--cmu DIR] [--cache DIR]
  data stats [--cache DIR] [--json]
  data splits [--bandai DIR] [--cmu DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_CACHE = Path(__file__).resolve().parent.parent.parent / ".cache" / "manikin-data"


def _track(a: argparse.Namespace) -> int:
    from .dataset import BANDAI_LICENCE, CMU_TRACK_LICENCE, clip_to_track, load_clip
    from .track_format import write_track

    clip, report = load_clip(a.file, asf=a.asf, joint_map=a.map)
    if a.licence:
        licence = (a.licence, a.attribution or "")
    elif Path(a.file).suffix.lower() == ".amc":
        licence = CMU_TRACK_LICENCE
    elif (a.map or "bandai") == "bandai":
        licence = BANDAI_LICENCE
    else:
        licence = ("unknown", a.attribution or "")
    write_track(a.out, clip_to_track(clip, licence))
    print(json.dumps({"out": str(a.out), "frames": clip.frames, "fps": clip.fps, "correction": report.as_dict()}))
    return 0


def _build(a: argparse.Namespace) -> int:
    from .dataset import build_cache

    m = build_cache(a.bandai, a.cmu, a.cache)
    print(json.dumps({k: m[k] for k in ("files", "frames", "build_seconds", "reused")}))
    return 0


def _stats(a: argparse.Namespace) -> int:
    from .dataset import cache_stats

    s = cache_stats(a.cache)
    if a.json:
        print(json.dumps(s, indent=1))
    else:
        for split, row in s["splits"].items():
            print(f"{split:12s} {row['frames']:8d} frames {row['hours']:7.3f} h")
    return 0


def _splits(a: argparse.Namespace) -> int:
    from .splits import write_splits

    if a.bandai:
        print(write_splits("bandai", [str(p) for p in Path(a.bandai).glob("**/data/*.bvh")]))
    if a.cmu:
        print(write_splits("cmu-02", [str(p) for p in Path(a.cmu).glob("**/*.amc")]))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m manikin_train", description="manikin-web training data tools")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("track", help="turn a mocap file into a track with ground truth")
    t.add_argument("file")
    t.add_argument("--asf", help="ASF skeleton of an AMC motion")
    t.add_argument("--map", help="joint map: a preset (bandai, cmu-asf, cmu-bvh, mixamo) or a JSON file")
    t.add_argument("--licence", help="licence id for other sources")
    t.add_argument("--attribution", help="attribution text for other sources")
    t.add_argument("--out", required=True)
    t.set_defaults(run=_track)
    d = sub.add_parser("data", help="the training data cache")
    dsub = d.add_subparsers(dest="data_command", required=True)
    b = dsub.add_parser("build", help="build the cache from the mocap folders")
    b.add_argument("--bandai", type=Path, help="folder with the extracted Bandai sets")
    b.add_argument("--cmu", type=Path, help="folder with CMU subject 02 (02.asf and the .amc files)")
    b.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    b.set_defaults(run=_build)
    s = dsub.add_parser("stats", help="frames and hours per split and content, correction figures")
    s.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    s.add_argument("--json", action="store_true")
    s.set_defaults(run=_stats)
    sp = dsub.add_parser("splits", help="rebuild training/splits/*.json (refuses to move files)")
    sp.add_argument("--bandai", type=Path)
    sp.add_argument("--cmu", type=Path)
    sp.set_defaults(run=_splits)
    a = p.parse_args(argv)
    try:
        return a.run(a)
    except (ValueError, KeyError, FileNotFoundError, OSError) as e:
        print(f"manikin_train: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
