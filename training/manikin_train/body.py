"""The body model: the 22 SMPL body joints, the default adult rest pose (T-pose, y up, facing
+z, metres) and each joint's degrees of freedom and range of motion.

This is the Python copy of the one table kept in each language (Rust `wasm-ik/src/body.rs`, the
reference; TypeScript `src/body/`). `tests/vectors/body.json` holds the same numbers and every
language's tests compare against it. Provenance and citations: `docs/body-model.md`.

Only the standard library is used. Arithmetic follows the Rust code operation by operation
(glam's `length` is `sqrt(x*x + y*y + z*z)`, `normalize` multiplies by `1 / length`), so the
results match the vectors to the last bit, not just within tolerance.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import Literal, Optional

Vec3 = tuple[float, float, float]
Range = tuple[float, float]

JOINT_COUNT = 22

#: Joint names in SMPL order.
JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
)

#: Parent of each joint (-1 for the root).
PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
)


class Joint(IntEnum):
    """Named joint indices, so no code spells a bare joint number."""

    PELVIS = 0
    LEFT_HIP = 1
    RIGHT_HIP = 2
    SPINE1 = 3
    LEFT_KNEE = 4
    RIGHT_KNEE = 5
    SPINE2 = 6
    LEFT_ANKLE = 7
    RIGHT_ANKLE = 8
    SPINE3 = 9
    LEFT_FOOT = 10
    RIGHT_FOOT = 11
    NECK = 12
    LEFT_COLLAR = 13
    RIGHT_COLLAR = 14
    HEAD = 15
    LEFT_SHOULDER = 16
    RIGHT_SHOULDER = 17
    LEFT_ELBOW = 18
    RIGHT_ELBOW = 19
    LEFT_WRIST = 20
    RIGHT_WRIST = 21


#: The four limbs in solver order, each (base, mid, end) joint.
LIMB_NAMES: tuple[str, ...] = ("left_arm", "right_arm", "left_leg", "right_leg")
LIMB_JOINTS: tuple[tuple[Joint, Joint, Joint], ...] = (
    (Joint.LEFT_SHOULDER, Joint.LEFT_ELBOW, Joint.LEFT_WRIST),
    (Joint.RIGHT_SHOULDER, Joint.RIGHT_ELBOW, Joint.RIGHT_WRIST),
    (Joint.LEFT_HIP, Joint.LEFT_KNEE, Joint.LEFT_ANKLE),
    (Joint.RIGHT_HIP, Joint.RIGHT_KNEE, Joint.RIGHT_ANKLE),
)

#: Default adult body: rest offsets of each joint from its parent, in metres, in the parent's
#: rest frame (all rest rotations are identity, so that is the world frame of the T-pose).
#: Read off the CC0 MakeHuman "game_engine" rig (mpfb2 `rig.game_engine.json`), converted from
#: Blender's z-up frame, arms straightened into a T-pose and legs straight down.
DEFAULT_OFFSETS: tuple[Vec3, ...] = (
    (0.0, 0.0, 0.0),
    (0.1014, -0.0081, -0.0083),
    (-0.1014, -0.0081, -0.0083),
    (0.0, 0.0798, -0.0387),
    (0.0, -0.3944, 0.0),
    (0.0, -0.3944, 0.0),
    (0.0, 0.0663, 0.0154),
    (0.0, -0.4076, 0.0),
    (0.0, -0.4076, 0.0),
    (0.0, 0.0751, 0.0017),
    (0.0054, -0.0602, 0.1168),
    (-0.0054, -0.0602, 0.1168),
    (0.0, 0.3189, 0.0135),
    (0.0227, 0.2477, 0.0300),
    (-0.0227, 0.2477, 0.0300),
    (0.0, 0.1008, 0.0392),
    (0.1473, -0.0227, -0.0023),
    (-0.1473, -0.0227, -0.0023),
    (0.2421, 0.0, 0.0),
    (-0.2421, 0.0, 0.0),
    (0.2386, 0.0, 0.0),
    (-0.2386, 0.0, 0.0),
)
#: Sole to ankle joint, metres (same rig and mesh).
DEFAULT_ANKLE_HEIGHT: float = 0.0682
#: Head joint to the top of the head, metres.
DEFAULT_HEAD_TOP: float = 0.1523

JointKind = Literal["free", "ball", "hinge", "swing"]
JOINT_KINDS: tuple[str, ...] = ("free", "ball", "hinge", "swing")


@dataclass(frozen=True)
class JointRom:
    """How a joint moves. Angles in degrees, T-pose relative.

    Twist is about `twist_axis` (the bone); swing is a rotation vector perpendicular to it, split
    into components about `swing_axis` and `twist_axis x swing_axis`, each limited to its range; a
    hinge rotates about `hinge_axis`. Kinds: "free" (the root, unconstrained), "ball" (twist plus
    2-DoF swing), "hinge" (1-DoF hinge, plus the forearm's twist for the elbow), "swing" (2-DoF
    swing, the wrist). `enforced` says whether the solver enforces this range (documented per
    joint in docs/body-model.md). `twist_reference` (x, y, z, w), the identity but for the hips,
    is the orientation the twist is measured from: the twist of `rotation * reference^-1` about
    `reference * twist_axis` (docs/body-model.md, "The hip's twist").
    """

    kind: JointKind
    twist_axis: Vec3
    twist: Range
    swing_axis: Vec3
    swing1: Range
    swing2: Range
    hinge_axis: Vec3
    hinge: Range
    enforced: bool
    twist_reference: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if self.kind not in JOINT_KINDS:
            raise ValueError(f"JointRom: kind must be one of {JOINT_KINDS}, got {self.kind!r}")


_Z3: Vec3 = (0.0, 0.0, 0.0)
_Z2: Range = (0.0, 0.0)
_X: Vec3 = (1.0, 0.0, 0.0)
_NX: Vec3 = (-1.0, 0.0, 0.0)
_Y: Vec3 = (0.0, 1.0, 0.0)
_NY: Vec3 = (0.0, -1.0, 0.0)
_Z: Vec3 = (0.0, 0.0, 1.0)
_NZ: Vec3 = (0.0, 0.0, -1.0)

#: The hips' twist reference: 60 degrees of flexion (about -x, the thigh forward and down), as
#: wasm-ik's body::HIP_TWIST_REFERENCE.
HIP_TWIST_REFERENCE: tuple[float, float, float, float] = (-0.5, 0.0, 0.0, 0.8660254037844386)


def _ball(twist_axis: Vec3, twist: Range, swing_axis: Vec3, swing1: Range, swing2: Range, enforced: bool) -> JointRom:
    return JointRom("ball", twist_axis, twist, swing_axis, swing1, swing2, _Z3, _Z2, enforced)


def _hinge(twist_axis: Vec3, twist: Range, hinge_axis: Vec3, rng: Range) -> JointRom:
    return JointRom("hinge", twist_axis, twist, _Z3, _Z2, _Z2, hinge_axis, rng, True)


def _swing(twist_axis: Vec3, swing_axis: Vec3, swing1: Range, swing2: Range) -> JointRom:
    return JointRom("swing", twist_axis, _Z2, swing_axis, swing1, swing2, _Z3, _Z2, True)


#: Range of motion of every joint, SMPL order (degrees; sources in docs/body-model.md).
ROM: tuple[JointRom, ...] = (
    JointRom("free", _Y, _Z2, _Z3, _Z2, _Z2, _Z3, _Z2, False),
    # Hips: internal rotation to 45 degrees, external to 60 (about -y: external is negative on the
    # left, positive on the right), measured from HIP_TWIST_REFERENCE.
    replace(_ball(_NY, (-60.0, 45.0), _X, (-120.0, 30.0), (-30.0, 50.0), False), twist_reference=HIP_TWIST_REFERENCE),
    replace(_ball(_NY, (-45.0, 60.0), _X, (-120.0, 30.0), (-50.0, 30.0), False), twist_reference=HIP_TWIST_REFERENCE),
    _ball(_Y, (-20.0, 20.0), _X, (-40.0, 60.0), (-20.0, 20.0), False),
    _hinge(_NY, _Z2, _X, (0.0, 150.0)),
    _hinge(_NY, _Z2, _X, (0.0, 150.0)),
    _ball(_Y, (-35.0, 35.0), _X, (-30.0, 50.0), (-30.0, 30.0), False),
    _ball(_NY, (-45.0, 45.0), _X, (-45.0, 40.0), (-20.0, 20.0), True),
    _ball(_NY, (-45.0, 45.0), _X, (-45.0, 40.0), (-20.0, 20.0), True),
    _ball(_Y, (-20.0, 20.0), _X, (-30.0, 30.0), (-20.0, 20.0), False),
    JointRom("hinge", _Z, _Z2, _Z3, _Z2, _Z2, _X, (-30.0, 30.0), False),
    JointRom("hinge", _Z, _Z2, _Z3, _Z2, _Z2, _X, (-30.0, 30.0), False),
    _ball(_Y, (-50.0, 50.0), _X, (-35.0, 50.0), (-30.0, 30.0), False),
    _ball(_X, (-35.0, 35.0), _Z, (-10.0, 45.0), (-30.0, 30.0), False),
    _ball(_NX, (-35.0, 35.0), _Z, (-45.0, 10.0), (-30.0, 30.0), False),
    _ball(_Y, (-40.0, 40.0), _X, (-35.0, 25.0), (-20.0, 20.0), False),
    _ball(_X, (-90.0, 90.0), _Z, (-180.0, 180.0), (-180.0, 180.0), True),
    _ball(_NX, (-90.0, 90.0), _Z, (-180.0, 180.0), (-180.0, 180.0), True),
    _hinge(_X, (-80.0, 80.0), _NY, (0.0, 150.0)),
    _hinge(_NX, (-80.0, 80.0), _Y, (0.0, 150.0)),
    _swing(_X, _NZ, (-70.0, 70.0), (-25.0, 35.0)),
    _swing(_NX, _Z, (-70.0, 70.0), (-35.0, 25.0)),
)


@dataclass(frozen=True)
class SwivelReference:
    """Body-fixed swivel reference of a limb, in the frame of the limb base's parent (collar for
    arms, pelvis for legs): the axis `n0` the limb points along at the centre of its range, the
    direction `t0` (perpendicular to it) where swivel 0 puts the elbow or knee there, and the sign
    that makes a positive swivel move the elbow or knee away from the body on both sides.
    See docs/swivel.md.
    """

    n0: Vec3
    t0: Vec3
    sign: float


#: One per limb, in `LIMB_NAMES` order.
SWIVEL_REFERENCES: tuple[SwivelReference, ...] = (
    SwivelReference(n0=(0.5, 0.0, 0.85), t0=(0.0, -1.0, 0.0), sign=1.0),
    SwivelReference(n0=(-0.5, 0.0, 0.85), t0=(0.0, -1.0, 0.0), sign=-1.0),
    SwivelReference(n0=(0.0, -1.0, 0.0), t0=(0.0, 0.0, 1.0), sign=-1.0),
    SwivelReference(n0=(0.0, -1.0, 0.0), t0=(0.0, 0.0, 1.0), sign=1.0),
)

#: Pelvis to neck along the spine chain (spine1 + spine2 + spine3 + neck offsets).
TORSO_CHAIN: tuple[Joint, ...] = (Joint.SPINE1, Joint.SPINE2, Joint.SPINE3, Joint.NECK)
#: Joints whose offsets follow the torso length (the collars hang off spine3 at its top).
TORSO_SCALED: tuple[Joint, ...] = (
    Joint.SPINE1, Joint.SPINE2, Joint.SPINE3, Joint.NECK, Joint.LEFT_COLLAR, Joint.RIGHT_COLLAR,
)

#: The error fields, with the same names the Rust `BodyError::field` and the vectors use.
BODY_ERROR_FIELDS: tuple[str, ...] = ("height", "upperArm", "forearm", "thigh", "shank", "torso")


class BodyError(ValueError):
    """A length given to `Body.from_height` is not a finite positive number of metres.

    `field` names it as the Rust `BodyError::field` and the test vectors do: "height",
    "upperArm", "forearm", "thigh", "shank" or "torso".
    """

    def __init__(self, field: str, value: object) -> None:
        self.field = field
        self.value = value
        super().__init__(
            f"Body.from_height: {field} must be a finite positive length in metres, got {value!r}"
        )


def _valid_length(v: object) -> bool:
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        return False
    x = float(v)
    return math.isfinite(x) and x > 0.0


def _length(v: Vec3) -> float:
    # glam DVec3::length: sqrt of the dot product, summed left to right.
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _scale(v: Vec3, s: float) -> Vec3:
    return (v[0] * s, v[1] * s, v[2] * s)


def _with_length(v: Vec3, length: float) -> Vec3:
    # glam DVec3::normalize multiplies by the reciprocal length; then `* l`.
    return _scale(_scale(v, 1.0 / _length(v)), length)


@dataclass(frozen=True)
class Body:
    """A person's body: rest offsets plus the two lengths that place it on the floor and under
    its height. `offsets` holds 22 (x, y, z) tuples in metres, SMPL order."""

    offsets: tuple[Vec3, ...]
    ankle_height: float
    head_top: float

    def __post_init__(self) -> None:
        offsets = tuple(tuple(float(c) for c in o) for o in self.offsets)
        if len(offsets) != JOINT_COUNT or any(len(o) != 3 for o in offsets):
            raise ValueError(f"Body: offsets must be {JOINT_COUNT} (x, y, z) triples")
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "ankle_height", float(self.ankle_height))
        object.__setattr__(self, "head_top", float(self.head_top))

    @classmethod
    def default(cls) -> Body:
        """The default adult body (the rig's own proportions, 1.6715 m tall)."""
        return cls(DEFAULT_OFFSETS, DEFAULT_ANKLE_HEIGHT, DEFAULT_HEAD_TOP)

    def height(self) -> float:
        """Standing height: sole to the top of the head in the rest pose."""
        y = self.head_top
        j = int(Joint.HEAD)
        while j > 0:
            y += self.offsets[j][1]
            j = PARENTS[j]
        foot = -self.ankle_height
        k = int(Joint.LEFT_ANKLE)
        while k > 0:
            foot += self.offsets[k][1]
            k = PARENTS[k]
        return y - foot

    def torso_length(self) -> float:
        """Pelvis to neck along the spine chain (lengths of the spine1..neck offsets)."""
        total = 0.0
        for j in TORSO_CHAIN:
            total += _length(self.offsets[j])
        return total

    @classmethod
    def from_height(
        cls,
        height: float,
        *,
        upper_arm: Optional[float] = None,
        forearm: Optional[float] = None,
        thigh: Optional[float] = None,
        shank: Optional[float] = None,
        torso: Optional[float] = None,
    ) -> Body:
        """The default body scaled uniformly to `height`, then with any segment overridden.

        `upper_arm`, `forearm`, `thigh` and `shank` set the length of both sides' segment;
        `torso` (pelvis to neck along the spine chain) scales spine1, spine2, spine3, neck and
        both collars. The resulting standing height follows from the overrides (see `height()`).
        Raises `BodyError` for a length that is not a finite positive number.
        """
        if not _valid_length(height):
            raise BodyError("height", height)
        checks = (
            (upper_arm, "upperArm"),
            (forearm, "forearm"),
            (thigh, "thigh"),
            (shank, "shank"),
            (torso, "torso"),
        )
        for value, field in checks:
            if value is not None and not _valid_length(value):
                raise BodyError(field, value)

        base = cls.default()
        s = float(height) / base.height()
        offsets = [_scale(o, s) for o in base.offsets]
        ankle_height = base.ankle_height * s
        head_top = base.head_top * s

        def set_length(joints: tuple[Joint, Joint], length: Optional[float]) -> None:
            if length is not None:
                for j in joints:
                    offsets[j] = _with_length(offsets[j], float(length))

        set_length((Joint.LEFT_ELBOW, Joint.RIGHT_ELBOW), upper_arm)
        set_length((Joint.LEFT_WRIST, Joint.RIGHT_WRIST), forearm)
        set_length((Joint.LEFT_KNEE, Joint.RIGHT_KNEE), thigh)
        set_length((Joint.LEFT_ANKLE, Joint.RIGHT_ANKLE), shank)
        if torso is not None:
            current = cls(tuple(offsets), ankle_height, head_top).torso_length()
            k = float(torso) / current
            for j in TORSO_SCALED:
                offsets[j] = _scale(offsets[j], k)
        return cls(tuple(offsets), ankle_height, head_top)


__all__ = [
    "BODY_ERROR_FIELDS",
    "Body",
    "BodyError",
    "DEFAULT_ANKLE_HEIGHT",
    "DEFAULT_HEAD_TOP",
    "DEFAULT_OFFSETS",
    "JOINT_COUNT",
    "JOINT_KINDS",
    "JOINT_NAMES",
    "Joint",
    "JointKind",
    "JointRom",
    "LIMB_JOINTS",
    "LIMB_NAMES",
    "PARENTS",
    "HIP_TWIST_REFERENCE",
    "ROM",
    "SWIVEL_REFERENCES",
    "SwivelReference",
    "TORSO_CHAIN",
    "TORSO_SCALED",
]
