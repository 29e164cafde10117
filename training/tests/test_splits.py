"""The committed splits are what the rule gives, and the rule depends on the file name only."""

from manikin_train.splits import BANDAI_SHARES, SPLIT_NAMES, bandai_split, load_splits, split_table


def test_committed_bandai_split_matches_the_rule():
    table = load_splits("bandai")
    assert len(table) == 3076
    assert all(bandai_split(name) == split for name, split in table.items())
    counts = [sum(1 for s in table.values() if s == n) for n in SPLIT_NAMES]
    for count, share in zip(counts, BANDAI_SHARES):
        assert abs(count / len(table) - share / 100) < 0.03


def test_split_is_deterministic_and_ignores_the_folder():
    assert bandai_split("a/b/dataset-2_walk_normal_001.bvh") == bandai_split("dataset-2_walk_normal_001.bvh")
    assert split_table("bandai", ["x/y.bvh", "z.bvh"]) == split_table("bandai", ["z.bvh", "q/y.bvh"])


def test_cmu_subject_02_is_all_test():
    table = load_splits("cmu-02")
    assert len(table) == 10 and set(table.values()) == {"test"}


def test_rewriting_refuses_to_lose_or_move_files(tmp_path, monkeypatch):
    import shutil

    import pytest

    import manikin_train.splits as splits

    shutil.copy(splits.SPLITS_DIR / "bandai.json", tmp_path / "bandai.json")
    monkeypatch.setattr(splits, "SPLITS_DIR", tmp_path)
    before = (tmp_path / "bandai.json").read_text()
    with pytest.raises(ValueError, match="no bandai files given"):
        splits.write_splits("bandai", [])
    with pytest.raises(ValueError, match="committed files are missing"):
        splits.write_splits("bandai", ["dataset-2_walk_normal_001.bvh"])
    assert (tmp_path / "bandai.json").read_text() == before
