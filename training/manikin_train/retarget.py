"""Retargeting a source clip to the canonical frame and body, once, at import.

Canonical frame: WebXR's (right-handed, y up, metres), floor at y = 0. The clip keeps its own
bone lengths: its body is a set of rest offsets (T-pose) built from the source. Its rotations are
local rotations against that T-pose, and forward kinematics of them reproduces the source's
global joint positions (exactly, for a rigid source; `tests/test_retarget.py`).

Rule per joint (`offsets` are the sequence's T-pose rest offsets):
- joints with several children (pelvis, spine3) keep the source's geometry between their
  children: a frame built from the children (up: spine1 / neck; left: left minus right hip /
  collar) maps the source's joint frame to the canonical one;
- joints with one child point their child along the default T-pose direction of that bone (arms
  out along +-x, legs down, spine up) with the source's length; the correction from the source's
  bone direction is the shortest rotation (a half turn about y when the two are opposite, which
  is the mirror-consistent choice for rigs whose bones run along local +x on both sides);
- end joints (wrists, head, feet) keep their orientation relative to their parent's bone as in
  the source.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .body import DEFAULT_OFFSETS, JOINT_COUNT, JOINT_NAMES, PARENTS, Joint
from .rotations import matrix_to_quat, mean_quaternion, orthonormal_frame, quat_to_matrix, shortest_arc

# Axis change from a source's up axis to y up (right-handed, proper rotations).
_AXES = {"y": np.eye(3), "z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])}
# Lowest foot joint above the sole in the default body (MakeHuman ball joint), metres.
FOOT_CLEARANCE = 0.008
# The floor sits under this percentile of the lowest foot joint's height (robust to jumps).
FLOOR_PERCENTILE = 5.0
_CHILDREN = [[k for k in range(JOINT_COUNT) if PARENTS[k] == j] for j in range(JOINT_COUNT)]
# (up child, left child, right child) of the joints whose children keep the source geometry.
_FRAME_JOINTS = {Joint.PELVIS: (Joint.SPINE1, Joint.LEFT_HIP, Joint.RIGHT_HIP), Joint.SPINE3: (Joint.NECK, Joint.LEFT_COLLAR, Joint.RIGHT_COLLAR)}


@dataclass
class CanonicalMotion:
    """A clip in the canonical frame: `positions` (T, 22, 3) metres, `local_rotations` (T, 22, 4)
    x, y, z, w against the T-pose of `offsets` (22, 3), the root at `positions[:, 0]`."""

    fps: float
    positions: np.ndarray
    local_rotations: np.ndarray
    offsets: np.ndarray
    floor_height: float
    source: str = ""
    licence: str = ""
    labels: dict = field(default_factory=dict)

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _calibrate_torso(local: np.ndarray, offsets: np.ndarray, neutral: dict) -> tuple[np.ndarray, np.ndarray]:
    """Turn each torso joint's frame by C_j = N_j^T C_parent (C = identity elsewhere): local
    rotations become C_p^T L C_j, child offsets C_p^T O, so the neutral posture N is identity."""
    c = np.tile(np.eye(3), (JOINT_COUNT, 1, 1))
    for j in TORSO_CHAIN:
        q = neutral.get(JOINT_NAMES[j])
        if q is not None:
            c[j] = quat_to_matrix(np.asarray(q, float) / np.linalg.norm(q)).T @ c[PARENTS[j]]
    out = np.empty_like(local)
    out[:, 0] = local[:, 0] @ c[0]
    new_offsets = offsets.copy()
    for j in range(1, JOINT_COUNT):
        p = PARENTS[j]
        out[:, j] = c[p].T @ local[:, j] @ c[j]
        new_offsets[j] = c[p].T @ offsets[j]
    return out, new_offsets


def measure_torso_neutral(clips: list[CanonicalMotion]) -> dict:
    """The torso's mean local rotations over clips retargeted without `torso_neutral`: a rig's
    neutral posture, from clips of the actors standing or walking upright."""
    out = {}
    for j in TORSO_CHAIN:
        q = np.concatenate([c.local_rotations[:, j] for c in clips])
        out[JOINT_NAMES[j]] = tuple(float(x) for x in mean_quaternion(q))
    return out


def forward_kinematics(offsets: np.ndarray, root: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, 22, 3) and rotation matrices (T, 22, 3, 3) from rest offsets (22, 3),
    root positions (T, 3) and local rotations (T, 22, 4)."""
    lm = quat_to_matrix(local)
    t = local.shape[0]
    wr = np.empty((t, JOINT_COUNT, 3, 3))
    wp = np.empty((t, JOINT_COUNT, 3))
    wr[:, 0] = lm[:, 0]
    wp[:, 0] = root
    for j in range(1, JOINT_COUNT):
        p = PARENTS[j]
        wp[:, j] = wp[:, p] + np.einsum("tij,j->ti", wr[:, p], offsets[j])
        wr[:, j] = wr[:, p] @ lm[:, j]
    return wp, wr


#: The toe joints, and which side of `foot_pitch` each takes.
_FOOT_SIDES = {Joint.LEFT_FOOT: 0, Joint.RIGHT_FOOT: 1}

#: Torso joints a rig's neutral posture calibrates (parents before children).
TORSO_CHAIN = (Joint.SPINE1, Joint.SPINE2, Joint.SPINE3, Joint.NECK, Joint.LEFT_COLLAR, Joint.RIGHT_COLLAR, Joint.HEAD)


#: The canonical body's foot below the horizontal when it stands flat (degrees): its ankle-to-toe
#: joint offset, the toe joint DEFAULT_ANKLE_HEIGHT - FOOT_CLEARANCE under the ankle.
CANONICAL_FOOT_PITCH = float(np.degrees(np.arcsin(-DEFAULT_OFFSETS[Joint.LEFT_FOOT][1] / np.linalg.norm(DEFAULT_OFFSETS[Joint.LEFT_FOOT]))))
#: A foot is planted flat where its ankle and toe joints both move slower than this (m/s) and the
#: ankle is within FLAT_ANKLE_SPAN (m) of its lowest such height (the heel down, not on tiptoe).
FLAT_SPEED = 0.15
FLAT_ANKLE_SPAN = 0.015
#: Fewer flat frames than this leave a side's foot pitch unmeasured.
MIN_FLAT_FRAMES = 5
#: Measured foot pitches outside this range (degrees) are not a flat foot (a clip on tiptoe, a
#: wrong map) and are not used.
FOOT_PITCH_RANGE = (0.0, 70.0)


#: A leading reference pose: many BVH conversions (CMU's MotionBuilder- and Daz-friendly ones
#: among them) start with a T-pose frame, some held for a few frames or blending out over a few,
#: and the body then jumps into its first real pose (a wrist at 20-300 m/s). A jump is a step on
#: which a mapped joint moves faster than LEADING_REFERENCE_SPEED: the first step, or one over
#: LEADING_REFERENCE_JUMP times faster than the step before (fast motion ramps up; a cut does
#: not). Within the first LEADING_REFERENCE_SECONDS of a clip, the frames up to the last jump, and
#: the fast steps straight after it (the blend out of the T-pose), are dropped at import. No
#: captured motion in the data comes near it there (Bandai, CMU's ASF/AMC and HDM05: at most
#: 11.2 m/s in their first half second).
LEADING_REFERENCE_SPEED = 15.0  # m/s
LEADING_REFERENCE_JUMP = 3.0
LEADING_REFERENCE_SECONDS = 0.5


def leading_reference_frames(positions: np.ndarray, fps: float, unit_to_metres: float) -> int:
    """How many frames at the start of a source motion (positions (T, J, 3) in its units) are a
    reference pose to drop (LEADING_REFERENCE_SPEED): 0 when there is none, or when dropping
    would leave fewer than 2 frames."""
    p = np.asarray(positions, dtype=np.float64)
    if len(p) < 3:
        return 0
    n = min(len(p) - 1, max(1, int(LEADING_REFERENCE_SECONDS * fps)))
    steps = np.linalg.norm(np.diff(p[: n + 2], axis=0), axis=-1).max(axis=-1) * (unit_to_metres * fps)
    k = 0
    for t in range(n):
        if steps[t] > LEADING_REFERENCE_SPEED and (t == 0 or steps[t] > LEADING_REFERENCE_JUMP * steps[t - 1]):
            k = t + 1
    while 0 < k < min(n, len(steps)) and steps[k] > LEADING_REFERENCE_SPEED:
        k += 1
    return k if len(p) - k >= 2 else 0


#: A step on which a joint moves faster than GLITCH_SPEED (m/s) inside a clip is no body's motion
#: (a kick's foot peaks near 20 m/s; the fastest joint of Bandai's, CMU 02's and HDM05's first half
#: seconds is 11.2): a capture glitch, a swapped marker or a frame out of place. `track` reports
#: them (the cache's clips have 139 such steps in 17 clips: docs/data-pipeline.md, "Retargeting").
GLITCH_SPEED = 20.0
#: Glitch runs `track` lists by frame; the rest are counted.
GLITCH_RUNS_LISTED = 10


def capture_glitches(positions: np.ndarray, fps: float, first_frame: int = 0) -> dict:
    """Where a clip's joints (positions (T, 22, 3), metres) step faster than GLITCH_SPEED: the
    number of such steps, and the runs of consecutive ones (frames [first, last]: the frames the
    run's first and last steps end on, counted from 0 with `positions[0]` as frame `first_frame`,
    so that they are the source file's frames when leading frames were dropped), each with its
    joints and its fastest step (m/s); at most GLITCH_RUNS_LISTED runs are listed (`runs_total`
    counts all)."""
    p = np.asarray(positions, dtype=np.float64)
    if len(p) < 2:
        return {"steps": 0, "runs_total": 0, "runs": []}
    speed = np.linalg.norm(np.diff(p, axis=0), axis=-1) * fps  # (T-1, 22)
    fast = speed > GLITCH_SPEED
    steps = np.nonzero(fast.any(axis=1))[0]
    groups = np.split(steps, np.nonzero(np.diff(steps) != 1)[0] + 1) if len(steps) else []
    runs = []
    for g in groups[:GLITCH_RUNS_LISTED]:
        span = slice(int(g[0]), int(g[-1]) + 1)
        runs.append({"frames": [first_frame + int(g[0]) + 1, first_frame + int(g[-1]) + 1], "joints": [JOINT_NAMES[j] for j in np.nonzero(fast[span].any(axis=0))[0]],
                     "peak_speed": round(float(speed[span].max()), 1)})
    return {"steps": int(len(steps)), "runs_total": len(groups), "runs": runs}


def glitch_warning(source: str, glitches: dict) -> str | None:
    """A one-paragraph warning for `track`'s stderr, or None when the clip has no glitch."""
    if not glitches["steps"]:
        return None
    shown = "; ".join(f"frames {r['frames'][0]}-{r['frames'][1]}: {', '.join(r['joints'][:4])}{' ...' if len(r['joints']) > 4 else ''} "
                      f"at up to {r['peak_speed']:g} m/s" for r in glitches["runs"][:3])
    more = f" and {glitches['runs_total'] - 3} more" if glitches["runs_total"] > 3 else ""
    return (f"warning: {source}: {glitches['steps']} steps in {glitches['runs_total']} places where a joint moves faster than {GLITCH_SPEED:g} m/s "
            f"({shown}{more}): a capture glitch, a swapped marker or a frame out of place, kept as it is in the track's trackers and ground truth; "
            "cut or repair those frames in the source if they matter (the list is under \"glitches\" in the output)")


def source_positions(positions: np.ndarray, unit_to_metres: float, up: str = "y") -> np.ndarray:
    """A source's global joint positions (T, 22, 3) in metres, y up (retarget's first step)."""
    if up not in _AXES:
        raise ValueError(f"retarget: up must be 'y' or 'z', got {up!r}")
    return unit_to_metres * np.einsum("ij,tkj->tki", _AXES[up], positions)


def measure_foot_pitch(p: np.ndarray, fps: float) -> tuple[float | None, float | None]:
    """The rig's foot below the horizontal when it stands flat (degrees), left and right: the
    median angle of the ankle-to-toe joint line over the frames where that foot is planted flat
    (FLAT_SPEED, FLAT_ANKLE_SPAN), from positions `p` (T, 22, 3) in metres, y up; None for a side
    with fewer than MIN_FLAT_FRAMES such frames or a pitch outside FOOT_PITCH_RANGE. Rigs place
    the ankle and toe joints differently on the foot (docs/data-pipeline.md: 12 to 46 degrees
    between rigs and actors, against the canonical body's CANONICAL_FOOT_PITCH)."""
    out: list[float | None] = []
    for ankle, toe in ((Joint.LEFT_ANKLE, Joint.LEFT_FOOT), (Joint.RIGHT_ANKLE, Joint.RIGHT_FOOT)):
        if p.shape[0] < 2:
            out.append(None)
            continue
        va = np.linalg.norm(np.diff(p[:, ankle], axis=0), axis=-1) * fps
        vt = np.linalg.norm(np.diff(p[:, toe], axis=0), axis=-1) * fps
        still = np.nonzero((va < FLAT_SPEED) & (vt < FLAT_SPEED))[0] + 1
        if len(still) < MIN_FLAT_FRAMES:
            out.append(None)
            continue
        height = p[still, ankle, 1]
        flat = still[height <= np.percentile(height, 5.0) + FLAT_ANKLE_SPAN]
        v = p[flat, toe] - p[flat, ankle]
        pitch = np.degrees(np.arcsin(np.clip(-v[:, 1] / np.maximum(np.linalg.norm(v, axis=-1), 1e-9), -1.0, 1.0)))
        m = float(np.median(pitch)) if len(flat) >= MIN_FLAT_FRAMES else None
        out.append(m if m is not None and FOOT_PITCH_RANGE[0] <= m <= FOOT_PITCH_RANGE[1] else None)
    return out[0], out[1]


def retarget(positions: np.ndarray, rotations: np.ndarray, *, fps: float, unit_to_metres: float, up: str = "y", right_side_roll: float = 0.0, torso_neutral: dict | None = None,
             foot_pitch: tuple[float | None, float | None] | None = None, source: str = "", licence: str = "", labels: dict | None = None) -> CanonicalMotion:
    """Canonical clip from the 22 mapped joints of a source: global `positions` (T, 22, 3) and
    global rotation matrices `rotations` (T, 22, 3, 3), in the source's axes and units.

    `right_side_roll` (degrees) turns the right side's bone frames about their own bones: rigs
    built by mirroring the left side's joint behaviour (the Bandai rig) have right-side frames
    a half turn about the bone from the left side's, so 180 there (`JointMap.right_side_roll`).
    `foot_pitch` (degrees, left and right; None for the canonical body's) is how far below the
    horizontal the rig's ankle-to-toe joint line is when the foot stands flat
    (`measure_foot_pitch`): each foot's rest offset is pitched so, so that a flat foot is the
    ankle's neutral (no swing) and its ranges are measured from there; no position moves."""
    if up not in _AXES:
        raise ValueError(f"retarget: up must be 'y' or 'z', got {up!r}")
    if positions.ndim != 3 or positions.shape[1:] != (JOINT_COUNT, 3) or rotations.shape != positions.shape[:2] + (3, 3):
        raise ValueError(f"retarget: expected positions (T, 22, 3) and rotations (T, 22, 3, 3), got {positions.shape} and {rotations.shape}")
    if not (np.isfinite(positions).all() and np.isfinite(rotations).all()):
        bad = np.argwhere(~np.isfinite(positions).all(axis=-1))
        raise ValueError(f"retarget: non-finite source pose (first at frame {bad[0][0] if len(bad) else '?'})")
    a = _AXES[up]
    p = source_positions(positions, unit_to_metres, up)
    r = np.einsum("ij,tkjl->tkil", a, rotations)
    t = p.shape[0]

    # Each child offset in its parent's source frame (constant for a rigid source).
    rel = {k: np.einsum("tji,tj->ti", r[:, PARENTS[k]], p[:, k] - p[:, PARENTS[k]]) for k in range(1, JOINT_COUNT)}
    offsets = np.zeros((JOINT_COUNT, 3))
    correction = np.tile(np.eye(3), (JOINT_COUNT, 1, 1))  # maps canonical rest vectors into the source joint frame
    for j in range(JOINT_COUNT):
        kids = _CHILDREN[j]
        if j in _FRAME_JOINTS:
            upc, left, right = _FRAME_JOINTS[j]
            mean = {k: rel[k].mean(axis=0) for k in kids}
            g = orthonormal_frame(mean[upc], mean[left] - mean[right])
            for k in kids:
                offsets[k] = g @ mean[k]
            correction[j] = g.T
        elif len(kids) == 1:
            k = kids[0]
            length = float(np.median(np.linalg.norm(rel[k], axis=-1)))
            d = np.asarray(DEFAULT_OFFSETS[k], float)
            d /= np.linalg.norm(d)
            side = _FOOT_SIDES.get(k)
            if side is not None and foot_pitch is not None and foot_pitch[side] is not None:
                # Turned about x (the ankle's flexion axis; +x tilts the toes down).
                d = _axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(foot_pitch[side] - CANONICAL_FOOT_PITCH)) @ d
            offsets[k] = length * d
            correction[j] = shortest_arc(d, rel[k].mean(axis=0), np.array([0.0, 1.0, 0.0]))
            if right_side_roll and JOINT_NAMES[j].startswith("right_"):
                correction[j] = correction[j] @ _axis_angle(d, np.radians(right_side_roll))
        else:
            correction[j] = correction[PARENTS[j]]
    world = r @ correction  # canonical-convention world rotations
    local = np.empty_like(world)
    local[:, 0] = world[:, 0]
    for j in range(1, JOINT_COUNT):
        local[:, j] = np.swapaxes(world[:, PARENTS[j]], -1, -2) @ world[:, j]
    if torso_neutral:
        local, offsets = _calibrate_torso(local, offsets, torso_neutral)

    # Floor from the feet: the lowest foot joint sits FOOT_CLEARANCE (scaled) above the sole.
    legs = np.linalg.norm(offsets[Joint.LEFT_KNEE]) + np.linalg.norm(offsets[Joint.LEFT_ANKLE])
    default_legs = np.linalg.norm(DEFAULT_OFFSETS[Joint.LEFT_KNEE]) + np.linalg.norm(DEFAULT_OFFSETS[Joint.LEFT_ANKLE])
    lowest = p[:, [Joint.LEFT_FOOT, Joint.RIGHT_FOOT], 1].min(axis=1)
    floor = float(np.percentile(lowest, FLOOR_PERCENTILE)) - FOOT_CLEARANCE * legs / default_legs
    p[..., 1] -= floor
    return CanonicalMotion(fps=float(fps), positions=p, local_rotations=matrix_to_quat(local), offsets=offsets, floor_height=floor, source=source, licence=licence, labels=dict(labels or {}))
