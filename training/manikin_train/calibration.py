"""A rig's calibration, from a joint map or measured from the motion itself, and the check that
the biomechanical correction did not change who the actor is.

Two constants describe how a rig's joint frames sit on the body (`retarget.retarget`):

- the right side's roll about its bones (180 degrees for rigs that mirror the left side's joint
  behaviour, like Bandai's, else 0). Measured from the hands: with the elbow bent, the back of
  the hand (the canonical wrist frame's +y in the T-pose, palm down) points along the elbow's
  hinge axis, `upper x forearm`, which is -y for the left arm and +y for the right one in the
  T-pose (mirror images reverse a cross product). Over a clip's bent-elbow frames the mean sign
  of `wrist_y . hinge` is negative on the left and positive on the right for a correctly rolled
  rig; a negative right side means its frames are turned half a turn (`measure_right_side_roll`).
  Forearm pronation moves the dot product between 0 and 1 but does not flip it: palms face down
  or inwards in nearly all natural motion.
- the neutral torso posture: the torso's mean local rotation over the clip
  (`retarget.measure_torso_neutral`), which removes a rig's constant frame offsets (80-110
  degrees for Bandai's spine) and centres the torso ranges on the actor's own posture.

Presets carry both, measured once on their rig's walks; a user's JSON map may give either
(`_right_side_roll`, `_torso_neutral`), and what it leaves out is measured per clip. The tests
read a preset rig through an equivalent JSON map without the constants and find the same track.

The head's frame is levelled per clip (`level_head`): its canonical frame is turned, once for
the clip, so that over the frames where the actor stands upright it faces the way the shoulders
face, with its up vertical, as a headset's frame does when its wearer looks ahead (the runtime's
`HEADSET_TO_HEAD` assumes exactly that). Without it the head's frame is whatever the rig's
neutral posture leaves it (Bandai's, for instance, the pelvis's frame in a mean walk), which
differs between rigs by 20-40 degrees and between a preset and a measured neutral; with it every
rig gives the same head tracker. The head is a leaf joint, so no position moves.

`check_correction` fails a conversion whose correction moved the head, wrists or ankles by more
than 2 cm on average, or any joint by more than 5 cm on average: the trackers and the ground
truth would then be a different posture from the actor's (an uncalibrated neutral posture, a
wrong map or unit), which must not pass silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .body import JOINT_NAMES, Joint
from .mocap.motion import MocapFileError
from .retarget import CanonicalMotion, forward_kinematics, measure_foot_pitch, measure_torso_neutral, retarget, source_positions
from .rotations import matrix_to_quat, mean_quaternion, quat_multiply

#: Mean movement (m) of an end joint (head, wrists, ankles) above which a conversion fails.
END_JOINT_LIMIT = 0.02
#: Mean movement (m) of any joint above which a conversion fails.
ANY_JOINT_LIMIT = 0.05
END_JOINTS = ("head", "left_wrist", "right_wrist", "left_ankle", "right_ankle")
# Frames whose elbow bends less than this (sine of the angle between the segments) say nothing
# about the hinge axis.
_BENT_SINE = 0.5


class CorrectionError(ValueError):
    """The correction moved the body too much: the converted clip would not be the actor's pose."""


@dataclass
class Calibration:
    """What a clip was retargeted with, and which of it was measured from the clip itself."""

    right_side_roll: float
    torso_neutral: dict
    measured: list[str] = field(default_factory=list)
    # Mean sign of wrist_y . hinge per side (left, right) at roll 0, when measured.
    hand_evidence: tuple[float | None, float | None] | None = None
    # The feet's flat pitch used (degrees, left and right; None: the canonical body's), and where
    # each came from: "measured" (the clip's flat-foot frames), "map" (its constant), "canonical".
    foot_pitch: tuple[float | None, float | None] = (None, None)
    foot_pitch_source: tuple[str, str] = ("canonical", "canonical")

    def as_dict(self) -> dict:
        out = {"right_side_roll": self.right_side_roll, "measured": self.measured,
               "torso_neutral": {k: [round(float(x), 6) for x in v] for k, v in self.torso_neutral.items()},
               "foot_pitch": [None if v is None else round(float(v), 2) for v in self.foot_pitch], "foot_pitch_source": list(self.foot_pitch_source)}
        if self.hand_evidence is not None:
            out["hand_evidence"] = [None if v is None else round(v, 3) for v in self.hand_evidence]
        return out


def hand_hinge_signs(c: CanonicalMotion) -> tuple[float | None, float | None]:
    """Mean of (canonical wrist +y) . (unit elbow hinge axis, upper x forearm) over the frames
    where each elbow is bent (None where it never is), left and right."""
    wp, wr = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    out = []
    for s, e, w in ((Joint.LEFT_SHOULDER, Joint.LEFT_ELBOW, Joint.LEFT_WRIST), (Joint.RIGHT_SHOULDER, Joint.RIGHT_ELBOW, Joint.RIGHT_WRIST)):
        upper, fore = wp[:, e] - wp[:, s], wp[:, w] - wp[:, e]
        hinge = np.cross(upper, fore)
        size = np.linalg.norm(hinge, axis=-1)
        bent = size > _BENT_SINE * np.linalg.norm(upper, axis=-1) * np.linalg.norm(fore, axis=-1)
        dots = np.einsum("ti,ti->t", wr[:, w, :, 1], hinge)[bent] / size[bent]
        out.append(float(dots.mean()) if dots.size else None)
    return out[0], out[1]


def measure_right_side_roll(c: CanonicalMotion) -> tuple[float, tuple[float | None, float | None]]:
    """180 if the right hand's frame of a clip retargeted with roll 0 is turned half a turn
    against the mirror of the left's (see the module docstring), else 0; and the evidence."""
    left, right = hand_hinge_signs(c)
    return _roll_from_right_sign(right), (left, right)


def _roll_from_right_sign(right: float | None) -> float:
    """The right-side roll for a right hand's mean `wrist_y . hinge` (None: no bent elbow, 0)."""
    return 180.0 if right is not None and right < 0 else 0.0


def feet_calibration(positions: np.ndarray, fps: float, unit_to_metres: float, up: str, given: tuple | None) -> tuple[tuple, tuple]:
    """Each foot's flat pitch for `retarget` and where it came from: measured from the clip's
    flat-foot frames (`retarget.measure_foot_pitch`: a property of the rig and the actor's
    skeleton, which any clip where the actor stands or walks shows), else the map's constant
    (`given`, a preset's measured over its walks), else the canonical body's (None)."""
    measured = measure_foot_pitch(source_positions(positions, unit_to_metres, up), fps)
    pitch, source = [], []
    for side in (0, 1):
        if measured[side] is not None:
            pitch.append(measured[side])
            source.append("measured")
        elif given is not None and given[side] is not None:
            pitch.append(float(given[side]))
            source.append("map")
        else:
            pitch.append(None)
            source.append("canonical")
    return tuple(pitch), tuple(source)


def calibrated_retarget(positions: np.ndarray, rotations: np.ndarray, *, right_side_roll: float | None, torso_neutral: dict | None, foot_pitch: tuple | None = None,
                        **kw) -> tuple[CanonicalMotion, Calibration]:
    """`retarget.retarget` with the constants given, measuring those that are None from the
    clip itself (roll first, then the neutral posture under that roll); the feet's pitch is
    measured from every clip that shows a flat foot, `foot_pitch` (the map's) where it does not
    (`feet_calibration`)."""
    measured = []
    evidence = None
    # Not in `measured` (the map's constants measured because it lacks them): the feet are
    # measured whenever the clip shows a flat foot; `foot_pitch_source` says what each side used.
    kw["foot_pitch"], feet_source = feet_calibration(positions, kw["fps"], kw["unit_to_metres"], kw.get("up", "y"), foot_pitch)
    if right_side_roll is None:
        probe = retarget(positions, rotations, right_side_roll=0.0, torso_neutral=None, **kw)
        right_side_roll, evidence = measure_right_side_roll(probe)
        measured.append("right_side_roll")
    if torso_neutral is None:
        probe = retarget(positions, rotations, right_side_roll=right_side_roll, torso_neutral=None, **kw)
        torso_neutral = measure_torso_neutral([probe])
        measured.append("torso_neutral")
    c = retarget(positions, rotations, right_side_roll=right_side_roll, torso_neutral=torso_neutral, **kw)
    return c, Calibration(float(right_side_roll), dict(torso_neutral), measured, evidence, kw["foot_pitch"], feet_source)


#: Frames count as upright where the pelvis-to-neck line is within this angle (deg) of vertical;
#: a clip with too few such frames (sneaking, leaning) tries the next, wider angle.
UPRIGHT_DEG = (25.0, 45.0, 60.0)
#: Fewer upright frames than this (at the widest angle) leave the head's frame as the rig gives it.
MIN_UPRIGHT_FRAMES = 10


def head_level(c: CanonicalMotion) -> tuple[np.ndarray | None, int]:
    """The rotation D (x, y, z, w) that levels the head's frame (module docstring), measured
    over the clip's upright frames, and how many frames were upright; (None, n) when too few."""

    wp, wr = forward_kinematics(c.offsets, c.positions[:, 0], c.local_rotations)
    spine = wp[:, Joint.NECK] - wp[:, Joint.PELVIS]
    left = wp[:, Joint.LEFT_SHOULDER] - wp[:, Joint.RIGHT_SHOULDER]
    up = np.broadcast_to(np.array([0.0, 1.0, 0.0]), left.shape)
    forward = np.cross(left, up)
    size = np.linalg.norm(forward, axis=-1)
    for angle in UPRIGHT_DEG:
        upright = spine[:, 1] > np.cos(np.radians(angle)) * np.linalg.norm(spine, axis=-1)
        ok = upright & (size > 1e-6)
        n = int(ok.sum())
        if n >= MIN_UPRIGHT_FRAMES:
            break
    else:
        return None, n
    forward = forward[ok] / size[ok, None]
    target = np.stack([np.cross(up[ok], forward), up[ok], forward], axis=-1)  # columns: left, up, forward
    return mean_quaternion(matrix_to_quat(np.swapaxes(wr[ok, Joint.HEAD], -1, -2) @ target)), n


def level_head(c: CanonicalMotion, given=None) -> tuple[CanonicalMotion, dict]:
    """The clip with its head's frame levelled by `given` (a rig's constant, x, y, z, w) or, if
    None, by `head_level` measured on the clip; and what was done."""
    if given is not None:
        d, n = np.asarray(given, float) / np.linalg.norm(given), None
    else:
        d, n = head_level(c)
    if d is None:
        return c, {"head_level": None, "head_level_deg": None, "upright_frames": n}
    local = c.local_rotations.copy()
    local[:, Joint.HEAD] = quat_multiply(local[:, Joint.HEAD], np.broadcast_to(d, local[:, Joint.HEAD].shape))
    local[:, Joint.HEAD] /= np.linalg.norm(local[:, Joint.HEAD], axis=-1, keepdims=True)
    return replace(c, local_rotations=local, labels=dict(c.labels)), {"head_level": [round(float(x), 6) for x in d], "head_level_deg": round(float(np.degrees(2 * np.arccos(min(1.0, abs(d[3]))))), 2),
                 "upright_frames": n}


#: A frame counts as upright along an axis where the pelvis-to-head line is within about 45 deg of it.
_UPRIGHT_COS = 0.7
#: A source is read as z-up only where its body stands upright along z in over half its frames and
#: along y in under 5 % (a y-up actor lying with the head along +z must not turn the clip over).
_UP_MOST, _UP_FEW = 0.5, 0.05


def guess_up_axis(positions: np.ndarray, source: str = "") -> str:
    """The source's up axis, "y" (BVH's convention) or "z", from the SMPL-mapped joints
    (T, 22, 3): "z" where the pelvis-to-head line stands upright along z in most frames and
    hardly ever along y, else "y" (a clip lying down throughout stays "y": the correction check
    guards it). Raises MocapFileError (a ValueError) for a body upright along -y, -z or x in most
    frames and never along y or z (an upside-down or x-up export, which no reader convention gives)."""
    d = positions[:, Joint.HEAD] - positions[:, Joint.PELVIS]
    size = np.linalg.norm(d, axis=-1)
    ok = size > 0
    if not ok.any():
        return "y"
    u = d[ok] / size[ok, None]
    share = {name: float(np.mean(u @ np.asarray(axis, float) > _UPRIGHT_COS)) for name, axis in
             (("y", (0, 1, 0)), ("z", (0, 0, 1)), ("-y", (0, -1, 0)), ("-z", (0, 0, -1)), ("x", (1, 0, 0)), ("-x", (-1, 0, 0)))}
    if share["y"] >= _UP_FEW:
        return "y"
    if share["z"] > _UP_MOST:
        return "z"
    other = max(("-y", "-z", "x", "-x"), key=share.get)
    if share[other] > _UP_MOST and share["z"] < _UP_FEW:
        raise MocapFileError(source or "this motion", None, f"the body stands upright along {other} in {100 * share[other]:.0f} % of its frames and never "
                             "along y or z: only y-up and z-up sources are read (re-export it with y or z up)")
    return "y"


def correction_problems(moved_mean: dict[str, float]) -> list[str]:
    """The joints whose mean movement (m) is past the limits, as 'joint 3.4 cm' strings."""
    bad = []
    for name in JOINT_NAMES:
        m = moved_mean[name]
        limit = END_JOINT_LIMIT if name in END_JOINTS else ANY_JOINT_LIMIT
        if m > limit:
            bad.append(f"{name} {100 * m:.1f} cm")
    return bad


def check_correction(source: str, moved_mean: dict[str, float], calibration: Calibration | None = None) -> None:
    """Raise CorrectionError naming the joints the correction moved past the limits, the
    amounts and the likely causes."""
    bad = correction_problems(moved_mean)
    if not bad:
        return
    how = ""
    if calibration is not None and calibration.measured:
        how = f" (calibration measured from the clip: {', '.join(calibration.measured)})"
    raise CorrectionError(
        f"{source}: the biomechanical correction moved {', '.join(bad)} on average (limits: head, wrists and ankles "
        f"{100 * END_JOINT_LIMIT:.0f} cm, any joint {100 * ANY_JOINT_LIMIT:.0f} cm){how}: the converted pose would not be the actor's. "
        "Likely causes: a rig whose neutral torso posture is not calibrated (give `_torso_neutral` in the joint map, or a clip "
        "where the actor stands or walks upright for part of the time), a joint map that names the wrong joints, or a wrong "
        "length unit. Pass --accept-correction to convert it anyway."
    )


def calibrate_rig(sources: list[tuple[np.ndarray, np.ndarray, dict]], right_side_roll: float | None = None) -> dict:
    """A rig's constants measured over several of its clips, as the presets' were: `sources`
    are (positions, rotations, retarget keywords) of each clip's mapped joints (the actor
    walking or standing upright, ideally). The right-side roll is the sign test over all the
    clips' bent-elbow frames together (unless given), the neutral torso posture the mean over
    all their frames, the feet's flat pitch the median of the clips' (None unless both sides were
    measured on some clip). Returns {"_right_side_roll": .., "_torso_neutral": {..}, "_foot_pitch":
    [l, r] or None, "foot_pitch_clips": [n, n], "clips": n, "hand_evidence": ..}."""
    if not sources:
        raise ValueError("calibrate_rig: no clips given")
    evidence = None
    if right_side_roll is None:
        votes = []
        for p, r, kw in sources:
            left, right = hand_hinge_signs(retarget(p, r, right_side_roll=0.0, torso_neutral=None, **kw))
            if right is not None:
                votes.append(right)
        evidence = float(np.mean(votes)) if votes else None
        right_side_roll = _roll_from_right_sign(evidence)
    clips = [retarget(p, r, right_side_roll=right_side_roll, torso_neutral=None, **kw) for p, r, kw in sources]
    neutral = measure_torso_neutral(clips)
    # The feet: the median over the clips that show a flat foot of each one's measurement.
    feet = [measure_foot_pitch(source_positions(p, kw["unit_to_metres"], kw.get("up", "y")), kw["fps"]) for p, _, kw in sources]
    per_side = [[f[side] for f in feet if f[side] is not None] for side in (0, 1)]
    foot_pitch = [round(float(np.median(v)), 2) if v else None for v in per_side]
    return {"_right_side_roll": right_side_roll, "_torso_neutral": {k: [round(float(x), 6) for x in q] for k, q in neutral.items()},
            "_foot_pitch": foot_pitch if None not in foot_pitch else None, "foot_pitch_clips": [len(v) for v in per_side],
            "clips": len(sources), "frames": int(sum(c.frames for c in clips)), "right_hand_evidence": evidence}
