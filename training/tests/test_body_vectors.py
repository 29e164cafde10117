"""The Python body model against the shared vectors `tests/vectors/body.json` (repository root),
written by the Rust reference (`wasm-ik/examples/gen_vectors.rs`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from manikin_train.body import (
    DEFAULT_ANKLE_HEIGHT,
    DEFAULT_HEAD_TOP,
    DEFAULT_OFFSETS,
    JOINT_NAMES,
    LIMB_JOINTS,
    LIMB_NAMES,
    PARENTS,
    ROM,
    SWIVEL_REFERENCES,
    Body,
    BodyError,
    Joint,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
VECTORS_PATH = REPO_ROOT / "tests" / "vectors" / "body.json"
TOL = 1e-12

# Override names in the vectors (Rust/TypeScript spelling) -> keyword arguments of from_height.
OVERRIDE_KWARGS = {
    "upperArm": "upper_arm",
    "forearm": "forearm",
    "thigh": "thigh",
    "shank": "shank",
    "torso": "torso",
}


def _num(v):
    """JSON cannot hold NaN or infinities; the vectors spell them as strings."""
    if isinstance(v, str):
        return {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}[v]
    return v


def _kwargs(overrides: dict) -> dict:
    return {OVERRIDE_KWARGS[k]: _num(v) for k, v in overrides.items() if v is not None}


def _assert_offsets(actual, expected) -> None:
    assert len(actual) == len(expected) == 22
    for j, (a, e) in enumerate(zip(actual, expected)):
        assert len(a) == len(e) == 3
        for c in range(3):
            assert abs(a[c] - e[c]) <= TOL, f"{JOINT_NAMES[j]}[{c}]: {a[c]} != {e[c]}"


@pytest.fixture(scope="module")
def vectors() -> dict:
    with VECTORS_PATH.open(encoding="utf-8") as f:
        return json.load(f)


def test_joint_names_and_parents(vectors):
    assert list(JOINT_NAMES) == [j["name"] for j in vectors["joints"]]
    assert list(PARENTS) == [j["parent"] for j in vectors["joints"]]
    assert [m.name.lower() for m in Joint] == list(JOINT_NAMES)
    assert [int(m) for m in Joint] == list(range(22))


def test_limbs(vectors):
    assert list(LIMB_NAMES) == [l["name"] for l in vectors["limbs"]]
    assert [list(j) for j in LIMB_JOINTS] == [l["joints"] for l in vectors["limbs"]]


def test_default_body(vectors):
    d = vectors["default"]
    body = Body.default()
    _assert_offsets(DEFAULT_OFFSETS, d["offsets"])
    _assert_offsets(body.offsets, d["offsets"])
    assert abs(DEFAULT_ANKLE_HEIGHT - d["ankleHeight"]) <= TOL
    assert abs(DEFAULT_HEAD_TOP - d["headTop"]) <= TOL
    assert abs(body.ankle_height - d["ankleHeight"]) <= TOL
    assert abs(body.head_top - d["headTop"]) <= TOL
    assert abs(body.height() - d["height"]) <= TOL


def test_rom(vectors):
    assert len(ROM) == len(vectors["rom"]) == 22
    for j, (r, e) in enumerate(zip(ROM, vectors["rom"])):
        name = JOINT_NAMES[j]
        assert r.kind == e["kind"], name
        assert list(r.twist_axis) == e["twistAxis"], name
        assert list(r.twist) == e["twist"], name
        assert list(r.swing_axis) == e["swingAxis"], name
        assert list(r.swing1) == e["swing1"], name
        assert list(r.swing2) == e["swing2"], name
        assert list(r.hinge_axis) == e["hingeAxis"], name
        assert list(r.hinge) == e["hinge"], name
        assert r.enforced is e["enforced"], name
        assert list(r.twist_reference) == e["twistReference"], name


def test_swivel_references(vectors):
    assert len(SWIVEL_REFERENCES) == len(vectors["swivelReferences"]) == 4
    for r, e in zip(SWIVEL_REFERENCES, vectors["swivelReferences"]):
        assert list(r.n0) == e["n0"]
        assert list(r.t0) == e["t0"]
        assert r.sign == e["sign"]


def test_bodies(vectors):
    assert vectors["bodies"], "no body cases in the vectors"
    for case in vectors["bodies"]:
        body = Body.from_height(case["height"], **_kwargs(case["overrides"]))
        _assert_offsets(body.offsets, case["offsets"])
        assert abs(body.ankle_height - case["ankleHeight"]) <= TOL
        assert abs(body.head_top - case["headTop"]) <= TOL
        assert abs(body.height() - case["standingHeight"]) <= TOL


def test_errors(vectors):
    assert vectors["errors"], "no error cases in the vectors"
    for case in vectors["errors"]:
        with pytest.raises(BodyError) as info:
            Body.from_height(_num(case["height"]), **_kwargs(case["overrides"]))
        assert info.value.field == case["field"], case


# Direct unit tests, independent of the vector file.


def test_parents_come_before_children():
    assert PARENTS[0] == -1
    for j, p in enumerate(PARENTS[1:], start=1):
        assert 0 <= p < j


def test_default_height_matches_the_rig():
    assert abs(Body.default().height() - 1.6715) < 1e-9


def test_from_height_scales_uniformly_without_overrides():
    body = Body.from_height(1.85)
    assert abs(body.height() - 1.85) < 1e-12


def test_segment_overrides_set_both_sides():
    body = Body.from_height(1.7, upper_arm=0.31, shank=0.42, torso=0.55)
    for j in (Joint.LEFT_ELBOW, Joint.RIGHT_ELBOW):
        assert abs(math.dist(body.offsets[j], (0.0, 0.0, 0.0)) - 0.31) < 1e-12
    for j in (Joint.LEFT_ANKLE, Joint.RIGHT_ANKLE):
        assert abs(math.dist(body.offsets[j], (0.0, 0.0, 0.0)) - 0.42) < 1e-12
    assert abs(body.torso_length() - 0.55) < 1e-12


def test_bad_lengths_are_rejected_by_name():
    with pytest.raises(BodyError) as info:
        Body.from_height(math.nan)
    assert info.value.field == "height"
    with pytest.raises(BodyError) as info:
        Body.from_height(1.7, forearm=0.0)
    assert info.value.field == "forearm"
    assert str(info.value) == (
        "Body.from_height: forearm must be a finite positive length in metres, got 0.0"
    )
    assert isinstance(info.value, ValueError)
    for bad in ("1.7", None, True, [1.7]):
        with pytest.raises(BodyError) as info:
            Body.from_height(bad)  # type: ignore[arg-type]
        assert info.value.field == "height"
    with pytest.raises(BodyError) as info:
        Body.from_height(1.7, torso="0.5")  # type: ignore[arg-type]
    assert info.value.field == "torso"


def test_body_is_frozen():
    body = Body.default()
    with pytest.raises(AttributeError):
        body.head_top = 0.2  # type: ignore[misc]
