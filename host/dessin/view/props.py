"""Props: the things a pose leans on and carries, built from its contacts and loads.

A pose file says only which bodies touch which planes and which hands hold
how many kilograms; a picture needs objects an illustrator recognises:

- a *desk*: a horizontal contact above the floor (hands on it), a top with
  four legs, reaching away from the body;
- a *chair*: a horizontal contact above the floor touched by the thighs or
  the pelvis; its front is the shanks' contact plane when there is one; a
  seat, four legs and a backrest behind the body;
- a *wall*: any other plane that is not the floor, a slab from the floor up,
  behind the contact;
- a *box* between the hands when both hands carry loads, close together and
  clear of the body, sized by the loads' mass; else a *bag* hanging from
  each loaded hand's grasp point.

Sizes and colours are data (``data/props.toml``). Everything is cuboids, so
each prop's edges are its flat faces' creases (the outline style traces
them). Nothing here knows about OpenGL.
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.kinematics import Frames
from dessin.model.pose import Pose
from dessin.physics.constraints import compile_constraints
from dessin.model import mesh as shapes

SEAT_BODIES = ("pelvis", "thigh_l", "thigh_r")
SEAT_FRONT_BODIES = ("shank_l", "shank_r")
SAME_PLANE = 0.03  # m: contacts on parallel planes this close are one surface
UPRIGHT = 0.3  # a wall whose normal's z is below this stands on the floor


@functools.cache
def prop_data() -> dict:
    return tomllib.loads(resources.files("dessin").joinpath("data/props.toml").read_text(encoding="utf-8"))


@dataclass
class Prop:
    kind: str  # desk, chair, wall, box, bag
    parts: list[shapes.Mesh]  # cuboids, one part number each in the outline style
    rgb: tuple[float, float, float]
    alpha: float  # 1 for the loads (solid), below 1 for furniture (translucent)

    @property
    def solid(self) -> bool:
        return self.alpha >= 1.0


@dataclass(eq=False)
class Plane:
    """One surface of the scene: contacts on the same plane, grouped."""

    normal: np.ndarray  # (3,) unit, out of the surface towards the body
    horizontal: bool
    bodies: list[str]
    touching: np.ndarray  # (k, 3) the bodies' points on it, world

    @property
    def offset(self) -> float:
        return float(np.mean(self.touching @ self.normal))


def surfaces(planes) -> list[Plane]:
    """The contact planes (drawables.ContactPlane), same planes merged."""
    out: list[Plane] = []
    for p in planes:
        pts = p.touching if len(p.touching) else p.point[None]
        for s in out:
            if s.normal @ p.normal > 0.99 and abs(float(np.mean(pts @ s.normal)) - s.offset) < SAME_PLANE:
                s.bodies.append(p.body)
                s.touching = np.vstack([s.touching, pts])
                break
        else:
            out.append(Plane(p.normal, p.horizontal, [p.body], pts))
    return out


def _horizontal(v) -> np.ndarray:
    v = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


def _frame(forward) -> np.ndarray:
    """Rows: forward (horizontal), left, up."""
    f = _horizontal(forward)
    return np.stack([f, np.cross([0.0, 0.0, 1.0], f), [0.0, 0.0, 1.0]])


def _box(frame, lo, hi) -> shapes.Mesh:
    """A cuboid spanning ``lo``..``hi`` in the coordinates of ``frame``'s rows."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return shapes.cuboid(frame.T @ ((lo + hi) / 2), (hi - lo) / 2, frame)


def _legs(frame, x0, x1, y0, y1, z_floor, z_top, leg) -> list[shapes.Mesh]:
    inset = leg
    return [
        _box(frame, [x - leg / 2, y - leg / 2, z_floor], [x + leg / 2, y + leg / 2, z_top])
        for x in (x0 + inset, x1 - inset)
        for y in (y0 + inset, y1 - inset)
    ]


def desk(surface: Plane, towards_body, floor_z: float) -> Prop:
    d = prop_data()["desk"]
    frame = _frame(-np.asarray(towards_body))  # forward: away from the body
    local = surface.touching @ frame.T
    top_z = float(surface.touching[:, 2].min())  # the contact plane: through the lowest touching point
    x0 = local[:, 0].min() - d["margin_near"]
    x1 = x0 + d["depth"]
    mid = (local[:, 1].min() + local[:, 1].max()) / 2
    half = max(d["min_width"] / 2, (local[:, 1].max() - local[:, 1].min()) / 2 + d["margin_side"])
    y0, y1 = mid - half, mid + half
    top = _box(frame, [x0, y0, top_z - d["top"]], [x1, y1, top_z])
    legs = _legs(frame, x0, x1, y0, y1, floor_z, top_z - d["top"], d["leg"])
    return Prop("desk", [top, *legs], tuple(d["rgb"]), d["alpha"])


def chair(seat: Plane, front: Plane | None, forward, figure: np.ndarray, floor_z: float) -> Prop:
    """``forward``: the way the sitter faces; ``figure``: the figure's vertices (world) the backrest keeps clear of."""
    d = prop_data()["chair"]
    frame = _frame(front.normal if front is not None else forward)
    seat_z = float(seat.touching[:, 2].min())
    local = seat.touching @ frame.T
    x1 = float(np.min(front.touching @ frame[0])) if front is not None else float(local[:, 0].max())
    mid = (local[:, 1].min() + local[:, 1].max()) / 2
    half = max(d["width"] / 2, (local[:, 1].max() - local[:, 1].min()) / 2 + d["min_side"])
    y0, y1 = mid - half, mid + half
    # The backrest stands behind the body: as deep as the chair, or just behind the body's back.
    fl = figure @ frame.T
    beside = (fl[:, 2] > seat_z) & (fl[:, 2] < seat_z + d["back_height"]) & (fl[:, 1] > y0) & (fl[:, 1] < y1)
    x0 = x1 - d["depth"]
    if beside.any():
        x0 = min(x0, float(fl[beside, 0].min()) - d["back_gap"])
    seat_box = _box(frame, [x0, y0, seat_z - d["seat"]], [x1, y1, seat_z])
    back = _box(frame, [x0 - d["back_thickness"], y0, seat_z - d["seat"]], [x0, y1, seat_z + d["back_height"]])
    legs = _legs(frame, x0 - d["back_thickness"], x1, y0, y1, floor_z, seat_z - d["seat"], d["leg"])
    return Prop("chair", [seat_box, back, *legs], tuple(d["rgb"]), d["alpha"])


def wall(surface: Plane, figure: np.ndarray, floor_z: float) -> Prop:
    """A slab behind the contact plane, wider than the figure: standing on the floor when the plane
    is upright (within UPRIGHT), else a board centred on the contacts (a ramp, a slanted wall)."""
    d = prop_data()["wall"]
    n = surface.normal
    upright = abs(n[2]) < UPRIGHT
    frame = _frame(-n) if upright else np.stack([-n, *shapes.frame_of(-n)[:2]])  # rows: into the wall, across, up it
    local, fl = surface.touching @ frame.T, figure @ frame.T
    x0 = float(local[:, 0].mean())
    y_lo = min(local[:, 1].min(), fl[:, 1].min()) - d["margin_side"]
    y_hi = max(local[:, 1].max(), fl[:, 1].max()) + d["margin_side"]
    if upright:
        z_lo, z_hi = floor_z, max(floor_z + d["height"], local[:, 2].max() + d["above_contact"])
    else:
        z_lo, z_hi = local[:, 2].min() - d["height"] / 2, local[:, 2].max() + d["height"] / 2
    slab = _box(frame, [x0, y_lo, z_lo], [x0 + d["thickness"], y_hi, z_hi])
    return Prop("wall", [slab], tuple(d["rgb"]), d["alpha"])


def _inside(points: np.ndarray, frame, lo, hi) -> np.ndarray:
    p = points @ frame.T
    return np.all((p > lo) & (p < hi), axis=1)


def loads(model: BodyModel, pose: Pose, frames: Frames, figure: np.ndarray, figure_body: np.ndarray) -> list[Prop]:
    """A box between the two hands, or a bag on each loaded body (see the module docstring)."""
    c = compile_constraints(pose, model)
    if not len(c.load_body):
        return []
    data = prop_data()
    at = c.loads_world(frames)[0]  # (L, 3)
    names = [model.body_names[b] for b in c.load_body]
    if sorted(names) == ["hand_l", "hand_r"]:
        box = _carried_box(model, at, c.load_mass.sum(), frames, figure, figure_body, data["box"])
        if box is not None:
            return [box]
    return [_bag(p, m, frames.origin[0, 0], data["bag"]) for p, m in zip(at, c.load_mass)]


def _carried_box(model, at, mass, frames, figure, figure_body, d) -> Prop | None:
    gap = float(np.linalg.norm(at[0] - at[1]))
    if gap > d["max_hand_gap"]:
        return None
    across = (at[1] - at[0]) / gap
    forward = _horizontal(at.mean(0) - frames.origin[0, 0])
    forward = forward - (forward @ across) * across
    forward /= np.linalg.norm(forward)
    frame = np.stack([forward, across, np.cross(forward, across)])
    if frame[2, 2] < 0:  # keep the box's up upwards (a right-handed frame either way)
        frame[1:] = -frame[1:]
    side = float(np.clip(np.sqrt(mass / d["density"] / gap), d["min_side"], d["max_side"]))
    centre = at.mean(0) @ frame.T
    lo, hi = centre - [side / 2, gap / 2, side / 2], centre + [side / 2, gap / 2, side / 2]
    holders = [model.body_index(n) for n in ("hand_l", "hand_r", "forearm_l", "forearm_r")]
    others = ~np.isin(figure_body, holders)
    if _inside(figure[others], frame, lo, hi).any():
        return None  # it would go through the body: not a carried box
    return Prop("box", [_box(frame, lo, hi)], tuple(d["rgb"]), 1.0)


def _bag(point, mass, pelvis, d) -> Prop:
    frame = _frame([1.0, 0.0, 0.0])
    aspect = np.asarray(d["aspect"], float)
    size = aspect * (mass / d["density"] / aspect.prod()) ** (1 / 3)
    p = point @ frame.T
    outward = np.sign(p[1] - pelvis @ frame[1]) or 1.0  # hangs beside the leg, not through it
    y = p[1] + outward * size[1] / 2
    top = p[2] - d["handle"]
    body = _box(frame, [p[0] - size[0] / 2, y - size[1] / 2, top - size[2]], [p[0] + size[0] / 2, y + size[1] / 2, top])
    handle = _box(frame, [p[0] - 0.006, y - 0.006, top], [p[0] + 0.006, y + 0.006, p[2]])
    return Prop("bag", [body, handle], tuple(d["rgb"]), 1.0)


def scene_props(model: BodyModel, pose: Pose, frames: Frames, planes, floor_z: float, figure: np.ndarray, figure_body: np.ndarray) -> list[Prop]:
    """Every prop of the scene of ``pose`` shown in ``frames``; ``planes``: its contact planes but the floor's."""
    found = surfaces(planes)
    horizontal = [s for s in found if s.horizontal]
    seats = [s for s in horizontal if set(s.bodies) & set(SEAT_BODIES)]
    upright = [s for s in found if not s.horizontal]
    forward = frames.rotation[0, 0][:, 0]  # the pelvis's X: the way the body faces
    props: list[Prop] = []
    for seat in seats:
        # The shanks against upright planes facing the way the sitter faces: the seat's front
        # (both legs' planes as one; the front is at the rearmost of their points, so no shank goes into the seat).
        fronts = [s for s in upright if set(s.bodies) <= set(SEAT_FRONT_BODIES) and s.normal @ forward > 0.5]
        front = None
        if fronts:
            front = Plane(fronts[0].normal, False, [b for s in fronts for b in s.bodies], np.vstack([s.touching for s in fronts]))
            upright = [s for s in upright if s not in fronts]
        props.append(chair(seat, front, forward, figure, floor_z))
    com_xy = figure.mean(0)
    for top in horizontal:
        if top not in seats:
            props.append(desk(top, com_xy - top.touching.mean(0), floor_z))
    props += [wall(s, figure, floor_z) for s in upright]
    props += loads(model, pose, frames, figure, figure_body)
    return props
