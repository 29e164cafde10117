"""The limb solver for Python: the Rust crate `wasm-ik` itself, built as a native shared library
and called through ctypes (the plain `extern "C"` functions of `wasm-ik/src/ffi.rs`, the flat
layouts of docs/solver-abi.md), so data correction, the heuristic and eval run the solver the
browser runs. The differentiable torch twin (`torch_kinematics`) is checked against the same
crate through the shared vectors.

The library (`wasm-ik/target/release/libwasm_ik.so`, `.dylib` on macOS) is built on first use
with `cargo build --release --manifest-path wasm-ik/Cargo.toml` when it is missing or older than
a file of `wasm-ik/src` or `wasm-ik/Cargo.toml`.

Arrays: quaternions (..., 4) in (x, y, z, w) order, vectors (..., 3), angles in radians. Per-limb
calls (`solve`, `swivel_from_pose`, `joint_angles`) take N rows of one limb, a single row
broadcasting to N. `solve_limbs` takes frames x 4 limbs (left arm, right arm, left leg, right leg)
and solves them in one `ik_solve_batch` call (the crate's two-lane pair path where it applies).
Results are dicts of arrays: base_rotation, mid_rotation, end_rotation (local, w >= 0),
mid_position, end_position (world), swivel (the one used), flags (int64 bits below).

A spec or input the crate refuses raises `LimbSolverError` (a ValueError) with the crate's
negative code, its name, the argument at fault where the code names one, and the row (frame, and
limb for a batch) from the call or `ik_error_index`; nothing is written to a state then.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path
from typing import Optional

import numpy as np

from .abi import BODY_INPUT, BODY_OUTPUT, ERROR_NAMES, INPUT, JOINTS, OUTPUT, SLOTS, SPEC, STATE, SWIVEL_INPUT_LEN, SolveFlags
from .body import JOINT_COUNT, LIMB_JOINTS, PARENTS

CRATE = Path(__file__).resolve().parents[2] / "wasm-ik"
BUILD_COMMAND = "cargo build --release --manifest-path wasm-ik/Cargo.toml"
LIBRARY_FILE = {"darwin": "libwasm_ik.dylib", "win32": "wasm_ik.dll"}.get(sys.platform, "libwasm_ik.so")

# The layouts, flag bits and error codes, generated from the crate (abi.py: `cargo run --example gen_abi`).
SPEC_LEN = SPEC.LEN
INPUT_LEN = INPUT.LEN
OUTPUT_LEN = OUTPUT.LEN
STATE_LEN = STATE.LEN
#: What `ik_layout(i)` must return for the layouts used here (0 spec, 1 input, 2 output, 3 state,
#: 4 body input, 5 body output, 6 joints, 7 slots, 8 swivel input).
LAYOUT = {0: SPEC_LEN, 1: INPUT_LEN, 2: OUTPUT_LEN, 3: STATE_LEN, 4: BODY_INPUT.LEN, 5: BODY_OUTPUT.LEN, 6: JOINTS, 7: SLOTS, 8: SWIVEL_INPUT_LEN}
_BODY_SLOTS = 4  # slots 0-3: the four limbs ik_solve_batch solves
_LIMB_SLOT = 4  # the slot of per-limb calls

TARGET_FAR = SolveFlags.TARGET_FAR
TARGET_NEAR = SolveFlags.TARGET_NEAR
BASE_TWIST_LIMIT = SolveFlags.BASE_TWIST_LIMIT
END_TWIST_LIMIT = SolveFlags.END_TWIST_LIMIT
END_SWING_LIMIT = SolveFlags.END_SWING_LIMIT
AXIS_FALLBACK = SolveFlags.AXIS_FALLBACK
SWIVEL_UNDEFINED = SolveFlags.SWIVEL_UNDEFINED
CONTINUITY_BLEND = SolveFlags.CONTINUITY_BLEND
ERROR_CODES: dict[str, int] = {name: code for code, name in ERROR_NAMES.items()}
#: The argument each input error code names, per call.
_SOLVE_FIELDS = {-10: "parent_rot", -11: "base", -12: "target", -13: "target_rot", -14: "swivel", -15: "aim"}
_SWIVEL_FIELDS = {-10: "parent_rot", -11: "base", -16: "mid", -12: "end", -17: "base_rot"}
_SPEC_FIELDS = {-2: "mid_offset", -3: "end_offset", -4: "hinge_axis", -5: "hinge_axis", -8: "swing_axis"}


class LimbSolverError(ValueError):
    """A spec or input the crate refuses: `code` (negative, as at the boundary), `kind` (the Rust
    `SolveError` name), `field` (the argument at fault, or None where the code names none),
    `index` (the row; for `solve_limbs` the frame, with `limb`)."""

    def __init__(self, code: int, field: Optional[str] = None, index: Optional[int] = None, limb: Optional[int] = None, detail: str = "") -> None:
        self.code = int(code)
        self.kind = ERROR_NAMES.get(self.code, "Unknown")
        self.field, self.index, self.limb = field, index, limb
        where = "".join([f": {field}" if field else "", f" (row {index}" if index is not None else "",
                         f", limb {limb})" if limb is not None else (")" if index is not None else "")])
        super().__init__(f"{self.kind} ({self.code}){where}" + (f": {detail}" if detail else ""))


class CrateBuildError(RuntimeError):
    """The native library is missing or stale and could not be built."""


def library_path() -> Path:
    target = Path(os.environ["CARGO_TARGET_DIR"]).resolve() if os.environ.get("CARGO_TARGET_DIR") else CRATE / "target"
    return target / "release" / LIBRARY_FILE


def _stale(lib: Path) -> bool:
    if not lib.exists():
        return True
    sources = [CRATE / "Cargo.toml", *(CRATE / "src").rglob("*.rs")]
    return lib.stat().st_mtime < max(p.stat().st_mtime for p in sources)


def build_library() -> Path:
    """Run `cargo build --release` on the crate; the library's path."""
    cargo = shutil.which("cargo") or shutil.which(str(Path.home() / ".cargo" / "bin" / "cargo"))
    if cargo is None:
        raise CrateBuildError(f"the limb solver needs the wasm-ik crate built as a native library ({LIBRARY_FILE}): "
                              f"cargo was not found; install Rust (https://rustup.rs) and run `{BUILD_COMMAND}` from the repository root")
    print(f"manikin_train: building the limb solver ({BUILD_COMMAND})", file=sys.stderr)
    done = subprocess.run([cargo, "build", "--release", "--manifest-path", str(CRATE / "Cargo.toml")], capture_output=True, text=True)
    lib = library_path()
    if done.returncode != 0 or not lib.exists():
        tail = "\n".join(done.stderr.strip().splitlines()[-20:])
        raise CrateBuildError(f"`{BUILD_COMMAND}` failed (exit {done.returncode}); the limb solver needs it:\n{tail}")
    return lib


def _load() -> ctypes.CDLL:
    lib_path = library_path()
    if _stale(lib_path):
        lib_path = build_library()
    lib = ctypes.CDLL(str(lib_path))
    u32, i32, ptr = ctypes.c_uint32, ctypes.c_int32, ctypes.c_void_p
    for name, args, res in (
        ("ik_layout", [u32], u32), ("ik_error_index", [], i32), ("ik_set_limb", [u32, ptr], i32), ("ik_get_limb", [u32, ptr], i32),
        ("ik_limb_reach", [u32, ptr], i32), ("ik_set_body", [ptr], i32), ("ik_solve_limb", [u32, ptr, ptr, ptr], i32),
        ("ik_swivel_from_pose", [u32, ptr, ptr], i32), ("ik_solve_batch", [u32, ptr, ptr, ptr], i32), ("ik_joint_angles", [u32, ptr, ptr], i32),
        ("ik_solve_body", [ptr, ptr, ptr], i32),
    ):
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    got = {i: lib.ik_layout(i) for i in LAYOUT}
    if got != LAYOUT:
        raise CrateBuildError(f"{lib_path}: ik_layout gives {got}, this binding expects {LAYOUT} (docs/solver-abi.md)")
    return lib


_lib: Optional[ctypes.CDLL] = None
# The crate keeps its slots in one global store: one caller at a time, and the slots' contents
# remembered (by their spec bytes) so a spec is validated and prepared once, not per call.
_lock = threading.RLock()
_in_slots: list[Optional[bytes]] = [None] * SLOTS


def library() -> ctypes.CDLL:
    global _lib
    with _lock:
        if _lib is None:
            _lib = _load()
        return _lib


def _addr(a: np.ndarray) -> int:
    return a.ctypes.data


def _raw(spec) -> np.ndarray:
    """A flat spec (37,) as a contiguous float64 array, from a LimbSpec (its `raw`) or numbers."""
    try:
        s = np.ascontiguousarray(getattr(spec, "raw", spec), dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise LimbSolverError(-30, "spec", detail=f"not an array of numbers ({e})") from None
    if s.shape != (SPEC_LEN,):
        raise LimbSolverError(-30, "spec", detail=f"must have {SPEC_LEN} numbers, got shape {s.shape}")
    return s


def _put(slot: int, spec) -> None:
    """Spec `spec` into `slot` (validated by the crate), unless it is there already."""
    s = _raw(spec)
    key = s.tobytes()
    if _in_slots[slot] == key:
        return
    _in_slots[slot] = None
    rc = library().ik_set_limb(slot, _addr(s))
    if rc < 0:
        raise LimbSolverError(rc, _SPEC_FIELDS.get(rc, "spec"), detail="the crate refuses this limb spec")
    _in_slots[slot] = key


def check_spec(spec) -> np.ndarray:
    """The flat spec (37,) if the crate accepts it (`ik_set_limb`); else LimbSolverError."""
    with _lock:
        _put(_LIMB_SLOT, spec)
    return _raw(spec).copy()


def _set_body(off: np.ndarray) -> ctypes.CDLL:
    """`ik_set_body` for checked offsets (22, 3), under the caller's lock (slots 0-3 become its limbs)."""
    lib = library()
    _in_slots[:_BODY_SLOTS] = [None] * _BODY_SLOTS
    rc = lib.ik_set_body(_addr(off))
    if rc < 0:
        raise LimbSolverError(rc, "offsets", detail="the crate refuses this body")
    return lib


def body_specs(offsets) -> np.ndarray:
    """The four limb specs (4, 37) of a body of 22 x 3 rest offsets, as the crate builds them
    (`ik_set_body`, then `ik_get_limb`): left arm, right arm, left leg, right leg."""
    try:
        off = np.ascontiguousarray(offsets, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise LimbSolverError(-20, "offsets", detail=f"not an array of numbers ({e})") from None
    if off.shape != (JOINT_COUNT, 3):
        raise LimbSolverError(-20, "offsets", detail=f"must be ({JOINT_COUNT}, 3), got {off.shape}")
    out = np.zeros((_BODY_SLOTS, SPEC_LEN))
    with _lock:
        lib = _set_body(off)
        for slot in range(_BODY_SLOTS):
            rc = lib.ik_get_limb(slot, _addr(out[slot]))
            if rc < 0:
                raise LimbSolverError(rc, "offsets", detail=f"the crate gave no spec for limb {slot}")
            _in_slots[slot] = out[slot].tobytes()
    return out


def reach(spec) -> tuple[float, float, float, float]:
    """(min distance, max distance, min flexion, max flexion) of a limb (`ik_limb_reach`)."""
    out = np.zeros(4)
    with _lock:
        _put(_LIMB_SLOT, spec)
        library().ik_limb_reach(_LIMB_SLOT, _addr(out))
    return tuple(float(x) for x in out)


def _rows(fields: list[tuple[str, object, int]]) -> tuple[tuple[int, ...], list[tuple[str, np.ndarray]]]:
    """Arguments (name, array, trailing length or 0 for a scalar per row) broadcast to one
    leading shape."""
    arrays = []
    for name, a, k in fields:
        try:
            arr = np.asarray(a, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise LimbSolverError(-30, name, detail=f"not an array of numbers ({e})") from None
        if k and (arr.ndim == 0 or arr.shape[-1] != k):
            raise LimbSolverError(-30, name, detail=f"must be (..., {k}), got {arr.shape}")
        arrays.append((name, arr if k else arr[..., None]))
    try:
        lead = np.broadcast_shapes(*(a.shape[:-1] for _, a in arrays))
    except ValueError:
        raise LimbSolverError(-30, ", ".join(n for n, _, _ in fields), detail=f"rows do not broadcast: {[a.shape for _, a in arrays]}") from None
    return lead, arrays


def _pack(lead: tuple[int, ...], arrays: list[tuple[str, np.ndarray]], width: int) -> np.ndarray:
    """The arrays side by side in one contiguous (prod(lead), width) buffer."""
    flat = np.zeros(lead + (width,))
    at = 0
    for _, a in arrays:
        n = a.shape[-1]
        flat[..., at : at + n] = a
        at += n
    return flat.reshape(-1, width)


def _one_limb(lead: tuple[int, ...]) -> None:
    if len(lead) > 1:
        raise LimbSolverError(-30, "rows", detail=f"rows (N, k) of one limb expected, got leading shape {lead}")


def limb_inputs(parent_rot, base, target, target_rot, swivel, aim=None) -> tuple[tuple[int, ...], np.ndarray]:
    """(leading shape, flat inputs (N, 18) in the crate's layout); aim None or zero rows: use
    the target rotation."""
    fields = [("parent_rot", parent_rot, 4), ("base", base, 3), ("target", target, 3), ("target_rot", target_rot, 4), ("swivel", swivel, 0)]
    lead, arrays = _rows(fields + ([("aim", aim, 3)] if aim is not None else []))
    return lead, _pack(lead, arrays, INPUT_LEN)


def pose(out: np.ndarray) -> dict:
    """Flat outputs (..., 20) as a dict of arrays."""
    o = OUTPUT
    return {
        "base_rotation": out[..., o.BASE_ROTATION : o.BASE_ROTATION + 4],
        "mid_rotation": out[..., o.MID_ROTATION : o.MID_ROTATION + 4],
        "end_rotation": out[..., o.END_ROTATION : o.END_ROTATION + 4],
        "mid_position": out[..., o.MID_POSITION : o.MID_POSITION + 3],
        "end_position": out[..., o.END_POSITION : o.END_POSITION + 3],
        "swivel": out[..., o.SWIVEL],
        "flags": out[..., o.FLAGS].astype(np.int64),
    }


def new_state(limbs: Optional[int] = None) -> np.ndarray:
    """An empty solver state: (4,) for one limb's sequence (`solve`), (4, 4) for `solve_limbs`."""
    return np.zeros(STATE_LEN if limbs is None else (limbs, STATE_LEN))


def _check_state(state, shape: tuple[int, ...]) -> np.ndarray:
    if not isinstance(state, np.ndarray) or state.dtype != np.float64 or state.shape != shape or not state.flags.writeable or not state.flags.c_contiguous:
        raise LimbSolverError(-30, "state", detail=f"must be a writeable contiguous float64 array of shape {shape} (see new_state)")
    return state


def solve(spec, parent_rot, base, target, target_rot, swivel, aim=None, state: Optional[np.ndarray] = None) -> dict:
    """N rows of one limb (`ik_solve_limb` per row). Without `state` the rows are independent;
    with one ((4,), from `new_state()`, updated in place) they are one limb's frames in time order,
    each solved with the state the row before left (the continuity rule of a near-straight limb).
    Rows are (N, k) or (k,); results (N, ...)."""
    lead, x = limb_inputs(parent_rot, base, target, target_rot, swivel, aim)
    _one_limb(lead)
    out = np.zeros((len(x), OUTPUT_LEN))
    st = None if state is None else _check_state(state, (STATE_LEN,)).copy()
    with _lock:
        _put(_LIMB_SLOT, spec)
        fn = library().ik_solve_limb
        xa, oa, sa = _addr(x), _addr(out), (0 if st is None else _addr(st))
        for i in range(len(x)):
            rc = fn(_LIMB_SLOT, xa + 8 * INPUT_LEN * i, oa + 8 * OUTPUT_LEN * i, sa)
            if rc < 0:
                raise LimbSolverError(rc, _SOLVE_FIELDS.get(rc), index=i)
    if state is not None:
        state[:] = st
    return pose(out)


def solve_limbs(specs, parent_rot, base, target, target_rot, swivel, aim=None, state: Optional[np.ndarray] = None) -> dict:
    """Frames x the four limbs of `specs` ((4, 37) or four LimbSpecs) in one `ik_solve_batch`
    call: rows (T, 4, k), results (T, 4, ...). With `state` ((4, 4), `new_state(4)`, updated in
    place) each limb is a sequence over the frames in order (the stateful variant); without, the
    crate solves them two limbs at a time where it can (`wasm-ik/src/pair.rs`)."""
    lead, x = limb_inputs(parent_rot, base, target, target_rot, swivel, aim)
    if len(lead) != 2 or lead[1] != 4:
        raise LimbSolverError(-30, "rows", detail=f"(frames, 4) rows expected, got {lead}")
    frames = lead[0]
    out = np.zeros((frames * 4, OUTPUT_LEN))
    st = None if state is None else _check_state(state, (4, STATE_LEN))
    if frames == 0:
        return pose(out.reshape(0, 4, OUTPUT_LEN))
    with _lock:
        for slot in range(_BODY_SLOTS):
            _put(slot, specs[slot])
        lib = library()
        rc = lib.ik_solve_batch(frames, _addr(x), _addr(out), 0 if st is None else _addr(st))
        if rc < 0:
            i = lib.ik_error_index()
            raise LimbSolverError(rc, _SOLVE_FIELDS.get(rc), index=i // 4 if i >= 0 else None, limb=i % 4 if i >= 0 else None)
    return pose(out.reshape(frames, 4, OUTPUT_LEN))


def solve_body(offsets, inputs, state: Optional[np.ndarray] = None) -> np.ndarray:
    """Frames of the whole-body solve (`ik_solve_body`, as the runtime calls it) for the body of
    `offsets` (22, 3): `inputs` (T, BODY_INPUT.LEN) in the crate's body_input layout, solved in
    order with `state` ((4, 4), `new_state(4)`, updated in place; None: stateless); returns the
    outputs (T, BODY_OUTPUT.LEN) in the body_output layout. A bad row raises LimbSolverError with
    its frame (and the joint or limb the crate names)."""
    x = np.ascontiguousarray(inputs, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != BODY_INPUT.LEN:
        raise LimbSolverError(-30, "inputs", detail=f"must be (frames, {BODY_INPUT.LEN}), got {x.shape}")
    off = np.ascontiguousarray(offsets, dtype=np.float64)
    if off.shape != (JOINT_COUNT, 3):
        raise LimbSolverError(-20, "offsets", detail=f"must be ({JOINT_COUNT}, 3), got {off.shape}")
    out = np.zeros((len(x), BODY_OUTPUT.LEN))
    st = None if state is None else _check_state(state, (4, STATE_LEN))
    with _lock:
        lib = _set_body(off)
        fn = lib.ik_solve_body
        xa, oa, sa = _addr(x), _addr(out), (0 if st is None else _addr(st))
        for i in range(len(x)):
            rc = fn(xa + 8 * BODY_INPUT.LEN * i, oa + 8 * BODY_OUTPUT.LEN * i, sa)
            if rc < 0:
                raise LimbSolverError(rc, "inputs", index=i, detail=f"the crate names item {lib.ik_error_index()}")
    return out


def swivel_from_pose(spec, parent_rot, base, mid, end, base_rot=None) -> tuple[np.ndarray, np.ndarray]:
    """The swivel angle of N limb poses (`ik_swivel_from_pose` per row) from world base, mid and
    end positions and, when given, the base joint's world rotation (used near a straight limb,
    where the positions alone do not define the swivel). Returns (swivel (N,), flags (N,))."""
    fields = [("parent_rot", parent_rot, 4), ("base", base, 3), ("mid", mid, 3), ("end", end, 3)]
    given = base_rot is not None
    fields += [("base_rot", base_rot if given else [0.0, 0.0, 0.0, 1.0], 4), ("has_base_rot", 1.0 if given else 0.0, 0)]
    lead, arrays = _rows(fields)
    _one_limb(lead)
    x = _pack(lead, arrays, SWIVEL_INPUT_LEN)
    out = np.zeros((len(x), 2))
    with _lock:
        _put(_LIMB_SLOT, spec)
        fn = library().ik_swivel_from_pose
        xa, oa = _addr(x), _addr(out)
        for i in range(len(x)):
            rc = fn(_LIMB_SLOT, xa + 8 * SWIVEL_INPUT_LEN * i, oa + 16 * i)
            if rc < 0:
                raise LimbSolverError(rc, _SWIVEL_FIELDS.get(rc), index=i)
    return out[:, 0], out[:, 1].astype(np.int64)


def joint_angles(spec, base_q, mid_q, end_q) -> np.ndarray:
    """Degrees of freedom (N, 5) of local limb rotations (`ik_joint_angles` per row): base twist,
    hinge flexion, end twist, swing1, swing2 (radians)."""
    lead, arrays = _rows([("base_q", base_q, 4), ("mid_q", mid_q, 4), ("end_q", end_q, 4)])
    _one_limb(lead)
    x = _pack(lead, arrays, 12)
    out = np.zeros((len(x), 5))
    with _lock:
        _put(_LIMB_SLOT, spec)
        lib = library()
        xa, oa = _addr(x), _addr(out)
        for i in range(len(x)):
            rc = lib.ik_joint_angles(_LIMB_SLOT, xa + 96 * i, oa + 40 * i)
            if rc < 0:
                j = lib.ik_error_index()
                raise LimbSolverError(rc, ("base_q", "mid_q", "end_q")[j] if 0 <= j < 3 else None, index=i)
    return out


#: Per limb: the base, mid and end joints and the base's parent (body.LIMB_JOINTS, PARENTS).
LIMB_BASES = [int(b) for b, _, _ in LIMB_JOINTS]
LIMB_MIDS = [int(m) for _, m, _ in LIMB_JOINTS]
LIMB_ENDS = [int(e) for _, _, e in LIMB_JOINTS]
LIMB_PARENTS = [PARENTS[b] for b in LIMB_BASES]


def set_limb_rotations(local: np.ndarray, solved: dict) -> np.ndarray:
    """Write `solve_limbs` results (T, 4, ...) into local rotations (T, 22, 4), in place."""
    local[:, LIMB_BASES] = solved["base_rotation"]
    local[:, LIMB_MIDS] = solved["mid_rotation"]
    local[:, LIMB_ENDS] = solved["end_rotation"]
    return local


__all__ = [
    "AXIS_FALLBACK", "BASE_TWIST_LIMIT", "CONTINUITY_BLEND", "END_SWING_LIMIT", "END_TWIST_LIMIT", "ERROR_CODES", "ERROR_NAMES",
    "INPUT_LEN", "LIMB_BASES", "LIMB_ENDS", "LIMB_MIDS", "LIMB_PARENTS", "OUTPUT_LEN", "SPEC_LEN", "STATE_LEN", "SWIVEL_UNDEFINED",
    "TARGET_FAR", "TARGET_NEAR", "CrateBuildError", "LimbSolverError", "body_specs", "build_library", "check_spec", "joint_angles",
    "library", "library_path", "limb_inputs", "new_state", "pose", "reach", "set_limb_rotations", "solve", "solve_limbs",
    "swivel_from_pose",
]
