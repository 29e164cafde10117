"""The crate binding (`manikin_train.crate_solver`: wasm-ik built natively, through ctypes)
against the shared vectors `tests/vectors/limb-solver.json` (repository root, written by
`wasm-ik/examples/gen_vectors.rs`) sample by sample, per limb and through the batch call; its
errors; the Python spec constants (`limb_spec.LimbSpec`) against the crate; and properties over
random bodies and poses."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest

from manikin_train import crate_solver as cs
from manikin_train.body import Body
from manikin_train.crate_solver import LimbSolverError
from manikin_train.limb_spec import LimbSpec, limb_spec
from manikin_train.rotations import quat_from_axis_angle, quat_multiply, quat_rotate, wrap_angle

REPO_ROOT = Path(__file__).resolve().parents[2]
VECTORS_PATH = REPO_ROOT / "tests" / "vectors" / "limb-solver.json"
#: What the issue asks of a solver against the vectors.
TOL = 1e-5
#: What the crate gives back of its own vectors (the JSON round trip, the native build against
#: the one that wrote them); a regression guard.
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
    """(..., 18) flat inputs -> the solve's arguments."""
    return x[..., 0:4], x[..., 4:7], x[..., 7:10], x[..., 10:14], x[..., 14], x[..., 15:18]


def _inputs(case: dict) -> np.ndarray:
    return np.array([f["input"] for f in case["frames"]], dtype=np.float64)


def _deviation(pose: dict, at, expected: dict) -> float:
    worst = 0.0
    for key, name in OUTPUT_KEYS.items():
        e = np.atleast_1d(np.array(expected[key], dtype=np.float64))
        a = np.atleast_1d(pose[name][at])
        assert a.shape == e.shape, (key, a.shape, e.shape)
        worst = max(worst, float(np.max(np.abs(a - e))))
    return worst


def _check(pose: dict, at, frame: dict, what: str) -> float:
    dev = _deviation(pose, at, frame["output"])
    assert dev <= TIGHT, f"{what}: deviation {dev}"
    assert int(pose["flags"][at]) == int(frame["output"]["flags"]), f"{what}: flags"
    return dev


def test_the_library_is_built_and_current():
    lib = cs.library()
    assert cs.library_path().exists() and not cs._stale(cs.library_path())
    assert {i: lib.ik_layout(i) for i in cs.LAYOUT} == cs.LAYOUT


def test_a_missing_cargo_is_named_with_the_build_command(monkeypatch):
    monkeypatch.setattr(cs.shutil, "which", lambda _: None)
    with pytest.raises(cs.CrateBuildError, match="cargo build --release --manifest-path wasm-ik/Cargo.toml"):
        cs.build_library()


def test_vector_file_covers_the_cases(vectors):
    cases = vectors["cases"]
    assert len(cases) >= 96
    assert any(c["stateful"] for c in cases) and any(not c["stateful"] for c in cases)
    seen = 0
    for c in cases:
        for f in c["frames"]:
            seen |= int(f["output"]["flags"])
    # Every flag the forward solve can raise appears somewhere.
    for bit in (cs.TARGET_FAR, cs.TARGET_NEAR, cs.BASE_TWIST_LIMIT, cs.END_TWIST_LIMIT, cs.END_SWING_LIMIT, cs.AXIS_FALLBACK, cs.CONTINUITY_BLEND):
        assert seen & bit, bit


def test_every_sample_matches_the_vectors_one_limb_at_a_time(vectors):
    """Each case through the per-limb call (`ik_solve_limb`), a stateful case's frames in order
    with one state; every sample checked."""
    worst, frames = 0.0, 0
    for case in vectors["cases"]:
        state = cs.new_state() if case["stateful"] else None
        pose = cs.solve(LimbSpec.from_flat(case["spec"]), *_split_inputs(_inputs(case)), state=state)
        for i, frame in enumerate(case["frames"]):
            worst = max(worst, _check(pose, i, frame, f"{case['name']} frame {i}"))
            frames += 1
        if state is not None:
            assert state[3] == 1.0
        for at in (0, 4, 8):  # rotations of unit length, w >= 0
            q = np.concatenate([pose["base_rotation"], pose["mid_rotation"], pose["end_rotation"]], axis=1)[:, at : at + 4]
            assert np.all(q[:, 3] >= 0.0) and np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    print(f"\nlimb-solver.json: {frames} frames, max deviation {worst:.3e}")


def _by_body(vectors, stateful: bool) -> dict[int, list[list[dict]]]:
    """Cases per body, per limb (in the file's order)."""
    out: dict[int, list[list[dict]]] = {}
    for case in vectors["cases"]:
        if case["stateful"] == stateful:
            out.setdefault(int(case["name"][len("body")]), [[], [], [], []])[case["limb"]].append(case)
    return out


def test_every_sample_matches_the_vectors_through_the_batch(vectors):
    """A body's four limbs through `ik_solve_batch`: the stateless cases as frames (the crate's
    pair path), the stateful ones as four sequences carried through the frames."""
    for stateful in (False, True):
        for body, limbs in _by_body(vectors, stateful).items():
            specs = cs.body_specs(VECTOR_BODIES[body].offsets)
            for limb, cases in enumerate(limbs):
                assert all(np.allclose(c["spec"], specs[limb], rtol=0, atol=1e-15) for c in cases)
            if stateful:
                assert all(len(c) == 1 for c in limbs)
                x = np.stack([_inputs(c[0]) for c in limbs], axis=1)  # (frames, 4, 18)
                expect = [[c[0]["frames"][t] for c in limbs] for t in range(len(x))]
                state = cs.new_state(4)
            else:
                x = np.stack([np.stack([_inputs(c)[0] for c in cases]) for cases in limbs], axis=1)
                expect = [[cases[t]["frames"][0] for cases in limbs] for t in range(len(x))]
                state = None
            pose = cs.solve_limbs(specs, *_split_inputs(x), state=state)
            assert pose["flags"].shape == (len(x), 4)
            for t, row in enumerate(expect):
                for limb, frame in enumerate(row):
                    _check(pose, (t, limb), frame, f"body{body} limb {limb} frame {t} (stateful {stateful})")
            if state is not None:
                assert np.all(state[:, 3] == 1.0)


def test_the_batch_equals_one_limb_at_a_time():
    """Random bodies and rows: `solve_limbs` gives what `solve` gives limb by limb, stateless and
    with state."""
    rng = np.random.default_rng(8)
    for _ in range(4):
        body = Body.from_height(rng.uniform(1.3, 2.0), forearm=rng.uniform(0.2, 0.35), shank=rng.uniform(0.3, 0.5))
        specs = cs.body_specs(body.offsets)
        t = 50
        args = (_rotation(rng, t * 4).reshape(t, 4, 4), rng.uniform(-1, 1, (t, 4, 3)), rng.uniform(-1, 1, (t, 4, 3)),
                _rotation(rng, t * 4).reshape(t, 4, 4), rng.uniform(-4, 4, (t, 4)), _unit(rng, t * 4).reshape(t, 4, 3) * (rng.uniform(size=(t, 4, 1)) < 0.5))
        for stateful in (False, True):
            batch = cs.solve_limbs(specs, *args, state=cs.new_state(4) if stateful else None)
            for limb in range(4):
                one = cs.solve(specs[limb], *(a[:, limb] for a in args), state=cs.new_state() if stateful else None)
                for key in one:
                    np.testing.assert_allclose(batch[key][:, limb], one[key], rtol=0, atol=1e-12, err_msg=f"{key} limb {limb}")


def test_limb_specs_rebuild_the_vector_specs(vectors):
    for case in vectors["cases"]:
        body = VECTOR_BODIES[int(case["name"][len("body")])]
        spec = limb_spec(body.offsets, case["limb"])
        np.testing.assert_allclose(spec.raw, case["spec"], rtol=0, atol=1e-15, err_msg=case["name"])
    np.testing.assert_allclose(cs.body_specs(Body.default().offsets)[0], vectors["errors"]["spec"], atol=1e-15)
    with pytest.raises(LimbSolverError):
        limb_spec(Body.default().offsets, 4)
    with pytest.raises(LimbSolverError) as info:
        cs.body_specs(np.zeros((21, 3)))
    assert info.value.code == -20
    with pytest.raises(LimbSolverError) as info:
        cs.body_specs(np.zeros((22, 3)))  # zero segments: the crate refuses the body
    assert info.value.code == -20


def test_python_spec_constants_agree_with_the_crate():
    """What LimbSpec derives (the torch twin's constants) against the crate's reach and flexion
    range, on random bodies with and without a tilted hinge."""
    rng = np.random.default_rng(2)
    for spec in _random_specs(rng, 24):
        d0, d1, t0, t1 = cs.reach(spec)
        assert abs(spec.d_min - d0) < 1e-14 and abs(spec.d_max - d1) < 1e-14
        assert abs(spec.theta_lo - t0) < 1e-14 and abs(spec.theta_hi - t1) < 1e-14


def test_vector_error_cases(vectors):
    err = vectors["errors"]
    assert err["cases"]
    for case in err["cases"]:
        spec = [float(v) for v in err["spec"]]
        inp = [float(v) for v in err["input"]]
        target = spec if case["kind"] == "spec" else inp
        for at, value in case["set"]:
            target[at] = _num(value)
        x = np.array([inp])
        with pytest.raises(LimbSolverError) as info:
            cs.solve(spec, *_split_inputs(x))
        e = info.value
        assert isinstance(e, ValueError)
        assert e.code == case["code"] and e.kind == cs.ERROR_NAMES[e.code], (case, e)
        if case["kind"] == "spec":
            with pytest.raises(LimbSolverError):
                LimbSpec.from_flat(spec)
        else:
            assert e.field and e.field in str(e) and e.index == 0
            # The batch names the frame and limb (ik_error_index) and leaves the state alone.
            good = np.array([err["input"]] * 4, dtype=np.float64)
            rows = np.stack([good, good, good])
            rows[1, 2] = inp
            state = cs.new_state(4)
            with pytest.raises(LimbSolverError) as info:
                cs.solve_limbs([err["spec"]] * 4, *_split_inputs(rows), state=state)
            assert (info.value.code, info.value.index, info.value.limb) == (case["code"], 1, 2)
            assert not state.any()
    # The good spec and input solve.
    assert cs.solve(err["spec"], *_split_inputs(np.array([err["input"]])))["flags"].shape == (1,)


SPEC_ERRORS = [
    # (changes, kind)
    ({3: 0.0, 4: 0.0, 5: 0.0}, "EndOffsetZero"),
    ({10: 1e7}, "SpecNotFinite"),
    ({22: math.inf}, "SpecNotFinite"),
    ({6: 1.0, 7: 0.0}, "HingeDegenerate"),  # hinge along the forearm
    ({9: 0.5, 10: 0.4}, "RangeInverted"),
    ({9: -3.5, 10: -3.4}, "RangeInverted"),  # no flexion in it shortens the limb
    ({11: -4.0}, "RangeInverted"),
    ({14: -2.0}, "RangeInverted"),
    ({18: 1.5}, "RangeInverted"),
    ({21: 3.5}, "RangeInverted"),
    ({15: 1.0, 16: 0.0, 17: 0.0}, "SwingAxisInvalid"),
    ({22: 0.0, 23: 0.0, 24: 0.0}, "SwivelReferenceInvalid"),
    ({25: 0.5, 26: 0.0, 27: 0.85}, "SwivelReferenceInvalid"),
    ({28: 0.0}, "SwivelReferenceInvalid"),
]


@pytest.mark.parametrize("changes,kind", SPEC_ERRORS)
def test_spec_errors_carry_the_crate_code(changes, kind):
    spec = cs.body_specs(Body.default().offsets)[0]
    for at, v in changes.items():
        spec[at] = v
    with pytest.raises(LimbSolverError) as info:
        LimbSpec.from_flat(spec)
    assert info.value.kind == kind and info.value.code == cs.ERROR_CODES[kind]
    assert kind in str(info.value)
    with pytest.raises(ValueError):
        LimbSpec.from_flat(spec[:32])
    # A refused spec leaves the one before in use.
    good = limb_spec(Body.default().offsets, 0)
    assert np.isfinite(cs.solve(good, [0, 0, 0, 1], [0, 0, 0], [0.3, 0, 0], [0, 0, 0, 1], 0.0)["swivel"]).all()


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
    spec = limb_spec(Body.default().offsets, 2)
    args = _good_batch()
    bad = args[field].copy()
    if col is None:
        bad[3] = value
    else:
        bad[3, col] = value
    args[field] = bad
    for state in (None, cs.new_state()):
        with pytest.raises(LimbSolverError) as info:
            cs.solve(spec, **args, state=state)
        e = info.value
        assert (e.kind, e.field, e.index) == (kind, field, 3)
        assert e.code == cs.ERROR_CODES[kind] and field in str(e)
        if state is not None:
            assert not state.any(), "a refused call must not touch the state"
    # The first bad row is reported, and in it the first bad field in Rust's order.
    args["base"] = args["base"].copy()
    args["base"][1, 0] = math.nan
    args["parent_rot"] = args["parent_rot"].copy()
    args["parent_rot"][1] = [0.0, 0.0, 0.0, 2.0]
    with pytest.raises(LimbSolverError) as info:
        cs.solve(spec, **args)
    assert (info.value.field, info.value.index) == ("parent_rot", 1)


def test_inverse_and_angle_input_errors():
    spec = limb_spec(Body.default().offsets, 0)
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
            cs.swivel_from_pose(spec, **args)
        assert (info.value.kind, info.value.field) == (kind, field)
    # Without a base rotation none is read.
    cs.swivel_from_pose(spec, q, p, m, e)
    for name in ("base_q", "mid_q", "end_q"):
        args = dict(base_q=q, mid_q=q, end_q=q)
        args[name] = np.array([[0.0, 0.0, math.nan, 1.0]])
        with pytest.raises(LimbSolverError) as info:
            cs.joint_angles(spec, **args)
        assert (info.value.kind, info.value.field, info.value.code) == ("LocalRotationInvalid", name, -19)
    with pytest.raises(ValueError):
        cs.solve(spec, q, p, np.zeros((2, 3)), np.tile(q, (3, 1)), 0.0)  # 2 rows against 3
    with pytest.raises(ValueError):
        cs.solve(spec, q, p, e, q, 0.0, state=np.zeros(3))
    with pytest.raises(ValueError):
        cs.solve_limbs(cs.body_specs(Body.default().offsets), q, p, e, q, 0.0)  # not (frames, 4) rows


def test_concurrent_callers_get_their_own_limb():
    """The crate keeps one store: callers on threads are serialised with their specs in place."""
    off = np.asarray(Body.default().offsets)
    rng = np.random.default_rng(12)
    n = 300
    args = (_rotation(rng, n), rng.uniform(-0.2, 0.2, (n, 3)), rng.uniform(-0.6, 0.6, (n, 3)), _rotation(rng, n), rng.uniform(-3, 3, n))
    specs = [limb_spec(off, limb) for limb in range(4)]
    expect = [cs.solve(s, *args)["end_rotation"] for s in specs]
    got: dict[int, list] = {}

    def run(limb: int) -> None:
        got[limb] = [cs.solve(specs[limb], *args)["end_rotation"] for _ in range(10)]

    threads = [threading.Thread(target=run, args=(limb,)) for limb in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for limb in range(4):
        for r in got[limb]:
            np.testing.assert_array_equal(r, expect[limb])


# ---------------------------------------------------------------------------------------------
# Properties over random bodies and poses (seeded).
# ---------------------------------------------------------------------------------------------


def _unit(rng, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _rotation(rng, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _random_specs(rng, count: int) -> list[LimbSpec]:
    """Random people (height and independent segment lengths), every limb, a third of them with
    the hinge tilted off the anatomical axis by up to 10 degrees (a carrying angle: the crate's
    general path)."""
    out = []
    for i in range(count):
        body = Body.from_height(
            rng.uniform(1.2, 2.1),
            upper_arm=rng.uniform(0.15, 0.5),
            forearm=rng.uniform(0.15, 0.5),
            thigh=rng.uniform(0.2, 0.6),
            shank=rng.uniform(0.2, 0.6),
        )
        flat = cs.body_specs(body.offsets)[i % 4]
        if i % 3 == 2:
            a = flat[6:9].copy()
            axis = np.cross(_unit(rng, 1)[0], a)
            axis /= np.linalg.norm(axis)
            flat[6:9] = quat_rotate(quat_from_axis_angle(axis, rng.uniform(0.02, 0.17)), a)
        out.append(LimbSpec.from_flat(flat))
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
        pose = cs.solve(spec, _rotation(rng, n), base, target, _rotation(rng, n), rng.uniform(-10, 10, n), aim)
        err = np.linalg.norm(pose["end_position"] - target, axis=1)
        assert err.max() < 1e-9, err.max()
        inner = (t > 0.0) & (t < 1.0)
        assert not np.any(pose["flags"][inner] & (cs.TARGET_FAR | cs.TARGET_NEAR))
        seg = np.linalg.norm(pose["mid_position"] - base, axis=1)
        assert np.allclose(seg, spec.l1, atol=1e-12)


def test_outputs_stay_inside_the_ranges():
    rng = np.random.default_rng(7)
    n = 300
    for spec in _random_specs(rng, 24):
        ranges = spec.ranges()
        base = rng.uniform(-1, 1, (n, 3))
        target = base + _unit(rng, n) * rng.uniform(0.0, 1.5, (n, 1))
        aim = _unit(rng, n) * (rng.uniform(size=(n, 1)) < 0.5)
        args = (_rotation(rng, n), base, target, _rotation(rng, n), rng.uniform(-10, 10, n), aim)
        for state in (None, cs.new_state()):
            pose = cs.solve(spec, *args, state=state)
            a = cs.joint_angles(spec, pose["base_rotation"], pose["mid_rotation"], pose["end_rotation"])
            assert np.all(a >= ranges[:, 0] - 1e-9) and np.all(a <= ranges[:, 1] + 1e-9)
            for key in ("base_rotation", "mid_rotation", "end_rotation", "mid_position", "end_position", "swivel"):
                assert np.all(np.isfinite(pose[key]))


def test_pose_to_swivel_to_pose_is_identity():
    """solve -> world positions and base rotation -> swivel_from_pose gives the swivel the solve
    used, and solving with it gives the same rotations back."""
    rng = np.random.default_rng(11)
    n = 300
    for spec in _random_specs(rng, 24):
        d0, d1 = spec.reach()
        parent = _rotation(rng, n)
        base = _unit(rng, n)
        target = base + _unit(rng, n) * rng.uniform(d0 + 0.05 * (d1 - d0), d1 - 1e-3 * (d1 - d0), (n, 1))
        pose = cs.solve(spec, parent, base, target, _rotation(rng, n), rng.uniform(-3, 3, n))
        base_world = quat_multiply(parent, pose["base_rotation"])
        end_world = quat_multiply(quat_multiply(base_world, pose["mid_rotation"]), pose["end_rotation"])
        phi, fl = cs.swivel_from_pose(spec, parent, base, pose["mid_position"], pose["end_position"], base_world)
        assert not (fl & cs.SWIVEL_UNDEFINED).any()
        assert np.max(np.abs(wrap_angle(phi - pose["swivel"]))) < 1e-9
        again = cs.solve(spec, parent, base, pose["end_position"], end_world, phi)
        for key in ("base_rotation", "mid_rotation", "end_rotation"):
            assert np.all(_qclose(again[key], pose[key], 1e-9)), key
        # Bent enough, the positions alone give the same swivel.
        angles = cs.joint_angles(spec, pose["base_rotation"], pose["mid_rotation"], pose["end_rotation"])
        bent = angles[:, 1] - spec.theta_lo > math.radians(30)
        assert bent.any()
        phi_pos, fl_pos = cs.swivel_from_pose(spec, parent, base, pose["mid_position"], pose["end_position"])
        assert not fl_pos[bent].any()
        assert np.max(np.abs(wrap_angle(phi_pos - phi)[bent])) < 1e-9


def test_near_straight_twist_stays_continuous_with_state():
    """A straight arm fed a swivel that jumps like noise: with state, the upper arm's rotation
    follows the previous frame (as the Rust test of the same name)."""
    spec = limb_spec(Body.default().offsets, 0)
    i = np.arange(200)
    a = i * 0.01
    d = np.stack([np.cos(a), np.full_like(a, -0.3), np.sin(a)], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    target = d * spec.d_max * 0.9995
    noise = ((i * 7919) % 13) - 6.0
    ident = np.tile([0.0, 0.0, 0.0, 1.0], (200, 1))
    pose = cs.solve(spec, ident, np.zeros((200, 3)), target, ident, noise, state=cs.new_state())
    q = pose["base_rotation"]
    step = 2.0 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0))
    assert step.max() < 0.05, step.max()
    assert np.all(pose["flags"][1:] & cs.CONTINUITY_BLEND)
    stateless = cs.solve(spec, ident, np.zeros((200, 3)), target, ident, noise)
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
        for state in (None, cs.new_state()):
            pose = cs.solve(spec, _rotation(rng, n), base, target, _rotation(rng, n), phi, aim, state=state)
            for key, v in pose.items():
                assert np.all(np.isfinite(v)), key
            for key in ("base_rotation", "mid_rotation", "end_rotation"):
                assert np.allclose(np.linalg.norm(pose[key], axis=1), 1.0, atol=1e-9)


def test_out_of_reach_points_at_the_target():
    spec = limb_spec(Body.default().offsets, 0)
    ident = [0.0, 0.0, 0.0, 1.0]
    target = np.array([[0.3, 2.0, 1.0], [0.0, 0.0, 0.01]])
    pose = cs.solve(spec, ident, [0.0, 0.0, 0.0], target, ident, 0.0)
    assert pose["flags"][0] & cs.TARGET_FAR and pose["flags"][1] & cs.TARGET_NEAR
    dirs = pose["end_position"] / np.linalg.norm(pose["end_position"], axis=1, keepdims=True)
    assert np.allclose(dirs, target / np.linalg.norm(target, axis=1, keepdims=True), atol=1e-12)
    assert abs(np.linalg.norm(pose["end_position"][0]) - spec.d_max) < 1e-12
