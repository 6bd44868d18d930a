"""The GLB export, read back by an independent reader (pygltflib)."""

from __future__ import annotations

import numpy as np
import pygltflib
from scipy.spatial.transform import Rotation

from dessin.formats import gltf
from dessin.model.body import default_model
from dessin.model.mannequin import default_mannequin

from independent import scalar_fk

from .conftest import standing

MODEL = default_model()


def world_nodes(g: pygltflib.GLTF2) -> dict[str, np.ndarray]:
    """Each node's world transform (4x4), composed down the node tree."""
    out = {}

    def visit(i, parent):
        n = g.nodes[i]
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(n.rotation or [0, 0, 0, 1]).as_matrix()
        m[:3, 3] = n.translation or [0, 0, 0]
        w = parent @ m
        out[n.name] = w
        for c in n.children or []:
            visit(c, w)

    for root in g.scenes[g.scene].nodes:
        visit(root, np.eye(4))
    return out


def load(tmp_path, pose):
    path = tmp_path / "p.glb"
    gltf.export(path, pose)
    return pygltflib.GLTF2().load(str(path))


def vertices(g, mesh_index, world) -> np.ndarray:
    pts = []
    blob = g.binary_blob()
    for prim in g.meshes[mesh_index].primitives:
        acc = g.accessors[prim.attributes.POSITION]
        view = g.bufferViews[acc.bufferView]
        data = np.frombuffer(blob, dtype="<f4", count=acc.count * 3, offset=view.byteOffset + (acc.byteOffset or 0)).reshape(-1, 3)
        assert np.allclose(data.min(0), acc.min, atol=1e-6) and np.allclose(data.max(0), acc.max, atol=1e-6)
        pts.append(data @ world[:3, :3].T + world[:3, 3])
    return np.concatenate(pts)


def test_the_glb_loads_with_every_body_and_plausible_geometry(tmp_path):
    g = load(tmp_path, standing())
    assert {n.name for n in g.nodes} == set(MODEL.body_names)
    count = sum(g.accessors[p.attributes.POSITION].count for m in g.meshes for p in m.primitives)
    assert count == default_mannequin().local.n_vertices
    world = world_nodes(g)
    allv = np.concatenate([vertices(g, i, world[n.name]) for i, n in enumerate(g.nodes)])
    # glTF is Y-up: the figure stands on y = 0 and is about 1.6 m tall.
    assert -0.01 < allv[:, 1].min() < 0.02
    assert 1.55 < allv[:, 1].max() < 1.66
    assert np.ptp(allv[:, 0]) < 0.6  # shoulders' width, arms at the sides
    head = world["head"][:3, 3]
    feet = [world["foot_l"][:3, 3], world["foot_r"][:3, 3]]
    assert all(head[1] > f[1] + 1.2 for f in feet)
    # The figure's left (+Y in the project) is glTF's +X; its front (+X) is glTF's +Z.
    assert world["hand_l"][0, 3] > 0 > world["hand_r"][0, 3]


def test_the_glb_follows_the_pose(tmp_path):
    g = load(tmp_path, standing(shoulder_l=(0, 0, -90)))  # left arm straight forward
    world = world_nodes(g)
    hand = world["hand_l"][:3, 3]
    shoulder = world["upper_arm_l"][:3, 3]
    assert hand[2] - shoulder[2] > 0.4  # forward is glTF +Z
    assert abs(hand[1] - shoulder[1]) < 0.05


def test_the_export_command(tmp_path):
    """The command writes the pose it is given: every body's node where scipy's forward kinematics
    puts that pose's body, in glTF's axes (the project's x, y, z as glTF's z, x, y)."""
    from dessin.cli import main
    from dessin.model.pose import load_pose

    assert main(["export", "glb", "pose1", "-o", str(tmp_path / "p.glb")]) == 0
    data = (tmp_path / "p.glb").read_bytes()
    assert data[:4] == b"glTF" and int.from_bytes(data[8:12], "little") == len(data)
    world = world_nodes(pygltflib.GLTF2().load(str(tmp_path / "p.glb")))
    pose = load_pose("pose1")
    _, origins = scalar_fk(pose.root_position, pose.root_rotation, pose.joints)
    to_gltf = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    for i, name in enumerate(MODEL.body_names):
        np.testing.assert_allclose(world[name][:3, 3], to_gltf @ origins[i], atol=1e-5, err_msg=name)
