"""What the view shows, as plain arrays: the scene of one or two poses.

:func:`build_drawing` turns a pose (and optionally a suggested pose and its
statics) into drawable layers, independent of OpenGL:

- ``solid``: the figure (the suggested pose when there is one, else the input
  pose) with joint balls coloured by effort, force arrows at the contact
  points, the whole-body centre of mass and its drop line;
- ``ghost``: the input pose, drawn translucent over the suggestion;
- ``overlay``: flat translucent patches: the support polygon on the floor, the
  non-floor contact surfaces, the COM's floor mark;
- ``lines``: the floor grid and outlines.

World frame (docs/DESIGN.md): X forward, Y left, Z up, metres. The floor is the
lowest horizontal contact plane of the pose (z = 0 when it has none); other
contact planes are drawn as patches around their contact points. A contact's
plane passes through the body's lowest point along its normal (docs/DESIGN.md);
without statics the contact points drawn are the body's points within
``ON_PLANE`` of that plane.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dessin.view import mesh as shapes
from dessin.model.body import BodyModel, default_model
from dessin.model.kinematics import Frames, forward, whole_body_com
from dessin.view.mannequin import BALL, Mannequin, default_mannequin, drawing_data
from dessin.model.pose import Pose
from dessin.optimize.objective import PoseStatics
from dessin.physics.constraints import compile_constraints
from dessin.model.strength import effort_color, effort_ratio

ON_PLANE = 0.02  # m: a contact point this close to the floor counts for the support polygon
HORIZONTAL = 0.95  # a contact normal with z above this is a floor-like plane
ARROW_M_PER_N = 0.45 / 517.0  # body weight (52.7 kg) draws as a 0.45 m arrow
GRID_STEP = 0.1  # m
ARROW_RGBA = (0.05, 0.60, 0.66, 1.0)


@dataclass
class Layer:
    positions: np.ndarray  # (N, 3) world
    normals: np.ndarray  # (N, 3)
    colors: np.ndarray  # (N, 4) RGBA
    ids: np.ndarray  # (N,) part number, for the outline style's edges (0 = none)
    indices: np.ndarray  # (M, 3)

    @staticmethod
    def empty() -> "Layer":
        z = np.zeros((0, 3))
        return Layer(z, z, np.zeros((0, 4)), np.zeros(0), np.zeros((0, 3), dtype=np.int64))

    @staticmethod
    def join(layers: list["Layer"]) -> "Layer":
        layers = [la for la in layers if len(la.positions)]
        if not layers:
            return Layer.empty()
        offs = np.cumsum([0] + [len(la.positions) for la in layers[:-1]])
        return Layer(
            np.concatenate([la.positions for la in layers]),
            np.concatenate([la.normals for la in layers]),
            np.concatenate([la.colors for la in layers]),
            np.concatenate([la.ids for la in layers]),
            np.concatenate([la.indices + o for la, o in zip(layers, offs)]),
        )


def _layer(m: shapes.Mesh, rgba, part_id: float) -> Layer:
    n = m.n_vertices
    return Layer(m.positions, m.normals, np.broadcast_to(np.asarray(rgba, float), (n, 4)).copy(), np.full(n, float(part_id)), m.indices)


@dataclass
class ContactPlane:
    body: str
    normal: np.ndarray  # (3,)
    point: np.ndarray  # (3,) a point of the plane
    touching: np.ndarray  # (k, 3) the body's points on the plane, world

    @property
    def horizontal(self) -> bool:
        return self.normal[2] > HORIZONTAL


@dataclass
class Drawing:
    solid: Layer
    ghost: Layer | None
    overlay: Layer
    marks: Layer  # drawn last, through the figure: force arrows, the centre of mass
    lines: np.ndarray  # (L, 2, 3) segment end points
    line_colors: np.ndarray  # (L, 4)
    bounds: np.ndarray  # (2, 3) figure bounding box (min, max), for the camera
    floor_z: float
    com: np.ndarray  # (3,)
    support: np.ndarray  # (S, 3) support polygon on the floor, counter-clockwise (may be empty)
    com_inside: bool | None
    planes: list[ContactPlane] = field(default_factory=list)
    has_effort: bool = False  # joint balls coloured by effort (statics known)


def contact_planes(model: BodyModel, pose: Pose, frames: Frames) -> list[ContactPlane]:
    """The contact planes of ``pose`` (through its contact points as they are in ``pose``) and
    the points that touch them in the pose of ``frames`` (e.g. a suggestion)."""
    compiled = compile_constraints(pose, model)
    world = compiled.points_world(frames)[0]  # (K, 3)
    out = []
    for c in range(compiled.n_contacts):
        n = compiled.contact_normal[c]
        touching = world[compiled.point_contact == c]
        centre = touching.mean(0) if len(touching) else frames.origin[0, compiled.contact_body[c]]
        point = centre - (centre @ n - compiled.contact_offset[c]) * n
        out.append(ContactPlane(model.body_names[compiled.contact_body[c]], n, point, touching))
    return out


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Indices of the convex hull of ``(n, 2)`` points, counter-clockwise (Andrew's monotone chain)."""
    pts = np.asarray(points, dtype=float)
    order = sorted(range(len(pts)), key=lambda k: (pts[k, 0], pts[k, 1]))
    if len(order) < 3:
        return np.array(order, dtype=int)

    def cross(o, a, b):
        return (pts[a, 0] - pts[o, 0]) * (pts[b, 1] - pts[o, 1]) - (pts[a, 1] - pts[o, 1]) * (pts[b, 0] - pts[o, 0])

    def chain(seq):
        h = []
        for k in seq:
            while len(h) >= 2 and cross(h[-2], h[-1], k) <= 1e-12:
                h.pop()
            h.append(k)
        return h

    lower, upper = chain(order), chain(order[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=int)


def inside_polygon(p: np.ndarray, poly: np.ndarray) -> bool:
    """Whether 2-D point ``p`` lies inside the counter-clockwise convex polygon ``poly``."""
    if len(poly) < 3:
        return False
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[0] - a[:, 0])
    return bool(np.all(cross >= 0))


def _figure(man: Mannequin, frames: Frames, rgba_body, ball_rgb, id_base: int) -> Layer:
    pos, nrm = man.posed(frames)
    colors = np.empty((len(pos), 4))
    colors[:] = rgba_body
    balls = man.kind == BALL
    colors[balls, :3] = ball_rgb[man.joint[balls]]
    return Layer(pos, nrm, colors, man.part + float(id_base), man.local.indices)


def _grid(center_xy, half: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(half / GRID_STEP))
    c = np.round(np.asarray(center_xy) / GRID_STEP) * GRID_STEP
    ticks = np.arange(-n, n + 1) * GRID_STEP
    lines, colors = [], []
    for k, t in zip(range(-n, n + 1), ticks):
        major = k % 5 == 0
        col = (0.55, 0.58, 0.62, 0.9) if major else (0.72, 0.74, 0.77, 0.7)
        lines.append([[c[0] + t, c[1] - half, z], [c[0] + t, c[1] + half, z]])
        lines.append([[c[0] - half, c[1] + t, z], [c[0] + half, c[1] + t, z]])
        colors += [col, col]
    return np.array(lines), np.array(colors)


def _ring(points: np.ndarray, rgba) -> tuple[np.ndarray, np.ndarray]:
    seg = np.stack([points, np.roll(points, -1, axis=0)], axis=1)
    return seg, np.broadcast_to(np.asarray(rgba, float), (len(seg), 4))


def _com_marker(com, radius: float, part_id: int) -> Layer:
    """The usual centre-of-mass sign: a sphere in alternating dark and light octants."""
    m = shapes.sphere(com, radius, around=24, along=12)
    d = m.positions - com
    octant = (d[:, 0] > 0) ^ (d[:, 1] > 0) ^ (d[:, 2] > 0)
    layer = _layer(m, (0.1, 0.1, 0.12, 1.0), part_id)
    layer.colors[octant, :3] = (0.97, 0.97, 0.95)
    return layer


def build_drawing(
    pose: Pose,
    suggested: Pose | None = None,
    *,
    statics: PoseStatics | None = None,
    ghost: bool = True,
    model: BodyModel | None = None,
    mannequin: Mannequin | None = None,
) -> Drawing:
    """The scene of ``pose`` (ghosted under ``suggested`` when given).

    ``statics`` belongs to the solid figure (the suggestion if any).
    """
    model = model or default_model()
    man = mannequin or default_mannequin()
    colors = drawing_data()["colors"]
    shown = suggested if suggested is not None else pose
    frames = forward(model, shown.root_position, shown.root_rotation, shown.joints)

    ball_rgb = np.broadcast_to(np.asarray(colors["ball"], float), (model.n_joints, 3))
    if statics is not None and statics.torque is not None:
        ball_rgb = effort_color(effort_ratio(model, statics.torque, statics.passive))
    solid = [_figure(man, frames, [*colors["body"], 1.0], ball_rgb, 1)]
    extra_id = len(man.part_names) + 1

    ghost_layer = input_layer = None
    if suggested is not None:  # the input frames the picture even when its ghost is hidden
        gframes = forward(model, pose.root_position, pose.root_rotation, pose.joints)
        rgba = [*colors["ghost"], colors["ghost_alpha"]]
        input_layer = _figure(man, gframes, rgba, np.broadcast_to(np.asarray(colors["ghost"]), (model.n_joints, 3)), 1)
        if ghost:
            ghost_layer = input_layer

    pos = solid[0].positions
    if input_layer is not None:
        pos = np.concatenate([pos, input_layer.positions])
    bounds = np.stack([pos.min(0), pos.max(0)])
    planes = contact_planes(model, pose, frames)
    floor_z = min((float(p.point[2]) for p in planes if p.horizontal), default=0.0)
    floors = [p for p in planes if p.horizontal and abs(p.point[2] - floor_z) < ON_PLANE]

    # Contact points, and one arrow per contact: the resultant at the centre of pressure.
    if statics is not None:
        points, forces = np.asarray(statics.points), np.asarray(statics.forces)
        which = np.asarray(statics.contact) if statics.contact is not None else np.arange(len(points))
    else:
        points = np.concatenate([p.touching for p in planes]) if planes else np.zeros((0, 3))
        forces = np.zeros_like(points)
        which = np.concatenate([np.full(len(p.touching), c) for c, p in enumerate(planes)]) if planes else np.zeros(0, int)
    arrows = []
    for p in points:
        solid.append(_layer(shapes.sphere(p, 0.011, around=12, along=6), (0.10, 0.45, 0.55, 1.0), extra_id))
    for k, c in enumerate(np.unique(which)):
        f = forces[which == c]
        total = f.sum(0)
        w = np.linalg.norm(f, axis=1)
        if np.linalg.norm(total) * ARROW_M_PER_N < 0.01 or w.sum() <= 0:
            continue
        centre = (w[:, None] * points[which == c]).sum(0) / w.sum()
        arrows.append(_layer(shapes.arrow(centre, centre + total * ARROW_M_PER_N, 0.008), ARROW_RGBA, extra_id + 1 + k))
    extra_id += 2 + len(points)

    # Whole-body centre of mass, its drop line and floor mark, the support polygon.
    com = whole_body_com(model, frames)[0]
    marks = Layer.join(arrows + [_com_marker(com, 0.028, extra_id)])
    foot = np.array([com[0], com[1], floor_z])
    if com[2] - floor_z > 0.05:
        solid.append(_layer(shapes.arrow(com, foot + [0, 0, 0.004], 0.0035, head_fraction=0.04), (0.25, 0.25, 0.28, 1.0), extra_id + 1))
    on_floor = np.concatenate([p.touching for p in floors]) if floors else np.zeros((0, 3))
    on_floor = on_floor[np.abs(on_floor[:, 2] - floor_z) < ON_PLANE] if len(on_floor) else on_floor
    support = np.zeros((0, 3))
    com_inside = None
    overlay = []
    lines, line_colors = [_grid(com[:2], max(1.0, 0.6 + 0.5 * np.ptp(bounds[:, :2], axis=0).max()), floor_z)], []
    line_colors = [lines[0][1]]
    lines = [lines[0][0]]
    if len(on_floor) >= 3:
        hull = convex_hull_2d(on_floor[:, :2])
        if len(hull) >= 3:
            support = np.column_stack([on_floor[hull, :2], np.full(len(hull), floor_z + 0.002)])
            if len(floors) == len(planes):  # with other supports the floor polygon is not the whole story
                com_inside = inside_polygon(com[:2], support[:, :2])
            overlay.append(_layer(shapes.polygon(support, (0, 0, 1)), (0.20, 0.62, 0.40, 0.30), extra_id + 2))
            seg, col = _ring(support, (0.12, 0.45, 0.28, 1.0))
            lines.append(seg)
            line_colors.append(col)
    mark = (0.15, 0.55, 0.30, 0.9) if com_inside in (True, None) else (0.85, 0.15, 0.12, 0.9)
    overlay.append(_layer(shapes.disc(foot + [0, 0, 0.003], (0, 0, 1), 0.03), mark, extra_id + 3))

    for p in planes:
        if p.horizontal and abs(p.point[2] - floor_z) < ON_PLANE:
            continue
        u, v, _ = shapes.frame_of(p.normal)
        c = p.point + 0.002 * p.normal
        corners = np.array([c + 0.22 * (a * u + b * v) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        if np.dot(np.cross(corners[1] - corners[0], corners[2] - corners[0]), p.normal) < 0:
            corners = corners[::-1]
        overlay.append(_layer(shapes.polygon(corners, p.normal), (0.55, 0.60, 0.70, 0.35), extra_id + 4))
        seg, col = _ring(corners, (0.40, 0.44, 0.52, 1.0))
        lines.append(seg)
        line_colors.append(col)

    return Drawing(
        solid=Layer.join(solid),
        ghost=ghost_layer,
        overlay=Layer.join(overlay),
        marks=marks,
        lines=np.concatenate(lines),
        line_colors=np.concatenate(line_colors),
        bounds=bounds,
        floor_z=floor_z,
        com=com,
        support=support,
        com_inside=com_inside,
        planes=planes,
        has_effort=statics is not None and statics.torque is not None,
    )
