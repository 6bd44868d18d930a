"""The body's volume: spheres fitted inside the mannequin, one geometry for all.

Each body's segment (:func:`dessin.model.mannequin.segment`, the shape the
pictures and the glTF export draw) is filled by rows of spheres along its
axis, each as large as fits inside the ovoid at its place, at most SPACING
radii apart; a section broader one way than the other (the pelvis, the
chest, a flat hand) gets more rows across. The round joint balls (elbows,
knees, ...) are spheres of their own. Spheres keep the optimizer's distances
smooth: two spheres keep apart when their centres are at least the sum of
their radii apart.

:func:`sphere_pairs`: every pair of spheres of two bodies that are not parent
and child (which of them matter near a pose, the optimizer chooses:
:mod:`dessin.optimize.keep_apart`). A pair that already overlaps in the zero
pose (the thighs at the crotch, the upper arm against the chest) may overlap
as much as it does there, no more.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.kinematics import Frames, forward
from dessin.model.mannequin import drawing_data, extras, joint_balls, segment
from dessin.model.mesh import frame_of, ovoid_radius

ROWS_AT = 1.15  # a section this much broader one way than the other gets more rows of spheres
ROW_OFFSET = 0.95  # where the outer rows' centres are (see _body_spheres)
SPACING = 0.6  # sphere centres at most about this many (narrow) radii apart, along and across
MAX_ALONG = 10
END_T = 0.08  # the first and last spheres' places along a segment (fractions of its length)
FACET = 0.02  # the mesh is facets inside the smooth shape: a margin, of the section's broad radius
BALL_FACET_M = 0.002  # the same for a joint ball (fewer facets)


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
    the least distance of their centres (the radii's sum, or less where the zero pose has less);
    grouped by the bodies they join: ``group`` (M,) ascending, the index of its pair of bodies in
    ``bodies`` (G, 2); group g's pairs are ``first[g]:first[g + 1]``."""

    a: np.ndarray
    b: np.ndarray
    gap: np.ndarray
    group: np.ndarray
    bodies: np.ndarray
    first: np.ndarray


def _inscribed(seg, length: float, narrow: float, broad: float):
    """The radius of the largest sphere inside the segment's ovoid centred at fraction ``t`` of
    its axis, ``off`` from the axis along the broad direction, as a function of (t, off): the
    least distance from there to the surface's rings, each an ellipse (semi-axes the ring's
    radius times broad and narrow). The rings are worked out once per segment."""
    tt = np.linspace(0.0, 1.0, 201)[:, None]
    phi = np.linspace(0.0, 2.0 * np.pi, 91)[None, :]
    ring = ovoid_radius(tt, seg.radius, seg.roundness, seg.taper)
    across_u, across_v2 = ring * broad * np.cos(phi), (ring * narrow * np.sin(phi)) ** 2

    @functools.cache
    def radius(t: float, off: float) -> float:
        return float(np.sqrt(((length * (tt - t)) ** 2 + across_v2) + (across_u - off) ** 2).min())

    return radius


def _body_spheres(seg) -> tuple[list[np.ndarray], list[float]]:
    axis = seg.end - seg.start
    length = float(np.linalg.norm(axis))
    u, v, _ = frame_of(axis)
    section = np.asarray(seg.section, dtype=float)
    su, sv = float(np.linalg.norm(section * u)), float(np.linalg.norm(section * v))
    narrow, broad = min(su, sv), max(su, sv)
    broad_dir = u if su >= sv else v
    # rows across a broad section, their centres at most SPACING narrow radii apart, the outer
    # ones ROW_OFFSET of the way to the centre of the ellipse's curvature at its ends (a circle
    # there reaches the end: broad - narrow^2 / broad)
    span = ROW_OFFSET * (broad - narrow**2 / broad)
    rows = int(np.ceil(span / (SPACING * narrow))) if broad > ROWS_AT * narrow else 0
    n = int(np.clip(np.ceil(length * (1.0 - 2.0 * END_T) / (SPACING * seg.radius * narrow)) + 1, 2, MAX_ALONG))
    inscribed = _inscribed(seg, length, narrow, broad)
    centres, radii = [], []
    for t in np.linspace(END_T, 1.0 - END_T, n):
        ring = float(ovoid_radius(t, seg.radius, seg.roundness, seg.taper))
        for off in np.linspace(-span * ring, span * ring, 2 * rows + 1) if rows else (0.0,):
            centres.append(seg.start + t * axis + off * broad_dir)
            radii.append(inscribed(float(t), abs(float(off))) - FACET * ring * broad)  # +-off alike
    return centres, radii


def _balls(model: BodyModel, data: dict) -> list[tuple[int, np.ndarray, float]]:
    """(body, centre, radius) of the round joint balls (:func:`dessin.model.mannequin.joint_balls`),
    less the facets' BALL_FACET_M."""
    return [(body, at, r - BALL_FACET_M) for body, at, r, section in joint_balls(model, data)
            if r > BALL_FACET_M and tuple(section) == (1.0, 1.0, 1.0)]


def fit(model: BodyModel, data: dict | None = None) -> Spheres:
    """The spheres of every body of ``model``, fitted to its mannequin segment."""
    data = data or drawing_data()
    shapes = [(i, segment(model, i, data)) for i in range(model.n_bodies)]
    shapes += [(i, seg) for i, _, seg in extras(model, data)]  # the nose, the brows, the toe boxes
    body, centre, radius = [], [], []
    for i, seg in shapes:
        c, r = _body_spheres(seg)
        body += [i] * len(c)
        centre += c
        radius += r
    for i, at, r in _balls(model, data):
        body.append(i)
        centre.append(at)
        radius.append(r)
    order = np.argsort(body, kind="stable")  # grouped by body (nearest_spheres needs it)
    body, centre, radius = (np.asarray(x, dtype=float)[order] for x in (body, centre, radius))
    return Spheres(body.astype(int), centre, radius)


def sphere_pairs(model: BodyModel, spheres: Spheres) -> Pairs:
    """Every sphere pair of two bodies that are neither one body nor parent and child, with their
    least distances, grouped by their pair of bodies."""
    ia, ib = np.triu_indices(len(spheres.body), k=1)
    ba, bb = spheres.body[ia], spheres.body[ib]
    keep = (ba != bb) & (model.parent[bb] != ba) & (model.parent[ba] != bb)
    ia, ib = ia[keep], ib[keep]
    zero = forward(model, np.zeros((1, 3)), np.zeros(3), np.zeros((1, model.n_joints, 3)))
    c0 = spheres.world(zero)[0]
    gap = np.minimum(spheres.radius[ia] + spheres.radius[ib], np.linalg.norm(c0[ia] - c0[ib], axis=1))
    n = model.n_bodies
    body_pair = spheres.body[ia] * n + spheres.body[ib]
    order = np.argsort(body_pair, kind="stable")  # grouped by pair of bodies
    ia, ib, gap, body_pair = ia[order], ib[order], gap[order], body_pair[order]
    joined, first, group = np.unique(body_pair, return_index=True, return_inverse=True)
    return Pairs(ia, ib, gap, group, np.stack(np.divmod(joined, n), axis=1), np.append(first, len(ia)))


class BodyVolume:
    """The spheres and the pairs of one model (:func:`body_volume`).

    Distances are worked out only for the pairs of bodies that can be near: each body's spheres
    lie within ``reach`` of their mean, so no pair of two bodies comes closer than the means'
    distance less both reaches (a 100,000 pairs' distances are 7 ms a pose, the bodies' 0.1 ms)."""

    def __init__(self, spheres: Spheres, pairs: Pairs):
        self.spheres, self.pairs = spheres, pairs
        self._body_first = np.searchsorted(spheres.body, np.arange(spheres.body.max() + 1))
        self._body_count = np.diff(np.append(self._body_first, len(spheres.body)))
        mean = np.add.reduceat(spheres.centre, self._body_first, axis=0) / self._body_count[:, None]
        far = np.linalg.norm(spheres.centre - mean[spheres.body], axis=1) + spheres.radius
        self.reach = np.maximum.reduceat(far, self._body_first)

    def _lower_bounds(self, centres: np.ndarray) -> np.ndarray:
        """(B, G) a lower bound of every pair's centre distance less its least distance, per pair of
        bodies, with the spheres at ``centres`` (B, S, 3)."""
        mean = np.add.reduceat(centres, self._body_first, axis=1) / self._body_count[:, None]
        a, b = self.pairs.bodies[:, 0], self.pairs.bodies[:, 1]
        return np.linalg.norm(mean[:, a] - mean[:, b], axis=2) - self.reach[a] - self.reach[b]

    def _members(self, groups: np.ndarray) -> np.ndarray:
        first = self.pairs.first
        return np.concatenate([np.arange(first[g], first[g + 1]) for g in groups] or [np.zeros(0, dtype=int)])

    def overlapping(self, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`overlaps` of the pairs that may overlap only: their indices (K,) and overlaps (B, K)."""
        p = self.pairs
        idx = self._members(np.flatnonzero(self._lower_bounds(centres).min(axis=0) < 0.0))
        d = np.linalg.norm(centres[:, p.a[idx]] - centres[:, p.b[idx]], axis=2)
        return idx, np.maximum(0.0, p.gap[idx] - d)

    def overlaps(self, centres: np.ndarray) -> np.ndarray:
        """How far each pair comes inside its least distance, (B, M) m (0 where apart)."""
        idx, values = self.overlapping(centres)
        out = np.zeros((centres.shape[0], len(self.pairs.a)))
        out[:, idx] = values
        return out

    def plane_clearance(self, centres: np.ndarray, normal: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """Each sphere's clearance from each contact plane ``normal . x = offset``: (B, C, S) m,
        the distance of its surface to the plane, negative where it is through it."""
        return np.einsum("ci,bsi->bcs", normal, centres) - offset[None, :, None] - self.spheres.radius

    def slack(self, centres: np.ndarray, within: float = np.inf) -> np.ndarray:
        """(M,) how far each pair's centres are beyond their least distance with the spheres at
        ``centres`` (S, 3), or the least of that at any of N poses (N, S, 3); negative: overlapping.
        Only where that may be less than ``within``: +inf for the other pairs of bodies."""
        p = self.pairs
        centres = centres.reshape(-1, *centres.shape[-2:])
        idx = self._members(np.flatnonzero(self._lower_bounds(centres).min(axis=0) < within))
        out = np.full(len(p.a), np.inf)
        out[idx] = (np.linalg.norm(centres[:, p.a[idx]] - centres[:, p.b[idx]], axis=2) - p.gap[idx]).min(axis=0)
        return out

    def near_groups(self, slack: np.ndarray, margin: float) -> np.ndarray:
        """Indices of the pairs of bodies with a sphere pair of ``slack`` (:meth:`slack`) below ``margin``."""
        return np.flatnonzero(np.minimum.reduceat(slack, self.pairs.first[:-1]) < margin)

    def nearest_pairs(self, slack: np.ndarray, group: int, n: int) -> np.ndarray:
        """The ``n`` sphere pairs of pair of bodies ``group`` nearest to overlapping (least ``slack``)."""
        lo, hi = self.pairs.first[group], self.pairs.first[group + 1]
        return lo + np.argsort(slack[lo:hi], kind="stable")[:n]

    def nearest_spheres(self, slack: np.ndarray, body: int, n: int) -> np.ndarray:
        """The ``n`` spheres of ``body`` of least ``slack`` (S,) (e.g. their clearance from a plane
        beyond what they must keep)."""
        lo = self._body_first[body]
        return lo + np.argsort(slack[lo:lo + self._body_count[body]], kind="stable")[:n]


_VOLUMES: dict[int, BodyVolume] = {}


def body_volume(model: BodyModel) -> BodyVolume:
    """``model``'s volume, made on first use in this process (fitting takes a moment)."""
    key = id(model)
    if key not in _VOLUMES:
        spheres = fit(model)
        _VOLUMES[key] = BodyVolume(spheres, sphere_pairs(model, spheres))
    return _VOLUMES[key]
