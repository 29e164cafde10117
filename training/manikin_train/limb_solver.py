"""A numpy port of the analytic 7-DoF limb solver, vectorised over a batch of limbs.

The reference is the Rust crate (`wasm-ik/src/limb.rs`, `wasm-ik/src/math.rs`,
`wasm-ik/src/skeleton.rs`); conventions are in `docs/swivel.md` and the flat layouts in
`docs/solver-abi.md`. This module is what the training side uses to correct motion-capture data
biomechanically: the same solve, the same inverse (`swivel_from_pose`), the same degrees of
freedom (`joint_angles`, `rotations_from_angles`), on arrays of N limbs of one spec at a time.

Arrays: quaternions are (..., 4) in (x, y, z, w) order, vectors (..., 3), angles in radians.
A batch is N rows; every per-row argument is (N, k) (a single row (k,) is broadcast to N).

Arithmetic follows the Rust code and glam's formulas operation by operation (the same
products, sums and their order), so the results agree with the Rust crate to rounding of the
transcendental functions (about 1e-15), far inside the 1e-5 the shared vectors
(`tests/vectors/limb-solver.json`) are checked to. The planar fast path and the general path are
taken under the same conditions as in Rust.

The stateful variant (`solve` with a state) computes everything that does not depend on the
state for all frames at once and revisits in order only the frames bent less than
CONTINUITY_NONE_DEG (about 1 ms each); for many clips at once, `solve_frame` advances N
independent sequences by one frame, vectorised over N.

Errors: a spec or an input the Rust solver refuses raises `LimbSolverError` (a `ValueError`)
with the same negative `code` as the wasm boundary, the Rust variant name as `kind`, the
offending `field` and, for batch inputs, the first offending row as `index`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from .body import JOINT_COUNT, LIMB_JOINTS, ROM, SWIVEL_REFERENCES, Joint

# --------------------------------------------------------------------------------------------
# Layouts and constants (mirrors of wasm-ik/src/limb.rs).
# --------------------------------------------------------------------------------------------

SPEC_LEN = 33
INPUT_LEN = 18
OUTPUT_LEN = 20
STATE_LEN = 4

#: Spec field name -> (offset, length) in the flat 33-float spec.
SPEC_FIELDS: dict[str, tuple[int, int]] = {
    "mid_offset": (0, 3),
    "end_offset": (3, 3),
    "hinge_axis": (6, 3),
    "hinge_range": (9, 2),
    "base_twist": (11, 2),
    "end_twist": (13, 2),
    "swing_axis": (15, 3),
    "swing1": (18, 2),
    "swing2": (20, 2),
    "swivel_axis": (22, 3),
    "swivel_zero": (25, 3),
    "swivel_sign": (28, 1),
    "twist_at_mid": (29, 1),
    "aim_offset": (30, 3),
}

#: Flat limb input (18): field -> (offset, length).
INPUT_FIELDS: dict[str, tuple[int, int]] = {
    "parent_rot": (0, 4),
    "base": (4, 3),
    "target": (7, 3),
    "target_rot": (10, 4),
    "swivel": (14, 1),
    "aim": (15, 3),
}

# Flag bits (same values as Rust `limb::flags`).
TARGET_FAR = 1
TARGET_NEAR = 2
BASE_TWIST_LIMIT = 4
END_TWIST_LIMIT = 8
END_SWING_LIMIT = 16
AXIS_FALLBACK = 32
SWIVEL_UNDEFINED = 64
CONTINUITY_BLEND = 128

#: Bend (degrees past the least-flexed angle) below which the stateful variant keeps the
#: previous frame's swivel, and above which it follows the input alone.
CONTINUITY_FULL_DEG = 8.0
CONTINUITY_NONE_DEG = 25.0
#: Slack (sine-of-half-angle units) a twist or swing may pass a bound and still count inside.
LIMIT_TOLERANCE = 1e-12
#: Largest accepted magnitude of a position coordinate, aim coordinate or swivel.
MAX_MAGNITUDE = 1e6
#: Aim directions shorter than this count as "no aim".
MIN_AIM = 1e-9

_PI = math.pi
_TAU = 2.0 * math.pi
_TO_DEG = 180.0 / math.pi  # Rust f64::to_degrees
_TO_RAD = math.pi / 180.0  # Rust f64::to_radians

#: Rust `SolveError` codes (negative, as at the wasm boundary).
ERROR_CODES: dict[str, int] = {
    "SpecNotFinite": -1,
    "MidOffsetZero": -2,
    "EndOffsetZero": -3,
    "HingeAxisZero": -4,
    "HingeDegenerate": -5,
    "RangeInverted": -6,
    "SwivelReferenceInvalid": -7,
    "SwingAxisInvalid": -8,
    "ParentRotationInvalid": -10,
    "BasePositionInvalid": -11,
    "TargetPositionInvalid": -12,
    "TargetRotationInvalid": -13,
    "SwivelInvalid": -14,
    "AimInvalid": -15,
    "MidPositionInvalid": -16,
    "BaseRotationInvalid": -17,
    "RootPositionInvalid": -18,
    "LocalRotationInvalid": -19,
    "BodyInvalid": -20,
    "BadArguments": -30,
}


class LimbSolverError(ValueError):
    """A spec or input the solver refuses.

    `kind` is the Rust `SolveError` variant name, `code` its negative code at the wasm boundary,
    `field` the spec field or argument at fault, `index` the first bad row of a batch (or None).
    """

    def __init__(self, kind: str, field: str, detail: str = "", index: Optional[int] = None) -> None:
        self.kind = kind
        self.code = ERROR_CODES[kind]
        self.field = field
        self.index = index
        where = f" (row {index})" if index is not None else ""
        msg = f"{kind} ({self.code}): {field}{where}"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)


# --------------------------------------------------------------------------------------------
# Vector and quaternion helpers, glam's formulas, broadcasting over leading axes.
# --------------------------------------------------------------------------------------------


def _f(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def dot3(a, b) -> np.ndarray:
    """glam DVec3::dot: (ax bx) + (ay by) + (az bz), summed left to right."""
    a, b = _f(a), _f(b)
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a, b) -> np.ndarray:
    """glam DVec3::cross."""
    a, b = _f(a), _f(b)
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - by * az, az * bx - bz * ax, ax * by - bx * ay], axis=-1)


def length3(v) -> np.ndarray:
    return np.sqrt(dot3(v, v))


def normalize3(v) -> np.ndarray:
    """glam DVec3::normalize: v * (1 / length)."""
    v = _f(v)
    with np.errstate(divide="ignore", invalid="ignore"):
        return v * (1.0 / length3(v))[..., None]


def perpendicular(v, n) -> np.ndarray:
    """`v` without its component along the unit `n`."""
    v, n = _f(v), _f(n)
    return v - n * dot3(v, n)[..., None]


def any_orthonormal_vector(v) -> np.ndarray:
    """glam DVec3::any_orthonormal_vector (Pixar's branchless basis; signum(+-0) = +-1)."""
    v = _f(v)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    sign = np.copysign(1.0, z)
    a = -1.0 / (sign + z)
    b = x * y * a
    return np.stack([b, sign + y * y * a, -y], axis=-1)


def quat_dot(a, b) -> np.ndarray:
    a, b = _f(a), _f(b)
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2] + a[..., 3] * b[..., 3]


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a * b (glam DQuat::mul_quat), (x, y, z, w)."""
    a, b = _f(a), _f(b)
    x0, y0, z0, w0 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    x1, y1, z1, w1 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        ],
        axis=-1,
    )


def quat_rotate(q, v) -> np.ndarray:
    """Rotate `v` by the unit `q` (glam DQuat::mul_vec3)."""
    q, v = _f(q), _f(v)
    w = q[..., 3]
    b = q[..., :3]
    b2 = dot3(b, b)
    return (
        v * (w * w - b2)[..., None]
        + b * (dot3(v, b) * 2.0)[..., None]
        + cross(b, v) * (w * 2.0)[..., None]
    )


def quat_conjugate(q) -> np.ndarray:
    q = _f(q)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_normalize(q) -> np.ndarray:
    """glam DQuat::normalize: q * (1 / length)."""
    q = _f(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q * (1.0 / np.sqrt(quat_dot(q, q)))[..., None]


def canonical(q) -> np.ndarray:
    """The same rotation with a non-negative scalar part (q and -q are the same rotation)."""
    q = _f(q)
    return np.where((q[..., 3] < 0.0)[..., None], q * -1.0, q)


def quat_from_axis_angle(axis, angle) -> np.ndarray:
    """Rotation by `angle` about the unit `axis` (glam DQuat::from_axis_angle)."""
    axis, angle = _f(axis), _f(angle)
    h = angle * 0.5
    s, c = np.sin(h), np.cos(h)
    v = axis * s[..., None]
    shape = np.broadcast_shapes(v.shape[:-1], c.shape)
    return np.concatenate([np.broadcast_to(v, shape + (3,)), np.broadcast_to(c, shape)[..., None]], axis=-1)


def quat_from_xyz_w(v, w) -> np.ndarray:
    v, w = _f(v), _f(w)
    shape = np.broadcast_shapes(v.shape[:-1], w.shape)
    return np.concatenate([np.broadcast_to(v, shape + (3,)), np.broadcast_to(w, shape)[..., None]], axis=-1)


def quat_from_rotation_arc(a, b) -> np.ndarray:
    """Shortest rotation taking the unit `a` onto the unit `b` (glam DQuat::from_rotation_arc)."""
    a, b = _f(a), _f(b)
    one_minus_eps = 1.0 - 2.0 * np.finfo(np.float64).eps
    d = dot3(a, b)
    c = cross(a, b)
    general = quat_normalize(quat_from_xyz_w(c, 1.0 + d))
    shape = general.shape
    half_turn = quat_from_axis_angle(any_orthonormal_vector(np.broadcast_to(a, shape[:-1] + (3,))), _PI)
    ident = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), shape)
    out = np.where((d < -one_minus_eps)[..., None], half_turn, general)
    return np.where((d > one_minus_eps)[..., None], ident, out)


def quat_from_mat3(x_axis, y_axis, z_axis) -> np.ndarray:
    """Quaternion of a rotation matrix given by its columns (glam DQuat::from_rotation_axes)."""
    x_axis, y_axis, z_axis = np.broadcast_arrays(_f(x_axis), _f(y_axis), _f(z_axis))
    m00, m01, m02 = x_axis[..., 0], x_axis[..., 1], x_axis[..., 2]
    m10, m11, m12 = y_axis[..., 0], y_axis[..., 1], y_axis[..., 2]
    m20, m21, m22 = z_axis[..., 0], z_axis[..., 1], z_axis[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        dif10 = m11 - m00
        omm22 = 1.0 - m22
        four_xsq = omm22 - dif10
        inv4x = 0.5 / np.sqrt(four_xsq)
        qx = np.stack([four_xsq * inv4x, (m01 + m10) * inv4x, (m02 + m20) * inv4x, (m12 - m21) * inv4x], -1)
        four_ysq = omm22 + dif10
        inv4y = 0.5 / np.sqrt(four_ysq)
        qy = np.stack([(m01 + m10) * inv4y, four_ysq * inv4y, (m12 + m21) * inv4y, (m20 - m02) * inv4y], -1)
        sum10 = m11 + m00
        opm22 = 1.0 + m22
        four_zsq = opm22 - sum10
        inv4z = 0.5 / np.sqrt(four_zsq)
        qz = np.stack([(m02 + m20) * inv4z, (m12 + m21) * inv4z, four_zsq * inv4z, (m01 - m10) * inv4z], -1)
        four_wsq = opm22 + sum10
        inv4w = 0.5 / np.sqrt(four_wsq)
        qw = np.stack([(m12 - m21) * inv4w, (m20 - m02) * inv4w, (m01 - m10) * inv4w, four_wsq * inv4w], -1)
    low = np.where((dif10 <= 0.0)[..., None], qx, qy)
    high = np.where((sum10 <= 0.0)[..., None], qz, qw)
    return np.where((m22 <= 0.0)[..., None], low, high)


def _mat3_mul_vec3(c0, c1, c2, v) -> np.ndarray:
    # glam DMat3::mul_vec3: x_axis * v.x + y_axis * v.y + z_axis * v.z, added in that order.
    return c0 * v[..., 0:1] + c1 * v[..., 1:2] + c2 * v[..., 2:3]


def frame_to_frame(a, b, c, d) -> np.ndarray:
    """Rotation mapping the orthonormal frame (a, b, a x b) onto (c, d, c x d), through the
    rotation matrix `to * from^T` as in Rust `math::frame_to_frame`."""
    a, b, c, d = np.broadcast_arrays(_f(a), _f(b), _f(c), _f(d))
    e_from = cross(a, b)
    e_to = cross(c, d)
    # Columns of from^T are the rows of from = (a, b, a x b) as columns.
    ft0 = np.stack([a[..., 0], b[..., 0], e_from[..., 0]], -1)
    ft1 = np.stack([a[..., 1], b[..., 1], e_from[..., 1]], -1)
    ft2 = np.stack([a[..., 2], b[..., 2], e_from[..., 2]], -1)
    m0 = _mat3_mul_vec3(c, d, e_to, ft0)
    m1 = _mat3_mul_vec3(c, d, e_to, ft1)
    m2 = _mat3_mul_vec3(c, d, e_to, ft2)
    return quat_normalize(quat_from_mat3(m0, m1, m2))


def wrap_angle(a) -> np.ndarray:
    """Wrap into (-pi, pi] (Rust `math::wrap_angle`: round half to even, no fmod)."""
    a = _f(a)
    inside = (a > -_PI) & (a <= _PI)
    with np.errstate(invalid="ignore"):
        r = a - _TAU * np.rint(a / _TAU)
        r = np.where(r <= -_PI, r + _TAU, np.where(r > _PI, r - _TAU, r))
    return np.where(inside, a, r)


def twist_angle(q, axis) -> np.ndarray:
    """Swing-twist angle of `q` about the unit `axis`, in (-pi, pi]."""
    q = canonical(q)
    axis = _f(axis)
    y = q[..., 0] * axis[..., 0] + q[..., 1] * axis[..., 1] + q[..., 2] * axis[..., 2]
    w = q[..., 3]
    zero = (np.abs(y) < 1e-300) & (np.abs(w) < 1e-300)
    return np.where(zero, 0.0, wrap_angle(2.0 * np.arctan2(y, w)))


def falloff(x, edge0: float, edge1: float) -> np.ndarray:
    """Hermite smoothstep from 1 at `edge0` down to 0 at `edge1`."""
    x = _f(x)
    t = (x - edge0) / (edge1 - edge0)
    mid = 1.0 - t * t * (3.0 - 2.0 * t)
    return np.where(x <= edge0, 1.0, np.where(x >= edge1, 0.0, mid))


def _clamp_to(x, lo: float, hi: float) -> np.ndarray:
    # Rust `clamp_to`: NaN passes through.
    return np.where(x < lo, lo, np.where(x > hi, hi, x))


_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])

# --------------------------------------------------------------------------------------------
# The spec.
# --------------------------------------------------------------------------------------------


def _field_of(i: int) -> str:
    for name, (at, n) in SPEC_FIELDS.items():
        if at <= i < at + n:
            return name
    raise IndexError(i)


def _ordered(r: tuple[float, float]) -> bool:
    return r[0] <= r[1] and r[0] >= -_PI and r[1] <= _PI


def _half_angles(r: tuple[float, float]) -> tuple[tuple[float, float], tuple[float, float]]:
    return ((math.cos(0.5 * r[0]), math.sin(0.5 * r[0])), (math.cos(0.5 * r[1]), math.sin(0.5 * r[1])))


@dataclass(frozen=True, eq=False)
class _Planar:
    swivel_frame: np.ndarray  # (4,) rotation taking (x, y, z) to (n0, t0, n0 x t0)
    rest_frame_inv: np.ndarray  # (4,) inverse of the rotation taking (x, y, z) to the rest limb frame


@dataclass(frozen=True, eq=False)
class LimbSpec:
    """A validated limb spec with everything the solve needs precomputed (Rust `Limb::new`).

    Build it with `LimbSpec.from_flat(spec33)` or `limb_spec(offsets, limb)`.
    """

    raw: np.ndarray
    o1: np.ndarray
    o2: np.ndarray
    o1n: np.ndarray
    o2n: np.ndarray
    hinge: np.ndarray
    l1: float
    l2: float
    a: float
    r: float
    r_inv: float
    theta0: float
    half0: tuple[float, float]
    theta_lo: float
    theta_hi: float
    k_min: float
    k_max: float
    d_min: float
    d_max: float
    base_twist: tuple[float, float]
    base_twist_half: tuple[tuple[float, float], tuple[float, float]]
    end_twist: tuple[float, float]
    end_twist_half: tuple[tuple[float, float], tuple[float, float]]
    swing_f: np.ndarray
    swing_g: np.ndarray
    swing1: tuple[float, float]
    swing2: tuple[float, float]
    swing1_sin: tuple[float, float]
    swing2_sin: tuple[float, float]
    n0: np.ndarray
    t0: np.ndarray
    sign: float
    twist_at_mid: bool
    aim: np.ndarray
    has_aim: bool
    straight_side: np.ndarray
    planar: Optional[_Planar]

    @classmethod
    def from_flat(cls, spec: Sequence[float]) -> "LimbSpec":
        """Validate and prepare a flat 33-float spec (see `SPEC_FIELDS`). Raises
        `LimbSolverError` (a ValueError) with the Rust error and the field at fault."""
        try:
            raw = np.array(spec, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as e:
            raise LimbSolverError("BadArguments", "spec", f"not an array of numbers ({e})") from None
        if raw.shape != (SPEC_LEN,):
            raise LimbSolverError("BadArguments", "spec", f"must have {SPEC_LEN} numbers, got {raw.size}")
        raw.setflags(write=False)
        bad = ~(np.abs(raw) <= MAX_MAGNITUDE)
        if bad.any():
            i = int(np.argmax(bad))
            raise LimbSolverError("SpecNotFinite", _field_of(i), f"spec[{i}] = {raw[i]!r} is not finite or beyond 1e6")

        def v3(i: int) -> np.ndarray:
            return raw[i : i + 3].copy()

        def rng(name: str) -> tuple[float, float]:
            at = SPEC_FIELDS[name][0]
            return (float(raw[at]), float(raw[at + 1]))

        o1 = v3(0)
        o2 = v3(3)
        hinge = v3(6)
        l1 = float(length3(o1))
        l2 = float(length3(o2))
        if l1 < 1e-6:
            raise LimbSolverError("MidOffsetZero", "mid_offset", "zero length")
        if l2 < 1e-6:
            raise LimbSolverError("EndOffsetZero", "end_offset", "zero length")
        if float(length3(hinge)) < 1e-9:
            raise LimbSolverError("HingeAxisZero", "hinge_axis", "zero length")
        hinge = normalize3(hinge)
        hinge_range = rng("hinge_range")
        base_twist, end_twist, swing1, swing2 = rng("base_twist"), rng("end_twist"), rng("swing1"), rng("swing2")
        if not (hinge_range[0] <= hinge_range[1]):
            raise LimbSolverError("RangeInverted", "hinge_range", f"{hinge_range} is not ordered")
        for name, rr in (("base_twist", base_twist), ("end_twist", end_twist), ("swing1", swing1), ("swing2", swing2)):
            if not _ordered(rr):
                raise LimbSolverError("RangeInverted", name, f"{rr} is not an ordered range inside [-pi, pi]")
        p = hinge * float(dot3(o2, hinge))
        q = o2 - p
        w0 = o1 + p
        a = float(dot3(w0, w0) + dot3(q, q))
        b = 2.0 * float(dot3(w0, q))
        c = 2.0 * float(dot3(w0, cross(hinge, q)))
        r = math.hypot(b, c)
        if r < 1e-6 * l1 * l2:
            raise LimbSolverError("HingeDegenerate", "hinge_axis", "the hinge is parallel to the end segment")
        theta0 = math.atan2(c, b)
        theta_lo = max(hinge_range[0], theta0)
        theta_hi = min(hinge_range[1], theta0 + _PI)
        if theta_lo > theta_hi:
            raise LimbSolverError("RangeInverted", "hinge_range", "no flexion of the range shortens the limb")
        k_max = math.cos(theta_lo - theta0)
        k_min = math.cos(theta_hi - theta0)
        d_max = math.sqrt(max(a + r * k_max, 0.0))
        d_min = math.sqrt(max(a + r * k_min, 0.0))
        o2n = o2 / l2
        swing_f = perpendicular(v3(15), o2n)
        if float(length3(swing_f)) < 1e-6:
            raise LimbSolverError("SwingAxisInvalid", "swing_axis", "zero or parallel to the end bone")
        swing_f = normalize3(swing_f)
        swing_g = cross(o2n, swing_f)
        n0 = v3(22)
        t0 = v3(25)
        sign = float(raw[28])
        if float(length3(n0)) < 1e-9:
            raise LimbSolverError("SwivelReferenceInvalid", "swivel_axis", "zero length")
        if sign != 1.0 and sign != -1.0:
            raise LimbSolverError("SwivelReferenceInvalid", "swivel_sign", f"must be +1 or -1, got {sign!r}")
        n0 = normalize3(n0)
        t0 = perpendicular(t0, n0)
        if float(length3(t0)) < 1e-6:
            raise LimbSolverError("SwivelReferenceInvalid", "swivel_zero", "zero or parallel to the swivel axis")
        aim = v3(30)
        has_aim = float(length3(aim)) > 1e-9
        aim = normalize3(aim) if has_aim else np.zeros(3)
        c0, s0 = math.cos(0.5 * theta0), math.sin(0.5 * theta0)
        bent = o1 + quat_rotate(quat_from_axis_angle(hinge, theta_lo + 1e-4), o2)
        straight_side = perpendicular(o1, normalize3(bent))
        if float(length3(straight_side)) < 1e-12 * l1:
            raise LimbSolverError("HingeDegenerate", "hinge_axis", "the limb has no side as it leaves full extension")
        straight_side = normalize3(straight_side)
        o1n = o1 / l1
        planar = None
        if abs(float(dot3(hinge, o1n))) < 1e-12 and abs(float(dot3(hinge, o2n))) < 1e-12:
            psign = 1.0 if float(dot3(cross(o1n, bent), hinge)) >= 0.0 else -1.0
            side0 = -psign * cross(hinge, o1n)
            t0u = normalize3(t0)
            planar = _Planar(
                swivel_frame=frame_to_frame(_X, _Y, n0, t0u),
                rest_frame_inv=quat_conjugate(frame_to_frame(_X, _Y, o1n, side0)),
            )
        return cls(
            raw=raw,
            o1=o1,
            o2=o2,
            o1n=o1n,
            o2n=o2n,
            hinge=hinge,
            l1=l1,
            l2=l2,
            a=a,
            r=r,
            r_inv=1.0 / r,
            theta0=theta0,
            half0=(c0, s0),
            theta_lo=theta_lo,
            theta_hi=theta_hi,
            k_min=k_min,
            k_max=k_max,
            d_min=d_min,
            d_max=d_max,
            base_twist=base_twist,
            base_twist_half=_half_angles(base_twist),
            end_twist=end_twist,
            end_twist_half=_half_angles(end_twist),
            swing_f=swing_f,
            swing_g=swing_g,
            swing1=swing1,
            swing2=swing2,
            swing1_sin=(math.sin(0.5 * swing1[0]), math.sin(0.5 * swing1[1])),
            swing2_sin=(math.sin(0.5 * swing2[0]), math.sin(0.5 * swing2[1])),
            n0=n0,
            t0=normalize3(t0),
            sign=sign,
            twist_at_mid=float(raw[29]) != 0.0,
            aim=aim,
            has_aim=has_aim,
            straight_side=straight_side,
            planar=planar,
        )

    def reach(self) -> tuple[float, float]:
        """Reachable base-to-end distances within the hinge range: (min, max)."""
        return (self.d_min, self.d_max)

    def hinge_range(self) -> tuple[float, float]:
        """Flexion range actually used (the spec's, limited to where flexion shortens the limb)."""
        return (self.theta_lo, self.theta_hi)

    def ranges(self) -> np.ndarray:
        """(5, 2) ranges matching `joint_angles`: base twist, hinge, end twist, swing1, swing2."""
        return np.array([self.base_twist, (self.theta_lo, self.theta_hi), self.end_twist, self.swing1, self.swing2])

    @property
    def is_planar(self) -> bool:
        """Whether the planar fast path applies (hinge perpendicular to both segments)."""
        return self.planar is not None

    # Internals shared by the solve and the inverse (vectorised over rows).

    def _reference(self, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Swivel reference (u, v) for unit limb axes `n` (N, 3): (n0, t0) transported to n."""
        c = cross(self.n0, n)
        d = dot3(self.n0, n)
        ct = cross(c, self.t0)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.t0 + ct + cross(c, ct) / (1.0 + d)[..., None]
        u = np.where((d > -1.0 + 1e-9)[..., None], u, -self.t0)
        u = normalize3(perpendicular(u, n))
        return u, cross(n, u) * self.sign

    def _hinge_rotation(self, k: np.ndarray) -> np.ndarray:
        cx = np.sqrt(0.5 * (1.0 + k))
        sx = np.sqrt(0.5 * (1.0 - k))
        c0, s0 = self.half0
        c = c0 * cx - s0 * sx
        s = s0 * cx + c0 * sx
        return quat_from_xyz_w(self.hinge * s[..., None], c)

    def _rest_side(self, wn: np.ndarray) -> np.ndarray:
        return normalize3(perpendicular(self.o1 + self.straight_side * (1e-9 * self.l1), wn))

    def _base_rotation_general(self, n, hinge_q, phi) -> np.ndarray:
        w = self.o1 + quat_rotate(hinge_q, self.o2)
        ok = dot3(w, w) > 1e-24 * self.l1 * self.l1
        wn = np.where(ok[..., None], normalize3(w), any_orthonormal_vector(self.o1n))
        side = self._rest_side(wn)
        u, v = self._reference(n)
        sp, cp = np.sin(phi), np.cos(phi)
        return frame_to_frame(wn, side, n, u * cp[..., None] + v * sp[..., None])

    def _base_rotation_planar(self, n, d, phi) -> np.ndarray:
        p = self.planar
        cos_alpha = np.clip((self.l1 * self.l1 - self.l2 * self.l2 + d * d) / (2.0 * self.l1 * d), -1.0, 1.0)
        cz = np.sqrt(0.5 * (1.0 + cos_alpha))
        sz = np.sqrt(0.5 * (1.0 - cos_alpha))
        c = cross(self.n0, n)
        w = 1.0 + dot3(self.n0, n)
        arc = quat_from_xyz_w(c, w) * np.sqrt(0.5 / w)[..., None]
        h = 0.5 * self.sign * phi
        sx, cx = np.sin(h), np.cos(h)
        spin_turn = np.stack([sx * cz, -sx * sz, cx * sz, cx * cz], axis=-1)
        return quat_multiply(quat_multiply(arc, quat_multiply(p.swivel_frame, spin_turn)), p.rest_frame_inv)


def _twist_in_range(q, axis, h) -> np.ndarray:
    q = canonical(q)
    y = q[..., 0] * axis[0] + q[..., 1] * axis[1] + q[..., 2] * axis[2]
    w = q[..., 3]
    return (y * h[0][0] - w * h[0][1] >= -LIMIT_TOLERANCE) & (y * h[1][0] - w * h[1][1] <= LIMIT_TOLERANCE)


def _rotation_for_twist(q, n, axis, h) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cos, sin) of the half angle of the rotation about `n` that gives `q` the twist `h`,
    with cos >= 0, and whether it exists (Rust `rotation_for_twist`)."""
    qv = q[..., :3]
    y0 = dot3(qv, axis)
    y1 = q[..., 3] * dot3(n, axis) + dot3(cross(n, qv), axis)
    x0 = q[..., 3]
    x1 = -dot3(n, qv)
    ch, sh = h
    alpha = sh * x0 - ch * y0
    beta = sh * x1 - ch * y1
    ln = np.hypot(alpha, beta)
    some = ~(ln < 1e-14)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = beta / ln
        s = -alpha / ln
    neg = c < 0.0
    return np.where(neg, -c, c), np.where(neg, -s, s), some


# --------------------------------------------------------------------------------------------
# Specs from a body.
# --------------------------------------------------------------------------------------------


def limb_spec_flat(offsets, limb: int) -> np.ndarray:
    """The flat spec (33,) of limb `limb` (0 left arm, 1 right arm, 2 left leg, 3 right leg) for
    22 x 3 rest offsets, from the body model's ROM table and swivel references (Rust
    `skeleton::limb_spec`)."""
    if isinstance(limb, bool) or not isinstance(limb, (int, np.integer)) or not 0 <= int(limb) < 4:
        raise LimbSolverError("BadArguments", "limb", f"must be 0..3, got {limb!r}")
    limb = int(limb)
    try:
        off = np.array(offsets, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise LimbSolverError("BodyInvalid", "offsets", f"not an array of numbers ({e})") from None
    if off.shape != (JOINT_COUNT, 3):
        raise LimbSolverError("BodyInvalid", "offsets", f"must be ({JOINT_COUNT}, 3), got {off.shape}")
    base, mid, end = (int(j) for j in LIMB_JOINTS[limb])
    is_arm = limb < 2
    s = np.zeros(SPEC_LEN)

    def put(name: str, v) -> None:
        at, n = SPEC_FIELDS[name]
        s[at : at + n] = np.asarray(v, dtype=np.float64).reshape(n)

    def deg(r) -> list[float]:
        return [float(r[0]) * _TO_RAD, float(r[1]) * _TO_RAD]

    mid_rom = ROM[mid]
    put("mid_offset", off[mid])
    put("end_offset", off[end])
    put("hinge_axis", mid_rom.hinge_axis)
    put("hinge_range", deg(mid_rom.hinge))
    put("base_twist", deg(ROM[base].twist))
    twist_owner = mid_rom if is_arm else ROM[end]
    put("end_twist", deg(twist_owner.twist))
    put("swing_axis", ROM[end].swing_axis)
    put("swing1", deg(ROM[end].swing1))
    put("swing2", deg(ROM[end].swing2))
    ref = SWIVEL_REFERENCES[limb]
    put("swivel_axis", ref.n0)
    put("swivel_zero", ref.t0)
    put("swivel_sign", [ref.sign])
    put("twist_at_mid", [1.0 if is_arm else 0.0])
    if not is_arm:
        toe = Joint.LEFT_FOOT if limb == 2 else Joint.RIGHT_FOOT
        put("aim_offset", off[int(toe)])
    return s


def limb_spec(offsets, limb: int) -> LimbSpec:
    """The validated `LimbSpec` of limb `limb` for 22 x 3 rest offsets (see `limb_spec_flat`)."""
    return LimbSpec.from_flat(limb_spec_flat(offsets, limb))


# --------------------------------------------------------------------------------------------
# Input checks.
# --------------------------------------------------------------------------------------------


def _rows(name: str, a, k: Optional[int]) -> np.ndarray:
    """`a` as float64 of shape (N, k) (or (N,) for k None), leading axis added for one row."""
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise LimbSolverError("BadArguments", name, f"not an array of numbers ({e})") from None
    if k is None:
        if arr.ndim > 1:
            raise LimbSolverError("BadArguments", name, f"must be (N,), got {arr.shape}")
        return arr.reshape(-1) if arr.ndim == 1 else arr.reshape(1)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != k:
        raise LimbSolverError("BadArguments", name, f"must be (N, {k}), got {np.shape(a)}")
    return arr


def _broadcast_rows(named: list[tuple[str, np.ndarray]]) -> tuple[int, list[np.ndarray]]:
    sizes = {a.shape[0] for _, a in named}
    n = max(sizes)
    out = []
    for name, a in named:
        if a.shape[0] not in (1, n):
            raise LimbSolverError("BadArguments", name, f"has {a.shape[0]} rows, expected {n} (or 1)")
        out.append(np.broadcast_to(a, (n,) + a.shape[1:]) if a.shape[0] != n else a)
    return n, out


def _bad_position(p: np.ndarray) -> np.ndarray:
    # NaN fails every comparison.
    return ~np.all(np.abs(p) <= MAX_MAGNITUDE, axis=-1)


def _bad_quat(q: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore", invalid="ignore"):
        n2 = q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]
        return ~(np.isfinite(n2) & (n2 >= 0.999 * 0.999) & (n2 <= 1.001 * 1.001))


def _bad_swivel(s: np.ndarray) -> np.ndarray:
    return ~(np.abs(s) <= MAX_MAGNITUDE)


def _raise_first(checks: list[tuple[str, str, np.ndarray]]) -> None:
    """Raise for the first bad row (and, in it, the first bad field in check order), as the
    Rust batch does: every item is checked before anything is solved."""
    first = None
    for kind, field, bad in checks:
        if bad.any():
            i = int(np.argmax(bad))
            if first is None or i < first[0]:
                first = (i, kind, field)
    if first is not None:
        i, kind, field = first
        raise LimbSolverError(kind, field, "not finite, beyond 1e6 or not a unit quaternion", index=i)


def _normalized_quat(q: np.ndarray) -> np.ndarray:
    """Rust `normalized_quat`: checked quaternions scaled to unit length."""
    n2 = quat_dot(q, q)
    scale = np.where(np.abs(n2 - 1.0) > 1e-15, 1.0 / np.sqrt(n2), 1.0)
    return np.where((np.abs(n2 - 1.0) > 1e-15)[..., None], q * scale[..., None], q)


def _check_spec(spec) -> LimbSpec:
    if isinstance(spec, LimbSpec):
        return spec
    return LimbSpec.from_flat(spec)


# --------------------------------------------------------------------------------------------
# The solve.
# --------------------------------------------------------------------------------------------


class _Placed:
    """State-independent first part of `Limb::place` for N rows: limb axis, hinge flexion, the
    blend weight of the continuity rule and the flags so far."""

    __slots__ = ("rp_inv", "n", "k", "d", "flags", "hinge_q", "wgt")

    def __init__(self, L: LimbSpec, rp: np.ndarray, base: np.ndarray, target: np.ndarray) -> None:
        self.rp_inv = quat_conjugate(rp)
        local = quat_rotate(self.rp_inv, target - base)
        dist2 = dot3(local, local)
        dist = np.sqrt(dist2)
        has_axis = dist > 1e-9 * L.l1
        with np.errstate(divide="ignore", invalid="ignore"):
            self.n = np.where(has_axis[:, None], local * (1.0 / dist)[:, None], L.n0)
        flags = np.where(has_axis, 0, AXIS_FALLBACK).astype(np.int64)
        k = (dist2 - L.a) * L.r_inv
        far = k > L.k_max
        near = ~far & (k < L.k_min)
        self.k = np.where(far, L.k_max, np.where(near, L.k_min, k))
        self.d = np.where(far, L.d_max, np.where(near, L.d_min, dist))
        self.flags = flags | np.where(far, TARGET_FAR, 0) | np.where(near, TARGET_NEAR, 0)
        self.hinge_q = L._hinge_rotation(self.k)
        # Bend past the least-flexed angle, for the continuity rule of the stateful variant.
        bend = np.arccos(np.clip(self.k, -1.0, 1.0)) + L.theta0 - L.theta_lo
        self.wgt = falloff(bend * _TO_DEG, CONTINUITY_FULL_DEG, CONTINUITY_NONE_DEG)

    def rows(self, idx) -> "_Placed":
        out = object.__new__(_Placed)
        for name in _Placed.__slots__:
            setattr(out, name, getattr(self, name)[idx])
        return out


def _blend(L: LimbSpec, g: _Placed, phi: np.ndarray, side: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The continuity blend of `Limb::place` for rows whose state is (side (N, 3), valid (N,))."""
    with np.errstate(invalid="ignore", over="ignore"):
        prev = perpendicular(quat_rotate(g.rp_inv, side), g.n)
        blend = valid & (dot3(prev, prev) > 1e-12) & (g.wgt > 0.0)
        if blend.any():
            u, v = L._reference(g.n)
            phi_prev = np.arctan2(dot3(prev, v), dot3(prev, u))
            phi = np.where(blend, phi + g.wgt * wrap_angle(phi_prev - phi), phi)
    return phi, blend


def _base_rotation(L: LimbSpec, g: _Placed, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The base rotation of `Limb::place` for swivels `phi`, with the base twist limit: returns
    (base_q, phi used, BASE_TWIST_LIMIT flag bits)."""
    n_rows = phi.shape[0]
    n, d = g.n, g.d
    base_q = np.empty((n_rows, 4))
    if L.planar is not None:
        fast = (d > 1e-9 * L.l1) & (1.0 + dot3(L.n0, n) > 1e-6)
    else:
        fast = np.zeros(n_rows, dtype=bool)
    if fast.all():
        base_q = L._base_rotation_planar(n, d, phi)
    elif not fast.any():
        base_q = L._base_rotation_general(n, g.hinge_q, phi)
    else:
        base_q[fast] = L._base_rotation_planar(n[fast], d[fast], phi[fast])
        slow = ~fast
        base_q[slow] = L._base_rotation_general(n[slow], g.hinge_q[slow], phi[slow])

    phi = phi.copy()
    flags = np.zeros(n_rows, dtype=np.int64)
    out_of_twist = ~_twist_in_range(base_q, L.o1n, L.base_twist_half)
    if out_of_twist.any():
        idx = np.nonzero(out_of_twist)[0]
        bq, nn = base_q[idx], n[idx]
        lo_c, lo_s, lo_ok = _rotation_for_twist(bq, nn, L.o1n, L.base_twist_half[0])
        hi_c, hi_s, hi_ok = _rotation_for_twist(bq, nn, L.o1n, L.base_twist_half[1])
        # The smaller rotation has the larger cos(half angle).
        take_lo = lo_ok & (~hi_ok | (lo_c >= hi_c))
        some = lo_ok | hi_ok
        c = np.where(take_lo, lo_c, hi_c)
        s = np.where(take_lo, lo_s, hi_s)
        # No rotation about the limb axis changes the twist (a degenerate pose): the twist stays,
        # flagged, since moving it would move the end off the target.
        turn = quat_from_xyz_w(nn * s[:, None], c)
        new_q = quat_normalize(quat_multiply(turn, bq))
        with np.errstate(invalid="ignore"):
            new_phi = phi[idx] + L.sign * 2.0 * np.arctan2(s, c)
        base_q[idx] = np.where(some[:, None], new_q, bq)
        phi[idx] = np.where(some, new_phi, phi[idx])
        flags[idx] = BASE_TWIST_LIMIT
    return base_q, phi, flags


def _state_side(L: LimbSpec, rp: np.ndarray, base_q: np.ndarray, hinge_q: np.ndarray) -> np.ndarray:
    """What the stateful variant keeps: the world mid-joint side of the solved limb."""
    with np.errstate(invalid="ignore", divide="ignore"):
        rest = L._rest_side(normalize3(L.o1 + quat_rotate(hinge_q, L.o2)))
        return quat_rotate(quat_multiply(rp, base_q), rest)


def _finish(
    L: LimbSpec,
    g: _Placed,
    rp: np.ndarray,
    base: np.ndarray,
    target_rot: np.ndarray,
    aim: np.ndarray,
    base_q: np.ndarray,
    phi: np.ndarray,
    flags: np.ndarray,
) -> dict:
    """Rust `Limb::finish`: the end joint, the positions and the output."""
    flags = flags.copy()
    hinge_q = g.hinge_q
    base_world = quat_multiply(rp, base_q)
    hinge_world = quat_multiply(base_world, hinge_q)
    # The end joint: the wanted rotation relative to the hinge frame, split into the twist about
    # the end bone and the swing perpendicular to it.
    hw_inv = quat_conjugate(hinge_world)
    q_rel = quat_multiply(hw_inv, target_rot)
    if L.has_aim:
        use_aim = dot3(aim, aim) > MIN_AIM * MIN_AIM
        if use_aim.any():
            to = normalize3(quat_rotate(hw_inv[use_aim], aim[use_aim]))
            q_rel[use_aim] = quat_from_rotation_arc(L.aim, to)
    q_rel = canonical(q_rel)
    o2n = L.o2n
    ty = q_rel[:, 0] * o2n[0] + q_rel[:, 1] * o2n[1] + q_rel[:, 2] * o2n[2]
    degenerate = (np.abs(ty) < 1e-300) & (np.abs(q_rel[:, 3]) < 1e-300)
    twist_q = quat_normalize(quat_from_xyz_w(o2n * ty[:, None], q_rel[:, 3]))
    twist_q = np.where(degenerate[:, None], _IDENTITY, twist_q)
    swing_q = quat_multiply(quat_conjugate(twist_q), q_rel)
    twist_out = ~_twist_in_range(twist_q, o2n, L.end_twist_half)
    if twist_out.any():
        # Out of range: the bound nearer along the circle.
        t = twist_angle(twist_q[twist_out], o2n)
        near_lo = np.abs(wrap_angle(t - L.end_twist[0])) < np.abs(wrap_angle(t - L.end_twist[1]))
        c = np.where(near_lo, L.end_twist_half[0][0], L.end_twist_half[1][0])
        s = np.where(near_lo, L.end_twist_half[0][1], L.end_twist_half[1][1])
        twist_q[twist_out] = quat_from_xyz_w(o2n * s[:, None], c)
        flags |= np.where(twist_out, END_TWIST_LIMIT, 0)
    # Swing limits act on the swing quaternion's components along the two swing axes.
    sv = swing_q[:, :3]
    sf, sg = dot3(sv, L.swing_f), dot3(sv, L.swing_g)
    s1, s2 = L.swing1_sin, L.swing2_sin
    inside = (
        (sf >= s1[0] - LIMIT_TOLERANCE)
        & (sf <= s1[1] + LIMIT_TOLERANCE)
        & (sg >= s2[0] - LIMIT_TOLERANCE)
        & (sg <= s2[1] + LIMIT_TOLERANCE)
    )
    swing_out = ~inside
    if swing_out.any():
        cf = _clamp_to(sf[swing_out], s1[0], s1[1])
        cg = _clamp_to(sg[swing_out], s2[0], s2[1])
        v = L.swing_f * cf[:, None] + L.swing_g * cg[:, None]
        w2 = 1.0 - cf * cf - cg * cg
        w = np.sqrt(np.where(w2 > 0.0, w2, 0.0))
        swing_q[swing_out] = quat_from_xyz_w(v, w)
        flags |= np.where(swing_out, END_SWING_LIMIT, 0)
    if L.twist_at_mid:
        mid_q, end_q = quat_multiply(hinge_q, twist_q), swing_q
    else:
        mid_q, end_q = hinge_q, quat_multiply(twist_q, swing_q)
    mid_position = base + quat_rotate(base_world, L.o1)
    end_position = mid_position + quat_rotate(hinge_world, L.o2)
    return {
        "base_rotation": canonical(base_q),
        "mid_rotation": canonical(mid_q),
        "end_rotation": canonical(end_q),
        "mid_position": mid_position,
        "end_position": end_position,
        "swivel": wrap_angle(phi),
        "flags": flags,
    }


def _solve_rows(L: LimbSpec, rp, base, target, target_rot, swivel, aim, states: Optional[np.ndarray]) -> dict:
    """Rust `Limb::place` + `Limb::finish` on N checked rows; `states` (N, 4), one per row (N
    independent sequences), is read and updated in place when given."""
    g = _Placed(L, rp, base, target)
    phi = swivel
    flags = g.flags
    if states is not None:
        phi, blend = _blend(L, g, phi, states[:, :3], states[:, 3] != 0.0)
        flags = flags | np.where(blend, CONTINUITY_BLEND, 0)
    base_q, phi, twist_flags = _base_rotation(L, g, phi)
    if states is not None:
        states[:, :3] = _state_side(L, rp, base_q, g.hinge_q)
        states[:, 3] = 1.0
    return _finish(L, g, rp, base, target_rot, aim, base_q, phi, flags | twist_flags)


def _solve_sequence(L: LimbSpec, rp, base, target, target_rot, swivel, aim, state: np.ndarray) -> dict:
    """The stateful variant over rows in order, one state carried from row to row.

    Same results as solving the rows one by one: everything that does not depend on the state is
    computed for all rows at once, and only the rows whose bend allows a blend (below
    CONTINUITY_NONE_DEG) are revisited in order with the state the row before left."""
    n_rows = rp.shape[0]
    g = _Placed(L, rp, base, target)
    base_q, phi, twist_flags = _base_rotation(L, g, swivel)
    blend_flags = np.zeros(n_rows, dtype=np.int64)
    for i in np.nonzero(g.wgt > 0.0)[0]:
        if i == 0:
            side, valid = state[None, :3], np.array([state[3] != 0.0])
        else:
            side, valid = _state_side(L, rp[i - 1 : i], base_q[i - 1 : i], g.hinge_q[i - 1 : i]), np.array([True])
        gi = g.rows(slice(i, i + 1))
        phi_i, blend = _blend(L, gi, swivel[i : i + 1], side, valid)
        if blend[0]:
            bq, ph, tf = _base_rotation(L, gi, phi_i)
            base_q[i], phi[i], twist_flags[i] = bq[0], ph[0], tf[0]
            blend_flags[i] = CONTINUITY_BLEND
    if n_rows:
        state[:3] = _state_side(L, rp[-1:], base_q[-1:], g.hinge_q[-1:])[0]
        state[3] = 1.0
    return _finish(L, g, rp, base, target_rot, aim, base_q, phi, g.flags | blend_flags | twist_flags)


def _solve_inputs(parent_rot, base, target, target_rot, swivel, aim):
    named = [
        ("parent_rot", _rows("parent_rot", parent_rot, 4)),
        ("base", _rows("base", base, 3)),
        ("target", _rows("target", target, 3)),
        ("target_rot", _rows("target_rot", target_rot, 4)),
        ("swivel", _rows("swivel", swivel, None)),
    ]
    if aim is not None:
        named.append(("aim", _rows("aim", aim, 3)))
    n, arrs = _broadcast_rows(named)
    rp, b, t, tr, sw = arrs[:5]
    am = arrs[5] if aim is not None else np.zeros((n, 3))
    _raise_first(
        [
            ("ParentRotationInvalid", "parent_rot", _bad_quat(rp)),
            ("BasePositionInvalid", "base", _bad_position(b)),
            ("TargetPositionInvalid", "target", _bad_position(t)),
            ("TargetRotationInvalid", "target_rot", _bad_quat(tr)),
            ("SwivelInvalid", "swivel", _bad_swivel(sw)),
            ("AimInvalid", "aim", _bad_position(am)),
        ]
    )
    return (
        n,
        _normalized_quat(rp),
        np.array(b),
        np.array(t),
        _normalized_quat(tr),
        np.array(sw),
        np.array(am),
    )


def new_state() -> np.ndarray:
    """An empty solver state (4,): last mid-joint direction (world) 0..3, set flag 3."""
    return np.zeros(STATE_LEN)


def _check_state(state, rows: Optional[int]) -> np.ndarray:
    if not isinstance(state, np.ndarray) or state.dtype != np.float64:
        raise LimbSolverError("BadArguments", "state", "must be a float64 numpy array (see new_state)")
    want = (STATE_LEN,) if rows is None else (rows, STATE_LEN)
    if state.shape != want:
        raise LimbSolverError("BadArguments", "state", f"must have shape {want}, got {state.shape}")
    if not state.flags.writeable:
        raise LimbSolverError("BadArguments", "state", "must be writeable (it is updated in place)")
    return state


def solve(
    spec,
    parent_rot,
    base,
    target,
    target_rot,
    swivel,
    aim=None,
    state: Optional[np.ndarray] = None,
) -> dict:
    """Solve N limbs of one spec (Rust `Limb::solve`).

    parent_rot (N, 4) world rotation of the base's parent; base (N, 3) world base position;
    target (N, 3) world end-effector target; target_rot (N, 4) world rotation wanted for the end
    joint; swivel (N,) radians; aim (N, 3) world direction for the end's aim bone (leg: toe), zero
    rows or None to use target_rot.

    Without `state` the rows are independent (stateless). With `state` (a (4,) float64 array from
    `new_state()`, updated in place) the rows are one limb's frames in time order: each row is
    solved with the state left by the row before, as the Rust stateful variant (continuity blend
    of a near-straight limb).

    Returns a dict: base_rotation, mid_rotation, end_rotation (N, 4, local, canonical w >= 0),
    mid_position, end_position (N, 3, world), swivel (N,: the one used, wrapped to (-pi, pi]),
    flags (N,: int64, the flag bits). All inputs are checked before anything is solved; a bad one
    raises `LimbSolverError` naming the field and row.
    """
    L = _check_spec(spec)
    n, rp, b, t, tr, sw, am = _solve_inputs(parent_rot, base, target, target_rot, swivel, aim)
    if state is None:
        return _solve_rows(L, rp, b, t, tr, sw, am, None)
    st = _check_state(state, None)
    return _solve_sequence(L, rp, b, t, tr, sw, am, st)


def solve_frame(spec, parent_rot, base, target, target_rot, swivel, aim=None, *, states: np.ndarray) -> dict:
    """One frame of N independent sequences: row i is solved with `states[i]` ((N, 4), updated in
    place), so a (T, N) clip is T calls, each vectorised over N. Same results as N `solve` calls
    with their own state."""
    L = _check_spec(spec)
    n, rp, b, t, tr, sw, am = _solve_inputs(parent_rot, base, target, target_rot, swivel, aim)
    st = _check_state(states, n)
    return _solve_rows(L, rp, b, t, tr, sw, am, st)


def solve_flat(spec, inputs, state: Optional[np.ndarray] = None) -> np.ndarray:
    """`solve` on flat rows: inputs (N, 18) in the wasm layout -> outputs (N, 20) (flags as float),
    as `ik_solve_limb` writes them."""
    x = _rows("inputs", inputs, INPUT_LEN)
    aim = x[:, 15:18]
    p = solve(spec, x[:, 0:4], x[:, 4:7], x[:, 7:10], x[:, 10:14], x[:, 14], aim, state=state)
    return pose_to_flat(p)


def pose_to_flat(p: dict) -> np.ndarray:
    """A `solve` result as (N, 20) rows in the wasm output layout."""
    return np.concatenate(
        [
            p["base_rotation"],
            p["mid_rotation"],
            p["end_rotation"],
            p["mid_position"],
            p["end_position"],
            p["swivel"][:, None],
            p["flags"][:, None].astype(np.float64),
        ],
        axis=1,
    )


# --------------------------------------------------------------------------------------------
# The inverse and the degrees of freedom.
# --------------------------------------------------------------------------------------------


def swivel_from_pose(spec, parent_rot, base, mid, end, base_rot=None) -> tuple[np.ndarray, np.ndarray]:
    """The swivel angle of N limb poses (Rust `Limb::swivel_from_pose`): from world base, mid and
    end positions and, when given, the base joint's world rotation (N, 4), used near a straight
    limb where the positions alone do not define the swivel. Returns (swivel (N,), flags (N,))."""
    L = _check_spec(spec)
    named = [
        ("parent_rot", _rows("parent_rot", parent_rot, 4)),
        ("base", _rows("base", base, 3)),
        ("mid", _rows("mid", mid, 3)),
        ("end", _rows("end", end, 3)),
    ]
    if base_rot is not None:
        named.append(("base_rot", _rows("base_rot", base_rot, 4)))
    n, arrs = _broadcast_rows(named)
    rp, b, m, e = arrs[:4]
    checks = [
        ("ParentRotationInvalid", "parent_rot", _bad_quat(rp)),
        ("BasePositionInvalid", "base", _bad_position(b)),
        ("MidPositionInvalid", "mid", _bad_position(m)),
        ("TargetPositionInvalid", "end", _bad_position(e)),
    ]
    if base_rot is not None:
        checks.append(("BaseRotationInvalid", "base_rot", _bad_quat(arrs[4])))
    _raise_first(checks)
    rp = _normalized_quat(rp)
    qb = _normalized_quat(arrs[4]) if base_rot is not None else None

    rp_inv = quat_conjugate(rp)
    local = quat_rotate(rp_inv, e - b)
    dist = length3(local)
    flags = np.zeros(n, dtype=np.int64)
    has_axis = dist > 1e-9 * L.l1
    with np.errstate(divide="ignore", invalid="ignore"):
        nrm = np.where(has_axis[:, None], local / dist[:, None], L.n0)
    flags |= np.where(has_axis, 0, AXIS_FALLBACK)
    u, v = L._reference(nrm)
    upper = m - b
    lower = e - m
    kp = perpendicular(quat_rotate(rp_inv, upper), nrm)
    if qb is not None:
        k = np.clip((dist * dist - L.a) / L.r, L.k_min, L.k_max)
        wn = normalize3(L.o1 + quat_rotate(L._hinge_rotation(k), L.o2))
        kr = perpendicular(quat_rotate(quat_multiply(rp_inv, qb), L._rest_side(wn)), nrm)
        l1, l2 = length3(upper), length3(lower)
        both = (l1 > 0.0) & (l2 > 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            bend = np.where(both, np.arccos(np.clip(dot3(upper, lower) / (l1 * l2), -1.0, 1.0)), 0.0)
        wgt = falloff(bend * _TO_DEG, CONTINUITY_FULL_DEG, CONTINUITY_NONE_DEG)
        kp_n = np.where((dot3(kp, kp) > 1e-24)[:, None], normalize3(kp), 0.0)
        kr_n = np.where((dot3(kr, kr) > 1e-24)[:, None], normalize3(kr), 0.0)
        kdir = kp_n * (1.0 - wgt)[:, None] + kr_n * wgt[:, None]
    else:
        kdir = kp
    undefined = dot3(kdir, kdir) < 1e-24
    phi = np.where(undefined, 0.0, np.arctan2(dot3(kdir, v), dot3(kdir, u)))
    flags |= np.where(undefined, SWIVEL_UNDEFINED, 0)
    return phi, flags


def joint_angles(spec, base_q, mid_q, end_q) -> np.ndarray:
    """Degrees of freedom (N, 5) of local rotations (Rust `Limb::joint_angles`): base twist, hinge
    flexion, end twist, swing1, swing2 (radians). Twists are swing-twist angles about the bones;
    swings are 2 asin of the swing quaternion's components along the two swing axes."""
    L = _check_spec(spec)
    named = [
        ("base_q", _rows("base_q", base_q, 4)),
        ("mid_q", _rows("mid_q", mid_q, 4)),
        ("end_q", _rows("end_q", end_q, 4)),
    ]
    n, (bq, mq, eq) = _broadcast_rows(named)
    _raise_first([("LocalRotationInvalid", name, _bad_quat(a)) for name, a in zip(("base_q", "mid_q", "end_q"), (bq, mq, eq))])
    bq, mq, eq = _normalized_quat(bq), _normalized_quat(mq), _normalized_quat(eq)
    base_twist = twist_angle(bq, L.o1n)
    p0 = perpendicular(L.o2n, L.hinge)
    p1 = perpendicular(quat_rotate(mq, L.o2n), L.hinge)
    flex = np.arctan2(dot3(L.hinge, cross(p0, p1)), dot3(p0, p1))
    rest = quat_multiply(quat_from_axis_angle(L.hinge, -flex), mq)
    if L.twist_at_mid:
        end_twist = twist_angle(rest, L.o2n)
        swing = eq
    else:
        end_twist = twist_angle(eq, L.o2n)
        swing = quat_multiply(quat_from_axis_angle(L.o2n, -end_twist), eq)
    sv = canonical(swing)[:, :3]

    def swing_angle(axis):
        return 2.0 * np.arcsin(np.clip(dot3(sv, axis), -1.0, 1.0))

    return np.stack([base_twist, flex, end_twist, swing_angle(L.swing_f), swing_angle(L.swing_g)], axis=-1)


def rotations_from_angles(spec, base_swing, angles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local rotations (base, mid, end), each (N, 4), from degrees of freedom `angles` (N, 5) as
    `joint_angles` returns them and the base joint's swing `base_swing` (N, 4: a rotation about
    an axis perpendicular to the upper segment). The inverse of `joint_angles` inside the ranges
    (Rust `Limb::rotations_from_angles`)."""
    L = _check_spec(spec)
    named = [("base_swing", _rows("base_swing", base_swing, 4)), ("angles", _rows("angles", angles, 5))]
    n, (bs, ang) = _broadcast_rows(named)
    _raise_first(
        [
            ("LocalRotationInvalid", "base_swing", _bad_quat(bs)),
            ("BadArguments", "angles", ~np.all(np.isfinite(ang), axis=-1)),
        ]
    )
    bt, flex, et, s1, s2 = (ang[:, i] for i in range(5))
    base = quat_multiply(bs, quat_from_axis_angle(L.o1n, bt))
    hinge = quat_from_axis_angle(L.hinge, flex)
    twist = quat_from_axis_angle(L.o2n, et)
    v = L.swing_f * np.sin(0.5 * s1)[:, None] + L.swing_g * np.sin(0.5 * s2)[:, None]
    swing = quat_from_xyz_w(v, np.sqrt(np.maximum(1.0 - dot3(v, v), 0.0)))
    if L.twist_at_mid:
        return base, quat_multiply(hinge, twist), swing
    return base, hinge, quat_multiply(twist, swing)


def forward_kinematics(spec, parent_rot, base, base_q, mid_q, end_q=None):
    """World mid and end positions (and, with `end_q`, the end joint's world rotation) of local
    limb rotations: mid = base + P B o1, end = mid + P B M o2."""
    L = _check_spec(spec)
    rp = _rows("parent_rot", parent_rot, 4)
    b = _rows("base", base, 3)
    bq = _rows("base_q", base_q, 4)
    mq = _rows("mid_q", mid_q, 4)
    bw = quat_multiply(rp, bq)
    mw = quat_multiply(bw, mq)
    mid = b + quat_rotate(bw, L.o1)
    end = mid + quat_rotate(mw, L.o2)
    if end_q is None:
        return mid, end
    return mid, end, quat_multiply(mw, _rows("end_q", end_q, 4))


__all__ = [
    "AXIS_FALLBACK",
    "BASE_TWIST_LIMIT",
    "CONTINUITY_BLEND",
    "CONTINUITY_FULL_DEG",
    "CONTINUITY_NONE_DEG",
    "END_SWING_LIMIT",
    "END_TWIST_LIMIT",
    "ERROR_CODES",
    "INPUT_FIELDS",
    "INPUT_LEN",
    "LIMIT_TOLERANCE",
    "LimbSolverError",
    "LimbSpec",
    "MAX_MAGNITUDE",
    "MIN_AIM",
    "OUTPUT_LEN",
    "SPEC_FIELDS",
    "SPEC_LEN",
    "STATE_LEN",
    "SWIVEL_UNDEFINED",
    "TARGET_FAR",
    "TARGET_NEAR",
    "any_orthonormal_vector",
    "canonical",
    "cross",
    "dot3",
    "falloff",
    "forward_kinematics",
    "frame_to_frame",
    "joint_angles",
    "limb_spec",
    "limb_spec_flat",
    "new_state",
    "normalize3",
    "perpendicular",
    "pose_to_flat",
    "quat_conjugate",
    "quat_from_axis_angle",
    "quat_from_mat3",
    "quat_from_rotation_arc",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "rotations_from_angles",
    "solve",
    "solve_flat",
    "solve_frame",
    "swivel_from_pose",
    "twist_angle",
    "wrap_angle",
]
