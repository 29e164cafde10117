"""A limb's solver constants in Python, for the differentiable torch twin (`torch_kinematics`)
and the metrics: the spec comes from the crate (`crate_solver.body_specs`, Rust
`skeleton::limb_spec`), which also validates it; what `Limb::new` (wasm-ik/src/limb.rs) derives
from it is derived here with the same formulas, since the torch solve needs those numbers as
tensors. The solve itself is the crate's (`crate_solver`) or the torch twin's."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import crate_solver
from .abi import SPEC
from .rotations import cross, dot3, normalize3, perpendicular, quat_conjugate, quat_from_axis_angle, quat_rotate

#: Slack (sine-of-half-angle units) a twist or swing may pass a bound and still count inside
#: (Rust `limb::LIMIT_TOLERANCE`).
LIMIT_TOLERANCE = 1e-12
#: Aim directions shorter than this count as "no aim" (Rust `limb::MIN_AIM`).
MIN_AIM = 1e-9

Range = tuple[float, float]


def _half_angles(r: Range) -> tuple[tuple[float, float], tuple[float, float]]:
    return ((math.cos(0.5 * r[0]), math.sin(0.5 * r[0])), (math.cos(0.5 * r[1]), math.sin(0.5 * r[1])))


@dataclass(frozen=True, eq=False)
class LimbSpec:
    """A limb spec the crate accepts, with the constants `Limb::new` derives from it. Build it
    with `LimbSpec.from_flat(spec37)` or `limb_spec(offsets, limb)`; the solver calls of
    `crate_solver` take it (its `raw`) as a spec."""

    raw: np.ndarray
    o1: np.ndarray
    o2: np.ndarray
    o1n: np.ndarray
    o2n: np.ndarray
    hinge: np.ndarray
    l1: float
    l2: float
    a: float
    r_inv: float
    half0: tuple[float, float]
    theta_lo: float
    theta_hi: float
    k_min: float
    k_max: float
    d_min: float
    d_max: float
    base_twist: Range
    base_twist_half: tuple[tuple[float, float], tuple[float, float]]
    #: The base twist is that of `base * twist_ref_inv` about `twist_axis` (the rest pose's
    #: `o1n` and the identity for all but the hips; Rust `Limb::twist_ref_inv`, `twist_axis`).
    twist_ref_inv: np.ndarray
    twist_axis: np.ndarray
    end_twist: Range
    end_twist_half: tuple[tuple[float, float], tuple[float, float]]
    swing_f: np.ndarray
    swing_g: np.ndarray
    swing1: Range
    swing2: Range
    swing1_sin: tuple[float, float]
    swing2_sin: tuple[float, float]
    n0: np.ndarray
    t0: np.ndarray
    sign: float
    twist_at_mid: bool
    aim: np.ndarray
    has_aim: bool
    straight_side: np.ndarray

    @classmethod
    def from_flat(cls, spec) -> "LimbSpec":
        """A flat 37-number spec (docs/solver-abi.md), validated by the crate (`ik_set_limb`:
        `crate_solver.LimbSolverError` with its code when refused)."""
        raw = crate_solver.check_spec(spec)
        raw.setflags(write=False)

        def v3(i: int) -> np.ndarray:
            return raw[i : i + 3].copy()

        def rng(at: int) -> Range:
            return (float(raw[at]), float(raw[at + 1]))

        o1, o2 = v3(SPEC.MID_OFFSET), v3(SPEC.END_OFFSET)
        hinge = normalize3(v3(SPEC.HINGE_AXIS))
        l1, l2 = float(np.sqrt(dot3(o1, o1))), float(np.sqrt(dot3(o2, o2)))
        hinge_range, base_twist, end_twist = rng(SPEC.HINGE_RANGE), rng(SPEC.BASE_TWIST), rng(SPEC.END_TWIST)
        swing1, swing2 = rng(SPEC.SWING1), rng(SPEC.SWING2)
        p = hinge * float(dot3(o2, hinge))
        q = o2 - p
        w0 = o1 + p
        a = float(dot3(w0, w0) + dot3(q, q))
        b = 2.0 * float(dot3(w0, q))
        c = 2.0 * float(dot3(w0, cross(hinge, q)))
        r = math.hypot(b, c)
        theta0 = math.atan2(c, b)
        theta_lo = max(hinge_range[0], theta0)
        theta_hi = min(hinge_range[1], theta0 + math.pi)
        k_max = math.cos(theta_lo - theta0)
        k_min = math.cos(theta_hi - theta0)
        o1n, o2n = o1 / l1, o2 / l2
        swing_f = normalize3(perpendicular(v3(SPEC.SWING_AXIS), o2n))
        n0 = normalize3(v3(SPEC.SWIVEL_AXIS))
        aim = v3(SPEC.AIM_OFFSET)
        has_aim = float(np.sqrt(dot3(aim, aim))) > 1e-9
        bent = o1 + quat_rotate(quat_from_axis_angle(hinge, theta_lo + 1e-4), o2)
        ref = raw[SPEC.BASE_TWIST_REFERENCE : SPEC.BASE_TWIST_REFERENCE + 4].copy()
        if not np.any(ref):
            ref = np.array([0.0, 0.0, 0.0, 1.0])  # all zero: the rest pose (the crate checked the rest)
        ref = ref / np.linalg.norm(ref)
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
            r_inv=1.0 / r,
            half0=(math.cos(0.5 * theta0), math.sin(0.5 * theta0)),
            theta_lo=theta_lo,
            theta_hi=theta_hi,
            k_min=k_min,
            k_max=k_max,
            d_min=math.sqrt(max(a + r * k_min, 0.0)),
            d_max=math.sqrt(max(a + r * k_max, 0.0)),
            base_twist=base_twist,
            base_twist_half=_half_angles(base_twist),
            twist_ref_inv=quat_conjugate(ref),
            twist_axis=normalize3(quat_rotate(ref, o1n)),
            end_twist=end_twist,
            end_twist_half=_half_angles(end_twist),
            swing_f=swing_f,
            swing_g=cross(o2n, swing_f),
            swing1=swing1,
            swing2=swing2,
            swing1_sin=(math.sin(0.5 * swing1[0]), math.sin(0.5 * swing1[1])),
            swing2_sin=(math.sin(0.5 * swing2[0]), math.sin(0.5 * swing2[1])),
            n0=n0,
            t0=normalize3(perpendicular(v3(SPEC.SWIVEL_ZERO), n0)),
            sign=float(raw[SPEC.SWIVEL_SIGN]),
            twist_at_mid=float(raw[SPEC.TWIST_AT_MID]) != 0.0,
            aim=normalize3(aim) if has_aim else np.zeros(3),
            has_aim=has_aim,
            straight_side=normalize3(perpendicular(o1, normalize3(bent))),
        )

    def reach(self) -> tuple[float, float]:
        """Reachable base-to-end distances within the hinge range: (min, max)."""
        return (self.d_min, self.d_max)

    def ranges(self) -> np.ndarray:
        """(5, 2) ranges in the order of `crate_solver.joint_angles`: base twist, hinge (the
        flexion range actually used), end twist, swing1, swing2."""
        return np.array([self.base_twist, (self.theta_lo, self.theta_hi), self.end_twist, self.swing1, self.swing2])


def limb_spec(offsets, limb: int) -> LimbSpec:
    """The spec of limb `limb` (0 left arm, 1 right arm, 2 left leg, 3 right leg) of a body of
    22 x 3 rest offsets, as the crate builds it."""
    if isinstance(limb, bool) or not isinstance(limb, (int, np.integer)) or not 0 <= int(limb) < 4:
        raise crate_solver.LimbSolverError(-30, "limb", detail=f"must be 0..3, got {limb!r}")
    return LimbSpec.from_flat(crate_solver.body_specs(offsets)[limb])


__all__ = ["LIMIT_TOLERANCE", "MIN_AIM", "LimbSpec", "limb_spec"]
