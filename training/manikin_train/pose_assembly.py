"""The body from a network's outputs, as the runtime builds it (docs/model.md): the torso by
forward kinematics of the predicted root and torso rotations, the root placed so that the head
joint is on the headset, and for the solver kinds the limbs by the differentiable solver
(`torch_kinematics.BodySolver`). The training losses (`train`) and eval (`evaluate`) both build
the body here."""

from __future__ import annotations

import torch

from .body import JOINT_COUNT, Joint
from .examples import TORSO_JOINTS
from .model import ModelConfig, matrix_to_quat
from .torch_kinematics import BodySolver, forward_kinematics


def root_from_head(solver_offsets: torch.Tensor, root_rotation, torso_local: torch.Tensor, head_position) -> torch.Tensor:
    """Pelvis position that puts the head joint (FK of root rotation + torso) on the head tracker."""
    b, t = root_rotation.shape[:2]
    zero = torch.zeros(b, t, 3, dtype=root_rotation.dtype)
    wp, _ = forward_kinematics(solver_offsets, zero, torso_local)
    return head_position - wp[..., int(Joint.HEAD), :]


def torso_local(root_rotation, torso_rotations) -> torch.Tensor:
    b, t = root_rotation.shape[:2]
    ident = torch.zeros(b, t, JOINT_COUNT, 4, dtype=root_rotation.dtype)
    ident[..., 3] = 1.0
    parts = list(ident.unbind(-2))
    parts[0] = root_rotation
    for k, j in enumerate(TORSO_JOINTS):
        parts[int(j)] = torso_rotations[..., k, :]
    return torch.stack(parts, dim=-2)


def predict_pose(config: ModelConfig, out: dict, solver: BodySolver, tracker_positions, tracker_rotations, feet=None) -> tuple[torch.Tensor, torch.Tensor]:
    """World joint positions (B, T, 22, 3) and local rotations (quaternions) from the network
    outputs, as the runtime builds them (solver for `manikin` and `manikin-5p`, forward
    kinematics for the direct kinds). Five points: `tracker_rotations` None, the wrist rotations
    predicted, `feet` (B, T, 2, 3) the ankle targets."""
    head = tracker_positions[..., 0, :]
    if not config.solver:
        local = matrix_to_quat(out["local_rotations"])
        root = root_from_head(solver.offsets, local[..., 0, :], local, head)
        wp, _ = forward_kinematics(solver.offsets, root, local)
        return wp, local
    root_q = matrix_to_quat(out["root_rotation"])
    torso_q = matrix_to_quat(out["torso_rotations"])
    tl = torso_local(root_q, torso_q)
    root = root_from_head(solver.offsets, root_q, tl, head)
    cs = out["swivel_cos_sin"]
    swivel = torch.atan2(cs[..., 1], cs[..., 0])
    if config.five_point:
        wrist_q, ankles = matrix_to_quat(out["wrist_rotations"]), feet
    else:
        wrist_q, ankles = tracker_rotations[..., 1:, :], out["ankle_targets"]
    wp, _, local = solver.pose(root, root_q, torso_q, TORSO_JOINTS, tracker_positions[..., 1:, :], wrist_q, swivel, ankles, out["toe_directions"])
    return wp, local


__all__ = ["predict_pose", "root_from_head", "torso_local"]
