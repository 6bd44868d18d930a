"""Inverse kinematics: a body's centre of mass to a world point, pinned bodies held.

What may move (:func:`chain`): the joints on the tree paths between the
reached body and its *anchors*. The anchors are the pinned bodies; the root
is one too when no pin lies outside the reached body's subtree (nothing else
holds it in the world). The root itself moves, position and orientation,
when a path runs through the pelvis and the pelvis is not pinned (pin both
feet and reach with a hand: the hips, knees and ankles keep the feet where
they are while the pelvis follows). Reaching with the pelvis and nothing
pinned moves the whole figure.

Each joint axis stays within its range of motion (widened to include the
pose's own angle, so a pose that starts outside its range does not jump).
Hinges' locked axes, the caller's ``locked`` joints and ``frozen`` axes (a
doll's joints without servos) do not move.

The solver is a damped least squares (Levenberg-Marquardt) with analytic
Jacobians from the kinematics' joint axes: d(point)/d(theta_k) =
a_k x (point - joint centre), d(orientation)/d(theta_k) = a_k. Each step
minimises the reach's miss subject to the pins' linearised places (a KKT
system), damped by each unknown's stiffness (``data/posing.toml``: of the
many ways to reach, the one that moves the arm before the spine and the
pelvis), within a trust region; then a few least-change Newton steps put
the pins back exactly (to 1e-10 m and rad), and the step counts only if the
miss shrank. Axes pressed against a limit drop out of a step (an active set).
A solve that stalls short of its target is tried once more from the limbs
bent a little off their limits (a straight knee cannot start to bend on its
own). The root's orientation is stepped as a world rotation vector (no Euler
singularity), then written back as the ZXY angles nearest the old ones.
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np
from scipy.spatial.transform import Rotation

from dessin.model import sides
from dessin.errors import UserError
from dessin.model.body import BodyModel, default_model
from dessin.model.kinematics import forward, joint_axes, subtree_mask
from dessin.model.pose import Pose
from dessin.model.rotation import euler_zxy_from_matrix, matrix_from_euler_zxy

REACHED_M = 1e-4  # closer than this counts as reached (the solver itself stops at TOLERANCE_M)
TOLERANCE_M = 1e-7
MAX_ITERATIONS = 100


@dataclass(frozen=True)
class Chain:
    """The unknowns of one reach."""

    body: int
    pins: tuple[int, ...]
    free: np.ndarray  # (18, 3) bool: joint axes that move
    root: str  # "fixed", "position" (the whole figure shifts) or "free" (position and orientation)


@dataclass(frozen=True)
class ReachResult:
    pose: Pose
    distance_m: float  # from the body's centre of mass to the target, at the end
    pin_shift_m: float  # the largest move of a pinned body's origin
    pin_turn_rad: float  # the largest turn of a pinned body
    iterations: int

    @property
    def reached(self) -> bool:
        return self.distance_m < REACHED_M


def _up(model: BodyModel, i: int) -> list[int]:
    """``i`` and its ancestors up to the root."""
    out = [i]
    while model.parent[out[-1]] >= 0:
        out.append(int(model.parent[out[-1]]))
    return out


def chain(model: BodyModel, body: str, pins=(), locked=(), frozen=None) -> Chain:
    """What moves when ``body`` reaches while ``pins`` hold (see the module's rule)."""
    b = model.body_index(body)
    pinned = tuple(model.body_index(p) for p in pins)
    if b in pinned:
        raise UserError(f"{body} is pinned, so it cannot reach (unpin it, or reach with another body)")
    inside = subtree_mask(model)  # inside[j, i]: joint j moves body i
    outside = [p for p in pinned if p != b and not (b > 0 and inside[b - 1, p])]
    anchors = list(pinned) if outside else [*pinned, 0]
    on_path: set[int] = set()
    root = "position" if b == 0 and not pinned else "fixed"
    up_b = _up(model, b)
    for a in anchors:
        up_a = _up(model, a)
        lca = next(i for i in up_b if i in up_a)
        on_path.update(up_b[: up_b.index(lca)], up_a[: up_a.index(lca)])
        if lca == 0 and a != 0 and 0 not in pinned:
            root = "free"
    free = np.zeros((model.n_joints, 3), dtype=bool)
    for i in on_path:
        free[i - 1] = True
    for name in locked:
        free[model.joint_index(name)] = False
    if frozen is not None:
        free &= ~np.asarray(frozen, dtype=bool)
    return Chain(b, pinned, free & ~model.locked, root)


@functools.cache
def _stiffness_data() -> dict:
    text = resources.files("dessin").joinpath("data/posing.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)["stiffness"]


def stiffness(model: BodyModel) -> tuple[np.ndarray, float, float]:
    """(18,) per joint, the root position's and the root rotation's (``data/posing.toml``)."""
    data = _stiffness_data()
    by_joint = data.get("joint", {})
    per_joint = np.array(
        [by_joint.get(n, by_joint.get(sides.left_of(n), data["default"])) for n in model.joint_names], dtype=float
    )
    return per_joint, float(data["root_position"]), float(data["root_rotation"])


class _Problem:
    """Residuals and Jacobians for one chain, target and set of pin places."""

    def __init__(self, model: BodyModel, ch: Chain, target, pin_rot, pin_org):
        self.model, self.ch = model, ch
        self.target = np.asarray(target, dtype=float)
        self.pin_rot, self.pin_org = pin_rot, pin_org
        self.jf, self.kf = np.nonzero(ch.free)
        self.inside = subtree_mask(model)
        per_joint, root_position, root_rotation = stiffness(model)
        self.stiff = np.concatenate(
            [per_joint[self.jf], [root_position] * 3 * (ch.root != "fixed"), [root_rotation] * 3 * (ch.root == "free")]
        )
        self.n = len(self.stiff)

    def evaluate(self, p, r0, joints):
        """(reach residual (3,), pin residuals (6k,), their Jacobians (3, n) and (6k, n))."""
        model, ch = self.model, self.ch
        fr = forward(model, p, r0[None], joints)
        com = fr.com[0, ch.body]
        pin_rows = []
        for k, pin in enumerate(ch.pins):
            d = fr.rotation[0, pin] @ self.pin_rot[k].T
            turn = 0.5 * np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
            pin_rows += [fr.origin[0, pin] - self.pin_org[k], turn]
        blocks = [(com, ch.body)]
        for pin in ch.pins:
            blocks += [(fr.origin[0, pin], pin), (None, pin)]
        jac = self._jacobian(fr, joints, blocks)
        pins = np.concatenate(pin_rows) if pin_rows else np.zeros(0)
        return com - self.target, pins, jac[:3], jac[3:]

    def _jacobian(self, fr, joints, blocks) -> np.ndarray:
        """Rows per block: a point fixed in a body (3 rows), or that body's turn (point None)."""
        ch = self.ch
        axes = joint_axes(self.model, fr, joints)[0][self.jf, self.kf]  # (n, 3) world axes
        centre = fr.origin[0, self.jf + 1]
        o0 = fr.origin[0, 0]
        rows = []
        for point, body in blocks:
            moves = self.inside[self.jf, body][:, None]
            cols = [(_cross(axes, point - centre) if point is not None else axes) * moves]
            if ch.root != "fixed":
                cols.append(np.eye(3) if point is not None else np.zeros((3, 3)))
            if ch.root == "free":  # a world rotation vector about the pelvis origin
                cols.append(_cross(np.eye(3), point - o0) if point is not None else np.eye(3))
            rows.append(np.concatenate(cols).T)
        return np.concatenate(rows)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (n, 3) arrays (numpy's cross costs more than the products, for n ~ 30)."""
    b = np.broadcast_to(b, a.shape)
    return np.stack(
        [a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2], a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]],
        axis=1,
    )


def reach(
    pose: Pose,
    body: str,
    target,
    *,
    pins=(),
    locked=(),
    frozen=None,
    model: BodyModel | None = None,
    max_iterations: int = MAX_ITERATIONS,
) -> ReachResult:
    """``pose`` with ``body``'s centre of mass moved to world point ``target`` (m), ``pins`` held."""
    model = model or default_model()
    ch = chain(model, body, pins, locked, frozen)
    fr0 = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    prob = _Problem(model, ch, target, fr0.rotation[0, list(ch.pins)], fr0.origin[0, list(ch.pins)])
    rng = model.joint_range[prob.jf, prob.kf]
    start = pose.joints[prob.jf, prob.kf]
    bounds = np.minimum(rng[:, 0], start), np.maximum(rng[:, 1], start)

    state = (pose.root_position.copy(), matrix_from_euler_zxy(pose.root_rotation), pose.joints.copy())
    state, ev, it, stalled = _solve(prob, state, bounds, max_iterations)
    if np.linalg.norm(ev[0]) >= REACHED_M and (stalled or max_iterations >= MAX_ITERATIONS):
        # Stuck, or crawling, at a limit (a straight knee cannot start to bend towards a target
        # that needs it bent): once more from the limbs bent a little into their ranges; the
        # closer one wins. (Not for a drag's short budget that merely ran out: the limbs would
        # jump mid-drag.)
        again, aev = _hold_pins(prob, _unbent(prob, state, bounds), bounds)
        if aev is not None:
            again, aev, more, _ = _solve(prob, again, bounds, max_iterations)
            it += more
            if np.linalg.norm(aev[0]) < np.linalg.norm(ev[0]):
                state = again
    return _result(model, pose, ch, state, target, fr0, it)


UNBEND = 0.25  # a retry starts this far into the range from each limit the first solve ended on


def _solve(prob: _Problem, state, bounds, max_iterations: int):
    """Damped least-squares iterations until the target is reached, no step gets closer
    (stalled), or ``max_iterations``: (state, its evaluation, iterations, stalled)."""
    ev = prob.evaluate(*state)
    damping, it = 1e-6, 0
    for it in range(1, max_iterations + 1):
        if np.linalg.norm(ev[0]) < TOLERANCE_M:
            return state, ev, it, False
        step = _step(prob, state, ev, bounds, damping)
        trial, tev = _hold_pins(prob, _apply(step, state, prob, bounds), bounds)
        miss = np.linalg.norm(ev[0])
        trial_miss = np.inf if tev is None else np.linalg.norm(tev[0])
        if trial_miss < miss:
            state, ev = trial, tev
            damping = max(damping / 3.0, 1e-12)
            if miss - trial_miss < 1e-9 * (1.0 + miss):
                return state, ev, it, True
        else:
            damping *= 8.0
            if damping > 1e6:
                return state, ev, it, True
    return state, ev, it, False


def _unbent(prob: _Problem, state, bounds):
    p, r0, joints = state
    lo, hi = bounds
    x = joints[prob.jf, prob.kf]
    span = hi - lo
    near = np.deg2rad(1.0)
    x = np.where(x <= lo + near, lo + UNBEND * span, np.where(x >= hi - near, hi - UNBEND * span, x))
    joints = joints.copy()
    joints[prob.jf, prob.kf] = x
    return p, r0, joints


MAX_STEP_RAD = 0.25  # a trust region: the linearised pins stay near the truth
PIN_TOLERANCE = 1e-10  # m, and rad
PIN_ROUNDS = 6


def _step(prob: _Problem, state, ev, bounds, damping) -> np.ndarray:
    """The damped least-squares step of the reach subject to the linearised pins (a KKT
    system), over the axes it does not push past a limit (those drop out, and the rest take up
    their share)."""
    r, pins, jr, jp = ev
    m = len(pins)
    act = np.ones(prob.n, dtype=bool)
    for _ in range(6):
        a, c = jr[:, act], jp[:, act]
        kkt = np.block([[a.T @ a + damping * np.diag(prob.stiff[act]), c.T], [c, -1e-12 * np.eye(m)]])
        rhs = np.concatenate([-a.T @ r, -pins])
        step = np.zeros(prob.n)
        step[act] = np.linalg.lstsq(kkt, rhs, rcond=None)[0][: int(act.sum())] if m else np.linalg.solve(kkt, rhs)
        past = _past_limits(prob, state, step, bounds) & act
        if not past.any():
            break
        act &= ~past
    biggest = np.max(np.abs(step))
    return step * (MAX_STEP_RAD / biggest) if biggest > MAX_STEP_RAD else step


def _past_limits(prob: _Problem, state, step, bounds) -> np.ndarray:
    """(n,) True for the joint axes at a limit that ``step`` pushes further."""
    x = state[2][prob.jf, prob.kf]
    lo, hi = bounds
    nj = len(x)
    past = np.zeros(prob.n, dtype=bool)
    past[:nj] = ((x <= lo) & (step[:nj] < 0)) | ((x >= hi) & (step[:nj] > 0))
    return past


def _hold_pins(prob: _Problem, state, bounds):
    """``state`` moved back onto its pins (least-change Newton steps on the pins alone), with
    its evaluation; (state, None) when that does not converge (the step was too long)."""
    ev = prob.evaluate(*state)
    weights = 1.0 / prob.stiff
    for _ in range(PIN_ROUNDS):
        pins, jp = ev[1], ev[3]
        if len(pins) == 0 or np.max(np.abs(pins)) < PIN_TOLERANCE:
            return state, ev
        state = _apply(_pin_step(prob, state, pins, jp, weights, bounds), state, prob, bounds)
        ev = prob.evaluate(*state)
    return state, (ev if np.max(np.abs(ev[1])) < PIN_TOLERANCE else None)


def _pin_step(prob: _Problem, state, pins, jp, weights, bounds) -> np.ndarray:
    """The least-change step that zeroes the linearised pins, over the axes it does not push
    past a limit."""
    act = np.ones(prob.n, dtype=bool)
    for _ in range(4):
        jw = jp[:, act] * weights[act]
        step = np.zeros(prob.n)
        step[act] = -jw.T @ np.linalg.lstsq(jw @ jp[:, act].T, pins, rcond=None)[0]
        past = _past_limits(prob, state, step, bounds) & act
        if not past.any():
            break
        act &= ~past
    return step


def _apply(step, state, prob: _Problem, bounds):
    p, r0, joints = state
    n = len(prob.jf)
    joints = joints.copy()
    joints[prob.jf, prob.kf] = np.clip(joints[prob.jf, prob.kf] + step[:n], *bounds)
    if prob.ch.root != "fixed":
        p = p + step[n : n + 3]
    if prob.ch.root == "free":
        r0 = Rotation.from_rotvec(step[n + 3 : n + 6]).as_matrix() @ r0
    return p, r0, joints


def _result(model, pose, ch, state, target, fr0, iterations) -> ReachResult:
    p, r0, joints = state
    rotation = pose.root_rotation
    if ch.root == "free":
        rotation = euler_zxy_from_matrix(r0, reference=pose.root_rotation)
    out = pose.with_angles(root_position=p, root_rotation=rotation, joints=joints)
    fr = forward(model, out.root_position, out.root_rotation, out.joints)
    pins = list(ch.pins)
    shift = np.linalg.norm(fr.origin[0, pins] - fr0.origin[0, pins], axis=-1)
    turn = [Rotation.from_matrix(a @ b.T).magnitude() for a, b in zip(fr.rotation[0, pins], fr0.rotation[0, pins])]
    return ReachResult(
        pose=out,
        distance_m=float(np.linalg.norm(fr.com[0, ch.body] - np.asarray(target, dtype=float))),
        pin_shift_m=float(max(shift, default=0.0)),
        pin_turn_rad=float(max(turn, default=0.0)),
        iterations=iterations,
    )
