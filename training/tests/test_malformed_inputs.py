"""Malformed mocap and joint-map inputs that used to crash `python -m manikin_train track` with a
traceback (issue: reliability): each now fails with the file and the reason, exit status 1."""

import json
from pathlib import Path

import pytest

from manikin_train.__main__ import main

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "mocap"
BVH = FIXTURES / "bandai_walk_normal_001_60f.bvh"


def _track(capsys, *args) -> str:
    assert main(["track", *map(str, args)]) == 1
    return capsys.readouterr().err


def test_a_bvh_with_no_frames(tmp_path, capsys):
    text = BVH.read_text()
    path = tmp_path / "zero.bvh"
    path.write_text(text[: text.index("MOTION")] + "MOTION\nFrames: 0\nFrame Time: 0.033333\n")
    assert "zero.bvh: has no frames (a header and no motion): nothing to convert" in _track(capsys, path, "--out", tmp_path / "x.json")


def test_an_amc_with_a_header_and_no_frames(tmp_path, capsys):
    lines = (FIXTURES / "02_01_60f.amc").read_text().splitlines()
    path = tmp_path / "zero.amc"
    path.write_text("\n".join(line for line in lines if line.startswith((":", "#"))) + "\n")
    err = _track(capsys, path, "--asf", FIXTURES / "02.asf", "--out", tmp_path / "x.json")
    assert "zero.amc: has no frames" in err


def test_a_bvh_hierarchy_5000_joints_deep(tmp_path, capsys):
    lines = ["HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for k in range(5000):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * 5001 + ["MOTION", "Frames: 1", "Frame Time: 0.033333", " ".join(["0"] * (6 + 3 * 5000))]
    path = tmp_path / "deep.bvh"
    path.write_text("\n".join(lines) + "\n")
    assert "deep.bvh:" in (err := _track(capsys, path, "--map", "bandai", "--out", tmp_path / "x.json")) and "nested deeper than 256 joints" in err


@pytest.mark.parametrize("shape", ["arrays", "between"])
def test_a_joint_map_nested_too_deep(tmp_path, capsys, shape):
    path = tmp_path / "map.json"
    if shape == "arrays":
        path.write_text("[" * 100_000 + "]" * 100_000)
    else:
        v = '{"between": ["Hips", "Spine"]}'
        for _ in range(5000):
            v = '{"between": [' + v + ', "Spine"]}'
        path.write_text(json.dumps({"pelvis": "Hips"})[:-1] + ', "spine1": ' + v + "}")
    assert "joint map map.json: nested too deeply to read" in _track(capsys, BVH, "--map", path, "--out", tmp_path / "x.json")


@pytest.mark.parametrize("change, word", [(lambda n: 1_000_000_000 if n == 3 else n, "frame 1000000000 follows frame 2"),
                                          (lambda n: 2 if n == 3 else n, "frame 2 follows frame 2"),
                                          (lambda n: {3: 4, 4: 3}.get(n, n), "frame 4 follows frame 2")])
def test_amc_frame_numbers_that_jump_repeat_or_run_backwards(tmp_path, capsys, change, word):
    out = []
    for line in (FIXTURES / "02_01_60f.amc").read_text().splitlines():
        s = line.strip()
        out.append(str(change(int(s))) if s.isdigit() else line)
    path = tmp_path / "numbers.amc"
    path.write_text("\n".join(out) + "\n")
    err = _track(capsys, path, "--asf", FIXTURES / "02.asf", "--out", tmp_path / "x.json")
    assert "numbers.amc:" in err and word in err and "numbered one after another" in err
