"""The cache builds from a data folder with one command, holds clips and examples, and is reused."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from manikin_train.dataset import build_cache, cache_stats
from manikin_train.examples import FEATURE_LAYOUT

FIX = Path(__file__).parent / "fixtures" / "mocap"


def data_folders(tmp: Path) -> tuple[Path, Path]:
    bandai = tmp / "bandai" / "Bandai-Namco-Research-Motiondataset-1" / "data"
    bandai.mkdir(parents=True)
    shutil.copy(FIX / "bandai_walk_normal_001_60f.bvh", bandai / "dataset-1_walk_normal_001.bvh")
    cmu = tmp / "02"
    cmu.mkdir()
    shutil.copy(FIX / "02.asf", cmu / "02.asf")
    shutil.copy(FIX / "02_01_60f.amc", cmu / "02_01.amc")
    return tmp / "bandai", cmu


def test_build_then_reuse(tmp_path):
    bandai, cmu = data_folders(tmp_path)
    cache = tmp_path / "cache"
    m = build_cache(bandai, cmu, cache, progress=False)
    assert m["files"] == 2 and m["frames"] == 120 and not m["reused"]
    assert build_cache(bandai, cmu, cache, progress=False)["reused"]
    split = next(e["split"] for e in m["splits"] if e["dataset"] == "bandai")
    clips = np.load(cache / f"bandai-{split}.npz")
    examples = np.load(cache / f"bandai-{split}-examples.npz")
    assert clips["positions"].shape == (60, 22, 3) and list(clips["clip_lengths"]) == [60]
    for name, spec in FEATURE_LAYOUT.items():
        shape = tuple(spec["shape"])
        assert examples[name].shape == ((60,) if spec["per_frame"] else (1,)) + shape, name
    assert json.loads(str(examples["layout"]))
    s = cache_stats(cache)
    assert s["splits"]["cmu-02-test"]["frames"] == 60
    assert s["hours"] == round(60 / 30 / 3600 + 60 / 120 / 3600, 4)
    # A changed input rebuilds.
    (bandai / "Bandai-Namco-Research-Motiondataset-1" / "data" / "dataset-1_walk_normal_001.bvh").write_text(
        (FIX / "bandai_walk_normal_001_60f.bvh").read_text() + "\n"
    )
    assert not build_cache(bandai, cmu, cache, progress=False)["reused"]


def test_rejected_clips_kept_in_the_named_splits_only(tmp_path, monkeypatch):
    """`accept_correction_in` keeps a clip the correction check rejects when its split is named
    (listed as accepted, as corrected), and leaves it out elsewhere (listed as rejected)."""
    import manikin_train.dataset as dataset
    from manikin_train.calibration import CorrectionError

    real = dataset.load_clip

    def strict(path, *, accept_correction=False, **kw):
        if not accept_correction:
            raise CorrectionError(f"{Path(path).name}: the biomechanical correction moved left_knee 7.0 cm on average")
        return real(path, accept_correction=True, **kw)

    monkeypatch.setattr(dataset, "load_clip", strict)
    bandai, cmu = data_folders(tmp_path)
    splits = {f.dataset: f.split for f in dataset.source_files(bandai, cmu)}
    assert splits["cmu-02"] == "test" and splits["bandai"] != "test"
    m = build_cache(bandai, cmu, tmp_path / "cache", skip_rejected=True, accept_correction_in=(splits["bandai"],), progress=False)
    assert [(e["dataset"], e["split"]) for e in m["accepted"]] == [("bandai", splits["bandai"])]
    assert [(e["dataset"], e["split"]) for e in m["rejected"]] == [("cmu-02", "test")]
    assert "left_knee 7.0 cm" in m["accepted"][0]["reason"]
    assert [(e["dataset"], e["split"], e["frames"]) for e in m["splits"]] == [("bandai", splits["bandai"], 60)]
    assert build_cache(bandai, cmu, tmp_path / "cache", skip_rejected=True, accept_correction_in=(splits["bandai"],), progress=False)["reused"]
    # Without it the same build (a changed fingerprint, so not reused) leaves both out, and a
    # cache with no clip is refused with the first reason.
    with pytest.raises(CorrectionError, match="rejected every clip .2; the first: .*left_knee 7.0 cm"):
        build_cache(bandai, cmu, tmp_path / "cache", skip_rejected=True, progress=False)
    # Naming only a split nothing is in, without skip_rejected, still fails the build.
    with pytest.raises(CorrectionError, match="--skip-rejected"):
        build_cache(bandai, cmu, tmp_path / "cache2", accept_correction_in=("validation",) if splits["bandai"] != "validation" else ("train",), progress=False)
    with pytest.raises(ValueError, match="names no split: tarin"):
        build_cache(bandai, cmu, tmp_path / "cache3", accept_correction_in=("tarin",), progress=False)


def test_more_new_people_draws_are_cached_apart(tmp_path):
    from manikin_train.training_data import training_variants

    bandai, cmu = data_folders(tmp_path)
    cache = tmp_path / "cache"
    m = build_cache(bandai, cmu, cache, progress=False)
    split = next(e["split"] for e in m["splits"] if e["dataset"] == "bandai")
    if split != "train":
        shutil.copy(cache / f"bandai-{split}.npz", cache / "bandai-train.npz")
    one = training_variants(cache, 0, 1.67, breadth=True, progress=False)
    three = training_variants(cache, 0, 1.67, breadth=True, progress=False, new_people=3)
    # As captured, mirrored, rescaled, then the new-people draws: 1 + 3 for a Bandai clip.
    assert len(one.lengths) == 4 and len(three.lengths) == 6
    # The first four are the same draws: a count of 1 is the recipe as it was.
    np.testing.assert_array_equal(three.lengths[:4], one.lengths)
    files = sorted(p.name for p in cache.glob("train-variants-*.npz"))
    assert len(files) == 2 and any(f.startswith("train-variants-x3-") for f in files)
    # Rebuilding one count keeps the other's file.
    assert training_variants(cache, 0, 1.67, breadth=True, progress=False).lengths.tolist() == one.lengths.tolist()
    assert len(list(cache.glob("train-variants-*.npz"))) == 2
    with pytest.raises(ValueError, match="new_people"):
        training_variants(cache, 0, 1.67, breadth=True, progress=False, new_people=0)
