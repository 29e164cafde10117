"""Deterministic train / validation / test splits by file, kept in the repository.

Bandai: a file goes to a split by the SHA-256 of its base name (80 / 10 / 10). The Bandai data
gives no actor ids, so this is the finest honest unit. CMU subject 02 is entirely a test set
(cross-dataset). `training/splits/*.json` hold the result; `python -m manikin_train data splits`
rebuilds them from the data folders and fails if a committed assignment would change.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

SPLITS_DIR = Path(__file__).resolve().parent.parent / "splits"
SPLIT_NAMES = ("train", "validation", "test")
# Percent of Bandai files per split, in SPLIT_NAMES order.
BANDAI_SHARES = (80, 10, 10)
RULES = {
    "bandai": "SHA-256 of the file's base name, first 8 bytes big-endian, mod 100: < 80 train, < 90 validation, else test",
    "cmu-02": "every file is test (cross-dataset evaluation)",
}


def bandai_split(name: str) -> str:
    """The split of a Bandai file, from its base name alone."""
    base = Path(name).name
    bucket = int.from_bytes(hashlib.sha256(base.encode("utf-8")).digest()[:8], "big") % 100
    edge = 0
    for split, share in zip(SPLIT_NAMES, BANDAI_SHARES):
        edge += share
        if bucket < edge:
            return split
    raise AssertionError("shares add up to 100")


def split_table(dataset: str, files: list[str]) -> dict[str, str]:
    """{base name: split} for the files of `dataset` ('bandai' or 'cmu-02')."""
    if dataset == "bandai":
        return {Path(f).name: bandai_split(f) for f in sorted(files)}
    if dataset == "cmu-02":
        return {Path(f).name: "test" for f in sorted(files)}
    raise ValueError(f"split_table: unknown dataset {dataset!r} (expected 'bandai' or 'cmu-02')")


def load_splits(dataset: str) -> dict[str, str]:
    path = SPLITS_DIR / f"{dataset}.json"
    if not path.exists():
        raise FileNotFoundError(f"load_splits: {path.name} is missing from training/splits (run `python -m manikin_train data splits`)")
    return json.loads(path.read_text())["files"]


def write_splits(dataset: str, files: list[str]) -> Path:
    """Write training/splits/<dataset>.json; refuses to move a file already assigned."""
    table = split_table(dataset, files)
    if not table:
        raise ValueError(f"write_splits: no {dataset} files given (wrong folder?); the committed table is left as it is")
    path = SPLITS_DIR / f"{dataset}.json"
    if path.exists():
        old = json.loads(path.read_text())["files"]
        moved = [f for f in table if f in old and old[f] != table[f]]
        if moved:
            raise ValueError(f"write_splits: would move {len(moved)} files between splits, e.g. {moved[0]}")
        gone = [f for f in old if f not in table]
        if gone:
            raise ValueError(f"write_splits: {len(gone)} committed files are missing from the folder, e.g. {gone[0]}; the table is left as it is")
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = {s: sum(1 for v in table.values() if v == s) for s in SPLIT_NAMES}
    doc = {"dataset": dataset, "rule": RULES[dataset], "counts": counts, "files": table}
    path.write_text(json.dumps(doc, indent=1, sort_keys=False) + "\n")
    return path
