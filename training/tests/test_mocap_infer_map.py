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
from manikin_train.mocap.motion import MocapFileError

FIXTURES = Path(__file__).parent / "fixtures" / "mocap"
BANDAI = FIXTURES / "bandai_walk_normal_001_60f.bvh"
MB = FIXTURES / "cmu_mb_08_01_60f.bvh"
DAZ = FIXTURES / "cmu_daz_10_04_60f.bvh"
CMU_AMC, CMU_ASF = FIXTURES / "02_01_60f.amc", FIXTURES / "02.asf"
HDM_AMC, HDM_ASF = FIXTURES / "HDM_bd_sneak_60f.amc", FIXTURES / "HDM_bd.asf"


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


def _chain_rig(root: list, spine: list[str], neck: list[str], head: str, arms_on: str, legs_on: str, arm: list[str], leg: list[str], side_of, extra: list = ()) -> list:
    """A humanoid from name lists: `root` rows first, then the spine chain (each 12 cm above the
    last), neck joints and head, and per side the arm chain on `arms_on` and the leg chain on
    `legs_on` (`side_of(name, side)` gives a side's name); `extra` rows last."""
    joints = list(root)
    parent = root[-1][0]
    for k, name in enumerate(spine + neck + [head]):
        joints.append((name, parent, (0, 12 if k else 8, 0)))
        parent = name
    for sd, x in (("l", 1), ("r", -1)):
        p = arms_on
        for k, name in enumerate(arm):
            joints.append((side_of(name, sd), p, (x * (6, 12, 28, 25)[min(k, 3)], 0, 0)))
            p = side_of(name, sd)
        p = legs_on
        for k, name in enumerate(leg):
            joints.append((side_of(name, sd), p, ((x * 9, -6, 0), (0, -43, 0), (0, -41, 0), (0, -6, 12))[min(k, 3)]))
            p = side_of(name, sd)
    return joints + list(extra)


def _vroid() -> list:
    c = lambda n, sd: n.replace("{s}", sd.upper())  # noqa: E731
    return _chain_rig([("Root", None, (0, 0, 0)), ("J_Bip_C_Hips", "Root", (0, 95, 0))], ["J_Bip_C_Spine", "J_Bip_C_Chest", "J_Bip_C_UpperChest"], ["J_Bip_C_Neck"],
                      "J_Bip_C_Head", "J_Bip_C_UpperChest", "J_Bip_C_Hips", ["J_Bip_{s}_Shoulder", "J_Bip_{s}_UpperArm", "J_Bip_{s}_LowerArm", "J_Bip_{s}_Hand"],
                      ["J_Bip_{s}_UpperLeg", "J_Bip_{s}_LowerLeg", "J_Bip_{s}_Foot", "J_Bip_{s}_ToeBase"], c)


def _genesis8() -> list:
    c = lambda n, sd: sd + n  # noqa: E731
    rows = _chain_rig([("hip", None, (0, 100, 0))], ["abdomenLower", "abdomenUpper", "chestLower", "chestUpper"], ["neckLower", "neckUpper"], "head",
                      "chestUpper", "pelvis", ["Collar", "ShldrBend", "ShldrTwist", "ForearmBend", "ForearmTwist", "Hand"],
                      ["ThighBend", "ThighTwist", "Shin", "Foot", "Toe"], c)
    return rows[:1] + [("pelvis", "hip", (0, -3, 0))] + rows[1:]


def _biped() -> list:
    c = lambda n, sd: n.replace("{s}", sd.upper())  # noqa: E731
    return _chain_rig([("Bip01", None, (0, 0, 0)), ("Bip01 Pelvis", "Bip01", (0, 95, 0))], ["Bip01 Spine", "Bip01 Spine1", "Bip01 Spine2"], ["Bip01 Neck"], "Bip01 Head",
                      "Bip01 Neck", "Bip01 Spine", ["Bip01 {s} Clavicle", "Bip01 {s} UpperArm", "Bip01 {s} Forearm", "Bip01 {s} Hand"],
                      ["Bip01 {s} Thigh", "Bip01 {s} Calf", "Bip01 {s} Foot", "Bip01 {s} Toe0"], c)


def _aist_smpl() -> list:
    c = lambda n, sd: n.replace("{s}", sd.upper())  # noqa: E731
    return _chain_rig([("root", None, (0, 0, 0)), ("m_avg_Pelvis", "root", (0, 95, 0))], ["m_avg_Spine1", "m_avg_Spine2", "m_avg_Spine3"], ["m_avg_Neck"], "m_avg_Head",
                      "m_avg_Spine3", "m_avg_Pelvis", ["m_avg_{s}_Collar", "m_avg_{s}_Shoulder", "m_avg_{s}_Elbow", "m_avg_{s}_Wrist", "m_avg_{s}_Hand"],
                      ["m_avg_{s}_Hip", "m_avg_{s}_Knee", "m_avg_{s}_Ankle", "m_avg_{s}_Foot"], c)


def _cc_base() -> list:
    c = lambda n, sd: n.replace("{s}", sd.upper())  # noqa: E731
    rows = _chain_rig([("RL_BoneRoot", None, (0, 0, 0)), ("CC_Base_BoneRoot", "RL_BoneRoot", (0, 0, 0)), ("CC_Base_Hip", "CC_Base_BoneRoot", (0, 98, 0))],
                      ["CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02"], ["CC_Base_NeckTwist01", "CC_Base_NeckTwist02"], "CC_Base_Head", "CC_Base_Spine02",
                      "CC_Base_Pelvis", ["CC_Base_{s}_Clavicle", "CC_Base_{s}_Upperarm", "CC_Base_{s}_Forearm", "CC_Base_{s}_Hand"],
                      ["CC_Base_{s}_Thigh", "CC_Base_{s}_Calf", "CC_Base_{s}_Foot", "CC_Base_{s}_ToeBase"], c)
    extra = [(f"CC_Base_{sd}_{n}", f"CC_Base_{sd}_{p}", (0, -10, 0)) for sd in "LR" for n, p in
             (("KneeShareBone", "Calf"), ("CalfTwist01", "Calf"), ("UpperarmTwist01", "Upperarm"), ("ForearmTwist01", "Forearm"))]
    return rows[:3] + [("CC_Base_Pelvis", "CC_Base_Hip", (0, -2, 0))] + rows[3:] + extra


@pytest.mark.parametrize("rig,expect", [
    (_vroid, {"pelvis": "J_Bip_C_Hips", "spine1": "J_Bip_C_Spine", "spine3": "J_Bip_C_UpperChest", "head": "J_Bip_C_Head", "left_knee": "J_Bip_L_LowerLeg",
              "left_collar": "J_Bip_L_Shoulder", "left_elbow": "J_Bip_L_LowerArm"}),
    (_genesis8, {"pelvis": "hip", "spine1": "abdomenLower", "spine2": "chestLower", "spine3": "chestUpper", "neck": "neckUpper", "left_hip": "lThighBend",
                 "left_shoulder": "lShldrBend", "left_elbow": "lForearmBend", "left_wrist": "lHand", "right_knee": "rShin"}),
    (_biped, {"pelvis": "Bip01 Pelvis", "spine1": "Bip01 Spine", "spine2": "Bip01 Spine1", "spine3": "Bip01 Spine2", "neck": "Bip01 Neck",
              "left_collar": "Bip01 L Clavicle", "left_knee": "Bip01 L Calf", "right_foot": "Bip01 R Toe0"}),
    (_aist_smpl, {"pelvis": "m_avg_Pelvis", "spine3": "m_avg_Spine3", "left_shoulder": "m_avg_L_Shoulder", "left_wrist": "m_avg_L_Wrist", "left_ankle": "m_avg_L_Ankle",
                  "left_foot": "m_avg_L_Foot"}),
    (_cc_base, {"pelvis": "CC_Base_Hip", "spine1": "CC_Base_Waist", "spine2": "CC_Base_Spine01", "spine3": "CC_Base_Spine02",
                "neck": Between("CC_Base_Spine02", "CC_Base_Head", 0.5), "left_ankle": "CC_Base_L_Foot", "left_hip": "CC_Base_L_Thigh", "left_wrist": "CC_Base_L_Hand"}),
], ids=["vroid", "genesis8", "biped", "aist-smpl", "cc-base"])
def test_common_rigs_names_are_read(rig, expect):
    jm = infer_joint_map(_skeleton(rig()))
    assert {k: jm[k] for k in expect} == expect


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


ASF = {"cmu-asf": (CMU_AMC, CMU_ASF), "hdm05-asf": (HDM_AMC, HDM_ASF)}
SYNTHETIC = {"ue4-mannequin": _ue4_mannequin, "no-clavicles": _no_clavicles, "vroid": _vroid, "genesis8": _genesis8, "biped": _biped, "aist-smpl": _aist_smpl,
             "cc-base": _cc_base}


def _cases() -> list[dict]:
    out = []
    skeletons = [(name, read_bvh(_renamed_text(path, names), end_sites=True).skeleton) for name, (path, names) in RENAMINGS.items()]
    from manikin_train.mocap.asf_amc import read_amc, read_asf

    asf = [(name, read_amc(amc, read_asf(skel)).skeleton) for name, (amc, skel) in ASF.items()]
    for name, sk in skeletons + [(name, _skeleton(make())) for name, make in SYNTHETIC.items()] + asf:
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
    assert [c["name"] for c in doc["cases"]] == list(RENAMINGS) + list(SYNTHETIC) + list(ASF)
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
        qa, qb = np.asarray(a[k]["rotations"]).reshape(-1, 4), np.asarray(b[k]["rotations"]).reshape(-1, 4)
        assert np.abs(np.sum(qa * qb, axis=-1)).min() > 1 - 1e-9  # the same rotation (or its negative)
    np.testing.assert_allclose(b["groundTruth"]["positions"], a["groundTruth"]["positions"], atol=1e-6)
    # Upside down: refused with the reason.
    p = np.zeros((10, 22, 3))
    p[:, 15, 1] = -0.6
    with pytest.raises(MocapFileError, match="x.bvh: the body stands upright along -y in 100 % of its frames"):
        guess_up_axis(p, "x.bvh")
    p[:, 15] = (0.0, 0.1, 0.6)  # upright along z, never along y
    assert guess_up_axis(p) == "z"
    p[:2, 15] = (0.0, 0.6, 0.0)  # upright along y in 20 % of the frames: a y-up actor lying down the rest
    assert guess_up_axis(p) == "y"


def _bvh_text(joints: list, frames: int = 12) -> str:
    """A BVH of a hand-made skeleton standing in its rest pose: six channels on the root, three on
    every other joint, End Sites left out, all values zero."""
    kids: dict = {}
    for name, parent, _ in joints:
        kids.setdefault(parent, []).append(name)
    offsets = {name: off for name, _, off in joints}
    out, channels = ["HIERARCHY"], 0

    def emit(name: str, depth: int, root: bool) -> None:
        nonlocal channels
        pad = "  " * depth
        out.append(f"{pad}{'ROOT' if root else 'JOINT'} {name}")
        out.append(pad + "{")
        out.append(f"{pad}  OFFSET {' '.join(str(float(v)) for v in offsets[name])}")
        out.append(f"{pad}  CHANNELS {6 if root else 3} " + ("Xposition Yposition Zposition " if root else "") + "Zrotation Xrotation Yrotation")
        channels += 6 if root else 3
        for c in kids.get(name, []):
            emit(c, depth + 1, False)
        if not kids.get(name):
            out.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 1 0", pad + "  }"])
        out.append(pad + "}")

    emit(kids[None][0], 0, True)
    out += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"] + [" ".join(["0"] * channels)] * frames
    return "\n".join(out) + "\n"


def test_a_rig_whose_root_is_on_the_floor_gets_its_unit_from_the_mapped_pelvis(tmp_path):
    # The UE4 mannequin in centimetres: the reader's own guess takes `root` (on the floor, the first
    # joint with two children) for the hips and would read metres, a 97 m tall pelvis.
    path = tmp_path / "ue4.bvh"
    path.write_text(_bvh_text(_ue4_mannequin()))
    assert read_bvh(path).unit_to_metres == 1.0
    clip, report = load_clip(path, accept_correction=True)
    assert report.calibration["joint_map"] == INFERRED and report.calibration["unit_to_metres"] == 0.01
    assert 1.4 < float(clip.positions[:, 15, 1].max()) < 1.8  # the head joint stands 1.5 m high


def test_asf_skeletons_read_as_their_presets_and_a_renamed_one_converts_without_a_map(tmp_path):
    from manikin_train.mocap.asf_amc import read_amc, read_asf

    for amc, asf, preset in ((CMU_AMC, CMU_ASF, "cmu-asf"), (HDM_AMC, HDM_ASF, "hdm05")):
        jm = infer_joint_map(read_amc(amc, read_asf(asf)).skeleton)
        assert _entries(jm) == _entries(PRESETS[preset])
    # CMU's bones under other (Vicon-style, run-together side letter) names, in both files.
    names = {"ltibia": "lshin", "rtibia": "rshin", "lradius": "lforearm", "rradius": "rforearm", "thorax": "chest"}
    out = {}
    for src in (CMU_ASF, CMU_AMC):
        text = src.read_text()
        for a, b in names.items():
            text = re.sub(rf"\b{a}\b", b, text)
        out[src.suffix] = tmp_path / src.name
        out[src.suffix].write_text(text)
    ref, _ = load_clip(CMU_AMC, asf=CMU_ASF)
    got, report = load_clip(out[".amc"], asf=out[".asf"])
    assert report.calibration["joint_map"] == INFERRED
    a, b = clip_to_track(ref, ("unknown", "")), clip_to_track(got, ("unknown", ""))
    for k in ("head", "left", "right"):  # the preset's constants against the clip's own: the hands' positions agree
        np.testing.assert_allclose(b[k]["positions"], a[k]["positions"], atol=0.01)
    # `track`: CMU's bone names are CMU's data; other names are not labelled so.
    from manikin_train.__main__ import main

    for amc, asf, licence in ((CMU_AMC, CMU_ASF, "CMU-mocap"), (out[".amc"], out[".asf"], "unknown")):
        assert main(["track", str(amc), "--asf", str(asf), "--out", str(tmp_path / "t.json"), "--write-map", str(tmp_path / "m.json")]) == 0
        assert json.loads((tmp_path / "t.json").read_text())["licence"]["id"] == licence
    assert json.loads((tmp_path / "m.json").read_text())["left_knee"] == "lshin"


@pytest.mark.parametrize("path", [MB, BANDAI], ids=["cmu-mb", "bandai"])
def test_calibrate_measures_a_z_up_source_as_it_measures_the_y_up_one(tmp_path, path, capsys):
    """`calibrate` reads a file as `track` does (the up axis and unit from the mapped pelvis, the
    leading reference pose dropped), so a z-up copy of a rig's clip gives the same constants."""
    from manikin_train.__main__ import main

    preset = "cmu-bvh" if path == MB else "bandai"
    user = tmp_path / "map.json"
    user.write_text(json.dumps({k: v for k, v in PRESETS[preset].to_json().items() if not k.startswith("_")}))
    z = tmp_path / f"zup-{path.name}"
    z.write_text(z_up_text(path))
    docs = []
    for f in (path, z):
        out = tmp_path / f"calibrated-{f.name}.json"
        assert main(["calibrate", str(f), "--map", str(user), "--out", str(out)]) == 0
        docs.append(json.loads(out.read_text()))
        capsys.readouterr()
    y_up, z_up = docs
    assert z_up["_right_side_roll"] == y_up["_right_side_roll"]
    for joint, q in y_up["_torso_neutral"].items():
        other = np.asarray(z_up["_torso_neutral"][joint])
        assert min(np.abs(other - q).max(), np.abs(other + q).max()) < 1e-5, joint  # the same rotation (written to 6 places)
    assert y_up.get("_foot_pitch") is not None
    np.testing.assert_allclose(z_up["_foot_pitch"], y_up["_foot_pitch"], atol=0.02)
