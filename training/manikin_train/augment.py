"""Training-time augmentation (numpy, pure: every function returns a new object).

On clips (`retarget.CanonicalMotion`), before `examples.make_example`:
- `rotate_yaw`: a turn about the vertical axis through the origin;
- `mirror`: left-right reflection across the x = 0 plane (a different, equally valid person);
- `scale_body`: other bone lengths, the same local rotations, feet kept on the floor;
- `time_warp`: the clip played faster or slower (0.8-1.25x in training), resampled to a rate by
  interpolating the root and slerping each local rotation;
- `perturb_torso`: pose-space variation of a real clip: smooth, slow random bends and twists of
  the spine, neck and head (leaning, bending, looking around) within their ranges of motion,
  the limbs carried along; the trackers follow from the perturbed body.
- `perturb_limbs`: the same for the limbs: shoulders turned and elbows bent (the hands
  elsewhere) and crouching (knees bent, hips and ankles by half, the root lowered onto the feet);
Each keeps the clip valid: its positions are forward kinematics of its rotations and offsets, so
the example made from it has trackers equal to what its labels rebuild
(tests/test_examples_augment.py checks it for each transform and random compositions).

On examples (dicts of `examples.FEATURE_LAYOUT`), after `make_example`, acting on the inputs
only (labels keep the truth):
- `tracker_noise`: white noise per frame on tracker positions and rotations;
- `device_offset`: one fixed random grip/headset offset per clip, in each tracker's own frame.

Randomness comes only from the `rng` argument (`numpy.random.Generator`), so a seed gives the
same output every time. `random_clip_augment` draws a composition of the clip transforms.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping, Optional

import numpy as np

from .body import JOINT_COUNT, JOINT_NAMES, Joint
from .examples import TRACKER_JOINTS
from .retarget import FLOOR_PERCENTILE, CanonicalMotion, forward_kinematics
from .rotations import canonical, quat_from_axis_angle, quat_multiply, quat_normalize, quat_rotate

#: Joint index each joint trades places with under `mirror` (left <-> right, centre stays).
MIRROR_PERMUTATION: tuple[int, ...] = tuple(
    JOINT_NAMES.index(n.replace("left_", "right_") if n.startswith("left_") else n.replace("right_", "left_"))
    for n in JOINT_NAMES
)
_REFLECT = np.array([-1.0, 1.0, 1.0])  # x -> -x
_QREFLECT = np.array([1.0, -1.0, -1.0, 1.0])  # rotation reflected across the YZ plane

#: Body segments `scale_body` can scale separately: name -> joints whose rest offset (from the
#: parent) is that segment. Both sides together, so a body stays symmetric.
SEGMENTS: dict[str, tuple[Joint, ...]] = {
    "torso": (Joint.SPINE1, Joint.SPINE2, Joint.SPINE3, Joint.NECK, Joint.LEFT_COLLAR, Joint.RIGHT_COLLAR),
    "head": (Joint.HEAD,),
    "shoulders": (Joint.LEFT_SHOULDER, Joint.RIGHT_SHOULDER),
    "upper_arm": (Joint.LEFT_ELBOW, Joint.RIGHT_ELBOW),
    "forearm": (Joint.LEFT_WRIST, Joint.RIGHT_WRIST),
    "hips": (Joint.LEFT_HIP, Joint.RIGHT_HIP),
    "thigh": (Joint.LEFT_KNEE, Joint.RIGHT_KNEE),
    "shank": (Joint.LEFT_ANKLE, Joint.RIGHT_ANKLE),
    "foot": (Joint.LEFT_FOOT, Joint.RIGHT_FOOT),
}
# The pelvis-to-ankle chain of each leg (for the root's scale).
_LEGS = ((Joint.LEFT_HIP, Joint.LEFT_KNEE, Joint.LEFT_ANKLE), (Joint.RIGHT_HIP, Joint.RIGHT_KNEE, Joint.RIGHT_ANKLE))
_TOES = [int(Joint.LEFT_FOOT), int(Joint.RIGHT_FOOT)]
#: Percentile of the lowest toe height that `scale_body` keeps on the floor (as retarget does).


def _slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per-row slerp of unit quaternions a, b (N, ..., 4) by t (N,), on the shorter arc."""
    t = t.reshape((-1,) + (1,) * (a.ndim - 1))
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0, -b, b)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-6
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(small, 1.0, sin))
    wb = np.where(small, t, np.sin(t * theta) / np.where(small, 1.0, sin))
    return quat_normalize(wa * a + wb * b)


def time_warp(clip: CanonicalMotion, speed: float, fps: float | None = None) -> CanonicalMotion:
    """The clip played `speed` times as fast, sampled at `fps` (default: the clip's own): frame
    k of the result is the clip at time k * speed / fps, the root interpolated linearly and each
    local rotation slerped between the two nearest frames; positions by forward kinematics."""
    fps = float(fps or clip.fps)
    if not (speed > 0 and np.isfinite(speed)):
        raise ValueError(f"time_warp: speed must be positive, got {speed}")
    src = np.arange(0.0, (clip.frames - 1) / clip.fps + 1e-9, speed / fps) * clip.fps
    i0 = np.minimum(np.floor(src).astype(int), clip.frames - 1)
    i1 = np.minimum(i0 + 1, clip.frames - 1)
    t = src - i0
    root = (1.0 - t)[:, None] * clip.positions[i0, 0] + t[:, None] * clip.positions[i1, 0]
    local = _slerp(np.asarray(clip.local_rotations[i0], np.float64), np.asarray(clip.local_rotations[i1], np.float64), t)
    positions, _ = forward_kinematics(clip.offsets, root, local)
    return replace(clip, fps=fps, positions=positions, local_rotations=local, offsets=np.array(clip.offsets, dtype=np.float64), labels=dict(clip.labels))


#: Joints `perturb_torso` bends, with the largest bend (degrees) about each of the joint's
#: (twist, sagittal, lateral) axes: about a third of each range, so the sum stays human.
TORSO_PERTURBATION = {Joint.SPINE1: (5.0, 15.0, 7.0), Joint.SPINE2: (8.0, 12.0, 8.0), Joint.SPINE3: (5.0, 8.0, 5.0),
                      Joint.NECK: (20.0, 12.0, 8.0), Joint.HEAD: (15.0, 10.0, 6.0)}


def _smooth_noise(rng: np.random.Generator, frames: int, fps: float, slowest_s: float = 6.0, fastest_s: float = 1.5) -> np.ndarray:
    """(frames,) a sum of three sinusoids with random periods in [fastest_s, slowest_s] and
    phases, scaled to peak at most 1: slow, smooth motion."""
    t = np.arange(frames) / fps
    out = np.zeros(frames)
    for _ in range(3):
        period = rng.uniform(fastest_s, slowest_s)
        out += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * t / period + rng.uniform(0, 2 * np.pi))
    peak = np.abs(out).max()
    return out / max(peak, 1.0) if peak > 1.0 else out


def perturb_torso(clip: CanonicalMotion, rng: np.random.Generator, amount: float = 1.0) -> CanonicalMotion:
    """The clip with smooth random bends of the torso joints (TORSO_PERTURBATION times
    `amount`), each applied in the joint's own (twist, sagittal, lateral) axes and then
    clamped into its range of motion (`correction.clamp_ball_joint`). The root stays, the legs
    and arms keep their local rotations (the arms follow the chest, the feet stay on the
    floor); the clip's positions are forward kinematics of the result."""
    from .body import ROM
    from .correction import clamp_ball_joint

    local = np.array(clip.local_rotations, dtype=np.float64)
    for j, amplitudes in TORSO_PERTURBATION.items():
        rom = ROM[j]
        twist_axis = np.asarray(rom.twist_axis, float)
        swing_axis = np.asarray(rom.swing_axis, float)
        axes = (twist_axis, swing_axis, np.cross(twist_axis, swing_axis))
        q = local[:, j]
        for axis, amp in zip(axes, amplitudes):
            angle = np.radians(amp * amount) * _smooth_noise(rng, clip.frames, clip.fps)
            q = quat_multiply(q, quat_from_axis_angle(axis, angle))
        local[:, j], _ = clamp_ball_joint(canonical(quat_normalize(q)), rom)
    positions, _ = forward_kinematics(clip.offsets, clip.positions[:, 0], local)
    return replace(clip, positions=positions, local_rotations=local, offsets=np.array(clip.offsets, dtype=np.float64), labels=dict(clip.labels))


#: `perturb_limbs`: the largest added shoulder turn (degrees) about its (twist, swing, swing2)
#: axes, the largest added elbow bend, and the deepest added crouch (knee flexion; the hips and
#: ankles take half of it each way, so thigh and shank lean and the foot stays flat).
SHOULDER_PERTURBATION = (15.0, 20.0, 20.0)
ELBOW_PERTURBATION = 30.0
CROUCH_MAX_DEG = 50.0
_FEET = [int(Joint.LEFT_ANKLE), int(Joint.RIGHT_ANKLE), int(Joint.LEFT_FOOT), int(Joint.RIGHT_FOOT)]


def _add_hinge(q: np.ndarray, hinge: np.ndarray, rest_dir: np.ndarray, delta: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Mid-joint rotations q (N, 4) = R(hinge, theta) * (a twist about `rest_dir`) bent by `delta`
    (N,) radians more about `hinge`, theta + delta held within [lo, hi]; and the bend added."""
    bent = quat_rotate(q, np.broadcast_to(rest_dir, q[:, :3].shape))
    perp = np.cross(hinge, rest_dir)
    theta = np.arctan2(bent @ perp, bent @ rest_dir)
    d = np.clip(theta + delta, lo, hi) - np.clip(theta, lo, hi)
    return canonical(quat_normalize(quat_multiply(quat_from_axis_angle(hinge, d), q))), d


def perturb_limbs(clip: CanonicalMotion, rng: np.random.Generator, amount: float = 1.0) -> CanonicalMotion:
    """The clip with smooth random changes of the limbs' poses within their ranges: each
    shoulder turned (SHOULDER_PERTURBATION, clamped into its range) and each elbow bent more or
    less (ELBOW_PERTURBATION, held in 0..150 deg), so the hands (and so the trackers) are
    elsewhere; and crouching: both knees bent up to a random depth (at most CROUCH_MAX_DEG),
    the hips flexed and the ankles dorsiflexed by half as much so thigh and shank lean and the
    feet stay flat, and the root moved each frame so the lowest foot joint keeps its height and
    the ankles, on average, their place on the floor (the hips sit back).
    Bends and crouch vary slowly (`_smooth_noise`); `amount` scales them all. The limbs are then
    re-solved onto their new hands and feet (`correction.correct`, as every clip of the data
    is), so each joint is in the solver's ranges. The head comes down with the crouch: the
    trackers follow from the body."""
    from .body import ROM
    from .correction import clamp_ball_joint, correct
    from .limb_spec import limb_spec

    local = np.array(clip.local_rotations, dtype=np.float64)
    offsets = np.asarray(clip.offsets, dtype=np.float64)
    n, fps = clip.frames, clip.fps
    for shoulder in (Joint.LEFT_SHOULDER, Joint.RIGHT_SHOULDER):
        rom = ROM[shoulder]
        t = np.asarray(rom.twist_axis, float)
        s1 = np.asarray(rom.swing_axis, float)
        q = local[:, shoulder]
        for axis, amp in zip((t, s1, np.cross(t, s1)), SHOULDER_PERTURBATION):
            q = quat_multiply(quat_from_axis_angle(axis, np.radians(amp * amount) * _smooth_noise(rng, n, fps)), q)
        local[:, shoulder], _ = clamp_ball_joint(canonical(quat_normalize(q)), rom)
    specs = [limb_spec(offsets, limb) for limb in range(4)]
    for limb, mid in ((0, Joint.LEFT_ELBOW), (1, Joint.RIGHT_ELBOW)):
        sp = specs[limb]
        delta = np.radians(ELBOW_PERTURBATION * amount) * _smooth_noise(rng, n, fps)
        local[:, mid], _ = _add_hinge(local[:, mid], sp.hinge, sp.o2n, delta, 0.0, np.radians(150.0))
    depth = np.radians(rng.uniform(0.0, CROUCH_MAX_DEG * amount)) * np.clip(_smooth_noise(rng, n, fps), 0.0, 1.0)
    if depth.any():
        for limb, (hip, knee, ankle) in ((2, _LEGS[0]), (3, _LEGS[1])):
            sp = specs[limb]
            # What the knee took (its range may stop it) the hip and the ankle share.
            local[:, knee], took = _add_hinge(local[:, knee], sp.hinge, sp.o2n, depth, 0.0, np.radians(150.0))
            for j in (hip, ankle):
                q = quat_multiply(quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), -0.5 * took), local[:, j])
                local[:, j], _ = clamp_ball_joint(canonical(quat_normalize(q)), ROM[j])
    root = np.array(clip.positions[:, 0], dtype=np.float64)
    positions, _ = forward_kinematics(offsets, root, local)
    # The limbs re-solved by the solver onto the new hands and feet, as the data pipeline solves
    # every clip: the hinges, twists and swings in the solver's own ranges exactly (the bends
    # above are in the joints' rest axes, which the hips' and ankles' clamps only approximate).
    local = correct(replace(clip, positions=positions, local_rotations=local, offsets=offsets))[0].local_rotations
    positions, _ = forward_kinematics(offsets, root, local)
    before = np.asarray(clip.positions, dtype=np.float64)
    shift = np.zeros((n, 3))
    # Down until the lowest foot joint is as high as it was; back (the hips sit back) until the
    # ankles are, on average, where they were horizontally.
    shift[:, 1] = before[:, _FEET, 1].min(axis=1) - positions[:, _FEET, 1].min(axis=1)
    shift[:, [0, 2]] = (before[:, _FEET[:2]][..., [0, 2]] - positions[:, _FEET[:2]][..., [0, 2]]).mean(axis=1)
    positions += shift[:, None]
    return replace(clip, positions=positions, local_rotations=local, offsets=offsets, labels=dict(clip.labels))


def _yaw_quat(angle: float) -> np.ndarray:
    return quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.asarray(float(angle)))


def rotate_yaw(clip: CanonicalMotion, angle: float) -> CanonicalMotion:
    """The clip turned by `angle` radians about the vertical (y) axis through the origin: the
    root position and the pelvis rotation turn, every other rotation is local and stays."""
    q = _yaw_quat(angle)
    local = np.array(clip.local_rotations, dtype=np.float64)
    local[:, 0] = canonical(quat_multiply(q, local[:, 0]))
    positions = quat_rotate(q, np.asarray(clip.positions, dtype=np.float64))
    return replace(clip, positions=positions, local_rotations=local, offsets=np.array(clip.offsets, dtype=np.float64), labels=dict(clip.labels))


def mirror(clip: CanonicalMotion) -> CanonicalMotion:
    """The clip reflected left-right across the x = 0 plane: left and right joints trade places,
    positions and offsets go x -> -x, rotations (x, y, z, w) -> (x, -y, -z, w) (the reflection
    M R M of a rotation R, M = diag(-1, 1, 1)). Forward kinematics commutes with it, so the
    result is a valid clip whose FK equals the mirrored positions."""
    perm = list(MIRROR_PERMUTATION)
    positions = np.asarray(clip.positions, dtype=np.float64)[:, perm] * _REFLECT
    local = np.asarray(clip.local_rotations, dtype=np.float64)[:, perm] * _QREFLECT
    offsets = np.asarray(clip.offsets, dtype=np.float64)[perm] * _REFLECT
    return replace(clip, positions=positions, local_rotations=local, offsets=offsets, labels=dict(clip.labels))


def segment_factors(factor: float = 1.0, segments: Optional[Mapping[str, float]] = None) -> np.ndarray:
    """(22,) scale of each joint's rest offset: `factor` times the segment's own factor."""
    segments = dict(segments or {})
    unknown = set(segments) - set(SEGMENTS)
    if unknown:
        raise ValueError(f"scale_body: unknown segments {sorted(unknown)} (known: {sorted(SEGMENTS)})")
    s = np.full(JOINT_COUNT, float(factor))
    for name, k in segments.items():
        if not np.isfinite(k) or k <= 0:
            raise ValueError(f"scale_body: segment {name!r} factor must be a finite positive number, got {k!r}")
        s[list(SEGMENTS[name])] *= float(k)
    if not (np.isfinite(s).all() and (s > 0).all()):
        raise ValueError(f"scale_body: factor must be a finite positive number, got {factor!r}")
    return s


def _leg_height(offsets: np.ndarray) -> float:
    return float(np.mean([-sum(offsets[j][1] for j in leg) for leg in _LEGS]))


def scale_body(clip: CanonicalMotion, factor: float = 1.0, segments: Optional[Mapping[str, float]] = None) -> CanonicalMotion:
    """The clip on a body with scaled bone lengths (`factor` for all, times `segments[name]` for
    the SEGMENTS named), re-run through forward kinematics with the same local rotations.

    The root trajectory (horizontal too, so planted feet stay planted) scales with the rest leg
    height (pelvis to ankle); then a constant vertical shift keeps the clip's low toe height
    (its FLOOR_PERCENTILE-th percentile, scaled likewise) where it was, so the feet stay on the
    floor. With one `factor` that is exactly every position times `factor`."""
    s = segment_factors(factor, segments)
    old = np.asarray(clip.offsets, dtype=np.float64)
    offsets = old * s[:, None]
    k = _leg_height(offsets) / _leg_height(old)
    root = np.asarray(clip.positions[:, 0], dtype=np.float64) * k
    local = np.array(clip.local_rotations, dtype=np.float64)
    positions, _ = forward_kinematics(offsets, root, local)
    low_old = np.percentile(np.asarray(clip.positions)[:, _TOES, 1].min(axis=1), FLOOR_PERCENTILE) * k
    low_new = np.percentile(positions[:, _TOES, 1].min(axis=1), FLOOR_PERCENTILE)
    positions[..., 1] += low_old - low_new
    return replace(clip, positions=positions, local_rotations=local, offsets=offsets, labels=dict(clip.labels))


def fk_error(clip: CanonicalMotion) -> float:
    """Largest distance (m) between the clip's positions and forward kinematics of its rotations
    (0 for a valid clip, up to rounding)."""
    p, _ = forward_kinematics(np.asarray(clip.offsets, dtype=np.float64), np.asarray(clip.positions[:, 0], dtype=np.float64), np.asarray(clip.local_rotations, dtype=np.float64))
    return float(np.abs(p - clip.positions).max()) if clip.frames else 0.0


def random_clip_augment(
    clip: CanonicalMotion,
    rng: np.random.Generator,
    *,
    yaw: bool = True,
    mirror_p: float = 0.5,
    scale_range: tuple[float, float] = (0.85, 1.15),
    segment_sigma: float = 0.05,
) -> CanonicalMotion:
    """A random composition: uniform yaw, a mirror with probability `mirror_p`, an overall body
    scale uniform in `scale_range` and each segment's own factor exp(N(0, segment_sigma))."""
    out = clip
    if mirror_p > 0 and rng.random() < mirror_p:
        out = mirror(out)
    lo, hi = scale_range
    factor = float(rng.uniform(lo, hi))
    segments = {name: float(np.exp(rng.normal(0.0, segment_sigma))) for name in SEGMENTS} if segment_sigma > 0 else None
    if factor != 1.0 or segments:
        out = scale_body(out, factor, segments)
    if yaw:
        out = rotate_yaw(out, float(rng.uniform(-np.pi, np.pi)))
    return out


# --------------------------------------------------------------------------------------------
# On examples.
# --------------------------------------------------------------------------------------------


def _per_tracker(value, name: str) -> np.ndarray:
    v = np.broadcast_to(np.asarray(value, dtype=np.float64), (len(TRACKER_JOINTS),)).copy()
    if not (np.isfinite(v).all() and (v >= 0).all()):
        raise ValueError(f"{name} must be finite and non-negative (one value or one per tracker), got {value!r}")
    return v


def _small_rotations(rng: np.random.Generator, shape: tuple[int, ...], sigma_rad: np.ndarray) -> np.ndarray:
    """Rotations by rotation vectors with N(0, sigma) components, sigma per tracker (last axis of shape)."""
    rv = rng.normal(size=shape + (3,)) * sigma_rad[:, None]
    angle = np.linalg.norm(rv, axis=-1)
    axis = rv / np.where(angle > 0, angle, 1.0)[..., None]
    return quat_from_axis_angle(axis, angle)


def _copy(example: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in example.items()}


def tracker_noise(
    example: Mapping[str, np.ndarray],
    rng: np.random.Generator,
    pos_sigma=0.002,
    rot_sigma_deg=0.5,
    *,
    feet: bool = True,
) -> dict[str, np.ndarray]:
    """A copy of `example` with independent per-frame noise on the inputs: N(0, pos_sigma) m on
    each coordinate of the tracker positions (and, with `feet`, the ankle and toe inputs of the
    5-point task), and a rotation by a N(0, rot_sigma_deg) rotation vector applied in each
    tracker's own frame. `pos_sigma`/`rot_sigma_deg`: one value or one per tracker (head, left
    wrist, right wrist). Labels are left as they are."""
    ps = _per_tracker(pos_sigma, "tracker_noise: pos_sigma")
    rs = np.radians(_per_tracker(rot_sigma_deg, "tracker_noise: rot_sigma_deg"))
    out = _copy(example)
    pos = np.asarray(example["tracker_positions"], dtype=np.float64)
    rot = np.asarray(example["tracker_rotations"], dtype=np.float64)
    t = pos.shape[0]
    pos = pos + rng.normal(size=pos.shape) * ps[:, None]
    rot = canonical(quat_normalize(quat_multiply(rot, _small_rotations(rng, (t, len(TRACKER_JOINTS)), rs))))
    out["tracker_positions"] = pos.astype(example["tracker_positions"].dtype)
    out["tracker_rotations"] = rot.astype(example["tracker_rotations"].dtype)
    if feet:
        sigma = float(np.mean(ps))
        for name in ("feet_positions", "toe_positions"):
            a = np.asarray(example[name], dtype=np.float64)
            out[name] = (a + rng.normal(size=a.shape) * sigma).astype(example[name].dtype)
    return out


#: Sigmas of a device's fixed offset from its joint, per tracker (head, left wrist, right wrist).
DEVICE_OFFSET_SIGMAS = {"position_m": (0.01, 0.02, 0.02), "rotation_deg": (3.0, 10.0, 10.0)}


def device_offset(
    example: Mapping[str, np.ndarray],
    rng: np.random.Generator,
    pos_sigma=DEVICE_OFFSET_SIGMAS["position_m"],
    rot_sigma_deg=DEVICE_OFFSET_SIGMAS["rotation_deg"],
) -> dict[str, np.ndarray]:
    """A copy of `example` whose trackers sit at one fixed random offset from their joints for the
    whole clip, as a headset worn a little differently or a tracker gripped or strapped another
    way: per tracker a translation t ~ N(0, pos_sigma) m per axis and a rotation dq by a
    N(0, rot_sigma_deg) rotation vector, both in the tracker's own frame, so p' = p + R t and
    R' = R dq. Sigmas: one value or one per tracker (head, left wrist, right wrist). The feet
    inputs have no rotation to carry an offset and are left alone, as are the labels."""
    ps = _per_tracker(pos_sigma, "device_offset: pos_sigma")
    rs = np.radians(_per_tracker(rot_sigma_deg, "device_offset: rot_sigma_deg"))
    out = _copy(example)
    pos = np.asarray(example["tracker_positions"], dtype=np.float64)
    rot = np.asarray(example["tracker_rotations"], dtype=np.float64)
    shift = rng.normal(size=(len(TRACKER_JOINTS), 3)) * ps[:, None]
    dq = _small_rotations(rng, (len(TRACKER_JOINTS),), rs)
    out["tracker_positions"] = (pos + quat_rotate(rot, shift)).astype(example["tracker_positions"].dtype)
    out["tracker_rotations"] = canonical(quat_normalize(quat_multiply(rot, dq))).astype(example["tracker_rotations"].dtype)
    return out


__all__ = [
    "FLOOR_PERCENTILE",
    "MIRROR_PERMUTATION",
    "SEGMENTS",
    "device_offset",
    "fk_error",
    "mirror",
    "random_clip_augment",
    "rotate_yaw",
    "scale_body",
    "segment_factors",
    "tracker_noise",
]
