"""The differentiable torch solver (the crate's twin) and forward kinematics against the shared
vectors (the Rust reference) sample by sample, the crate itself on random rows, and
torch.autograd.gradcheck."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from manikin_train import crate_solver as cs  # noqa: E402
from manikin_train.body import Body, LIMB_JOINTS, PARENTS  # noqa: E402
from manikin_train.examples import TORSO_JOINTS, TRACKER_JOINTS, make_example, pose_from_labels  # noqa: E402
from manikin_train.limb_spec import LimbSpec, limb_spec  # noqa: E402
from manikin_train.torch_kinematics import BodySolver, TorchLimbSpec, forward_kinematics, solve_limb  # noqa: E402
from test_limb_solver_vectors import OUTPUT_KEYS, TOL, VECTORS_PATH  # noqa: E402

KEYS = {v: k for k, v in OUTPUT_KEYS.items()}


def _t(x):
    return torch.as_tensor(np.asarray(x, dtype=np.float64))


def _stateless_cases():
    import json

    cases = json.loads(VECTORS_PATH.read_text())["cases"]
    return [c for c in cases if not c["stateful"]]


def _solve_case_rows(spec, x, dtype=torch.float64):
    L = TorchLimbSpec.single(LimbSpec.from_flat(spec), dtype=dtype)
    x = torch.as_tensor(x, dtype=dtype)
    rp, base, target, tr, sw, aim = x[:, 0:4], x[:, 4:7], x[:, 7:10], x[:, 10:14], x[:, 14], x[:, 15:18]
    rp = rp / rp.norm(dim=-1, keepdim=True)
    tr = tr / tr.norm(dim=-1, keepdim=True)
    return solve_limb(L, rp, base, target, tr, sw, aim)


def _finite_input(frame) -> bool:
    from test_limb_solver_vectors import _num

    return bool(np.all(np.isfinite([_num(v) for v in frame["input"]])))


def test_matches_the_rust_vectors_on_every_stateless_case():
    worst = 0.0
    n = 0
    for case in _stateless_cases():
        frame = case["frames"][0]
        if frame.get("error") is not None or "output" not in frame or not _finite_input(frame):
            continue
        out = _solve_case_rows(case["spec"], np.array([frame["input"]], dtype=np.float64))
        exp = frame["output"]
        for name, key in KEYS.items():
            dev = float(np.max(np.abs(out[name][0].numpy() - np.asarray(exp[key], dtype=np.float64))))
            assert dev <= TOL, f"{case['name']}: {name} off by {dev}"
            worst = max(worst, dev)
        flags = int(exp["flags"])
        for mask, bit in (("far", cs.TARGET_FAR), ("near", cs.TARGET_NEAR), ("base_twist_limit", cs.BASE_TWIST_LIMIT),
                          ("end_twist_limit", cs.END_TWIST_LIMIT), ("end_swing_limit", cs.END_SWING_LIMIT)):
            assert bool(out[mask][0]) == bool(flags & bit), f"{case['name']}: {mask}"
        n += 1
    assert n >= 40
    # The general base-rotation path instead of the planar one: 1.4e-8 at worst (a near-straight case).
    assert worst < 1e-7, worst


def test_matches_the_crate_on_random_rows_of_every_limb():
    rng = np.random.default_rng(3)
    off = np.asarray(Body.default().offsets)
    for limb in range(4):
        spec = limb_spec(off, limb)
        m = 500
        rp = rng.normal(size=(m, 4))
        rp /= np.linalg.norm(rp, axis=1, keepdims=True)
        base = rng.normal(size=(m, 3)) * 0.2
        target = base + rng.normal(size=(m, 3)) * 0.35
        tr = rng.normal(size=(m, 4))
        tr /= np.linalg.norm(tr, axis=1, keepdims=True)
        sw = rng.uniform(-4, 4, size=m)
        aim = rng.normal(size=(m, 3)) if limb >= 2 else None
        ref = cs.solve(spec, rp, base, target, tr, sw, aim)
        out = solve_limb(TorchLimbSpec.single(spec), _t(rp), _t(base), _t(target), _t(tr), _t(sw), None if aim is None else _t(aim))
        for name in KEYS:
            np.testing.assert_allclose(out[name].numpy(), ref[name], atol=1e-9, err_msg=f"limb {limb} {name}")


def _small_problem(limb, target_scale, seed=0):
    rng = np.random.default_rng(seed)
    off = np.asarray(Body.default().offsets)
    spec = TorchLimbSpec.single(limb_spec(off, limb))
    rp = rng.normal(size=(3, 4))
    rp /= np.linalg.norm(rp, axis=1, keepdims=True)
    base = rng.normal(size=(3, 3)) * 0.1
    d = rng.normal(size=(3, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    target = base + d * target_scale
    tr = rng.normal(size=(3, 4))
    tr /= np.linalg.norm(tr, axis=1, keepdims=True)
    sw = rng.uniform(-2, 2, size=3)
    aim = rng.normal(size=(3, 3)) if limb >= 2 else None
    return spec, rp, base, target, tr, sw, aim


@pytest.mark.parametrize("limb", [0, 1, 2, 3])
def test_gradcheck_on_small_reachable_cases(limb):
    spec, rp, base, target, tr, sw, aim = _small_problem(limb, 0.4, seed=limb)
    rp_t = _t(rp)
    tr_t = _t(tr)
    aim_t = None if aim is None else _t(aim)

    def f(base, target, sw):
        out = solve_limb(spec, rp_t, base, target, tr_t, sw, aim_t)
        return out["mid_position"], out["end_position"], out["base_rotation"], out["end_rotation"]

    args = tuple(_t(a).requires_grad_(True) for a in (base, target, sw))
    assert torch.autograd.gradcheck(f, args, eps=1e-6, atol=1e-5)


@pytest.mark.parametrize("scale", [0.0, 1e-12, 0.5535, 0.60, 5.0])
def test_gradients_are_finite_at_straight_folded_and_clamped_targets(scale):
    """Straight (at and past full reach), fully folded (target on the base) and far targets."""
    for limb in range(4):
        spec, rp, base, target, tr, sw, aim = _small_problem(limb, scale, seed=10 + limb)
        full = float(limb_spec(np.asarray(Body.default().offsets), limb).d_max)
        if scale == 0.5535:  # exactly at full reach for this limb
            d = (target - base)
            target = base + d / max(np.linalg.norm(d[0]), 1e-12) * full
        args = [_t(a).requires_grad_(True) for a in (rp, base, target, tr, sw)]
        out = solve_limb(spec, *args, None if aim is None else _t(aim).requires_grad_(True))
        loss = sum(out[k].sum() for k in ("mid_position", "end_position", "base_rotation", "mid_rotation", "end_rotation"))
        loss.backward()
        for a in args:
            assert torch.isfinite(a.grad).all(), f"limb {limb} scale {scale}"


def test_forward_kinematics_matches_numpy():
    from manikin_train.retarget import forward_kinematics as fk_np

    rng = np.random.default_rng(1)
    off = np.asarray(Body.default().offsets)
    q = rng.normal(size=(7, 22, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    root = rng.normal(size=(7, 3))
    wp_np, wr_np = fk_np(off, root, q)
    wp, wq = forward_kinematics(_t(off), _t(root), _t(q))
    np.testing.assert_allclose(wp.numpy(), wp_np, atol=1e-12)
    from manikin_train.rotations import quat_to_matrix

    np.testing.assert_allclose(quat_to_matrix(wq.numpy()), wr_np, atol=1e-12)


def test_body_solver_rebuilds_the_fixture_clip_like_pose_from_labels():
    from manikin_train.dataset import load_clip
    from test_pipeline import BANDAI

    clip, _ = load_clip(BANDAI)
    ex = make_example(clip, float_dtype=np.float64)
    ref, _ = pose_from_labels(ex)
    solver = BodySolver(ex["offsets"], dtype=torch.float64, reach_assist=False, knee_softness=0.0)  # pose_from_labels has neither
    t = lambda k: _t(ex[k])[None]  # noqa: E731
    wp, _, _ = solver.pose(t("root_position"), t("root_rotation"), t("torso_rotations"), TORSO_JOINTS,
                           t("tracker_positions")[:, :, 1:], t("tracker_rotations")[:, :, 1:], t("swivel"), t("ankle_targets"), t("toe_directions"))
    np.testing.assert_allclose(wp[0].numpy(), ref, atol=1e-9)
    # The clip itself is within 1e-5 (a toe 2e-6 off where an ankle swing limit acted).
    np.testing.assert_allclose(wp[0].numpy(), clip.positions, atol=1e-5)
    assert TRACKER_JOINTS[1:] == (LIMB_JOINTS[0][2], LIMB_JOINTS[1][2]) and PARENTS[0] == -1


def test_reach_assist_turns_the_collar_to_a_wrist_target_just_out_of_reach():
    """A wrist target 3 cm beyond the arm's reach: without the assist the hand falls short, with
    it the collar turns (less than REACH_MAX_TURN) and the hand lands on the target."""
    from manikin_train.torch_kinematics import REACH_MAX_TURN

    off = np.asarray(Body.default().offsets)
    solver = BodySolver(off, dtype=torch.float64)
    ident = torch.zeros(1, 1, 22, 4, dtype=torch.float64)
    ident[..., 3] = 1.0
    from manikin_train.torch_kinematics import forward_kinematics as fk_t

    root = torch.tensor([[[0.0, 1.0, 0.0]]], dtype=torch.float64)
    wp, _ = fk_t(solver.offsets, root, ident)
    shoulder = wp[0, 0, 16]
    reach = float(limb_spec(off, 0).d_max)
    target = shoulder + torch.tensor([0.2, -0.3, 0.5], dtype=torch.float64) / np.linalg.norm([0.2, -0.3, 0.5]) * (reach + 0.03)
    wrists = torch.stack([target, wp[0, 0, 21]])[None, None]
    rots = torch.zeros(1, 1, 2, 4, dtype=torch.float64)
    rots[..., 3] = 1.0
    args = (root, ident[..., 0, :], ident[..., [3, 6, 9, 12, 15, 13, 14], :], TORSO_JOINTS, wrists, rots, torch.zeros(1, 1, 4, dtype=torch.float64),
            wp[..., [7, 8], :], torch.tensor([[[[0.0, -0.4, 1.0], [0.0, -0.4, 1.0]]]], dtype=torch.float64))
    solver.reach_assist = False
    far, _, _ = solver.pose(*args)
    solver.reach_assist = True
    near, _, local = solver.pose(*args)
    assert float((far[0, 0, 20] - target).norm()) > 0.02
    assert float((near[0, 0, 20] - target).norm()) < 1e-6
    turn = 2 * np.arccos(min(1.0, abs(float(local[0, 0, 13, 3]))))
    assert 0 < turn < REACH_MAX_TURN + 1e-9


def test_soft_knees_keep_a_leg_off_straight_and_move_the_knee_smoothly():
    """Leg targets swept from well inside to beyond reach: with soft knees the ankle is on the
    target until KNEE_SOFTNESS from full reach, the knee never comes within KNEE_LEAST_GAP of
    straight, and the knee moves at most a few times the target's step (a hard stop moves it
    tens of times the step near straight); gradients are finite throughout."""
    from manikin_train.torch_kinematics import KNEE_LEAST_GAP, KNEE_SOFTNESS, soften_reach

    off = np.asarray(Body.default().offsets)
    spec = limb_spec(off, 2)
    d_max = float(spec.d_max)
    base = torch.zeros(1, 3, dtype=torch.float64)
    dist = torch.linspace(d_max - 0.05, d_max + 0.05, 201, dtype=torch.float64)
    direction = torch.tensor([0.1, -1.0, 0.2], dtype=torch.float64)
    direction = direction / direction.norm()
    targets = (dist[:, None] * direction).requires_grad_()
    soft = soften_reach(base, targets, torch.tensor(d_max, dtype=torch.float64))
    d_soft = soft.norm(dim=-1)
    inside = dist < d_max - KNEE_SOFTNESS
    assert torch.allclose(d_soft[inside], dist[inside], atol=1e-12)
    assert float(d_soft.max()) <= d_max - KNEE_LEAST_GAP + 1e-12
    assert bool((d_soft[1:] >= d_soft[:-1] - 1e-12).all())  # monotone
    soft.sum().backward()
    assert bool(torch.isfinite(targets.grad).all())
    # Knee offset from the hip-ankle line (equal-ish bones: law of cosines) against the target step.
    l1, l2 = float(np.linalg.norm(off[4])), float(np.linalg.norm(off[7]))

    def knee_offset(d):
        c = ((l1 * l1 + d * d - l2 * l2) / (2 * l1 * d)).clamp(-1, 1)
        return l1 * torch.sqrt(1 - c * c)

    step = float(dist[1] - dist[0])
    soft_moves = (knee_offset(d_soft.detach())[1:] - knee_offset(d_soft.detach())[:-1]).abs().max() / step
    hard_moves = (knee_offset(dist.clamp(max=d_max))[1:] - knee_offset(dist.clamp(max=d_max))[:-1]).abs().max() / step
    assert soft_moves < 12 and hard_moves > 3 * soft_moves
