"""Differentiable kinematics in torch: forward kinematics of the 22-joint body and a twin of the
analytic limb solver (the stateless `Limb::solve` of wasm-ik, wasm-ik/src/limb.rs), batched over
any leading dimensions and over bodies.

The arithmetic follows the Rust solver step by step, with every branch computed for all rows and
picked by `torch.where`, so that one call runs a whole batch on the CPU or a GPU. The base
rotation always takes the solver's general path (the planar fast path gives the same rotation).
Everything that could divide by zero or take the square root of zero in a branch that is not
taken is guarded, and square roots have a bounded derivative (`safe_sqrt`), so gradients stay
finite for straight limbs, targets out of reach and limited joints; the values themselves match
the Rust solver on `tests/vectors/limb-solver.json` to about 1e-12 in float64.

Limb constants come from `limb_spec.LimbSpec` (validated by the crate, once per body) and are
stacked into tensors by `TorchLimbSpec.stack`, so every sequence of a batch may have its own
body (body-size augmentation) and the same code serves the training loss and the parity test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Sequence

import numpy as np
import torch

from .body import JOINT_COUNT, LIMB_JOINTS, PARENTS
from .limb_spec import LIMIT_TOLERANCE, MIN_AIM, LimbSpec, limb_spec

#: Below this the derivative of `safe_sqrt` is held at its value here (0.5 / sqrt(eps)).
SQRT_GRAD_EPS = 1e-8
_PI = math.pi
_TAU = 2.0 * math.pi


class _SafeSqrt(torch.autograd.Function):
    """sqrt(max(x, 0)) with the derivative 0.5 / sqrt(max(x, SQRT_GRAD_EPS)): exact values,
    bounded gradients where the solver takes the root of a vanishing quantity (a straight limb)."""

    @staticmethod
    def forward(ctx, x):
        ctx.save_for_backward(x)
        return torch.sqrt(torch.clamp(x, min=0.0))

    @staticmethod
    def backward(ctx, g):
        (x,) = ctx.saved_tensors
        return g * 0.5 / torch.sqrt(torch.clamp(x, min=SQRT_GRAD_EPS))


def safe_sqrt(x: torch.Tensor) -> torch.Tensor:
    return _SafeSqrt.apply(x)


def dot(a, b):
    return (a * b).sum(-1)


def cross(a, b):
    a, b = torch.broadcast_tensors(a, b)
    return torch.linalg.cross(a, b, dim=-1)


def normalize(v, eps: float = 1e-30):
    return v / safe_sqrt(dot(v, v)).clamp_min(eps)[..., None]


def perpendicular(v, n):
    return v - n * dot(v, n)[..., None]


def quat(v, w):
    v, w = torch.broadcast_tensors(v, w[..., None])
    return torch.cat([v, w[..., :1]], dim=-1)


def qmul(a, b):
    a, b = torch.broadcast_tensors(a, b)
    x0, y0, z0, w0 = a.unbind(-1)
    x1, y1, z1, w1 = b.unbind(-1)
    return torch.stack(
        [
            w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        ],
        dim=-1,
    )


def qrot(q, v):
    w = q[..., 3]
    b = q[..., :3]
    return v * (w * w - dot(b, b))[..., None] + b * (2.0 * dot(v, b))[..., None] + cross(b, v) * (2.0 * w)[..., None]


def qconj(q):
    return torch.cat([-q[..., :3], q[..., 3:]], dim=-1)


def qnormalize(q):
    return q / safe_sqrt(dot(q, q)).clamp_min(1e-30)[..., None]


def canonical(q):
    return torch.where(q[..., 3:4] < 0.0, -q, q)


def wrap_angle(a):
    r = a - _TAU * torch.round(a / _TAU)
    r = torch.where(r <= -_PI, r + _TAU, torch.where(r > _PI, r - _TAU, r))
    return torch.where((a > -_PI) & (a <= _PI), a, r)


def safe_atan2(y, x):
    """atan2 with a zero gradient (instead of NaN) at the origin."""
    zero = (y == 0.0) & (x == 0.0)
    return torch.where(zero, torch.zeros_like(y), torch.atan2(y, torch.where(zero, torch.ones_like(x), x)))


def quat_from_mat3(c0, c1, c2):
    """Quaternion of the rotation matrix with columns c0, c1, c2 (glam's branch choice)."""
    m00, m01, m02 = c0.unbind(-1)
    m10, m11, m12 = c1.unbind(-1)
    m20, m21, m22 = c2.unbind(-1)
    tiny = 1e-12
    dif10 = m11 - m00
    omm22 = 1.0 - m22
    fx = omm22 - dif10
    ix = 0.5 / torch.sqrt(fx.clamp_min(tiny))
    qx = torch.stack([fx * ix, (m01 + m10) * ix, (m02 + m20) * ix, (m12 - m21) * ix], -1)
    fy = omm22 + dif10
    iy = 0.5 / torch.sqrt(fy.clamp_min(tiny))
    qy = torch.stack([(m01 + m10) * iy, fy * iy, (m12 + m21) * iy, (m20 - m02) * iy], -1)
    sum10 = m11 + m00
    opm22 = 1.0 + m22
    fz = opm22 - sum10
    iz = 0.5 / torch.sqrt(fz.clamp_min(tiny))
    qz = torch.stack([(m02 + m20) * iz, (m12 + m21) * iz, fz * iz, (m01 - m10) * iz], -1)
    fw = opm22 + sum10
    iw = 0.5 / torch.sqrt(fw.clamp_min(tiny))
    qw = torch.stack([(m12 - m21) * iw, (m20 - m02) * iw, (m01 - m10) * iw, fw * iw], -1)
    low = torch.where((dif10 <= 0.0)[..., None], qx, qy)
    high = torch.where((sum10 <= 0.0)[..., None], qz, qw)
    return torch.where((m22 <= 0.0)[..., None], low, high)


def frame_to_frame(a, b, c, d):
    """Rotation taking the orthonormal frame (a, b, a x b) onto (c, d, c x d)."""
    src = torch.stack(torch.broadcast_tensors(a, b, cross(a, b)), dim=-1)  # columns
    dst = torch.stack(torch.broadcast_tensors(c, d, cross(c, d)), dim=-1)
    m = dst @ src.transpose(-1, -2)
    return qnormalize(quat_from_mat3(m[..., :, 0], m[..., :, 1], m[..., :, 2]))


def quat_from_rotation_arc(a, b):
    """Shortest rotation taking the unit `a` onto the unit `b` (glam's special cases)."""
    one_minus_eps = 1.0 - 2.0 * float(np.finfo(np.float64).eps)
    d = dot(a, b)
    general = qnormalize(quat(cross(a, b), 1.0 + d))
    a_b = torch.broadcast_to(a, general.shape[:-1] + (3,))
    x, y, z = a_b.unbind(-1)
    sign = torch.where(z < 0.0, -torch.ones_like(z), torch.ones_like(z))
    inv = -1.0 / (sign + z)
    perp = torch.stack([x * y * inv, sign + y * y * inv, -y], -1)
    half_turn = quat(perp, torch.zeros_like(z))
    ident = torch.zeros_like(general)
    ident[..., 3] = 1.0
    out = torch.where((d < -one_minus_eps)[..., None], half_turn, general)
    return torch.where((d > one_minus_eps)[..., None], ident, out)


@dataclass
class TorchLimbSpec:
    """A limb's solver constants as tensors. Vectors are (*B, 3) and scalars (*B,), where B are
    the leading batch dimensions the spec broadcasts against (empty for one body); `stack`
    appends `row_dims` singleton dimensions so that a (B, T) batch of rows broadcasts."""

    o1: torch.Tensor
    o2: torch.Tensor
    o1n: torch.Tensor
    o2n: torch.Tensor
    hinge: torch.Tensor
    straight_side: torch.Tensor
    swing_f: torch.Tensor
    swing_g: torch.Tensor
    n0: torch.Tensor
    t0: torch.Tensor
    aim: torch.Tensor
    twist_axis: torch.Tensor
    twist_ref_inv: torch.Tensor
    l1: torch.Tensor
    a: torch.Tensor
    r_inv: torch.Tensor
    c0: torch.Tensor
    s0: torch.Tensor
    k_min: torch.Tensor
    k_max: torch.Tensor
    d_min: torch.Tensor
    d_max: torch.Tensor
    sign: torch.Tensor
    bt_lo_c: torch.Tensor
    bt_lo_s: torch.Tensor
    bt_hi_c: torch.Tensor
    bt_hi_s: torch.Tensor
    et_lo: torch.Tensor
    et_hi: torch.Tensor
    et_lo_c: torch.Tensor
    et_lo_s: torch.Tensor
    et_hi_c: torch.Tensor
    et_hi_s: torch.Tensor
    sw1_lo: torch.Tensor
    sw1_hi: torch.Tensor
    sw2_lo: torch.Tensor
    sw2_hi: torch.Tensor
    twist_at_mid: bool
    has_aim: bool

    _VECTORS = ("o1", "o2", "o1n", "o2n", "hinge", "straight_side", "swing_f", "swing_g", "n0", "t0", "aim", "twist_axis")
    _QUATERNIONS = ("twist_ref_inv",)

    @staticmethod
    def _values(L: LimbSpec) -> dict:
        bt, et = L.base_twist_half, L.end_twist_half
        return {
            "o1": L.o1, "o2": L.o2, "o1n": L.o1n, "o2n": L.o2n, "hinge": L.hinge, "straight_side": L.straight_side,
            "swing_f": L.swing_f, "swing_g": L.swing_g, "n0": L.n0, "t0": L.t0, "aim": L.aim,
            "twist_axis": L.twist_axis, "twist_ref_inv": L.twist_ref_inv,
            "l1": L.l1, "a": L.a, "r_inv": L.r_inv, "c0": L.half0[0], "s0": L.half0[1], "k_min": L.k_min, "k_max": L.k_max,
            "d_min": L.d_min, "d_max": L.d_max, "sign": L.sign,
            "bt_lo_c": bt[0][0], "bt_lo_s": bt[0][1], "bt_hi_c": bt[1][0], "bt_hi_s": bt[1][1],
            "et_lo": L.end_twist[0], "et_hi": L.end_twist[1],
            "et_lo_c": et[0][0], "et_lo_s": et[0][1], "et_hi_c": et[1][0], "et_hi_s": et[1][1],
            "sw1_lo": L.swing1_sin[0], "sw1_hi": L.swing1_sin[1], "sw2_lo": L.swing2_sin[0], "sw2_hi": L.swing2_sin[1],
        }

    @classmethod
    def stack(cls, specs: Sequence[LimbSpec], *, row_dims: int = 0, dtype=torch.float64, device=None) -> "TorchLimbSpec":
        """Constants of len(specs) bodies of one limb, shaped (len(specs), *[1] * row_dims, ...)."""
        if len({(s.twist_at_mid, s.has_aim) for s in specs}) != 1:
            raise ValueError("TorchLimbSpec.stack: the specs are not of one kind of limb")
        vals = [cls._values(s) for s in specs]
        out = {}
        for f in fields(cls):
            if f.name in ("twist_at_mid", "has_aim"):
                continue
            arr = np.stack([np.asarray(v[f.name], dtype=np.float64) for v in vals])
            t = torch.as_tensor(arr, dtype=dtype, device=device)
            width = (3,) if f.name in cls._VECTORS else (4,) if f.name in cls._QUATERNIONS else ()
            shape = (len(specs),) + (1,) * row_dims + width
            out[f.name] = t.reshape(shape)
        return cls(**out, twist_at_mid=specs[0].twist_at_mid, has_aim=specs[0].has_aim)

    @classmethod
    def single(cls, spec: LimbSpec, *, dtype=torch.float64, device=None) -> "TorchLimbSpec":
        """One body's constants, broadcasting against rows of any shape."""
        s = cls.stack([spec], dtype=dtype, device=device)
        return cls(**{f.name: (getattr(s, f.name)[0] if isinstance(getattr(s, f.name), torch.Tensor) else getattr(s, f.name)) for f in fields(cls)})


def _v(x):
    """A per-body scalar made to broadcast against rows of vectors."""
    return x[..., None]


def solve_limb(L: TorchLimbSpec, parent_rot, base, target, target_rot, swivel, aim=None) -> dict:
    """Stateless limb solve (Rust `Limb::solve` without a state). Rows: parent_rot (..., 4) unit
    world rotation of the base's parent, base (..., 3), target (..., 3), target_rot (..., 4),
    swivel (...), aim (..., 3) or None. Returns base/mid/end_rotation (..., 4, local, w >= 0),
    mid/end_position (..., 3) and swivel (...), all differentiable, plus bool masks far, near,
    base_twist_limit, end_twist_limit, end_swing_limit."""
    rp_inv = qconj(parent_rot)
    local = qrot(rp_inv, target - base)
    dist2 = dot(local, local)
    dist = safe_sqrt(dist2)
    has_axis = dist > 1e-9 * L.l1
    n = torch.where(has_axis[..., None], local / torch.where(has_axis, dist, torch.ones_like(dist))[..., None], L.n0.expand_as(local))
    k = (dist2 - L.a) * L.r_inv
    far = k > L.k_max
    near = ~far & (k < L.k_min)
    k = torch.minimum(torch.maximum(k, L.k_min), L.k_max)
    # Hinge rotation of flexion k (cos of the angle past theta0).
    cx = safe_sqrt(0.5 * (1.0 + k))
    sx = safe_sqrt(0.5 * (1.0 - k))
    c = L.c0 * cx - L.s0 * sx
    s = L.s0 * cx + L.c0 * sx
    hinge_q = quat(L.hinge * _v(s), c)

    # Swivel reference (u, v) transported from (n0, t0) to n.
    cc = cross(L.n0, n)
    dd = dot(L.n0, n)
    ct = cross(cc, L.t0)
    ok_ref = dd > -1.0 + 1e-9
    u = L.t0 + ct + cross(cc, ct) / torch.where(ok_ref, 1.0 + dd, torch.ones_like(dd))[..., None]
    u = torch.where(ok_ref[..., None], u, -L.t0.expand_as(u))
    u = normalize(perpendicular(u, n))
    v = cross(n, u) * _v(L.sign)

    # Base rotation (the general path): the rest limb frame onto the solved one.
    w = L.o1 + qrot(hinge_q, L.o2)
    ok_w = dot(w, w) > 1e-24 * L.l1 * L.l1
    x, y, z = L.o1n.unbind(-1)
    sgn = torch.where(z < 0.0, -torch.ones_like(z), torch.ones_like(z))
    inv = -1.0 / (sgn + z)
    fallback = torch.stack([x * y * inv, sgn + y * y * inv, -y], -1)
    wn = torch.where(ok_w[..., None], normalize(w), fallback.expand_as(w))
    side = normalize(perpendicular(L.o1 + L.straight_side * _v(1e-9 * L.l1), wn))
    phi = swivel
    base_q = frame_to_frame(wn, side, n, u * torch.cos(phi)[..., None] + v * torch.sin(phi)[..., None])

    # Base twist limit: the rotation about the limb axis (end unmoved) that brings the twist to
    # the nearer bound. The twist is that of base_q * twist_ref_inv about twist_axis (the rest
    # pose's bone but for the hips, whose twist is measured from 60 degrees of flexion).
    twisted = qmul(base_q, L.twist_ref_inv)
    bq = canonical(twisted)
    ty = dot(bq[..., :3], L.twist_axis)
    tw = bq[..., 3]
    in_twist = (ty * L.bt_lo_c - tw * L.bt_lo_s >= -LIMIT_TOLERANCE) & (ty * L.bt_hi_c - tw * L.bt_hi_s <= LIMIT_TOLERANCE)

    def rotation_for_twist(ch, sh):
        qv = twisted[..., :3]
        y0 = dot(qv, L.twist_axis)
        y1 = twisted[..., 3] * dot(n, L.twist_axis) + dot(cross(n, qv), L.twist_axis)
        x0 = twisted[..., 3]
        x1 = -dot(n, qv)
        alpha = sh * x0 - ch * y0
        beta = sh * x1 - ch * y1
        ln = safe_sqrt(alpha * alpha + beta * beta)
        some = ~(ln < 1e-14)
        safe_ln = torch.where(some, ln, torch.ones_like(ln))
        cr, sr = beta / safe_ln, -alpha / safe_ln
        neg = cr < 0.0
        return torch.where(neg, -cr, cr), torch.where(neg, -sr, sr), some

    lo_c, lo_s, lo_ok = rotation_for_twist(L.bt_lo_c, L.bt_lo_s)
    hi_c, hi_s, hi_ok = rotation_for_twist(L.bt_hi_c, L.bt_hi_s)
    take_lo = lo_ok & (~hi_ok | (lo_c >= hi_c))
    some = lo_ok | hi_ok
    tc = torch.where(take_lo, lo_c, hi_c)
    tsn = torch.where(take_lo, lo_s, hi_s)
    turned = qnormalize(qmul(quat(n * tsn[..., None], tc), base_q))
    fix = ~in_twist & some
    base_twist_limit = ~in_twist
    base_q = torch.where(fix[..., None], turned, base_q)
    phi = torch.where(fix, phi + L.sign * 2.0 * safe_atan2(tsn, tc), phi)

    # Finish: the end joint and the positions.
    base_world = qmul(parent_rot, base_q)
    hinge_world = qmul(base_world, hinge_q)
    hw_inv = qconj(hinge_world)
    q_rel = qmul(hw_inv, target_rot)
    if L.has_aim and aim is not None:
        use_aim = dot(aim, aim) > MIN_AIM * MIN_AIM
        to = normalize(qrot(hw_inv, aim))
        q_rel = torch.where(use_aim[..., None], quat_from_rotation_arc(L.aim.expand_as(to), to), q_rel)
    q_rel = canonical(q_rel)
    ty = dot(q_rel[..., :3], L.o2n)
    degenerate = (ty.abs() < 1e-300) & (q_rel[..., 3].abs() < 1e-300)
    ident = torch.zeros_like(q_rel)
    ident[..., 3] = 1.0
    twist_q = torch.where(degenerate[..., None], ident, qnormalize(quat(L.o2n * ty[..., None], q_rel[..., 3])))
    swing_q = qmul(qconj(twist_q), q_rel)
    tq = canonical(twist_q)
    ty = dot(tq[..., :3], L.o2n)
    in_end_twist = (ty * L.et_lo_c - tq[..., 3] * L.et_lo_s >= -LIMIT_TOLERANCE) & (ty * L.et_hi_c - tq[..., 3] * L.et_hi_s <= LIMIT_TOLERANCE)
    t_angle = wrap_angle(2.0 * safe_atan2(ty, tq[..., 3]))
    near_lo = wrap_angle(t_angle - L.et_lo).abs() < wrap_angle(t_angle - L.et_hi).abs()
    bound = quat(L.o2n * _v(torch.where(near_lo, L.et_lo_s, L.et_hi_s)), torch.where(near_lo, L.et_lo_c, L.et_hi_c))
    end_twist_limit = ~in_end_twist
    twist_q = torch.where(end_twist_limit[..., None], bound, twist_q)
    sv = swing_q[..., :3]
    sf, sg = dot(sv, L.swing_f), dot(sv, L.swing_g)
    inside = (sf >= L.sw1_lo - LIMIT_TOLERANCE) & (sf <= L.sw1_hi + LIMIT_TOLERANCE) & (sg >= L.sw2_lo - LIMIT_TOLERANCE) & (sg <= L.sw2_hi + LIMIT_TOLERANCE)
    cf = torch.minimum(torch.maximum(sf, L.sw1_lo), L.sw1_hi)
    cg = torch.minimum(torch.maximum(sg, L.sw2_lo), L.sw2_hi)
    clamped = quat(L.swing_f * cf[..., None] + L.swing_g * cg[..., None], safe_sqrt(1.0 - cf * cf - cg * cg))
    end_swing_limit = ~inside
    swing_q = torch.where(end_swing_limit[..., None], clamped, swing_q)
    if L.twist_at_mid:
        mid_q, end_q = qmul(hinge_q, twist_q), swing_q
    else:
        mid_q, end_q = hinge_q.expand_as(twist_q), qmul(twist_q, swing_q)
    mid_position = base + qrot(base_world, L.o1)
    end_position = mid_position + qrot(hinge_world, L.o2)
    return {
        "base_rotation": canonical(base_q),
        "mid_rotation": canonical(mid_q),
        "end_rotation": canonical(end_q),
        "mid_position": mid_position,
        "end_position": end_position,
        "swivel": wrap_angle(phi),
        "far": far,
        "near": near,
        "base_twist_limit": base_twist_limit,
        "end_twist_limit": end_twist_limit,
        "end_swing_limit": end_swing_limit,
    }


def forward_kinematics(offsets, root_position, local_rotations):
    """World positions (..., 22, 3) and rotations (..., 22, 4) from rest offsets (..., 22, 3)
    (broadcasting against the rows), the pelvis position (..., 3) and local rotations
    (..., 22, 4); the pelvis' local rotation is its world rotation."""
    pos = [root_position]
    rot = [local_rotations[..., 0, :]]
    for j in range(1, JOINT_COUNT):
        p = PARENTS[j]
        pos.append(pos[p] + qrot(rot[p], offsets[..., j, :]))
        rot.append(qmul(rot[p], local_rotations[..., j, :]))
    return torch.stack(pos, dim=-2), torch.stack(rot, dim=-2)


#: Largest turn (rad) of a collar to bring an out-of-reach wrist target into reach.
REACH_MAX_TURN = math.radians(35.0)
#: The reach assist aims this far inside the arm's full reach (a fraction of it).
REACH_MARGIN = 1e-4
COLLARS = (13, 14)  # left_collar, right_collar (body.Joint)


def reach_collar(collar_pos, collar_rot, parent_rot, collar_local, shoulder_pos, target, d_max):
    """The collar's local rotation turned (about the collar joint, at most REACH_MAX_TURN) so that
    the shoulder comes within the arm's reach `d_max` of the wrist target, where it is not; the
    rest unchanged. The turn is in the plane of collar, shoulder and target: the shoulder girdle
    protracting or elevating toward the hand, as a person's does when reaching. This is the
    crate's collars mode; its torso mode (the three-point runtime's default) also turns the collar
    back from a wrist nearer than full elbow flexion allows, after the bend, which the twin does
    not have either (docs/runtime.md)."""
    a = shoulder_pos - collar_pos
    b = target - collar_pos
    r = safe_sqrt(dot(a, a))
    big_l = safe_sqrt(dot(b, b))
    d = safe_sqrt(dot(target - shoulder_pos, target - shoulder_pos))
    want = d_max * (1.0 - REACH_MARGIN)
    axb = cross(a, b)
    sin_n = safe_sqrt(dot(axb, axb))
    need = (d > want) & (sin_n > 1e-9) & (r > 1e-6) & (big_l > 1e-6)
    phi0 = safe_atan2(sin_n, dot(a, b))
    denom = torch.where(need, 2.0 * r * big_l, torch.ones_like(r))
    cos_phi = ((big_l * big_l + r * r - want * want) / denom).clamp(-1.0 + 1e-7, 1.0 - 1e-7)
    theta = torch.clamp(phi0 - torch.acos(cos_phi), min=0.0, max=REACH_MAX_TURN)
    theta = torch.where(need, theta, torch.zeros_like(theta))
    n = axb / torch.where(need, sin_n, torch.ones_like(sin_n))[..., None]
    turn = quat(n * torch.sin(theta / 2)[..., None], torch.cos(theta / 2))
    # new world = turn * collar_rot; local = parent^-1 * new world
    new_local = canonical(qnormalize(qmul(qconj(parent_rot), qmul(turn, collar_rot))))
    return torch.where(need[..., None], new_local, collar_local)


#: Soft knees: a leg's ankle target within this distance (m) of the leg's full reach, or beyond it,
#: is drawn toward the hip along a smooth curve (d -> d_max - s exp(-(d - (d_max - s)) / s)) that
#: never quite straightens the knee. Near straight, the knee's distance from the hip-ankle line
#: changes ever faster with the target distance (its derivative is unbounded at full reach), so
#: a hard stop turns a centimetre of target into a knee that snaps several centimetres.
KNEE_SOFTNESS = 0.01
#: ...and the curve stops this far (m) short of full reach: a knee flexed a few degrees (about 2 cm
#: off the hip-ankle line on an adult leg), where the solve's derivatives stay moderate (at full
#: reach they are unbounded, and a gradient clipped to them stalls training).
KNEE_LEAST_GAP = 0.001


def soften_reach(base, target, d_max, softness: float = KNEE_SOFTNESS):
    """`target` drawn toward `base` as KNEE_SOFTNESS says (rows broadcast; d_max per row)."""
    if softness <= 0:
        return target
    v = target - base
    d = safe_sqrt(dot(v, v))
    knee = d_max - softness
    over = torch.clamp(d - knee, min=0.0)
    dn = torch.where(d > knee, torch.minimum(d_max - softness * torch.exp(-over / softness), d_max - KNEE_LEAST_GAP), d)
    ratio = torch.where(d > 1e-12, dn / torch.where(d > 1e-12, d, torch.ones_like(d)), torch.ones_like(d))
    return base + v * ratio[..., None]


class BodySolver:
    """The whole body from network-style outputs, as the runtime builds it: torso by forward
    kinematics, each arm solved to its wrist target, each leg to its ankle target aimed along the
    toe direction. Built once per batch of bodies (`offsets` (B, 22, 3)); rows are (B, T).
    With `reach_assist` (the default, as the runtime) a collar turns toward a wrist target the
    torso left out of the arm's reach (`reach_collar`); with `knee_softness` (default
    KNEE_SOFTNESS, as the runtime) leg targets are softened (`soften_reach`)."""

    reach_assist = True

    knee_softness = KNEE_SOFTNESS

    def __init__(self, offsets: np.ndarray, *, dtype=torch.float32, device=None, reach_assist: bool | None = None, knee_softness: float | None = None) -> None:
        if reach_assist is not None:
            self.reach_assist = reach_assist
        if knee_softness is not None:
            self.knee_softness = knee_softness
        off = np.asarray(offsets, dtype=np.float64)
        if off.ndim == 2:
            off = off[None]
        self.offsets = torch.as_tensor(off, dtype=dtype, device=device)[:, None]  # (B, 1, 22, 3)
        self.limbs = [TorchLimbSpec.stack([limb_spec(o, limb) for o in off], row_dims=1, dtype=dtype, device=device) for limb in range(4)]

    def pose(self, root_position, root_rotation, torso_rotations, torso_joints, wrist_positions, wrist_rotations, swivel, ankle_targets, toe_directions):
        """World positions (B, T, 22, 3), world rotations (B, T, 22, 4) and local rotations
        (B, T, 22, 4). root_rotation (B, T, 4); torso_rotations (B, T, len(torso_joints), 4);
        wrist_positions/rotations (B, T, 2, 3|4) (left, right); swivel (B, T, 4); ankle_targets
        and toe_directions (B, T, 2, 3)."""
        b, t = root_position.shape[:2]
        ident = torch.zeros((b, t, JOINT_COUNT, 4), dtype=root_position.dtype, device=root_position.device)
        ident[..., 3] = 1.0
        parts = list(ident.unbind(-2))
        parts[0] = root_rotation
        for k, j in enumerate(torso_joints):
            parts[int(j)] = torso_rotations[..., k, :]
        local = torch.stack(parts, dim=-2)
        wp, wq = forward_kinematics(self.offsets, root_position, local)
        if self.reach_assist:
            for limb, c in enumerate(COLLARS):
                shoulder = LIMB_JOINTS[limb][0]
                parts[c] = reach_collar(wp[..., c, :], wq[..., c, :], wq[..., PARENTS[c], :], parts[c], wp[..., shoulder, :], wrist_positions[..., limb, :], self.limbs[limb].d_max)
            local = torch.stack(parts, dim=-2)
            wp, wq = forward_kinematics(self.offsets, root_position, local)
        for limb, (base, mid, end) in enumerate(LIMB_JOINTS):
            parent = PARENTS[base]
            if limb < 2:
                r = solve_limb(self.limbs[limb], wq[..., parent, :], wp[..., base, :], wrist_positions[..., limb, :], wrist_rotations[..., limb, :], swivel[..., limb])
            else:
                k = limb - 2
                tr = ident[..., 0, :]
                target = soften_reach(wp[..., base, :], ankle_targets[..., k, :], self.limbs[limb].d_max, self.knee_softness)
                r = solve_limb(self.limbs[limb], wq[..., parent, :], wp[..., base, :], target, tr, swivel[..., limb], toe_directions[..., k, :])
            parts[int(base)], parts[int(mid)], parts[int(end)] = r["base_rotation"], r["mid_rotation"], r["end_rotation"]
        local = torch.stack(parts, dim=-2)
        wp, wq = forward_kinematics(self.offsets, root_position, local)
        return wp, wq, local


__all__ = ["BodySolver", "KNEE_LEAST_GAP", "KNEE_SOFTNESS", "soften_reach", "TorchLimbSpec", "forward_kinematics", "qmul", "qrot", "qconj", "safe_sqrt", "solve_limb"]
