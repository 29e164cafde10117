"""A joint map for a humanoid skeleton that no preset fits, read off its joint names and its
hierarchy (`infer_joint_map`), so that a BVH from a rig we have never seen converts without a
hand-written map.

Why by hand: the bone guessers found (2026) live inside editors (the Blender VRM add-on's
`guess_human_bones` needs `bpy`, game engines' humanoid retargeters) or are alias tables for a
few named datasets; three's `SkeletonUtils.retarget` takes a map given to it. No Python package
maps a bare BVH hierarchy, and the rule is small and ours to test.

The rule. Names are split into lower-case words (camelCase, `_`, `.`, spaces and digits split;
a `prefix:` namespace and words every joint's name starts with, like `Skeleton_` or `Bip01 `,
dropped); `l`/`left`/`lt` and `r`/`right`/`rt` give a joint's side (or a capital L or R run into
an abbreviation: OptiTrack Motive's `LFArm`; or a lower-case l or r run into a body part: the
ASF names of Vicon and CMU, `ltibia`), and what is left, joined, its role. Only two roles
are looked up by name, one per side:

- the **knee**: `leg`, `lowerleg`, `shin`, `calf`, `knee`, `tibia`, `crus` (so `LeftUpLeg`,
  `UpperLeg_L` and `LHipJoint` are not knees; `LeftLeg`, `LowerLeg_L`, `calf_l`, `L_Knee` are);
- the **elbow**: `forearm`, `lowerarm`, `elbow`, `radius`, `ulna`, Motive's `FArm`.

Everything else follows from the hierarchy, skipping joints whose words include `twist` or `roll`
(helper bones) and End Sites (`<parent>_end`):

- hip = the knee's parent; ankle = the knee's one child (the one named `foot`/`ankle` if it has
  several); toe = the ankle's child (one named `toe`/`toes`/`toebase`/`ball` if it has several),
  or its End Site (the Daz rig);
- shoulder = the elbow's parent, wrist = the elbow's one child (the one named `hand`/`wrist` if
  several); collar = the shoulder's parent unless that is the chest;
- pelvis = the joint where the two hips' chains meet (or, when that is a branch beside the
  spine, where it meets the chest's chain; or the joint named `pelvis`/`hips` just above it);
  chest (SMPL spine3) = where the two shoulders' chains meet (its parent when that is a neck: the
  clavicles of 3ds Max's Biped hang on the neck); head = the joint named `head` nearest below the chest; neck = the
  head's parent (CMU's upper neck, as the presets choose), or halfway from the chest when the
  head hangs on the chest;
- spine1 / spine2 from the joints between pelvis and chest, by the presets' spine rule
  (joint_maps.py): none -> a third and two thirds along pelvis -> chest; one (Bandai's `Spine`)
  -> halfway along pelvis -> it, and it; two or more -> the first and the last (a first joint on
  the pelvis itself, CMU's `LowerBack`, gives halfway along it -> the next instead);
- collars that start at one point (CMU's clavicles) become points 10 % along the clavicle, as
  the CMU presets have them; a missing collar is the point a quarter along chest -> shoulder.

Left and right come from the names alone; a skeleton whose knees or elbows are not named one per
side raises JointMapError saying what was found. The map has no calibration constants: the right
side's roll and the neutral torso posture are measured from each clip as for any user map
(calibration.py), and the conversion's correction check catches a map that does not fit the
motion (a mirrored or wrong joint moves the body by far more than its limits).
"""

from __future__ import annotations

import re

import numpy as np

from ..body import JOINT_NAMES
from .joint_maps import Between, JointMap, JointMapError, Source, DETECT_ORDER, detect_joint_map
from .motion import Skeleton

__all__ = ["infer_joint_map", "detect_or_infer_joint_map", "name_words", "INFERRED", "UnreadableSkeleton"]

#: The name an inferred map carries (in the correction report's `joint_map`).
INFERRED = "inferred"

_LEFT = {"l", "left", "lt", "lft"}
_RIGHT = {"r", "right", "rt", "rgt"}
_NOISE = {"joint", "jnt", "bip", "bone", "def", "mixamorig", "ctrl", "j", "b", "end", "c", "center", "centre", "bend"}
_HELPER = {"twist", "roll"}
_KNEE = {"leg", "lowerleg", "lowleg", "loleg", "shin", "calf", "knee", "tibia", "crus"}
_ELBOW = {"forearm", "lowerarm", "lowarm", "loarm", "elbow", "radius", "ulna", "farm"}
_TOE = {"toe", "toes", "toebase", "ball", "foot"}
_HAND = {"hand", "wrist"}
_ANKLE = {"foot", "ankle"}
_PELVIS = {"pelvis", "hips", "hip"}
#: Parts that a lower-case side letter may run into (`ltibia`, `rhumerus`).
_SIDED_PARTS = _KNEE | _ELBOW | _TOE | _HAND | {"femur", "humerus", "clavicle", "hipjoint", "fingers", "thumb", "collar", "shoulder", "thigh", "hip", "upperarm",
                                              "arm", "upleg"}
_WORD = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+", re.ASCII)


def name_words(name: str) -> list[str]:
    """A joint name as lower-case words: the namespace dropped, camelCase and separators split."""
    return [w.lower() for w in _cased_words(name)]


def _cased_words(name: str) -> list[str]:
    return _WORD.findall(name.rsplit(":", 1)[-1])


def _common_prefix(names: tuple[str, ...]) -> tuple[str, ...]:
    """The leading words (at most two, lower case) that at least 80 % of the joint names start
    with and that are never a whole name: a rig's `Skeleton_`, `Bip01 `, `CC_Base_`, `m_avg_`,
    shared by every joint but perhaps a root of another name."""
    words = [[w.lower() for w in _cased_words(n)] for n in names]
    prefix: list[str] = []
    while len(prefix) < 2 and len(words) > 2:
        k = len(prefix)
        having = [w for w in words if w[:k] == prefix and len(w) > k + 1]
        firsts = [w[k] for w in having]
        if not firsts:
            break
        top = max(sorted(set(firsts)), key=firsts.count)
        if firsts.count(top) < 0.8 * len(words):
            break
        prefix.append(top)
    return tuple(prefix)


def _side_and_role(name: str, prefix: tuple[str, ...] = ()) -> tuple[str, str, bool]:
    cased = _cased_words(name)
    k = 0
    while k < len(prefix) and k < len(cased) - 1 and cased[k].lower() == prefix[k]:
        k += 1
    cased = cased[k:]
    words = [w.lower() for w in cased]
    left, right = any(w in _LEFT for w in words), any(w in _RIGHT for w in words)
    side = "left" if left and not right else ("right" if right and not left else "")
    if not left and not right and cased and len(cased[0]) >= 2 and cased[0].isupper() and cased[0][0] in "LR":
        # OptiTrack Motive's `LFArm`, `RUArm`: a capital side letter run into an abbreviation.
        side = "left" if cased[0][0] == "L" else "right"
        words[0] = words[0][1:]
    elif not left and not right and len(words) == 1 and words[0][:1] in ("l", "r") and words[0][1:] in _SIDED_PARTS:
        # Vicon's and CMU's ASF names, `ltibia`, `rradius`: a lower-case side letter run into a part.
        side = "left" if words[0][0] == "l" else "right"
        words[0] = words[0][1:]
    role = "".join(w for w in words if w not in _LEFT | _RIGHT | _NOISE and not w.isdigit())
    return side, role, any(w in _HELPER for w in words)


class UnreadableSkeleton(JointMapError):
    """No joint map could be read off a skeleton's names and hierarchy; `reason` says why."""

    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason


def infer_joint_map(skeleton: Skeleton, source: str = "") -> JointMap:
    """The joint map of a humanoid skeleton read off its names and hierarchy (module docstring).
    Raises JointMapError naming what it could not find."""
    names, parents = skeleton.names, np.asarray(skeleton.parents)
    n = len(names)
    what = source or "this skeleton"
    prefix = _common_prefix(names)
    info = [_side_and_role(x, prefix) for x in names]
    end = [i > 0 and parents[i] >= 0 and names[i].startswith(names[parents[i]] + "_end") and not np.any(parents == i) for i in range(n)]
    helper = [info[i][2] for i in range(n)]
    children = [[c for c in range(n) if parents[c] == i] for i in range(n)]
    rest = np.zeros((n, 3))
    for i in range(n):
        rest[i] = skeleton.offsets[i] + (rest[parents[i]] if parents[i] >= 0 else 0.0)

    def fail(msg: str):
        raise UnreadableSkeleton(f"{what}: its joint map could not be read off the names and hierarchy: {msg}; "
                                 f"give a JSON joint map with --map (docs/data-pipeline.md)", msg)

    def one_per_side(roles: set[str], label: str) -> dict[str, int]:
        found = {s: [i for i in range(n) if info[i][0] == s and info[i][1] in roles and not helper[i] and not end[i]] for s in ("left", "right")}
        for s, hits in found.items():
            if len(hits) != 1:
                shown = ", ".join(names[i] for i in hits) or "none"
                fail(f"expected one {s} {label} joint (named like {', '.join(sorted(roles)[:4])} with a side), found {shown}")
        return {s: hits[0] for s, hits in found.items()}

    def up(i: int) -> int:
        p = parents[i]
        while p >= 0 and helper[p]:
            p = parents[p]
        if p < 0:
            fail(f"{names[i]} has no parent joint")
        return int(p)

    def down(i: int, prefer: set[str], label: str, end_ok: bool = False) -> int:
        kids = [c for c in children[i] if not helper[c] and not end[c]]
        k = 0
        while not kids and k < 4:  # through helper joints on the way
            nxt = [c for c in children[i] if helper[c]]
            if not nxt:
                break
            i, k = nxt[0], k + 1
            kids = [c for c in children[i] if not helper[c] and not end[c]]
        if len(kids) > 1:
            named = [c for c in kids if info[c][1] in prefer]
            kids = named if len(named) == 1 else kids
        if len(kids) == 1:
            return kids[0]
        if not kids and end_ok:
            ends = [c for c in children[i] if end[c]]
            if ends:
                return ends[0]
        fail(f"the {label} below {names[i]}: " + (f"several children ({', '.join(names[c] for c in kids)})" if kids else "no child joint"))
        raise AssertionError  # unreachable

    def chain(i: int) -> list[int]:
        out = [i]
        while parents[out[-1]] >= 0:
            out.append(int(parents[out[-1]]))
        return out[::-1]  # root first

    def meet(a: int, b: int) -> int:
        ca, cb = chain(a), chain(b)
        common = [x for x, y in zip(ca, cb) if x == y]
        if not common:
            fail(f"{names[a]} and {names[b]} share no ancestor")
        return common[-1]

    def between_path(top: int, bottom: int) -> list[int]:
        c = chain(bottom)
        if top not in c:
            fail(f"{names[bottom]} does not hang below {names[top]}")
        return [x for x in c[c.index(top) + 1 : -1] if not helper[x]]

    knee, elbow = one_per_side(_KNEE, "knee"), one_per_side(_ELBOW, "elbow")
    side: dict[str, dict[str, Source]] = {}
    legs = 0.0
    for s in ("left", "right"):
        hip, ankle = up(knee[s]), down(knee[s], _ANKLE, "ankle")
        toe = down(ankle, _TOE, "toe", end_ok=True)
        shoulder, wrist = up(elbow[s]), down(elbow[s], _HAND, "wrist")
        side[s] = {"hip": names[hip], "knee": names[knee[s]], "ankle": names[ankle], "foot": names[toe], "shoulder": names[shoulder], "elbow": names[elbow[s]],
                   "wrist": names[wrist], "_hip": hip, "_shoulder": shoulder}
        legs += 0.5 * (np.linalg.norm(rest[knee[s]] - rest[hip]) + np.linalg.norm(rest[ankle] - rest[knee[s]]))
    eps = 0.02 * legs  # ~1.6 cm on an adult: "at the same point"
    pelvis = meet(side["left"]["_hip"], side["right"]["_hip"])
    chest = meet(side["left"]["_shoulder"], side["right"]["_shoulder"])
    if info[chest][1].startswith("neck") and parents[chest] >= 0:
        chest = up(chest)  # the clavicles on the neck (3ds Max Biped): the chest is below it
    if pelvis not in chain(chest):
        pelvis = meet(pelvis, chest)  # the legs on a branch of their own beside the spine (Reallusion's CC_Base_Pelvis)
    elif info[pelvis][1] not in _PELVIS and parents[pelvis] >= 0 and info[up(pelvis)][1] in _PELVIS:
        pelvis = up(pelvis)  # the legs on the first spine joint, below a joint named pelvis (Biped)
    if chest == pelvis or pelvis not in chain(chest):
        fail(f"the shoulders' chains meet at {names[chest]}, which is not above the hips' ({names[pelvis]})")
    for s in ("left", "right"):
        sh = side[s]["_shoulder"]
        if chest in (side[s]["_hip"], sh):
            fail(f"the {s} shoulder ({names[sh]}) is where the shoulders' chains meet")
        collar = up(sh)
        side[s]["_collar"] = collar if collar != chest and chest in chain(collar) else -1
    heads = [i for i in range(n) if info[i][1] == "head" and info[i][0] == "" and not end[i] and chest in chain(i) and i != chest]
    if not heads:
        fail(f"no joint named head below {names[chest]}")
    head = min(heads, key=lambda i: len(chain(i)))
    neck_path = between_path(chest, head)

    spine = between_path(pelvis, chest)
    if len(spine) == 0:
        spine1, spine2 = Between(names[pelvis], names[chest], 1 / 3), Between(names[pelvis], names[chest], 2 / 3)
    elif len(spine) == 1:
        s0 = spine[0]
        if np.linalg.norm(rest[s0] - rest[pelvis]) < eps:
            spine1, spine2 = Between(names[s0], names[chest], 1 / 3), Between(names[s0], names[chest], 2 / 3)
        else:
            spine1, spine2 = Between(names[pelvis], names[s0], 0.5), names[s0]
    else:
        s0 = spine[0]
        spine1 = Between(names[s0], names[spine[1]], 0.5) if np.linalg.norm(rest[s0] - rest[pelvis]) < eps else names[s0]
        spine2 = names[spine[-1]]
    neck: Source = names[neck_path[-1]] if neck_path else Between(names[chest], names[head], 0.5)

    collars: dict[str, Source] = {}
    cl, cr = side["left"]["_collar"], side["right"]["_collar"]
    for s, c in (("left", cl), ("right", cr)):
        sh = names[side[s]["_shoulder"]]
        if c < 0:
            collars[s] = Between(names[chest], sh, 0.25)
        elif cl >= 0 and cr >= 0 and np.linalg.norm(rest[cl] - rest[cr]) < eps:
            collars[s] = Between(names[c], sh, 0.1)
        else:
            collars[s] = names[c]

    entries: dict[str, Source] = {"pelvis": names[pelvis], "spine1": spine1, "spine2": spine2, "spine3": names[chest], "neck": neck, "head": names[head]}
    for s in ("left", "right"):
        e = side[s]
        entries.update({f"{s}_hip": e["hip"], f"{s}_knee": e["knee"], f"{s}_ankle": e["ankle"], f"{s}_foot": e["foot"], f"{s}_collar": collars[s],
                        f"{s}_shoulder": e["shoulder"], f"{s}_elbow": e["elbow"], f"{s}_wrist": e["wrist"]})
    used = [v for v in entries.values() if isinstance(v, str)]
    if len(set(used)) != len(used):
        twice = sorted({v for v in used if used.count(v) > 1})
        fail(f"{', '.join(twice)} would stand for two SMPL joints")
    return JointMap(INFERRED, tuple(entries[k] for k in JOINT_NAMES))


def detect_or_infer_joint_map(skeleton: Skeleton, source: str = "", presets: tuple[str, ...] = DETECT_ORDER) -> JointMap:
    """The first of `presets` whose joints the skeleton has (`joint_maps.detect_joint_map`; the
    BVH presets unless given), else the map read off its names and hierarchy (`infer_joint_map`);
    the error says why neither fits."""
    try:
        return detect_joint_map(skeleton.names, source, presets)
    except JointMapError:
        pass
    try:
        return infer_joint_map(skeleton, source)
    except UnreadableSkeleton as e:
        names = skeleton.names
        raise JointMapError(
            f"{source or 'this motion'}: no joint map preset fits its joints ({', '.join(names[:12])}{', ...' if len(names) > 12 else ''}; "
            f"presets: {', '.join(presets)}), and none could be read off its names and hierarchy: {e.reason}; "
            f"give a JSON joint map with --map (docs/data-pipeline.md)"
        ) from None
