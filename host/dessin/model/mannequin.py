"""The mannequin: the drawable shape of the body model.

Built once from the body model's drawing geometry (``length``, ``radius``,
``axis`` per body, body.toml) and the dimensionless drawing modifiers of
``data/mannequin.toml``; then posed for any frames by moving each vertex with
its body (one batched product, no regeneration). Vertices are stored in their
body's frame (origin at the joint centre, axes parallel to the world in the
zero pose). Left-side entries of the drawing file are mirrored to the right
through the sagittal (XZ) plane, like the body file.

Every vertex knows its body, its *part* (a segment, a joint ball or an extra
shape, numbered for the outline renderer's edge detection) and, for joint
balls, its joint (for the effort colour).
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from dessin.model import sides
from dessin.model import mesh as shapes
from dessin.model.body import BodyModel, default_model
from dessin.model.kinematics import Frames

SEGMENT, BALL, EXTRA = 0, 1, 2  # vertex kinds


@functools.cache
def drawing_data() -> dict:
    text = resources.files("dessin").joinpath("data/mannequin.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def _left_of(name: str) -> tuple[str, bool]:
    """The drawing file's entry name for ``name`` and whether it is mirrored."""
    return sides.left_of(name), sides.side(name) == "r"


@dataclass(frozen=True, eq=False)
class Mannequin:
    local: shapes.Mesh  # every shape in its body's frame
    body: np.ndarray  # (N,) body index of each vertex
    part: np.ndarray  # (N,) part number of each vertex (segments, balls, extras)
    kind: np.ndarray  # (N,) SEGMENT, BALL or EXTRA
    joint: np.ndarray  # (N,) joint index for BALL vertices, -1 otherwise
    part_names: tuple[str, ...]

    def posed(self, frames: Frames, index: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """World positions and normals ``(N, 3)`` for pose ``index`` of ``frames``."""
        rot, org = frames.rotation[index], frames.origin[index]
        pos = np.empty_like(self.local.positions)
        nrm = np.empty_like(self.local.normals)
        for b, (lo, hi) in enumerate(self.body_slices):  # vertices are grouped by body
            r = rot[b].T
            pos[lo:hi] = self.local.positions[lo:hi] @ r + org[b]
            nrm[lo:hi] = self.local.normals[lo:hi] @ r
        return pos, nrm

    @functools.cached_property
    def body_slices(self) -> list[tuple[int, int]]:
        ends = np.searchsorted(self.body, np.arange(self.body.max() + 2))
        return [(int(ends[b]), int(ends[b + 1])) for b in range(len(ends) - 1)]

    def body_mesh(self, body: int) -> shapes.Mesh:
        """The shapes of one body, in its frame (for the GLB export)."""
        keep = self.body == body
        new_index = np.cumsum(keep) - 1
        faces = self.local.indices[np.all(keep[self.local.indices], axis=1)]
        return shapes.Mesh(self.local.positions[keep], self.local.normals[keep], new_index[faces])


@dataclass(frozen=True)
class Segment:
    """One body's rounded segment (:func:`dessin.model.mesh.ovoid`'s arguments), in its body's frame:
    what the mesh is made of and what the body's volume (:mod:`dessin.model.volume`) is fitted to."""

    start: np.ndarray
    end: np.ndarray
    radius: float
    roundness: float
    taper: float
    section: tuple[float, float, float]


def segment(model: BodyModel, i: int, data: dict | None = None) -> Segment:
    """Body ``i``'s segment from the drawing file (defaults, then its own entry, mirrored for the right)."""
    data = data or drawing_data()
    spec = dict(data["defaults"], **data.get("body", {}).get(_left_of(model.body_names[i])[0], {}))
    length, radius = model.length[i], model.radius[i]
    axis = model.axis[i] / np.linalg.norm(model.axis[i])
    _, mirrored = _left_of(model.body_names[i])
    shift = np.asarray(spec["offset_r"], dtype=float) * radius * (sides.SAGITTAL if mirrored else 1.0)
    return Segment(shift + spec["from"] * length * axis, shift + spec["to"] * length * axis,
                   spec["radius_scale"] * radius, spec["roundness"], spec["taper"], tuple(spec["section"]))


def _segment(model: BodyModel, i: int, data: dict, res: dict) -> shapes.Mesh:
    return _ovoid(segment(model, i, data), res)


def extras(model: BodyModel, data: dict | None = None) -> list[tuple[int, str, Segment]]:
    """``(body index, name, segment)`` of every extra shape of the drawing file, on both sides."""
    data = data or drawing_data()
    out = []
    for e in data.get("extra", []):
        for name in sorted({e["body"], sides.other(e["body"])}):
            i = model.body_index(name)
            radius = model.radius[i]
            m = sides.SAGITTAL if name.endswith("_r") else 1.0
            seg = Segment(np.asarray(e["start_r"]) * radius * m, np.asarray(e["end_r"]) * radius * m,
                          e.get("radius_scale", 0.2) * radius, e.get("roundness", 2.0), e.get("taper", 1.0),
                          tuple(e.get("section", (1.0, 1.0, 1.0))))
            out.append((i, f"{name}:{e['name']}", seg))
    return out


def _ovoid(s: Segment, res: dict) -> shapes.Mesh:
    return shapes.ovoid(s.start, s.end, s.radius, roundness=s.roundness, taper=s.taper, section=s.section, **res)


def joint_balls(model: BodyModel, data: dict | None = None) -> list[tuple[int, np.ndarray, float, tuple]]:
    """Each joint's ball, joint by joint: (its child body, its centre in the child's frame, its
    radius, its section), from the drawing file (mirrored for the right)."""
    data = data or drawing_data()
    out = []
    for j, jname in enumerate(model.joint_names):
        child = j + 1
        left, right = _left_of(jname)
        spec = data.get("joint", {}).get(left, {})
        r = data["defaults"]["joint_ball"] * spec.get("ball", 1.0) * model.radius[child]
        at = np.asarray(spec.get("at_r", (0.0, 0.0, 0.0)), dtype=float) * model.radius[child]
        out.append((child, at * sides.SAGITTAL if right else at, float(r), tuple(spec.get("section", (1.0, 1.0, 1.0)))))
    return out


def build_mannequin(model: BodyModel, data: dict | None = None, level: str = "picture") -> Mannequin:
    """The mannequin of ``model`` at a level of detail of the drawing file (``picture``, ``live``)."""
    data = data or drawing_data()
    defaults = data["defaults"]
    around, along = data.get("levels", {}).get(level, (defaults["around"], defaults["along"]))
    res = {"around": int(around), "along": int(along)}
    meshes, bodies, kinds, joints, names = [], [], [], [], []

    def add(m, body, kind, joint, name):
        meshes.append(m)
        bodies.append(body)
        kinds.append(kind)
        joints.append(joint)
        names.append(name)

    for i, name in enumerate(model.body_names):
        add(_segment(model, i, data, res), i, SEGMENT, -1, name)

    for j, (child, at, r, section) in enumerate(joint_balls(model, data)):
        if r <= 0:
            continue
        ball = shapes.sphere(at, r, section=section, around=res["around"], along=res["along"] // 2 * 2)
        add(ball, child, BALL, j, f"joint:{model.joint_names[j]}")

    for i, name, seg in extras(model, data):
        add(_ovoid(seg, res), i, EXTRA, -1, name)

    merged, source = shapes.merge(meshes)
    body = np.asarray(bodies)[source]
    order = np.argsort(body, kind="stable")  # group vertices by body for posing
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    local = shapes.Mesh(merged.positions[order], merged.normals[order], inverse[merged.indices])
    return Mannequin(
        local=local,
        body=body[order],
        part=source[order],
        kind=np.asarray(kinds)[source][order],
        joint=np.asarray(joints)[source][order],
        part_names=tuple(names),
    )


@functools.cache
def default_mannequin(level: str = "picture") -> Mannequin:
    return build_mannequin(default_model(), level=level)
