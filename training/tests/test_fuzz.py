"""Fuzzing the importers (Hypothesis): track files, BVH, ASF/AMC and joint-map JSON, each input a
real fixture with a few mutations (the TypeScript side, tests/fuzz/, mutates the same way).

Every input must end in a result or the project's typed error with a reason: any other
exception, a run over 1 s (Hypothesis' deadline) or a peak memory 1 GB above the start fails it.
`MANIKIN_FUZZ_EXAMPLES` sets the count per entry point (default 60 here; `npm run fuzz` runs
10,000); `MANIKIN_FUZZ_REPORT` names a JSON file each test adds its count to. Inputs a fuzzer
found are kept in tests/fixtures/fuzz/ (shared with the TypeScript side) and replayed here.
"""

from __future__ import annotations

import atexit
import json
import os
import re
import resource
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from manikin_train.body import BodyError
from manikin_train.calibration import CorrectionError
from manikin_train.dataset import load_clip
from manikin_train.mocap.joint_maps import JointMapError, load_joint_map
from manikin_train.mocap.motion import MocapFileError
from manikin_train.track_format import TrackFormatError, read_track, tracker_arrays

ROOT = Path(__file__).resolve().parents[2]
MOCAP = Path(__file__).resolve().parent / "fixtures" / "mocap"
REGRESSIONS = ROOT / "tests" / "fixtures" / "fuzz"
EXAMPLES = int(os.environ.get("MANIKIN_FUZZ_EXAMPLES", "60"))
MAX_RSS_GROWTH_KB = 1 << 20  # ru_maxrss is in kB on Linux

TYPED = (MocapFileError, JointMapError, TrackFormatError, CorrectionError, BodyError)

# `npm run fuzz` passes its seed, so that one number reproduces a whole run.
_SEED = os.environ.get("MANIKIN_FUZZ_SEED")
seeded = seed(int(_SEED)) if _SEED else (lambda f: f)

_SETTINGS = settings(max_examples=EXAMPLES, deadline=1000, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])


def fuzzed(test):
    """The fuzz settings (count, 1 s deadline) and `npm run fuzz`'s seed on a Hypothesis test."""
    return seeded(_SETTINGS(test))

# --------------------------------------------------------------------------------------------
# Mutations (as tests/fuzz/mutations.ts)

NUMBER_TEXTS = ["0", "-0", "1", "-1", "1e300", "-1e300", "1e-300", "1e308", "1e309", "NaN", "nan", "Infinity", "-inf", "1e9", "-1e9",
                "123456789012345678901234567890", "0x10", "1,5", "", ".", "-", "e5", "1e", "+1", "00"]
WORDS = ["HIERARCHY", "ROOT", "JOINT", "End", "Site", "End Site", "{", "}", "OFFSET", "CHANNELS", "MOTION", "Frames:", "Frame", "Time:", "Frame Time:",
         "Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation", "3", "6", "\t", "\r", "\x00", "\ufeff", "é",
         ":FULLY-SPECIFIED", ":DEGREES", ":RADIANS", "root", "lfemur", "rtibia", ":units", "mass", "length", "angle", ":root", ":bonedata", "begin", "end",
         "id", "name", "direction", "axis", "dof", "rx", "ry", "rz", "tx", "ty", "tz", "limits", "XYZ", "ZYX", "(-inf", "inf)", ":hierarchy"]

number_text = st.one_of(st.sampled_from(NUMBER_TEXTS), st.floats().map(repr), st.integers().map(str))
token = st.one_of(number_text, st.sampled_from(WORDS), st.text(max_size=12))
# Well-formed numbers, extremes included: a file that stays valid but says something absurd.
valid_number_text = st.one_of(st.floats(allow_nan=False, allow_infinity=False).map(repr), st.sampled_from(["0", "-0", "1e300", "-1e300", "1e-300", "360", "-720", "1e6", "90.5"]))

line_edit = st.one_of(
    st.tuples(st.just("delete"), st.integers(0, 10**6), st.integers(1, 5)),
    st.tuples(st.just("repeat"), st.integers(0, 10**6), st.integers(1, 6), st.integers(1, 300)),
    st.tuples(st.just("token"), st.integers(0, 10**6), st.integers(0, 10**6), token),
    st.tuples(st.just("token"), st.integers(0, 10**6), st.integers(0, 10**6), valid_number_text),
    st.tuples(st.just("token"), st.integers(0, 10**6), st.integers(0, 10**6), valid_number_text),
    st.tuples(st.just("insert"), st.integers(0, 10**6), st.lists(token, max_size=8).map(" ".join)),
    st.tuples(st.just("truncate"), st.floats(0, 1)),
)


def edit_lines(text: str, edits) -> str:
    lines = text.split("\n")
    for e in edits:
        n = max(1, len(lines))
        if e[0] == "truncate":
            joined = "\n".join(lines)
            lines = joined[: int(e[1] * len(joined))].split("\n")
            continue
        i = e[1] % n
        if e[0] == "delete":
            del lines[i : i + e[2]]
        elif e[0] == "repeat":
            block = lines[i : i + e[2]]
            lines[i:i] = block * e[3]
        elif e[0] == "insert":
            lines.insert(i, e[2])
        else:
            words = re.split(r"(\s+)", lines[i] if i < len(lines) else "")
            w = (e[2] % ((len(words) + 1) // 2)) * 2 if words else 0
            words[w : w + 1] = [e[3]]
            lines[i : i + 1] = ["".join(words)]
    return "\n".join(lines)


def edited_text(seeds: list[str]):
    return st.tuples(st.sampled_from(seeds), st.lists(line_edit, min_size=1, max_size=6)).map(lambda t: edit_lines(*t))


json_value = st.one_of(
    st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False, allow_infinity=False) | st.integers() | st.text(max_size=8),
                 lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4), max_leaves=8),
    st.sampled_from([1e300, -1e300, 1e308, -0.0, 0, 1e9 + 1, -1e9 - 1, 2.5, 1e6, 0.1, 3, 4, "", "x", "manikin-track", "headset", "controller", None, True, [], {}]),
)

json_edit = st.one_of(
    st.tuples(st.just("replace"), st.integers(0, 10**6), json_value),
    st.tuples(st.just("replace"), st.integers(0, 10**6), json_value),
    st.tuples(st.just("delete"), st.integers(0, 10**6)),
    st.tuples(st.just("grow"), st.integers(0, 10**6), st.integers(1, 50)),
    st.tuples(st.just("shrink"), st.integers(0, 10**6), st.integers(0, 5)),
    st.tuples(st.just("scale"), st.integers(0, 10**6), st.sampled_from([-1, 0, 1e-9, 1e3, 1e9, 1e300])),
    st.tuples(st.just("nest"), st.integers(0, 10**6), st.integers(2, 100_000)),
)

NEST = "\x01nest:"


def _holders(root):
    out = []

    def walk(v):
        if isinstance(v, list):
            for i in ([0, 1, 2, len(v) - 1] if len(v) > 4 else range(len(v))):
                out.append((v, i))
                walk(v[i])
        elif isinstance(v, dict):
            for k in list(v):
                out.append((v, k))
                walk(v[k])

    walk(root)
    return out


def _scaled(v, f):
    if isinstance(v, bool):
        return v
    if isinstance(v, (int, float)):
        return v * f
    if isinstance(v, list):
        return [_scaled(x, f) for x in v]
    return v


def edit_json(seed, edits) -> str:
    doc = json.loads(json.dumps(seed))
    for e in edits:
        hs = _holders(doc)
        if not hs:
            break
        parent, key = hs[e[1] % len(hs)]
        if e[0] == "replace":
            parent[key] = json.loads(json.dumps(e[2]))
        elif e[0] == "delete":
            del parent[key]
        elif e[0] == "grow":
            v = parent[key]
            if isinstance(v, list):
                if len(v) * e[2] <= 20_000:  # a bigger document is slower to read, not a different case
                    parent[key] = v * e[2]
            elif isinstance(parent, list):
                parent[key:key] = [v] * e[2]
        elif e[0] == "shrink":
            if isinstance(parent[key], list):
                parent[key] = parent[key][: e[2]]
        elif e[0] == "scale":
            parent[key] = _scaled(parent[key], e[2])
        else:
            parent[key] = f"{NEST}{e[2]}"
    text = json.dumps(doc)
    return re.sub(r'"\\u0001nest:(\d+)"', lambda m: "[" * int(m.group(1)) + "]" * int(m.group(1)), text)


def edited_json(seeds: list) -> st.SearchStrategy[str]:
    return st.tuples(st.sampled_from(seeds), st.lists(json_edit, min_size=1, max_size=4), st.one_of(st.none(), st.lists(line_edit, max_size=2))).map(
        lambda t: edit_json(t[0], t[1]) if t[2] is None else edit_lines(edit_json(t[0], t[1]).replace(",", ",\n"), t[2]))


# --------------------------------------------------------------------------------------------
# The harness

COUNTS: dict[str, int] = {}
WORK = Path(tempfile.mkdtemp(prefix="manikin-fuzz-"))


def _count(name: str) -> None:
    COUNTS[name] = COUNTS.get(name, 0) + 1


@atexit.register
def _report() -> None:
    report = os.environ.get("MANIKIN_FUZZ_REPORT")
    if report and COUNTS:
        path = Path(report)
        data = json.loads(path.read_text()) if path.exists() else {}
        for k, n in COUNTS.items():
            data[k] = data.get(k, 0) + n
        path.write_text(json.dumps(data, indent=1))
    shutil.rmtree(WORK, ignore_errors=True)


def ends_typed(name: str, fn) -> None:
    """Run `fn`: a result, or a typed error with a message; memory bounded."""
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        fn()
    except TYPED as e:
        assert str(e), f"{type(e).__name__} without a message"
    grew = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grew < MAX_RSS_GROWTH_KB, f"peak memory grew by {grew / 1024:.0f} MB on one input"
    _count(name)


def _short_bvh(path: Path, frames: int = 8) -> str:
    lines = path.read_text().split("\n")
    m = next(i for i, line in enumerate(lines) if line.strip().startswith("Frame Time:"))
    f = next(i for i, line in enumerate(lines) if line.strip().startswith("Frames:"))
    lines[f] = f"Frames: {frames}"
    return "\n".join(lines[: m + 1 + frames]) + "\n"


def _short_amc(path: Path, frames: int = 8) -> str:
    out, seen = [], 0
    for line in path.read_text().split("\n"):
        if line.strip().isdigit():
            seen += 1
            if seen > frames:
                break
        out.append(line)
    return "\n".join(out) + "\n"


BVH_SEEDS = [_short_bvh(MOCAP / n) for n in ("bandai_walk_normal_001_60f.bvh", "cmu_daz_10_04_60f.bvh", "cmu_mb_08_01_60f.bvh", "synthetic_orders.bvh")]
AMC_SEEDS = [(_short_amc(MOCAP / "02_01_60f.amc"), (MOCAP / "02.asf").read_text()), (_short_amc(MOCAP / "HDM_bd_sneak_60f.amc"), (MOCAP / "HDM_bd.asf").read_text(encoding="latin-1"))]
TRACK_SEEDS = [json.loads((ROOT / "tests" / "fixtures" / "tracks" / n).read_text()) for n in ("valid-full.json", "valid-minimal.json", "bandai_walk_normal_001_60f.python.track.json")]
JOINT_MAP_SEEDS = [load_joint_map(n).to_json() for n in ("bandai", "cmu-bvh")]


def _write(folder: str, name: str, text: str) -> Path:
    (WORK / folder).mkdir(exist_ok=True)
    path = WORK / folder / name
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    return path


def _track(path: Path) -> None:
    track = read_track(path)
    for k in ("head", "left", "right"):
        tracker_arrays(track[k])


def _bvh(path: Path) -> None:
    load_clip(path)


# --------------------------------------------------------------------------------------------
# The entry points

@fuzzed
@given(text=edited_json(TRACK_SEEDS))
def test_fuzz_track_reader(text):
    ends_typed("track (read_track, validate_track)", lambda: _track(_write("t", "fuzz.track.json", text)))


@fuzzed
@given(text=edited_text(BVH_SEEDS))
def test_fuzz_bvh_import(text):
    ends_typed("BVH (read_bvh, load_clip)", lambda: _bvh(_write("b", "fuzz.bvh", text)))


@fuzzed
@given(seed=st.sampled_from(AMC_SEEDS), edits=st.lists(line_edit, min_size=1, max_size=6), which=st.sampled_from(["amc", "amc", "asf"]))
def test_fuzz_asf_amc_import(seed, edits, which):
    d = "a"
    amc, asf = seed
    amc_path = _write(d, "fuzz.amc", edit_lines(amc, edits) if which == "amc" else amc)
    asf_path = _write(d, "fuzz.asf", edit_lines(asf, edits) if which == "asf" else asf)
    ends_typed("ASF/AMC (read_asf, read_amc, load_clip)", lambda: load_clip(amc_path, asf=asf_path))


@fuzzed
@given(text=edited_json(JOINT_MAP_SEEDS))
def test_fuzz_joint_map(text):
    d = "j"
    path = _write(d, "map.json", text)
    bvh = _write(d, "clip.bvh", BVH_SEEDS[0])
    ends_typed("joint map JSON (load_joint_map, load_clip)", lambda: (load_joint_map(path), load_clip(bvh, joint_map=str(path))))


# --------------------------------------------------------------------------------------------
# Kept inputs (tests/fixtures/fuzz/, README there): each file by its kind.

def _regressions(suffix: str) -> list[Path]:
    return sorted(REGRESSIONS.glob(f"*{suffix}")) if REGRESSIONS.is_dir() else []


@pytest.mark.parametrize("path", _regressions(".track.json"), ids=lambda p: p.name)
def test_kept_track_inputs(path):
    ends_typed("kept", lambda: _track(path))


@pytest.mark.parametrize("path", _regressions(".bvh"), ids=lambda p: p.name)
def test_kept_bvh_inputs(path):
    ends_typed("kept", lambda: _bvh(path))


@pytest.mark.parametrize("path", _regressions(".amc"), ids=lambda p: p.name)
def test_kept_amc_inputs(path):
    asf = path.with_suffix(".asf")
    ends_typed("kept", lambda: load_clip(path, asf=asf if asf.exists() else MOCAP / "02.asf"))


@pytest.mark.parametrize("path", _regressions(".joint-map.json"), ids=lambda p: p.name)
def test_kept_joint_map_inputs(path):
    ends_typed("kept", lambda: (load_joint_map(path), load_clip(MOCAP / "bandai_walk_normal_001_60f.bvh", joint_map=str(path))))
