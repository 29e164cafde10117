"""BVH (Biovision Hierarchy) reader: any hierarchy, any channel layout, into a `Motion`.

Why our own parser. The PyPI BVH readers were checked (2026) against the Bandai Namco files
(six channels on every joint, tab-separated header lines) and against the hand-computed poses
of `tests/fixtures/mocap/synthetic_orders.bvh` (ZYX root, YXZ joint, one position channel on
a non-root joint, a joint without channels):

- `bvh` 0.3 (2017, unmaintained): a tokenizer with channel lookups, no forward kinematics.
- `bvhio` 1.5.4 (2025): correct (position channels replace the offset, rotation order from the
  channels, intrinsic; agrees with this module to 2e-6 on the synthetic file and 1e-4 cm on
  Bandai, i.e. float32 through PyGLM), but a Python object per joint per frame: 1.4 ms a
  frame, ~10 min for the 416,845 Bandai frames, and two extra dependencies (PyGLM,
  SpatialTransform). The float32 poses also fail "bone lengths constant to 1e-9".
- `bvhsdk` 0.2.1 (2024): correct in float64 where it loads, but refuses joints with other
  than 3 or 6 channels (NotImplementedError), warns that only ZXY is fully supported, and at
  ~6 ms a frame would take ~45 min for Bandai.
- `pybvh` 0.9.0 (2026): vectorised, but refuses position channels on non-root joints, so no
  Bandai file loads.
- `bvhTools` 1.6.0 (2026): crashes on Bandai's tab after `Frames:` and by design ignores
  position channels below the root (Bandai's moving Hips is a child of `joint_Root`).
- `bvhtoolbox` 0.1.3 (2020): built on `bvh` 0.3, per-joint per-frame transforms3d calls.

This module does one numpy pass per joint over all frames (~11 ms for an average Bandai file,
~35 s for all 3,076 on a 2-core machine) and needs nothing beyond numpy.

Conventions (the de-facto BVH standard):

- Every `ROOT`/`JOINT` becomes a joint, in file order (parents before children).
- `OFFSET` is the joint's position in its parent's frame. Position channels (`Xposition`, ...)
  replace the matching offset component for that frame, on any joint, root included; a joint
  without position channels keeps its offset.
- Rotation channels are degrees, applied in channel order as intrinsic rotations:
  `L = R_c1 @ R_c2 @ R_c3` for channels c1 c2 c3 as written (e.g. `Zrotation Xrotation
  Yrotation` gives `Rz @ Rx @ Ry`). Position and rotation channels may interleave in any
  order; a joint may have any subset (0..3) of each.
- Global pose: `G_j = G_parent @ L_j`, `p_j = p_parent + G_parent @ t_j`.
- `End Site` blocks are dropped by default (they have no channels, and in Bandai's files their
  offsets are all zero). With `end_sites=True` each one is kept as a joint named
  `<parent>_end`, with its parent's rotation.
- `Frame Time` gives fps = 1 / frame time, snapped to the nearest integer when within 0.01 %
  (files print 0.0333333 for 30 fps).
- Units: unless `unit_to_metres` is given, the unit among metres, centimetres, millimetres,
  inches and CMU's 0.45-scaled inches that puts the hips (the first joint with two or more
  child joints, or the root) nearest 0.95 m above the lowest joint, at their highest over the
  clip (`guess_unit_to_metres`).

Malformed files raise `BvhError` (a `ValueError`) naming the line and what was wrong.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np

from .motion import MocapFileError, read_text, Motion, Skeleton
from .euler import intrinsic

__all__ = ["BvhError", "read_bvh", "guess_unit_to_metres", "unit_for_hips_height", "UNIT_CANDIDATES"]

_CHANNEL = re.compile(r"^([xyz])(position|rotation)$", re.IGNORECASE)
_FPS_SNAP = 1e-4


class BvhError(MocapFileError):
    """A malformed BVH file; the message starts with `<source>:<line>:`."""


@dataclass
class _Joint:
    name: str
    parent: int
    offset: np.ndarray
    line: int
    # (kind, axis, column): kind 'p' or 'r', axis 0..2, column in the frame line
    channels: list[tuple[str, int, int]] = field(default_factory=list)
    end_site: bool = False


class _Tokens:
    """Whitespace tokens of the hierarchy with their 1-based line numbers; braces are tokens."""

    def __init__(self, lines: list[str], source: str):
        self.source = source
        self.toks: list[tuple[str, int]] = []
        for n, line in enumerate(lines, start=1):
            for t in line.replace("{", " { ").replace("}", " } ").split():
                self.toks.append((t, n))
        self.line_of_end = self.toks[-1][1] if self.toks else max(len(lines), 1)  # last non-blank line
        self.i = 0

    def error(self, line: int | None, msg: str) -> BvhError:
        return BvhError(self.source, line, msg)

    def peek(self) -> tuple[str, int] | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def next(self, what: str, opened: tuple[str, int] | None = None) -> tuple[str, int]:
        if self.i >= len(self.toks):
            ctx = f" inside {opened[0]} (opened at line {opened[1]})" if opened else ""
            raise self.error(self.line_of_end, f"hierarchy is truncated: expected {what}{ctx}, found the end of the hierarchy")
        t = self.toks[self.i]
        self.i += 1
        return t

    def expect(self, word: str, opened: tuple[str, int] | None = None) -> int:
        t, n = self.next(repr(word), opened)
        if t != word:
            raise self.error(n, f"expected {word!r}, got {t!r}")
        return n

    def rest_of_line(self, line: int) -> list[str]:
        out = []
        while self.i < len(self.toks) and self.toks[self.i][1] == line and self.toks[self.i][0] not in "{}":
            out.append(self.toks[self.i][0])
            self.i += 1
        return out

    def floats(self, count: int, what: str, line: int) -> np.ndarray:
        """`count` numbers on `line` (the line of the keyword `what`)."""
        toks = self.rest_of_line(line)
        if len(toks) != count:
            raise self.error(line, f"{what} needs {count} numbers on its line, got {len(toks)}")
        try:
            return np.array([float(t) for t in toks], dtype=np.float64)
        except ValueError:
            raise self.error(line, f"{what} needs {count} numbers, got {' '.join(toks)!r}") from None


#: Deepest joint nesting a hierarchy may have (the parser recurses once a level).
MAX_DEPTH = 256


def _parse_hierarchy(tk: _Tokens) -> tuple[list[_Joint], int]:
    joints: list[_Joint] = []
    names: dict[str, int] = {}
    ncols = 0

    def parse_block(name: str, parent: int, line: int, end_site: bool, depth: int = 0) -> None:
        nonlocal ncols
        label = ("End Site" if end_site else "JOINT " + name, line)
        if depth > MAX_DEPTH:
            raise tk.error(line, f"the hierarchy is nested deeper than {MAX_DEPTH} joints (a body has about 30 from the root to a fingertip)")
        tk.expect("{", label)
        # OFFSET first (required)
        t, n = tk.next("OFFSET", label)
        if t.upper() != "OFFSET":
            raise tk.error(n, f"expected OFFSET in {label[0]}, got {t!r}")
        offset = tk.floats(3, "OFFSET", n)
        j = _Joint(name, parent, offset, line, end_site=end_site)
        idx = len(joints)
        if not end_site:
            joints.append(j)
        has_channels = False
        while True:
            t, n = tk.next("'}', CHANNELS, JOINT or End Site", label)
            up = t.upper()
            if t == "}":
                if end_site:
                    joints.append(j)
                return
            if end_site:
                raise tk.error(n, f"an End Site holds only OFFSET, got {t!r}")
            if up == "CHANNELS":
                if has_channels:
                    raise tk.error(n, f"second CHANNELS line in JOINT {name}")
                has_channels = True
                c, cn = tk.next("the channel count", label)
                try:
                    count = int(c)
                except ValueError:
                    raise tk.error(cn, f"CHANNELS needs a count, got {c!r}") from None
                if count < 0 or count > 6:
                    raise tk.error(cn, f"CHANNELS count must be 0..6, got {count}")
                seen = set()
                for _ in range(count):
                    ch, chn = tk.next(f"{count} channel names", label)
                    m = _CHANNEL.match(ch)
                    if not m or chn != cn:
                        if chn != cn or ch.upper() in ("JOINT", "END", "}", "{"):
                            raise tk.error(cn, f"CHANNELS {count} but fewer channel names on the line")
                        raise tk.error(chn, f"unknown channel {ch!r} (expected X/Y/Z followed by position or rotation)")
                    key = (m.group(2).lower()[0], "xyz".index(m.group(1).lower()))
                    if key in seen:
                        raise tk.error(chn, f"channel {ch!r} listed twice in JOINT {name}")
                    seen.add(key)
                    j.channels.append((key[0], key[1], ncols))
                    ncols += 1
                nxt = tk.peek()
                if nxt is not None and nxt[1] == cn and _CHANNEL.match(nxt[0]):
                    raise tk.error(cn, f"CHANNELS {count} but more channel names on the line")
            elif up == "JOINT":
                parse_block(new_joint("JOINT", n), idx, n, False, depth + 1)
            elif up == "END":
                s, sn = tk.next("'Site'", label)
                if s.upper() != "SITE":
                    raise tk.error(sn, f"expected 'End Site', got 'End {s}'")
                parse_block(name + "_end", idx, n, True, depth + 1)
            else:
                raise tk.error(n, f"unexpected {t!r} in JOINT {name} (expected CHANNELS, JOINT, End Site or '}}')")

    def new_joint(keyword: str, n: int) -> str:
        """The name after ROOT or JOINT on line n, checked to be present and new."""
        name = " ".join(tk.rest_of_line(n))
        if not name:
            raise tk.error(n, f"{keyword} without a name")
        if name in names:
            raise tk.error(n, f"joint name {name!r} used twice (first at line {joints[names[name]].line})")
        names[name] = len(joints)
        return name

    t = tk.next("HIERARCHY")
    if t[0].upper() != "HIERARCHY":
        raise tk.error(t[1], f"a BVH file starts with HIERARCHY, got {t[0]!r}")
    while True:
        p = tk.peek()
        if p is None:
            break
        t, n = tk.next("ROOT")
        if t.upper() in ("FRAMES:", "FRAMES", "FRAME"):
            raise tk.error(n, f"no MOTION line before {t!r}")
        if t.upper() != "ROOT":
            raise tk.error(n, f"expected ROOT or MOTION after the hierarchy, got {t!r}")
        parse_block(new_joint("ROOT", n), -1, n, False)
    if not joints:
        raise tk.error(tk.line_of_end, "no ROOT in the hierarchy")
    return joints, ncols


def _data_block(text: str, start_line: int, nframes: int, ncols: int, source: str, frames_line: int) -> np.ndarray:
    """Parse the frame lines (text starts at 1-based line `start_line`) into (frames, ncols)."""
    raw = text.encode("utf-8")
    arr = np.frombuffer(raw, dtype=np.uint8)
    newline = arr == 10
    space = newline | (arr == 32) | (arr == 9) | (arr == 13) | (arr == 11) | (arr == 12)
    starts = np.flatnonzero(~space & np.concatenate(([True], space[:-1])))
    nl = np.flatnonzero(newline)
    line_of = np.searchsorted(nl, starts)  # 0-based line within the block of each token
    nlines = len(nl) + 1
    counts = np.bincount(line_of, minlength=nlines)
    filled = np.flatnonzero(counts)
    bad = filled[counts[filled] != ncols]
    if bad.size:
        b = int(bad[0])
        raise BvhError(
            source,
            start_line + b,
            f"frame line has {int(counts[b])} values, expected {ncols} (the channels declared in the hierarchy)",
        )
    if filled.size != nframes:
        where = "the file ends early (truncated?)" if filled.size < nframes else "there are extra lines"
        raise BvhError(source, frames_line, f"'Frames: {nframes}' but the file has {filled.size} frame lines: {where}")
    if ncols == 0:
        return np.zeros((nframes, 0))
    toks = text.split()
    try:
        vals = np.array(toks, dtype=np.float64)
    except ValueError:
        for k, tok in enumerate(toks):
            try:
                float(tok)
            except ValueError:
                raise BvhError(source, start_line + int(line_of[k]), f"{tok!r} is not a number") from None
        raise
    return vals.reshape(nframes, ncols)


def _forward(joints: list[_Joint], data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = data.shape[0]
    rad = np.deg2rad(data)
    gr: list[np.ndarray] = []
    gp: list[np.ndarray] = []
    for j in joints:
        rot_axes = ["xyz"[a] for k, a, _ in j.channels if k == "r"]
        rot_cols = [c for k, _, c in j.channels if k == "r"]
        pos = [(a, c) for k, a, c in j.channels if k == "p"]
        local_r = intrinsic(rot_axes, rad[:, rot_cols]) if rot_axes else None
        if pos:
            tr = np.repeat(j.offset[None, :], t, axis=0)
            for a, c in pos:
                tr[:, a] = data[:, c]
        else:
            tr = None
        if j.parent < 0:
            r = local_r if local_r is not None else np.broadcast_to(np.eye(3), (t, 3, 3))
            p = tr if tr is not None else np.repeat(j.offset[None, :], t, axis=0)
        else:
            pr, pp = gr[j.parent], gp[j.parent]
            r = pr @ local_r if local_r is not None else pr
            if tr is None:
                p = pp + pr @ j.offset
            else:
                p = pp + np.einsum("tij,tj->ti", pr, tr)
        gr.append(r)
        gp.append(p)
    if not joints:
        return np.zeros((t, 0, 3)), np.zeros((t, 0, 3, 3))
    return np.stack(gp, axis=1), np.stack(gr, axis=1)


#: Length units a BVH may be in, metres per unit: metres, centimetres, millimetres, inches and
#: the CMU/Acclaim convention of inches times 0.45 (`:units length 0.45`, kept by CMU's
#: MotionBuilder-friendly BVH conversions).
UNIT_CANDIDATES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu-0.45in": 0.0254 / 0.45}
#: An adult's hips stand about this high (m) when upright: the unit guess aims at it.
TYPICAL_HIPS_HEIGHT = 0.95


def guess_unit_to_metres(positions: np.ndarray, parents: np.ndarray, up: str = "y") -> float:
    """The length unit (metres per unit, one of `UNIT_CANDIDATES`) that makes the hips stand
    nearest `TYPICAL_HIPS_HEIGHT` (by ratio) at their highest over the clip. Hips height is the
    height of the first joint with two or more children (the pelvis branch), or of the root,
    above the lowest joint of the same frame, along the up axis; its highest frame is used so
    that a clip starting crouched or lying down still measures a standing body."""
    parents = np.asarray(parents)
    counts = np.bincount(parents[parents >= 0], minlength=len(parents))
    branching = np.flatnonzero(counts >= 2)
    hips = int(branching[0]) if branching.size else 0
    axis = "xyz".index(up)
    heights = positions[:, hips, axis] - positions[:, :, axis].min(axis=1)
    return unit_for_hips_height(float(np.max(heights)) if heights.size else 0.0)


def unit_for_hips_height(height: float) -> float:
    """The unit of `UNIT_CANDIDATES` that makes hips standing `height` file units high (at their
    highest over a clip) nearest `TYPICAL_HIPS_HEIGHT`, by ratio; metres for no height."""
    if not (height > 0 and np.isfinite(height)):
        return 1.0
    return min(UNIT_CANDIDATES.values(), key=lambda u: abs(np.log(height * u / TYPICAL_HIPS_HEIGHT)))


def _snap_fps(frame_time: float) -> float:
    fps = 1.0 / frame_time
    r = round(fps)
    return float(r) if r > 0 and abs(fps - r) <= _FPS_SNAP * fps else fps


def read_bvh(
    path_or_text: str | os.PathLike,
    *,
    unit_to_metres: float | None = None,
    end_sites: bool = False,
    up: str = "y",
    licence: str = "",
    labels: dict | None = None,
) -> Motion:
    """Read a BVH file (a path, or the text itself: a `str` containing a line break) into a
    `Motion` with global positions and rotations in the file's axes and units.

    `unit_to_metres` overrides the unit guess; `end_sites=True` keeps End Sites as
    `<parent>_end` joints; `up` is recorded in the Motion (BVH is y-up by convention) and used
    by the unit guess. See the module docstring for the conventions."""
    text, source = read_text(path_or_text, "bvh")
    lines = text.split("\n")
    motion_at = None
    for n, line in enumerate(lines):
        s = line.strip()
        if s.upper() == "MOTION" or s.upper().startswith("MOTION "):
            motion_at = n
            break
    header = lines[:motion_at] if motion_at is not None else lines
    tk = _Tokens(header, source)
    joints, ncols = _parse_hierarchy(tk)
    if motion_at is None:
        raise BvhError(source, len(lines), "no MOTION section after the hierarchy")
    # Frames: and Frame Time: lines
    k = motion_at + 1

    def next_nonblank(k: int) -> int:
        while k < len(lines) and not lines[k].strip():
            k += 1
        if k >= len(lines):
            raise BvhError(source, len(lines), "MOTION section ends before 'Frames:' and 'Frame Time:'")
        return k

    k = next_nonblank(k)
    m = re.match(r"^\s*Frames\s*:\s*(\S+)\s*$", lines[k], re.IGNORECASE)
    if not m:
        raise BvhError(source, k + 1, f"expected 'Frames: <count>', got {lines[k].strip()!r}")
    try:
        nframes = int(m.group(1))
        if nframes < 0:
            raise ValueError
    except ValueError:
        raise BvhError(source, k + 1, f"frame count must be a whole number >= 0, got {m.group(1)!r}") from None
    frames_line = k + 1
    k = next_nonblank(k + 1)
    m = re.match(r"^\s*Frame\s+Time\s*:\s*(\S+)\s*$", lines[k], re.IGNORECASE)
    if not m:
        raise BvhError(source, k + 1, f"expected 'Frame Time: <seconds>', got {lines[k].strip()!r}")
    try:
        frame_time = float(m.group(1))
    except ValueError:
        frame_time = float("nan")
    if not (frame_time > 0 and np.isfinite(frame_time)):
        raise BvhError(source, k + 1, f"frame time must be a positive number of seconds, got {m.group(1)!r}")
    data_start = k + 1  # 0-based index of the first data line
    offset = sum(len(line) + 1 for line in lines[:data_start])
    data = _data_block(text[offset:], data_start + 1, nframes, ncols, source, frames_line)

    if not end_sites:
        keep = [i for i, j in enumerate(joints) if not j.end_site]
        if len(keep) != len(joints):
            remap = {old: new for new, old in enumerate(keep)}
            joints = [joints[i] for i in keep]
            for j in joints:
                j.parent = remap[j.parent] if j.parent >= 0 else -1
    else:
        taken = {j.name for j in joints if not j.end_site}
        for j in joints:
            if j.end_site:
                base, name, n = j.name, j.name, 2
                while name in taken:
                    name, n = f"{base}{n}", n + 1
                j.name = name
                taken.add(name)

    positions, rotations = _forward(joints, data)
    parents = np.array([j.parent for j in joints], dtype=np.int64)
    if up not in ("y", "z"):
        raise ValueError(f"read_bvh: up must be 'y' or 'z', got {up!r}")
    if unit_to_metres is None:
        probe = positions if nframes > 0 else _forward(joints, np.zeros((1, ncols)))[0]
        unit_to_metres = guess_unit_to_metres(probe, parents, up)
    elif not (unit_to_metres > 0 and np.isfinite(unit_to_metres)):
        raise ValueError(f"read_bvh: unit_to_metres must be positive, got {unit_to_metres}")
    skeleton = Skeleton(
        names=tuple(j.name for j in joints),
        parents=parents,
        offsets=np.stack([j.offset for j in joints]) if joints else np.zeros((0, 3)),
    )
    return Motion(
        skeleton=skeleton,
        fps=_snap_fps(frame_time),
        positions=positions,
        rotations=rotations,
        unit_to_metres=float(unit_to_metres),
        up=up,
        source=source,
        licence=licence,
        labels=dict(labels or {}),
    )
