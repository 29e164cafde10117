"""Whole tracks through the offline model (`manikin-l`) in overlapping windows, blended.

The offline model sees a window's past and future frames and carries no state between
windows, so a track of any length is cut into windows of `window` frames, `overlap` frames
shared by neighbours (the last window ends on the track's last frame, so every window is full
length and the windows run as one batch), and each frame's outputs are the weighted mean of the
windows that hold it. A window's weight ramps linearly over `overlap` frames at each end it
shares with a neighbour (not at the track's own ends), so every frame's blend changes smoothly:
no seam at a window border (training/tests/test_offline_windows.py; the TypeScript runtime's
`offlineWindows` follows the same plan, checked by tests/vectors/offline-windows.json).

Outputs are blended where they live: rotations as quaternions (sign-aligned to the first
window's, weighted mean, normalized), unit vectors (swivel (cos, sin), toe directions) as
weighted means normalized, positions and contact probabilities as weighted means.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .rotations import matrix_to_quat, quat_to_matrix

#: Outputs that are rotation matrices (..., 3, 3), and unit vectors.
ROTATION_OUTPUTS = ("root_rotation", "torso_rotations", "wrist_rotations", "local_rotations")
UNIT_OUTPUTS = ("swivel_cos_sin", "toe_directions")


def window_starts(frames: int, window: int, overlap: int) -> list[int]:
    """First frame of each window: every `window - overlap` frames, the last window moved back
    to end on the last frame; one window (of the whole track) when it is no longer than `window`."""
    if window < 1 or not 0 <= overlap < window:
        raise ValueError(f"offline windows: need window >= 1 and 0 <= overlap < window, got {window}, {overlap}")
    if frames < 1:
        raise ValueError("offline windows: no frames")
    if frames <= window:
        return [0]
    hop = window - overlap
    starts = list(range(0, frames - window, hop))
    starts.append(frames - window)
    return starts


def window_weights(frames: int, window: int, overlap: int) -> tuple[list[int], np.ndarray]:
    """(starts, weights (windows, length)): each window's blend weight per frame, ramping from
    1/(overlap+1) to 1 over `overlap` frames at each side that has a neighbour."""
    starts = window_starts(frames, window, overlap)
    length = min(frames, window)
    w = np.ones((len(starts), length))
    ramp = (np.arange(overlap) + 1.0) / (overlap + 1.0)
    for k in range(len(starts)):
        if k > 0 and overlap:
            w[k, :overlap] = ramp
        if k < len(starts) - 1 and overlap:
            w[k, length - overlap :] = ramp[::-1]
    return starts, w


def blend_windows(outputs: dict[str, np.ndarray], starts: list[int], weights: np.ndarray, frames: int) -> dict[str, np.ndarray]:
    """Per-window outputs {name: (windows, length, ...)} blended into {name: (frames, ...)}."""
    length = weights.shape[1]
    total = np.zeros(frames)
    for s, w in zip(starts, weights):
        total[s : s + length] += w
    out = {}
    for name, v in outputs.items():
        v = np.asarray(v, dtype=np.float64)
        rotation = name in ROTATION_OUTPUTS
        if rotation:
            v = matrix_to_quat(v)
        acc = np.zeros((frames,) + v.shape[2:])
        for k, (s, w) in enumerate(zip(starts, weights)):
            x = v[k]
            if rotation and k > 0:
                # The same hemisphere as what is already there (first window's sign).
                here = acc[s : s + length]
                x = np.where(np.sum(here * x, axis=-1, keepdims=True) < 0, -x, x)
            acc[s : s + length] += w.reshape((length,) + (1,) * (x.ndim - 1)) * x
        acc /= total.reshape((frames,) + (1,) * (acc.ndim - 1))
        if rotation or name in UNIT_OUTPUTS:
            acc = acc / np.linalg.norm(acc, axis=-1, keepdims=True)
        out[name] = quat_to_matrix(acc) if rotation else acc
    return out


#: Windows per network call (a long track's windows run in groups, so memory stays bounded:
#: 32 windows of 240 frames is 4 minutes of a track at 30 fps).
MAX_BATCH = 32


def run_windowed(run_batch: Callable[..., dict], frames: list[np.ndarray], window: int, overlap: int, max_batch: int = MAX_BATCH) -> dict[str, np.ndarray]:
    """A whole sequence's outputs {name: (T, ...)}: `frames` ([positions, rotations] or
    [points], each (T, ...)) cut into windows, `run_batch(windows, previous)` run on groups of
    at most `max_batch` of them (windows: arrays (W, length, ...); previous: each window's frame
    before its first, the track's first frame for the first window), and the windows blended."""
    t = len(frames[0])
    starts, weights = window_weights(t, window, overlap)
    length = weights.shape[1]
    parts: dict[str, list] = {}
    for g in range(0, len(starts), max_batch):
        group = starts[g : g + max_batch]
        batch = [np.stack([f[s : s + length] for s in group]) for f in frames]
        prev = [np.stack([f[max(s - 1, 0)] for s in group]) for f in frames]
        for k, v in run_batch(batch, prev).items():
            parts.setdefault(k, []).append(np.asarray(v))
    return blend_windows({k: np.concatenate(v) for k, v in parts.items()}, starts, weights, t)


__all__ = ["MAX_BATCH", "blend_windows", "run_windowed", "window_starts", "window_weights"]
