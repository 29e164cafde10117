"""The extra people's data in the pipeline: the new rigs' presets, the unit guess, calibration
measured from the motion when a joint map has none, the correction check, the person split,
the dataset-share sampler and the new-people augmentations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from manikin_train.augment import fk_error, perturb_limbs, perturb_torso, time_warp
from manikin_train.body import JOINT_NAMES, ROM, Joint
from manikin_train.calibration import CorrectionError, check_correction, correction_problems
from manikin_train.correction import ball_joint_out_of_range
from manikin_train.dataset import clip_to_track, load_clip
from manikin_train.mocap.bvh import read_bvh
from manikin_train.mocap.joint_maps import PRESETS, JointMap, detect_joint_map
from manikin_train.retarget import TORSO_CHAIN
from manikin_train.splits import load_people, people_split, people_table, person_of

FIXTURES = Path(__file__).parent / "fixtures" / "mocap"
BANDAI = FIXTURES / "bandai_walk_normal_001_60f.bvh"
CMU_AMC, CMU_ASF = FIXTURES / "02_01_60f.amc", FIXTURES / "02.asf"
MB = FIXTURES / "cmu_mb_08_01_60f.bvh"
DAZ = FIXTURES / "cmu_daz_10_04_60f.bvh"
HDM_AMC, HDM_ASF = FIXTURES / "HDM_bd_sneak_60f.amc", FIXTURES / "HDM_bd.asf"


def _moved_head_cm(path, **kw) -> float:
    _, report = load_clip(path, **kw)
    return 100 * report.moved_mean["head"]


# --- presets and units ------------------------------------------------------------------


def test_presets_are_detected_from_joint_names():
    for path, name in ((BANDAI, "bandai"), (MB, "cmu-bvh"), (DAZ, "cmu-daz")):
        assert detect_joint_map(read_bvh(path, end_sites=True).skeleton.names).name == name
    with pytest.raises(ValueError, match="no joint map preset fits"):
        detect_joint_map(("a", "b", "c"), "x.bvh")


def test_unit_guess_reads_cmu_scaled_inches_and_centimetres():
    # The MotionBuilder-friendly rig keeps CMU's ASF unit (inches x 0.45): hips ~16 units high.
    assert read_bvh(MB).unit_to_metres == pytest.approx(0.0254 / 0.45)
    assert read_bvh(DAZ).unit_to_metres == 0.01
    assert read_bvh(BANDAI).unit_to_metres == 0.01


@pytest.mark.parametrize("path,kw", [(MB, {}), (DAZ, {}), (HDM_AMC, {"asf": HDM_ASF, "joint_map": "hdm05"}), (CMU_AMC, {"asf": CMU_ASF}), (BANDAI, {})])
def test_each_preset_converts_its_walks_with_the_head_in_place(path, kw):
    clip, report = load_clip(path, **kw)
    assert report.calibration["measured"] == []
    assert 100 * report.moved_mean["head"] < 1.0
    # A standing adult: the head joint between 1.2 and 1.8 m over the floor (the MotionBuilder
    # rig's spine is one segment short of CMU's ASF: its head joint stands about 1.29 m high).
    assert 1.2 < float(np.median(clip.positions[:, JOINT_NAMES.index("head"), 1])) < 1.8


# --- calibration without a preset ----------------------------------------------------------


def _as_user_map(tmp_path: Path, preset: str) -> Path:
    """The preset's joints as a user's JSON map: no roll, no neutral posture."""
    doc = {k: v for k, v in PRESETS[preset].to_json().items() if not k.startswith("_")}
    path = tmp_path / f"{preset}-map.json"
    path.write_text(json.dumps(doc))
    return path


def _track_positions(clip):
    t = clip_to_track(clip, ("unknown", ""))
    n = len(t["times"])
    return np.concatenate([np.asarray(t[k]["positions"]).reshape(n, 3) for k in ("head", "left", "right")]
                          + [np.asarray(t["groundTruth"]["positions"]).reshape(n, -1, 3).reshape(n * 22, 3)[: n * 22]])


@pytest.mark.parametrize("preset,path,kw", [("bandai", BANDAI, {}), ("cmu-asf", CMU_AMC, {"asf": CMU_ASF}), ("cmu-bvh", MB, {}), ("cmu-daz", DAZ, {})])
def test_json_map_without_constants_gives_the_presets_track(tmp_path, preset, path, kw):
    ref, _ = load_clip(path, joint_map=preset, **kw)
    got, report = load_clip(path, joint_map=str(_as_user_map(tmp_path, preset)), **kw)
    assert set(report.calibration["measured"]) == {"right_side_roll", "torso_neutral"}
    assert report.calibration["right_side_roll"] == PRESETS[preset].right_side_roll
    diff = np.linalg.norm(_track_positions(got) - _track_positions(ref), axis=-1)
    assert diff.max() < 0.01
    # The hands' rotations agree too (the right hand's roll was measured right). The head's
    # differs by a constant: the neutral posture measured on this clip against the preset's
    # from many clips (docs/data-pipeline.md, Calibration).
    t_ref, t_got = clip_to_track(ref, ("unknown", "")), clip_to_track(got, ("unknown", ""))
    for k in ("left", "right"):
        dots = np.abs(np.sum(np.asarray(t_ref[k]["rotations"]).reshape(-1, 4) * np.asarray(t_got[k]["rotations"]).reshape(-1, 4), axis=-1))
        assert np.degrees(2 * np.arccos(np.clip(dots.min(), -1, 1))) < 1.0


def test_bandai_right_side_roll_is_measured_as_a_half_turn(tmp_path):
    _, report = load_clip(BANDAI, joint_map=str(_as_user_map(tmp_path, "bandai")))
    left, right = report.calibration["hand_evidence"]
    assert left < 0 and right < 0  # at roll 0 the right hand is turned: measured 180
    assert report.calibration["right_side_roll"] == 180.0


def test_user_map_constants_are_validated(tmp_path):
    doc = {k: v for k, v in PRESETS["bandai"].to_json().items() if not k.startswith("_")}
    for bad, pattern in (({"_torso_neutral": "x"}, "must be an object"), ({"_torso_neutral": {"spine1": [0, 0, 0, 2]}}, "unit quaternion"),
                         ({"_torso_neutral": {"spine1": None}}, "unit quaternion"), ({"_torso_neutral": {"pelvis": [0, 0, 0, 1]}}, "not a torso joint"),
                         ({"_right_side_roll": "half"}, "number of degrees")):
        path = tmp_path / "m.json"
        path.write_text(json.dumps({**doc, **bad}))
        with pytest.raises(ValueError, match=pattern):
            load_clip(BANDAI, joint_map=str(path))
    # Given constants are used, not measured.
    path = tmp_path / "given.json"
    path.write_text(json.dumps(PRESETS["bandai"].to_json()))
    _, report = load_clip(BANDAI, joint_map=str(path))
    assert report.calibration["measured"] == []


# --- the feet's flat pitch -----------------------------------------------------------------


def _flat_foot_flexion_and_lean(clip, limb: int):
    """Over the frames where the limb's foot is planted flat (retarget's rule): the ankle's flexion
    (swing1, degrees; negative is dorsiflexion) and the shank's forward lean over the foot."""
    from manikin_train.body import LIMB_JOINTS
    from manikin_train.crate_solver import joint_angles
    from manikin_train.limb_spec import limb_spec
    from manikin_train.retarget import FLAT_ANKLE_SPAN, FLAT_SPEED

    hip, knee, ankle = LIMB_JOINTS[limb]
    toe = Joint.LEFT_FOOT if limb == 2 else Joint.RIGHT_FOOT
    p = clip.positions
    speed = lambda j: np.linalg.norm(np.diff(p[:, j], axis=0), axis=-1) * clip.fps  # noqa: E731
    still = np.nonzero((speed(ankle) < FLAT_SPEED) & (speed(toe) < FLAT_SPEED))[0] + 1
    flat = still[p[still, ankle, 1] <= np.percentile(p[still, ankle, 1], 5.0) + FLAT_ANKLE_SPAN]  # the heel down, not on tiptoe
    angles = joint_angles(limb_spec(clip.offsets, limb), *[clip.local_rotations[flat, j] for j in (hip, knee, ankle)])
    shank, foot = p[flat, ankle] - p[flat, knee], p[flat, toe] - p[flat, ankle]
    ahead = foot[:, [0, 2]] / np.linalg.norm(foot[:, [0, 2]], axis=-1, keepdims=True)
    lean = np.arctan2(-(shank[:, 0] * ahead[:, 0] + shank[:, 2] * ahead[:, 1]), -shank[:, 1])
    return np.degrees(angles[:, 3]), np.degrees(lean)


@pytest.mark.parametrize("path,kw", [(BANDAI, {}), (MB, {}), (DAZ, {}), (HDM_AMC, {"asf": HDM_ASF, "joint_map": "hdm05"}), (CMU_AMC, {"asf": CMU_ASF})])
def test_a_flat_foot_is_the_ankles_neutral_on_every_rig(path, kw):
    # Rigs put the ankle and toe joints in different places on the foot (a flat foot's
    # ankle-to-toe line 11-46 degrees below the horizontal): measured from the clip's flat-foot
    # frames, each foot's rest offset is pitched so, and the ankle's flexion there is the
    # shank's lean over the foot, as anatomy has it (before: 5-15 degrees off on these clips).
    from manikin_train.retarget import CANONICAL_FOOT_PITCH

    clip, report = load_clip(path, **kw)
    pitch, source = report.calibration["foot_pitch"], report.calibration["foot_pitch_source"]
    assert CANONICAL_FOOT_PITCH == pytest.approx(27.24, abs=0.01)
    for side, (limb, toe) in enumerate(((2, Joint.LEFT_FOOT), (3, Joint.RIGHT_FOOT))):
        if source[side] != "measured":  # CMU 02's 60-frame cut shows the left foot flat only
            assert path == CMU_AMC and side == 1 and source[side] == "map" and pitch[side] == PRESETS["cmu-asf"].foot_pitch[1]
            continue
        o = clip.offsets[toe]
        assert np.degrees(np.arcsin(-o[1] / np.linalg.norm(o))) == pytest.approx(pitch[side], abs=0.1)
        flexion, lean = _flat_foot_flexion_and_lean(clip, limb)
        assert abs(float(np.median(flexion + lean))) < 1.0


def test_feet_fall_back_to_the_maps_pitch_then_the_canonical_one(tmp_path):
    from manikin_train.calibration import feet_calibration

    still = np.zeros((3, 22, 3))  # three frames: too few to show a flat foot
    assert feet_calibration(still, 30.0, 1.0, "y", (20.0, 21.0)) == ((20.0, 21.0), ("map", "map"))
    assert feet_calibration(still, 30.0, 1.0, "y", None) == ((None, None), ("canonical", "canonical"))
    # A user map's pitch is checked, and stands in where a clip shows no flat foot.
    doc = {k: v for k, v in PRESETS["bandai"].to_json().items() if not k.startswith("_")}
    for bad in ("flat", [30.0], [30.0, "x"], [30.0, 95.0], [True, 30.0]):
        path = tmp_path / "m.json"
        path.write_text(json.dumps({**doc, "_foot_pitch": bad}))
        with pytest.raises(ValueError, match="_foot_pitch must be"):
            load_clip(BANDAI, joint_map=str(path))
    assert JointMap.from_dict({**doc, "_foot_pitch": [30, 31.5]}).foot_pitch == (30.0, 31.5)


# --- the correction check ------------------------------------------------------------------


def test_correction_check_names_joints_amounts_and_causes():
    moved = {n: 0.0 for n in JOINT_NAMES}
    assert correction_problems(moved) == []
    check_correction("ok.bvh", moved)
    moved.update(head=0.025, left_knee=0.049, spine3=0.06)
    assert correction_problems(moved) == ["spine3 6.0 cm", "head 2.5 cm"]
    with pytest.raises(CorrectionError, match=r"x\.bvh: .*spine3 6\.0 cm, head 2\.5 cm.*neutral torso posture.*--accept-correction"):
        check_correction("x.bvh", moved)


def test_a_wrong_neutral_posture_fails_the_conversion_unless_accepted(tmp_path):
    doc = PRESETS["cmu-bvh"].to_json()
    # A neutral posture 40 degrees off about the spine: the clamp would move the whole upper body.
    doc["_torso_neutral"] = {"spine1": [0.0, 0.0, 0.3420201, 0.9396926]}
    path = tmp_path / "wrong.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(CorrectionError, match="head"):
        load_clip(MB, joint_map=str(path))
    _, report = load_clip(MB, joint_map=str(path), accept_correction=True)
    assert report.moved_mean["head"] > 0.02


def test_track_command_refuses_and_accepts(tmp_path):
    from manikin_train.__main__ import main

    doc = PRESETS["cmu-bvh"].to_json()
    doc["_torso_neutral"] = {"spine1": [0.0, 0.0, 0.3420201, 0.9396926]}
    (tmp_path / "wrong.json").write_text(json.dumps(doc))
    out = tmp_path / "t.json"
    assert main(["track", str(MB), "--map", str(tmp_path / "wrong.json"), "--out", str(out)]) == 1
    assert not out.exists()
    assert main(["track", str(MB), "--map", str(tmp_path / "wrong.json"), "--out", str(out), "--accept-correction"]) == 0
    assert out.exists()


def test_torso_ranges_hold_real_floor_work():
    # The widened spine ranges (docs/body-model.md): the extra set's 99.9th percentiles inside.
    for j in TORSO_CHAIN[:3]:
        assert ROM[j].swing1[1] >= 30.0
    clip, report = load_clip(HDM_AMC, asf=HDM_ASF, joint_map="hdm05")
    for j in TORSO_CHAIN[:-1]:  # the head's range holds before it is levelled (test_pipeline)
        assert not ball_joint_out_of_range(clip.local_rotations[:, j], ROM[j]).any()


# --- the person split ------------------------------------------------------------------------


def test_person_of_reads_the_path():
    assert person_of("cmu-daz/przestr-13_10.bvh") == ("cmu-daz", "cmu:13")
    assert person_of("cmu-daz/salsa/01.bvh") == ("cmu-daz", "cmu:salsa")
    assert person_of("cmu-mb-08-09/08_01.bvh") == ("cmu-mb", "cmu:08")
    assert person_of("hdm05/HDM_bd_squat1Reps_001_120.amc") == ("hdm05", "hdm05:bd")
    with pytest.raises(ValueError):
        person_of("elsewhere/x.bvh")


def test_people_split_rule():
    five = [f"hdm05:{a}" for a in ("bd", "bk", "dg", "mm", "tr")]
    split = people_split(five)
    assert sorted(split.values()) == ["test", "train", "train", "train", "validation"]
    assert people_split(list(reversed(five))) == split  # order of the input does not matter
    assert set(people_split(["a", "b"]).values()) == {"test", "validation"}


def test_committed_people_table_matches_the_rule_and_never_mixes_a_person():
    doc = load_people()
    again = people_table(list(doc["files"]))
    assert again["people"] == doc["people"]
    assert again["files"] == doc["files"]
    splits = {s for s in doc["people"].values()}
    assert splits == {"train", "validation", "test"}
    # A person's files are all in that person's split (one split per person, by construction),
    # and every family has test and validation people.
    for fam in ("cmu", "hdm05"):
        fam_splits = {s for p, s in doc["people"].items() if p.startswith(fam + ":")}
        assert {"test", "validation", "train"} <= fam_splits
    assert "cmu:02" not in doc["people"]  # CMU 02 stays its own test set


# --- sampler and augmentations -------------------------------------------------------------


def test_dataset_shares_sampler():
    from manikin_train.training_data import FrameSet, WindowSampler

    lengths = np.array([1000, 1000, 1000, 100, 100])
    fs = FrameSet({}, np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths, np.zeros((5, 22, 3)), np.ones(5), list("abcde"), [""] * 5, 30.0,
                  ["bandai", "bandai", "bandai", "hdm05", "cmu-daz"], [""] * 5)
    plain = WindowSampler(fs, 60, np.random.default_rng(0))
    assert plain.p[3:].sum() < 0.05
    mixed = WindowSampler(fs, 60, np.random.default_rng(0), {"bandai": 0.5, "extra": 0.5})
    assert mixed.p[:3].sum() == pytest.approx(0.5) and mixed.p[3:].sum() == pytest.approx(0.5)
    c, _ = mixed.sample(4000)
    assert abs(np.mean(c >= 3) - 0.5) < 0.03
    with pytest.raises(ValueError, match="no weight"):
        WindowSampler(fs, 60, np.random.default_rng(0), {"other": 1.0})


def test_person_weighting_sqrt_shares_a_group_by_the_root_of_each_persons_frames():
    from manikin_train.training_data import FrameSet, WindowSampler

    lengths = np.array([4000, 4000, 900, 400, 2000])
    fs = FrameSet({}, np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths, np.zeros((5, 22, 3)), np.ones(5), list("abcde"), [""] * 5, 30.0,
                  ["cmu-daz", "cmu-daz", "hdm05", "hdm05", "bandai"], ["cmu:salsa", "cmu:salsa", "hdm05:mm", "hdm05:tr", ""])
    ww = lengths[:4] - 60.0
    by_length = WindowSampler(fs, 60, np.random.default_rng(0), {"bandai": 0.5, "extra": 0.5})
    sqrt = WindowSampler(fs, 60, np.random.default_rng(0), {"bandai": 0.5, "extra": 0.5}, "sqrt")
    np.testing.assert_allclose(by_length.p[:4], 0.5 * ww / ww.sum())
    root = np.sqrt([ww[:2].sum(), ww[2], ww[3]])
    np.testing.assert_allclose([sqrt.p[:2].sum(), sqrt.p[2], sqrt.p[3]], 0.5 * root / root.sum())
    np.testing.assert_allclose(sqrt.p[0], sqrt.p[1])  # by length within a person
    assert sqrt.p[4] == pytest.approx(0.5)  # the shares stay the datasets'
    with pytest.raises(ValueError, match="person_weighting"):
        WindowSampler(fs, 60, np.random.default_rng(0), None, "person")


def test_holdout_people_leave_training_for_validation(monkeypatch):
    import manikin_train.training_data as td
    from manikin_train.train import TrainConfig, training_set, validation_set

    lengths = np.array([5, 3, 4, 2])
    people = ["", "cmu:13", "hdm05:mm", "cmu:13"]
    fs = td.FrameSet({"x": np.arange(14.0)}, np.array([0, 5, 8, 12]), lengths, np.arange(4.0)[:, None, None] * np.ones((4, 22, 3)), np.arange(4.0),
                     list("abcd"), ["walk"] * 4, 30.0, ["bandai", "cmu-daz", "hdm05", "cmu-daz"], people)
    kept = td.select_people(fs, ["cmu:13"], keep=False)
    assert kept.names == ["a", "c"] and kept.people == ["", "hdm05:mm"]
    np.testing.assert_array_equal(kept.arrays["x"], [0, 1, 2, 3, 4, 8, 9, 10, 11])
    np.testing.assert_array_equal(kept.starts, [0, 5])
    np.testing.assert_array_equal(kept.scale, [0.0, 2.0])
    np.testing.assert_array_equal(kept.offsets[:, 0, 0], [0.0, 2.0])
    only = td.select_people(fs, ["cmu:13"])
    assert only.names == ["b", "d"] and only.clip(1)["x"].tolist() == [12.0, 13.0]
    with pytest.raises(ValueError, match="no clips of cmu:99"):
        td.select_people(fs, ["cmu:99"])

    cfg = TrainConfig(holdout_people=["cmu:13"], validation=["people-validation"])
    assert training_set(cfg, fs).names == ["a", "c"]
    assert training_set(TrainConfig(), fs) is fs
    # Validation: the people-validation clips and the held-out people's training clips.
    asked = []
    monkeypatch.setattr(td, "people_set", lambda cache, split, fps, height: asked.append(split) or (fs if split == "train" else td.select_people(fs, ["hdm05:mm"])))
    val = validation_set(cfg)
    assert asked == ["validation", "train"]
    assert sorted(val.people) == ["cmu:13", "cmu:13", "hdm05:mm"]

    # eval scores several splits together, and only some people of them.
    import manikin_train.evaluate as ev

    monkeypatch.setattr(ev, "people_set", td.people_set)
    monkeypatch.setattr(ev, "eval_set", lambda cache, dataset, split, fps, height: td.select_people(fs, [""]))
    both = ev.evaluation_set(["people-validation", "people-train", "bandai-validation"], Path("."), people=["cmu:13", "hdm05:mm", ""])
    assert sorted(both.people) == ["", "", "cmu:13", "cmu:13", "hdm05:mm", "hdm05:mm"]
    assert ev.evaluation_set(["people-train"], Path("."), people=["cmu:13"]).names == ["b", "d"]


def test_time_warp_keeps_the_clip_valid_and_changes_its_speed():
    clip, _ = load_clip(BANDAI)
    same = time_warp(clip, 1.0)
    np.testing.assert_allclose(same.positions, clip.positions, atol=1e-9)
    fast = time_warp(clip, 1.25)
    assert fast.frames == int(np.floor((clip.frames - 1) / 1.25)) + 1
    assert fk_error(fast) < 1e-9
    # Frame 4 of the fast clip is frame 5 of the original.
    np.testing.assert_allclose(fast.positions[4], clip.positions[5], atol=1e-9)
    slow = time_warp(clip, 0.8)
    assert slow.frames > clip.frames
    cmu, _ = load_clip(CMU_AMC, asf=CMU_ASF)
    down = time_warp(cmu, 1.0, 30.0)
    assert down.fps == 30.0
    np.testing.assert_allclose(down.positions, cmu.positions[::4], atol=1e-9)


def test_head_is_levelled_where_the_actor_stands():
    from manikin_train.calibration import head_level
    from manikin_train.retarget import forward_kinematics

    for path, kw in ((BANDAI, {}), (MB, {}), (DAZ, {}), (CMU_AMC, {"asf": CMU_ASF})):
        clip, report = load_clip(path, **kw)
        assert report.calibration["head_level"] is not None and report.calibration["upright_frames"] == clip.frames
        # Levelled: measuring again finds (almost) nothing left to turn, and the head's up is vertical on average.
        again, _ = head_level(clip)
        assert np.degrees(2 * np.arccos(min(1.0, abs(again[3])))) < 0.5
        _, wr = forward_kinematics(clip.offsets, clip.positions[:, 0], clip.local_rotations)
        up = wr[:, JOINT_NAMES.index("head"), :, 1].mean(axis=0)
        assert up[1] / np.linalg.norm(up) > np.cos(np.radians(5))
        # Only the head's rotation changed: positions are the unlevelled clip's.
    clip, report = load_clip(BANDAI)
    assert report.calibration["head_level_deg"] > 5  # the Bandai rig's head frame is not level in a walk


def test_perturb_torso_bends_smoothly_within_ranges():
    clip, _ = load_clip(BANDAI)
    out = perturb_torso(clip, np.random.default_rng(3))
    assert fk_error(out) < 1e-9
    head = JOINT_NAMES.index("head")
    moved = np.linalg.norm(out.positions[:, head] - clip.positions[:, head], axis=-1)
    assert 0.01 < moved.max() < 0.4
    for j in TORSO_CHAIN:
        assert not ball_joint_out_of_range(out.local_rotations[:, j], ROM[j]).any()
    # Slow: the head's added motion changes little from one frame to the next (30 fps).
    added = out.positions[:, head] - clip.positions[:, head]
    assert np.linalg.norm(np.diff(added, axis=0), axis=-1).max() < 0.03
    # Legs keep their local rotations: the feet stay where they were.
    ankle = JOINT_NAMES.index("left_ankle")
    np.testing.assert_allclose(out.positions[:, ankle], clip.positions[:, ankle], atol=1e-9)


def test_perturb_limbs_poses_arms_and_crouches_within_ranges_with_the_feet_on_the_floor():
    from manikin_train.metrics import rom_violations

    clip, _ = load_clip(BANDAI)
    wrist, head = JOINT_NAMES.index("left_wrist"), JOINT_NAMES.index("head")
    feet = [JOINT_NAMES.index(n) for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]
    crouched = 0
    for seed in range(6):
        out = perturb_limbs(clip, np.random.default_rng(seed))
        assert fk_error(out) < 1e-9
        assert not rom_violations(out.offsets, out.local_rotations).any()
        for j in (JOINT_NAMES.index("left_shoulder"), JOINT_NAMES.index("right_shoulder")):
            assert not ball_joint_out_of_range(out.local_rotations[:, j], ROM[j]).any()
        # The hands go elsewhere, slowly (30 fps).
        added = out.positions[:, wrist] - clip.positions[:, wrist]
        assert 0.05 < np.linalg.norm(added, axis=-1).max() < 0.6
        assert np.linalg.norm(np.diff(added, axis=0), axis=-1).max() < 0.05
        # The lowest foot joint keeps its height on every frame; the torso is not bent.
        np.testing.assert_allclose(out.positions[:, feet, 1].min(axis=1), clip.positions[:, feet, 1].min(axis=1), atol=1e-9)
        np.testing.assert_allclose(out.local_rotations[:, JOINT_NAMES.index("spine1")], clip.local_rotations[:, JOINT_NAMES.index("spine1")])
        drop = clip.positions[:, head, 1] - out.positions[:, head, 1]
        assert drop.min() > -1e-6  # a crouch only ever lowers the head
        crouched += drop.max() > 0.05
    assert crouched >= 2
    assert np.array_equal(perturb_limbs(clip, np.random.default_rng(1)).positions, perturb_limbs(clip, np.random.default_rng(1)).positions)


def test_device_offsets_are_fixed_per_window_in_each_trackers_frame():
    import torch

    from manikin_train.torch_kinematics import qconj, qmul, qrot
    from manikin_train.train import add_device_offsets

    g = torch.Generator().manual_seed(0)
    q = torch.nn.functional.normalize(torch.randn(4, 7, 3, 4, generator=g), dim=-1)
    p = torch.randn(4, 7, 3, 3, generator=g)
    batch = {"tracker_positions": p, "tracker_rotations": q, "prev_positions": p[:, 0] * 0.5, "prev_rotations": q[:, 3]}
    out = add_device_offsets(batch, torch.Generator().manual_seed(1))
    # The offset in the tracker's own frame is the same on every frame of a window and on the frame before it.
    dq = qmul(qconj(q), out["tracker_rotations"])
    assert torch.allclose(dq, dq[:, :1].expand_as(dq), atol=1e-5) or torch.allclose(dq.abs(), dq[:, :1].abs().expand_as(dq), atol=1e-5)
    dq_prev = qmul(qconj(batch["prev_rotations"]), out["prev_rotations"])
    assert torch.allclose(dq_prev.abs(), dq[:, 0].abs(), atol=1e-5)
    local = qrot(qconj(q), out["tracker_positions"] - p)
    assert torch.allclose(local, local[:, :1].expand_as(local), atol=1e-5)
    assert local.abs().max() > 0.001 and local.abs().max() < 0.2
    # Windows differ.
    assert not torch.allclose(local[0, 0], local[1, 0])


def test_calibrate_command_measures_a_rig_as_the_presets_were(tmp_path):
    from manikin_train.__main__ import main

    user = _as_user_map(tmp_path, "cmu-bvh")
    out = tmp_path / "calibrated.json"
    assert main(["calibrate", str(MB), "--map", str(user), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["_right_side_roll"] == 0.0 and set(doc["_torso_neutral"]) == {JOINT_NAMES[j] for j in TORSO_CHAIN}
    _, measured = load_clip(MB, joint_map=str(user))
    assert doc["_foot_pitch"] == [round(x, 2) for x in measured.calibration["foot_pitch"]]
    # Through the calibrated map the clip converts with nothing measured and as the measured one did.
    got, report = load_clip(MB, joint_map=str(out))
    assert report.calibration["measured"] == []
    per_clip, _ = load_clip(MB, joint_map=str(user))
    assert np.abs(got.positions - per_clip.positions).max() < 1e-6  # one clip: the same neutral
    # Bandai's mirrored right side is found over several clips too.
    bandai_user = _as_user_map(tmp_path, "bandai")
    assert main(["calibrate", str(BANDAI), "--map", str(bandai_user), "--out", str(out)]) == 0
    assert json.loads(out.read_text())["_right_side_roll"] == 180.0


def test_eval_breaks_a_set_of_several_people_down_by_person_and_dataset():
    from manikin_train.evaluate import evaluate
    from manikin_train.training_data import frame_set, resample

    a, _ = load_clip(MB)
    b, _ = load_clip(HDM_AMC, asf=HDM_ASF, joint_map="hdm05")
    a.labels.update(dataset="cmu-mb", person="cmu:08")
    b.labels.update(dataset="hdm05", person="hdm05:bd")
    fs = frame_set([resample(a, 30.0), resample(b, 30.0)], 1.6715)
    r = evaluate(["heuristic"], fs)
    assert set(r["by_person"]["heuristic"]) == {"cmu:08", "hdm05:bd"}
    assert set(r["by_dataset"]["heuristic"]) == {"cmu-mb", "hdm05"}
    assert r["by_person"]["heuristic"]["cmu:08"]["sequences"] == 1
    one = evaluate(["heuristic"], frame_set([resample(a, 30.0)], 1.6715))
    assert "by_person" not in one
    # --pops lists each pop frame with its sequence, as many as Pops counts.
    listed = evaluate(["heuristic"], fs, pops=True)
    frames = sum(int(n) - 1 for n in fs.lengths)
    assert len(listed["pops"]["heuristic"]) == round(listed["models"]["heuristic"]["Pops"] * frames / 1e5)
    assert listed["pops"]["heuristic"] and all(0 < p["frame"] < fs.lengths[fs.names.index(p["sequence"])] for p in listed["pops"]["heuristic"])
    assert "pops" not in r


def test_a_leading_reference_pose_is_dropped_at_import():
    """CMU's BVH conversions start with a T-pose frame (the Daz one with a few frames blending out
    of it): load_clip drops it, so no clip starts with a jump no body makes; clips that start
    with their motion keep every frame."""
    from manikin_train.retarget import LEADING_REFERENCE_SPEED

    for path, asf, dropped in ((DAZ, None, 1), (MB, None, 1), (BANDAI, None, 0), (CMU_AMC, CMU_ASF, 0), (HDM_AMC, HDM_ASF, 0)):
        clip, report = load_clip(path, asf=asf, accept_correction=True)
        assert report.calibration["reference_frames_dropped"] == dropped, path.name
        first = np.linalg.norm(clip.positions[1] - clip.positions[0], axis=-1).max() * clip.fps
        assert first < LEADING_REFERENCE_SPEED / 2, (path.name, first)
        assert len(clip.positions) == 60 - dropped


def test_leading_reference_frames_rule():
    """Only jumps within the first half second count, the last of them sets how many frames go,
    and a clip is never left with fewer than two frames."""
    from manikin_train.retarget import leading_reference_frames

    fps = 30.0
    p = np.zeros((60, 3, 3))
    p[:, :, 0] = np.arange(60)[:, None] * 0.02  # 0.6 m/s
    assert leading_reference_frames(p, fps, 1.0) == 0
    q = p.copy()
    q[:3, 1] += 0.8  # a wrist 0.8 m off for three frames: a jump into frame 3 (24 m/s)
    assert leading_reference_frames(q, fps, 1.0) == 3
    assert leading_reference_frames(q * 100.0, fps, 0.01) == 3  # in centimetres
    late = p.copy()
    late[20:, 1] += 0.8  # the same jump 0.67 s in: not a reference pose
    assert leading_reference_frames(late, fps, 1.0) == 0
    assert leading_reference_frames(q[:4], fps, 1.0) == 0  # would leave one frame


def test_capture_glitches_rule():
    """A step faster than GLITCH_SPEED inside a clip is counted, runs of them are found with their
    joints and fastest step, and a clean clip lists none."""
    from manikin_train.retarget import GLITCH_SPEED, capture_glitches, glitch_warning

    fps = 30.0
    p = np.zeros((60, 22, 3))
    p[:, :, 0] = np.arange(60)[:, None] * 0.05  # 1.5 m/s
    clean = capture_glitches(p, fps)
    assert clean == {"steps": 0, "runs_total": 0, "runs": []}
    assert glitch_warning("clean.bvh", clean) is None
    q = p.copy()
    q[40, JOINT_NAMES.index("left_wrist"), 1] += 0.8  # one frame 0.8 m off: into it and out of it at 24 m/s
    g = capture_glitches(q, fps)
    assert g["steps"] == 2 and g["runs_total"] == 1
    assert capture_glitches(q[3:], fps, first_frame=3)["runs"][0]["frames"] == [40, 41]
    assert g["runs"] == [{"frames": [40, 41], "joints": ["left_wrist"], "peak_speed": pytest.approx(24.0, abs=0.1)}]
    assert g["runs"][0]["peak_speed"] > GLITCH_SPEED
    assert "frames 40-41: left_wrist" in glitch_warning("q.bvh", g)
    many = p.copy()
    for k in range(5, 60, 4):  # 14 separate one-frame glitches: 10 listed, all counted
        many[k, 0, 2] += 1.0
    g = capture_glitches(many, fps)
    assert g["runs_total"] == 14 and len(g["runs"]) == 10 and g["steps"] == 28
    assert "and 11 more" in glitch_warning("many.bvh", g)


def test_track_command_reports_a_glitch(tmp_path, capsys):
    """`track` on a clip with one frame out of place says where, on stderr and in its JSON; the
    fixture as it is reports none."""
    from manikin_train.__main__ import main

    assert main(["track", str(MB), "--out", str(tmp_path / "clean.json")]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["glitches"]["steps"] == 0 and "warning" not in out.err
    lines = MB.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    values = lines[first + 40].split()
    values[0] = f"{float(values[0]) + 80.0:.4f}"  # the root 80 cm aside on frame 40 (a centimetre rig)
    lines[first + 40] = " ".join(values)
    bad = tmp_path / "glitch.bvh"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["track", str(bad), "--out", str(tmp_path / "glitch.json")]) == 0
    out = capsys.readouterr()
    g = json.loads(out.out)["glitches"]
    assert g["runs_total"] == 1 and "pelvis" in g["runs"][0]["joints"]
    assert g["runs"][0]["frames"] == [40, 41]  # the file's frames (its leading T-pose frame is dropped from the track)
    assert "warning: glitch.bvh" in out.err and "faster than 20 m/s" in out.err
