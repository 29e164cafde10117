"""Motion-capture import: BVH and CMU ASF/AMC files into one `Motion` structure."""

from .motion import Motion, Skeleton

__all__ = ["Motion", "Skeleton"]
