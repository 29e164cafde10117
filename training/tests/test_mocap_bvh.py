"""BVH reader: hand-computed synthetic poses, the Bandai fixture and malformed files."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from manikin_train.mocap.bvh import BvhError, guess_unit_to_metres, read_bvh

FIXTURES = Path(__file__).parent / "fixtures" / "mocap"
SYNTHETIC = FIXTURES / "synthetic_orders.bvh"
BANDAI = FIXTURES / "bandai_walk_normal_001_60f.bvh"

C30, S30 = np.cos(np.pi / 6), np.sin(np.pi / 6)


def at(m, frame: int, name: str) -> np.ndarray:
    return m.positions[frame, m.skeleton.index(name)]


# --- synthetic file (tests/fixtures/mocap/synthetic_orders.bvh) ----------------------------
# root: CHANNELS X/Y/Zposition Zrotation Yrotation Xrotation   -> R = Rz Ry Rx
# a (offset 0 10 0): Yrotation Xrotation Zrotation               -> R = Ry Rx Rz
# b (offset 5 0 0): Xposition Zrotation   (x of the offset replaced per frame)
#   End Site (0 3 0)
# c (offset 0 -2 0): no channels; End Site (1 0 0)
# Hand-worked, with Rz90: x->y, y->-x; Ry90: z->x, x->-z; Rx90: y->z, z->-y.
EXPECTED = {
    # frame 0: all zero; b's Xposition 0 replaces its offset x (5)
    0: {"root": (0, 0, 0), "a": (0, 10, 0), "b": (0, 10, 0), "c": (0, -2, 0), "b_end": (0, 13, 0), "c_end": (1, -2, 0)},
    # frame 1: root at (1,2,3), Rz90; a: Rx90; b: x = 7
    #   a = (1,2,3) + Rz90 (0,10,0) = (-9,2,3); b = a + Rz90 Rx90 (7,0,0) = a + (0,7,0)
    #   b_end = b + Rz90 Rx90 (0,3,0) = b + Rz90 (0,0,3) = b + (0,0,3); c = root + Rz90 (0,-2,0)
    1: {"root": (1, 2, 3), "a": (-9, 2, 3), "b": (-9, 9, 3), "c": (3, 2, 3), "b_end": (-9, 9, 6), "c_end": (3, 3, 3)},
    # frame 2: root Rz90 Ry90; a: Ry90 Rx90; b: x = 2, Rz90
    #   a = Rz90 Ry90 (0,10,0) = (-10,0,0); G_a = Rz90 Ry180 Rx90; b = a + G_a (2,0,0) = a + (0,-2,0)
    #   G_b = G_a Rz90: G_b (0,3,0) = (0,3,0); c = Rz90 Ry90 (0,-2,0) = (2,0,0); c_end = c + (0,0,-1)
    2: {"root": (0, 0, 0), "a": (-10, 0, 0), "b": (-10, -2, 0), "c": (2, 0, 0), "b_end": (-10, 1, 0), "c_end": (2, 0, -1)},
    # frame 3: root Rx30 (degrees, right-handed: y turns towards z); b: x = 5
    3: {
        "root": (0, 0, 0),
        "a": (0, 10 * C30, 10 * S30),
        "b": (5, 10 * C30, 10 * S30),
        "c": (0, -2 * C30, -2 * S30),
        "b_end": (5, 13 * C30, 13 * S30),
        "c_end": (1, -2 * C30, -2 * S30),
    },
}


def test_synthetic_positions_by_hand():
    m = read_bvh(SYNTHETIC, end_sites=True)
    assert m.skeleton.names == ("root", "a", "b", "b_end", "c", "c_end")
    assert m.frames == 4
    for frame, joints in EXPECTED.items():
        for name, p in joints.items():
            np.testing.assert_allclose(at(m, frame, name), p, atol=1e-12, err_msg=f"frame {frame} joint {name}")


def test_synthetic_rotations_by_hand():
    m = read_bvh(SYNTHETIC)
    gb = m.rotations[2, m.skeleton.index("b")]
    # G_b = Rz90 Ry180 Rx90 Rz90: columns are the images of x, y, z
    np.testing.assert_allclose(gb, np.column_stack([(0, 0, -1), (0, 1, 0), (1, 0, 0)]), atol=1e-12)
    # root frame 1 is Rz90
    np.testing.assert_allclose(m.rotations[1, 0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    # every rotation is orthonormal with determinant +1
    r = m.rotations.reshape(-1, 3, 3)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


def test_channel_order_is_intrinsic_in_file_order():
    # Same angles (X=0, Y=90, Z=90) under two channel orders.
    base = SYNTHETIC.read_text()
    zyx = read_bvh(base)
    xyz_text = base.replace("Zrotation Yrotation Xrotation", "Xrotation Yrotation Zrotation").replace(
        "0 0 0 90 90 0   90 90 0", "0 0 0 0 90 90   90 90 0"
    )
    xyz = read_bvh(xyz_text)
    # ZYX: Rz90 Ry90 (0,10,0) = (-10,0,0); XYZ: Ry90 Rz90 (0,10,0) = Ry90 (-10,0,0) = (0,0,10)
    np.testing.assert_allclose(at(zyx, 2, "a"), (-10, 0, 0), atol=1e-12)
    np.testing.assert_allclose(at(xyz, 2, "a"), (0, 0, 10), atol=1e-12)


def test_end_sites_dropped_by_default_and_skeleton():
    m = read_bvh(SYNTHETIC)
    assert m.skeleton.names == ("root", "a", "b", "c")
    assert m.skeleton.parents.tolist() == [-1, 0, 1, 0]
    np.testing.assert_array_equal(m.skeleton.offsets, [[0, 0, 0], [0, 10, 0], [5, 0, 0], [0, -2, 0]])
    full = read_bvh(SYNTHETIC, end_sites=True)
    assert full.skeleton.parents.tolist() == [-1, 0, 1, 2, 0, 4]
    # an end site carries its parent's rotation
    np.testing.assert_array_equal(full.rotations[:, 3], full.rotations[:, 2])


def test_fps_units_and_text_input():
    m = read_bvh(SYNTHETIC)
    assert m.fps == 24.0  # Frame Time 0.0416667
    assert m.unit_to_metres == 1.0  # hips (root, 2 children) 2 units above the lowest joint: metres
    assert m.up == "y"
    assert m.source == "synthetic_orders.bvh"
    assert read_bvh(SYNTHETIC, unit_to_metres=0.01).unit_to_metres == 0.01
    t = read_bvh(SYNTHETIC.read_text())
    np.testing.assert_array_equal(t.positions, m.positions)
    # scale every length by 50: hips 100 above the lowest joint -> centimetres
    big = SYNTHETIC.read_text().replace("OFFSET 0 -2 0", "OFFSET 0 -100 0")
    assert read_bvh(big).unit_to_metres == 0.01
    with pytest.raises(ValueError):
        read_bvh(SYNTHETIC, unit_to_metres=0.0)


def test_guess_unit_helper():
    pos = np.zeros((1, 3, 3))
    pos[0, 0, 1] = 0.95
    parents = np.array([-1, 0, 0])
    assert guess_unit_to_metres(pos, parents) == 1.0
    assert guess_unit_to_metres(pos * 100, parents) == 0.01
    z_up = pos[..., [0, 2, 1]]  # the same figure with z up
    assert guess_unit_to_metres(z_up, parents, up="z") == 1.0
    assert guess_unit_to_metres(z_up * 100, parents, up="z") == 0.01
    assert guess_unit_to_metres(z_up * 100, parents, up="y") == 1.0


def test_frame_time_not_snapped_when_not_integer():
    text = SYNTHETIC.read_text().replace("Frame Time: 0.0416667", "Frame Time: 0.0333667")
    assert abs(read_bvh(text).fps - 1 / 0.0333667) < 1e-9


# --- Bandai fixture --------------------------------------------------------------------------

BANDAI_NAMES = (
    "joint_Root", "Hips", "Spine", "Chest", "Neck", "Head",
    "Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L",
    "Shoulder_R", "UpperArm_R", "LowerArm_R", "Hand_R",
    "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L",
    "UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R",
)  # fmt: skip


@pytest.fixture(scope="module")
def bandai():
    return read_bvh(BANDAI)


def test_bandai_structure(bandai):
    m = bandai
    assert m.skeleton.names == BANDAI_NAMES
    assert len(m.skeleton.names) == 22
    assert m.fps == 30.0
    assert m.frames == 60
    assert m.unit_to_metres == 0.01
    assert m.up == "y"


def test_bandai_position_channels_replace_offsets(bandai):
    # Hips' OFFSET is (0.847027, 93.984, -452.225); its first-frame position channels win.
    first = [float(v) for v in BANDAI.read_text().split("Frame Time:")[1].split("\n")[1].split()]
    np.testing.assert_allclose(at(bandai, 0, "Hips"), first[6:9], atol=1e-12)
    np.testing.assert_allclose(at(bandai, 0, "joint_Root"), first[0:3], atol=1e-12)


def test_bandai_bone_lengths_constant(bandai):
    m = bandai
    p, par = m.positions, m.skeleton.parents
    bones = [j for j in range(len(par)) if par[j] >= 0 and m.skeleton.names[j] != "Hips"]  # Hips moves under joint_Root
    lengths = np.linalg.norm(p[:, bones] - p[:, par[bones]], axis=-1)
    assert np.abs(lengths - lengths[0]).max() < 1e-9
    assert lengths.min() > 1.0  # no zero-length bones: every joint has its own place


def test_bandai_stands_on_its_feet(bandai):
    m = bandai
    y = m.positions[..., 1] * m.unit_to_metres
    feet = [m.skeleton.index(n) for n in ("Toes_L", "Toes_R", "Foot_L", "Foot_R")]
    lowest = y[:, feet].min(axis=1)
    assert (lowest > 0.0).all() and (lowest < 0.15).all()  # a foot near the floor in every frame
    hips = y[:, m.skeleton.index("Hips")]
    head = y[:, m.skeleton.index("Head")]
    assert ((hips > 0.8) & (hips < 1.1)).all()
    assert ((head > 1.3) & (head < 1.8)).all()
    # left joints are on the figure's left: up x forward, forward from the feet
    i = m.skeleton.index
    fwd = m.positions[:, i("Toes_L")] - m.positions[:, i("Foot_L")] + m.positions[:, i("Toes_R")] - m.positions[:, i("Foot_R")]
    left = np.cross([0.0, 1.0, 0.0], fwd)
    side = np.einsum("ti,ti->t", m.positions[:, i("UpperLeg_L")] - m.positions[:, i("UpperLeg_R")], left)
    assert (side > 0).all()


# --- malformed files ---------------------------------------------------------------------------


def line_of(err: pytest.ExceptionInfo) -> int:
    m = re.match(r"^[^:]+:(\d+): ", str(err.value))
    assert m, f"no line number in {err.value}"
    return int(m.group(1))


def test_truncated_hierarchy():
    lines = SYNTHETIC.read_text().split("\n")
    cut = "\n".join(lines[:12]) + "\n"  # stops inside JOINT b
    with pytest.raises(BvhError, match="truncated") as e:
        read_bvh(cut)
    assert "JOINT b" in str(e.value) or "JOINT" in str(e.value)
    assert line_of(e) == 12


def test_missing_brace_before_motion():
    text = SYNTHETIC.read_text().replace("MOTION", "", 1)
    with pytest.raises(BvhError, match="MOTION|truncated"):
        read_bvh(text)
    text = SYNTHETIC.read_text()
    lines = text.split("\n")
    del lines[lines.index("}")]  # the root's closing brace
    with pytest.raises(BvhError, match="truncated") as e:
        read_bvh("\n".join(lines))
    assert "ROOT" in str(e.value) or "JOINT root" in str(e.value)


def test_wrong_channel_count_in_frame_line():
    lines = SYNTHETIC.read_text().split("\n")
    k = lines.index("1 2 3 90 0 0   0 90 0   7 0")
    lines[k] = "1 2 3 90 0 0   0 90 0   7"
    with pytest.raises(BvhError, match=r"has 10 values, expected 11") as e:
        read_bvh("\n".join(lines))
    assert line_of(e) == k + 1


def test_frame_count_mismatch():
    text = SYNTHETIC.read_text().replace("Frames: 4", "Frames: 5")
    with pytest.raises(BvhError, match=r"'Frames: 5' but the file has 4 frame lines") as e:
        read_bvh(text)
    assert line_of(e) == text.split("\n").index("Frames: 5") + 1


def test_not_a_number():
    lines = SYNTHETIC.read_text().split("\n")
    k = lines.index("0 0 0 0 0 30   0 0 0   5 0")
    lines[k] = "0 0 0 0 0 30   0 abc 0   5 0"
    with pytest.raises(BvhError, match="'abc' is not a number") as e:
        read_bvh("\n".join(lines))
    assert line_of(e) == k + 1


@pytest.mark.parametrize(
    "old,new,pattern",
    [
        ("CHANNELS 2 Xposition Zrotation", "CHANNELS 2 Xposition Wrotation", "unknown channel 'Wrotation'"),
        ("CHANNELS 2 Xposition Zrotation", "CHANNELS 3 Xposition Zrotation", "fewer channel names"),
        ("CHANNELS 2 Xposition Zrotation", "CHANNELS 1 Xposition Zrotation", "more channel names"),
        ("CHANNELS 2 Xposition Zrotation", "CHANNELS 2 Zrotation Zrotation", "listed twice"),
        ("OFFSET 5 0 0", "OFFSET 5 0", "OFFSET needs 3 numbers"),
        ("JOINT c", "JOINT a", "used twice"),
        ("HIERARCHY", "HIERARCHIE", "starts with HIERARCHY"),
        ("Frame Time: 0.0416667", "Frame Time: 0", "frame time must be a positive"),
        ("Frames: 4", "Frames: four", "whole number"),
    ],
)
def test_malformed_headers(old, new, pattern):
    text = SYNTHETIC.read_text()
    assert old in text
    bad = text.replace(old, new, 1)
    with pytest.raises(BvhError, match=pattern) as e:
        read_bvh(bad)
    # the reported line is the one holding the offending statement
    assert new.split()[0] in bad.split("\n")[line_of(e) - 1]


def test_no_motion_section():
    text = SYNTHETIC.read_text().split("MOTION")[0]
    with pytest.raises(BvhError, match="no MOTION section"):
        read_bvh(text)


def test_crlf_and_braces_on_the_joint_line():
    text = SYNTHETIC.read_text()
    compact = text.replace("ROOT root\n{", "ROOT root {").replace("JOINT a\n\t{", "JOINT a {").replace("\n", "\r\n")
    assert "JOINT a {" in compact
    np.testing.assert_array_equal(read_bvh(compact).positions, read_bvh(text).positions)
