"""The track format: the one file format for "what the trackers saw" (docs/track-format.md).

A track is a JSON object described by `schemas/track.schema.json` (repository root). The
TypeScript reader (`src/tracks/track-format.ts`) applies the same checks in the same order and
words its errors the same way, so both readers reject the same files at the same place; the
shared cases in `tests/fixtures/tracks/` keep them in step.

Validation runs in four steps and stops at the first problem:

1. the value is an object with `"format": "manikin-track"` and a version this reader knows;
2. every number is finite (JSON cannot spell NaN or Infinity, but Python's `json` reads them and
   numpy writes them);
3. the JSON Schema (with the `jsonschema` library); of several violations the first in path
   order is reported;
4. the checks a schema cannot express: array lengths against `frames`, strictly increasing
   times, unit quaternions, a relative `source.file`, `source.frameRange` start before end, an
   attribution for CC BY licences.

Every problem raises `TrackFormatError(path, message)`: `path` is a JSON pointer into the track
(`/head/rotations/68`; "" for the whole document) and the message says what is wrong there.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from decimal import Decimal
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from .body import JOINT_COUNT, JOINT_NAMES, Body, Joint

#: Value of the track's `format` field.
TRACK_FORMAT = "manikin-track"
#: The format version this module reads and writes.
TRACK_VERSION = 1
#: Allowed deviation of a quaternion's length from 1.
QUATERNION_TOLERANCE = 1e-3
#: Environment variable that, when set, names the schema file to use instead of the repository's.
SCHEMA_ENV = "MANIKIN_TRACK_SCHEMA"

HEAD_DEVICES: tuple[str, ...] = ("headset", "mocap-head")
HAND_DEVICES: tuple[str, ...] = ("controller", "hand", "mocap-wrist")
BONE_LENGTH_FIELDS: tuple[str, ...] = ("upperArm", "forearm", "thigh", "shank", "torso")


def _find_schema() -> Path:
    """`schemas/track.schema.json` of the repository this module lives in.

    The package sits at `<repo>/training/manikin_train/`, both in a checkout and in an editable
    install (`pip install -e training`), so the schema is searched for in the folders above this
    file; `$MANIKIN_TRACK_SCHEMA` overrides the search (for a non-editable install).
    """
    override = os.environ.get(SCHEMA_ENV)
    if override:
        return Path(override)
    here = Path(__file__).resolve()
    for folder in here.parents:
        candidate = folder / "schemas" / "track.schema.json"
        if candidate.is_file():
            return candidate
    return here.parents[2] / "schemas" / "track.schema.json"


#: The JSON Schema of the track format.
TRACK_SCHEMA_PATH: Path = _find_schema()

_validator: Any = None


def _schema_validator() -> Any:
    global _validator
    if _validator is None:
        from jsonschema import Draft202012Validator

        if not TRACK_SCHEMA_PATH.is_file():
            raise FileNotFoundError(
                f"track schema not found at {TRACK_SCHEMA_PATH} (install manikin_train in editable "
                f"mode from the repository, or set ${SCHEMA_ENV} to schemas/track.schema.json)"
            )
        schema = json.loads(TRACK_SCHEMA_PATH.read_text(encoding="utf-8"))
        Draft202012Validator.check_schema(schema)
        _validator = _fast_validator_class()(schema)
    return _validator


def _fast_validator_class() -> Any:
    """Draft 2020-12 with a shortcut for the long flat arrays: an `items` of exactly
    {"type": "number"} or {"type": "boolean"} over a list whose elements all have the right
    Python type passes without visiting each element (the result is the same; anything else
    takes the library's own path, so errors are the library's). Cuts a 30 s clip with ground
    truth from seconds to milliseconds."""
    from jsonschema import Draft202012Validator, validators

    items_keyword = Draft202012Validator.VALIDATORS["items"]
    allowed = {"number": {int, float}, "boolean": {bool}}

    def items(validator: Any, subschema: Any, instance: Any, schema: Any) -> Any:
        if (
            isinstance(instance, list)
            and isinstance(subschema, dict)
            and len(subschema) == 1
            and subschema.get("type") in allowed
            and "prefixItems" not in schema
            and set(map(type, instance)) <= allowed[subschema["type"]]
        ):
            return
        yield from items_keyword(validator, subschema, instance, schema)

    return validators.extend(Draft202012Validator, {"items": items})


def load_track_schema() -> dict:
    """The track schema as a dict."""
    return _schema_validator().schema


class TrackFormatError(ValueError):
    """A value is not a valid track: `path` (JSON pointer, "" for the document) says where,
    `message` what is wrong there. `str(error)` is `"<path>: <message>"`."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(f"{path or '(root)'}: {message}")


# --- wording shared with the TypeScript reader ----------------------------------------------


def _js_number(x: Union[int, float]) -> str:
    """A number written as JavaScript's `String(x)` writes it, so messages read the same."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        try:
            x = float(x)
        except OverflowError:
            return "Infinity" if x > 0 else "-Infinity"
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "Infinity" if x > 0 else "-Infinity"
    if x.is_integer() and abs(x) < 1e21:
        return str(int(x))
    r = repr(x)
    if "e" in r:
        mantissa, exp_text = r.split("e")
        exponent = int(exp_text)
        if -7 < exponent < 21:
            return format(Decimal(r), "f")
        return f"{mantissa}e{'+' if exponent > 0 else '-'}{abs(exponent)}"
    return r


def _round6(x: float) -> str:
    """Six significant digits, written as JavaScript writes `Number(x.toPrecision(6))`."""
    return _js_number(float(f"{x:.6g}"))


def _describe(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return _js_number(value)
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
        return text if len(text) <= 60 else text[:56] + '..."'
    if isinstance(value, list):
        return "an array"
    if isinstance(value, tuple):
        return "a tuple (use a list)"
    if isinstance(value, Mapping):
        return "an object"
    return type(value).__name__


_TYPE_NAMES = {
    "number": "a number",
    "integer": "an integer",
    "string": "a string",
    "boolean": "a boolean",
    "array": "an array",
    "object": "an object",
    "null": "null",
}


def _type_text(expected: Union[str, Sequence[str]]) -> str:
    names = [expected] if isinstance(expected, str) else list(expected)
    return " or ".join(_TYPE_NAMES.get(n, n) for n in names)


def _escape(segment: Union[str, int]) -> str:
    return str(segment).replace("~", "~0").replace("/", "~1")


def _pointer(segments: Sequence[Union[str, int]]) -> str:
    return "".join("/" + _escape(s) for s in segments)


_DIGITS = re.compile(r"[0-9]+")


def _sort_key(issue: tuple[list, str]) -> tuple:
    segments, message = issue
    key = []
    for s in segments:
        text = str(s)
        key.append((0, int(text), "") if _DIGITS.fullmatch(text) else (1, 0, text))
    return (tuple(key), message)


# --- step 1: format and version --------------------------------------------------------------


def _check_header(obj: Any) -> None:
    if not isinstance(obj, Mapping):
        raise TrackFormatError("", f"must be an object (a manikin track), got {_describe(obj)}")
    if "format" not in obj:
        raise TrackFormatError("/format", f'is required but missing (a track starts with "format": "{TRACK_FORMAT}")')
    if obj["format"] != TRACK_FORMAT:
        raise TrackFormatError("/format", f'must be "{TRACK_FORMAT}", got {_describe(obj["format"])}')
    if "version" not in obj:
        raise TrackFormatError("/version", "is required but missing")
    version = obj["version"]
    is_number = isinstance(version, (int, float)) and not isinstance(version, bool)
    if is_number and version == TRACK_VERSION:
        return
    if is_number and float(version).is_integer():
        raise TrackFormatError(
            "/version",
            f"unsupported version {_js_number(version)} (this reader knows version {TRACK_VERSION})",
        )
    raise TrackFormatError("/version", f"must be {TRACK_VERSION}, got {_describe(version)}")


# --- step 2: finite numbers ------------------------------------------------------------------


#: Deepest nesting of arrays and objects a track may have (its deepest field is 4 levels down).
MAX_NESTING = 32


def _check_finite(value: Any, segments: list) -> None:
    if isinstance(value, (Mapping, list, tuple)) and len(segments) >= MAX_NESTING:
        raise TrackFormatError(_pointer(segments), f"is nested deeper than {MAX_NESTING} levels (no part of a track is)")
    if isinstance(value, Mapping):
        for key in sorted(value.keys(), key=str):
            _check_finite(value[key], segments + [key])
    elif isinstance(value, (list, tuple)):
        if len(value) > 32 and set(map(type, value)) <= {float, int}:
            try:
                arr = np.asarray(value, dtype=np.float64)
            except OverflowError:
                arr = None
            if arr is not None:
                bad = np.flatnonzero(~np.isfinite(arr))
                if bad.size:
                    i = int(bad[0])
                    raise TrackFormatError(
                        _pointer(segments + [i]), f"must be a finite number, got {_js_number(value[i])}"
                    )
                return
        for i, item in enumerate(value):
            _check_finite(item, segments + [i])
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        if _js_number(value) in ("NaN", "Infinity", "-Infinity"):
            raise TrackFormatError(_pointer(segments), f"must be a finite number, got {_js_number(value)}")


# --- step 3: the schema ----------------------------------------------------------------------


def _schema_issues(error: Any) -> list[tuple[list, str]]:
    """One schema violation as (path segments, message) pairs, worded as the TS reader does."""
    keyword = error.validator
    segments = list(error.absolute_path)
    expected = error.validator_value
    value = error.instance
    if keyword == "required":
        missing = [p for p in expected if isinstance(value, Mapping) and p not in value]
        return [(segments + [p], "is required but missing") for p in missing]
    if keyword == "additionalProperties":
        known = set(error.schema.get("properties", {}))
        extra = [k for k in value if k not in known] if isinstance(value, Mapping) else []
        return [(segments + [k], "is not a property of the track format here") for k in extra]
    if keyword == "type":
        message = f"must be {_type_text(expected)}, got {_describe(value)}"
    elif keyword == "const":
        message = f"must be {json.dumps(expected, ensure_ascii=False)}, got {_describe(value)}"
    elif keyword == "enum":
        options = ", ".join(json.dumps(e, ensure_ascii=False) for e in expected)
        message = f"must be one of {options}, got {_describe(value)}"
    elif keyword in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        op = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<"}[keyword]
        message = f"must be {op} {_js_number(expected)}, got {_describe(value)}"
    elif keyword == "minItems":
        message = f"must have at least {expected} entries, got {len(value)}"
    elif keyword == "maxItems":
        message = f"must have at most {expected} entries, got {len(value)}"
    elif keyword == "minLength":
        message = "must not be empty" if expected == 1 else f"must have at least {expected} characters"
    elif keyword == "pattern":
        message = f"must match the pattern {expected}, got {_describe(value)}"
    else:
        message = f"breaks the schema rule {keyword!r}"
    return [(segments, message)]


def _check_schema(obj: Any) -> None:
    issues: dict[tuple[str, str], tuple[list, str]] = {}
    for error in _schema_validator().iter_errors(obj):
        for segments, message in _schema_issues(error):
            issues.setdefault((_pointer(segments), message), (segments, message))
    if issues:
        segments, message = min(issues.values(), key=_sort_key)
        raise TrackFormatError(_pointer(segments), message)


# --- step 4: what the schema cannot say ------------------------------------------------------


def _check_count(values: Sequence, path: str, frames: int, per_frame: int) -> None:
    if per_frame == 1:
        if len(values) != frames:
            raise TrackFormatError(path, f"has {len(values)} entries, expected one per frame ({frames})")
    elif len(values) != per_frame * frames:
        raise TrackFormatError(
            path,
            f"has {len(values)} numbers, expected {per_frame} per frame x {frames} frames = {per_frame * frames}",
        )


def _check_quaternions(values: Sequence[float], path: str, joints: int = 1) -> None:
    q = np.asarray(values, dtype=np.float64).reshape(-1, 4)
    norms = np.sqrt(np.sum(q * q, axis=1))
    bad = np.flatnonzero(~(np.abs(norms - 1.0) <= QUATERNION_TOLERANCE))
    if not bad.size:
        return
    k = int(bad[0])
    frame, joint = divmod(k, joints)
    where = f"frame {frame}" if joints == 1 else f"frame {frame}, joint {joint} ({JOINT_NAMES[joint]})"
    components = ", ".join(_js_number(values[4 * k + c]) for c in range(4))
    raise TrackFormatError(
        f"{path}/{4 * k}",
        f"{where}: quaternion (x, y, z, w) = ({components}) has length {_round6(float(norms[k]))}, "
        f"not 1 (tolerance {_js_number(QUATERNION_TOLERANCE)})",
    )


def _check_point_track(tracker: Mapping, path: str, frames: int) -> None:
    _check_count(tracker["positions"], f"{path}/positions", frames, 3)
    if "rotations" in tracker:
        _check_count(tracker["rotations"], f"{path}/rotations", frames, 4)
    if "valid" in tracker:
        _check_count(tracker["valid"], f"{path}/valid", frames, 1)
    if "rotations" in tracker:
        _check_quaternions(tracker["rotations"], f"{path}/rotations")


_ABSOLUTE = re.compile(r"^([/\\]|[A-Za-z]:)")


#: Largest |time| (s) of a track's frame: 31 years; beyond it a clock is wrong, and a 30 Hz tick
#: no longer fits in a double.
MAX_TRACK_TIME = 1e9


def _check_semantics(track: Mapping) -> None:
    frames = int(track["frames"])  # an integer by the schema (JSON may spell it 5.0)
    times = track["times"]
    _check_count(times, "/times", frames, 1)
    t = np.asarray(times, dtype=np.float64)
    far = np.flatnonzero(np.abs(t) > MAX_TRACK_TIME)
    bad = np.flatnonzero(~(np.diff(t) > 0))
    # The first problem in frame order; at one frame the bound is checked first.
    if far.size and (not bad.size or far[0] <= bad[0] + 1):
        i = int(far[0])
        raise TrackFormatError(f"/times/{i}", f"frame {i}: time {_js_number(times[i])} s is beyond {_js_number(MAX_TRACK_TIME)} s (times are seconds within 1e9 of zero)")
    if bad.size:
        i = int(bad[0]) + 1
        raise TrackFormatError(
            f"/times/{i}",
            f"frame {i}: time {_js_number(times[i])} s is not after frame {i - 1}'s "
            f"{_js_number(times[i - 1])} s (times must strictly increase)",
        )
    for name in ("head", "left", "right"):
        _check_point_track(track[name], f"/{name}", frames)
    if "feet" in track:
        for side in ("left", "right"):
            _check_point_track(track["feet"][side], f"/feet/{side}", frames)
    if "pelvis" in track:
        _check_point_track(track["pelvis"], "/pelvis", frames)
    if "groundTruth" in track:
        gt = track["groundTruth"]
        # jointNames: fixed by the schema (each entry a const); nothing further to check.
        _check_count(gt["positions"], "/groundTruth/positions", frames, 3 * JOINT_COUNT)
        _check_count(gt["localRotations"], "/groundTruth/localRotations", frames, 4 * JOINT_COUNT)
        if "contacts" in gt:
            for side in ("left", "right"):
                _check_count(gt["contacts"][side], f"/groundTruth/contacts/{side}", frames, 1)
        _check_quaternions(gt["localRotations"], "/groundTruth/localRotations", JOINT_COUNT)
    source = track["source"]
    if "file" in source and _ABSOLUTE.match(source["file"]):
        raise TrackFormatError(
            "/source/file",
            f"must be relative to the data set's root, not an absolute path, got {_describe(source['file'])}",
        )
    if "frameRange" in source:
        start, end = source["frameRange"]
        if not start < end:
            raise TrackFormatError(
                "/source/frameRange",
                f"must be [start, end) with start < end, got [{_js_number(start)}, {_js_number(end)}]",
            )
    licence = track["licence"]
    if licence["id"].upper().startswith("CC-BY") and not licence["attribution"].strip():
        raise TrackFormatError(
            "/licence/attribution",
            f"must not be empty: {licence['id']} requires attribution",
        )


# --- public API ------------------------------------------------------------------------------


def validate_track(obj: Any) -> None:
    """Check that `obj` (parsed JSON: dicts, lists, str, int, float, bool, None) is a valid track.

    Raises `TrackFormatError(path, message)` at the first problem (see the module docstring for
    the order of the checks)."""
    _check_header(obj)
    _check_finite(obj, [])
    _check_schema(obj)
    _check_semantics(obj)


def read_track(path: Union[str, os.PathLike]) -> dict:
    """Read and validate a track file. Raises `TrackFormatError` ("" path) for text that is not
    JSON, with the line, column and offset of the syntax error."""
    text = Path(path).read_text(encoding="utf-8")
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise TrackFormatError(
            "", f"not valid JSON at line {e.lineno}, column {e.colno} (offset {e.pos}): {e.msg}"
        ) from None
    except RecursionError:
        raise TrackFormatError("", f"is nested too deeply to read (no part of a track is deeper than {MAX_NESTING} levels)") from None
    validate_track(obj)
    return obj


def _rounded(value: Any, decimals: int) -> Any:
    if isinstance(value, float):
        return round(value, decimals)
    if isinstance(value, Mapping):
        return {k: _rounded(v, decimals) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v, decimals) for v in value]
    return value


def dumps_track(track: Mapping, *, decimals: Optional[int] = None) -> str:
    """Validate `track` and write it as compact JSON. `decimals` rounds every non-integer number
    to that many decimal places first (6 keeps micrometres and microseconds and a quaternion's
    length within 1e-5); the rounded track is validated, so rounding cannot produce a bad file."""
    if decimals is not None:
        track = _rounded(track, decimals)
    validate_track(track)
    return json.dumps(track, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def write_track(path: Union[str, os.PathLike], track: Mapping, *, decimals: Optional[int] = None) -> None:
    """Validate `track` and write it to `path` as compact UTF-8 JSON (see `dumps_track`)."""
    text = dumps_track(track, decimals=decimals)
    Path(path).write_text(text + "\n", encoding="utf-8")


# --- building tracks from arrays -------------------------------------------------------------

TrackerInput = Union[tuple, Mapping]


def _flat(values: Any, dtype: Any = np.float64) -> list:
    return np.asarray(values, dtype=dtype).reshape(-1).tolist()


def _tracker(value: TrackerInput, what: str, with_rotations: bool) -> dict:
    """(positions (T, 3), rotations (T, 4)[, valid (T,)]) or a mapping with those keys, or (for a
    point track) a bare positions array."""
    if isinstance(value, Mapping):
        parts = dict(value)
    elif isinstance(value, tuple):
        if len(value) not in (2, 3):
            raise ValueError(f"make_track: {what} must be (positions, rotations) or (positions, rotations, valid)")
        parts = {"positions": value[0], "rotations": value[1]}
        if len(value) == 3 and value[2] is not None:
            parts["valid"] = value[2]
    elif not with_rotations:
        parts = {"positions": value}
    else:
        raise ValueError(f"make_track: {what} must be (positions, rotations[, valid]) or a mapping")
    unknown = set(parts) - {"positions", "rotations", "valid"}
    if unknown:
        raise ValueError(f"make_track: {what} has unknown keys {sorted(unknown)}")
    if with_rotations and parts.get("rotations") is None:
        raise ValueError(f"make_track: {what} needs rotations")
    out: dict = {"positions": _flat(parts["positions"])}
    if parts.get("rotations") is not None:
        out["rotations"] = _flat(parts["rotations"])
    if parts.get("valid") is not None:
        out["valid"] = _flat(parts["valid"], bool)
    return out


def body_fields(body: Body) -> dict:
    """The track's `body` object for a `Body`: its standing height, segment lengths (left side),
    rest offsets and the two vertical lengths."""

    def length(j: Joint) -> float:
        x, y, z = body.offsets[j]
        return math.sqrt(x * x + y * y + z * z)

    return {
        "height": body.height(),
        "boneLengths": {
            "upperArm": length(Joint.LEFT_ELBOW),
            "forearm": length(Joint.LEFT_WRIST),
            "thigh": length(Joint.LEFT_KNEE),
            "shank": length(Joint.LEFT_ANKLE),
            "torso": body.torso_length(),
        },
        "offsets": [float(c) for o in body.offsets for c in o],
        "ankleHeight": body.ankle_height,
        "headTop": body.head_top,
    }


def make_track(
    times: Any,
    head: TrackerInput,
    left: TrackerInput,
    right: TrackerInput,
    *,
    body: Union[Body, Mapping],
    source: Union[str, Mapping],
    licence: Union[tuple[str, str], Mapping],
    devices: Sequence[str] = ("headset", "controller", "controller"),
    profiles: Optional[Sequence[Optional[str]]] = None,
    fps: Optional[float] = None,
    feet: Optional[Mapping] = None,
    pelvis: Any = None,
    ground_truth: Optional[Mapping] = None,
    floor_height: float = 0.0,
    labels: Optional[Mapping[str, str]] = None,
) -> dict:
    """Build a validated track from numpy arrays.

    `times` (T,) seconds. `head`, `left`, `right`: `(positions (T, 3), rotations (T, 4))` with
    quaternions (x, y, z, w), optionally a third `valid` (T,) bool, or a mapping with those keys.
    `devices`: (head, left, right) device kinds; `profiles`: their WebXR profile ids (or None).
    `feet`: {"left": ..., "right": ...}, each an ankle positions array (T, 3) or a mapping with
    positions/rotations/valid; `pelvis` likewise. `ground_truth`: {"positions": (T, 22, 3),
    "local_rotations": (T, 22, 4), optionally "contacts": (T, 2) bool (left, right)}; the joint
    names are filled in. `body`: a `Body` (see `body_fields`) or the `body` object itself.
    `source`: a name or {"name", "file", "frameRange"}; `licence`: (id, attribution) or
    {"id", "attribution"}. Raises `TrackFormatError` if the result is not a valid track.
    """
    t = _flat(times)
    if len(devices) != 3:
        raise ValueError("make_track: devices must name the (head, left, right) device kinds")
    track: dict = {"format": TRACK_FORMAT, "version": TRACK_VERSION, "frames": len(t)}
    if fps is not None:
        track["fps"] = float(fps)
    track["times"] = t
    for i, (name, value) in enumerate((("head", head), ("left", left), ("right", right))):
        tracker = {"device": devices[i]}
        if profiles is not None and profiles[i] is not None:
            tracker["profile"] = profiles[i]
        tracker.update(_tracker(value, name, with_rotations=True))
        track[name] = tracker
    if feet is not None:
        track["feet"] = {side: _tracker(feet[side], f"feet[{side!r}]", with_rotations=False) for side in ("left", "right")}
    if pelvis is not None:
        track["pelvis"] = _tracker(pelvis, "pelvis", with_rotations=False)
    if ground_truth is not None:
        gt: dict = {
            "jointNames": list(JOINT_NAMES),
            "positions": _flat(ground_truth["positions"]),
            "localRotations": _flat(ground_truth["local_rotations"]),
        }
        contacts = ground_truth.get("contacts")
        if contacts is not None:
            if isinstance(contacts, Mapping):
                gt["contacts"] = {side: _flat(contacts[side], bool) for side in ("left", "right")}
            else:
                c = np.asarray(contacts, dtype=bool).reshape(-1, 2)
                gt["contacts"] = {"left": c[:, 0].tolist(), "right": c[:, 1].tolist()}
        track["groundTruth"] = gt
    track["body"] = body_fields(body) if isinstance(body, Body) else json.loads(json.dumps(body))
    track["floorHeight"] = float(floor_height)
    track["source"] = {"name": source} if isinstance(source, str) else dict(source)
    if isinstance(licence, Mapping):
        track["licence"] = dict(licence)
    else:
        track["licence"] = {"id": licence[0], "attribution": licence[1]}
    if labels is not None:
        track["labels"] = dict(labels)
    validate_track(track)
    return track


def tracker_arrays(tracker: Mapping) -> tuple[np.ndarray, Optional[np.ndarray], Optional[np.ndarray]]:
    """A (validated) tracker or point track as arrays: positions (T, 3), rotations (T, 4) or
    None, valid (T,) bool or None."""
    positions = np.asarray(tracker["positions"], dtype=np.float64).reshape(-1, 3)
    rotations = tracker.get("rotations")
    valid = tracker.get("valid")
    return (
        positions,
        None if rotations is None else np.asarray(rotations, dtype=np.float64).reshape(-1, 4),
        None if valid is None else np.asarray(valid, dtype=bool),
    )


def ground_truth_arrays(ground_truth: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """A (validated) `groundTruth` object as arrays: positions (T, 22, 3), local rotations
    (T, 22, 4)."""
    positions = np.asarray(ground_truth["positions"], dtype=np.float64).reshape(-1, JOINT_COUNT, 3)
    rotations = np.asarray(ground_truth["localRotations"], dtype=np.float64).reshape(-1, JOINT_COUNT, 4)
    return positions, rotations


__all__ = [
    "BONE_LENGTH_FIELDS",
    "HAND_DEVICES",
    "HEAD_DEVICES",
    "QUATERNION_TOLERANCE",
    "SCHEMA_ENV",
    "TRACK_FORMAT",
    "TRACK_SCHEMA_PATH",
    "TRACK_VERSION",
    "TrackFormatError",
    "body_fields",
    "dumps_track",
    "ground_truth_arrays",
    "load_track_schema",
    "make_track",
    "read_track",
    "tracker_arrays",
    "validate_track",
]
