"""glTF 2.0 binary (GLB) of the posed mannequin.

A small writer of our own (the format is a JSON chunk and a binary chunk);
pygltflib stays a test dependency, used to check our files independently.

Contents: one node per body, named as the body, in the body model's tree;
each node's transform is its joint's (translation = the joint centre in the
parent's frame, rotation = the joint rotation), so a 3D tool can re-pose the
parts. Each node carries its mannequin shapes in its own frame: one primitive
for the segment (material ``mannequin``) and one for the joint ball
(material ``joint``). Units are metres. glTF is Y-up with the asset facing
+Z; the project's world (X forward, Y left, Z up) maps as
``gltf = (y, z, x)``, a proper rotation, so the figure stands on glTF's
XZ plane facing +Z, its left towards +X.
"""

from __future__ import annotations

import json
import struct

import numpy as np
from scipy.spatial.transform import Rotation

from dessin import atomic
from dessin.model.body import BodyModel, default_model
from dessin.model.mannequin import BALL, Mannequin, default_mannequin, drawing_data
from dessin.model.mesh import Mesh
from dessin.model.pose import Pose
from dessin.model.rotation import matrix_from_euler_zxy

TO_GLTF = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # project world -> glTF axes
_FLOAT, _UINT = 5126, 5125
_ARRAY, _ELEMENTS = 34962, 34963


class _Bin:
    def __init__(self):
        self.data = bytearray()
        self.views, self.accessors = [], []

    def add(self, array: np.ndarray, kind: str, target: int) -> int:
        arr = np.ascontiguousarray(array, dtype="f4" if target == _ARRAY else "u4")
        while len(self.data) % 4:
            self.data.append(0)
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": arr.nbytes, "target": target})
        self.data += arr.tobytes()
        acc = {"bufferView": len(self.views) - 1, "componentType": _FLOAT if target == _ARRAY else _UINT, "count": int(len(arr) if kind != "SCALAR" else arr.size), "type": kind}
        if kind == "VEC3" and target == _ARRAY:
            acc["min"] = [float(v) for v in arr.min(0)]
            acc["max"] = [float(v) for v in arr.max(0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _primitive(buf: _Bin, m: Mesh, material: int) -> dict:
    pos = m.positions @ TO_GLTF.T
    nrm = m.normals @ TO_GLTF.T
    return {
        "attributes": {"POSITION": buf.add(pos, "VEC3", _ARRAY), "NORMAL": buf.add(nrm, "VEC3", _ARRAY)},
        "indices": buf.add(m.indices.reshape(-1), "SCALAR", _ELEMENTS),
        "material": material,
    }


def _submesh(man: Mannequin, keep: np.ndarray) -> Mesh:
    new_index = np.cumsum(keep) - 1
    faces = man.local.indices[np.all(keep[man.local.indices], axis=1)]
    return Mesh(man.local.positions[keep], man.local.normals[keep], new_index[faces])


def document(pose: Pose, model: BodyModel | None = None, mannequin: Mannequin | None = None) -> tuple[dict, bytes]:
    """The glTF JSON and binary buffer of ``pose``."""
    model = model or default_model()
    man = mannequin or default_mannequin()
    colors = drawing_data()["colors"]
    buf = _Bin()
    materials = [
        {"name": "mannequin", "pbrMetallicRoughness": {"baseColorFactor": [*colors["body"], 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.65}},
        {"name": "joint", "pbrMetallicRoughness": {"baseColorFactor": [*colors["ball"], 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.5}},
    ]
    local = matrix_from_euler_zxy(pose.joints)
    root_rot = matrix_from_euler_zxy(pose.root_rotation)
    nodes, meshes = [], []
    for i, name in enumerate(model.body_names):
        prims = []
        for kind_is_ball, material in ((False, 0), (True, 1)):
            keep = (man.body == i) & ((man.kind == BALL) == kind_is_ball)
            if keep.any():
                prims.append(_primitive(buf, _submesh(man, keep), material))
        meshes.append({"name": name, "primitives": prims})
        if i == 0:
            r, t = root_rot, pose.root_position
        else:
            r, t = local[i - 1], model.offset[i]
        q = Rotation.from_matrix(TO_GLTF @ r @ TO_GLTF.T).as_quat()  # (x, y, z, w), glTF's order
        node = {"name": name, "mesh": i, "translation": [float(v) for v in TO_GLTF @ t], "rotation": [float(v) for v in q]}
        kids = [k for k in range(model.n_bodies) if model.parent[k] == i]
        if kids:
            node["children"] = kids
        nodes.append(node)
    doc = {
        "asset": {"version": "2.0", "generator": "dessin"},
        "scene": 0,
        "scenes": [{"name": pose.name or "pose", "nodes": [0]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.data)}],
    }
    return doc, bytes(buf.data)


def encode(doc: dict, binary: bytes) -> bytes:
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return (
        struct.pack("<4sII", b"glTF", 2, total)
        + struct.pack("<I4s", len(js), b"JSON") + js
        + struct.pack("<I4s", len(binary), b"BIN\0") + binary
    )


def export(path, pose: Pose, model: BodyModel | None = None) -> None:
    atomic.write_bytes(path, encode(*document(pose, model)))
