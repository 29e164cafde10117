"""Motion-capture import: BVH and CMU ASF/AMC files into one `Motion` structure, and joint maps
from a source skeleton to the 22 SMPL body joints."""

from .asf_amc import CMU_FPS, CMU_LICENCE, AsfAmcError, AsfBone, AsfSkeleton, read_amc, read_asf
from .bvh import BvhError, read_bvh
from .joint_maps import PRESETS, Between, JointMap, JointMapError, apply_joint_map, load_joint_map
from .motion import Motion, Skeleton

__all__ = [
    "AsfAmcError",
    "AsfBone",
    "AsfSkeleton",
    "Between",
    "BvhError",
    "CMU_FPS",
    "CMU_LICENCE",
    "JointMap",
    "JointMapError",
    "Motion",
    "PRESETS",
    "Skeleton",
    "apply_joint_map",
    "load_joint_map",
    "read_amc",
    "read_asf",
    "read_bvh",
]
