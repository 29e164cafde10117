"""The Python track reader against the shared fixtures in `tests/fixtures/tracks/` (repository
root), which the TypeScript tests (`tests/track-format.test.ts`) apply too, so both readers
accept and reject the same tracks and name the same place."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from manikin_train.body import JOINT_NAMES, Body
from manikin_train.track_format import (
    TRACK_SCHEMA_PATH,
    TrackFormatError,
    body_fields,
    dumps_track,
    ground_truth_arrays,
    load_track_schema,
    make_track,
    read_track,
    tracker_arrays,
    validate_track,
    write_track,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
FIXTURES = REPO_ROOT / "tests" / "fixtures" / "tracks"
CASES = json.loads((FIXTURES / "malformed-cases.json").read_text(encoding="utf-8"))


def load_fixture(name: str) -> dict:
    return json.loads((FIXTURES / name).read_text(encoding="utf-8"))


def _unescape(segment: str) -> str:
    return segment.replace("~1", "/").replace("~0", "~")


def _walk(doc, pointer: str):
    """(parent container, last key) of a JSON pointer; list indices as int, "-" kept."""
    segments = [_unescape(s) for s in pointer.split("/")[1:]]
    parent = doc
    for s in segments[:-1]:
        parent = parent[int(s)] if isinstance(parent, list) else parent[s]
    last = segments[-1]
    if isinstance(parent, list) and last != "-":
        return parent, int(last)
    return parent, last


def apply_case(case: dict):
    """The case's base fixture with `remove` (pointers, in order) and then `patch` (pointer ->
    value; "-" appends to an array, "" replaces the document) applied."""
    doc = load_fixture(case.get("base", "valid-minimal.json"))
    for pointer in case.get("remove", []):
        parent, key = _walk(doc, pointer)
        del parent[key]
    for pointer, value in case["patch"].items():
        if pointer == "":
            doc = copy.deepcopy(value)
            continue
        parent, key = _walk(doc, pointer)
        if key == "-":
            parent.append(copy.deepcopy(value))
        else:
            parent[key] = copy.deepcopy(value)
    return doc


def test_schema_found_in_the_repository():
    assert TRACK_SCHEMA_PATH.resolve() == (REPO_ROOT / "schemas" / "track.schema.json").resolve()
    schema = load_track_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["properties"]["format"]["const"] == "manikin-track"
    assert schema["properties"]["version"]["const"] == 1


def test_schema_joint_names_are_the_body_models():
    names = [item["const"] for item in load_track_schema()["$defs"]["jointNames"]["prefixItems"]]
    assert names == list(JOINT_NAMES)


@pytest.mark.parametrize("name", ["valid-minimal.json", "valid-full.json"])
def test_valid_fixtures_read(name):
    track = read_track(FIXTURES / name)
    assert track["frames"] == 5


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_shared_case(case):
    doc = apply_case(case)
    if case["expectPath"] is None:
        validate_track(doc)
        return
    with pytest.raises(TrackFormatError) as info:
        validate_track(doc)
    error = info.value
    assert error.path == case["expectPath"], str(error)
    assert case["expectMessage"] in error.message, str(error)
    assert str(error) == f"{error.path or '(root)'}: {error.message}"


def test_case_names_are_unique():
    names = [c["name"] for c in CASES]
    assert len(names) == len(set(names))


@pytest.mark.parametrize(
    "pointer, value, path",
    [
        ("/head/positions/4", math.nan, "/head/positions/4"),
        ("/times/1", math.inf, "/times/1"),
        ("/body/height", math.nan, "/body/height"),
        ("/floorHeight", -math.inf, "/floorHeight"),
    ],
)
def test_non_finite_numbers_in_memory(pointer, value, path):
    # JSON cannot carry NaN or Infinity, but numpy and Python's json module produce them.
    doc = apply_case({"patch": {}})
    parent, key = _walk(doc, pointer)
    parent[key] = value
    with pytest.raises(TrackFormatError) as info:
        validate_track(doc)
    assert info.value.path == path
    assert "must be a finite number, got " in info.value.message


def test_non_finite_in_a_long_array():
    doc = load_fixture("valid-full.json")
    doc["groundTruth"]["positions"][100] = math.nan
    with pytest.raises(TrackFormatError) as info:
        validate_track(doc)
    assert str(info.value) == "/groundTruth/positions/100: must be a finite number, got NaN"


def test_nan_literal_in_a_file_is_reported_with_its_path(tmp_path):
    text = (FIXTURES / "valid-minimal.json").read_text(encoding="utf-8").replace("1.62, 0.005", "NaN, 0.005", 1)
    path = tmp_path / "nan.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(TrackFormatError) as info:
        read_track(path)
    assert str(info.value) == "/head/positions/4: must be a finite number, got NaN"


def test_huge_number_in_a_file_is_not_finite(tmp_path):
    path = tmp_path / "inf.json"
    path.write_text(json.dumps(load_fixture("valid-minimal.json")).replace('"floorHeight": 0.0', '"floorHeight": 1e999'))
    with pytest.raises(TrackFormatError) as info:
        read_track(path)
    assert str(info.value) == "/floorHeight: must be a finite number, got Infinity"


def test_syntax_error_has_a_position(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n  "format": "manikin-track",\n  "version": 1,,\n}\n', encoding="utf-8")
    with pytest.raises(TrackFormatError) as info:
        read_track(path)
    assert info.value.path == ""
    assert info.value.message.startswith("not valid JSON at line 3, column 16 (offset 46)")


def test_write_then_read_round_trip(tmp_path):
    track = load_fixture("valid-full.json")
    path = tmp_path / "t.json"
    write_track(path, track)
    text = path.read_text(encoding="utf-8")
    assert "\n" not in text.rstrip("\n") and ": " not in text  # compact
    assert read_track(path) == track


def test_write_refuses_an_invalid_track(tmp_path):
    track = load_fixture("valid-minimal.json")
    track["times"][2] = track["times"][1]
    path = tmp_path / "bad.json"
    with pytest.raises(TrackFormatError) as info:
        write_track(path, track)
    assert info.value.path == "/times/2"
    assert not path.exists()


def test_write_rounds_and_validates_the_rounded_track():
    track = load_fixture("valid-minimal.json")
    track["head"]["positions"][0] = 0.1234567891
    assert '"positions":[0.123457,' in dumps_track(track, decimals=6)
    with pytest.raises(TrackFormatError) as info:
        dumps_track(track, decimals=1)  # 0.016667 and 0.033333 would both become 0.0
    assert info.value.path.startswith("/times/")


def test_make_track_reproduces_the_full_fixture():
    ref = load_fixture("valid-full.json")
    frames = ref["frames"]

    def arrays(name):
        positions, rotations, valid = tracker_arrays(ref[name])
        return (positions, rotations, valid)

    gt_positions, gt_rotations = ground_truth_arrays(ref["groundTruth"])
    assert gt_positions.shape == (frames, 22, 3) and gt_rotations.shape == (frames, 22, 4)
    contacts = np.stack([ref["groundTruth"]["contacts"]["left"], ref["groundTruth"]["contacts"]["right"]], axis=1)
    track = make_track(
        np.asarray(ref["times"]),
        arrays("head"),
        arrays("left"),
        arrays("right"),
        devices=("mocap-head", "mocap-wrist", "mocap-wrist"),
        fps=60,
        feet={
            "left": tracker_arrays(ref["feet"]["left"])[0],
            "right": {"positions": tracker_arrays(ref["feet"]["right"])[0], "rotations": tracker_arrays(ref["feet"]["right"])[1]},
        },
        pelvis={"positions": tracker_arrays(ref["pelvis"])[0], "rotations": tracker_arrays(ref["pelvis"])[1]},
        ground_truth={"positions": gt_positions, "local_rotations": gt_rotations, "contacts": contacts},
        body=ref["body"],
        floor_height=ref["floorHeight"],
        source=ref["source"],
        licence=(ref["licence"]["id"], ref["licence"]["attribution"]),
        labels=ref["labels"],
    )
    assert track == ref
    assert list(track) == list(ref)  # same key order as the fixture (and the docs)


def test_make_track_from_float32_and_a_body():
    rng = np.random.default_rng(3)
    frames = 10
    q = rng.normal(size=(3, frames, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    p = rng.normal(size=(3, frames, 3)).astype(np.float32)
    track = make_track(
        np.arange(frames) / 72.0,
        (p[0], q[0].astype(np.float32)),
        (p[1], q[1], np.ones(frames, bool)),
        (p[2], q[2]),
        devices=("headset", "hand", "hand"),
        body=Body.from_height(1.8),
        source="manikin-web recorder",
        licence=("CC0-1.0", ""),
    )
    assert track["body"] == body_fields(Body.from_height(1.8))
    assert abs(track["body"]["height"] - 1.8) < 1e-9
    assert track["left"]["valid"] == [True] * frames
    assert "profile" not in track["left"]
    validate_track(json.loads(dumps_track(track, decimals=6)))


def test_make_track_reports_where():
    frames = 4
    ident = np.tile([0.0, 0.0, 0.0, 1.0], (frames, 1))
    with pytest.raises(TrackFormatError) as info:
        make_track(
            np.arange(frames) * 0.1,
            (np.zeros((frames, 3)), ident),
            (np.zeros((frames, 3)), ident[:-1]),
            (np.zeros((frames, 3)), ident),
            body=Body.default(),
            source="test",
            licence=("CC0-1.0", ""),
        )
    assert info.value.path == "/left/rotations"
    assert "has 12 numbers, expected 4 per frame x 4 frames = 16" in info.value.message


def test_a_document_nested_100000_deep_is_a_track_format_error(tmp_path):
    """Not a RecursionError: the reader names the problem (the shared cases hold a 100-deep one)."""
    path = tmp_path / "deep.json"
    path.write_text('{"format": "manikin-track", "version": 1, "labels": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(TrackFormatError, match="nested too deeply to read"):
        read_track(path)
