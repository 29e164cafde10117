"""Rotation helpers for the data pipeline (numpy, batched over leading axes): rotation matrices,
and quaternions (x, y, z, w) with glam's formulas (the crate's, `wasm-ik`), so that what Python
builds around the solver rounds as the Rust does."""

from __future__ import annotations

import math

import numpy as np

_TAU = 2.0 * math.pi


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


def normalize3(v) -> np.ndarray:
    """glam DVec3::normalize: v * (1 / length)."""
    v = _f(v)
    with np.errstate(divide="ignore", invalid="ignore"):
        return v * (1.0 / np.sqrt(dot3(v, v)))[..., None]


def perpendicular(v, n) -> np.ndarray:
    """`v` without its component along the unit `n`."""
    v, n = _f(v), _f(n)
    return v - n * dot3(v, n)[..., None]


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a * b (glam DQuat::mul_quat)."""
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
    return v * (w * w - dot3(b, b))[..., None] + b * (dot3(v, b) * 2.0)[..., None] + cross(b, v) * (w * 2.0)[..., None]


def quat_conjugate(q) -> np.ndarray:
    q = _f(q)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_normalize(q) -> np.ndarray:
    """glam DQuat::normalize: q * (1 / length)."""
    q = _f(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q * (1.0 / np.sqrt(q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]))[..., None]


def canonical(q) -> np.ndarray:
    """The same rotation with a non-negative scalar part (q and -q are the same rotation)."""
    q = _f(q)
    return np.where((q[..., 3] < 0.0)[..., None], q * -1.0, q)


def _quat(v, w) -> np.ndarray:
    v, w = _f(v), _f(w)
    shape = np.broadcast_shapes(v.shape[:-1], w.shape)
    return np.concatenate([np.broadcast_to(v, shape + (3,)), np.broadcast_to(w, shape)[..., None]], axis=-1)


def quat_from_axis_angle(axis, angle) -> np.ndarray:
    """Rotation by `angle` about the unit `axis` (glam DQuat::from_axis_angle)."""
    axis, angle = _f(axis), _f(angle)
    h = angle * 0.5
    return _quat(axis * np.sin(h)[..., None], np.cos(h))


def quat_from_rotation_arc(a, b) -> np.ndarray:
    """Shortest rotation taking the unit `a` onto the unit `b` (glam DQuat::from_rotation_arc:
    the identity for parallel vectors, a half turn about glam's any_orthonormal_vector of `a`
    for opposite ones)."""
    a, b = _f(a), _f(b)
    one_minus_eps = 1.0 - 2.0 * np.finfo(np.float64).eps
    d = dot3(a, b)
    general = quat_normalize(_quat(cross(a, b), 1.0 + d))
    shape = general.shape
    x, y, z = (np.broadcast_to(a, shape[:-1] + (3,))[..., i] for i in range(3))
    # glam DVec3::any_orthonormal_vector (Pixar's branchless basis; signum(+-0) = +-1).
    sign = np.copysign(1.0, z)
    k = -1.0 / (sign + z)
    ortho = np.stack([x * y * k, sign + y * y * k, -y], axis=-1)
    half_turn = quat_from_axis_angle(ortho, math.pi)
    ident = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), shape)
    out = np.where((d < -one_minus_eps)[..., None], half_turn, general)
    return np.where((d > one_minus_eps)[..., None], ident, out)


def wrap_angle(a) -> np.ndarray:
    """Wrap into (-pi, pi] (Rust `math::wrap_angle`: round half to even, no fmod)."""
    a = _f(a)
    inside = (a > -math.pi) & (a <= math.pi)
    with np.errstate(invalid="ignore"):
        r = a - _TAU * np.rint(a / _TAU)
        r = np.where(r <= -math.pi, r + _TAU, np.where(r > math.pi, r - _TAU, r))
    return np.where(inside, a, r)


def twist_angle(q, axis) -> np.ndarray:
    """Swing-twist angle of `q` about the unit `axis`, in (-pi, pi]."""
    q = canonical(q)
    axis = _f(axis)
    y = q[..., 0] * axis[..., 0] + q[..., 1] * axis[..., 1] + q[..., 2] * axis[..., 2]
    w = q[..., 3]
    zero = (np.abs(y) < 1e-300) & (np.abs(w) < 1e-300)
    return np.where(zero, 0.0, wrap_angle(2.0 * np.arctan2(y, w)))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices to (..., 4) unit quaternions (x, y, z, w), w >= 0."""
    m = np.asarray(m, dtype=np.float64)
    t = np.trace(m, axis1=-2, axis2=-1)
    q = np.empty(m.shape[:-2] + (4,))
    # Shepperd's method: pick the largest of w, x, y, z to divide by.
    d = np.stack([t, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], axis=-1)
    k = np.argmax(d, axis=-1)
    for case in range(4):
        sel = k == case
        if not np.any(sel):
            continue
        a = m[sel]
        if case == 0:
            s = np.sqrt(1.0 + a[:, 0, 0] + a[:, 1, 1] + a[:, 2, 2]) * 2
            r = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 1, 0] - a[:, 0, 1]) / s, 0.25 * s], -1)
        elif case == 1:
            s = np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2]) * 2
            r = np.stack([0.25 * s, (a[:, 0, 1] + a[:, 1, 0]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s, (a[:, 2, 1] - a[:, 1, 2]) / s], -1)
        elif case == 2:
            s = np.sqrt(1.0 - a[:, 0, 0] + a[:, 1, 1] - a[:, 2, 2]) * 2
            r = np.stack([(a[:, 0, 1] + a[:, 1, 0]) / s, 0.25 * s, (a[:, 1, 2] + a[:, 2, 1]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s], -1)
        else:
            s = np.sqrt(1.0 - a[:, 0, 0] - a[:, 1, 1] + a[:, 2, 2]) * 2
            r = np.stack([(a[:, 0, 2] + a[:, 2, 0]) / s, (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s, (a[:, 1, 0] - a[:, 0, 1]) / s], -1)
        q[sel] = r
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (T, ..., 4) along time with signs chosen so that consecutive ones have a
    non-negative dot product (q and -q are the same rotation; a regression target should not
    jump between them)."""
    q = np.array(q, dtype=np.float64, copy=True)
    if q.shape[0] < 2:
        return q
    flips = np.sum(q[1:] * q[:-1], axis=-1) < 0
    sign = np.where(np.cumsum(flips, axis=0) % 2 == 1, -1.0, 1.0)
    q[1:] *= sign[..., None]
    return q


def mean_quaternion(q: np.ndarray) -> np.ndarray:
    """The mean rotation of unit quaternions (N, 4), x, y, z, w: the principal eigenvector of
    sum q q^T (blind to each quaternion's sign), with w >= 0."""
    v = np.linalg.eigh(np.einsum("ni,nj->ij", q, q))[1][:, -1]
    return v if v[3] >= 0 else -v


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) to (..., 3, 3) rotation matrices."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def shortest_arc(a: np.ndarray, b: np.ndarray, fallback_axis: np.ndarray) -> np.ndarray:
    """Rotation matrix taking unit vector `a` to unit vector `b` by the smallest angle; for
    opposite vectors, the half turn about `fallback_axis` (made perpendicular to `a`)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    c = np.cross(a, b)
    d = float(np.dot(a, b))
    if d < -1 + 1e-9:
        ax = np.asarray(fallback_axis, float)
        ax = ax - a * np.dot(ax, a)
        ax /= np.linalg.norm(ax)
        return 2 * np.outer(ax, ax) - np.eye(3)
    k = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return np.eye(3) + k + k @ k / (1 + d)


def orthonormal_frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Rows (x, y, z) of a right-handed frame with y along `primary`, x along `secondary` made
    perpendicular to it: maps a vector to its coordinates in that frame."""
    y = primary / np.linalg.norm(primary)
    x = secondary - y * np.dot(secondary, y)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return np.stack([x, y, z])
