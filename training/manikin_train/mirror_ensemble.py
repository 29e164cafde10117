"""The mirror ensemble: a solver model (`manikin`, `manikin-l` and their five-point twins
`manikin-5p`, `manikin-l5p`) run twice on a track, as it is and reflected left-right, the second run's outputs reflected back and the two
averaged before the limb solver places the body.

A person mirrored is another, equally valid person (the training data has every clip mirrored
too: `augment.mirror`), so the two runs are two guesses of the same body from two slightly
different views of the network; their mean is the better guess on every evaluation set (a
test-time ensemble, like the flip test of image pose estimators: docs/experiments.md, "The mirror
ensemble"). The hands stay on the trackers: the solver still places the arms on the real ones.

The reflection is across the x = 0 plane of the frame the trackers are in (the network's
features do not depend on where the user stands or faces, so any vertical plane would do):
positions x -> -x, rotations (x, y, z, w) -> (x, -y, -z, w) (M R M, M = diag(-1, 1, 1)),
left and right trade places (the five points' wrists and ankles too). For the outputs: the root
rotation is reflected; the torso rotations too, the collars trading places; the five-point kinds'
wrist rotations too, the wrists trading places; the limbs' swivels (cos, sin) trade places unchanged
(the swivel is measured so that a mirrored limb has its twin's angle: checked on the data's
ground truth, tests/test_mirror_ensemble.py); ankle targets and toe directions trade places and
are reflected; the contacts trade places.

The mean: rotations by the normalised sum of the two quaternions on one hemisphere (w >= 0 after),
(cos, sin) pairs, ankle targets, toe directions and contacts by their halves' sum. The TypeScript
runtime does the same (src/runtime/mirror-ensemble.ts), checked by tests/vectors/mirror-ensemble.json.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch

from .model import matrix_to_quat, quat_to_matrix

#: The model kinds the ensemble applies to (the limb solver's outputs; not the direct baselines).
KINDS = ("manikin", "manikin-l", "manikin-5p", "manikin-l5p")
#: Head, left wrist, right wrist -> their places in the mirrored track.
TRACKER_SWAP = [0, 2, 1]
#: The five points (head, wrists, ankles).
POINT_SWAP = [0, 2, 1, 4, 3]
#: The torso joints (examples.TORSO_JOINTS: spine1-3, neck, head, left and right collar).
TORSO_SWAP = [0, 1, 2, 3, 4, 6, 5]
#: The limbs' swivels (left arm, right arm, left leg, right leg).
LIMB_SWAP = [1, 0, 3, 2]
SIDE_SWAP = [1, 0]
_X = np.array([-1.0, 1.0, 1.0])
_Q = np.array([1.0, -1.0, -1.0, 1.0])
_M = np.diag([-1.0, 1.0, 1.0])


def applies(kind: str) -> bool:
    return kind in KINDS


def mirror_trackers(positions: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tracker positions (..., 3, 3) and rotations (..., 3, 4) reflected across x = 0."""
    return np.asarray(positions)[..., TRACKER_SWAP, :] * _X, np.asarray(rotations)[..., TRACKER_SWAP, :] * _Q


def mirror_points(points: np.ndarray) -> np.ndarray:
    """Five points (..., 5, 3) (head, left and right wrist, left and right ankle) reflected across x = 0."""
    return np.asarray(points)[..., POINT_SWAP, :] * _X


def mirror_frames(frames: list[np.ndarray]) -> list[np.ndarray]:
    """A model's input frames ([positions, rotations] of three trackers, or [points]) reflected."""
    return list(mirror_trackers(*frames)) if len(frames) == 2 else [mirror_points(frames[0])]


def _tensors(out: dict) -> dict:
    """Outputs (numpy arrays or tensors) as float64 tensors."""
    return {k: (v if isinstance(v, torch.Tensor) else torch.as_tensor(np.asarray(v))).double() for k, v in out.items()}


def mirror_outputs(out: dict) -> dict:
    """A solver model's outputs (rotations as (..., 3, 3) matrices; the frames axis before the
    per-joint ones) of a mirrored track, reflected back."""
    m = torch.as_tensor(_M, dtype=torch.float64)
    x = torch.as_tensor(_X, dtype=torch.float64)
    f = _tensors(out)
    got = {
        "root_rotation": m @ f["root_rotation"] @ m,
        "torso_rotations": m @ f["torso_rotations"][..., TORSO_SWAP, :, :] @ m,
        "swivel_cos_sin": f["swivel_cos_sin"][..., LIMB_SWAP, :],
        "toe_directions": f["toe_directions"][..., SIDE_SWAP, :] * x,
        "contacts": f["contacts"][..., SIDE_SWAP],
    }
    if "ankle_targets" in f:
        got["ankle_targets"] = f["ankle_targets"][..., SIDE_SWAP, :] * x
    if "wrist_rotations" in f:  # the five-point kinds: world wrist rotations
        got["wrist_rotations"] = m @ f["wrist_rotations"][..., SIDE_SWAP, :, :] @ m
    return got


def _mean_rotation(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    qa, qb = matrix_to_quat(a), matrix_to_quat(b)
    q = qa + torch.where((qa * qb).sum(-1, keepdim=True) < 0, -qb, qb)
    return quat_to_matrix(q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12))


def average(plain: dict, mirrored: dict) -> dict:
    """The ensemble of a track's outputs and its mirrored track's (as the model gave them)."""
    a = _tensors(plain)
    b = mirror_outputs(mirrored)
    out = {k: 0.5 * (a[k] + b[k]) for k in ("swivel_cos_sin", "ankle_targets", "toe_directions", "contacts") if k in b}
    for k in ("root_rotation", "torso_rotations", "wrist_rotations"):
        if k in b:
            out[k] = _mean_rotation(a[k], b[k])
    return out


def ensemble_batch(run_batch: Callable[[list, list], dict]) -> Callable[[list, list], dict]:
    """A `run_windowed` batch function that runs each window and its mirror in one batch and
    returns the windows' ensembles (numpy, as the batch function gave)."""
    def run(windows: list, prev: list) -> dict:
        w = len(windows[0])
        got = run_batch([np.concatenate([a, m]) for a, m in zip(windows, mirror_frames(windows))], [np.concatenate([a, m]) for a, m in zip(prev, mirror_frames(prev))])
        both = {k: np.asarray(v) for k, v in got.items()}
        return {k: v.numpy() for k, v in average({k: v[:w] for k, v in both.items()}, {k: v[w:] for k, v in both.items()}).items()}
    return run


__all__ = ["KINDS", "applies", "average", "ensemble_batch", "mirror_frames", "mirror_outputs", "mirror_points", "mirror_trackers"]
