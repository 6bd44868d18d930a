"""The doll's path to a goal, checked against the body's volume.

:func:`dessin.doll.motion.move` takes every servo straight from its present angle to its
goal. Both ends may be clear of the body while the straight line between them passes a
limb through it (a hand swept through the thigh). The rule, in :func:`plan`:

1. sample the straight path in servo angles at PATH_SAMPLES points, ends included, and at
   each take every sphere pair's overlap (:meth:`dessin.model.volume.BodyVolume.overlaps`:
   how far it comes inside its least distance, which already allows a pair the overlap it
   has in the zero pose);
2. the path passes through the body where a pair's overlap grows more than PASS_THROUGH_M
   beyond its overlap at both ends (a pair that overlaps at an end is the goal's or the
   start's, not the path's);
3. then the doll goes by way of intermediate goals for the limbs of those pairs that move
   along the path (a limb: the body's chain of joints out from the trunk, e.g. the right
   wrist, elbow, shoulder and sternoclavicular joint). Tried in turn:
   a. out, across, in: each such limb's root joint with a servo (the shoulder, the hip) turned
      ABDUCT_DEG further away from the body's midline by its X servo (right limbs negative,
      left ones positive) in the start pose, then in the goal pose, then the goal itself;
   b. retracted, one intermediate goal: the start with the limbs' joints at their zero-pose
      angles from the tip inwards, first the outermost joint with a servo (the elbow: the
      arm straightened), then the next ones too (the whole limb at its zero pose);
   c. the doll's whole zero pose as the one intermediate goal.
   The first route whose every leg is clear is taken; when none is, the one that passes least
   far through, unless the straight path passes less far.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dessin.doll.link import DollLink
from dessin.doll.motion import MoveResult, move
from dessin.doll.servo_angles import ServoMap
from dessin.model import sides
from dessin.model.kinematics import forward
from dessin.model.volume import body_volume

PATH_SAMPLES = 17  # points on a straight path, ends included
PASS_THROUGH_M = 0.01  # an overlap growing this much beyond both ends' is a limb through the body
ABDUCT_DEG = 30.0  # how much further from the midline a limb goes round the body (rule 3a)
MOVES_RAD = np.deg2rad(1.0)  # a limb whose servos change less than this does not move along the path


@dataclass
class Plan:
    goals: list[np.ndarray]  # servo angles (rad, bus order) to move to in turn, the last the goal
    through: list[str] = field(default_factory=list)  # what the straight path passes through, e.g. "hand_r / thigh_r 6.6 cm"
    moved: list[str] = field(default_factory=list)  # the joints the intermediate goals turn out of the way


def _overlaps(smap: ServoMap, angles: np.ndarray) -> np.ndarray:
    """(B, M) overlap of every sphere pair at each row of servo angles (B, n)."""
    model = smap.doll.model
    joints = smap.joints_from_servos(angles)
    frames = forward(model, np.zeros((len(angles), 3)), np.zeros(3), joints)
    volume = body_volume(model)
    return volume.overlaps(volume.spheres.world(frames))


def growth(smap: ServoMap, start, goal) -> np.ndarray:
    """(M,) how far each pair's overlap grows along the straight path beyond its overlap at both ends (m)."""
    t = np.linspace(0.0, 1.0, PATH_SAMPLES)[:, None]
    o = _overlaps(smap, np.asarray(start) + t * (np.asarray(goal) - np.asarray(start)))
    return o.max(axis=0) - np.maximum(o[0], o[-1])


def _limb_joints(model, body: int) -> list[int]:
    """The joints of ``body``'s limb: it and its parents out from the trunk (none for a trunk body)."""
    joints = []
    while body > 0 and sides.side(model.body_names[body]) is not None:
        joints.append(body - 1)  # joint j drives body j + 1
        body = int(model.parent[body])
    return joints


def _servos_of(smap: ServoMap, joints) -> np.ndarray:
    return np.array(sorted(int(i) for j, _, idx in smap.chains if j in joints for i in idx), dtype=int)


def _retracted(smap: ServoMap, start: np.ndarray, joints) -> np.ndarray:
    """``start`` with the servos of ``joints`` at those joints' zero-pose angles (within the limits)."""
    theta = smap.joints_from_servos(start[None])[0]
    theta[list(joints)] = 0.0
    zero = smap.servos_from_joints(theta, reference=start)
    out = start.copy()
    servos = _servos_of(smap, joints)
    out[servos] = zero[servos]
    return out


def _abducted(smap: ServoMap, angles: np.ndarray, joints) -> np.ndarray:
    """``angles`` with the X servo of each of ``joints`` (the shoulder's, the hip's: after the
    flexion servo, so it turns the limb sideways however it is raised) turned ABDUCT_DEG further
    from the midline, within its limits."""
    doll, out = smap.doll, angles.copy()
    for i in _servos_of(smap, joints):
        if doll.servos[i].axis == "x":
            away = -1.0 if sides.side(doll.servos[i].joint) == "r" else 1.0
            out[i] = np.clip(out[i] + away * np.deg2rad(ABDUCT_DEG), *smap.limits[i])
    return out


def plan(smap: ServoMap, start, goal) -> Plan:
    """The goals to move through from ``start`` to ``goal`` (servo angles, rad, bus order): the module's rule."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    grown = growth(smap, start, goal)
    pairs = _passing(smap, grown)
    if not pairs:
        return Plan([goal])
    model = smap.doll.model
    through: dict[str, float] = {}
    for a, b, g in pairs:
        key = f"{model.body_names[a]} / {model.body_names[b]}"
        through[key] = max(through.get(key, 0.0), g)
    words = [f"{k} {100 * g:.1f} cm" for k, g in sorted(through.items(), key=lambda kv: -kv[1])]
    routes = _routes(smap, start, goal, _moving_limbs(smap, pairs, start, goal))
    worst = [max(growth(smap, p, q).max() for p, q in zip([start, *goals[:-1]], goals)) for goals, _ in routes]
    clear = [k for k, w in enumerate(worst) if w <= PASS_THROUGH_M]
    if not clear and min(worst) >= grown.max():
        return Plan([goal], words)  # no detour passes less far through than the straight path
    goals, joints = routes[clear[0] if clear else int(np.argmin(worst))]
    return Plan(goals, words, [model.joint_names[j] for j in joints])


def _passing(smap: ServoMap, grown: np.ndarray) -> list[tuple[int, int, float]]:
    """(body a, body b, growth m) of every sphere pair that grows beyond PASS_THROUGH_M."""
    volume = body_volume(smap.doll.model)
    body = volume.spheres.body
    return [(int(body[volume.pairs.a[m]]), int(body[volume.pairs.b[m]]), float(grown[m]))
            for m in np.flatnonzero(grown > PASS_THROUGH_M)]


def _moving_limbs(smap: ServoMap, pairs, start, goal) -> list[list[int]]:
    """The limbs of the passing pairs' bodies whose servos move: each its joints with servos, tip first."""
    model, limbs = smap.doll.model, []
    for a, b, _ in pairs:
        for body in (a, b):
            limb = [j for j in _limb_joints(model, body) if len(_servos_of(smap, [j]))]
            servos = _servos_of(smap, limb)
            if limb and limb not in limbs and np.abs(goal[servos] - start[servos]).max() > MOVES_RAD:
                limbs.append(limb)
    return limbs


def _routes(smap: ServoMap, start, goal, limbs) -> list[tuple[list[np.ndarray], list[int]]]:
    """The detours of the module's rule 3, in order: (goals, the joints they turn out of the way)."""
    roots = list(dict.fromkeys(limb[-1] for limb in limbs))
    routes = [([_abducted(smap, start, roots), _abducted(smap, goal, roots), goal], roots)] if roots else []
    depth = max((len(limb) for limb in limbs), default=0)
    order = list(dict.fromkeys(limb[k] for k in range(depth) for limb in limbs if k < len(limb)))  # every tip first
    for joints in [order[:n] for n in range(1, len(order) + 1)] + [list(range(smap.doll.model.n_joints))]:
        routes.append(([_retracted(smap, start, joints), goal], joints))
    return routes


def move_clear(link: DollLink, target, *, held=None) -> tuple[MoveResult, Plan]:
    """:func:`~dessin.doll.motion.move` to ``target`` by way of :func:`plan`'s goals; the last
    move's result (its first motion the first move's), and the plan. ``held`` as ``move``'s."""
    start = held if held is not None else link.read()
    route = plan(link.map, start.angles, target)
    first = None
    for k, goal in enumerate(route.goals):
        result = move(link, goal, held=held if k == 0 else None)
        first = first or result
        if not result.ok:
            break
    result.t_first_motion = first.t_first_motion
    return result, route
