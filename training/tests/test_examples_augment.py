"""Examples (tracker signals and labels of a clip) and training augmentation: layout, and the
consistency the training relies on: after every clip transform, the trackers of the example
equal what its labels rebuild through forward kinematics and the limb solver."""

import json
from pathlib import Path

import numpy as np
import pytest

from manikin_train import augment, examples
from manikin_train.augment import device_offset, fk_error, mirror, random_clip_augment, rotate_yaw, scale_body, tracker_noise
from manikin_train.body import JOINT_COUNT, Joint
from manikin_train.dataset import load_clip
from manikin_train.examples import FEATURE_LAYOUT, TORSO_JOINTS, TRACKER_JOINTS, check_example, layout_json, make_example, pose_from_labels
from manikin_train.retarget import forward_kinematics
from manikin_train.rotations import quat_to_matrix

FIXTURES = Path(__file__).parent / "fixtures" / "mocap"
TOL = 1e-5  # metres, the tolerance for trackers against their rebuilt joints
MID_TOL_F32 = 5e-4  # elbows/knees of nearly straight limbs from float32 labels (see make_example)
_CLIPS: dict = {}


def clip_of(name: str):
    if name not in _CLIPS:
        if name == "bandai":
            _CLIPS[name] = load_clip(FIXTURES / "bandai_walk_normal_001_60f.bvh")[0]
        else:
            _CLIPS[name] = load_clip(FIXTURES / "02_01_60f.amc", asf=FIXTURES / "02.asf")[0]
    return _CLIPS[name]


CLIPS = ["bandai", "cmu"]


def rot_angle(qa, qb) -> np.ndarray:
    """Angle (rad) between rotations given as quaternions (sign-blind)."""
    qa = np.asarray(qa, np.float64)
    qb = np.asarray(qb, np.float64)
    qa = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    d = np.abs(np.sum(qa * qb, axis=-1))
    return 2 * np.arccos(np.clip(d, 0.0, 1.0))


def assert_labels_rebuild_trackers(clip, *, float_dtype=np.float32) -> None:
    """make_example of the clip: its trackers (head, wrists; ankles and toes of the 5-point task)
    equal the joints rebuilt from root_position + offsets + root/torso rotations + the limb
    solver on the labels (swivel, wrist trackers, ankle targets and toe directions)."""
    assert fk_error(clip) < 1e-9, "the clip itself must be valid: positions = FK of its rotations"
    ex = make_example(clip, float_dtype=float_dtype)
    check_example(ex, float_dtype=float_dtype)
    wp, wq = pose_from_labels(ex)
    idx = list(TRACKER_JOINTS)
    pos_err = np.linalg.norm(wp[:, idx] - ex["tracker_positions"], axis=-1).max()
    assert pos_err < TOL, f"trackers vs rebuilt joints: {pos_err:.3g} m"
    rot_err = rot_angle(wq[:, idx], ex["tracker_rotations"]).max()
    assert rot_err < 1e-4, f"tracker rotations vs rebuilt joints: {np.degrees(rot_err):.3g} deg"
    for name, joints in (("feet_positions", examples.ANKLE_JOINTS), ("toe_positions", examples.TOE_JOINTS), ("ankle_targets", examples.ANKLE_JOINTS)):
        err = np.linalg.norm(wp[:, list(joints)] - ex[name], axis=-1).max()
        assert err < TOL, f"{name} vs rebuilt joints: {err:.3g} m"
    # Every joint against FK of the clip: exact in float64; in float32 only the mid joints of
    # nearly straight limbs may move (see make_example).
    fk, _ = forward_kinematics(clip.offsets, clip.positions[:, 0], clip.local_rotations)
    err = np.linalg.norm(wp - fk, axis=-1).max(axis=0)
    mids = [Joint.LEFT_ELBOW, Joint.RIGHT_ELBOW, Joint.LEFT_KNEE, Joint.RIGHT_KNEE]
    others = [j for j in range(JOINT_COUNT) if j not in mids]
    assert err[others].max() < TOL, f"rebuilt joints vs FK: {dict(zip(others, err[others]))}"
    assert err[mids].max() < (TOL if float_dtype == np.float64 else MID_TOL_F32), f"elbows/knees vs FK: {err[mids]}"


# ------------------------------------------------------------------------------------------------
# Layout.
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", CLIPS)
def test_shapes_and_dtypes_follow_the_layout(name):
    clip = clip_of(name)
    ex = make_example(clip)
    assert set(ex) == set(FEATURE_LAYOUT)
    t = clip.frames
    for key, spec in FEATURE_LAYOUT.items():
        want = ((t,) if spec["per_frame"] else ()) + tuple(spec["shape"])
        assert ex[key].shape == want, key
        assert ex[key].dtype == np.dtype(spec["dtype"]), key
        assert np.isfinite(ex[key]).all() if ex[key].dtype != bool else True
    assert ex["contacts"].dtype == bool
    assert ex["torso_rotations"].shape[1] == len(TORSO_JOINTS)
    assert float(ex["fps"]) == pytest.approx(clip.fps)
    check_example(ex)
    doc = json.loads(layout_json())
    assert doc["features"]["tracker_positions"]["shape"] == [3, 3]
    assert doc["torso_joints"] == ["spine1", "spine2", "spine3", "neck", "head", "left_collar", "right_collar"]


def test_check_example_refuses_a_wrong_shape():
    ex = make_example(clip_of("cmu"))
    ex["swivel"] = ex["swivel"][:, :3]
    with pytest.raises(ValueError, match="swivel"):
        check_example(ex)


@pytest.mark.parametrize("name", CLIPS)
def test_example_values(name):
    clip = clip_of(name)
    ex = make_example(clip)
    cs = ex["swivel_cos_sin"].astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(cs, axis=-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.arctan2(cs[..., 1], cs[..., 0]), ex["swivel"], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(ex["toe_directions"], axis=-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(ex["tracker_rotations"], axis=-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(ex["tracker_positions"], clip.positions[:, list(TRACKER_JOINTS)], atol=1e-6)
    np.testing.assert_allclose(ex["root_position"], clip.positions[:, 0], atol=1e-6)
    np.testing.assert_allclose(ex["ankle_targets"], ex["feet_positions"])
    # Torso labels are the clip's local rotations; the root rotation is the pelvis' own.
    np.testing.assert_allclose(ex["torso_rotations"], clip.local_rotations[:, list(TORSO_JOINTS)], atol=1e-7)
    assert rot_angle(ex["root_rotation"], clip.local_rotations[:, 0]).max() < 1e-3


# ------------------------------------------------------------------------------------------------
# Consistency: trackers equal what the labels rebuild, for each transform.
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", CLIPS)
@pytest.mark.parametrize("float_dtype", [np.float32, np.float64])
def test_labels_rebuild_trackers_untransformed(name, float_dtype):
    assert_labels_rebuild_trackers(clip_of(name), float_dtype=float_dtype)


@pytest.mark.parametrize("name", CLIPS)
@pytest.mark.parametrize("angle", [0.7, -2.5, np.pi])
def test_labels_rebuild_trackers_after_yaw(name, angle):
    clip = clip_of(name)
    turned = rotate_yaw(clip, angle)
    assert_labels_rebuild_trackers(turned)
    # Local rotations below the pelvis, and so the swivels, do not change.
    a, b = make_example(clip, float_dtype=np.float64), make_example(turned, float_dtype=np.float64)
    np.testing.assert_allclose(b["swivel"], a["swivel"], atol=1e-9)
    np.testing.assert_allclose(b["tracker_positions"][..., 1], a["tracker_positions"][..., 1], atol=1e-12)


@pytest.mark.parametrize("name", CLIPS)
def test_labels_rebuild_trackers_after_mirror(name):
    clip = clip_of(name)
    m = mirror(clip)
    # A valid clip whose FK equals the mirrored positions.
    fk, _ = forward_kinematics(m.offsets, m.positions[:, 0], m.local_rotations)
    want = clip.positions[:, list(augment.MIRROR_PERMUTATION)] * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(fk, want, atol=1e-9)
    assert_labels_rebuild_trackers(m)
    # Left wrist tracker of the mirror is the reflected right wrist of the original.
    a, b = make_example(clip, float_dtype=np.float64), make_example(m, float_dtype=np.float64)
    left, right = TRACKER_JOINTS.index(Joint.LEFT_WRIST), TRACKER_JOINTS.index(Joint.RIGHT_WRIST)
    np.testing.assert_allclose(b["tracker_positions"][:, left], a["tracker_positions"][:, right] * [-1, 1, 1], atol=1e-9)
    # The swivel references are mirror images, so the mirrored limb has the same swivel.
    np.testing.assert_allclose(b["swivel"], a["swivel"][:, [1, 0, 3, 2]], atol=1e-6)
    np.testing.assert_array_equal(b["contacts"], a["contacts"][:, ::-1])


@pytest.mark.parametrize("name", CLIPS)
@pytest.mark.parametrize("factor,segments", [(0.8, None), (1.2, None), (1.0, {"upper_arm": 1.1, "forearm": 0.9, "thigh": 1.15, "shank": 0.9, "torso": 1.05}), (0.9, {"foot": 1.2, "hips": 0.8, "head": 1.1, "shoulders": 1.2})])
def test_labels_rebuild_trackers_after_scale(name, factor, segments):
    clip = clip_of(name)
    s = scale_body(clip, factor, segments)
    assert_labels_rebuild_trackers(s)
    # Same local rotations, new bone lengths.
    np.testing.assert_array_equal(s.local_rotations, clip.local_rotations)
    np.testing.assert_allclose(np.linalg.norm(s.offsets, axis=-1), np.linalg.norm(clip.offsets, axis=-1) * augment.segment_factors(factor, segments), rtol=1e-12)
    # Feet stay on the floor: the low toe height keeps its place (scaled with the legs).
    def low(c):
        return np.percentile(c.positions[:, [Joint.LEFT_FOOT, Joint.RIGHT_FOOT], 1].min(axis=1), augment.FLOOR_PERCENTILE)

    k = augment._leg_height(s.offsets) / augment._leg_height(clip.offsets)
    assert low(s) == pytest.approx(low(clip) * k, abs=1e-9)
    if segments is None:
        np.testing.assert_allclose(s.positions, clip.positions * factor, atol=1e-9)


@pytest.mark.parametrize("name", CLIPS)
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_labels_rebuild_trackers_after_random_compositions(name, seed):
    rng = np.random.default_rng(seed)
    clip = clip_of(name)
    steps = [
        lambda c: rotate_yaw(c, rng.uniform(-np.pi, np.pi)),
        mirror,
        lambda c: scale_body(c, rng.uniform(0.8, 1.2), {k: float(np.exp(rng.normal(0, 0.08))) for k in augment.SEGMENTS}),
        lambda c: augment.perturb_torso(c, rng),
        lambda c: augment.perturb_limbs(c, rng),
    ]
    for i in rng.permutation(len(steps)).tolist() + rng.integers(0, len(steps), size=2).tolist():
        clip = steps[i](clip)
    assert_labels_rebuild_trackers(clip)
    assert_labels_rebuild_trackers(random_clip_augment(clip_of(name), np.random.default_rng(seed)))


# ------------------------------------------------------------------------------------------------
# Identities.
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", CLIPS)
def test_mirror_twice_is_identity(name):
    clip = clip_of(name)
    back = mirror(mirror(clip))
    for a, b in ((back.positions, clip.positions), (back.local_rotations, clip.local_rotations), (back.offsets, clip.offsets)):
        np.testing.assert_allclose(a, b, atol=1e-9, rtol=0)


@pytest.mark.parametrize("name", CLIPS)
def test_yaw_full_turn_is_identity(name):
    clip = clip_of(name)
    back = rotate_yaw(clip, 2 * np.pi)
    np.testing.assert_allclose(back.positions, clip.positions, atol=1e-9, rtol=0)
    np.testing.assert_allclose(back.offsets, clip.offsets, atol=0, rtol=0)
    assert rot_angle(back.local_rotations, clip.local_rotations).max() < 1e-7
    np.testing.assert_allclose(quat_to_matrix(back.local_rotations), quat_to_matrix(clip.local_rotations), atol=1e-9, rtol=0)
    # And turns add up.
    two = rotate_yaw(rotate_yaw(clip, 0.4), 1.1)
    np.testing.assert_allclose(two.positions, rotate_yaw(clip, 1.5).positions, atol=1e-9)


@pytest.mark.parametrize("name", CLIPS)
def test_scale_one_is_identity(name):
    clip = clip_of(name)
    same = scale_body(clip, 1.0)
    np.testing.assert_allclose(same.positions, clip.positions, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(same.offsets, clip.offsets)
    np.testing.assert_array_equal(same.local_rotations, clip.local_rotations)
    same = scale_body(clip, 1.0, {k: 1.0 for k in augment.SEGMENTS})
    np.testing.assert_allclose(same.positions, clip.positions, atol=1e-9, rtol=0)


def test_transforms_do_not_touch_their_input():
    clip = clip_of("cmu")
    before = (clip.positions.copy(), clip.local_rotations.copy(), clip.offsets.copy())
    rotate_yaw(clip, 1.0)
    mirror(clip)
    scale_body(clip, 1.1, {"thigh": 1.2})
    augment.perturb_torso(clip, np.random.default_rng(0))
    augment.perturb_limbs(clip, np.random.default_rng(0))
    ex = make_example(clip)
    saved = {k: v.copy() for k, v in ex.items()}
    tracker_noise(ex, np.random.default_rng(0))
    device_offset(ex, np.random.default_rng(0))
    for a, b in zip(before, (clip.positions, clip.local_rotations, clip.offsets)):
        np.testing.assert_array_equal(a, b)
    for k in ex:
        np.testing.assert_array_equal(ex[k], saved[k])


def test_scale_refuses_bad_factors():
    with pytest.raises(ValueError, match="unknown segments"):
        scale_body(clip_of("cmu"), 1.0, {"tail": 2.0})
    with pytest.raises(ValueError):
        scale_body(clip_of("cmu"), -1.0)


# ------------------------------------------------------------------------------------------------
# Noise and device offsets on examples.
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", CLIPS)
def test_noise_is_seeded(name):
    ex = make_example(clip_of(name))
    for fn in (tracker_noise, device_offset):
        a = fn(ex, np.random.default_rng(7))
        b = fn(ex, np.random.default_rng(7))
        c = fn(ex, np.random.default_rng(8))
        for k in ex:
            np.testing.assert_array_equal(a[k], b[k])
            assert a[k].dtype == ex[k].dtype and a[k].shape == ex[k].shape
        assert not np.array_equal(a["tracker_positions"], c["tracker_positions"])
        check_example(a)
        # Labels are untouched.
        for k, spec in FEATURE_LAYOUT.items():
            if spec["role"] != "input":
                np.testing.assert_array_equal(a[k], ex[k])


def test_noise_sizes():
    ex = make_example(clip_of("cmu"))
    n = tracker_noise(ex, np.random.default_rng(0), pos_sigma=0.01, rot_sigma_deg=2.0)
    d = (n["tracker_positions"] - ex["tracker_positions"]).astype(np.float64)
    assert np.std(d) == pytest.approx(0.01, rel=0.15)
    ang = np.degrees(rot_angle(n["tracker_rotations"], ex["tracker_rotations"]))
    # |rotation vector| of 3 N(0, s) components: mean s * sqrt(8 / pi).
    assert ang.mean() == pytest.approx(2.0 * np.sqrt(8 / np.pi), rel=0.15)
    np.testing.assert_allclose(np.linalg.norm(n["tracker_rotations"], axis=-1), 1.0, atol=1e-6)
    zero = tracker_noise(ex, np.random.default_rng(0), pos_sigma=0.0, rot_sigma_deg=0.0, feet=False)
    np.testing.assert_allclose(zero["tracker_positions"], ex["tracker_positions"])
    assert rot_angle(zero["tracker_rotations"], ex["tracker_rotations"]).max() < 1e-3


def test_device_offset_is_fixed_in_the_tracker_frame():
    ex = make_example(clip_of("bandai"))
    o = device_offset(ex, np.random.default_rng(3), pos_sigma=0.03, rot_sigma_deg=10.0)
    p, q = ex["tracker_positions"].astype(np.float64), ex["tracker_rotations"].astype(np.float64)
    p2, q2 = o["tracker_positions"].astype(np.float64), o["tracker_rotations"].astype(np.float64)
    r = quat_to_matrix(q)
    # The offset expressed in the tracker's frame is the same every frame.
    local_shift = np.einsum("tkji,tkj->tki", r, p2 - p)
    np.testing.assert_allclose(local_shift, np.broadcast_to(local_shift[0], local_shift.shape), atol=1e-5)
    assert np.linalg.norm(local_shift[0], axis=-1).min() > 0
    rel = np.einsum("tkji,tkjl->tkil", r, quat_to_matrix(q2))
    np.testing.assert_allclose(rel, np.broadcast_to(rel[0], rel.shape), atol=1e-5)
    # Feet inputs and labels stay.
    np.testing.assert_array_equal(o["feet_positions"], ex["feet_positions"])
    np.testing.assert_array_equal(o["root_position"], ex["root_position"])


def test_quaternion_labels_do_not_jump_sign():
    from manikin_train.dataset import load_clip
    from manikin_train.examples import make_example

    clip, _ = load_clip(FIXTURES / "bandai_walk_normal_001_60f.bvh")
    e = make_example(clip)
    for name in ("root_rotation", "torso_rotations", "tracker_rotations"):
        q = e[name].astype(np.float64)
        assert np.all(np.sum(q[1:] * q[:-1], axis=-1) >= 0), name
