#!/usr/bin/env python3
"""Regenerates assets/character/: a whole test character from the MakeHuman base mesh (CC0).

Development tool, not needed by the demo or the tests (they use the committed files).
Needs numpy and the shared data folder beside the project (../shared/data/makehuman/base.obj).

What it writes (metres, y up, facing +z, feet on the ground):
- character.glb: the body skin, the eyes, the upper and lower teeth with the tongue, and the
  eyelashes as their own meshes and primitives with their own materials (the skin textured
  with a small generated image); a humanoid skeleton from MakeHuman's `joint-*` groups with
  skin weights (two nearest bones for the body, rigid to the head or an eye for the rest);
  a root node that stands the character on the ground (the mesh data keeps MakeHuman's
  origin, so readers must apply the skin's bind pose); a short head-nod animation on the
  neck; a camera; extras on the root node.
- character.vrm: the same as VRM 1.0 (`VRMC_vrm` with meta and the humanoid bones).
- anchors.json: the 110 anchors of assets/makehuman/anchors.json carried into this frame.
- character-vrm0.vrm: the character as VRM 0.x exports it: facing -z (the data turned 180
  degrees about y, as UniVRM 0.x writes it), the `VRM` extension with its meta, humanoid bone
  list, first person, an empty `neutral` blend shape group and glTF-shader material
  properties. No anchors: the rig finds its face and its turn.

Usage: python3 scripts/make_character.py [../shared/data/makehuman/base.obj]
"""
import json
import os
import struct
import sys
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT = os.path.join(ROOT, "assets", "character")
DM = 0.1  # MakeHuman's unit, decimetres, in metres.

# VRM humanoid bone, MakeHuman joint group, parent bone (None: the skeleton's root).
BONES = [
    ("hips", "pelvis", None),
    ("spine", "spine-3", "hips"),
    ("chest", "spine-2", "spine"),
    ("upperChest", "spine-1", "chest"),
    ("neck", "neck", "upperChest"),
    ("head", "head", "neck"),
    ("jaw", "jaw", "head"),
    ("leftEye", "l-eye", "head"),
    ("rightEye", "r-eye", "head"),
]
for side, s in (("left", "l"), ("right", "r")):
    Side = side
    BONES += [
        (f"{Side}Shoulder", f"{s}-clavicle", "upperChest"),
        (f"{Side}UpperArm", f"{s}-shoulder", f"{Side}Shoulder"),
        (f"{Side}LowerArm", f"{s}-elbow", f"{Side}UpperArm"),
        (f"{Side}Hand", f"{s}-hand", f"{Side}LowerArm"),
        (f"{Side}UpperLeg", f"{s}-upper-leg", "hips"),
        (f"{Side}LowerLeg", f"{s}-knee", f"{Side}UpperLeg"),
        (f"{Side}Foot", f"{s}-ankle", f"{Side}LowerLeg"),
        (f"{Side}Toes", f"{s}-foot-1", f"{Side}Foot"),
    ]
# Where a bone with no child in BONES ends, for the body's weights.
BONE_ENDS = {"head": "head-2", "leftHand": "l-hand-2", "rightHand": "r-hand-2",
             "leftToes": "l-foot-2", "rightToes": "r-foot-2"}
# Bones the body skin is weighted to (the face parts have their own).
NOT_BODY = {"jaw", "leftEye", "rightEye"}

# Mesh name, [(primitive's groups, material, the bone it is rigid to or None for the body)].
MESHES = [
    ("Body", [(["body"], "Skin", None)]),
    ("Eyes", [(["helper-l-eye"], "Eye", "leftEye"), (["helper-r-eye"], "Eye", "rightEye")]),
    ("Mouth", [(["helper-upper-teeth"], "Teeth", "head"), (["helper-lower-teeth"], "Teeth", "head"),
               (["helper-tongue"], "Tongue", "head")]),
    ("Eyelashes", [([f"helper-{s}-eyelashes-{k}" for s in "lr" for k in (1, 2)], "Lashes", "head")]),
]
MATERIALS = {
    "Skin": {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0,
                                      "roughnessFactor": 0.6}},
    "Eye": {"pbrMetallicRoughness": {"baseColorFactor": [0.92, 0.92, 0.9, 1.0],
                                     "metallicFactor": 0.0, "roughnessFactor": 0.2}},
    "Teeth": {"pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.93, 0.85, 1.0],
                                       "metallicFactor": 0.0, "roughnessFactor": 0.3}},
    "Tongue": {"pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.35, 0.38, 1.0],
                                        "metallicFactor": 0.0, "roughnessFactor": 0.5}},
    "Lashes": {"pbrMetallicRoughness": {"baseColorFactor": [0.08, 0.06, 0.05, 1.0],
                                        "metallicFactor": 0.0, "roughnessFactor": 0.8},
               "doubleSided": True},
}


def read_obj(path):
    positions, uvs, groups = [], [], {}
    group = None
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                positions.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("vt "):
                uvs.append([float(x) for x in line.split()[1:3]])
            elif line.startswith("g "):
                group = line.split()[1]
            elif line.startswith("f "):
                corners = []
                for token in line.split()[1:]:
                    parts = token.split("/")
                    vt = int(parts[1]) - 1 if len(parts) > 1 and parts[1] else -1
                    corners.append((int(parts[0]) - 1, vt))
                groups.setdefault(group, []).append(corners)
    return np.array(positions), np.array(uvs) if uvs else np.zeros((0, 2)), groups


def joint_positions(positions, groups):
    out = {}
    for name, faces in groups.items():
        if name and name.startswith("joint-"):
            ids = sorted({v for face in faces for v, _ in face})
            out[name[len("joint-"):]] = positions[ids].mean(axis=0)
    return out


def smooth_normals(positions, faces):
    """Area-weighted normals per OBJ vertex (so UV seams do not show)."""
    normals = np.zeros_like(positions)
    for face in faces:
        ids = [v for v, _ in face]
        for k in range(1, len(ids) - 1):
            a, b, c = positions[ids[0]], positions[ids[k]], positions[ids[k + 1]]
            n = np.cross(b - a, c - a)
            for v in (ids[0], ids[k], ids[k + 1]):
                normals[v] += n
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)


def primitive_data(positions, uvs, normals, faces):
    """glTF vertices (one per OBJ vertex and UV pair), triangles, and the OBJ vertex of each."""
    key_of = {}
    obj_vertex, obj_uv, triangles = [], [], []
    for face in faces:
        ids = []
        for v, vt in face:
            key = (v, vt)
            if key not in key_of:
                key_of[key] = len(obj_vertex)
                obj_vertex.append(v)
                obj_uv.append(vt)
            ids.append(key_of[key])
        for k in range(1, len(ids) - 1):
            triangles.append([ids[0], ids[k], ids[k + 1]])
    obj_vertex = np.array(obj_vertex)
    uv = np.array([uvs[t] if t >= 0 else [0.0, 0.0] for t in obj_uv], dtype=np.float64)
    uv[:, 1] = 1.0 - uv[:, 1]  # glTF's v points down
    return {
        "position": positions[obj_vertex] * DM,
        "normal": normals[obj_vertex],
        "uv": uv,
        "triangles": np.array(triangles, dtype=np.uint32),
        "obj_vertex": obj_vertex,
    }


def segment_distance(points, a, b):
    ab = b - a
    t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def body_weights(points, bone_index, joints_m, bone_of):
    """Two nearest bone segments per vertex, weights by inverse distance to the 4th."""
    names = [b for b, _, _ in BONES if b not in NOT_BODY]
    children = {}
    for bone, _, parent in BONES:
        if parent and bone not in NOT_BODY:
            children.setdefault(parent, bone)
    dists = []
    for bone in names:
        a = joints_m[bone_of[bone]]
        end = BONE_ENDS.get(bone)
        b = joints_m[end] if end else joints_m[bone_of[children[bone]]]
        dists.append(segment_distance(points, a, b))
    dists = np.stack(dists, axis=1)
    order = np.argsort(dists, axis=1)[:, :2]
    d = np.take_along_axis(dists, order, axis=1)
    w = 1.0 / np.maximum(d, 1e-4) ** 4
    w /= w.sum(axis=1, keepdims=True)
    joints = np.array([[bone_index[names[i]] for i in row] for row in order])
    return joints, w


def png(width, height, rgb):
    raw = b"".join(b"\x00" + rgb[y].astype(np.uint8).tobytes() for y in range(height))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def skin_texture(size=64):
    """A skin tone with a faint grid, so a viewer shows the texture is there."""
    y, x = np.mgrid[0:size, 0:size]
    base = np.array([224, 180, 150], dtype=np.float64)
    shade = 1.0 - 0.06 * ((x // 8 + y // 8) % 2)
    return (base[None, None, :] * shade[:, :, None]).clip(0, 255)


class Bin:
    def __init__(self):
        self.data = bytearray()
        self.views, self.accessors = [], []

    def view(self, raw, target=None):
        while len(self.data) % 4:
            self.data.append(0)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target:
            view["target"] = target
        self.data += raw
        self.views.append(view)
        return len(self.views) - 1

    def accessor(self, array, component, kind, target=None, bounds=False, normalized=False):
        array = np.ascontiguousarray(array)
        view = self.view(array.tobytes(), target)
        count = array.shape[0]
        accessor = {"bufferView": view, "componentType": component, "count": count, "type": kind}
        if normalized:
            accessor["normalized"] = True
        if bounds:
            flat = array.reshape(count, -1)
            accessor["min"] = [float(v) for v in flat.min(axis=0)]
            accessor["max"] = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def build(base_obj, facing_minus_z=False):
    """The glTF document, the VRM 1.0 one, the buffer and the anchors; with
    `facing_minus_z`, the character turned 180 degrees about y (VRM 0.x's
    convention) and a VRM 0.x document in place of the 1.0 one (no anchors)."""
    positions, uvs, groups = read_obj(base_obj)
    if facing_minus_z:
        positions = positions * np.array([-1.0, 1.0, -1.0])
    joints_dm = joint_positions(positions, groups)
    joints_m = {k: v * DM for k, v in joints_dm.items()}
    ground = joints_m["ground"]
    stand = [0.0, float(-ground[1]), 0.0]  # the root node's translation: feet on y = 0
    bone_of = {bone: joint for bone, joint, _ in BONES}
    bone_index = {bone: k for k, (bone, _, _) in enumerate(BONES)}
    bin_ = Bin()

    # Nodes: 0 the root, then the bones, then one node per mesh, then the camera.
    nodes = [{"name": "Character", "translation": stand, "children": [],
              "extras": {"source": "MakeHuman base mesh (hm08), CC0 1.0",
                         "made_by": "scripts/make_character.py"}}]
    bone_node = {}
    for bone, joint, parent in BONES:
        p = joints_m[joint]
        origin = joints_m[bone_of[parent]] if parent else np.zeros(3)
        bone_node[bone] = len(nodes)
        nodes.append({"name": bone, "translation": [float(v) for v in p - origin]})
    for bone, _, parent in BONES:
        if parent:
            nodes[bone_node[parent]].setdefault("children", []).append(bone_node[bone])
    nodes[0]["children"].append(bone_node["hips"])
    # Inverse bind matrices: the data keeps MakeHuman's origin, the joints stand on the
    # ground under the root: joint world · IBM = the root's translation at rest.
    ibm = []
    for bone, joint, _ in BONES:
        m = np.eye(4)
        m[:3, 3] = -joints_m[joint]
        ibm.append(m.T.reshape(-1))  # column-major
    ibm_accessor = bin_.accessor(np.array(ibm, dtype=np.float32), 5126, "MAT4")
    skin = {"name": "Skeleton", "joints": [bone_node[b] for b, _, _ in BONES],
            "skeleton": bone_node["hips"], "inverseBindMatrices": ibm_accessor}

    normals_all = smooth_normals(positions, [f for fs in groups.values() for f in fs])
    materials, material_index = [], {}
    for name, material in MATERIALS.items():
        material_index[name] = len(materials)
        materials.append({"name": name, **material})
    meshes, mesh_nodes = [], []
    for mesh_name, prims in MESHES:
        primitives = []
        for group_names, material, rigid_bone in prims:
            faces = [f for g in group_names for f in groups[g]]
            normals = smooth_normals(positions, faces) if rigid_bone else normals_all
            data = primitive_data(positions, uvs, normals, faces)
            n = len(data["position"])
            if rigid_bone is None:
                joints, weights = body_weights(data["position"], bone_index, joints_m, bone_of)
                joints4 = np.zeros((n, 4), dtype=np.uint8)
                weights4 = np.zeros((n, 4), dtype=np.float32)
                joints4[:, :2] = joints
                weights4[:, :2] = weights
            else:
                joints4 = np.zeros((n, 4), dtype=np.uint8)
                joints4[:, 0] = bone_index[rigid_bone]
                weights4 = np.zeros((n, 4), dtype=np.float32)
                weights4[:, 0] = 1.0
            attributes = {
                "POSITION": bin_.accessor(data["position"].astype(np.float32), 5126, "VEC3", 34962, True),
                "NORMAL": bin_.accessor(data["normal"].astype(np.float32), 5126, "VEC3", 34962),
                "JOINTS_0": bin_.accessor(joints4, 5121, "VEC4", 34962),
                "WEIGHTS_0": bin_.accessor(weights4, 5126, "VEC4", 34962),
            }
            index_type = (np.uint16, 5123) if n < 65535 else (np.uint32, 5125)
            indices = bin_.accessor(data["triangles"].reshape(-1).astype(index_type[0]),
                                    index_type[1], "SCALAR", 34963)
            if material == "Skin":  # the one textured material
                attributes["TEXCOORD_0"] = bin_.accessor(data["uv"].astype(np.float32), 5126, "VEC2", 34962)
            primitives.append({"attributes": attributes, "indices": indices,
                               "material": material_index[material]})
        meshes.append({"name": mesh_name, "primitives": primitives})
        # Skinned meshes at the scene's root (their node's transform is not applied).
        mesh_nodes.append(len(nodes))
        nodes.append({"name": mesh_name, "mesh": len(meshes) - 1, "skin": 0})

    camera_node = len(nodes)
    if facing_minus_z:
        # In front of the face, turned to look at it (180 degrees about y).
        nodes.append({"name": "Camera", "camera": 0, "translation": [0.0, 1.55, -1.2],
                      "rotation": [0.0, 1.0, 0.0, 0.0]})
    else:
        nodes.append({"name": "Camera", "camera": 0, "translation": [0.0, 1.55, 1.2]})
    # A nod of the head: the neck turns 10 degrees about x (the face's own x) and back.
    times = np.array([0.0, 0.5, 1.0], dtype=np.float32)
    half = np.radians(-10.0 if facing_minus_z else 10.0) / 2.0
    rotations = np.array([[0, 0, 0, 1], [np.sin(half), 0, 0, np.cos(half)], [0, 0, 0, 1]],
                         dtype=np.float32)
    t_acc = bin_.accessor(times, 5126, "SCALAR", bounds=True)
    r_acc = bin_.accessor(rotations, 5126, "VEC4")
    animation = {"name": "Nod", "samplers": [{"input": t_acc, "output": r_acc, "interpolation": "LINEAR"}],
                 "channels": [{"sampler": 0, "target": {"node": bone_node["neck"], "path": "rotation"}}]}

    texture_png = png(64, 64, skin_texture())
    image_view = bin_.view(texture_png)
    doc = {
        "asset": {"version": "2.0", "generator": "movemap scripts/make_character.py",
                  "copyright": "MakeHuman base mesh, CC0 1.0"},
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": [0, *mesh_nodes, camera_node]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "textures": [{"sampler": 0, "source": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
        "images": [{"name": "skin", "bufferView": image_view, "mimeType": "image/png"}],
        "skins": [skin],
        "animations": [animation],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.6, "znear": 0.05, "zfar": 100.0,
                                                           "aspectRatio": 1.0}}],
    }
    doc["accessors"] = bin_.accessors
    doc["bufferViews"] = bin_.views
    while len(bin_.data) % 4:
        bin_.data.append(0)
    doc["buffers"] = [{"byteLength": len(bin_.data)}]

    vrm = json.loads(json.dumps(doc))
    vrm["extensionsUsed"] = ["VRMC_vrm"]
    vrm["extensions"] = {"VRMC_vrm": {
        "specVersion": "1.0",
        "meta": {"name": "movemap test character", "version": "1", "authors": ["MakeHuman (CC0)"],
                 "copyrightInformation": "MakeHuman base mesh, CC0 1.0",
                 "licenseUrl": "https://vrm.dev/licenses/1.0/",
                 "avatarPermission": "everyone", "allowExcessivelyViolentUsage": True,
                 "allowExcessivelySexualUsage": False, "commercialUsage": "corporation",
                 "allowPoliticalOrReligiousUsage": True, "allowAntisocialOrHateUsage": False,
                 "creditNotation": "unnecessary", "allowRedistribution": True, "modification": "allowModificationRedistribution"},
        "humanoid": {"humanBones": {bone: {"node": bone_node[bone]} for bone, _, _ in BONES}},
    }}

    if facing_minus_z:
        return doc, vrm0(doc, bone_node, materials), bytes(bin_.data), None

    # The anchors, carried from MakeHuman's head (dm, its origin) into this frame (m, standing).
    with open(os.path.join(ROOT, "assets", "makehuman", "anchors.json")) as f:
        anchors = json.load(f)
    assert anchors.get("unit") == "dm", "assets/makehuman/anchors.json is in dm"
    anchors["points"] = {k: [v[0] * DM + stand[0], v[1] * DM + stand[1]]
                         for k, v in anchors["points"].items()}
    anchors["unit"] = "m"
    return doc, vrm, bytes(bin_.data), anchors


def vrm0(doc, bone_node, materials):
    """`doc` as a VRM 0.x avatar: the `VRM` extension as UniVRM 0.x writes it."""
    vrm = json.loads(json.dumps(doc))
    vrm["extensionsUsed"] = ["VRM"]
    vrm["extensions"] = {"VRM": {
        "exporterVersion": "movemap scripts/make_character.py",
        "specVersion": "0.0",
        "meta": {"title": "movemap test character (VRM 0.x)", "version": "1",
                 "author": "MakeHuman (CC0)", "contactInformation": "", "reference": "",
                 "texture": -1, "allowedUserName": "Everyone", "violentUssageName": "Allow",
                 "sexualUssageName": "Disallow", "commercialUssageName": "Allow",
                 "otherPermissionUrl": "", "licenseName": "CC0", "otherLicenseUrl": ""},
        "humanoid": {"humanBones": [{"bone": bone, "node": bone_node[bone], "useDefaultValues": True}
                                    for bone, _, _ in BONES],
                     "armStretch": 0.05, "legStretch": 0.05, "upperArmTwist": 0.5,
                     "lowerArmTwist": 0.5, "upperLegTwist": 0.5, "lowerLegTwist": 0.5,
                     "feetSpacing": 0, "hasTranslationDoF": False},
        "firstPerson": {"firstPersonBone": bone_node["head"],
                        "firstPersonBoneOffset": {"x": 0, "y": 0.06, "z": 0},
                        "meshAnnotations": [], "lookAtTypeName": "Bone",
                        **{f"lookAt{k}": {"curve": [0, 0, 0, 1, 1, 1, 1, 0], "xRange": 90,
                                          "yRange": 10}
                           for k in ("HorizontalInner", "HorizontalOuter", "VerticalDown",
                                     "VerticalUp")}},
        # What the avatar binds already is kept by a rig.
        "blendShapeMaster": {"blendShapeGroups": [
            {"name": "Neutral", "presetName": "neutral", "binds": [], "materialValues": [],
             "isBinary": False}]},
        "secondaryAnimation": {"boneGroups": [], "colliderGroups": []},
        "materialProperties": [{"name": m["name"], "shader": "VRM_USE_GLTFSHADER",
                                "renderQueue": -1, "floatProperties": {}, "vectorProperties": {},
                                "textureProperties": {}, "keywordMap": {}, "tagMap": {}}
                               for m in materials],
    }}
    return vrm


def glb(doc, data):
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(data), 0x004E4942) + data
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def main():
    base_obj = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "..", "shared", "data", "makehuman", "base.obj")
    doc, vrm, data, anchors = build(base_obj)
    _, vrm_turned, data_turned, _ = build(base_obj, facing_minus_z=True)
    os.makedirs(OUT, exist_ok=True)
    for name, content in (("character.glb", glb(doc, data)), ("character.vrm", glb(vrm, data)),
                          ("character-vrm0.vrm", glb(vrm_turned, data_turned)),
                          ("anchors.json", (json.dumps(anchors, indent=2) + "\n").encode())):
        tmp = os.path.join(OUT, name + ".tmp")
        with open(tmp, "wb") as f:
            f.write(content)
        os.replace(tmp, os.path.join(OUT, name))
        print(f"{name}: {len(content)} bytes")


if __name__ == "__main__":
    main()
