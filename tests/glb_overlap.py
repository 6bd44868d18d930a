"""How far the parts of a pose's exported GLB mannequin overlap (trimesh reads the file).

A *part* is one connected piece of a body's mesh (its segment, a joint ball, the
nose), taken as its convex hull. The depth of part A in part B is the deepest of
A's vertices inside B's hull (its distance to the nearest face plane), and a
pair's overlap the larger of its two depths. Parts of one body, or of a parent
and its child, are adjacent and not measured.
"""

from __future__ import annotations

import io

import numpy as np
import trimesh

from dessin.formats import gltf
from dessin.model.body import default_model
from dessin.model.pose import Pose

MIN_VERTICES = 8


def parts(pose: Pose) -> list[tuple[str, trimesh.Trimesh]]:
    """``(body, convex hull in the world)`` of every part of ``pose``'s GLB, in one fixed order."""
    data = gltf.encode(*gltf.document(pose))
    scene = trimesh.load(io.BytesIO(data), file_type="glb", force="scene")
    out = []
    for node in sorted(scene.graph.nodes_geometry):
        transform, geometry = scene.graph[node]
        mesh = scene.geometry[geometry].copy()
        mesh.merge_vertices()  # the GLB's primitives repeat vertices at seams
        mesh.apply_transform(transform)
        body = node.rsplit("_", 1)[0]  # trimesh names a body's primitives BODY_1, BODY_2
        for piece in mesh.split(only_watertight=False):
            if len(piece.vertices) >= MIN_VERTICES:  # not a pole's sliver cut off a shape's tip
                out.append((body, piece.convex_hull))
    return out


def depth(points: np.ndarray, hull: trimesh.Trimesh) -> float:
    """The deepest of ``points`` inside ``hull`` (m; 0 when none is inside)."""
    normals = hull.face_normals
    offsets = np.einsum("fi,fi->f", normals, hull.triangles[:, 0])
    inside = offsets[None, :] - points @ normals.T  # (points, faces), all >= 0 inside
    return float(max(0.0, inside.min(axis=1).max()))


def overlaps(pose: Pose) -> dict[tuple[int, int], float]:
    """Overlap (m) of every pair of non-adjacent parts, keyed by their indices in :func:`parts`."""
    model = default_model()
    ps = parts(pose)
    index = [model.body_index(b) for b, _ in ps]
    adjacent = {(int(model.parent[i]), i) for i in range(1, model.n_bodies)}
    out = {}
    for a in range(len(ps)):
        for b in range(a + 1, len(ps)):
            x, y = index[a], index[b]
            if x == y or (x, y) in adjacent or (y, x) in adjacent:
                continue
            ha, hb = ps[a][1], ps[b][1]
            if not np.all(ha.bounds[0] <= hb.bounds[1]) or not np.all(hb.bounds[0] <= ha.bounds[1]):
                out[(a, b)] = 0.0  # bounding boxes apart
                continue
            out[(a, b)] = max(depth(ha.vertices, hb), depth(hb.vertices, ha))
    return out


def worst_gain(pose: Pose, zero: dict[tuple[int, int], float]) -> tuple[float, tuple[int, int] | None]:
    """The largest overlap of ``pose`` beyond the zero pose's (``zero``, :func:`overlaps` of
    it), and its pair."""
    over = overlaps(pose)
    gains = {k: v - zero.get(k, 0.0) for k, v in over.items()}
    key = max(gains, key=gains.get) if gains else None
    return (gains[key], key) if key is not None else (0.0, None)
