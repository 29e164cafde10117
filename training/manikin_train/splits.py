"""Deterministic train / validation / test splits, kept in the repository.

Bandai: a file goes to a split by the SHA-256 of its base name (80 / 10 / 10). The Bandai data
gives no actor ids, so a file is the finest honest unit, and its test split has the training
actors in it: figures on it are "seen actors". CMU subject 02 is entirely a test set
(cross-dataset).

The extra people (`extra-mocap-cmu-hdm05`: CMU subjects on the Daz-friendly and
MotionBuilder-friendly BVH rigs, HDM05's five actors) are split by person, never by clip: each
file's person comes from its path (`person_of`), and in each family of people (CMU, HDM05) the
people are ordered by the SHA-256 of their id; the first 20 % (at least one) are test, the next
10 % (at least one) validation, the rest train (`people_split`). Where the source does not say
which subject a group of clips is (the Daz conversion's `salsa/`, a couple; `martial/`;
`indian/`), the group is one unit. `training/splits/*.json` hold the result; `python -m
manikin_train data splits` rebuilds them from the data folders and fails if a committed
assignment would change.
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
    "people": "by person: per family (cmu, hdm05), people ordered by the SHA-256 of their id (first 8 bytes big-endian); "
              "the first round(20 %) (at least 1) test, the next round(10 %) (at least 1) validation, the rest train",
}
#: Share of each family's people in test and in validation (at least one each).
PEOPLE_TEST_SHARE = 0.2
PEOPLE_VALIDATION_SHARE = 0.1
#: Datasets of the extra set: folder inside it -> (dataset name, family).
EXTRA_DATASETS = {"cmu-daz": ("cmu-daz", "cmu"), "cmu-mb-08-09": ("cmu-mb", "cmu"), "hdm05": ("hdm05", "hdm05")}


def person_of(rel_path: str) -> tuple[str, str]:
    """(dataset, person id) of a file of the extra set, from its path inside the set:
    `cmu-daz/przestr-13_10.bvh` -> ('cmu-daz', 'cmu:13'), `cmu-daz/salsa/01.bvh` -> ('cmu-daz',
    'cmu:salsa'), `cmu-mb-08-09/08_01.bvh` -> ('cmu-mb', 'cmu:08'), `hdm05/HDM_bd_squat1Reps_001_120.amc`
    -> ('hdm05', 'hdm05:bd')."""
    parts = Path(rel_path).as_posix().split("/")
    if len(parts) < 2 or parts[0] not in EXTRA_DATASETS:
        raise ValueError(f"person_of: {rel_path}: not a file of the extra set (folders: {', '.join(EXTRA_DATASETS)})")
    dataset, family = EXTRA_DATASETS[parts[0]]
    name = parts[-1]
    if family == "hdm05":
        bits = name.split("_")
        if len(bits) < 3 or bits[0] != "HDM":
            raise ValueError(f"person_of: {rel_path}: expected HDM_<actor>_<motion>_<n>_120.amc")
        return dataset, f"hdm05:{bits[1]}"
    if len(parts) > 2:  # a group folder of the Daz conversion (salsa, martial, indian)
        return dataset, f"cmu:{parts[1]}"
    stem = Path(name).stem.removeprefix("przestr-")
    subject = stem.split("_")[0]
    if not subject.isdigit():
        raise ValueError(f"person_of: {rel_path}: expected <subject>_<trial>.bvh or a group folder")
    return dataset, f"cmu:{subject}"


def _hash_key(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "big")


def people_split(people: list[str]) -> dict[str, str]:
    """{person: split} for the people of one family, by the rule RULES['people']."""
    order = sorted(set(people), key=lambda p: (_hash_key(p), p))
    n = len(order)
    n_test = max(1, round(PEOPLE_TEST_SHARE * n)) if n >= 3 else min(n, 1)
    n_val = max(1, round(PEOPLE_VALIDATION_SHARE * n)) if n >= 3 else (1 if n == 2 else 0)
    out = {}
    for i, p in enumerate(order):
        out[p] = "test" if i < n_test else "validation" if i < n_test + n_val else "train"
    return out


def people_table(rel_paths: list[str]) -> dict:
    """{"people": {person: split}, "files": {rel path: person}} for the files of the extra set."""
    files = {Path(r).as_posix(): person_of(r)[1] for r in sorted(rel_paths)}
    families: dict[str, list[str]] = {}
    for person in files.values():
        families.setdefault(person.split(":")[0], []).append(person)
    people = {}
    for fam in sorted(families):
        people.update(people_split(families[fam]))
    return {"people": dict(sorted(people.items())), "files": files}


def load_people() -> dict:
    """The committed people table (training/splits/people.json)."""
    path = SPLITS_DIR / "people.json"
    if not path.exists():
        raise FileNotFoundError(f"load_people: {path.name} is missing from training/splits (run `python -m manikin_train data splits --extra DIR`)")
    return json.loads(path.read_text())


def write_people(rel_paths: list[str]) -> Path:
    """Write training/splits/people.json; refuses to move a person between splits or a file between people."""
    table = people_table(rel_paths)
    if not table["files"]:
        raise ValueError("write_people: no files of the extra set given (wrong folder?); the committed table is left as it is")
    path = SPLITS_DIR / "people.json"
    if path.exists():
        old = json.loads(path.read_text())
        moved = [p for p in table["people"] if p in old["people"] and old["people"][p] != table["people"][p]]
        if moved:
            raise ValueError(f"write_people: would move {len(moved)} people between splits, e.g. {moved[0]}")
    counts = {s: sorted(p for p, v in table["people"].items() if v == s) for s in SPLIT_NAMES}
    doc = {"dataset": "extra-mocap-cmu-hdm05", "rule": RULES["people"], "people_by_split": counts, **table}
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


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
