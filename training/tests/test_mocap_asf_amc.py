"""ASF/AMC reader: hand-computed synthetic skeletons, the CMU subject 02 fixture, malformed files."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from manikin_train.mocap.asf_amc import CMU_FPS, AsfAmcError, read_amc, read_asf

FIXTURES = Path(__file__).parent / "fixtures" / "mocap"
CMU_ASF = FIXTURES / "02.asf"
CMU_AMC = FIXTURES / "02_01_60f.amc"

# Root order is permuted (rotations given Z, Y, X); bone a's axis frame is C = Rz90 and bone b's
# dof order is "rz ry". Hand-worked, with Rz90: x->y, y->-x; Ry90: z->x, x->-z; Rx90: y->z, z->-y.
SYNTH_ASF = """\
# synthetic skeleton for the tests
:version 1.10
:name synthetic
:units
  mass 1.0
  length 0.5
  angle deg
:documentation
  two bones, hand-computed poses
:root
   order TX TY TZ RZ RY RX
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
    dof rx
    limits (-180.0 180.0)
  end
  begin
     id 2
     name b
     direction 1 0 0
     length 1
     axis 0 0 0 XYZ
    dof rz ry
    limits (-180.0 180.0)
           (-180.0 180.0)
  end
:hierarchy
  begin
    root a
    a b
  end
"""

SYNTH_AMC = """\
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
a 90
b 90 0
2
root 1 2 3 0 0 0
a 0
b 90 90
3
root 0 0 0 90 0 90
a 0
b 0 0
"""

# joints at bone starts: a starts at the root, b at the end of a; b_end is b's end
EXPECTED = {
    # a: C Rx90 C^-1 = Ry90, end_a = (1,2,3) + Ry90 (2,0,0) = (1,2,1); b: M = Rz90,
    #    end_b = end_a + Ry90 Rz90 (1,0,0) = end_a + (0,1,0)
    0: {"root": (1, 2, 3), "a": (1, 2, 3), "b": (1, 2, 1), "b_end": (1, 3, 1)},
    # a: identity, end_a = (3,2,3); b: "rz ry" = (90, 90) -> M = Ry90 Rz90, M (1,0,0) = (0,1,0)
    1: {"root": (1, 2, 3), "a": (1, 2, 3), "b": (3, 2, 3), "b_end": (3, 3, 3)},
    # root: RZ 90, RY 0, RX 90 -> Rx90 Rz90; end_a = Rx90 Rz90 (2,0,0) = (0,0,2); end_b = (0,0,3)
    2: {"root": (0, 0, 0), "a": (0, 0, 0), "b": (0, 0, 2), "b_end": (0, 0, 3)},
}


def line_of(err: pytest.ExceptionInfo) -> int:
    m = re.match(r"^[^:]+:(\d+): ", str(err.value))
    assert m, f"no line number in {err.value}"
    return int(m.group(1))


def test_synthetic_skeleton_parse():
    s = read_asf(SYNTH_ASF)
    assert s.name == "synthetic"
    assert s.length == 0.5 and s.angle == "deg" and s.mass == 1.0
    assert s.unit_to_metres == pytest.approx(0.0254 / 0.5)
    assert s.root_order == ("tx", "ty", "tz", "rz", "ry", "rx")
    assert [b.name for b in s.bones] == ["a", "b"]
    assert s.parents.tolist() == [-1, 0]
    assert s.bones[1].dof == ("rz", "ry")
    assert s.bones[0].axis_order == "XYZ"
    np.testing.assert_array_equal(s.bones[0].axis, [0, 0, 90])


def test_synthetic_poses_by_hand():
    s = read_asf(SYNTH_ASF)
    m = read_amc(SYNTH_AMC, s, end_sites=True)
    assert m.skeleton.names == ("root", "a", "b", "b_end")
    assert m.skeleton.parents.tolist() == [-1, 0, 1, 2]
    np.testing.assert_allclose(m.skeleton.offsets, [[0, 0, 0], [0, 0, 0], [2, 0, 0], [1, 0, 0]])
    assert m.frames == 3 and m.fps == CMU_FPS and m.up == "y"
    assert m.unit_to_metres == pytest.approx(0.0508)
    for frame, joints in EXPECTED.items():
        for name, p in joints.items():
            np.testing.assert_allclose(
                m.positions[frame, m.skeleton.index(name)], p, atol=1e-12, err_msg=f"frame {frame} {name}"
            )
    # R_b in frame 0 = Ry90 Rz90: x -> (0,1,0), y -> Ry90 (-1,0,0) = (0,0,1), z -> (1,0,0)
    np.testing.assert_allclose(m.rotations[0, 2], np.column_stack([(0, 1, 0), (0, 0, 1), (1, 0, 0)]), atol=1e-12)
    # an end joint has its bone's rotation; the rest pose rotation is the identity
    np.testing.assert_array_equal(m.rotations[:, 3], m.rotations[:, 2])
    rest = read_amc("1\nroot 0 0 0 0 0 0\na 0\nb 0 0\n", s)
    np.testing.assert_allclose(rest.rotations[0], np.broadcast_to(np.eye(3), (3, 3, 3)), atol=1e-15)
    assert read_amc(SYNTH_AMC, s).skeleton.names == ("root", "a", "b")


def test_radians_give_the_same_pose():
    s_deg = read_asf(SYNTH_ASF)
    s_rad = read_asf(SYNTH_ASF.replace("angle deg", "angle rad").replace("axis 0 0 90 XYZ", f"axis 0 0 {np.pi / 2!r} XYZ"))
    assert s_rad.angle == "rad"
    h = np.pi / 2
    amc_rad = SYNTH_AMC.replace(":DEGREES", ":RADIANS").replace(" 90", f" {h!r}")
    ref = read_amc(SYNTH_AMC, s_deg).positions
    np.testing.assert_allclose(read_amc(amc_rad, s_rad).positions, ref, atol=1e-12)
    # the AMC header decides its own values' unit: degrees against a radian ASF
    np.testing.assert_allclose(read_amc(SYNTH_AMC, s_rad).positions, ref, atol=1e-12)
    # no header: the ASF's unit
    np.testing.assert_allclose(read_amc(amc_rad.replace(":RADIANS\n", ""), s_rad).positions, ref, atol=1e-12)


def test_length_and_translation_dofs():
    asf = """\
:units
  length 1.0
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     name s
     direction 0 1 0
     length 1
     axis 0 0 90 XYZ
    dof l tx
  end
:hierarchy
  begin
    root s
  end
"""
    s = read_asf(asf)
    m = read_amc("1\nroot 0 0 0 0 0 0\ns 0.5 2\n", s, end_sites=True)
    # length 1 + 0.5 along y, plus tx = 2 along the axis frame's x (C = Rz90: x -> y)
    np.testing.assert_allclose(m.positions[0, m.skeleton.index("s_end")], (0, 3.5, 0), atol=1e-12)
    assert m.unit_to_metres == pytest.approx(0.0254)


# --- CMU subject 02 fixture ------------------------------------------------------------------


@pytest.fixture(scope="module")
def cmu_skel():
    return read_asf(CMU_ASF)


@pytest.fixture(scope="module")
def cmu(cmu_skel):
    return read_amc(CMU_AMC, cmu_skel, end_sites=True)


def test_cmu_skeleton(cmu_skel):
    s = cmu_skel
    assert len(s.bones) == 30
    assert s.length == 0.45 and s.angle == "deg"
    assert s.unit_to_metres == pytest.approx(0.0254 / 0.45)
    assert s.root_order == ("tx", "ty", "tz", "rx", "ry", "rz")
    names = [b.name for b in s.bones]
    for i, p in enumerate(s.parents):
        assert p < i  # parents before children
    assert names[s.parents[names.index("lfemur")]] == "lhipjoint"
    assert s.parents[names.index("lowerback")] == -1
    assert s.bones[names.index("lfoot")].dof == ("rx", "rz")
    assert s.bones[names.index("lhipjoint")].dof == ()
    np.testing.assert_allclose(s.bones[names.index("lhumerus")].axis, [180, -30, -90])


def test_cmu_motion_basics(cmu, cmu_skel):
    m = cmu
    assert m.frames == 60
    assert m.fps == 120.0
    assert m.source == "02_01_60f.amc"
    assert m.skeleton.names[0] == "root"
    leaves = {"ltoes", "rtoes", "head", "lfingers", "lthumb", "rfingers", "rthumb"}
    assert set(m.skeleton.names[31:]) == {n + "_end" for n in leaves}
    r = m.rotations.reshape(-1, 3, 3)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)


def test_cmu_bone_lengths_constant_and_match_asf(cmu, cmu_skel):
    m, s = cmu, cmu_skel
    p, par = m.positions, m.skeleton.parents
    lengths = np.linalg.norm(p[:, 1:] - p[:, par[1:]], axis=-1)
    assert np.abs(lengths - lengths[0]).max() < 1e-9
    by_name = {b.name: b for b in s.bones}
    for j in range(1, len(par)):
        parent = m.skeleton.names[par[j]]
        # joint j sits at the end of its parent joint's bone (the root has no length)
        expected = 0.0 if parent == "root" else by_name[parent].length
        assert lengths[0, j - 1] == pytest.approx(expected, abs=1e-12), m.skeleton.names[j]


def test_cmu_stands_on_its_feet_y_up(cmu):
    m = cmu
    y = m.positions[..., 1] * m.unit_to_metres
    i = m.skeleton.index
    toe_tips = y[:, [i("ltoes_end"), i("rtoes_end")]].min(axis=1)
    assert toe_tips.min() > -0.05 and (toe_tips < 0.08).all()
    head, root, knee, ankle = y[:, i("head_end")], y[:, i("root")], y[:, i("ltibia")], y[:, i("lfoot")]
    assert ((head > 1.4) & (head < 1.8)).all()
    assert ((root > 0.8) & (root < 1.1)).all()
    assert (head > root).all() and (root > knee).all() and (knee > ankle).all()
    # walking: the root travels forward, mostly along +z, about half a metre in half a second
    travel = (m.positions[-1, 0] - m.positions[0, 0]) * m.unit_to_metres
    assert 0.3 < travel[2] < 1.0 and abs(travel[0]) < 0.2
    # left bones are on the figure's left (up x forward)
    fwd = m.positions[:, i("ltoes")] - m.positions[:, i("lfoot")] + m.positions[:, i("rtoes")] - m.positions[:, i("rfoot")]
    left = np.cross([0.0, 1.0, 0.0], fwd)
    assert (np.einsum("ti,ti->t", m.positions[:, i("lfemur")] - m.positions[:, i("rfemur")], left) > 0).all()
    assert (np.einsum("ti,ti->t", m.positions[:, i("lhumerus")] - m.positions[:, i("rhumerus")], left) > 0).all()


# --- malformed files ---------------------------------------------------------------------------


def amc_lines() -> list[str]:
    return CMU_AMC.read_text().replace("\r\n", "\n").split("\n")


def test_amc_unknown_bone(cmu_skel):
    lines = amc_lines()
    k = lines.index("ltibia 22.3977")
    lines[k] = "lshin 22.3977"
    with pytest.raises(AsfAmcError, match=r"unknown bone 'lshin'") as e:
        read_amc("\n".join(lines), cmu_skel)
    assert line_of(e) == k + 1


def test_amc_wrong_value_count(cmu_skel):
    lines = amc_lines()
    k = lines.index("ltibia 22.3977")
    lines[k] = "ltibia 22.3977 1.5"
    with pytest.raises(AsfAmcError, match=r"bone 'ltibia' has 1 dof \(rx\) in the ASF, but this line has 2 values") as e:
        read_amc("\n".join(lines), cmu_skel)
    assert line_of(e) == k + 1


def test_amc_missing_bone_and_order_errors(cmu_skel):
    lines = amc_lines()
    k = lines.index("2")  # frame 2's number
    drop = next(j for j in range(k, len(lines)) if lines[j].startswith("ltoes "))
    with pytest.raises(AsfAmcError, match=r"frame 2 lacks bones: ltoes") as e:
        read_amc("\n".join(lines[:drop] + lines[drop + 1 :]), cmu_skel)
    assert line_of(e) == k + 1
    with pytest.raises(AsfAmcError, match=r"before the first frame number"):
        read_amc(":DEGREES\nroot 0 0 0 0 0 0\n", cmu_skel)
    dup = lines[: k + 2] + [lines[k + 1]] + lines[k + 2 :]
    with pytest.raises(AsfAmcError, match=r"appears twice in frame 2") as e:
        read_amc("\n".join(dup), cmu_skel)
    assert line_of(e) == k + 3
    bad = lines.copy()
    bad[k + 1] = "root 1 2 x 4 5 6"
    with pytest.raises(AsfAmcError, match=r"values must be numbers") as e:
        read_amc("\n".join(bad), cmu_skel)
    assert line_of(e) == k + 2


@pytest.mark.parametrize(
    "old,new,pattern",
    [
        ("    a b\n", "    a c\n", r"hierarchy names unknown bone 'c'"),
        ("    dof rz ry\n", "    dof rz rq\n", r"dof must list distinct"),
        ("     axis 0 0 90 XYZ\n", "     axis 0 0 XYZ\n", r"axis needs three angles and an order"),
        ("     axis 0 0 90 XYZ\n", "     axis 0 0 90 XYY\n", r"permutation of XYZ"),
        ("  angle deg\n", "  angle grad\n", r"deg or rad"),
        ("     direction 1 0 0\n     length 1\n", "     direction 1 0\n     length 1\n", r"direction needs 3 numbers"),
        ("    a b\n", "    a b\n    root b\n", r"bone 'b' has two parents"),
    ],
)
def test_asf_malformed(old, new, pattern):
    assert old in SYNTH_ASF
    bad = SYNTH_ASF.replace(old, new, 1)
    with pytest.raises(AsfAmcError, match=pattern) as e:
        read_asf(bad)
    reported = bad.split("\n")[line_of(e) - 1]
    assert reported.split()[0] in new.split()[0] or reported.split()[0] in new


def test_asf_truncated():
    cut = SYNTH_ASF.split("     length 1\n")[0]  # inside bone b's block
    with pytest.raises(AsfAmcError, match=r"bone block has no 'end'") as e:
        read_asf(cut)
    assert cut.split("\n")[line_of(e) - 1].strip() == "begin"
    with pytest.raises(AsfAmcError, match=r"no ':hierarchy' section"):
        read_asf(SYNTH_ASF.split(":hierarchy")[0])
    with pytest.raises(AsfAmcError, match=r"not reachable from root"):
        read_asf(SYNTH_ASF.replace("    a b\n", ""))
