"""Joint maps: presets against the fixtures and synthetic hierarchies, the interpolated-spine
rule, user JSON maps and their errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from manikin_train.body import JOINT_NAMES, PARENTS
from manikin_train.mocap.asf_amc import read_amc, read_asf
from manikin_train.mocap.bvh import read_bvh
from manikin_train.mocap.joint_maps import (
    PRESETS,
    Between,
    JointMap,
    JointMapError,
    apply_joint_map,
    load_joint_map,
)

FIXTURES = Path(__file__).parent / "fixtures" / "mocap"


@pytest.fixture(scope="module")
def bandai():
    return read_bvh(FIXTURES / "bandai_walk_normal_001_60f.bvh")


@pytest.fixture(scope="module")
def cmu():
    return read_amc(FIXTURES / "02_01_60f.amc", read_asf(FIXTURES / "02.asf"))


def synthetic_bvh(tree: list[tuple[str, str | None, tuple[float, float, float]]], frames: int = 3, seed: int = 0) -> str:
    """BVH text for (name, parent, offset) rows (parents first), random rotations per frame."""
    kids: dict[str | None, list[int]] = {}
    for k, (_, parent, _) in enumerate(tree):
        kids.setdefault(parent, []).append(k)
    out = ["HIERARCHY"]
    ncols = 0

    def emit(k: int, depth: int) -> None:
        nonlocal ncols
        name, parent, off = tree[k]
        pad = "  " * depth
        out.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        out.append(pad + "{")
        out.append(f"{pad}  OFFSET {off[0]} {off[1]} {off[2]}")
        if parent is None:
            out.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
            ncols += 6
        else:
            out.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
            ncols += 3
        for c in kids.get(name, []):
            emit(c, depth + 1)
        if name not in kids:
            out.append(f"{pad}  End Site")
            out.append(pad + "  {")
            out.append(f"{pad}    OFFSET 0 1 0")
            out.append(pad + "  }")
        out.append(pad + "}")

    emit(kids[None][0], 0)
    rng = np.random.default_rng(seed)
    out += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    for _ in range(frames):
        v = rng.uniform(-30, 30, ncols)
        v[:3] = (0, 90, 0)
        out.append(" ".join(f"{x:.6f}" for x in v))
    return "\n".join(out) + "\n"


def cmu_bvh_tree() -> list:
    t = [("Hips", None, (0, 90, 0))]
    for side, s, name in (("L", 1, "Left"), ("R", -1, "Right")):
        t += [
            (f"{side}HipJoint", "Hips", (0, 0, 0)),
            (f"{name}UpLeg", f"{side}HipJoint", (s * 9, -5, 0)),
            (f"{name}Leg", f"{name}UpLeg", (0, -42, 0)),
            (f"{name}Foot", f"{name}Leg", (0, -41, 0)),
            (f"{name}ToeBase", f"{name}Foot", (0, -5, 12)),
        ]
    t += [
        ("LowerBack", "Hips", (0, 0, 0)),
        ("Spine", "LowerBack", (0, 11, 0)),
        ("Spine1", "Spine", (0, 11, 0)),
        ("Neck", "Spine1", (0, 11, 0)),
        ("Neck1", "Neck", (0, 9, 0)),
        ("Head", "Neck1", (0, 9, 0)),
    ]
    for side, s, name in (("L", 1, "Left"), ("R", -1, "Right")):
        t += [
            (f"{name}Shoulder", "Spine1", (0, 11, 0)),
            (f"{name}Arm", f"{name}Shoulder", (s * 18, 2, 0)),
            (f"{name}ForeArm", f"{name}Arm", (s * 27, 0, 0)),
            (f"{name}Hand", f"{name}ForeArm", (s * 19, 0, 0)),
            (f"{name}FingerBase", f"{name}Hand", (s * 9, 0, 0)),
            (f"{name}HandIndex1", f"{name}FingerBase", (s * 3, 0, 0)),
            (f"{side}Thumb", f"{name}Hand", (s * 3, 0, 3)),
        ]
    return t


def mixamo_tree(prefix: str = "mixamorig:") -> list:
    p = prefix
    t = [
        (p + "Hips", None, (0, 100, 0)),
        (p + "Spine", p + "Hips", (0, 10, 0)),
        (p + "Spine1", p + "Spine", (0, 12, 0)),
        (p + "Spine2", p + "Spine1", (0, 14, 0)),
        (p + "Neck", p + "Spine2", (0, 15, 0)),
        (p + "Head", p + "Neck", (0, 10, 0)),
        (p + "HeadTop_End", p + "Head", (0, 18, 0)),
    ]
    for s, name in ((1, "Left"), (-1, "Right")):
        t += [
            (f"{p}{name}Shoulder", p + "Spine2", (s * 6, 12, 0)),
            (f"{p}{name}Arm", f"{p}{name}Shoulder", (s * 12, 0, 0)),
            (f"{p}{name}ForeArm", f"{p}{name}Arm", (s * 27, 0, 0)),
            (f"{p}{name}Hand", f"{p}{name}ForeArm", (s * 25, 0, 0)),
            (f"{p}{name}UpLeg", p + "Hips", (s * 9, -6, 0)),
            (f"{p}{name}Leg", f"{p}{name}UpLeg", (0, -42, 0)),
            (f"{p}{name}Foot", f"{p}{name}Leg", (0, -41, 0)),
            (f"{p}{name}ToeBase", f"{p}{name}Foot", (0, -6, 12)),
            (f"{p}{name}Toe_End", f"{p}{name}ToeBase", (0, 0, 5)),
        ]
    return t


def exact_names(jm: JointMap) -> list[str]:
    return jm.source_joints()


def check_smpl_bones_nonzero(pos: np.ndarray) -> None:
    """No SMPL joint coincides with its SMPL parent (a mapping that collapses a bone is wrong)."""
    for j, p in enumerate(PARENTS):
        if p >= 0:
            d = np.linalg.norm(pos[:, j] - pos[:, p], axis=-1)
            assert (d > 1e-6).all(), f"{JOINT_NAMES[j]} coincides with {JOINT_NAMES[p]}"
    for j, name in enumerate(JOINT_NAMES):  # left and right joints apart (a side axis exists)
        if name.startswith("left_"):
            k = JOINT_NAMES.index("right_" + name[5:])
            assert (np.linalg.norm(pos[:, j] - pos[:, k], axis=-1) > 1e-6).all(), name


def check_left_is_left(pos: np.ndarray) -> None:
    i = JOINT_NAMES.index
    fwd = pos[:, i("left_foot")] - pos[:, i("left_ankle")] + pos[:, i("right_foot")] - pos[:, i("right_ankle")]
    left = np.cross([0.0, 1.0, 0.0], fwd)
    for a in ("hip", "shoulder"):
        side = np.einsum("ti,ti->t", pos[:, i("left_" + a)] - pos[:, i("right_" + a)], left)
        assert (side > 0).all(), a


def test_presets_complete_and_round_trip():
    assert set(PRESETS) == {"bandai", "cmu-asf", "cmu-bvh", "cmu-daz", "cmu-asf-bvh", "hdm05", "mixamo"}
    for name, jm in PRESETS.items():
        assert len(jm.sources) == 22
        assert load_joint_map(name) is jm
        again = JointMap.from_dict(json.loads(json.dumps(jm.to_json())), name)
        assert again.sources == jm.sources
        assert again.right_side_roll == jm.right_side_roll
        assert (again.torso_neutral is None) == (jm.torso_neutral is None)
        if jm.torso_neutral:
            for k, q in jm.torso_neutral.items():
                assert np.allclose(again.torso_neutral[k], q)


def test_bandai_preset_fits_fixture(bandai):
    names = set(bandai.skeleton.names)
    for n in exact_names(PRESETS["bandai"]):
        assert n in names, n
    pos, rot = apply_joint_map(bandai, "bandai")
    assert pos.shape == (60, 22, 3) and rot.shape == (60, 22, 3, 3)
    i = bandai.skeleton.index
    np.testing.assert_array_equal(pos[:, 0], bandai.positions[:, i("Hips")])
    np.testing.assert_array_equal(rot[:, JOINT_NAMES.index("left_knee")], bandai.rotations[:, i("LowerLeg_L")])
    check_smpl_bones_nonzero(pos)
    check_left_is_left(pos)


def test_cmu_asf_preset_fits_fixture(cmu):
    names = set(cmu.skeleton.names)
    for n in exact_names(PRESETS["cmu-asf"]):
        assert n in names, n
    pos, rot = apply_joint_map(cmu, "cmu-asf")
    i = cmu.skeleton.index
    # left_hip = the end of lhipjoint = the start of lfemur, with the thigh's rotation
    np.testing.assert_array_equal(pos[:, JOINT_NAMES.index("left_hip")], cmu.positions[:, i("lfemur")])
    np.testing.assert_array_equal(rot[:, JOINT_NAMES.index("left_hip")], cmu.rotations[:, i("lfemur")])
    check_smpl_bones_nonzero(pos)
    check_left_is_left(pos)


def test_cmu_bvh_preset_on_synthetic_hierarchy():
    m = read_bvh(synthetic_bvh(cmu_bvh_tree()))
    for n in exact_names(PRESETS["cmu-bvh"]):
        assert n in m.skeleton.names, n
    pos, _ = apply_joint_map(m, "cmu-bvh")
    check_smpl_bones_nonzero(pos)
    i = m.skeleton.index
    np.testing.assert_allclose(
        pos[:, JOINT_NAMES.index("spine1")], 0.5 * (m.positions[:, i("LowerBack")] + m.positions[:, i("Spine")])
    )


@pytest.mark.parametrize("prefix", ["mixamorig:", "mixamorig1:", ""])
def test_mixamo_preset_on_synthetic_hierarchy(prefix):
    m = read_bvh(synthetic_bvh(mixamo_tree(prefix)))
    if prefix == "mixamorig:":
        for n in exact_names(PRESETS["mixamo"]):
            assert n in m.skeleton.names, n
    pos, rot = apply_joint_map(m, "mixamo")
    i = m.skeleton.index
    np.testing.assert_array_equal(pos[:, JOINT_NAMES.index("spine3")], m.positions[:, i(prefix + "Spine2")])
    np.testing.assert_array_equal(rot[:, JOINT_NAMES.index("left_wrist")], m.rotations[:, i(prefix + "LeftHand")])
    check_smpl_bones_nonzero(pos)


def test_interpolated_spine_rule(bandai):
    pos, rot = apply_joint_map(bandai, "bandai")
    i = bandai.skeleton.index
    hips, spine = bandai.positions[:, i("Hips")], bandai.positions[:, i("Spine")]
    s1 = JOINT_NAMES.index("spine1")
    assert PRESETS["bandai"]["spine1"] == Between("Hips", "Spine", 0.5)
    np.testing.assert_allclose(pos[:, s1], 0.5 * hips + 0.5 * spine, atol=1e-12)
    np.testing.assert_array_equal(rot[:, s1], bandai.rotations[:, i("Hips")])
    # the interpolated joint is rigid in A's frame: constant local offset over all frames
    local = np.einsum("tji,tj->ti", bandai.rotations[:, i("Hips")], pos[:, s1] - hips)
    assert np.abs(local - local[0]).max() < 1e-9
    # another t through a user map
    entries = PRESETS["bandai"].to_json()
    entries["spine1"] = {"between": ["Hips", "Spine"], "t": 0.25}
    p2, _ = apply_joint_map(bandai, JointMap.from_dict(entries))
    np.testing.assert_allclose(p2[:, s1], 0.75 * hips + 0.25 * spine, atol=1e-12)


def test_user_json_map(tmp_path, bandai):
    entries = PRESETS["bandai"].to_json()
    entries["_comment"] = "Bandai with the default t"
    entries["spine1"] = {"between": ["Hips", "Spine"]}
    path = tmp_path / "my_map.json"
    path.write_text(json.dumps(entries, indent=2))
    jm = load_joint_map(path)
    assert jm.name == "my_map.json"
    assert jm["spine1"] == Between("Hips", "Spine", 0.5)
    assert jm["pelvis"] == "Hips"
    a, _ = apply_joint_map(bandai, path)
    b, _ = apply_joint_map(bandai, "bandai")
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "change,pattern",
    [
        ({"pelvis": None}, r"no entry for SMPL joint\(s\) pelvis"),
        ({"belly": "Spine"}, r"unknown SMPL joint\(s\) 'belly'"),
        ({"spine1": {"between": ["Hips"], "t": 0.5}}, r"spine1: expected \{\"between\""),
        ({"spine1": {"between": ["Hips", "Spine"], "t": 1.5}}, r"t must be in \[0, 1\]"),
        ({"spine1": {"between": ["Hips", "Spine"], "t": "half"}}, r"t must be a number"),
        ({"spine1": {"between": ["Hips", "Hips"]}}, r"two different joints"),
        ({"neck": 3}, r"neck: expected a source joint name"),
    ],
)
def test_user_json_map_errors(tmp_path, change, pattern):
    entries = PRESETS["bandai"].to_json()
    for k, v in change.items():
        if v is None:
            del entries[k]
        else:
            entries[k] = v
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(entries))
    with pytest.raises(JointMapError, match=pattern):
        load_joint_map(path)


def test_invalid_json_and_unknown_preset(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n  "pelvis": "Hips",\n  oops\n}')
    with pytest.raises(JointMapError, match=r"broken.json: line 3: not valid JSON"):
        load_joint_map(path)
    with pytest.raises(JointMapError, match=r"no joint map preset named 'bandia'.*presets: bandai, cmu-asf"):
        load_joint_map("bandia")


def test_missing_joints_are_all_named(bandai, cmu):
    with pytest.raises(JointMapError) as e:
        apply_joint_map(bandai, "cmu-asf")
    msg = str(e.value)
    assert "'lfemur' (for left_hip)" in msg and "'thorax' (for spine3)" in msg and "'lowerback' (for spine1)" in msg
    assert "bandai_walk_normal_001_60f.bvh" in msg and "the source has: joint_Root, Hips" in msg
    with pytest.raises(JointMapError, match=r"'Hips' \(for pelvis\)"):
        apply_joint_map(cmu, "bandai")


def test_namespace_fallback_needs_a_unique_match():
    tree = mixamo_tree("a:") + [("b:Hips", "a:Hips", (0, 1, 0))]
    m = read_bvh(synthetic_bvh(tree))
    with pytest.raises(JointMapError, match=r"'mixamorig:Hips' \(for pelvis\)"):
        apply_joint_map(m, "mixamo")
