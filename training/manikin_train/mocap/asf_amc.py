"""Acclaim ASF/AMC reader (the CMU Graphics Lab Motion Capture Database's original format).

`read_asf` parses the skeleton (.asf); `read_amc` parses a motion (.amc) against it and returns a
`Motion`. The CMU conventions, as in CMU's own viewer code and its common ports:

- `:units`: `mass`, `length` (a scale: file lengths are in inches times `length`, so a file
  length of x is x / length inches and `unit_to_metres = 0.0254 / length`; CMU files say
  `length 0.45`) and `angle` (`deg` or `rad`). An AMC's `:DEGREES` / `:RADIANS` line overrides
  the angle unit for its frame values.
- Rotation order strings and dof lists are applied left to right about the fixed axes, i.e.
  `XYZ` means `Rz @ Ry @ Rx` (extrinsic; the reverse of BVH's intrinsic reading). `axis a b c
  XYZ` pairs the numbers with the letters in the order written (for `XYZ`: rx ry rz).
- Each bone b has an axis frame `C_b` (from `axis`) and, per frame, `M_b` from its dof values
  in dof-list order; its global rotation is `R_b = R_parent @ C_b @ M_b @ C_b^-1`
  (`R_root = C_root @ M_root @ C_root^-1`, `C_root` from the root's `orientation` in `axis`
  order). `R_b` is the identity in the ASF rest pose: it is world-aligned, and the bone's own
  axis frame in the world is `R_b @ C_b`.
- A bone's end is `end_b = end_parent + R_b @ direction_b * length_b` (the root's "end" is the
  root position). Length dof `l` adds to the length and `tx ty tz` translate the end in the
  bone's axis frame as carried by the parent (`R_parent @ C_b @ t`); CMU files use neither.
- The root position per frame is its `tx ty tz` values (components without a dof keep the
  ASF `position`). Limits, `bodymass` and `cofmass` are ignored.

Joints of the returned Motion are placed BVH-style, at the START of each bone (= the end of
its parent bone) and carry that bone's rotation: joint `lfemur` is the hip, `ltibia` the knee,
`lfoot` the ankle, `ltoes` the ball of the foot, the root joint is named `root`. This is the
layout of the popular CMU-to-BVH conversions (LeftUpLeg = lfemur, ...), makes a joint's
rotation the one that turns the bone leaving it (as in BVH and SMPL), and keeps the Skeleton
offsets meaningful (offset of joint b = rest vector of its parent bone). With `end_sites=True`
the ends of leaf bones (head top, toe tips, finger tips, thumbs) are kept as `<bone>_end`.

Malformed files raise `AsfAmcError` (a `ValueError`) naming the line and what was wrong.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .motion import MocapFileError, read_text, Motion, Skeleton
from .euler import extrinsic

__all__ = ["AsfAmcError", "AsfBone", "AsfSkeleton", "CMU_LICENCE", "CMU_FPS", "read_asf", "read_amc"]

#: Terms of the CMU Graphics Lab Motion Capture Database.
CMU_LICENCE = (
    "CMU Graphics Lab Motion Capture Database, mocap.cs.cmu.edu: free for research; "
    "may be included in products, not resold as data"
)
#: CMU's capture rate (not stored in the files).
CMU_FPS = 120.0

_ROT_DOFS = ("rx", "ry", "rz")
_TRANS_DOFS = ("tx", "ty", "tz")
_DOFS = _ROT_DOFS + _TRANS_DOFS + ("l",)


class AsfAmcError(MocapFileError):
    """A malformed ASF or AMC file; the message starts with `<source>:<line>:`."""


@dataclass(frozen=True)
class AsfBone:
    """One `begin ... end` block of `:bonedata`, in the file's units."""

    name: str
    direction: np.ndarray  # (3,) unit vector, world axes of the rest pose
    length: float
    axis: np.ndarray  # (3,) angles as written, paired with axis_order's letters
    axis_order: str  # e.g. "XYZ"
    dof: tuple[str, ...]  # subset of rx ry rz tx ty tz l, in AMC value order
    id: int | None = None
    line: int = 0


@dataclass(frozen=True)
class AsfSkeleton:
    """A parsed .asf: units, root and bones (parents before children; `parents[i]` is the
    index of bone i's parent bone, -1 for the root)."""

    name: str
    mass: float
    length: float  # the `:units length` value
    angle: str  # 'deg' or 'rad'
    root_order: tuple[str, ...]  # e.g. ('tx','ty','tz','rx','ry','rz')
    root_axis: str  # e.g. "XYZ"
    root_position: np.ndarray  # (3,)
    root_orientation: np.ndarray  # (3,) in `angle` units, paired with root_axis's letters
    bones: tuple[AsfBone, ...]
    parents: np.ndarray  # (B,) int
    source: str = ""

    @property
    def unit_to_metres(self) -> float:
        """Metres per file length unit: 0.0254 / `:units length`."""
        return 0.0254 / self.length

    def bone_index(self, name: str) -> int:
        for i, b in enumerate(self.bones):
            if b.name == name:
                return i
        raise KeyError(f"AsfSkeleton: no bone named {name!r} (bones: {', '.join(b.name for b in self.bones)})")

    def children(self, i: int) -> list[int]:
        return [k for k, p in enumerate(self.parents) if p == i]


def _floats(tokens: list[str], count: int, what: str, source: str, line: int) -> np.ndarray:
    if len(tokens) != count:
        raise AsfAmcError(source, line, f"{what} needs {count} numbers, got {len(tokens)}")
    try:
        values = np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise AsfAmcError(source, line, f"{what} needs numbers, got {' '.join(tokens)!r}") from None
    if not np.isfinite(values).all():
        raise AsfAmcError(source, line, f"{what} needs finite numbers, got {' '.join(tokens)!r}")
    return values


def _order(token: str, source: str, line: int, what: str) -> str:
    o = token.upper()
    if len(o) != 3 or sorted(o) != ["X", "Y", "Z"]:
        raise AsfAmcError(source, line, f"{what} rotation order must be a permutation of XYZ, got {token!r}")
    return o


def read_asf(path_or_text: str | os.PathLike) -> AsfSkeleton:
    """Parse an .asf skeleton (a path, or the text itself: a `str` containing a line break)."""
    text, source = read_text(path_or_text, "asf")
    name, mass, length, angle = "", 1.0, 1.0, "deg"
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis = "XYZ"
    root_position = np.zeros(3)
    root_orientation = np.zeros(3)
    bones: list[AsfBone] = []
    edges: list[tuple[str, list[str], int]] = []
    section = None
    bone: dict | None = None
    in_limits = False
    in_hier = False
    saw_bonedata = saw_hierarchy = False

    for n, raw in enumerate(text.split("\n"), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tok = line.split()
        key = tok[0].lower()
        if key.startswith(":"):
            if bone is not None:
                raise AsfAmcError(source, n, f"bone block opened at line {bone['line']} has no 'end' before {tok[0]}")
            if section == "hierarchy" and in_hier:
                raise AsfAmcError(source, n, f"':hierarchy' has no 'end' before {tok[0]}")
            section = key[1:]
            in_limits = False
            if section == "name":
                name = " ".join(tok[1:])
            elif section == "bonedata":
                saw_bonedata = True
            elif section == "hierarchy":
                saw_hierarchy = True
            elif section == "units" and len(tok) > 1:
                raise AsfAmcError(source, n, "':units' entries go on their own lines")
            continue
        if section == "units":
            if key == "mass" and len(tok) == 2:
                mass = float(_floats(tok[1:], 1, "mass", source, n)[0])
            elif key == "length" and len(tok) == 2:
                length = float(_floats(tok[1:], 1, "length", source, n)[0])
                if not length > 0:
                    raise AsfAmcError(source, n, f"':units length' must be positive, got {tok[1]}")
            elif key == "angle" and len(tok) == 2:
                a = tok[1].lower()
                if a not in ("deg", "rad"):
                    raise AsfAmcError(source, n, f"':units angle' must be deg or rad, got {tok[1]!r}")
                angle = a
            else:
                raise AsfAmcError(source, n, f"unknown ':units' entry {line!r} (expected mass, length or angle and one value)")
        elif section == "root":
            if key == "order":
                order = tuple(t.lower() for t in tok[1:])
                bad = [t for t in order if t not in _ROT_DOFS + _TRANS_DOFS]
                if bad or len(set(order)) != len(order):
                    raise AsfAmcError(source, n, f"root order must list distinct TX TY TZ RX RY RZ, got {' '.join(tok[1:])!r}")
                root_order = order
            elif key == "axis":
                if len(tok) != 2:
                    raise AsfAmcError(source, n, "root axis needs one rotation order, e.g. 'axis XYZ'")
                root_axis = _order(tok[1], source, n, "root axis")
            elif key == "position":
                root_position = _floats(tok[1:], 3, "root position", source, n)
            elif key == "orientation":
                root_orientation = _floats(tok[1:], 3, "root orientation", source, n)
            else:
                raise AsfAmcError(source, n, f"unknown ':root' entry {tok[0]!r}")
        elif section == "bonedata":
            if key == "begin":
                if bone is not None:
                    raise AsfAmcError(source, n, f"'begin' inside the bone block opened at line {bone['line']} (missing 'end')")
                bone = {"line": n, "axis": np.zeros(3), "axis_order": "XYZ", "dof": (), "id": None}
                in_limits = False
            elif bone is None:
                raise AsfAmcError(source, n, f"{tok[0]!r} outside a 'begin' ... 'end' bone block")
            elif key == "end":
                for req in ("name", "direction", "length"):
                    if req not in bone:
                        raise AsfAmcError(source, bone["line"], f"bone block has no {req!r}")
                if any(b.name == bone["name"] for b in bones):
                    raise AsfAmcError(source, bone["line"], f"bone {bone['name']!r} defined twice")
                d = bone["direction"]
                norm = float(np.linalg.norm(d))
                bones.append(
                    AsfBone(
                        name=bone["name"],
                        direction=d / norm if norm > 0 else d,
                        length=bone["length"],
                        axis=bone["axis"],
                        axis_order=bone["axis_order"],
                        dof=bone["dof"],
                        id=bone["id"],
                        line=bone["line"],
                    )
                )
                bone = None
            elif key == "id":
                try:
                    bone["id"] = int(tok[1])
                except (IndexError, ValueError):
                    raise AsfAmcError(source, n, f"bone id must be a whole number, got {line!r}") from None
                in_limits = False
            elif key == "name":
                if len(tok) != 2:
                    raise AsfAmcError(source, n, f"bone name must be one word, got {line!r}")
                if tok[1].lower() == "root":
                    raise AsfAmcError(source, n, "'root' is reserved for the root")
                bone["name"] = tok[1]
                in_limits = False
            elif key == "direction":
                bone["direction"] = _floats(tok[1:], 3, "direction", source, n)
                in_limits = False
            elif key == "length":
                bone["length"] = float(_floats(tok[1:], 1, "length", source, n)[0])
                in_limits = False
            elif key == "axis":
                if len(tok) != 5:
                    raise AsfAmcError(source, n, f"axis needs three angles and an order, e.g. 'axis 0 0 20 XYZ', got {line!r}")
                bone["axis"] = _floats(tok[1:4], 3, "axis", source, n)
                bone["axis_order"] = _order(tok[4], source, n, "axis")
                in_limits = False
            elif key == "dof":
                dof = tuple(t.lower() for t in tok[1:])
                bad = [t for t in dof if t not in _DOFS]
                if bad or len(set(dof)) != len(dof):
                    raise AsfAmcError(source, n, f"dof must list distinct rx ry rz tx ty tz l, got {' '.join(tok[1:])!r}")
                bone["dof"] = dof
                in_limits = False
            elif key == "limits":
                in_limits = True
            elif in_limits and line.startswith("("):
                pass
            else:
                in_limits = False  # bodymass, cofmass and other entries: ignored
        elif section == "hierarchy":
            if key == "begin":
                in_hier = True
            elif key == "end":
                in_hier = False
            elif not in_hier:
                raise AsfAmcError(source, n, f"':hierarchy' lines go between 'begin' and 'end', got {tok[0]!r}")
            else:
                edges.append((tok[0], tok[1:], n))
        # :version, :documentation and unknown sections: ignored
    if bone is not None:
        raise AsfAmcError(source, bone["line"], "bone block has no 'end' (file truncated?)")
    if not saw_bonedata:
        raise AsfAmcError(source, None, "no ':bonedata' section")
    if not saw_hierarchy:
        raise AsfAmcError(source, None, "no ':hierarchy' section")
    if in_hier:
        raise AsfAmcError(source, None, "':hierarchy' has no 'end' (file truncated?)")

    by_name = {b.name: b for b in bones}
    children: dict[str, list[str]] = {"root": []}
    parent_of: dict[str, str] = {}
    for parent, kids, n in edges:
        if parent != "root" and parent not in by_name:
            raise AsfAmcError(source, n, f"hierarchy names unknown bone {parent!r}")
        for k in kids:
            if k not in by_name:
                raise AsfAmcError(source, n, f"hierarchy names unknown bone {k!r}")
            if k in parent_of:
                raise AsfAmcError(source, n, f"bone {k!r} has two parents ({parent_of[k]!r} and {parent!r})")
            parent_of[k] = parent
            children.setdefault(parent, []).append(k)
    order: list[str] = []
    index: dict[str, int] = {}
    parents: list[int] = []
    stack = [(k, -1) for k in reversed(children["root"])]
    while stack:
        b, p = stack.pop()
        index[b] = len(order)
        order.append(b)
        parents.append(p)
        stack.extend((k, index[b]) for k in reversed(children.get(b, [])))
    missing = [b.name for b in bones if b.name not in index]
    if missing:
        where = by_name[missing[0]].line
        raise AsfAmcError(source, where, f"bones not reachable from root in ':hierarchy': {', '.join(missing)}")
    return AsfSkeleton(
        name=name,
        mass=mass,
        length=length,
        angle=angle,
        root_order=root_order,
        root_axis=root_axis,
        root_position=root_position,
        root_orientation=root_orientation,
        bones=tuple(by_name[b] for b in order),
        parents=np.array(parents, dtype=np.int64),
        source=source,
    )


def _parse_amc(text: str, source: str, skel: AsfSkeleton) -> tuple[np.ndarray, str | None]:
    """AMC frames into (frames, columns): the root's values in root_order, then each bone's in
    dof order, bones in skeleton order. Returns the angle unit the header declares, if any."""
    cols: dict[str, tuple[int, int, tuple[str, ...]]] = {"root": (0, len(skel.root_order), skel.root_order)}
    c = len(skel.root_order)
    for b in skel.bones:
        cols[b.name] = (c, len(b.dof), b.dof)
        c += len(b.dof)
    ncols = c
    required = [name for name, (_, k, _) in cols.items() if k > 0]
    rows: list[np.ndarray] = []
    seen: set[str] = set()
    frame_line = 0
    frame_no = None
    angle = None

    def close_frame() -> None:
        if frame_no is None:
            return
        lacking = [r for r in required if r not in seen]
        if lacking:
            raise AsfAmcError(source, frame_line, f"frame {frame_no} lacks bones: {', '.join(lacking)}")

    for n, raw in enumerate(text.split("\n"), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            word = line.upper()
            if word.startswith(":DEG"):
                angle = "deg"
            elif word.startswith(":RAD"):
                angle = "rad"
            if rows:
                raise AsfAmcError(source, n, f"header line {line!r} after the first frame")
            continue
        tok = line.split()
        if len(tok) == 1 and tok[0].isdigit():
            close_frame()
            number = int(tok[0])
            if frame_no is not None and number != frame_no + 1:
                raise AsfAmcError(source, n, f"frame {number} follows frame {frame_no}: AMC frames are numbered one after another (a frame missing, repeated or out of order)")
            frame_no = number
            frame_line = n
            rows.append(np.zeros(ncols))
            seen = set()
            continue
        name = tok[0]
        if name not in cols:
            raise AsfAmcError(source, n, f"unknown bone {name!r} (the skeleton {skel.source or 'ASF'} has no such bone)")
        if frame_no is None:
            raise AsfAmcError(source, n, f"bone {name!r} before the first frame number")
        if name in seen:
            raise AsfAmcError(source, n, f"bone {name!r} appears twice in frame {frame_no}")
        start, k, dof = cols[name]
        if len(tok) - 1 != k:
            what = " ".join(dof) if dof else "none"
            raise AsfAmcError(
                source, n, f"bone {name!r} has {k} dof ({what}) in the ASF, but this line has {len(tok) - 1} values"
            )
        try:
            rows[-1][start : start + k] = [float(t) for t in tok[1:]]
        except ValueError:
            raise AsfAmcError(source, n, f"bone {name!r}: values must be numbers, got {' '.join(tok[1:])!r}") from None
        seen.add(name)
    close_frame()
    data = np.stack(rows) if rows else np.zeros((0, ncols))
    return data, angle


def read_amc(
    path_or_text: str | os.PathLike,
    skeleton: AsfSkeleton,
    *,
    fps: float = CMU_FPS,
    end_sites: bool = False,
    up: str = "y",
    licence: str = "",
    labels: dict | None = None,
) -> Motion:
    """Read an .amc motion (a path, or its text) against `skeleton` into a `Motion` (joints at
    bone starts, `root` first; see the module docstring). Positions are in the ASF's length
    unit and `unit_to_metres` is `skeleton.unit_to_metres`."""
    text, source = read_text(path_or_text, "amc")
    data, amc_angle = _parse_amc(text, source, skeleton)
    angle = amc_angle or skeleton.angle
    to_rad = np.pi / 180.0 if angle == "deg" else 1.0
    asf_rad = np.pi / 180.0 if skeleton.angle == "deg" else 1.0
    t = data.shape[0]

    # root
    ro = skeleton.root_order
    root_pos = np.repeat(skeleton.root_position[None, :], t, axis=0)
    for k, d in enumerate(ro):
        if d in _TRANS_DOFS:
            root_pos[:, _TRANS_DOFS.index(d)] = data[:, k]
    rot_idx = [k for k, d in enumerate(ro) if d in _ROT_DOFS]
    m_root = extrinsic([ro[k][1] for k in rot_idx], data[:, rot_idx] * to_rad)
    c_root = extrinsic(skeleton.root_axis.lower(), skeleton.root_orientation * asf_rad)
    r_root = c_root @ m_root @ c_root.T

    nb = len(skeleton.bones)
    rot = np.empty((t, nb + 1, 3, 3))
    start = np.empty((t, nb + 1, 3))  # joint positions: bone starts, root at 0
    end = np.empty((t, nb + 1, 3))
    rot[:, 0] = r_root
    start[:, 0] = root_pos
    end[:, 0] = root_pos
    col = len(ro)
    for i, b in enumerate(skeleton.bones):
        j = i + 1
        pj = skeleton.parents[i] + 1  # 0 = root
        vals = data[:, col : col + len(b.dof)]
        col += len(b.dof)
        rot_k = [k for k, d in enumerate(b.dof) if d in _ROT_DOFS]
        c_b = extrinsic(b.axis_order.lower(), b.axis * asf_rad)
        m_b = extrinsic([b.dof[k][1] for k in rot_k], vals[:, rot_k] * to_rad)
        r_parent = rot[:, pj]
        r_b = r_parent @ (c_b @ m_b @ c_b.T)
        rot[:, j] = r_b
        start[:, j] = end[:, pj]
        length = np.full(t, b.length)
        if "l" in b.dof:
            length = length + vals[:, b.dof.index("l")]
        vec = (r_b @ b.direction) * length[:, None]
        if any(d in _TRANS_DOFS for d in b.dof):
            tr = np.zeros((t, 3))
            for k, d in enumerate(b.dof):
                if d in _TRANS_DOFS:
                    tr[:, _TRANS_DOFS.index(d)] = vals[:, k]
            vec = vec + np.einsum("tij,tj->ti", r_parent @ c_b, tr)
        end[:, j] = start[:, j] + vec

    names = ["root"] + [b.name for b in skeleton.bones]
    parents = [-1] + [int(p) + 1 for p in skeleton.parents]
    offsets = [skeleton.root_position.copy()]
    for p in skeleton.parents:
        offsets.append(np.zeros(3) if p < 0 else skeleton.bones[p].direction * skeleton.bones[p].length)
    positions, rotations = start, rot
    if end_sites:
        leaves = [i for i in range(nb) if not np.any(skeleton.parents == i)]
        taken = set(names)
        extra_names = []
        for i in leaves:
            nm, k = skeleton.bones[i].name + "_end", 2
            while nm in taken:
                nm, k = f"{skeleton.bones[i].name}_end{k}", k + 1
            taken.add(nm)
            extra_names.append(nm)
        names += extra_names
        parents += [i + 1 for i in leaves]
        offsets += [skeleton.bones[i].direction * skeleton.bones[i].length for i in leaves]
        idx = [i + 1 for i in leaves]
        positions = np.concatenate([start, end[:, idx]], axis=1)
        rotations = np.concatenate([rot, rot[:, idx]], axis=1)
    if up not in ("y", "z"):
        raise ValueError(f"read_amc: up must be 'y' or 'z', got {up!r}")
    return Motion(
        skeleton=Skeleton(names=tuple(names), parents=np.array(parents, dtype=np.int64), offsets=np.stack(offsets)),
        fps=float(fps),
        positions=positions,
        rotations=rotations,
        unit_to_metres=skeleton.unit_to_metres,
        up=up,
        source=source,
        licence=licence,
        labels=dict(labels or {}),
    )
