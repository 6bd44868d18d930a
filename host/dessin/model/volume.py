"""The body's volume: spheres fitted inside the mannequin's segments, one geometry for all.

Each body's segment (:func:`dessin.model.mannequin.segment`, the shape the
pictures and the glTF export draw) is filled by a row of spheres along its
axis, each as large as fits inside the ovoid at its place; a segment broader
one way than the other (the pelvis, the chest, a flat hand) gets two more rows
beside the middle one. Spheres are what keeps the optimizer's distances smooth: two spheres
keep apart when their centres are at least the sum of their radii apart.

:func:`sphere_pairs` chooses the pairs that matter: spheres of two bodies that
are not parent and child, and that come closer than their radii in at least
one of a fixed set of random poses within the ranges of motion ("can meet").
A pair that already overlaps in the zero pose (the thighs at the crotch, the
upper arm against the chest) may overlap as much as it does there, no more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.model import sides
from dessin.model.body import BodyModel
from dessin.model.kinematics import Frames, forward
from dessin.model.mannequin import drawing_data, extras, segment
from dessin.model.mesh import frame_of, ovoid_radius

ROWS_AT = 1.15  # a section this much broader one way than the other gets two more rows of spheres
ROW_OFFSET = 0.8  # of (broad - narrow) semi-axis: the rows' centres, inside the ellipse's ends
SPACING = 1.0  # sphere centres about this many (narrow) radii apart along a segment
MAX_ALONG = 6
REACH_SAMPLES = 400  # random poses within the ranges of motion that decide which pairs can meet
REACH_SEED = 0


@dataclass(frozen=True, eq=False)
class Spheres:
    """S spheres: ``body`` (S,) index, ``centre`` (S, 3) in the body's frame (m), ``radius`` (S,) m."""

    body: np.ndarray
    centre: np.ndarray
    radius: np.ndarray

    def world(self, frames: Frames) -> np.ndarray:
        """Centres in the world, (B, S, 3)."""
        rot = frames.rotation[:, self.body]  # (B, S, 3, 3)
        return np.einsum("bsij,sj->bsi", rot, self.centre) + frames.origin[:, self.body]


@dataclass(frozen=True, eq=False)
class Pairs:
    """M sphere pairs that may not overlap: sphere indices ``a``, ``b`` (M,), and ``gap`` (M,),
    the least distance of their centres (the radii's sum, or less where the zero pose has less)."""

    a: np.ndarray
    b: np.ndarray
    gap: np.ndarray


def _inscribed(seg, t: float, off: float, length: float, narrow: float, broad: float) -> float:
    """The radius of the largest sphere inside the segment's ovoid centred at fraction ``t`` of
    its axis, ``off`` from the axis along the broad direction: the least distance from there to
    the surface's rings, each an ellipse (semi-axes the ring's radius times broad and narrow)."""
    tt = np.linspace(0.0, 1.0, 201)[:, None]
    phi = np.linspace(0.0, 2.0 * np.pi, 91)[None, :]
    ring = ovoid_radius(tt, seg.radius, seg.roundness, seg.taper)
    across = np.hypot(ring * broad * np.cos(phi) - off, ring * narrow * np.sin(phi))
    return float(np.sqrt((length * (tt - t)) ** 2 + across**2).min())


def _body_spheres(seg) -> tuple[list[np.ndarray], list[float]]:
    axis = seg.end - seg.start
    length = float(np.linalg.norm(axis))
    u, v, _ = frame_of(axis)
    section = np.asarray(seg.section, dtype=float)
    su, sv = float(np.linalg.norm(section * u)), float(np.linalg.norm(section * v))
    narrow, broad = min(su, sv), max(su, sv)
    broad_dir = u if su >= sv else v
    n = int(np.clip(np.ceil(length / (SPACING * seg.radius * narrow)), 2, MAX_ALONG))
    t = (np.arange(n) + 0.5) / n
    centres, radii = [], []
    for tk in t:
        c = seg.start + tk * axis
        rows = broad > ROWS_AT * narrow
        off = ROW_OFFSET * (broad - narrow) * float(ovoid_radius(tk, seg.radius, seg.roundness, seg.taper)) if rows else 0.0
        r = _inscribed(seg, tk, off, length, narrow, broad)
        centres.append(c)
        radii.append(_inscribed(seg, tk, 0.0, length, narrow, broad))
        if rows:
            centres += [c + off * broad_dir, c - off * broad_dir]
            radii += [r, r]
    return centres, radii


def fit(model: BodyModel, data: dict | None = None) -> Spheres:
    """The spheres of every body of ``model``, fitted to its mannequin segment."""
    data = data or drawing_data()
    shapes = [(i, segment(model, i, data)) for i in range(model.n_bodies)]
    shapes += [(i, seg) for i, _, seg in extras(model, data)]  # the nose, the brows, the toe boxes
    body, centre, radius = [], [], []
    for i, seg in sorted(shapes, key=lambda s: s[0]):  # grouped by body (the mirror index needs it)
        c, r = _body_spheres(seg)
        body += [i] * len(c)
        centre += c
        radius += r
    return Spheres(np.array(body, dtype=int), np.array(centre, dtype=float), np.array(radius, dtype=float))


def _random_poses(model: BodyModel, n: int, seed: int) -> np.ndarray:
    lo, hi = model.joint_range[..., 0], model.joint_range[..., 1]
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, *lo.shape))


def sphere_pairs(model: BodyModel, spheres: Spheres) -> Pairs:
    """The sphere pairs that can meet (module doc), with their least distances."""
    adjacent = {(int(model.parent[i]), i) for i in range(1, model.n_bodies)}
    ia, ib = np.triu_indices(len(spheres.body), k=1)
    ba, bb = spheres.body[ia], spheres.body[ib]
    keep = (ba != bb) & np.array([(x, y) not in adjacent and (y, x) not in adjacent for x, y in zip(ba, bb)])
    ia, ib = ia[keep], ib[keep]
    touch = spheres.radius[ia] + spheres.radius[ib]
    zero = forward(model, np.zeros((1, 3)), np.zeros(3), np.zeros((1, model.n_joints, 3)))
    c0 = spheres.world(zero)[0]
    gap = np.minimum(touch, np.linalg.norm(c0[ia] - c0[ib], axis=1))
    joints = _random_poses(model, REACH_SAMPLES, REACH_SEED)
    frames = forward(model, np.zeros((len(joints), 3)), np.zeros(3), joints)
    c = spheres.world(frames)
    meets = (np.linalg.norm(c[:, ia] - c[:, ib], axis=2) < gap).any(axis=0)
    # the random poses are not symmetric: a pair meets when it or its mirror image does
    mirror = _mirror_index(model, spheres)
    met = set(zip(ia[meets].tolist(), ib[meets].tolist()))
    meets |= np.array([(min(mirror[x], mirror[y]), max(mirror[x], mirror[y])) in met for x, y in zip(ia, ib)])
    return Pairs(ia[meets], ib[meets], gap[meets])


def _mirror_index(model: BodyModel, spheres: Spheres) -> np.ndarray:
    """Each sphere's mirror image through the sagittal plane (the same place on the other side's body)."""
    first = np.searchsorted(spheres.body, np.arange(model.n_bodies))
    other = np.array([model.body_index(sides.other(n)) for n in model.body_names])
    return first[other[spheres.body]] + (np.arange(len(spheres.body)) - first[spheres.body])


@dataclass(frozen=True, eq=False)
class BodyVolume:
    """The spheres and the pairs of one model (:func:`body_volume`)."""

    spheres: Spheres
    pairs: Pairs

    def overlaps(self, centres: np.ndarray) -> np.ndarray:
        """How far each pair comes inside its least distance, (B, M) m (0 where apart)."""
        d = np.linalg.norm(centres[:, self.pairs.a] - centres[:, self.pairs.b], axis=2)
        return np.maximum(0.0, self.pairs.gap - d)

    def plane_clearance(self, centres: np.ndarray, normal: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """Each sphere's clearance from each contact plane ``normal . x = offset``: (B, C, S) m,
        the distance of its surface to the plane, negative where it is through it."""
        return np.einsum("ci,bsi->bcs", normal, centres) - offset[None, :, None] - self.spheres.radius


_VOLUMES: dict[int, BodyVolume] = {}


def body_volume(model: BodyModel) -> BodyVolume:
    """``model``'s volume, made on first use in this process (the reach sampling takes a moment)."""
    key = id(model)
    if key not in _VOLUMES:
        spheres = fit(model)
        _VOLUMES[key] = BodyVolume(spheres, sphere_pairs(model, spheres))
    return _VOLUMES[key]
