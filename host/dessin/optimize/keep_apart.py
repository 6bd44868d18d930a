"""Which of the body's spheres the nonlinear program keeps apart, and where they are.

The body's volume (:mod:`dessin.model.volume`) has thousands of sphere pairs;
a program that kept all of them apart would be slow to build and to solve
(every pair couples two bodies' frames in IPOPT's linear systems). A program
carries only what can matter near its start:

- its structure (:class:`Kept`, part of the graph's layout): the pairs of
  bodies with a sphere pair within NEAR_M of overlapping, and per contact
  plane the bodies with a sphere within NEAR_M of it (beyond what it must
  keep); a new structure is a new graph, built once per caller;
- its numbers (:class:`Carried`, parameters): of each kept pair of bodies the
  PER_PAIR sphere pairs nearest to overlapping (more where that was not
  enough), of each kept body the PER_PAIR spheres nearest to the plane (the same).

Nearest "at the poses seen": the start, then each solution, in turn (the
last solution's nearest first, :func:`_nearest_in_turn`). A solution where
something left out overlaps is solved again (:func:`dessin.optimize.nlp.solve`)
from that solution with what :func:`next_kept` says: what is near there too,
and twice the sphere pairs (up to MAX_PER_PAIR) of a pair of bodies whose
left-out pairs overlapped (a forearm sliding along a thigh passes the two
pairs that were nearest at the start); in one solve when what it left out is
at most RESUME_M inside, else pushed out share by share (``nlp._pushed_apart``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.optimize.objective import OVERLAP_TOLERANCE_M

NEAR_M = 0.05  # what comes this close at the start (or a solution) is kept apart
PREPARE_M = 0.15  # what a program prepared ahead keeps apart (nlp.ProgramSettings.reuse_wider)
PER_PAIR = 2  # sphere pairs per pair of bodies, spheres per body and plane (at first)
# of a pair of bodies' sphere pairs: feet sliding along each other (4356 pairs) stayed 12-27 mm
# through each other with 16 carried, in four colliding random inputs (tests/measure_volume.py)
MAX_PER_PAIR = 64
MAX_PER_BODY = 16  # of a body's spheres, per plane
RESUME_M = 0.01  # a round whose left-out overlaps are this shallow goes on from its solution (nlp.solve)
ESCAPE_M = OVERLAP_TOLERANCE_M  # an overlap this small (the pairs beside a carried one at its limit) costs nothing

Counts = tuple[tuple[int, int], ...]  # (item, how many of its sphere pairs or spheres), by ascending item


def _merge(a: Counts, b: Counts) -> Counts:
    counts = dict(a)
    for item, n in b:
        counts[item] = max(n, counts.get(item, 0))
    return tuple(sorted(counts.items()))


def _more(a: Counts, items, missed, most: np.ndarray) -> Counts:
    """``a`` with more of each of ``items`` it has: twice as many, or as many more as ``missed``
    (one number per item) if that is more, at most ``most`` (per item: as many as it has)."""
    counts = dict(a)
    return _merge(a, tuple((int(i), min(max(2 * counts[i], counts[i] + int(m)), int(most[i])))
                           for i, m in zip(items, missed) if i in counts))


@dataclass(frozen=True)
class Kept:
    """A program's structure: ``groups``, the pairs of bodies kept apart (indices of
    ``Pairs.bodies``) with how many sphere pairs of each; ``planes``, per contact the bodies that
    keep out of its plane with how many of their spheres."""

    groups: Counts = ()
    planes: tuple[Counts, ...] = ()

    def __or__(self, other: "Kept") -> "Kept":
        return Kept(_merge(self.groups, other.groups), tuple(_merge(a, b) for a, b in zip(self.planes, other.planes)))

    def covers(self, other: "Kept") -> bool:
        """Whether every pair of bodies and plane body of ``other`` is kept here too."""
        return {g for g, _ in other.groups} <= {g for g, _ in self.groups} and all(
            {b for b, _ in theirs} <= {b for b, _ in mine} for mine, theirs in zip(self.planes, other.planes))


@dataclass(frozen=True)
class Carried:
    """The numbers of a :class:`Kept`: sphere pairs (indices of ``Pairs``, group after group);
    plane spheres (sphere indices, plane after plane, body after body) and the plane of each."""

    pairs: np.ndarray
    spheres: np.ndarray
    plane: np.ndarray

    def masks(self, n_pairs: int, n_spheres: int, n_planes: int) -> tuple[np.ndarray, np.ndarray]:
        """The carried pairs as an (M,) mask, the carried plane spheres as a (C, S) mask."""
        pairs = np.zeros(n_pairs, dtype=bool)
        pairs[self.pairs] = True
        spheres = np.zeros((n_planes, n_spheres), dtype=bool)
        spheres[self.plane, self.spheres] = True
        return pairs, spheres


def _plane_slack(problem, centres: np.ndarray) -> np.ndarray:
    """(C, S) how far each sphere is beyond what it must keep from each contact plane, the least
    over the poses ``centres`` (N, S, 3); +inf where it need keep nothing."""
    vol, sc = problem.volume, problem.constraints
    clear = vol.plane_clearance(centres, sc.contact_normal, sc.contact_offset).min(axis=0)
    return clear - problem.plane_required


def near(problem, centres: np.ndarray, margin: float = NEAR_M) -> Kept:
    """What comes within ``margin`` at any of the poses ``centres`` (N, S, 3)."""
    vol = problem.volume
    close = _plane_slack(problem, centres) < margin
    planes = tuple(tuple((int(b), PER_PAIR) for b in np.unique(vol.spheres.body[row])) for row in close)
    return Kept(tuple((int(g), PER_PAIR) for g in vol.near_groups(vol.slack(centres, margin), margin)), planes)


def _nearest_in_turn(vol, slacks: np.ndarray, group: int, n: int) -> np.ndarray:
    """The ``n`` sphere pairs of pair of bodies ``group`` nearest to overlapping at the poses whose
    slacks (:meth:`~dessin.model.volume.BodyVolume.slack`) are ``slacks`` (N, M), the last pose
    first: each pose's nearest, then each one's second nearest, and so on; ordered by their least
    slack at any pose (so one pose's are its ``nearest_pairs``). The least slack alone chose only
    the start's pairs where a limb started deep in another: the feet slid through each other at
    the pairs beside them, solution after solution."""
    turns = np.stack([vol.nearest_pairs(s, group, n) for s in slacks[::-1]], axis=1).ravel()
    chosen = np.array(list(dict.fromkeys(turns.tolist()))[:n], dtype=int)
    return chosen[np.lexsort((chosen, slacks.min(axis=0)[chosen]))]


class Seen:
    """The poses one solve has seen (the start, then each solution): their sphere centres (S, 3)
    and, worked out once each, the sphere pairs' slacks there (the kept pairs of bodies were near
    in one of them: within NEAR_M)."""

    def __init__(self, problem, start: np.ndarray):
        self.problem, self.centres, self.slacks = problem, [], []
        self.add(start)

    def add(self, centres: np.ndarray) -> None:
        self.centres.append(centres)
        self.slacks.append(self.problem.volume.slack(centres, NEAR_M))

    def __len__(self) -> int:
        return len(self.centres)


def carried_at(problem, seen: Seen, kept: Kept) -> Carried:
    """``kept``'s sphere pairs (:func:`_nearest_in_turn`) and plane spheres nearest to overlapping
    at the poses ``seen``."""
    vol = problem.volume
    centres = np.stack(seen.centres)
    pairs = [p for g, n in kept.groups for p in _nearest_in_turn(vol, np.stack(seen.slacks), g, n)]
    plane_slack = _plane_slack(problem, centres)
    spheres, plane = [], []
    for c, bodies in enumerate(kept.planes):
        for b, n in bodies:
            spheres += list(vol.nearest_spheres(plane_slack[c], b, n))
            plane += [c] * n
    return Carried(np.array(pairs, dtype=int), np.array(spheres, dtype=int), np.array(plane, dtype=int))


def next_kept(problem, centres: np.ndarray, carried: Carried, kept: Kept,
              margin: float = NEAR_M) -> tuple[Kept | None, float]:
    """What to keep apart next after a solution at the pose ``centres`` (S, 3), and how deep (m)
    the deepest of what ``carried`` leaves out is there: None when nothing left out overlaps
    (more than ESCAPE_M beyond its limit), else ``kept`` with what is within ``margin`` there,
    and more sphere pairs (spheres) of each pair of bodies (body) whose left-out ones overlap."""
    vol, sc = problem.volume, problem.constraints
    pairs, spheres = carried.masks(len(vol.pairs.a), len(vol.spheres.body), sc.n_contacts)
    overlap = np.where(pairs, 0.0, vol.overlaps(centres[None])[0])
    through_by = np.where(spheres, 0.0, -_plane_slack(problem, centres[None]))
    missed, through = overlap > ESCAPE_M, through_by > ESCAPE_M
    depth = max(float(overlap.max(initial=0.0)), float(through_by.max(initial=0.0)))
    if not missed.any() and not through.any():
        return None, depth
    per_group = np.minimum(np.diff(vol.pairs.first), MAX_PER_PAIR)  # the neck has 7 spheres
    per_body = np.minimum(np.bincount(vol.spheres.body), MAX_PER_BODY)
    more = Kept(_more(kept.groups, *np.unique(vol.pairs.group[missed], return_counts=True), per_group),
                tuple(_more(bodies, *np.unique(vol.spheres.body[row], return_counts=True), per_body)
                      for bodies, row in zip(kept.planes, through)))
    return kept | near(problem, centres[None], margin) | more, depth


def parameters(problem, carried: Carried) -> dict[str, np.ndarray]:
    """The program's volume parameters (:func:`dessin.optimize.symbolic.parameter_layout`) for ``carried``."""
    vol = problem.volume
    local, pairs = vol.spheres.centre, vol.pairs
    required = problem.plane_required[carried.plane, carried.spheres]
    return {
        "pair_a": local[pairs.a[carried.pairs]], "pair_b": local[pairs.b[carried.pairs]],
        "pair_gap": pairs.gap[carried.pairs], "plane_point": local[carried.spheres],
        # where the objective has no limit (-inf), one no body reaches: 1 km through the plane
        "plane_need": np.maximum(required, -1e3) + vol.spheres.radius[carried.spheres],
    }
