"""The whole path on the committed fixture clips: import, joint map, retarget, correction, track."""

from pathlib import Path

import numpy as np
import pytest

from manikin_train.__main__ import main
from manikin_train.body import LIMB_JOINTS, LIMB_NAMES, ROM, Joint
from manikin_train.correction import ball_joint_out_of_range
from manikin_train.dataset import load_clip
from manikin_train.crate_solver import joint_angles
from manikin_train.limb_spec import limb_spec
from manikin_train.rotations import quat_multiply
from manikin_train.mocap.asf_amc import read_amc, read_asf
from manikin_train.mocap.bvh import read_bvh
from manikin_train.mocap.joint_maps import apply_joint_map, load_joint_map
from manikin_train.retarget import TORSO_CHAIN, forward_kinematics, retarget
from manikin_train.track_format import read_track

FIX = Path(__file__).parent / "fixtures" / "mocap"
BANDAI = FIX / "bandai_walk_normal_001_60f.bvh"


def canonical(motion, preset):
    jm = load_joint_map(preset)
    p, r = apply_joint_map(motion, jm)
    c = retarget(p, r, fps=motion.fps, unit_to_metres=motion.unit_to_metres, up=motion.up, right_side_roll=jm.right_side_roll, torso_neutral=jm.torso_neutral)
    expect = motion.unit_to_metres * p
    expect[..., 1] -= c.floor_height
    return c, expect


def test_bandai_positions_are_reproduced_exactly():
    c, expect = canonical(read_bvh(BANDAI), "bandai")
    fk, _ = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    assert np.abs(fk - expect).max() < 1e-9
    assert np.abs(c.positions - expect).max() < 1e-9


def test_cmu_limbs_exactly_and_interpolated_spine_within_a_centimetre():
    c, expect = canonical(read_amc(FIX / "02_01_60f.amc", read_asf(FIX / "02.asf")), "cmu-asf")
    fk, _ = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    err = np.linalg.norm(fk - expect, axis=-1)
    # CMU's lower back and clavicles do not move rigidly with SMPL's pelvis and spine3, so the
    # interpolated spine1 and collars (and what hangs off them) are off by millimetres.
    assert err.max() < 0.01
    for base, mid, end in LIMB_JOINTS:
        relative = (fk[:, end] - fk[:, base]) - (expect[:, end] - expect[:, base])
        assert np.abs(relative).max() < 1e-9


def test_bandai_right_side_mirrors_the_left():
    c, _ = canonical(read_bvh(BANDAI), "bandai")
    med = []
    for limb, (b, m, e) in enumerate(LIMB_JOINTS):
        a = joint_angles(limb_spec(c.offsets, limb), c.local_rotations[:, b], c.local_rotations[:, m], c.local_rotations[:, e])
        med.append(np.degrees(np.median(a, axis=0)))
    for left, right in ((0, 1), (2, 3)):
        # flexion alike; base twist mirrored (sign flips across sides).
        assert abs(med[left][1] - med[right][1]) < 15
        assert abs(med[left][0] + med[right][0]) < 25


@pytest.mark.parametrize("path,asf", [(BANDAI, None), (FIX / "02_01_60f.amc", FIX / "02.asf")])
def test_correction_keeps_end_effectors_and_ranges(path, asf):
    clip, report = load_clip(path, asf=asf)
    raw, _ = canonical(read_bvh(path), "bandai") if asf is None else canonical(read_amc(path, read_asf(asf)), "cmu-asf")
    before, _ = forward_kinematics(raw.offsets, raw.positions[:, 0], raw.local_rotations)
    for limb, (b, m, e) in enumerate(LIMB_JOINTS):
        # Ends stay on the mocap except where the clamped torso took the target out of reach
        # (Bandai fixture: spine3 clamped on 16 frames, 6-7 arm frames out of reach by < 4 mm).
        miss = np.linalg.norm(clip.positions[:, e] - before[:, e], axis=-1)
        flags = report.limit_frames[LIMB_NAMES[limb]]
        assert (miss > 1e-6).sum() <= flags["target_far"] + flags["target_near"]
        assert miss.max() < 0.005
        spec = limb_spec(clip.offsets, limb)
        a = joint_angles(spec, clip.local_rotations[:, b], clip.local_rotations[:, m], clip.local_rotations[:, e])
        for k, (lo, hi) in enumerate(spec.ranges()):
            assert a[:, k].min() >= lo - 1e-9 and a[:, k].max() <= hi + 1e-9
    assert report.moved_max["right_ankle"] < 1e-8
    for j in TORSO_CHAIN:
        local = clip.local_rotations[:, j]
        if j == Joint.HEAD:  # ranges hold in the rig's neutral frame, before the head is levelled
            d = np.asarray(report.calibration["head_level"])
            local = quat_multiply(local, np.broadcast_to(d * [-1, -1, -1, 1], local.shape))
        assert not ball_joint_out_of_range(local, ROM[j]).any()


def test_track_command_writes_a_valid_track(tmp_path):
    out = tmp_path / "walk.json"
    assert main(["track", str(BANDAI), "--out", str(out)]) == 0
    t = read_track(out)
    assert t["frames"] == 60 and t["head"]["device"] == "mocap-head" and t["licence"]["id"] == "CC-BY-NC-4.0"
    clip, _ = load_clip(BANDAI)
    gt = np.array(t["groundTruth"]["positions"]).reshape(60, 22, 3)
    assert np.abs(gt - clip.positions).max() < 1e-9
    head = np.array(t["head"]["positions"]).reshape(60, 3)
    assert np.abs(head - clip.positions[:, Joint.HEAD]).max() < 1e-9
    # An AMC without its skeleton is refused with a message.
    assert main(["track", str(FIX / "02_01_60f.amc"), "--out", str(tmp_path / "x.json")]) == 1
