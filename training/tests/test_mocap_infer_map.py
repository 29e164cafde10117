"""The joint map read off a skeleton's names and hierarchy (mocap/infer_map.py): it gives the
presets' own choices on the preset rigs, and the same tracks for those rigs renamed as other
rigs name their joints (SMPL, Unreal, Xsens-like, Blender's). tests/vectors/bvh-joint-maps.json
holds the skeletons and maps that the TypeScript importer's rule (src/avatar/bvh-infer-map.ts)
is checked against; regenerate it with `python tests/test_mocap_infer_map.py` (from training/)
after changing the rule on purpose."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from manikin_train.dataset import clip_to_track, load_clip
from manikin_train.mocap.bvh import read_bvh
from manikin_train.mocap.infer_map import INFERRED, infer_joint_map, name_words
from manikin_train.mocap.joint_maps import PRESETS, Between, JointMapError

FIXTURES = Path(__file__).parent / "fixtures" / "mocap"
BANDAI = FIXTURES / "bandai_walk_normal_001_60f.bvh"
MB = FIXTURES / "cmu_mb_08_01_60f.bvh"
DAZ = FIXTURES / "cmu_daz_10_04_60f.bvh"


def _sided(left: dict[str, str], right_of) -> dict[str, str]:
    return {**left, **{right_of(k): right_of(v) for k, v in left.items() if right_of(k) != k}}


# Other rigs' names for the fixtures' joints (the skeletons stay the fixtures').
SMPL_ON_BANDAI = _sided({"Hips": "Pelvis", "Spine": "Spine2", "Chest": "Spine3", "Shoulder_L": "L_Collar", "UpperArm_L": "L_Shoulder", "LowerArm_L": "L_Elbow",
                         "Hand_L": "L_Wrist", "UpperLeg_L": "L_Hip", "LowerLeg_L": "L_Knee", "Foot_L": "L_Ankle", "Toes_L": "L_Foot"},
                        lambda s: s.replace("_L", "_R").replace("L_", "R_"))
UNREAL_ON_DAZ = _sided({"hip": "pelvis", "abdomen": "spine_01", "chest": "spine_02", "neck": "neck_01", "lCollar": "clavicle_l", "lShldr": "upperarm_l",
                        "lForeArm": "lowerarm_l", "lHand": "hand_l", "lButtock": "buttock_l", "lThigh": "thigh_l", "lShin": "calf_l", "lFoot": "foot_l"},
                       lambda s: s.replace("_l", "_r") if s.endswith("_l") else ("r" + s[1:] if s.startswith("l") and s[1:2].isupper() else s))
XSENS_ON_MB = _sided({"Hips": "Pelvis", "LowerBack": "L5", "Spine": "L3", "Spine1": "T8", "LHipJoint": "LeftPelvisSide", "LeftUpLeg": "LeftUpperLeg",
                      "LeftLeg": "LeftLowerLeg", "LeftToeBase": "LeftToe", "LeftArm": "LeftUpperArm"},
                     lambda s: s.replace("Left", "Right"))
BLENDER_ON_MB = _sided({"Hips": "hips", "LowerBack": "spine", "Spine": "spine.001", "Spine1": "chest", "Neck": "neck", "Neck1": "neck.001", "Head": "head",
                        "LHipJoint": "pelvis.L", "LeftUpLeg": "thigh.L", "LeftLeg": "shin.L", "LeftFoot": "foot.L", "LeftToeBase": "toe.L",
                        "LeftShoulder": "shoulder.L", "LeftArm": "upper_arm.L", "LeftForeArm": "forearm.L", "LeftHand": "hand.L"},
                       lambda s: s.replace(".L", ".R"))
# OptiTrack Motive's names (`Skeleton_` before every joint, `LUArm`, `LFArm`, `LThigh`, `LShin`).
MOTIVE_ON_MB = {k: "Skeleton_" + v for k, v in _sided(
    {"Hips": "Hip", "LowerBack": "Ab", "Spine": "Ab2", "Spine1": "Chest", "Neck": "Neck", "Neck1": "Neck2", "Head": "Head", "LHipJoint": "LHipJoint",
     "LeftUpLeg": "LThigh", "LeftLeg": "LShin", "LeftFoot": "LFoot", "LeftToeBase": "LToe", "LeftShoulder": "LShoulder", "LeftArm": "LUArm",
     "LeftForeArm": "LFArm", "LeftHand": "LHand", "LeftFingerBase": "LFingerBase", "LeftHandIndex1": "LIndex1", "LThumb": "LThumb"},
    lambda s: s.replace("Left", "Right").replace("LHip", "RHip").replace("LThumb", "RThumb") if s.startswith(("Left", "LHip", "LThumb"))
    else ("R" + s[1:] if s.startswith("L") and s[1:2].isupper() else s)).items()}
# Blender's renames of the left thumb and fingers, so that no name says "Right" on the left.
BLENDER_ON_MB |= {"LThumb": "thumb.L", "RThumb": "thumb.R", "LeftFingerBase": "palm.L", "RightFingerBase": "palm.R", "LeftHandIndex1": "index.L", "RightHandIndex1": "index.R"}


def _renamed_text(path: Path, names: dict[str, str]) -> str:
    return re.sub(r"(?m)^(\s*(?:ROOT|JOINT)\s+)(\S+)", lambda m: m.group(1) + names.get(m.group(2), m.group(2)), path.read_text())


def _renamed(path: Path, names: dict[str, str], tmp_path: Path) -> Path:
    out = tmp_path / f"renamed-{path.name}"
    out.write_text(_renamed_text(path, names))
    return out


def _entries(jm) -> dict:
    return {k: v for k, v in jm.to_json().items() if not k.startswith("_")}


def _rename_entries(doc: dict, names: dict[str, str]) -> dict:
    def one(n: str) -> str:  # an End Site is named after its (renamed) parent
        return names[n[:-4]] + "_end" if n.endswith("_end") and n[:-4] in names else names.get(n, n)

    return {k: ({"between": [one(a) for a in v["between"]], "t": v["t"]} if isinstance(v, dict) else one(v)) for k, v in doc.items()}


def test_name_words_split_the_common_conventions():
    assert name_words("mixamorig:LeftUpLeg") == ["left", "up", "leg"]
    assert name_words("LHipJoint") == ["l", "hip", "joint"]
    assert name_words("lThigh") == ["l", "thigh"]
    assert name_words("upper_arm.L") == ["upper", "arm", "l"]
    assert name_words("Bip01 R Forearm") == ["bip", "01", "r", "forearm"]
    assert name_words("Skeleton_LFArm") == ["skeleton", "lf", "arm"]  # its side letter is split off by the role rule


@pytest.mark.parametrize("path,preset", [(BANDAI, "bandai"), (MB, "cmu-bvh"), (DAZ, "cmu-daz")])
def test_inferred_map_is_the_presets_own_choice(path, preset):
    jm = infer_joint_map(read_bvh(path, end_sites=True).skeleton, path.name)
    assert jm.name == INFERRED
    assert jm.right_side_roll is None and jm.torso_neutral is None  # measured per clip, as for a user map
    assert _entries(jm) == _entries(PRESETS[preset])


@pytest.mark.parametrize("path,preset,names", [(BANDAI, "bandai", SMPL_ON_BANDAI), (DAZ, "cmu-daz", UNREAL_ON_DAZ), (MB, "cmu-bvh", XSENS_ON_MB), (MB, "cmu-bvh", BLENDER_ON_MB),
                                              (MB, "cmu-bvh", MOTIVE_ON_MB)],
                         ids=["smpl", "unreal", "xsens", "blender", "motive"])
def test_renamed_rigs_convert_without_a_map_as_their_preset_does(tmp_path, path, preset, names):
    renamed = _renamed(path, names, tmp_path)
    jm = infer_joint_map(read_bvh(renamed, end_sites=True).skeleton, renamed.name)
    assert _entries(jm) == _rename_entries(_entries(PRESETS[preset]), names)
    # The track: the same as the original file's through the preset's joints as a user map
    # (no constants, so both measure them from the clip).
    user_map = tmp_path / "map.json"
    user_map.write_text(json.dumps(_entries(PRESETS[preset])))
    ref, _ = load_clip(path, joint_map=str(user_map))
    got, report = load_clip(renamed)
    assert report.calibration["joint_map"] == INFERRED
    assert report.calibration["inferred_map"] == _entries(jm)
    assert set(report.calibration["measured"]) == {"right_side_roll", "torso_neutral"}
    a, b = clip_to_track(ref, ("unknown", "")), clip_to_track(got, ("unknown", ""))
    for k in ("head", "left", "right"):
        np.testing.assert_allclose(b[k]["positions"], a[k]["positions"], atol=1e-9)
        np.testing.assert_allclose(b[k]["rotations"], a[k]["rotations"], atol=1e-9)
    np.testing.assert_allclose(b["groundTruth"]["positions"], a["groundTruth"]["positions"], atol=1e-9)


def test_a_skeleton_without_sides_or_knees_is_refused_with_what_was_found(tmp_path):
    # Sides dropped from the knees' names: no knee can be told left or right.
    names = {"LowerLeg_L": "LowerLegA", "LowerLeg_R": "LowerLegB"}
    renamed = _renamed(BANDAI, names, tmp_path)
    with pytest.raises(JointMapError, match=r"no joint map preset fits.*none could be read off its names and hierarchy: expected one left knee joint.*found none.*--map"):
        load_clip(renamed)
    # Two joints claim the left elbow.
    renamed = _renamed(BANDAI, {"Hand_L": "L_Elbow"}, tmp_path)
    with pytest.raises(JointMapError, match=r"expected one left elbow joint .*found LowerArm_L, L_Elbow"):
        load_clip(renamed)


def _skeleton(joints: list[tuple[str, str | None, tuple]]):
    """A Skeleton from (name, parent name, offset) rows, parents first."""
    from manikin_train.mocap.motion import Skeleton

    names = [j[0] for j in joints]
    return Skeleton(names=tuple(names), parents=np.array([names.index(j[1]) if j[1] else -1 for j in joints]), offsets=np.array([j[2] for j in joints], float))


def _no_clavicles() -> list:
    """Pelvis -> chest directly, arms straight on the chest, no toes but End Sites."""
    joints = [("Pelvis", None, (0, 95, 0)), ("Chest", "Pelvis", (0, 40, 0)), ("Neck", "Chest", (0, 12, 0)), ("Head", "Neck", (0, 10, 0))]
    for side, x in (("Left", 1), ("Right", -1)):
        joints += [(f"{side}UpperArm", "Chest", (x * 18, 8, 0)), (f"{side}ForeArm", f"{side}UpperArm", (x * 28, 0, 0)), (f"{side}Hand", f"{side}ForeArm", (x * 25, 0, 0))]
        joints += [(f"{side}Thigh", "Pelvis", (x * 9, -5, 0)), (f"{side}Knee", f"{side}Thigh", (0, -42, 0)), (f"{side}Ankle", f"{side}Knee", (0, -42, 0)),
                   (f"{side}Ankle_end", f"{side}Ankle", (0, -6, 12))]
    return joints


def _ue4_mannequin() -> list:
    """Unreal's UE4 mannequin: a root on the floor, twist bones beside the limbs' bones, IK bones
    under the root, fingers, three spine joints (offsets roughly the mannequin's, in cm)."""
    joints = [("root", None, (0, 0, 0)), ("pelvis", "root", (0, 97, 0)), ("spine_01", "pelvis", (0, 11, 1)), ("spine_02", "spine_01", (0, 19, 0)),
              ("spine_03", "spine_02", (0, 16, 0)), ("neck_01", "spine_03", (0, 17, 2)), ("head", "neck_01", (0, 10, 1)),
              ("ik_foot_root", "root", (0, 0, 0)), ("ik_hand_root", "root", (0, 0, 0)), ("ik_hand_gun", "ik_hand_root", (50, 130, 20))]
    for sd, x in (("l", 1), ("r", -1)):
        joints += [(f"clavicle_{sd}", "spine_03", (x * 4, 14, 4)), (f"upperarm_{sd}", f"clavicle_{sd}", (x * 15, 0, 0)), (f"lowerarm_{sd}", f"upperarm_{sd}", (x * 30, 0, 0)),
                   (f"upperarm_twist_01_{sd}", f"upperarm_{sd}", (x * 15, 0, 0)), (f"hand_{sd}", f"lowerarm_{sd}", (x * 26, 0, 0)),
                   (f"lowerarm_twist_01_{sd}", f"lowerarm_{sd}", (x * 13, 0, 0)), (f"index_01_{sd}", f"hand_{sd}", (x * 10, 0, 2)), (f"thumb_01_{sd}", f"hand_{sd}", (x * 3, 0, 3)),
                   (f"thigh_{sd}", "pelvis", (x * 9, -2, 0)), (f"calf_{sd}", f"thigh_{sd}", (0, -43, 0)), (f"thigh_twist_01_{sd}", f"thigh_{sd}", (0, -20, 0)),
                   (f"foot_{sd}", f"calf_{sd}", (0, -41, 0)), (f"calf_twist_01_{sd}", f"calf_{sd}", (0, -20, 0)), (f"ball_{sd}", f"foot_{sd}", (0, -8, 13)),
                   (f"ik_foot_{sd}", "ik_foot_root", (x * 17, 8, 5)), (f"ik_hand_{sd}", "ik_hand_gun", (x * 30, 0, 0))]
    return joints


def test_ue4_mannequin_twist_and_ik_bones_are_passed_over():
    jm = infer_joint_map(_skeleton(_ue4_mannequin()))
    assert [jm[k] for k in ("pelvis", "spine1", "spine2", "spine3", "neck", "head")] == ["pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head"]
    assert [jm[k] for k in ("left_collar", "left_shoulder", "left_elbow", "left_wrist")] == ["clavicle_l", "upperarm_l", "lowerarm_l", "hand_l"]
    assert [jm[k] for k in ("right_hip", "right_knee", "right_ankle", "right_foot")] == ["thigh_r", "calf_r", "foot_r", "ball_r"]


def test_missing_clavicles_and_spine_become_points_on_the_bones():
    jm = infer_joint_map(_skeleton(_no_clavicles()))
    assert jm["spine1"] == Between("Pelvis", "Chest", 1 / 3) and jm["spine2"] == Between("Pelvis", "Chest", 2 / 3)
    assert jm["left_collar"] == Between("Chest", "LeftUpperArm", 0.25)
    assert jm["left_foot"] == "LeftAnkle_end" and jm["right_knee"] == "RightKnee" and jm["neck"] == "Neck"


# --- the shared vectors ---------------------------------------------------------------------

VECTORS = Path(__file__).resolve().parents[2] / "tests" / "vectors" / "bvh-joint-maps.json"
RENAMINGS = {"bandai": (BANDAI, {}), "cmu-mb": (MB, {}), "cmu-daz": (DAZ, {}), "smpl-on-bandai": (BANDAI, SMPL_ON_BANDAI), "unreal-on-daz": (DAZ, UNREAL_ON_DAZ),
             "xsens-on-mb": (MB, XSENS_ON_MB), "blender-on-mb": (MB, BLENDER_ON_MB), "motive-on-mb": (MB, MOTIVE_ON_MB), "no-knee-sides": (BANDAI, {"LowerLeg_L": "LowerLegA", "LowerLeg_R": "LowerLegB"}),
             "two-left-elbows": (BANDAI, {"Hand_L": "L_Elbow"})}


SYNTHETIC = {"ue4-mannequin": _ue4_mannequin, "no-clavicles": _no_clavicles}


def _cases() -> list[dict]:
    out = []
    skeletons = [(name, read_bvh(_renamed_text(path, names), end_sites=True).skeleton) for name, (path, names) in RENAMINGS.items()]
    for name, sk in skeletons + [(name, _skeleton(make())) for name, make in SYNTHETIC.items()]:
        case = {"name": name, "names": list(sk.names), "parents": sk.parents.tolist(), "offsets": np.round(sk.offsets, 6).tolist(), "map": None, "error": None}
        try:
            case["map"] = _entries(infer_joint_map(sk))
        except JointMapError as e:
            case["error"] = e.reason
        out.append(case)
    return out


def write() -> None:
    doc = {"about": "Skeletons (joint names, parent indices, rest offsets in the file's units, End Sites as <parent>_end) and the joint map read off their "
                    "names and hierarchy (SMPL joint -> source joint, or {between: [A, B], t}), or the reason none could be (error). Written by "
                    "training/tests/test_mocap_infer_map.py from manikin_train.mocap.infer_map.infer_joint_map.",
           "cases": _cases()}
    VECTORS.write_text(json.dumps(doc, indent=1) + "\n")


def test_infer_joint_map_matches_the_vectors():
    from manikin_train.mocap.motion import Skeleton

    doc = json.loads(VECTORS.read_text())
    assert [c["name"] for c in doc["cases"]] == list(RENAMINGS) + list(SYNTHETIC)
    for c in doc["cases"]:
        sk = Skeleton(names=tuple(c["names"]), parents=np.array(c["parents"]), offsets=np.array(c["offsets"], float))
        if c["error"]:
            with pytest.raises(JointMapError) as e:
                infer_joint_map(sk)
            assert e.value.reason == c["error"], c["name"]
        else:
            assert _entries(infer_joint_map(sk)) == c["map"], c["name"]


if __name__ == "__main__":
    write()


# --- z-up sources ---------------------------------------------------------------------------


def z_up_text(path: Path) -> str:
    """The BVH under a new root turned +90 deg about x, which stands its y-up body along z."""
    text = path.read_text()
    head, motion = text.split("MOTION", 1)
    body = head.replace("HIERARCHY", "", 1).replace("ROOT ", "JOINT ", 1)
    indented = "\n".join("  " + line if line.strip() else line for line in body.strip("\n").split("\n"))
    lines = motion.strip("\n").split("\n")
    frames = [("90 0 0 " + line) if k >= 2 and line.strip() else line for k, line in enumerate(lines)]
    return "HIERARCHY\nROOT ZUp\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n" + indented + "\n}\nMOTION\n" + "\n".join(frames) + "\n"


@pytest.mark.parametrize("path", [MB, BANDAI], ids=["cmu-mb", "bandai"])
def test_a_z_up_source_is_read_as_z_up_and_gives_the_same_track(tmp_path, path):
    from manikin_train.calibration import guess_up_axis

    z = tmp_path / f"zup-{path.name}"
    z.write_text(z_up_text(path))
    ref, _ = load_clip(path)
    got, report = load_clip(z)
    assert report.calibration["up"] == "z" and report.calibration["unit_to_metres"] == read_bvh(path).unit_to_metres
    a, b = clip_to_track(ref, ("unknown", "")), clip_to_track(got, ("unknown", ""))
    for k in ("head", "left", "right"):
        np.testing.assert_allclose(b[k]["positions"], a[k]["positions"], atol=1e-6)
    np.testing.assert_allclose(b["groundTruth"]["positions"], a["groundTruth"]["positions"], atol=1e-6)
    # Upside down: refused with the reason.
    p = np.zeros((10, 22, 3))
    p[:, 15, 1] = -0.6
    with pytest.raises(ValueError, match="upright along -y in 100 % of its frames"):
        guess_up_axis(p, "x.bvh")
    p[:, 15] = (0.0, 0.1, 0.6)  # upright along z, never along y
    assert guess_up_axis(p) == "z"
    p[:2, 15] = (0.0, 0.6, 0.0)  # upright along y in 20 % of the frames: a y-up actor lying down the rest
    assert guess_up_axis(p) == "y"
