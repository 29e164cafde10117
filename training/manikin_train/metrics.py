"""Evaluation metrics (docs/model.md, Evaluation), per sequence; `summarize` averages per sequence and
then over sequences, as the reference code does.

Positions are world joint positions (T, 22, 3) in metres, reported in cm; the frame rate is the
sequence's. Definitions:
- MPJPE / U-PE / L-PE / H-PE / F-PE: mean joint distance over the joint groups below.
- MPJVE: mean |predicted - true velocity| (cm/s), velocities as frame differences times fps.
- Jitter: mean |p(t+3) - 3 p(t+2) + 3 p(t+1) - p(t)| fps^3 of the prediction over all joints,
  in 10^2 m/s^3.
- GP: mean over frames of max(0, floor - lowest predicted foot joint (ankles, toes)), cm.
- FootSkate: mean horizontal speed (cm/s) of the predicted toe joints over the frames in which
  the ground truth's toe is planted (`dataset.foot_contacts`).
- ROMViolationPct: percent of frames in which any limb joint leaves its range: shoulder and hip
  twist, elbow and knee flexion outside 0..150 deg or bent more than HINGE_TOLERANCE_DEG off the
  hinge axis, forearm and ankle twist, wrist and ankle swing (the ranges the solver enforces,
  `limb_spec(...).ranges()`, plus 0.5 deg of slack for float32 outputs). Torso joints are not
  counted: their ranges are project choices (docs/body-model.md).
- Pops: per 100,000 frames, the frames in which a predicted elbow or knee moves more than 5 cm
  farther than the ground truth's between consecutive frames.
"""

from __future__ import annotations

import numpy as np

from .body import JOINT_NAMES, LIMB_JOINTS, Joint
from .crate_solver import joint_angles
from .limb_spec import limb_spec
from .rotations import canonical, quat_from_axis_angle, quat_multiply, twist_angle

UPPER = [0, 3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21]
LOWER = [1, 2, 4, 5, 7, 8, 10, 11]
HANDS = [20, 21]
FEET = [7, 8, 10, 11]
MIDS = [int(Joint.LEFT_ELBOW), int(Joint.RIGHT_ELBOW), int(Joint.LEFT_KNEE), int(Joint.RIGHT_KNEE)]
TOES = [int(Joint.LEFT_FOOT), int(Joint.RIGHT_FOOT)]
HINGE_TOLERANCE_DEG = 1.0
ROM_SLACK_DEG = 0.5
POP_THRESHOLD_M = 0.05
METRIC_NAMES = ("MPJPE", "U-PE", "L-PE", "H-PE", "F-PE", "MPJVE", "Jitter", "GP", "FootSkate", "ROMViolationPct", "Pops")


def rom_violations(offsets: np.ndarray, local_rotations: np.ndarray) -> np.ndarray:
    """(T,) bool: frames in which a limb joint leaves its range (see the module docstring)."""
    bad = np.zeros(local_rotations.shape[0], dtype=bool)
    slack = np.radians(ROM_SLACK_DEG)
    for limb, (base, mid, end) in enumerate(LIMB_JOINTS):
        spec = limb_spec(offsets, limb)
        q = [np.asarray(local_rotations[:, j], dtype=np.float64) for j in (base, mid, end)]
        q = [x / np.linalg.norm(x, axis=-1, keepdims=True) for x in q]
        ang = joint_angles(spec, *q)
        ranges = spec.ranges()
        for k in range(5):
            bad |= (ang[:, k] < ranges[k][0] - slack) | (ang[:, k] > ranges[k][1] + slack)
        # The mid joint must be a hinge (plus, for arms, the forearm twist).
        rest = quat_multiply(quat_from_axis_angle(spec.hinge, -ang[:, 1]), q[1])
        if spec.twist_at_mid:
            rest = quat_multiply(quat_from_axis_angle(spec.o2n, -twist_angle(rest, spec.o2n)), rest)
        off_axis = 2 * np.arccos(np.clip(np.abs(canonical(rest)[:, 3]), 0.0, 1.0))
        bad |= off_axis > np.radians(HINGE_TOLERANCE_DEG)
    return bad


def pop_steps(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(T-1, 4) bool: per step t -> t+1 and per mid joint (MIDS: elbows, knees), whether the
    prediction's step is more than POP_THRESHOLD_M longer than the ground truth's (a pop)."""
    step_p = np.linalg.norm(np.diff(np.asarray(pred, dtype=np.float64)[:, MIDS], axis=0), axis=-1)
    step_g = np.linalg.norm(np.diff(np.asarray(gt, dtype=np.float64)[:, MIDS], axis=0), axis=-1)
    return step_p - step_g > POP_THRESHOLD_M


def pop_list(pred: np.ndarray, gt: np.ndarray) -> list[dict]:
    """Each pop frame of a sequence (the frame a popping step ends on), with the joints that pop
    and, per joint, the prediction's and the truth's step and the prediction's error there (cm)."""
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    bad = pop_steps(pred, gt)
    out = []
    for t in np.nonzero(bad.any(axis=1))[0]:
        joints = {}
        for k in np.nonzero(bad[t])[0]:
            j = MIDS[k]
            joints[JOINT_NAMES[j]] = {
                "step": round(100 * float(np.linalg.norm(pred[t + 1, j] - pred[t, j])), 2),
                "truth_step": round(100 * float(np.linalg.norm(gt[t + 1, j] - gt[t, j])), 2),
                "error": round(100 * float(np.linalg.norm(pred[t + 1, j] - gt[t + 1, j])), 2),
            }
        out.append({"frame": int(t + 1), "joints": joints})
    return out


def sequence_metrics(pred: np.ndarray, gt: np.ndarray, fps: float, *, contacts: np.ndarray, offsets: np.ndarray, local_rotations: np.ndarray | None,
                     floor: float = 0.0) -> dict:
    """Metrics of one sequence: pred and gt (T, 22, 3) metres; contacts (T, 2) ground-truth
    planted toes; local_rotations (T, 22, 4) of the prediction (for ROMViolationPct; None
    counts nothing)."""
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    err = np.linalg.norm(pred - gt, axis=-1) * 100
    out = {
        "MPJPE": err.mean(),
        "U-PE": err[:, UPPER].mean(),
        "L-PE": err[:, LOWER].mean(),
        "H-PE": err[:, HANDS].mean(),
        "F-PE": err[:, FEET].mean(),
    }
    t = pred.shape[0]
    if t > 1:
        vp, vg = np.diff(pred, axis=0) * fps, np.diff(gt, axis=0) * fps
        out["MPJVE"] = np.linalg.norm(vp - vg, axis=-1).mean() * 100
        pops = int(pop_steps(pred, gt).any(axis=1).sum())
        toe_speed = np.linalg.norm(np.diff(pred[:, TOES][..., [0, 2]], axis=0), axis=-1) * fps * 100
        planted = np.asarray(contacts, dtype=bool)[1:]
        out["FootSkate"] = float(toe_speed[planted].mean()) if planted.any() else 0.0
    else:
        out["MPJVE"], pops, out["FootSkate"] = 0.0, 0, 0.0
    if t > 3:
        jerk = pred[3:] - 3 * pred[2:-1] + 3 * pred[1:-2] - pred[:-3]
        out["Jitter"] = np.linalg.norm(jerk, axis=-1).mean() * fps**3 / 100
    else:
        out["Jitter"] = 0.0
    low = pred[:, FEET, 1].min(axis=1)
    out["GP"] = np.maximum(0.0, floor - low).mean() * 100
    out["ROMViolationPct"] = 100.0 * rom_violations(offsets, local_rotations).mean() if local_rotations is not None else 0.0
    out["Pops"] = pops
    out["frames"] = t
    return {k: float(v) if k != "frames" else int(v) for k, v in out.items()}


def summarize(per_sequence: list[dict]) -> dict:
    """Mean over sequences of each metric; Pops as frames per 100,000 over all frames."""
    if not per_sequence:
        return {k: float("nan") for k in METRIC_NAMES}
    frames = sum(s["frames"] for s in per_sequence)
    out = {k: float(np.mean([s[k] for s in per_sequence])) for k in METRIC_NAMES if k != "Pops"}
    out["Pops"] = 1e5 * sum(s["Pops"] for s in per_sequence) / max(frames - len(per_sequence), 1)
    return {k: out[k] for k in METRIC_NAMES}


__all__ = ["METRIC_NAMES", "rom_violations", "sequence_metrics", "summarize"]
