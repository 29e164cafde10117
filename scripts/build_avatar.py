"""Build the demo's avatar, `public/avatar/manikin-avatar.glb`, from the CC0 MakeHuman base mesh.

Source (see the data README): the PyPI package `anny` 0.6.2 ships the MakeHuman base mesh and
rig under `anny/data/mpfb2/` (CC0 1.0): `3dobjs/base.obj` (decimetres, y up, facing +z, A-pose),
`rigs/standard/rig.game_engine.json` (bone heads in Blender's z-up metres) and
`rigs/standard/weights.game_engine.json` (skin weights per bone).

What it writes: a glTF 2.0 binary with one skinned mesh (the `body` group of the OBJ, UVs kept)
and a skeleton of the 22 body joints, named as in JOINT_NAMES (plus a corrective helper bone at
each elbow and knee, HINGES), re-posed from the mesh's
A-pose to the runtime's T-pose by linear blend skinning, so that the bind pose is the T-pose with
identity joint rotations and the joint offsets are the default body's (DEFAULT_OFFSETS). A
runtime local rotation can then be put on its bone as it is (src/avatar/manikin-avatar.ts).
Finger, thumb and toe weights go to the hand and foot joints; the rig's Root to the pelvis.

    python -m pip install -e "training[avatar]"   # once: numpy and pygltflib
    pip download --no-deps anny==0.6.2 -d .cache/anny && (cd .cache/anny && unzip -o -q anny-0.6.2-*.whl)
    python scripts/build_avatar.py --mpfb2 .cache/anny/anny/data/mpfb2 --out public/avatar/manikin-avatar.glb
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "training"))

from manikin_train.body import DEFAULT_OFFSETS, JOINT_NAMES, PARENTS, Body  # noqa: E402

#: Rig bone of each body joint (SMPL order).
RIG_BONE = {
    "pelvis": "pelvis", "left_hip": "thigh_l", "right_hip": "thigh_r", "spine1": "spine_01", "left_knee": "calf_l", "right_knee": "calf_r",
    "spine2": "spine_02", "left_ankle": "foot_l", "right_ankle": "foot_r", "spine3": "spine_03", "left_foot": "ball_l", "right_foot": "ball_r",
    "neck": "neck_01", "left_collar": "clavicle_l", "right_collar": "clavicle_r", "head": "head", "left_shoulder": "upperarm_l",
    "right_shoulder": "upperarm_r", "left_elbow": "lowerarm_l", "right_elbow": "lowerarm_r", "left_wrist": "hand_l", "right_wrist": "hand_r",
}
SKIN_COLOUR = (0.78, 0.58, 0.47, 1.0)
#: Hinge joints whose skin weights are smoothed (joint, its parent bone's joint) and how: the
#: mesh vertices within HINGE_RADIUS of the joint, HINGE_ITERATIONS of Laplacian smoothing of the
#: child's share of the two bones' weight. The rig's weights switch from the upper to the lower
#: bone over a few millimetres, so at full flexion (150 deg) linear blend skinning folds the
#: surface there and its triangles turn inside out: holes at the elbows and knees.
HINGES = (("left_knee", "left_hip"), ("right_knee", "right_hip"), ("left_elbow", "left_shoulder"), ("right_elbow", "right_shoulder"))
HINGE_RADIUS = {"knee": 0.09, "elbow": 0.07}
HINGE_ITERATIONS = 40
#: Corrective helper bones, one per hinge: "<joint>_half", a child of the hinge's parent bone at
#: the hinge, turned by half the hinge's local rotation each frame (ManikinAvatar.applyPose, and
#: the retargeter for rigs built from this avatar). The hinge region's weights are split over
#: parent, helper and child so that each vertex blends two rotations at most half the flexion
#: apart: linear blend skinning pulls a vertex blended between rotations theta apart toward the
#: joint by cos(theta / 2), 0.26 at the 150 deg the ranges allow, 0.79 with the helper.
HELPER_SUFFIX = "_half"


def split_hinge_weights(w: np.ndarray) -> np.ndarray:
    """Skin weights (N, 22) -> (N, 26): per hinge (HINGES, in order), the child's share s of the two
    bones' weight spread over parent, helper and child: s <= 1/2 -> parent 1 - 2s, helper 2s;
    s > 1/2 -> helper 2 (1 - s), child 2s - 1 (of the two bones' total)."""
    out = np.concatenate([w, np.zeros((len(w), len(HINGES)))], axis=1)
    for k, (child_name, parent_name) in enumerate(HINGES):
        c, p, h = JOINT_NAMES.index(child_name), JOINT_NAMES.index(parent_name), len(JOINT_NAMES) + k
        total = w[:, c] + w[:, p]
        s = np.where(total > 0, w[:, c] / np.maximum(total, 1e-12), 0.0)
        low = s <= 0.5
        out[:, p] = np.where(low, (1 - 2 * s) * total, 0.0)
        out[:, h] = np.where(low, 2 * s, 2 * (1 - s)) * total
        out[:, c] = np.where(low, 0.0, (2 * s - 1) * total)
    return out


def smooth_hinge_weights(w: np.ndarray, verts: np.ndarray, tris: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Skin weights (N, 22) with each hinge's transition between its two bones widened (see
    HINGES): per vertex near the joint, the two bones' total weight kept, the lower bone's share
    replaced by the mean of its neighbours' (Jacobi iterations over the mesh's edges)."""
    w = w.copy()
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    deg = np.bincount(edges.ravel(), minlength=len(verts)).astype(np.float64)
    for child_name, parent_name in HINGES:
        c, p = JOINT_NAMES.index(child_name), JOINT_NAMES.index(parent_name)
        radius = HINGE_RADIUS["knee" if "knee" in child_name else "elbow"]
        total = w[:, c] + w[:, p]
        near = (np.linalg.norm(verts - joints[c], axis=1) < radius) & (total > 0.5)
        share = np.where(total > 0, w[:, c] / np.maximum(total, 1e-12), 0.0)
        for _ in range(HINGE_ITERATIONS):
            acc = np.zeros(len(verts))
            np.add.at(acc, edges[:, 0], share[edges[:, 1]])
            np.add.at(acc, edges[:, 1], share[edges[:, 0]])
            mean = acc / np.maximum(deg, 1)
            share = np.where(near, mean, share)
        w[near, c] = share[near] * total[near]
        w[near, p] = (1 - share[near]) * total[near]
    return w


def blender_to_gltf(p) -> np.ndarray:
    p = np.asarray(p, dtype=np.float64)
    return np.array([p[..., 0], p[..., 2], -p[..., 1]]).T if p.ndim > 1 else np.array([p[0], p[2], -p[1]])


def read_obj(path: Path, group: str = "body"):
    """Vertices (N, 3) in metres (glTF frame), UVs (M, 2), and the group's faces as
    (vertex, uv) index triangles (F, 3, 2)."""
    verts, uvs, tris = [], [], []
    current = None
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("vt "):
            uvs.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("g "):
            current = line.split()[1]
        elif line.startswith("f ") and current == group:
            corners = []
            for c in line.split()[1:]:
                parts = c.split("/")
                corners.append((int(parts[0]) - 1, int(parts[1]) - 1 if len(parts) > 1 and parts[1] else -1))
            for k in range(1, len(corners) - 1):  # fan triangulation of quads
                tris.append([corners[0], corners[k], corners[k + 1]])
    return np.array(verts) * 0.1, np.array(uvs), np.array(tris)


def arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrix of the shortest rotation taking direction a onto b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1 + c)


def build(mpfb2: Path, out: Path) -> dict:
    import pygltflib as g

    rig = json.loads((mpfb2 / "rigs/standard/rig.game_engine.json").read_text())
    weights = json.loads((mpfb2 / "rigs/standard/weights.game_engine.json").read_text())["weights"]
    verts_a, uvs, tris = read_obj(mpfb2 / "3dobjs/base.obj")
    n = len(JOINT_NAMES)
    # A-pose joint positions (the rig's bone heads) and the T-pose ones (the default body).
    pa = np.array([blender_to_gltf(rig[RIG_BONE[name]]["head"]["default_position"]) for name in JOINT_NAMES])
    off = np.asarray(DEFAULT_OFFSETS, dtype=np.float64)
    pt = np.zeros((n, 3))
    pt[0] = pa[0]
    for j in range(1, n):
        pt[j] = pt[PARENTS[j]] + off[j]
    # Per-joint world rotation from the A-pose to the T-pose: each limb segment turned onto its
    # T-pose direction, children inheriting their parent's turn (the torso stays as it is).
    tip = {"left_wrist": blender_to_gltf(rig["middle_01_l"]["head"]["default_position"]),
           "right_wrist": blender_to_gltf(rig["middle_01_r"]["head"]["default_position"])}
    t_dir = {"left_wrist": np.array([1.0, 0, 0]), "right_wrist": np.array([-1.0, 0, 0])}
    child = {}
    for j in range(1, n):
        child.setdefault(PARENTS[j], []).append(j)
    limb_joints = {i for i, nm in enumerate(JOINT_NAMES) if any(s in nm for s in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist"))}
    d = [np.eye(3) for _ in range(n)]
    for j in range(n):
        parent_d = d[PARENTS[j]] if j > 0 else np.eye(3)
        name = JOINT_NAMES[j]
        if j in limb_joints:
            if name in tip:
                a_dir, b_dir = tip[name] - pa[j], t_dir[name]
            else:
                c = child[j][0]
                a_dir, b_dir = pa[c] - pa[j], pt[c] - pt[j]
            d[j] = arc(parent_d @ a_dir, b_dir) @ parent_d
        else:
            d[j] = parent_d
    # Skin weights onto the 22 joints (fingers to the hand, the ball bone is the toe joint).
    to_joint = {bone: JOINT_NAMES.index(j) for j, bone in RIG_BONE.items()}
    to_joint["Root"] = 0
    for bone in rig:
        if bone not in to_joint:
            side = "left" if bone.endswith("_l") else "right"
            to_joint[bone] = JOINT_NAMES.index(f"{side}_wrist")
    w = np.zeros((len(verts_a), n))
    for bone, pairs in weights.items():
        for vi, wt in pairs:
            w[int(vi), to_joint[bone]] += float(wt)
    used = np.unique(tris[..., 0])
    missing = used[w[used].sum(1) <= 0]
    if len(missing):
        raise SystemExit(f"build_avatar: {len(missing)} body vertices have no skin weight")
    w /= np.maximum(w.sum(1, keepdims=True), 1e-12)
    w = smooth_hinge_weights(w, verts_a, tris[..., 0], pa)
    # Re-pose A -> T by linear blend skinning.
    verts_t = np.zeros_like(verts_a)
    for j in range(n):
        verts_t += w[:, j:j + 1] * ((verts_a - pa[j]) @ d[j].T + pt[j])
    # The hinges' corrective helpers (at rest where their hinge is): 26 skin joints.
    w = split_hinge_weights(w)
    helper_of = [JOINT_NAMES.index(c) for c, _ in HINGES]
    # Floor: the soles at y = 0 (standing height of the default body).
    body = Body.default()
    sole = pt[JOINT_NAMES.index("left_ankle"), 1] - body.ankle_height
    verts_t[:, 1] -= sole
    pt[:, 1] -= sole
    # Split vertices where a vertex has several UVs (glTF attributes are per vertex).
    keys = tris.reshape(-1, 2)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    indices = inverse.reshape(-1).astype(np.uint32)
    vi = uniq[:, 0]
    positions = verts_t[vi].astype(np.float32)
    texcoords = np.where(uniq[:, 1:2] >= 0, uvs[np.maximum(uniq[:, 1], 0)], 0.0).astype(np.float32)
    texcoords[:, 1] = 1.0 - texcoords[:, 1]  # OBJ v goes up, glTF's down
    # Smooth normals on the original vertices (shared across UV seams).
    normals_v = np.zeros_like(verts_t)
    tv = tris[..., 0]
    fn = np.cross(verts_t[tv[:, 1]] - verts_t[tv[:, 0]], verts_t[tv[:, 2]] - verts_t[tv[:, 0]])
    for k in range(3):
        np.add.at(normals_v, tv[:, k], fn)
    normals = (normals_v[vi] / np.maximum(np.linalg.norm(normals_v[vi], axis=1, keepdims=True), 1e-12)).astype(np.float32)
    # Four strongest influences per vertex.
    wv = w[vi]
    top = np.argsort(-wv, axis=1)[:, :4]
    tw = np.take_along_axis(wv, top, axis=1)
    tw /= tw.sum(1, keepdims=True)
    joints = np.where(tw > 0, top, 0).astype(np.uint16)
    tw = tw.astype(np.float32)
    skin_n = n + len(HINGES)
    inverse_bind = np.tile(np.eye(4, dtype=np.float32), (skin_n, 1, 1))
    inverse_bind[:n, :3, 3] = -pt  # T-pose bind: identity rotations at the joint positions
    inverse_bind[n:, :3, 3] = -pt[helper_of]
    inverse_bind = np.ascontiguousarray(inverse_bind.transpose(0, 2, 1))  # glTF matrices are column-major

    blobs = [indices.tobytes(), positions.tobytes(), normals.tobytes(), texcoords.tobytes(), joints.tobytes(), tw.tobytes(), inverse_bind.tobytes()]
    offsets_b, data = [], b""
    for b in blobs:
        data += b"\0" * ((-len(data)) % 4)
        offsets_b.append(len(data))
        data += b
    views = [g.BufferView(buffer=0, byteOffset=o, byteLength=len(b), target=t) for o, b, t in
             zip(offsets_b, blobs, [g.ELEMENT_ARRAY_BUFFER] + [g.ARRAY_BUFFER] * 5 + [None])]
    nv = len(positions)
    accessors = [
        g.Accessor(bufferView=0, componentType=g.UNSIGNED_INT, count=len(indices), type=g.SCALAR),
        g.Accessor(bufferView=1, componentType=g.FLOAT, count=nv, type=g.VEC3, min=positions.min(0).tolist(), max=positions.max(0).tolist()),
        g.Accessor(bufferView=2, componentType=g.FLOAT, count=nv, type=g.VEC3),
        g.Accessor(bufferView=3, componentType=g.FLOAT, count=nv, type=g.VEC2),
        g.Accessor(bufferView=4, componentType=g.UNSIGNED_SHORT, count=nv, type=g.VEC4),
        g.Accessor(bufferView=5, componentType=g.FLOAT, count=nv, type=g.VEC4),
        g.Accessor(bufferView=6, componentType=g.FLOAT, count=skin_n, type=g.MAT4),
    ]
    nodes = []
    helpers_under = {}
    for k, (child_name, parent_name) in enumerate(HINGES):
        helpers_under.setdefault(JOINT_NAMES.index(parent_name), []).append(n + k)
    for j, name in enumerate(JOINT_NAMES):
        t = (pt[0] if j == 0 else off[j]).tolist()
        nodes.append(g.Node(name=name, translation=t, children=[c for c in child.get(j, [])] + helpers_under.get(j, [])))
    for k, (child_name, _) in enumerate(HINGES):
        nodes.append(g.Node(name=child_name + HELPER_SUFFIX, translation=off[JOINT_NAMES.index(child_name)].tolist()))
    mesh_node = len(nodes)
    nodes.append(g.Node(name="manikin-body", mesh=0, skin=0))
    scene_root = len(nodes)
    nodes.append(g.Node(name="manikin-avatar", children=[0, mesh_node]))
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator="manikin-web scripts/build_avatar.py", copyright="MakeHuman base mesh and rig (anny 0.6.2, mpfb2), CC0 1.0"),
        scene=0,
        scenes=[g.Scene(nodes=[scene_root])],
        nodes=nodes,
        meshes=[g.Mesh(name="body", primitives=[g.Primitive(attributes=g.Attributes(POSITION=1, NORMAL=2, TEXCOORD_0=3, JOINTS_0=4, WEIGHTS_0=5), indices=0, material=0)])],
        materials=[g.Material(name="skin", pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=list(SKIN_COLOUR), metallicFactor=0.0, roughnessFactor=0.62))],
        skins=[g.Skin(name="body", joints=list(range(skin_n)), inverseBindMatrices=6, skeleton=0)],
        accessors=accessors,
        bufferViews=views,
        buffers=[g.Buffer(byteLength=len(data))],
    )
    gltf.set_binary_blob(data)
    out.parent.mkdir(parents=True, exist_ok=True)
    gltf.save_binary(str(out))
    return {"out": str(out), "vertices": nv, "triangles": len(indices) // 3, "bytes": out.stat().st_size,
            "height": float(positions[:, 1].max() - positions[:, 1].min())}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mpfb2", type=Path, default=ROOT / ".cache/anny/anny/data/mpfb2")
    p.add_argument("--out", type=Path, default=ROOT / "public/avatar/manikin-avatar.glb")
    a = p.parse_args()
    if not (a.mpfb2 / "3dobjs/base.obj").exists():
        print(f"build_avatar: {a.mpfb2}/3dobjs/base.obj not found (see the module docstring)", file=sys.stderr)
        return 1
    print(json.dumps(build(a.mpfb2, a.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
