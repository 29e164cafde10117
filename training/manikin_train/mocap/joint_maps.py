"""Which source joint stands for each of the 22 SMPL body joints (`body.JOINT_NAMES`).

A joint map gives, for every SMPL joint, either a source joint name or an interpolated joint
`{"between": [A, B], "t": t}`. Presets: `bandai`, `cmu-asf`, `cmu-bvh`, `mixamo`; a user map is
a JSON file with the same shape, e.g.

    {"pelvis": "Hips", "spine1": {"between": ["Hips", "Spine"], "t": 0.5}, ...}

(all 22 SMPL joints required; keys starting with `_` are comments and ignored; `t` defaults
to 0.5). `apply_joint_map(motion, map)` picks the mapped joints' global positions and
rotations, in the source's axes and units.

Rule for sources with fewer spine joints than SMPL's three (spine1, spine2, spine3):
the missing joint is interpolated on a source bone A->B (B a child of A):
    position = (1 - t) * p_A + t * p_B,     rotation = R_A.
A point on the bone A->B moves rigidly with A's frame, so taking A's rotation is exact, not an
approximation, when B is A's child. The structural choice behind the presets: SMPL `spine3`
is the joint that carries the neck and both collars (the source's chest joint, the parent of
its clavicles); `spine2` is the spine joint below it; when nothing is left below that, `spine1`
is interpolated halfway along the bone from the pelvis side (Bandai: `Hips` -> `Spine`,
t = 0.5, which puts it ~8 cm above the hips, close to the SMPL/MakeHuman rest proportions).

CMU ASF (joints as `read_amc` places them: at the start of each bone, with that bone's
rotation; so `lfemur` is the hip = end of `lhipjoint`):
    pelvis = root; hips = lfemur / rfemur; knees = ltibia; ankles = lfoot; feet (toe base) =
    ltoes; spine1 = halfway along lowerback (between lowerback and upperback, t = 0.5; both
    lowerback and the hip bones start at the root, so nothing else lies above the pelvis);
    spine2 = upperback; spine3 = thorax (the parent of the clavicles and the neck); neck =
    upperneck (the lower neck bone joins the spine3 -> neck segment); head = head;
    collars = 10 % along the clavicle (between lclavicle and lhumerus, t = 0.1: ~2 cm from the
    midline, where the sternoclavicular joint is; both CMU clavicles start at one point, which
    would leave the chest's left-right axis undefined); shoulders = lhumerus; elbows = lradius;
    wrists = lwrist (CMU's short wrist bone starts where the radius ends; lhand starts ~9 cm
    further, mid-hand).
The `cmu-bvh` preset is the same choice under the names of the common CMU-to-BVH conversions
(LowerBack = lowerback, Spine = upperback, Spine1 = thorax, Neck1 = upperneck, LeftShoulder =
lclavicle, LeftArm = lhumerus, LeftForeArm = lradius, LeftHand = lwrist, LeftUpLeg = lfemur,
LeftLeg = ltibia, LeftFoot = lfoot, LeftToeBase = ltoes). `mixamo` maps one to one (Spine,
Spine1, Spine2; LeftShoulder is already lateral).

Name lookup: exact first; if absent, a name matches a source joint whose name is the same
after dropping any namespace prefix up to the last ':' on either side (so the `mixamo` preset
also finds `mixamorig1:Hips` or a bare `Hips`), provided exactly one joint matches.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..body import JOINT_NAMES
from .motion import Motion

__all__ = ["Between", "JointMap", "PRESETS", "load_joint_map", "apply_joint_map", "detect_joint_map", "JointMapError"]


class JointMapError(ValueError):
    """A joint map that is malformed or names joints the source does not have."""


@dataclass(frozen=True)
class Between:
    """An interpolated joint on the source bone a -> b: position (1-t) p_a + t p_b, rotation R_a."""

    a: str
    b: str
    t: float = 0.5

    def __post_init__(self) -> None:
        if not (0.0 <= self.t <= 1.0):
            raise JointMapError(f"between [{self.a!r}, {self.b!r}]: t must be in [0, 1], got {self.t}")
        if self.a == self.b:
            raise JointMapError(f"between needs two different joints, got {self.a!r} twice")

    def to_json(self) -> dict:
        return {"between": [self.a, self.b], "t": self.t}


Source = str | Between


@dataclass(frozen=True)
class JointMap:
    """A source joint (or interpolated joint) for each SMPL joint, in `JOINT_NAMES` order."""

    name: str
    sources: tuple[Source, ...]
    #: Degrees the right side's bone frames turn about their bones relative to the left side's
    #: (180 for rigs that mirror joint behaviour, like Bandai's); see retarget.retarget. None:
    #: measured from each clip (`calibration.measure_right_side_roll`).
    right_side_roll: float | None = None
    #: The rig's neutral torso posture ({SMPL torso joint: (x, y, z, w)}), see retarget.retarget.
    #: None: measured from each clip (`calibration.measure_torso_neutral`).
    torso_neutral: Mapping | None = None
    #: The turn (x, y, z, w) that levels the head's frame (`calibration.level_head`); None:
    #: measured from each clip.
    head_level: tuple | None = None
    #: How far below the horizontal the rig's ankle-to-toe joint line is when a foot stands flat
    #: (degrees, left and right), for clips that show no flat foot (`calibration.feet_calibration`
    #: measures it from every clip that does). None: the canonical body's.
    foot_pitch: tuple | None = None

    def __post_init__(self) -> None:
        if len(self.sources) != len(JOINT_NAMES):
            raise JointMapError(f"joint map {self.name!r}: needs {len(JOINT_NAMES)} entries, got {len(self.sources)}")

    def __getitem__(self, smpl_joint: str) -> Source:
        return self.sources[JOINT_NAMES.index(smpl_joint)]

    def items(self):
        return zip(JOINT_NAMES, self.sources, strict=True)

    def source_joints(self) -> list[str]:
        """Every source joint name the map uses, in first-use order."""
        out: list[str] = []
        for s in self.sources:
            for n in (s.a, s.b) if isinstance(s, Between) else (s,):
                if n not in out:
                    out.append(n)
        return out

    def to_json(self) -> dict:
        out = {k: (v.to_json() if isinstance(v, Between) else v) for k, v in self.items()}
        if self.right_side_roll is not None:
            out["_right_side_roll"] = self.right_side_roll
        if self.torso_neutral is not None:
            out["_torso_neutral"] = {k: list(v) for k, v in self.torso_neutral.items()}
        if self.head_level is not None:
            out["_head_level"] = list(self.head_level)
        if self.foot_pitch is not None:
            out["_foot_pitch"] = list(self.foot_pitch)
        return out

    @classmethod
    def from_dict(cls, data: Mapping, name: str = "<dict>") -> "JointMap":
        if not isinstance(data, Mapping):
            raise JointMapError(f"joint map {name}: must be a JSON object mapping SMPL joint names to source joints")
        entries = {k: v for k, v in data.items() if not (isinstance(k, str) and k.startswith("_"))}
        unknown = [k for k in entries if k not in JOINT_NAMES]
        if unknown:
            raise JointMapError(
                f"joint map {name}: unknown SMPL joint(s) {', '.join(map(repr, unknown))} "
                f"(expected: {', '.join(JOINT_NAMES)})"
            )
        missing = [k for k in JOINT_NAMES if k not in entries]
        if missing:
            raise JointMapError(f"joint map {name}: no entry for SMPL joint(s) {', '.join(missing)}")
        sources: list[Source] = []
        for k in JOINT_NAMES:
            v = entries[k]
            if isinstance(v, str) and v:
                sources.append(v)
            elif isinstance(v, Mapping) and "between" in v:
                pair = v["between"]
                extra = [x for x in v if x not in ("between", "t")]
                if extra or not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(p, str) and p for p in pair)):
                    raise JointMapError(
                        f"joint map {name}: {k}: expected {{\"between\": [\"A\", \"B\"], \"t\": 0.5}}, got {_shown(v)}"
                    )
                t = v.get("t", 0.5)
                if isinstance(t, bool) or not isinstance(t, (int, float)):
                    raise JointMapError(f"joint map {name}: {k}: t must be a number in [0, 1], got {_shown(t)}")
                try:
                    sources.append(Between(pair[0], pair[1], float(t)))
                except JointMapError as e:
                    raise JointMapError(f"joint map {name}: {k}: {e}") from None
            else:
                raise JointMapError(
                    f"joint map {name}: {k}: expected a source joint name or "
                    f"{{\"between\": [\"A\", \"B\"], \"t\": 0.5}}, got {_shown(v)}"
                )
        roll = data.get("_right_side_roll")
        if roll is not None and (isinstance(roll, bool) or not isinstance(roll, (int, float)) or not math.isfinite(roll)):
            raise JointMapError(f"joint map {name}: _right_side_roll must be a number of degrees, got {_shown(roll)}")
        head = data.get("_head_level")
        if head is not None:
            head = _unit_quaternion(head, f"joint map {name}: _head_level")
        return cls(name, tuple(sources), None if roll is None else float(roll), _torso_neutral_from_json(data.get("_torso_neutral"), name), head,
                   _foot_pitch_from_json(data.get("_foot_pitch"), name))


def _foot_pitch_from_json(value, name: str) -> tuple | None:
    """`_foot_pitch` of a user map: [left, right] degrees within retarget.FOOT_PITCH_RANGE, or None."""
    if value is None:
        return None
    from ..retarget import FOOT_PITCH_RANGE

    lo, hi = FOOT_PITCH_RANGE
    ok = isinstance(value, list) and len(value) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and lo <= x <= hi for x in value)
    if not ok:
        raise JointMapError(f"joint map {name}: _foot_pitch must be [left, right], degrees between {lo:g} and {hi:g} "
                            f"(the ankle-to-toe joint line below the horizontal when the foot stands flat), got {_shown(value)}")
    return (float(value[0]), float(value[1]))


def _torso_neutral_from_json(value, name: str) -> dict | None:
    """`_torso_neutral` of a user map: {torso joint: [x, y, z, w]} (unit quaternions), or None."""
    if value is None:
        return None
    from ..retarget import TORSO_CHAIN

    allowed = [JOINT_NAMES[j] for j in TORSO_CHAIN]
    if not isinstance(value, Mapping):
        raise JointMapError(f"joint map {name}: _torso_neutral must be an object {{torso joint: [x, y, z, w]}} ({', '.join(allowed)}), got {_shown(value)}")
    out = {}
    for k, q in value.items():
        if k not in allowed:
            raise JointMapError(f"joint map {name}: _torso_neutral: {k!r} is not a torso joint (expected: {', '.join(allowed)})")
        out[k] = _unit_quaternion(q, f"joint map {name}: _torso_neutral.{k}")
    return out


def _unit_quaternion(q, what: str) -> tuple:
    ok = isinstance(q, list) and len(q) == 4 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in q)
    if not ok or abs(math.sqrt(sum(x * x for x in q)) - 1.0) > 1e-3:
        raise JointMapError(f"{what} must be a unit quaternion [x, y, z, w], got {_shown(q)}")
    return tuple(float(x) for x in q)


def _sided(left: dict[str, Source], right_of) -> dict[str, Source]:
    """Complete a map given for the centre and left side: right_* from left_* via right_of."""
    out = dict(left)
    for k, v in left.items():
        if k.startswith("left_"):
            out["right_" + k[5:]] = Between(right_of(v.a), right_of(v.b), v.t) if isinstance(v, Between) else right_of(v)
    return out


def _preset(name: str, entries: dict[str, Source], right_side_roll: float = 0.0, torso_neutral: Mapping | None = None, head_level: tuple | None = None,
            foot_pitch: tuple | None = None) -> JointMap:
    return JointMap(name, tuple(entries[k] for k in JOINT_NAMES), right_side_roll, torso_neutral, head_level, foot_pitch)


# The feet's flat pitch (degrees, left and right), the median of retarget.measure_foot_pitch over
# the same walks as the torso postures below (cmu-asf-bvh's clips are not in the extra set: the
# canonical body's): the fallback for a clip that shows no flat foot, since every clip that does
# is measured (calibration.feet_calibration). Across those clips: Bandai 39.6-40.5, CMU 02
# 16.9-17.5, cmu-bvh 10.3-19.6, cmu-daz 8.5-25.4, HDM05 17.5-59.7 (its five actors' skeletons).
_FOOT_PITCH = {"bandai": (39.6, 39.6), "cmu-asf": (17.0, 17.3), "cmu-bvh": (11.5, 12.4), "cmu-daz": (15.8, 16.1), "hdm05": (31.2, 33.5)}

# Neutral torso postures, measured with retarget.measure_torso_neutral (6 decimals): Bandai from
# the 24 dataset-2 walk_normal clips, CMU from subject 02's walks 02_01 and 02_02, cmu-bvh from
# subject 08's 11 walks (MotionBuilder-friendly BVH), cmu-daz from all 57 Daz-rig clips of the
# extra set (its walks are not labelled), cmu-asf-bvh from subject 16's two clips in that
# form, hdm05 from the 32 jog and sneak clips of its five actors.
_BANDAI_TORSO_NEUTRAL = {"spine1": [-0.113127, 0.113127, 0.012966, 0.987034], "spine2": [0.094077, 0.621877, 0.108643, 0.769815], "spine3": [0.043687, -0.714935, 0.048179, 0.696159], "neck": [-0.094086, 0.799651, 0.173093, 0.567225], "head": [0.004713, -0.021146, 0.028908, 0.999347], "left_collar": [0.014841, 0.153593, 0.089705, 0.983942], "right_collar": [0.003324, -0.143052, -0.024533, 0.989406]}
_CMU_BVH_TORSO_NEUTRAL = {"spine1": [-0.114390, 0.021492, 0.002242, 0.993201], "spine2": [0.118475, 0.027109, 0.009901, 0.992538], "spine3": [-0.047698, 0.005030, 0.002868, 0.998845], "neck": [-0.149544, -0.001730, -0.005725, 0.988737], "left_collar": [0.028374, -0.053224, 0.265555, 0.962207], "right_collar": [0.026235, 0.051837, -0.264766, 0.962561], "head": [0.051562, -0.006391, 0.006571, 0.998628]}
_CMU_DAZ_TORSO_NEUTRAL = {"spine1": [-0.113868, -0.000000, 0.000000, 0.993496], "spine2": [0.117091, 0.031363, 0.001771, 0.992624], "spine3": [-0.071727, 0.009013, -0.000317, 0.997383], "neck": [0.032721, -0.029208, -0.023408, 0.998763], "left_collar": [0.035127, -0.085457, -0.036829, 0.995041], "right_collar": [0.035127, 0.085457, 0.036829, 0.995041], "head": [-0.134684, -0.051590, 0.064546, 0.987437]}
_CMU_ASF_BVH_TORSO_NEUTRAL = {"spine1": [-0.113876, -0.002891, -0.000309, 0.993491], "spine2": [0.158607, -0.004237, 0.006651, 0.987310], "spine3": [-0.123166, 0.008244, -0.021106, 0.992127], "neck": [-0.209858, -0.059464, -0.011462, 0.975855], "left_collar": [0.107925, 0.056861, 0.255213, 0.959159], "right_collar": [0.119194, -0.052227, -0.187125, 0.973678], "head": [0.067128, -0.022352, 0.021767, 0.997256]}
_HDM05_TORSO_NEUTRAL = {"spine1": [-0.113937, -0.002477, -0.000205, 0.993485], "spine2": [0.199792, -0.006250, 0.004321, 0.979809], "spine3": [0.013321, 0.016110, -0.012270, 0.999706], "neck": [-0.247506, 0.028561, -0.024835, 0.968147], "left_collar": [0.018928, -0.005709, 0.153891, 0.987890], "right_collar": [0.018625, 0.006837, -0.114083, 0.993273], "head": [0.008710, 0.010118, 0.011654, 0.999843]}
_CMU_TORSO_NEUTRAL = {"spine1": [-0.114156, -0.002706, -0.00025, 0.993459], "spine2": [0.141277, -0.006233, 0.007611, 0.989921], "spine3": [-0.013912, -0.013971, -0.001556, 0.999804], "neck": [-0.303443, 0.072799, -0.018603, 0.949882], "head": [0.015707, 0.015558, 0.004662, 0.999745], "left_collar": [0.031605, 0.022711, 0.204583, 0.978075], "right_collar": [0.030606, -0.022264, -0.178204, 0.983265]}


_BANDAI = _sided(
    {
        "pelvis": "Hips",
        "spine1": Between("Hips", "Spine", 0.5),
        "spine2": "Spine",
        "spine3": "Chest",
        "neck": "Neck",
        "head": "Head",
        "left_hip": "UpperLeg_L",
        "left_knee": "LowerLeg_L",
        "left_ankle": "Foot_L",
        "left_foot": "Toes_L",
        "left_collar": "Shoulder_L",
        "left_shoulder": "UpperArm_L",
        "left_elbow": "LowerArm_L",
        "left_wrist": "Hand_L",
    },
    lambda s: s[:-2] + "_R",
)

_CMU_ASF = _sided(
    {
        "pelvis": "root",
        "spine1": Between("lowerback", "upperback", 0.5),
        "spine2": "upperback",
        "spine3": "thorax",
        "neck": "upperneck",
        "head": "head",
        "left_hip": "lfemur",
        "left_knee": "ltibia",
        "left_ankle": "lfoot",
        "left_foot": "ltoes",
        "left_collar": Between("lclavicle", "lhumerus", 0.1),
        "left_shoulder": "lhumerus",
        "left_elbow": "lradius",
        "left_wrist": "lwrist",
    },
    lambda s: "r" + s[1:],
)

_CMU_BVH = _sided(
    {
        "pelvis": "Hips",
        "spine1": Between("LowerBack", "Spine", 0.5),
        "spine2": "Spine",
        "spine3": "Spine1",
        "neck": "Neck1",
        "head": "Head",
        "left_hip": "LeftUpLeg",
        "left_knee": "LeftLeg",
        "left_ankle": "LeftFoot",
        "left_foot": "LeftToeBase",
        "left_collar": Between("LeftShoulder", "LeftArm", 0.1),
        "left_shoulder": "LeftArm",
        "left_elbow": "LeftForeArm",
        "left_wrist": "LeftHand",
    },
    lambda s: "Right" + s[4:],
)

# The CMU "Daz-friendly" BVH conversion: two spine joints (abdomen, chest: spine1 halfway from
# hip to abdomen, as for Bandai), lButtock a short bone from the hip to the thigh joint (the hip
# joint is lThigh), lCollar already lateral, no toe joint (the foot's End Site is the toe tip,
# read with end_sites=True as `lFoot_end`).
_CMU_DAZ = _sided(
    {
        "pelvis": "hip",
        "spine1": Between("hip", "abdomen", 0.5),
        "spine2": "abdomen",
        "spine3": "chest",
        "neck": "neck",
        "head": "head",
        "left_hip": "lThigh",
        "left_knee": "lShin",
        "left_ankle": "lFoot",
        "left_foot": "lFoot_end",
        "left_collar": "lCollar",
        "left_shoulder": "lShldr",
        "left_elbow": "lForeArm",
        "left_wrist": "lHand",
    },
    lambda s: "r" + s[1:],
)

# CMU's ASF skeleton written as BVH under its own bone names (the root is `hip`): cmu-asf's
# choices with `hip` for `root`.
_CMU_ASF_BVH = {k: ("hip" if v == "root" else v) for k, v in _CMU_ASF.items()}

_MIXAMO = _sided(
    {
        "pelvis": "mixamorig:Hips",
        "spine1": "mixamorig:Spine",
        "spine2": "mixamorig:Spine1",
        "spine3": "mixamorig:Spine2",
        "neck": "mixamorig:Neck",
        "head": "mixamorig:Head",
        "left_hip": "mixamorig:LeftUpLeg",
        "left_knee": "mixamorig:LeftLeg",
        "left_ankle": "mixamorig:LeftFoot",
        "left_foot": "mixamorig:LeftToeBase",
        "left_collar": "mixamorig:LeftShoulder",
        "left_shoulder": "mixamorig:LeftArm",
        "left_elbow": "mixamorig:LeftForeArm",
        "left_wrist": "mixamorig:LeftHand",
    },
    lambda s: s.replace(":Left", ":Right"),
)

#: Named presets (see the module docstring for the choices).
PRESETS: dict[str, JointMap] = {
    # The Bandai rig mirrors joint behaviour: its right-side bones run along local -x and its
    # right frames are a half turn about the bone from the left's (left/right joint angles of a
    # walk come out mirror images with 180, not with 0: tests/test_pipeline.py).
    "bandai": _preset("bandai", _BANDAI, right_side_roll=180.0, torso_neutral=_BANDAI_TORSO_NEUTRAL, foot_pitch=_FOOT_PITCH["bandai"]),
    "cmu-asf": _preset("cmu-asf", _CMU_ASF, torso_neutral=_CMU_TORSO_NEUTRAL, foot_pitch=_FOOT_PITCH["cmu-asf"]),
    "cmu-bvh": _preset("cmu-bvh", _CMU_BVH, torso_neutral=_CMU_BVH_TORSO_NEUTRAL, foot_pitch=_FOOT_PITCH["cmu-bvh"]),
    "cmu-daz": _preset("cmu-daz", _CMU_DAZ, torso_neutral=_CMU_DAZ_TORSO_NEUTRAL, foot_pitch=_FOOT_PITCH["cmu-daz"]),
    "cmu-asf-bvh": _preset("cmu-asf-bvh", _CMU_ASF_BVH, torso_neutral=_CMU_ASF_BVH_TORSO_NEUTRAL),
    # HDM05's ASF/AMC is CMU's dialect (Vicon BodyBuilder, the same bone names and axes).
    "hdm05": _preset("hdm05", _CMU_ASF, torso_neutral=_HDM05_TORSO_NEUTRAL, foot_pitch=_FOOT_PITCH["hdm05"]),
    # Mixamo rigs differ between characters: their neutral posture is measured per clip.
    "mixamo": _preset("mixamo", _MIXAMO, torso_neutral=None),
}

#: Presets tried, in this order, for a BVH given without a joint map.
DETECT_ORDER = ("bandai", "cmu-bvh", "cmu-daz", "cmu-asf-bvh", "mixamo")


def detect_joint_map(names: tuple[str, ...], source: str = "", order: tuple[str, ...] = DETECT_ORDER) -> JointMap:
    """The first preset of `order` (DETECT_ORDER, the BVH presets) whose every source joint the
    skeleton has."""
    find = _resolver(tuple(names))
    for key in order:
        if all(find(n) is not None for n in PRESETS[key].source_joints()):
            return PRESETS[key]
    raise JointMapError(
        f"{source or 'this motion'}: no joint map preset fits its joints ({', '.join(names[:12])}{', ...' if len(names) > 12 else ''}); "
        f"presets: {', '.join(order)}; give a JSON joint map with --map (docs/data-pipeline.md)"
    )


def load_joint_map(preset_or_json_path: str | os.PathLike | JointMap) -> JointMap:
    """A preset by name (`bandai`, `cmu-asf`, `cmu-bvh`, `mixamo`) or a user JSON file."""
    if isinstance(preset_or_json_path, JointMap):
        return preset_or_json_path
    key = os.fspath(preset_or_json_path)
    if key in PRESETS:
        return PRESETS[key]
    if not os.path.isfile(key):
        raise JointMapError(f"no joint map preset named {key!r} and no such file (presets: {', '.join(PRESETS)})")
    label = os.path.basename(key)
    try:
        with open(key, encoding="utf-8") as f:
            data = json.load(f)
    except json.JSONDecodeError as e:
        raise JointMapError(f"joint map {label}: line {e.lineno}: not valid JSON: {e.msg}") from None
    except RecursionError:
        raise JointMapError(f"joint map {label}: nested too deeply to read (a joint map is an object of names and {{\"between\": ...}} entries)") from None
    return JointMap.from_dict(data, label)


def _shown(v) -> str:
    """A value as JSON for a message: at most 120 characters, and a word for one nested too
    deeply to write."""
    try:
        text = json.dumps(v)
    except (RecursionError, ValueError):
        return "a value nested too deeply to show"
    return text if len(text) <= 120 else text[:117] + "..."


def _strip(name: str) -> str:
    return name.rsplit(":", 1)[-1]


def _resolver(names: tuple[str, ...]):
    exact = {n: i for i, n in enumerate(names)}
    loose: dict[str, list[int]] = {}
    for i, n in enumerate(names):
        loose.setdefault(_strip(n), []).append(i)

    def find(name: str) -> int | None:
        if name in exact:
            return exact[name]
        hits = loose.get(_strip(name), [])
        return hits[0] if len(hits) == 1 else None

    return find


def apply_joint_map(motion: Motion, joint_map: JointMap | str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """The SMPL joints' global positions (T, 22, 3) and rotations (T, 22, 3, 3), in the source's
    axes and units, picked (or interpolated) from `motion` by `joint_map` (a JointMap, a preset
    name or a JSON path). Raises JointMapError naming every missing source joint."""
    jm = load_joint_map(joint_map)
    names = motion.skeleton.names
    find = _resolver(names)
    missing = []
    for smpl, src in jm.items():
        for n in (src.a, src.b) if isinstance(src, Between) else (src,):
            if find(n) is None:
                missing.append(f"{n!r} (for {smpl})")
    if missing:
        raise JointMapError(
            f"joint map {jm.name!r} does not fit {motion.source or 'this motion'}: no source joint "
            f"{', '.join(missing)}; the source has: {', '.join(names)}"
        )
    t = motion.frames
    pos = np.empty((t, len(JOINT_NAMES), 3))
    rot = np.empty((t, len(JOINT_NAMES), 3, 3))
    for k, (_, src) in enumerate(jm.items()):
        if isinstance(src, Between):
            a, b = find(src.a), find(src.b)
            pos[:, k] = (1.0 - src.t) * motion.positions[:, a] + src.t * motion.positions[:, b]
            rot[:, k] = motion.rotations[:, a]
        else:
            i = find(src)
            pos[:, k] = motion.positions[:, i]
            rot[:, k] = motion.rotations[:, i]
    return pos, rot
