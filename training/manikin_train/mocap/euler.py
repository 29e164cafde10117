"""Vectorised Euler-angle rotation matrices for the mocap importers (BVH: intrinsic, ASF/AMC: extrinsic).

Convention: column vectors, right-handed axes, positive angles turn counter-clockwise when
looking down the axis towards the origin, so `R @ v` rotates v and a joint's global rotation
maps joint-frame vectors to world vectors.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_AXES = "xyz"


def axis_rotations(axis: str, radians: np.ndarray) -> np.ndarray:
    """Rotation matrices about one coordinate axis ('x', 'y' or 'z'): (..., 3, 3) for angles (...)."""
    a = np.asarray(radians, dtype=np.float64)
    c = np.cos(a)
    s = np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i = _AXES.index(axis.lower())
    j, k = (i + 1) % 3, (i + 2) % 3
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    return out


def intrinsic(axes: Sequence[str], radians: np.ndarray) -> np.ndarray:
    """R = R_a1(r1) @ R_a2(r2) @ ... for axes a1 a2 ... in the given order (rotations about the
    moving, already-rotated axes: the BVH convention). `radians` is (..., len(axes)); an empty
    axis list gives identities."""
    r = np.asarray(radians, dtype=np.float64)
    if len(axes) == 0:
        return np.broadcast_to(np.eye(3), r.shape[:-1] + (3, 3)).copy()
    out = axis_rotations(axes[0], r[..., 0])
    for n in range(1, len(axes)):
        out = out @ axis_rotations(axes[n], r[..., n])
    return out


def extrinsic(axes: Sequence[str], radians: np.ndarray) -> np.ndarray:
    """R = ... @ R_a2(r2) @ R_a1(r1): a1 applied first about the fixed axes, then a2, ... (the
    Acclaim ASF/AMC convention: `XYZ` means Rz @ Ry @ Rx)."""
    r = np.asarray(radians, dtype=np.float64)
    return intrinsic(tuple(reversed(tuple(axes))), r[..., ::-1])
