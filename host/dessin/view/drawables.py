"""What the view shows, as plain arrays: the scene of one or two poses.

:func:`build_drawing` turns a pose (and optionally a suggested pose and its
statics) into drawable layers, independent of OpenGL:

- ``solid``: the figure (the suggested pose when there is one, else the input
  pose) with joint balls coloured by effort, the loads it carries (a box, a
  bag: view/props.py) and, with the statics shown, the contact points and the
  centre of mass's drop line;
- ``ghost``: the input pose, drawn translucent under the suggestion: the parts
  of it that moved (where the two poses agree it would be a fringe);
- ``props``: the furniture the pose leans on (desk, chair, wall), translucent,
  and ``prop_lines`` its edges;
- ``overlay``: flat translucent patches on the floor: the support polygon and
  the centre of mass's floor mark (statics);
- ``marks``: drawn through everything: force arrows, the centre of mass;
- ``lines``: the support polygon's outline; ``grid``: the floor grid (the
  renderer draws it or not: a view option, like the style);
- ``target_lines``: the pose's targets, drawn through everything in both
  styles: a small diamond at each held position (the target body's centre of
  mass in the input pose) with a line along each held world axis.

``show_statics=False`` leaves out the statics and nothing else (forces,
contact points, centre of mass, its drop line and floor mark, the support
polygon).

World frame (docs/DESIGN.md): X forward, Y left, Z up, metres. The floor is the
lowest horizontal contact plane of the pose (z = 0 when it has none). A
contact's plane passes through the body's lowest point along its normal
(docs/DESIGN.md); without statics the contact points drawn are the body's points
within ``ON_PLANE`` of that plane.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dessin.model import mesh as shapes
from dessin.view.props import scene_props
from dessin.model.body import BodyModel, default_model
from dessin.model.kinematics import Frames, forward, whole_body_com
from dessin.model.mannequin import BALL, Mannequin, default_mannequin, drawing_data
from dessin.model.pose import Pose
from dessin.optimize.objective import PoseStatics
from dessin.physics.constraints import compile_constraints
from dessin.model.strength import effort_color, effort_ratio

ON_PLANE = 0.02  # m: a contact point this close to the floor counts for the support polygon
HORIZONTAL = 0.95  # a contact normal with z above this is a floor-like plane
ARROW_M_PER_N = 0.45 / 517.0  # body weight (52.7 kg) draws as a 0.45 m arrow
GRID_STEP = 0.1  # m
GHOST_MOVED_M = 0.02  # a part of the ghost shows when some point of it is this far from the suggestion's
ARROW_RGBA = (0.05, 0.60, 0.66, 1.0)
COM_RADIUS = 0.028  # m: the centre-of-mass sign
TARGET_RGBA = (0.80, 0.16, 0.55, 1.0)  # a held target's mark: a colour no other mark uses
TARGET_REACH_M = 0.10  # a target's lines run this far either side of the held position, along each held axis
TARGET_MARK_M = 0.022  # the half size of the diamond at the held position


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
    props: Layer  # translucent furniture
    prop_lines: np.ndarray  # (E, 2, 3) the furniture's edges
    overlay: Layer
    marks: Layer  # drawn last, through the figure: force arrows, the centre of mass
    lines: np.ndarray  # (L, 2, 3) segment end points
    line_colors: np.ndarray  # (L, 4)
    grid: np.ndarray  # (G, 2, 3) the floor grid's segments
    grid_colors: np.ndarray  # (G, 4)
    bounds: np.ndarray  # (2, 3) the figures' bounding box (min, max)
    scene_bounds: np.ndarray  # (2, 3) the box around frame_points, down to the floor
    floor_z: float
    com: np.ndarray  # (3,)
    support: np.ndarray  # (S, 3) support polygon on the floor, counter-clockwise (may be empty)
    com_inside: bool | None
    planes: list[ContactPlane] = field(default_factory=list)
    furniture: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))  # (F, 2, 3) each piece's box
    frame_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # what a camera frames: figures, props, floor marks
    # For choosing a view: the solid figure's vertices, and which belong to a target's body or its parent.
    figure_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    figure_body: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # body index of each figure point
    facing: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))  # the way the figure faces: its pelvis's X
    focus: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    focus_limb: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    has_effort: bool = False  # joint balls coloured by effort (statics known)
    com_radius: float = 0.0  # the centre-of-mass sign's radius (0: not shown); line art draws it as a drafting mark
    target_lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))  # (T, 2, 3)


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


def _moved(ghost: Layer, shown: Layer, part: np.ndarray) -> Layer | None:
    """The ghost's parts that lie away from the same parts of the shown figure (the same mannequin,
    so vertex k is the same point of both): where the two poses agree the ghost would only be a
    fringe around the figure."""
    far = np.linalg.norm(ghost.positions - shown.positions[: len(ghost.positions)], axis=1) > GHOST_MOVED_M
    keep = np.isin(part, np.unique(part[far]))
    if not keep.any():
        return None
    index = np.cumsum(keep) - 1
    faces = ghost.indices[np.all(keep[ghost.indices], axis=1)]
    return Layer(ghost.positions[keep], ghost.normals[keep], ghost.colors[keep], ghost.ids[keep], index[faces])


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
    show_statics: bool = True,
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
    figure = _figure(man, frames, [*colors["body"], 1.0], ball_rgb, 1)
    solid = [figure]
    extra_id = len(man.part_names) + 1

    ghost_layer = input_layer = None
    if suggested is not None:  # the input frames the picture even when its ghost is hidden
        gframes = forward(model, pose.root_position, pose.root_rotation, pose.joints)
        rgba = [*colors["ghost"], colors["ghost_alpha"]]
        input_layer = _figure(man, gframes, rgba, np.broadcast_to(np.asarray(colors["ghost"]), (model.n_joints, 3)), 1)
        if ghost:
            ghost_layer = _moved(input_layer, figure, man.part)

    pos = figure.positions
    if input_layer is not None:
        pos = np.concatenate([pos, input_layer.positions])
    bounds = np.stack([pos.min(0), pos.max(0)])
    planes = contact_planes(model, pose, frames)
    floor_z = min((float(p.point[2]) for p in planes if p.horizontal), default=0.0)
    floors = [p for p in planes if p.horizontal and abs(p.point[2] - floor_z) < ON_PLANE]

    furniture, edges, boxes, extra_id = _props(model, pose, frames, [p for p in planes if not any(p is f for f in floors)], floor_z, figure.positions, man.body, solid, extra_id)
    com = whole_body_com(model, frames)[0]
    overlay, lines, line_colors = [], [], []
    grid, grid_colors = _grid(com[:2], max(1.0, 0.6 + 0.5 * np.ptp(bounds[:, :2], axis=0).max()), floor_z)
    marks = Layer.empty()
    support, com_inside = np.zeros((0, 3)), None
    if show_statics:
        arrows, extra_id = _contacts(statics, planes, solid, extra_id)
        marks = Layer.join(arrows + [_com_marker(com, COM_RADIUS, extra_id)])
        support, com_inside = _balance(com, floor_z, planes, floors, solid, overlay, lines, line_colors, extra_id)

    held = [model.body_index(t.body) for t in pose.targets]
    targets = target_marks(model, pose, gframes if suggested is not None else frames)
    framed = _framed(np.concatenate([pos, targets.reshape(-1, 3)]), [furniture, *solid[1:]], support)
    return Drawing(
        solid=Layer.join(solid),
        ghost=ghost_layer,
        props=furniture,
        prop_lines=edges,
        overlay=Layer.join(overlay),
        marks=marks,
        lines=np.concatenate(lines) if lines else np.zeros((0, 2, 3)),
        line_colors=np.concatenate(line_colors) if line_colors else np.zeros((0, 4)),
        grid=grid,
        grid_colors=grid_colors,
        bounds=bounds,
        scene_bounds=_scene_box(framed, floor_z),
        frame_points=framed,
        floor_z=floor_z,
        com=com,
        support=support,
        com_inside=com_inside,
        planes=planes,
        has_effort=statics is not None and statics.torque is not None,
        com_radius=COM_RADIUS if show_statics else 0.0,
        target_lines=targets,
        figure_points=figure.positions,
        figure_body=man.body,
        facing=frames.rotation[0, 0][:, 0],
        furniture=boxes,
        focus=np.isin(man.body, held),
        focus_limb=np.isin(man.body, [*held, *model.parent[held]]),
    )


def _framed(figures: np.ndarray, layers: list[Layer], support: np.ndarray) -> np.ndarray:
    """What a camera frames: the figures' vertices, the props and loads, the support polygon."""
    return np.concatenate([figures, support.reshape(-1, 3), *[la.positions for la in layers]])


def target_marks(model: BodyModel, pose: Pose, frames: Frames) -> np.ndarray:
    """Segments ``(T, 2, 3)`` marking the pose's targets where ``frames`` (the input pose) holds them."""
    segs = []
    diamond = np.concatenate([np.eye(3), -np.eye(3)]) * TARGET_MARK_M
    ring = [(0, 1), (1, 3), (3, 4), (4, 0), (0, 2), (1, 2), (3, 2), (4, 2), (0, 5), (1, 5), (3, 5), (4, 5)]
    for t in pose.targets:
        at = frames.com[0, model.body_index(t.body)]
        segs += [[at + diamond[a], at + diamond[b]] for a, b in ring]
        segs += [[at - TARGET_REACH_M * axis, at + TARGET_REACH_M * axis] for axis, held in zip(np.eye(3), t.axes) if held]
    return np.array(segs, dtype=float).reshape(-1, 2, 3)


def _scene_box(points: np.ndarray, floor_z: float) -> np.ndarray:
    """The box around ``points``, down to the floor."""
    lo = points.min(0)
    return np.stack([[lo[0], lo[1], min(lo[2], floor_z)], points.max(0)])


def _props(model, pose, frames, planes, floor_z, figure, figure_body, solid, extra_id) -> tuple[Layer, np.ndarray, np.ndarray, int]:
    """The props as layers: loads join ``solid``; the furniture (translucent) is returned with its
    edges and each piece's bounding box. One part number per cuboid."""
    furniture, edges, boxes = [], [np.zeros((0, 2, 3))], []
    for prop in scene_props(model, pose, frames, planes, floor_z, figure, figure_body):
        for part in prop.parts:
            layer = _layer(part, (*prop.rgb, prop.alpha), extra_id)
            (solid if prop.solid else furniture).append(layer)
            extra_id += 1
        if not prop.solid:
            pts = np.concatenate([part.positions for part in prop.parts])
            boxes.append([pts.min(0), pts.max(0)])
            edges += [shapes.cuboid_edges(part) for part in prop.parts]
    return Layer.join(furniture), np.concatenate(edges), np.array(boxes).reshape(-1, 2, 3), extra_id


def _contacts(statics, planes, solid, extra_id) -> tuple[list[Layer], int]:
    """Contact points (into ``solid``) and one arrow per contact: the resultant at the centre of pressure."""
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
    return arrows, extra_id + 2 + len(points)


def _balance(com, floor_z, planes, floors, solid, overlay, lines, line_colors, extra_id):
    """The centre of mass's drop line and floor mark and the support polygon; (support, com inside it)."""
    foot = np.array([com[0], com[1], floor_z])
    if com[2] - floor_z > 0.05:
        solid.append(_layer(shapes.arrow(com, foot + [0, 0, 0.004], 0.0035, head_fraction=0.04), (0.25, 0.25, 0.28, 1.0), extra_id + 1))
    on_floor = np.concatenate([p.touching for p in floors]) if floors else np.zeros((0, 3))
    on_floor = on_floor[np.abs(on_floor[:, 2] - floor_z) < ON_PLANE] if len(on_floor) else on_floor
    support = np.zeros((0, 3))
    com_inside = None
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
    return support, com_inside
