"""Training examples: what the trackers see and what the network must predict, per frame.

`make_example(clip)` turns one corrected canonical clip (`retarget.CanonicalMotion`, as
`dataset.load_clip` or the cache gives it) into a dict of arrays at the clip's own frame rate.
Every array is float32 except the `contacts` flags (bool). `FEATURE_LAYOUT` is the one place that
names each array, its per-frame shape, dtype and role; the exporter writes it into the ONNX
metadata (`layout_json()`), so training and the browser runtime read the same layout.

Frames: world = the canonical frame (WebXR: right-handed, y up, metres, floor at y = 0).
Quaternions are (x, y, z, w). Nothing here is made head-relative yet: expressing positions
against the head's horizontal position and heading (docs/model.md, Input features) is the model input's
job, done on these world arrays.

The labels are exactly what the analytic solver needs to rebuild the whole body
(`pose_from_labels`): the pelvis' world rotation and position, the local rotations of the
joints the solver does not fix (`TORSO_JOINTS`), and per limb the swivel angle plus the end
target (wrist tracker for arms, ankle target and toe direction for legs). `pose_from_labels`
of a clean example reproduces forward kinematics of the clip (tests/test_examples_augment.py).
"""

from __future__ import annotations

import json

import numpy as np

from .body import JOINT_COUNT, LIMB_JOINTS, LIMB_NAMES, PARENTS, Joint
from .dataset import foot_contacts
from .crate_solver import LIMB_BASES, LIMB_PARENTS, body_specs, set_limb_rotations, solve_limbs, swivel_from_pose
from .retarget import CanonicalMotion, forward_kinematics
from .rotations import continuous, matrix_to_quat, normalize3

#: Tracked joints, in tracker order: the headset and the two wrist trackers.
TRACKER_JOINTS: tuple[Joint, ...] = (Joint.HEAD, Joint.LEFT_WRIST, Joint.RIGHT_WRIST)
#: Ankle and toe joints (left, right) for the 5-point task and the leg labels.
ANKLE_JOINTS: tuple[Joint, ...] = (Joint.LEFT_ANKLE, Joint.RIGHT_ANKLE)
TOE_JOINTS: tuple[Joint, ...] = (Joint.LEFT_FOOT, Joint.RIGHT_FOOT)

#: Joints whose local rotation is a label because the limb solver does not set it. The solver
#: fixes the three joints of each limb (shoulder, elbow, wrist; hip, knee, ankle) from the
#: limb's parent frame, base position, end target and swivel; everything between the pelvis and
#: the limb bases must come from the network:
#: - spine1, spine2, spine3: the spine chain from the pelvis up to the thorax (where the neck and
#:   both collars hang), so they place the neck, head and shoulders;
#: - neck, head: carry the head joint from the thorax to the headset; with the pelvis rotation
#:   they give FK_head, from which the root translation follows (docs/model.md, Input features);
#: - left_collar, right_collar: the arm's parent frame (the solver's `parent_rot`) and the
#:   shoulder (the arm's base position) hang off them; the swivel reference of an arm is in it.
#: The legs need nothing more: a hip's parent is the pelvis itself, whose world rotation is the
#: `root_rotation` label, and the hip offsets are part of the body (`offsets`).
#: The feet (toe joints, 10 and 11) carry no rotation label: nothing hangs below them, and the
#: toe position follows from the ankle rotation the solver aims at `toe_directions`.
TORSO_JOINTS: tuple[Joint, ...] = (
    Joint.SPINE1,
    Joint.SPINE2,
    Joint.SPINE3,
    Joint.NECK,
    Joint.HEAD,
    Joint.LEFT_COLLAR,
    Joint.RIGHT_COLLAR,
)

_TRACKERS = len(TRACKER_JOINTS)
_TORSO = len(TORSO_JOINTS)


def _entry(shape: tuple[int, ...], role: str, description: str, *, per_frame: bool = True, dtype: str = "float32") -> dict:
    return {"shape": shape, "dtype": dtype, "role": role, "per_frame": per_frame, "description": description}


#: Every array of an example: per-frame shape (without the leading T when `per_frame`), dtype,
#: role ("input": what the devices give; "label": what the network predicts or is trained
#: against; "body": per-clip constants) and meaning.
FEATURE_LAYOUT: dict[str, dict] = {
    "tracker_positions": _entry((_TRACKERS, 3), "input", "world positions of head, left wrist, right wrist (m)"),
    "tracker_rotations": _entry((_TRACKERS, 4), "input", "world rotations of head, left wrist, right wrist (x, y, z, w)"),
    "feet_positions": _entry((2, 3), "input", "world ankle positions, left and right (5-point task trackers, m)"),
    "toe_positions": _entry((2, 3), "input", "world toe (foot joint) positions, left and right (5-point task, m)"),
    "root_rotation": _entry((4,), "label", "pelvis world rotation (x, y, z, w)"),
    "root_position": _entry((3,), "label", "pelvis world position (m)"),
    "torso_rotations": _entry((_TORSO, 4), "label", "local rotations of TORSO_JOINTS (x, y, z, w)"),
    "swivel": _entry((4,), "label", "swivel angle (rad) of left arm, right arm, left leg, right leg"),
    "swivel_cos_sin": _entry((4, 2), "label", "(cos, sin) of each swivel angle"),
    "ankle_targets": _entry((2, 3), "label", "world ankle positions, left and right (the leg solver's targets, m)"),
    "toe_directions": _entry((2, 3), "label", "unit world direction ankle -> toe, left and right (the leg solver's aim)"),
    "contacts": _entry((2,), "label", "left and right foot planted (dataset.foot_contacts)", dtype="bool"),
    "offsets": _entry((JOINT_COUNT, 3), "body", "rest offsets of the clip's body, SMPL order (m)", per_frame=False),
    "fps": _entry((), "body", "frames per second of the example", per_frame=False),
}

#: Input arrays (what device noise and offsets act on).
INPUT_FIELDS: tuple[str, ...] = tuple(k for k, v in FEATURE_LAYOUT.items() if v["role"] == "input")


def layout_json() -> str:
    """FEATURE_LAYOUT as compact JSON (for ONNX metadata), plus the joint lists it refers to."""
    doc = {
        "features": {k: {**v, "shape": list(v["shape"])} for k, v in FEATURE_LAYOUT.items()},
        "tracker_joints": [j.name.lower() for j in TRACKER_JOINTS],
        "torso_joints": [j.name.lower() for j in TORSO_JOINTS],
        "limbs": list(LIMB_NAMES),
    }
    return json.dumps(doc, separators=(",", ":"))


def make_example(clip: CanonicalMotion, *, float_dtype=np.float32) -> dict[str, np.ndarray]:
    """Tracker signals and labels of a clip, at its own frame rate (see FEATURE_LAYOUT).

    Computed in float64 and stored as float32 (`float_dtype`; float64 keeps full precision, which
    the tests use to check the labels rebuild the pose exactly). In float32 the wrists, ankles,
    toes and head rebuilt by `pose_from_labels` stay within about 1e-6 m, but an elbow or knee
    of a nearly straight limb may move by a few 1e-4 m (1.2e-4 seen on the Bandai fixture): there the mid joint's circle radius
    goes with the square root of the reach deficit, so 1e-7 m of rounding in a target is
    amplified (an ill-conditioned pose, not an error of the labels)."""
    wp, wr = forward_kinematics(clip.offsets, clip.positions[:, 0], clip.local_rotations)
    wq = matrix_to_quat(wr)
    t = clip.frames
    swivel = np.zeros((t, 4))
    specs = body_specs(clip.offsets)
    for limb, (base, mid, end) in enumerate(LIMB_JOINTS):
        swivel[:, limb], _ = swivel_from_pose(specs[limb], wq[:, PARENTS[base]], wp[:, base], wp[:, mid], wp[:, end], base_rot=wq[:, base])
    tr = list(TRACKER_JOINTS)
    ank, toe = list(ANKLE_JOINTS), list(TOE_JOINTS)
    local = np.asarray(clip.local_rotations, dtype=np.float64)
    out = {
        "tracker_positions": wp[:, tr],
        "tracker_rotations": continuous(wq[:, tr]),
        "feet_positions": wp[:, ank],
        "toe_positions": wp[:, toe],
        "root_rotation": continuous(wq[:, 0]),
        "root_position": wp[:, 0],
        "torso_rotations": continuous(local[:, list(TORSO_JOINTS)]),
        "swivel": swivel,
        "swivel_cos_sin": np.stack([np.cos(swivel), np.sin(swivel)], axis=-1),
        "ankle_targets": wp[:, ank],
        "toe_directions": normalize3(wp[:, toe] - wp[:, ank]),
        "contacts": foot_contacts(CanonicalMotion(fps=clip.fps, positions=wp, local_rotations=local, offsets=clip.offsets, floor_height=clip.floor_height)),
        "offsets": np.asarray(clip.offsets),
        "fps": np.asarray(clip.fps),
    }
    return {k: np.asarray(v, dtype=_dtype(k, float_dtype)) for k, v in out.items()}


def _dtype(name: str, float_dtype) -> np.dtype:
    d = FEATURE_LAYOUT[name]["dtype"]
    return np.dtype(float_dtype) if d == "float32" else np.dtype(d)


def check_example(example: dict[str, np.ndarray], *, float_dtype=np.float32) -> None:
    """Raise ValueError when an example does not follow FEATURE_LAYOUT (names, shapes, dtypes)."""
    missing = set(FEATURE_LAYOUT) - set(example)
    extra = set(example) - set(FEATURE_LAYOUT)
    if missing or extra:
        raise ValueError(f"check_example: missing {sorted(missing)}, unexpected {sorted(extra)}")
    frames = example["root_position"].shape[0]
    for name, spec in FEATURE_LAYOUT.items():
        a = example[name]
        want = ((frames,) if spec["per_frame"] else ()) + tuple(spec["shape"])
        dtype = _dtype(name, float_dtype)
        if a.shape != want or a.dtype != dtype:
            raise ValueError(f"check_example: {name} is {a.dtype}{a.shape}, expected {dtype}{want}")


def pose_from_labels(example: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions (T, 22, 3) and rotations (T, 22, 4) rebuilt from an example's labels
    the way the runtime does it: pelvis pose from `root_position`/`root_rotation`, the torso by
    forward kinematics of `torso_rotations`, each arm solved to the wrist tracker (position and
    rotation), each leg to `ankle_targets` aimed along `toe_directions`, with the labelled swivels
    (stateless solve, float64)."""
    off = np.asarray(example["offsets"], dtype=np.float64)
    root = np.asarray(example["root_position"], dtype=np.float64)
    t = root.shape[0]
    local = np.zeros((t, JOINT_COUNT, 4))
    local[..., 3] = 1.0
    local[:, 0] = example["root_rotation"]
    local[:, list(TORSO_JOINTS)] = example["torso_rotations"]
    local /= np.linalg.norm(local, axis=-1, keepdims=True)
    # Torso first (limb joints identity for now: only the torso and limb bases are used).
    wp, wr = forward_kinematics(off, root, local)
    wq = matrix_to_quat(wr)
    # Arms: to the wrist trackers (position and rotation); legs: to the ankle targets, the ankle
    # aimed along the toe direction (the target rotation unused where the aim is given).
    wrists = [TRACKER_JOINTS.index(LIMB_JOINTS[limb][2]) for limb in (0, 1)]
    target = np.concatenate([example["tracker_positions"][:, wrists], example["ankle_targets"]], axis=1).astype(np.float64)
    target_rot = np.zeros((t, 4, 4))
    target_rot[..., 3] = 1.0
    target_rot[:, :2] = example["tracker_rotations"][:, wrists]
    aim = np.zeros((t, 4, 3))
    aim[:, 2:] = example["toe_directions"]
    swivel = np.asarray(example["swivel"], dtype=np.float64)
    set_limb_rotations(local, solve_limbs(body_specs(off), wq[:, LIMB_PARENTS], wp[:, LIMB_BASES], target, target_rot, swivel, aim))
    wp, wr = forward_kinematics(off, root, local)
    return wp, matrix_to_quat(wr)


__all__ = [
    "ANKLE_JOINTS",
    "FEATURE_LAYOUT",
    "INPUT_FIELDS",
    "TOE_JOINTS",
    "TORSO_JOINTS",
    "TRACKER_JOINTS",
    "check_example",
    "layout_json",
    "make_example",
    "pose_from_labels",
]
