"""What every importer returns: a skeleton and, per frame, each joint's global pose, in the
source's own axes and units (conversion to the canonical frame happens once, in `retarget`)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np


def read_text(path_or_text: str | os.PathLike, what: str) -> tuple[str, str]:
    """(text, source name) of a mocap file: a `str` containing a line break is the text itself,
    anything else a path (UTF-8, else Latin-1)."""
    if isinstance(path_or_text, str) and ("\n" in path_or_text or "\r" in path_or_text):
        return path_or_text, f"<{what} text>"
    path = os.fspath(path_or_text)
    with open(path, "rb") as f:
        raw = f.read()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text, os.path.basename(path)


class MocapFileError(ValueError):
    """A malformed motion-capture file; the message starts with `<source>:<line>:`."""

    def __init__(self, source: str, line: int | None, message: str):
        where = f"{source}:{line}" if line is not None else source
        super().__init__(f"{where}: {message}")
        self.source = source
        self.line = line


@dataclass(frozen=True)
class Skeleton:
    """A source skeleton: joint names, parent indices (-1 for the root; parents before children)
    and rest offsets from the parent, in source units and axes."""

    names: tuple[str, ...]
    parents: np.ndarray  # (J,) int
    offsets: np.ndarray  # (J, 3) float64

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"Skeleton: no joint named {name!r} (joints: {', '.join(self.names)})") from None


@dataclass
class Motion:
    """A clip: `positions[t, j]` is joint j's global position at frame t and `rotations[t, j]` its
    global rotation matrix (joint frame to world), both in the source's axes and units.
    `unit_to_metres` scales source lengths to metres; `up` is the source's up axis ('y' or 'z')."""

    skeleton: Skeleton
    fps: float
    positions: np.ndarray  # (T, J, 3) float64
    rotations: np.ndarray  # (T, J, 3, 3) float64
    unit_to_metres: float
    up: str = "y"
    source: str = ""
    licence: str = ""
    labels: dict = field(default_factory=dict)

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])

    def __post_init__(self) -> None:
        j = len(self.skeleton.names)
        if self.positions.ndim != 3 or self.positions.shape[1:] != (j, 3):
            raise ValueError(f"Motion: positions must be (frames, {j}, 3), got {self.positions.shape}")
        if self.rotations.shape != self.positions.shape[:2] + (3, 3):
            raise ValueError(f"Motion: rotations must be (frames, {j}, 3, 3), got {self.rotations.shape}")
        if not (self.fps > 0 and np.isfinite(self.fps)):
            raise ValueError(f"Motion: fps must be positive, got {self.fps}")
        if self.up not in ("y", "z"):
            raise ValueError(f"Motion: up must be 'y' or 'z', got {self.up!r}")
