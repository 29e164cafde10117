"""Command line: `python -m manikin_train <command>`.

  track <mocap file> [--asf skeleton.asf] [--map preset|file.json] [--write-map map.json] [--accept-correction] --out track.json
  calibrate <clips...> --map file.json [--asf skeleton.asf] --out calibrated.json
  data build [--bandai DIR] [--cmu DIR] [--extra DIR] [--cache DIR] [--accept-correction | --skip-rejected] [--accept-correction-in train]
  data stats [--cache DIR] [--json]
  data splits [--bandai DIR] [--cmu DIR] [--extra DIR]
  train --config configs/<name>.json [--cache DIR] [--run-dir DIR] [--epochs N] [--max-minutes M]
  export [--runs DIR] [--out public/models] [--models manikin-s,direct,manikin-5p,direct-5p or name=run] [--offline-window W:O] [--results docs/results] [--cards-only]
  profile-step [--config configs/manikin-s.json] [--batch B] [--window W] [--operators]
  samples [--out public/tracks]
  plot-error --models manikin-s,direct,heuristic <track.json> --out docs/figures/<name>.svg
  eval --models manikin-s,direct,heuristic <bandai-test|bandai-validation|cmu-02|track.json ...> [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_CACHE = Path(__file__).resolve().parent.parent.parent / ".cache" / "manikin-data"


def _track(a: argparse.Namespace) -> int:
    from .dataset import clip_to_track, file_licence, load_clip
    from .retarget import capture_glitches, glitch_warning
    from .track_format import write_track

    if a.write_map:  # before the conversion, so that a map that fails the correction can be read and fixed
        from .dataset import joint_map_of

        Path(a.write_map).write_text(json.dumps(joint_map_of(a.file, a.map, a.asf).to_json(), indent=1) + "\n")
    clip, report = load_clip(a.file, asf=a.asf, joint_map=a.map, accept_correction=a.accept_correction)
    licence = (a.licence, a.attribution or "") if a.licence else file_licence(a.file, report.calibration["joint_map"])
    if licence[0] == "unknown":
        licence = ("unknown", a.attribution or "")
    write_track(a.out, clip_to_track(clip, licence))
    glitches = capture_glitches(clip.positions, clip.fps, first_frame=report.calibration["reference_frames_dropped"])
    warning = glitch_warning(Path(a.file).name, glitches)
    if warning:
        print(warning, file=sys.stderr)
    print(json.dumps({"out": str(a.out), "frames": clip.frames, "fps": clip.fps, "correction": report.as_dict(), "glitches": glitches}))
    return 0


def _calibrate(a: argparse.Namespace) -> int:
    from .calibration import calibrate_rig
    from .dataset import read_mapped
    from .mocap.joint_maps import load_joint_map

    jm = load_joint_map(a.map)
    sources = []
    for f in a.files:
        motion, _, p, r, _ = read_mapped(f, asf=a.asf, joint_map=a.map)  # as `track` reads it: a BVH's up axis and unit too
        sources.append((p, r, {"fps": motion.fps, "unit_to_metres": motion.unit_to_metres, "up": motion.up}))
    found = calibrate_rig(sources, jm.right_side_roll)
    doc = {**{k: v for k, v in jm.to_json().items() if not k.startswith("_")}, "_right_side_roll": found["_right_side_roll"], "_torso_neutral": found["_torso_neutral"]}
    if jm.head_level is not None:
        doc["_head_level"] = list(jm.head_level)
    if found["_foot_pitch"] is not None:
        doc["_foot_pitch"] = found["_foot_pitch"]
    Path(a.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({"out": str(a.out), **{k: found[k] for k in ("clips", "frames", "_right_side_roll", "right_hand_evidence", "_foot_pitch", "foot_pitch_clips")}}))
    return 0


def _build(a: argparse.Namespace) -> int:
    from .dataset import build_cache

    accept_in = tuple(x for x in (a.accept_correction_in or "").split(",") if x)
    m = build_cache(a.bandai, a.cmu, a.cache, extra=a.extra, accept_correction=a.accept_correction, skip_rejected=a.skip_rejected, accept_correction_in=accept_in)
    print(json.dumps({**{k: m[k] for k in ("files", "frames", "build_seconds", "reused")}, "rejected": len(m.get("rejected", [])), "accepted": len(m.get("accepted", []))}))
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
    if a.extra:
        from .dataset import extra_files
        from .splits import write_people

        print(write_people(extra_files(a.extra)))
    return 0


def _train(a: argparse.Namespace) -> int:
    from .train import TrainConfig, train

    overrides = {"cache": str(a.cache)}
    if a.run_dir:
        overrides["run_dir"] = str(a.run_dir)
    if a.epochs is not None:
        overrides["epochs"] = a.epochs
    if a.max_minutes is not None:
        overrides["max_minutes"] = a.max_minutes
    summary = train(TrainConfig.load(a.config, **overrides))
    print(json.dumps(summary))
    return 0


def _export(a: argparse.Namespace) -> int:
    from .export import export_run

    window = None
    if a.offline_window:
        parts = a.offline_window.split(":")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise ValueError(f"--offline-window: expected WINDOW:OVERLAP (frames), got {a.offline_window!r}")
        window = (int(parts[0]), int(parts[1]))
    results = []
    for item in a.models.split(","):
        name, _, run = item.partition("=")
        results.append(export_run(name, a.runs / (run or name), a.out, results_dir=a.results, cards_only=a.cards_only, offline_window=window))
    print(json.dumps(results))
    return 0


def _eval(a: argparse.Namespace) -> int:
    from .evaluate import evaluate, evaluation_set

    fs = evaluation_set(a.target, a.cache, people=[x for x in a.people.split(",") if x] if a.people else None)
    result = evaluate(a.models.split(","), fs, progress=not a.json, reach_assist=a.reach_assist, mirror_ensemble=a.mirror_ensemble, pops=a.pops)
    if not a.by_content:
        result.pop("by_content")
    if a.save:
        # A fixture for the TypeScript eval's agreement test: the tracks (relative to the
        # repository), the models and what this evaluation printed.
        repo = Path(__file__).resolve().parent.parent.parent
        from .evaluate import SPLITS

        rel = [t if t in SPLITS else str(Path(t).resolve().relative_to(repo)) for t in a.target]
        a.save.parent.mkdir(parents=True, exist_ok=True)
        a.save.write_text(json.dumps({"tracks": rel, "models": a.models.split(","), "mirror_ensemble": a.mirror_ensemble, "result": result}, indent=1) + "\n")
    if a.json:
        print(json.dumps(result, indent=1))
    else:
        for name, m in result["models"].items():
            print(f"{name:12s} " + " ".join(f"{k} {v:.3f}" for k, v in m.items()))
        for name, listed in result.get("pops", {}).items():
            for p in listed:
                joints = ", ".join(f"{j} {v['step']:.1f} cm (truth {v['truth_step']:.1f}, off by {v['error']:.1f})" for j, v in p["joints"].items())
                print(f"{name:12s} pop: {p['sequence']} frame {p['frame']}: {joints}")
    return 0


def _profile(a: argparse.Namespace) -> int:
    from .profile_step import profile_step

    r = profile_step(a.config, a.cache, a.batch, a.window, operators=a.operators, compile=a.compile)
    table = r.pop("top_operators", None)
    print(json.dumps(r))
    if table:
        print(table)
    return 0


def _samples(a: argparse.Namespace) -> int:
    from .samples import write_samples

    print(json.dumps(write_samples(a.cache, a.out), indent=1))
    return 0


def _plot(a: argparse.Namespace) -> int:
    from .plots import error_over_time

    print(json.dumps(error_over_time(a.models.split(","), a.track, a.out)))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m manikin_train", description="manikin-web training data tools")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("track", help="turn a mocap file into a track with ground truth")
    t.add_argument("file")
    t.add_argument("--asf", help="ASF skeleton of an AMC motion")
    t.add_argument("--map", help="joint map: a preset (bandai, cmu-asf, cmu-bvh, cmu-daz, cmu-asf-bvh, hdm05, mixamo) or a JSON file; a BVH without one gets the preset "
                   "its joint names fit, else a map read off its joint names and hierarchy")
    t.add_argument("--write-map", metavar="FILE", help="also write the joint map used as JSON (to check or edit one read off the names, then give it with --map)")
    t.add_argument("--licence", help="licence id for other sources")
    t.add_argument("--attribution", help="attribution text for other sources")
    t.add_argument("--out", required=True)
    t.add_argument("--accept-correction", action="store_true", help="write the track even when the correction moved the head, wrists or ankles over 2 cm (any joint over 5 cm) on average")
    t.set_defaults(run=_track)
    c = sub.add_parser("calibrate", help="measure a rig's constants over several of its clips (walks) into a joint map")
    c.add_argument("files", nargs="+", help="clips of the rig: the actor walking or standing upright")
    c.add_argument("--map", required=True, help="the rig's joint map (a JSON file, or a preset to re-measure)")
    c.add_argument("--asf", help="ASF skeleton of AMC clips")
    c.add_argument("--out", required=True, help="the joint map with _right_side_roll and _torso_neutral written in")
    c.set_defaults(run=_calibrate)
    d = sub.add_parser("data", help="the training data cache")
    dsub = d.add_subparsers(dest="data_command", required=True)
    b = dsub.add_parser("build", help="build the cache from the mocap folders")
    b.add_argument("--bandai", type=Path, help="folder with the extracted Bandai sets")
    b.add_argument("--cmu", type=Path, help="folder with CMU subject 02 (02.asf and the .amc files)")
    b.add_argument("--extra", type=Path, help="folder with the extracted extra set (cmu-daz/, cmu-mb-08-09/, hdm05/)")
    b.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    b.add_argument("--accept-correction", action="store_true", help="keep clips whose correction moved the body past the limits")
    b.add_argument("--skip-rejected", action="store_true", help="leave out clips whose correction moved the body past the limits (listed in the manifest)")
    b.add_argument("--accept-correction-in", metavar="SPLITS", help="keep such clips as corrected in these splits only (comma-separated, e.g. train; listed in the manifest's accepted)")
    b.set_defaults(run=_build)
    s = dsub.add_parser("stats", help="frames and hours per split and content, correction figures")
    s.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    s.add_argument("--json", action="store_true")
    s.set_defaults(run=_stats)
    sp = dsub.add_parser("splits", help="rebuild training/splits/*.json (refuses to move files)")
    sp.add_argument("--bandai", type=Path)
    sp.add_argument("--cmu", type=Path)
    sp.add_argument("--extra", type=Path)
    sp.set_defaults(run=_splits)
    tr = sub.add_parser("train", help="train a model from a config (resumes a run folder's checkpoint)")
    tr.add_argument("--config", type=Path, required=True)
    tr.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    tr.add_argument("--run-dir", type=Path)
    tr.add_argument("--epochs", type=int)
    tr.add_argument("--max-minutes", type=float)
    tr.set_defaults(run=_train)
    ex = sub.add_parser("export", help="trained runs to ONNX in public/models, with model cards")
    ex.add_argument("--runs", type=Path, default=Path("runs"))
    ex.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent.parent / "public" / "models")
    ex.add_argument("--models", default="manikin-s,direct,manikin-5p,direct-5p", help="names, or name=run to export runs/<run> as <name>")
    ex.add_argument("--results", type=Path, default=Path(__file__).resolve().parent.parent.parent / "docs" / "results", help="eval-*.json tables for the model cards")
    ex.add_argument("--cards-only", action="store_true", help="rewrite the model cards only (after `eval --save`); for a model whose run is not here, only its card's metrics table")
    ex.add_argument("--offline-window", help="the offline kind's windows WINDOW:OVERLAP (frames) in place of the run's (chosen on validation: docs/RESULTS.md)")
    ex.set_defaults(run=_export)
    ev = sub.add_parser("eval", help="metrics of models on a split or on tracks with ground truth")
    ev.add_argument("--models", default="manikin-s,direct,heuristic")
    ev.add_argument("target", nargs="+", help="bandai-test, bandai-validation, cmu-02, people-test, people-validation, people-train, or track files")
    ev.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ev.add_argument("--by-content", action="store_true", help="add the per-content breakdown")
    ev.add_argument("--people", help="only these people's clips, comma-separated (cmu:08,hdm05:mm): e.g. a run's holdout_people in people-train")
    ev.add_argument("--json", action="store_true")
    ev.add_argument("--save", type=Path, help="also write {tracks, models, result} to this file (tests/fixtures/eval/python-eval.json)")
    ev.add_argument("--pops", action="store_true", help="list every pop frame (sequence, frame, the joints that pop with their steps and errors, cm)")
    ev.add_argument("--reach-assist", choices=["none", "collars", "torso"], help="the solver models' reach assist (default: the runtime's, torso in three-point mode, collars in five-point)")
    ev.add_argument("--no-mirror-ensemble", dest="mirror_ensemble", action="store_false",
                    help="run the solver models (manikin, manikin-l, manikin-5p, manikin-l5p) once, without the mirror ensemble (the runtime's `mirrorEnsemble: false`)")
    ev.set_defaults(run=_eval)
    pf = sub.add_parser("profile-step", help="where a training step's time goes (one thread), frames a second")
    pf.add_argument("--config", type=Path, default=Path("configs/manikin-s.json"))
    pf.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    pf.add_argument("--batch", type=int)
    pf.add_argument("--window", type=int)
    pf.add_argument("--operators", action="store_true", help="add torch.profiler's top operators")
    pf.add_argument("--compile", action="store_true", help="network, solver and losses through torch.compile (inductor, CPU)")
    pf.set_defaults(run=_profile)
    sa = sub.add_parser("samples", help="the bundled sample tracks (public/tracks) from the cache")
    sa.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    sa.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent.parent / "public" / "tracks")
    sa.set_defaults(run=_samples)
    pl = sub.add_parser("plot-error", help="error over time of one track per model (SVG)")
    pl.add_argument("--models", default="manikin-s,direct,heuristic")
    pl.add_argument("track", type=Path)
    pl.add_argument("--out", type=Path, required=True)
    pl.set_defaults(run=_plot)
    a = p.parse_args(argv)
    try:
        return a.run(a)
    except (ValueError, KeyError, FileNotFoundError, OSError) as e:
        print(f"manikin_train: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
