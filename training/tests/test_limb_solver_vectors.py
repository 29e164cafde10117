"""The numpy limb solver (`manikin_train.limb_solver`) against the shared vectors
`tests/vectors/limb-solver.json` (repository root, written by the Rust reference
`wasm-ik/examples/gen_vectors.rs`), plus property checks over random bodies and poses."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from manikin_train import limb_solver as ls
from manikin_train.body import Body
from manikin_train.limb_solver import LimbSolverError, LimbSpec

REPO_ROOT = Path(__file__).resolve().parents[2]
VECTORS_PATH = REPO_ROOT / "tests" / "vectors" / "limb-solver.json"
#: What the issue asks of the port.
TOL = 1e-5
#: What the port actually achieves (it follows the Rust arithmetic operation by operation); a
#: regression guard well above rounding of the transcendental functions.
TIGHT = 1e-12

OUTPUT_KEYS = {
    "baseRotation": "base_rotation",
    "midRotation": "mid_rotation",
    "endRotation": "end_rotation",
    "midPosition": "mid_position",
    "endPosition": "end_position",
    "swivel": "swivel",
}

#: The bodies of the vectors, as gen_vectors.rs builds them (case names start body0 / body1).
VECTOR_BODIES = (Body.default(), Body.from_height(1.9, forearm=0.29, thigh=0.47))


def _num(v) -> float:
    """The vectors spell non-finite numbers (and a few others) as strings."""
    special = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}
    if isinstance(v, str):
        return special[v] if v in special else float(v)
    return float(v)


@pytest.fixture(scope="module")
def vectors() -> dict:
    with VECTORS_PATH.open(encoding="utf-8") as f:
        return json.load(f)


def _split_inputs(x: np.ndarray) -> tuple:
    """(N, 18) flat inputs -> solve's arguments."""
    return x[:, 0:4], x[:, 4:7], x[:, 7:10], x[:, 10:14], x[:, 14], x[:, 15:18]


def _run_case(case: dict) -> tuple[dict, np.ndarray]:
    spec = LimbSpec.from_flat(case["spec"])
    x = np.array([f["input"] for f in case["frames"]], dtype=np.float64)
    state = ls.new_state() if case["stateful"] else None
    return ls.solve(spec, *_split_inputs(x), state=state), x


def _deviation(pose: dict, i: int, expected: dict) -> float:
    worst = 0.0
    for key, name in OUTPUT_KEYS.items():
        e = np.atleast_1d(np.array(expected[key], dtype=np.float64))
        a = np.atleast_1d(pose[name][i])
        assert a.shape == e.shape, (key, a.shape, e.shape)
        worst = max(worst, float(np.max(np.abs(a - e))))
    return worst


def test_vector_file_covers_the_cases(vectors):
    cases = vectors["cases"]
    assert len(cases) >= 96
    assert any(c["stateful"] for c in cases) and any(not c["stateful"] for c in cases)
    seen = 0
    for c in cases:
        for f in c["frames"]:
            seen |= int(f["output"]["flags"])
    # Every flag the forward solve can raise appears somewhere.
    for bit in (ls.TARGET_FAR, ls.TARGET_NEAR, ls.BASE_TWIST_LIMIT, ls.END_TWIST_LIMIT, ls.END_SWING_LIMIT,
                ls.AXIS_FALLBACK, ls.CONTINUITY_BLEND):
        assert seen & bit, bit


def test_every_case_matches_the_vectors(vectors):
    worst = 0.0
    worst_at = None
    frames = 0
    for case in vectors["cases"]:
        pose, _ = _run_case(case)
        for i, frame in enumerate(case["frames"]):
            out = frame["output"]
            dev = _deviation(pose, i, out)
            assert dev <= TOL, f"{case['name']} frame {i}: deviation {dev}"
            assert int(pose["flags"][i]) == int(out["flags"]), f"{case['name']} frame {i}: flags"
            if dev > worst:
                worst, worst_at = dev, (case["name"], i)
            frames += 1
    print(f"\nlimb-solver.json: {frames} frames, max deviation {worst:.3e} at {worst_at}")
    assert worst <= TIGHT, f"max deviation {worst} at {worst_at}"


def test_flat_layout_and_outputs_are_canonical(vectors):
    for case in vectors["cases"]:
        x = np.array([f["input"] for f in case["frames"]])
        state = ls.new_state() if case["stateful"] else None
        out = ls.solve_flat(case["spec"], x, state=state)
        assert out.shape == (len(case["frames"]), ls.OUTPUT_LEN)
        for i, frame in enumerate(case["frames"]):
            o = frame["output"]
            expect = np.concatenate([o["baseRotation"], o["midRotation"], o["endRotation"], o["midPosition"],
                                     o["endPosition"], [o["swivel"], o["flags"]]])
            assert np.max(np.abs(out[i] - expect)) <= TOL, case["name"]
        for at in (0, 4, 8):
            assert np.all(out[:, at + 3] >= 0.0)
            assert np.allclose(np.linalg.norm(out[:, at : at + 4], axis=1), 1.0, atol=1e-12)


def test_stateless_cases_solve_as_one_batch(vectors):
    """Rows of one spec solved together give what they give one at a time (bit for bit)."""
    by_spec: dict[tuple, list] = {}
    for case in vectors["cases"]:
        if not case["stateful"]:
            by_spec.setdefault(tuple(case["spec"]), []).append(case["frames"][0])
    assert len(by_spec) == 8
    for spec, frames in by_spec.items():
        x = np.array([f["input"] for f in frames])
        batch = ls.solve(list(spec), *_split_inputs(x))
        for i in range(len(frames)):
            one = ls.solve(list(spec), *_split_inputs(x[i : i + 1]))
            for key in batch:
                np.testing.assert_array_equal(batch[key][i], one[key][0])


def test_stateful_cases_frame_by_frame(vectors):
    """The sequence variant equals one call per frame sharing a state, and `solve_frame` over
    parallel sequences equals the sequences solved separately."""
    stateful = [c for c in vectors["cases"] if c["stateful"]]
    assert stateful
    for case in stateful:
        pose, x = _run_case(case)
        state = ls.new_state()
        for i in range(len(x)):
            one = ls.solve(case["spec"], *_split_inputs(x[i : i + 1]), state=state)
            for key in pose:
                np.testing.assert_allclose(one[key][0], pose[key][i], rtol=0, atol=1e-15)
        assert state[3] == 1.0
    # Parallel sequences: the 4 limbs of body0 have different specs, so use one spec and the
    # inputs of all stateful cases of that limb (two bodies) as two sequences.
    for limb in range(4):
        cases = [c for c in stateful if c["limb"] == limb]
        spec = LimbSpec.from_flat(cases[0]["spec"])
        xs = [np.array([f["input"] for f in c["frames"]]) for c in cases]
        steps = min(len(x) for x in xs)
        states = np.zeros((len(xs), ls.STATE_LEN))
        separate = [ls.solve(spec, *_split_inputs(x[:steps]), state=ls.new_state()) for x in xs]
        for t in range(steps):
            frame = np.stack([x[t] for x in xs])
            got = ls.solve_frame(spec, *_split_inputs(frame), states=states)
            for j in range(len(xs)):
                for key in got:
                    np.testing.assert_allclose(got[key][j], separate[j][key][t], rtol=0, atol=1e-15)


def test_limb_spec_rebuilds_the_vector_specs(vectors):
    for case in vectors["cases"]:
        body = VECTOR_BODIES[int(case["name"][len("body")])]
        flat = ls.limb_spec_flat(body.offsets, case["limb"])
        np.testing.assert_allclose(flat, case["spec"], rtol=0, atol=1e-15, err_msg=case["name"])
        spec = ls.limb_spec(body.offsets, case["limb"])
        np.testing.assert_array_equal(spec.raw, flat)
    np.testing.assert_allclose(ls.limb_spec_flat(Body.default().offsets, 0), vectors["errors"]["spec"], atol=1e-15)
    with pytest.raises(ValueError):
        ls.limb_spec_flat(Body.default().offsets, 4)
    with pytest.raises(ValueError):
        ls.limb_spec_flat(np.zeros((21, 3)), 0)


def test_vector_error_cases(vectors):
    err = vectors["errors"]
    assert err["cases"]
    for case in err["cases"]:
        spec = [float(v) for v in err["spec"]]
        inp = [float(v) for v in err["input"]]
        target = spec if case["kind"] == "spec" else inp
        for at, value in case["set"]:
            target[at] = _num(value)
        with pytest.raises(LimbSolverError) as info:
            ls.solve_flat(LimbSpec.from_flat(spec), np.array([inp]))
        e = info.value
        assert isinstance(e, ValueError)
        assert e.code == case["code"], (case, e)
        assert e.field and e.field in str(e)
        if case["kind"] == "spec":
            at = case["set"][0][0]
            assert e.field in ls.SPEC_FIELDS
            if e.kind in ("SpecNotFinite", "MidOffsetZero", "HingeAxisZero"):
                lo, n = ls.SPEC_FIELDS[e.field]
                assert lo <= at < lo + n
        else:
            lo, n = ls.INPUT_FIELDS[e.field]
            assert lo <= case["set"][0][0] < lo + n
            assert e.index == 0
    # The good spec and input solve.
    assert ls.solve_flat(err["spec"], np.array([err["input"]])).shape == (1, ls.OUTPUT_LEN)


SPEC_ERRORS = [
    # (changes, kind, field)
    ({3: 0.0}, "EndOffsetZero", "end_offset"),
    ({10: 1e7}, "SpecNotFinite", "hinge_range"),
    ({22: math.inf}, "SpecNotFinite", "swivel_axis"),
    ({6: 1.0, 7: 0.0}, "HingeDegenerate", "hinge_axis"),  # hinge along the forearm
    ({9: 0.5, 10: 0.4}, "RangeInverted", "hinge_range"),
    ({9: -3.5, 10: -3.4}, "RangeInverted", "hinge_range"),  # no flexion in it shortens the limb
    ({11: -4.0}, "RangeInverted", "base_twist"),
    ({14: -2.0}, "RangeInverted", "end_twist"),
    ({18: 1.5}, "RangeInverted", "swing1"),
    ({21: 3.5}, "RangeInverted", "swing2"),
    ({15: 1.0, 16: 0.0, 17: 0.0}, "SwingAxisInvalid", "swing_axis"),
    ({22: 0.0, 23: 0.0, 24: 0.0}, "SwivelReferenceInvalid", "swivel_axis"),
    ({25: 0.5, 26: 0.0, 27: 0.85}, "SwivelReferenceInvalid", "swivel_zero"),
    ({28: 0.0}, "SwivelReferenceInvalid", "swivel_sign"),
]


@pytest.mark.parametrize("changes,kind,field", SPEC_ERRORS)
def test_spec_errors_name_the_field(changes, kind, field):
    spec = ls.limb_spec_flat(Body.default().offsets, 0)
    for at, v in changes.items():
        spec[at] = v
    with pytest.raises(LimbSolverError) as info:
        LimbSpec.from_flat(spec)
    assert (info.value.kind, info.value.field) == (kind, field)
    assert info.value.code == ls.ERROR_CODES[kind]
    assert field in str(info.value)
    with pytest.raises(ValueError):
        LimbSpec.from_flat(spec[:32])


def _good_batch(n: int = 5):
    rng = np.random.default_rng(3)
    return dict(
        parent_rot=np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        base=np.zeros((n, 3)),
        target=rng.uniform(-0.3, 0.3, (n, 3)),
        target_rot=np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        swivel=np.zeros(n),
        aim=np.zeros((n, 3)),
    )


INPUT_ERRORS = [
    ("parent_rot", 3, math.nan, "ParentRotationInvalid"),
    ("parent_rot", 3, 1.01, "ParentRotationInvalid"),  # not of unit length
    ("parent_rot", 0, 0.5, "ParentRotationInvalid"),
    ("base", 1, math.inf, "BasePositionInvalid"),
    ("base", 0, 2e6, "BasePositionInvalid"),
    ("target", 2, -math.inf, "TargetPositionInvalid"),
    ("target", 0, 1.5e6, "TargetPositionInvalid"),
    ("target_rot", 3, 0.9, "TargetRotationInvalid"),
    ("target_rot", 1, math.nan, "TargetRotationInvalid"),
    ("swivel", None, math.nan, "SwivelInvalid"),
    ("swivel", None, 2e6, "SwivelInvalid"),
    ("aim", 0, math.nan, "AimInvalid"),
    ("aim", 2, 2e6, "AimInvalid"),
]


@pytest.mark.parametrize("field,col,value,kind", INPUT_ERRORS)
def test_input_errors_name_the_field_and_row(field, col, value, kind):
    spec = ls.limb_spec(Body.default().offsets, 2)
    args = _good_batch()
    bad = args[field].copy()
    if col is None:
        bad[3] = value
    else:
        bad[3, col] = value
    args[field] = bad
    for state in (None, ls.new_state()):
        with pytest.raises(LimbSolverError) as info:
            ls.solve(spec, **args, state=state)
        e = info.value
        assert (e.kind, e.field, e.index) == (kind, field, 3)
        assert e.code == ls.ERROR_CODES[kind] and field in str(e)
        if state is not None:
            assert not state.any(), "a refused batch must not touch the state"
    # The first bad row is reported, and in it the first bad field in Rust's order.
    args["base"] = args["base"].copy()
    args["base"][1, 0] = math.nan
    args["parent_rot"] = args["parent_rot"].copy()
    args["parent_rot"][1] = [0.0, 0.0, 0.0, 2.0]
    with pytest.raises(LimbSolverError) as info:
        ls.solve(spec, **args)
    assert (info.value.field, info.value.index) == ("parent_rot", 1)


def test_inverse_and_angle_input_errors():
    spec = ls.limb_spec(Body.default().offsets, 0)
    q = np.array([[0.0, 0.0, 0.0, 1.0]])
    p = np.zeros((1, 3))
    m = np.array([[0.2, 0.0, 0.0]])
    e = np.array([[0.4, 0.0, 0.1]])
    cases = [
        (dict(parent_rot=q * 2), "ParentRotationInvalid", "parent_rot"),
        (dict(base=p + math.nan), "BasePositionInvalid", "base"),
        (dict(mid=m + 2e6), "MidPositionInvalid", "mid"),
        (dict(end=e + math.inf), "TargetPositionInvalid", "end"),
        (dict(base_rot=q * 0.5), "BaseRotationInvalid", "base_rot"),
    ]
    for change, kind, field in cases:
        args = dict(parent_rot=q, base=p, mid=m, end=e, base_rot=q)
        args.update(change)
        with pytest.raises(LimbSolverError) as info:
            ls.swivel_from_pose(spec, **args)
        assert (info.value.kind, info.value.field) == (kind, field)
    for name in ("base_q", "mid_q", "end_q"):
        args = dict(base_q=q, mid_q=q, end_q=q)
        args[name] = np.array([[0.0, 0.0, math.nan, 1.0]])
        with pytest.raises(LimbSolverError) as info:
            ls.joint_angles(spec, **args)
        assert (info.value.kind, info.value.field, info.value.code) == ("LocalRotationInvalid", name, -19)
    with pytest.raises(LimbSolverError) as info:
        ls.rotations_from_angles(spec, q, [[0.0, math.nan, 0.0, 0.0, 0.0]])
    assert info.value.field == "angles"
    with pytest.raises(ValueError):
        ls.solve(spec, q, p, np.zeros((2, 3)), np.tile(q, (3, 1)), 0.0)  # 2 rows against 3
    with pytest.raises(ValueError):
        ls.solve(spec, q, p, e, q, 0.0, state=np.zeros(3))


# ---------------------------------------------------------------------------------------------
# Properties over random bodies and poses (seeded).
# ---------------------------------------------------------------------------------------------


def _unit(rng, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _rotation(rng, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _random_specs(rng, count: int):
    """Random people (height and independent segment lengths), every limb, a third of them with
    the hinge tilted off the anatomical axis by up to 10 degrees (a carrying angle: general
    path)."""
    out = []
    for i in range(count):
        body = Body.from_height(
            rng.uniform(1.2, 2.1),
            upper_arm=rng.uniform(0.15, 0.5),
            forearm=rng.uniform(0.15, 0.5),
            thigh=rng.uniform(0.2, 0.6),
            shank=rng.uniform(0.2, 0.6),
        )
        flat = ls.limb_spec_flat(body.offsets, i % 4)
        if i % 3 == 2:
            a = flat[6:9].copy()
            axis = np.cross(_unit(rng, 1)[0], a)
            axis /= np.linalg.norm(axis)
            flat[6:9] = ls.quat_rotate(ls.quat_from_axis_angle(axis, rng.uniform(0.02, 0.17)), a)
        spec = LimbSpec.from_flat(flat)
        assert spec.is_planar == (i % 3 != 2)
        out.append(spec)
    return out


def _qclose(a, b, tol) -> np.ndarray:
    return np.abs(np.sum(a * b, axis=-1)) > 1.0 - tol


def test_reachable_targets_are_hit():
    rng = np.random.default_rng(20261213)
    n = 400
    for spec in _random_specs(rng, 24):
        d0, d1 = spec.reach()
        t = rng.uniform(0.0, 1.0, n)
        t[:2] = [0.0, 0.5]
        base = rng.uniform(-1, 1, (n, 3))
        target = base + _unit(rng, n) * (d0 + t * (d1 - d0))[:, None]
        aim = _unit(rng, n) * (rng.uniform(size=(n, 1)) < 0.5)
        pose = ls.solve(spec, _rotation(rng, n), base, target, _rotation(rng, n), rng.uniform(-10, 10, n), aim)
        err = np.linalg.norm(pose["end_position"] - target, axis=1)
        assert err.max() < 1e-9, err.max()
        inner = (t > 0.0) & (t < 1.0)
        assert not np.any(pose["flags"][inner] & (ls.TARGET_FAR | ls.TARGET_NEAR))
        seg = np.linalg.norm(pose["mid_position"] - base, axis=1)
        assert np.allclose(seg, spec.l1, atol=1e-12)


def test_targets_at_full_extension_are_hit_to_1e6():
    """A target at exactly the maximum reach (within ~1e-14 of it, relatively) is missed by up
    to ~1e-7 m, by the Rust solver too (same numbers): near straight the hinge angle comes from
    sqrt(1 - k), where one rounding of |target - base|^2 is ~1e-8 rad. Everywhere else inside
    the reach the miss is below 1e-9 (test above)."""
    rng = np.random.default_rng(4)
    n = 200
    worst = 0.0
    for spec in _random_specs(rng, 12):
        base = rng.uniform(-1, 1, (n, 3))
        target = base + _unit(rng, n) * spec.d_max
        pose = ls.solve(spec, _rotation(rng, n), base, target, _rotation(rng, n), rng.uniform(-10, 10, n))
        worst = max(worst, float(np.linalg.norm(pose["end_position"] - target, axis=1).max()))
    assert worst < 1e-6


def test_outputs_stay_inside_the_ranges():
    rng = np.random.default_rng(7)
    n = 300
    for spec in _random_specs(rng, 24):
        ranges = spec.ranges()
        base = rng.uniform(-1, 1, (n, 3))
        target = base + _unit(rng, n) * rng.uniform(0.0, 1.5, (n, 1))
        aim = _unit(rng, n) * (rng.uniform(size=(n, 1)) < 0.5)
        args = (_rotation(rng, n), base, target, _rotation(rng, n), rng.uniform(-10, 10, n), aim)
        for state in (None, ls.new_state()):
            pose = ls.solve(spec, *args, state=state)
            a = ls.joint_angles(spec, pose["base_rotation"], pose["mid_rotation"], pose["end_rotation"])
            assert np.all(a >= ranges[:, 0] - 1e-9) and np.all(a <= ranges[:, 1] + 1e-9)
            for key in ("base_rotation", "mid_rotation", "end_rotation", "mid_position", "end_position", "swivel"):
                assert np.all(np.isfinite(pose[key]))


def test_pose_to_swivel_to_pose_is_identity():
    """rotations_from_angles -> forward kinematics -> swivel_from_pose -> solve gives the same
    rotations back, with no limit flag (angles inside the ranges)."""
    rng = np.random.default_rng(11)
    n = 300
    for spec in _random_specs(rng, 24):
        r = spec.ranges()
        m = 1e-6 * (r[:, 1] - r[:, 0])
        angles = r[:, 0] + m + rng.uniform(size=(n, 5)) * (r[:, 1] - r[:, 0] - 2 * m)
        axis = np.cross(_unit(rng, n), spec.o1n)
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        swing = ls.quat_from_axis_angle(axis, rng.uniform(0.0, 2.6, n))
        base_q, mid_q, end_q = ls.rotations_from_angles(spec, swing, angles)
        back = ls.joint_angles(spec, base_q, mid_q, end_q)
        assert np.max(np.abs(back - angles)) < 1e-9
        parent = _rotation(rng, n)
        base = _unit(rng, n)
        mid, end, end_world = ls.forward_kinematics(spec, parent, base, base_q, mid_q, end_q)
        phi, fl = ls.swivel_from_pose(spec, parent, base, mid, end, ls.quat_multiply(parent, base_q))
        assert not fl.any()
        pose = ls.solve(spec, parent, base, end, end_world, phi)
        assert np.all(_qclose(pose["base_rotation"], base_q, 1e-9))
        assert np.all(_qclose(pose["mid_rotation"], mid_q, 1e-9))
        assert np.all(_qclose(pose["end_rotation"], end_q, 1e-9))
        assert np.max(np.linalg.norm(pose["mid_position"] - mid, axis=1)) < 1e-9
        assert not np.any(pose["flags"] & ~(ls.TARGET_FAR | ls.TARGET_NEAR))
        assert np.max(np.abs(ls.wrap_angle(pose["swivel"] - phi))) < 1e-9
        # Bent enough, the positions alone give the same swivel.
        bent = angles[:, 1] - spec.theta_lo > math.radians(30)
        phi_pos, fl_pos = ls.swivel_from_pose(spec, parent, base, mid, end)
        assert not fl_pos[bent].any()
        assert np.max(np.abs(ls.wrap_angle(phi_pos - phi)[bent])) < 1e-9


def test_planar_and_general_paths_agree():
    rng = np.random.default_rng(5)
    n = 500
    for spec in [s for s in _random_specs(rng, 12) if s.is_planar]:
        base = rng.uniform(-1, 1, (n, 3))
        target = base + _unit(rng, n) * rng.uniform(spec.d_min, spec.d_max, (n, 1))
        g = ls._Placed(spec, _rotation(rng, n), base, target)
        phi = rng.uniform(-4, 4, n)
        fast = 1.0 + ls.dot3(spec.n0, g.n) > 1e-6
        a = spec._base_rotation_planar(g.n[fast], g.d[fast], phi[fast])
        b = spec._base_rotation_general(g.n[fast], g.hinge_q[fast], phi[fast])
        assert np.max(np.abs(ls.canonical(a) - ls.canonical(b))) < 1e-12


def test_near_straight_twist_stays_continuous_with_state():
    """A straight arm fed a swivel that jumps like noise: with state, the upper arm's rotation
    follows the previous frame (as the Rust test of the same name)."""
    spec = ls.limb_spec(Body.default().offsets, 0)
    i = np.arange(200)
    a = i * 0.01
    d = np.stack([np.cos(a), np.full_like(a, -0.3), np.sin(a)], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    target = d * spec.d_max * 0.9995
    noise = ((i * 7919) % 13) - 6.0
    ident = np.tile([0.0, 0.0, 0.0, 1.0], (200, 1))
    pose = ls.solve(spec, ident, np.zeros((200, 3)), target, ident, noise, state=ls.new_state())
    q = pose["base_rotation"]
    step = 2.0 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0))
    assert step.max() < 0.05, step.max()
    assert np.all(pose["flags"][1:] & ls.CONTINUITY_BLEND)
    stateless = ls.solve(spec, ident, np.zeros((200, 3)), target, ident, noise)
    q = stateless["base_rotation"]
    assert (2.0 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0))).max() > 1.0


def test_extreme_input_gives_finite_output():
    rng = np.random.default_rng(9)
    n = 400
    for spec in _random_specs(rng, 8):
        base = _unit(rng, n) * rng.choice([0.0, 1.0, 1e6], (n, 1))
        target = np.clip(base - _unit(rng, n) * rng.choice([0.0, 1e-12, 1e-3, 1.0, 1e3, 1e6], (n, 1)), -1e6, 1e6)
        aim = _unit(rng, n) * rng.choice([0.0, 1e-300, 1e-12, 1.0, 1e5], (n, 1))
        phi = rng.choice([0.0, -1e6, 1e6, 3.14159], n)
        for state in (None, ls.new_state()):
            pose = ls.solve(spec, _rotation(rng, n), base, target, _rotation(rng, n), phi, aim, state=state)
            for key, v in pose.items():
                assert np.all(np.isfinite(v)), key
            for key in ("base_rotation", "mid_rotation", "end_rotation"):
                assert np.allclose(np.linalg.norm(pose[key], axis=1), 1.0, atol=1e-9)


def test_limb_folded_onto_itself_stays_finite():
    flat = ls.limb_spec_flat(Body.default().offsets, 0)
    flat[3:6] = flat[0:3]
    flat[10] = math.pi
    spec = LimbSpec.from_flat(flat)
    assert spec.reach()[0] < 1e-9
    target = np.array([[0.0, 0.0, 0.0], [1e-13, 0.0, 0.0]])
    ident = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    pose = ls.solve(spec, ident, np.zeros((2, 3)), target, ident, 0.3)
    assert np.all(np.isfinite(pose["base_rotation"])) and np.all(np.isfinite(pose["end_position"]))
    assert np.max(np.linalg.norm(pose["end_position"], axis=1)) < 1e-9


def test_out_of_reach_points_at_the_target():
    spec = ls.limb_spec(Body.default().offsets, 0)
    ident = [0.0, 0.0, 0.0, 1.0]
    target = np.array([[0.3, 2.0, 1.0], [0.0, 0.0, 0.01]])
    pose = ls.solve(spec, ident, [0.0, 0.0, 0.0], target, ident, 0.0)
    assert pose["flags"][0] & ls.TARGET_FAR and pose["flags"][1] & ls.TARGET_NEAR
    dirs = pose["end_position"] / np.linalg.norm(pose["end_position"], axis=1, keepdims=True)
    assert np.allclose(dirs, target / np.linalg.norm(target, axis=1, keepdims=True), atol=1e-12)
    assert abs(np.linalg.norm(pose["end_position"][0]) - spec.d_max) < 1e-12


# ---------------------------------------------------------------------------------------------
# The quaternion helpers.
# ---------------------------------------------------------------------------------------------


def _rot_matrix(q: np.ndarray) -> np.ndarray:
    return np.stack([ls.quat_rotate(q, e) for e in np.eye(3)], axis=-1)


def test_quaternion_helpers():
    rng = np.random.default_rng(1)
    n = 1000
    q = _rotation(rng, n)
    r = _rotation(rng, n)
    v = rng.normal(size=(n, 3))
    # Product, rotation and conjugate agree with rotation matrices.
    np.testing.assert_allclose(_rot_matrix(ls.quat_multiply(q, r)), _rot_matrix(q) @ _rot_matrix(r), atol=1e-12)
    np.testing.assert_allclose(ls.quat_rotate(q, v), np.einsum("nij,nj->ni", _rot_matrix(q), v), atol=1e-12)
    np.testing.assert_allclose(ls.quat_rotate(ls.quat_conjugate(q), ls.quat_rotate(q, v)), v, atol=1e-12)
    # Matrix -> quaternion, all four branches of the DirectXMath scheme.
    back = ls.quat_from_mat3(*(_rot_matrix(q)[..., j] for j in range(3)))
    assert np.all(_qclose(back, q, 1e-12))
    for axis in np.eye(3):
        for angle in (0.0, 1.0, 3.0, math.pi):
            qa = ls.quat_from_axis_angle(axis, angle)
            m = _rot_matrix(qa[None])[0]
            got = ls.quat_from_mat3(m[:, 0], m[:, 1], m[:, 2])
            assert abs(abs(float(ls.quat_dot(got, qa))) - 1.0) < 1e-12
            assert abs(ls.twist_angle(qa, axis) - ls.wrap_angle(angle)) < 1e-12
    # Frame to frame maps (a, b) onto (c, d).
    a = _unit(rng, n)
    b = ls.normalize3(ls.perpendicular(_unit(rng, n), a))
    c = _unit(rng, n)
    d = ls.normalize3(ls.perpendicular(_unit(rng, n), c))
    f = ls.frame_to_frame(a, b, c, d)
    np.testing.assert_allclose(ls.quat_rotate(f, a), c, atol=1e-12)
    np.testing.assert_allclose(ls.quat_rotate(f, b), d, atol=1e-12)
    # Shortest arc, including the parallel and antiparallel cases.
    s = ls.quat_from_rotation_arc(a, c)
    np.testing.assert_allclose(ls.quat_rotate(s, a), c, atol=1e-12)
    assert np.allclose(ls.quat_dot(ls.quat_from_rotation_arc(a, a), [0, 0, 0, 1]), 1.0)
    # Antiparallel: a half turn (glam's branch, taken when a.b < -(1 - 2 eps); exactly unit
    # vectors here, as glam needs there).
    exact = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.6, 0.8, 0.0], [0.0, 0.6, -0.8]])
    anti = ls.quat_from_rotation_arc(exact, -exact)
    np.testing.assert_allclose(ls.quat_rotate(anti, exact), -exact, atol=1e-12)
    o = ls.any_orthonormal_vector(a)
    np.testing.assert_allclose(ls.dot3(o, a), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(o, axis=1), 1.0, atol=1e-12)
    # Axis-angle, canonical form, wrap.
    qa = ls.quat_from_axis_angle(a, rng.uniform(-7, 7, n))
    assert np.allclose(np.linalg.norm(qa, axis=1), 1.0)
    assert np.all(ls.canonical(-qa)[:, 3] >= 0.0)
    w = ls.wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 7.0, -7.0, 1e6, -1e6, 0.0]))
    assert np.all((w > -math.pi) & (w <= math.pi))
    assert w[0] == math.pi and w[1] == math.pi
    x = np.array([7.0, -7.0, 1e6, -1e6])
    k = (x - ls.wrap_angle(x)) / (2 * math.pi)
    assert np.allclose(k, np.round(k), atol=1e-9)
