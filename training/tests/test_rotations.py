"""The quaternion helpers of `manikin_train.rotations` (glam's formulas, as the crate has them)."""

from __future__ import annotations

import math

import numpy as np

from manikin_train.rotations import (
    canonical,
    cross,
    dot3,
    normalize3,
    perpendicular,
    quat_conjugate,
    quat_from_axis_angle,
    quat_from_rotation_arc,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_to_matrix,
    twist_angle,
    wrap_angle,
)


def _rotation(rng, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _unit(rng, n: int) -> np.ndarray:
    return normalize3(rng.normal(size=(n, 3)))


def test_quaternion_helpers():
    rng = np.random.default_rng(1)
    n = 1000
    q = _rotation(rng, n)
    r = _rotation(rng, n)
    v = rng.normal(size=(n, 3))
    # Product, rotation and conjugate agree with rotation matrices.
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(q, r)), quat_to_matrix(q) @ quat_to_matrix(r), atol=1e-12)
    np.testing.assert_allclose(quat_rotate(q, v), np.einsum("nij,nj->ni", quat_to_matrix(q), v), atol=1e-12)
    np.testing.assert_allclose(quat_rotate(quat_conjugate(q), quat_rotate(q, v)), v, atol=1e-12)
    np.testing.assert_allclose(cross(q[:, :3], v), np.cross(q[:, :3], v), atol=1e-12)
    np.testing.assert_allclose(dot3(perpendicular(v, normalize3(r[:, :3])), r[:, :3]), 0.0, atol=1e-12)
    for axis in np.eye(3):
        for angle in (0.0, 1.0, 3.0, math.pi):
            qa = quat_from_axis_angle(axis, angle)
            assert abs(twist_angle(qa, axis) - wrap_angle(angle)) < 1e-12
    # Shortest arc, including the parallel and antiparallel cases.
    a, c = _unit(rng, n), _unit(rng, n)
    s = quat_from_rotation_arc(a, c)
    np.testing.assert_allclose(quat_rotate(s, a), c, atol=1e-12)
    assert np.allclose(np.sum(quat_from_rotation_arc(a, a) * [0, 0, 0, 1], axis=-1), 1.0)
    # Antiparallel: a half turn (glam's branch, taken when a.b < -(1 - 2 eps); exactly unit
    # vectors here, as glam needs there).
    exact = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.6, 0.8, 0.0], [0.0, 0.6, -0.8]])
    anti = quat_from_rotation_arc(exact, -exact)
    np.testing.assert_allclose(quat_rotate(anti, exact), -exact, atol=1e-12)
    # Axis-angle, normalisation, canonical form, wrap.
    qa = quat_from_axis_angle(a, rng.uniform(-7, 7, n))
    assert np.allclose(np.linalg.norm(qa, axis=1), 1.0)
    np.testing.assert_allclose(quat_normalize(qa * 3.0), qa, atol=1e-15)
    assert np.all(canonical(-qa)[:, 3] >= 0.0)
    w = wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 7.0, -7.0, 1e6, -1e6, 0.0]))
    assert np.all((w > -math.pi) & (w <= math.pi))
    assert w[0] == math.pi and w[1] == math.pi
    x = np.array([7.0, -7.0, 1e6, -1e6])
    k = (x - wrap_angle(x)) / (2 * math.pi)
    assert np.allclose(k, np.round(k), atol=1e-9)
