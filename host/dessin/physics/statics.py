"""Static equilibrium: contact forces and generalized joint torques, batched.

Everything here is evaluated for a whole batch of candidate poses at once
(leading axis ``B``); the joint tree enters only through precomputed subtree
masks (a :class:`Plan`, built once per problem), never a loop over
candidates (the friction solver's fallback excepted, see :mod:`dessin.physics.nnls`).

Conventions (docs/DESIGN.md):

- World frame X forward, Y left, Z up; SI units.
- Generalized joint torque ``tau_k = a_k . m``: ``m`` is the world moment the
  joint exerts on its child subtree about the joint centre (the paper's
  Eqs. 3-6 "cut the tree" balance: ``m = -sum over the subtree of r x f`` for
  gravity, loads and contact forces), ``a_k`` the joint's three Euler axes
  (``kinematics.joint_axes``). Arrays ``(B, 18, 3)``, columns ``(z, x, y)``.
- ``passive`` is the paper's tau-hat (``dessin.model.passive``); a joint's whole
  effort is ``torque + passive``.
- Residuals are what the contact forces leave unbalanced: force (N) and
  moment about the whole-body centre of mass (N m), loads included.

Two contact models:

``paper``
    The seed paper's Eq. 2: one force per contact, acting at the centroid of
    the contact's points, the minimum-norm least-squares solution of
    ``sum f + W = 0, sum r x f + M_W = 0``. Forces may pull (adhesion); the
    objective penalises that (Eq. 9), and :attr:`Statics.adhesion` reports it.
``friction`` (default)
    The paper's Section 5 future work: at every contact point a unilateral
    force inside a linearised friction pyramid (``pyramid_sides`` generators
    ``n + mu t``), chosen to minimise ``sum_j w_j |tau_j + tau_hat_j|^2 +
    k_equilibrium |residual|^2 + ridge |lambda|^2``: a non-negative least-squares
    problem in the generator magnitudes, solved exactly (:mod:`dessin.physics.nnls`),
    warm-started from a nearby pose's set of loaded edges. Feasible poses
    come out balanced to ~1e-4 N (k_equilibrium 1e6 per N^2).

A pose is *feasible* when the residual force and moment are within
``feasibility_tolerance`` of the total weight (and, for the paper model, no
contact pulls). An infeasible pose is reported as such with its residuals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.kinematics import Frames, joint_axes, subtree_mask
from dessin.model.rotation import cross
from dessin.physics.nnls import nnls
from dessin.model.passive import PassiveModel
from dessin.physics.constraints import Constraints

CONTACT_MODELS = ("friction", "paper")
DEFAULT_CONTACT_MODEL = "friction"


@dataclass(frozen=True)
class StaticsSettings:
    """Numerical settings of the contact models (all overridable via pose options)."""

    k_equilibrium: float = 1e6  # weight of |residual force|^2 + |residual moment / 1 m|^2 in the friction model
    ridge: float = 1e-6  # weight of |lambda|^2 (generator magnitudes, N): picks the smallest forces among equals
    pyramid_sides: int = 4  # generators of the linearised friction cone
    feasibility_tolerance: float = 1e-3  # residual / total weight (force) or / (total weight * 1 m) (moment)
    adhesion_tolerance: float = 1e-6  # paper model: f.n below -tol * total weight counts as pulling
    # friction model's NNLS: "batched" (lock-step over the batch, numpy only: no loop over
    # candidates) or "hybrid" (a batched solve on the warm start's support, then SciPy's compiled
    # NNLS per unsettled candidate: 2-3x faster on diverse batches, measured; same optimum)
    solver: str = "batched"


@dataclass
class Statics:
    """Statics of a batch of B poses; K force application points."""

    contact_model: str
    points: np.ndarray  # (B, K, 3) world points where the contact forces act
    forces: np.ndarray  # (B, K, 3) contact forces on the body (N, world)
    point_contact: np.ndarray  # (K,) index of each point's contact in the pose
    point_body: np.ndarray  # (K,) body index
    point_name: tuple[str, ...]  # (K,) body.toml point name ("centroid" for the paper model)
    torque: np.ndarray  # (B, 18, 3) generalized joint torques (N m), (z, x, y)
    passive: np.ndarray  # (B, 18, 3) tau-hat (N m)
    residual_force: np.ndarray  # (B, 3) N
    residual_moment: np.ndarray  # (B, 3) N m about the whole-body COM
    feasible: np.ndarray  # (B,) bool
    adhesion: np.ndarray  # (B,) sum of |f| over contacts with f.n < 0 (paper model; 0 for friction)
    com: np.ndarray  # (B, 3) whole-body COM (loads included)
    total_mass: float  # kg, body plus loads
    converged: np.ndarray = field(default=None)  # (B,) solver status (friction model)
    support: np.ndarray | None = None  # (B, K * sides) pyramid edges in use (friction model): a warm start
    magnitudes: np.ndarray | None = None  # (B, K * sides) N, the edge magnitudes (friction model): the NLP's start

    @property
    def batch(self) -> int:
        return self.torque.shape[0]

    @property
    def effort(self) -> np.ndarray:
        """(B, 18, 3) torque + passive: what the muscles must supply."""
        return self.torque + self.passive


# ---------------------------------------------------------------- building blocks


def subtree_torques(axes, centres, inside, points, forces) -> np.ndarray:
    """Generalized torques (B, 18, 3) of forces (B, N, 3) acting at points (B, N, 3).

    The cut-the-tree balance: each joint's moment on its child subtree is
    ``m_j = -sum_{n in subtree} (x_n - o_j) x f_n = -(sum x_n x f_n - o_j x sum f_n)``
    and ``tau_jk = a_jk . m_j``. ``inside`` (18, N) says which forces act on
    each joint's subtree. Positions should be relative to a nearby origin.
    """
    s = inside.astype(float)
    f_sub = np.einsum("jn,bni->bji", s, forces)
    m_sub = np.einsum("jn,bni->bji", s, cross(points, forces))
    m = cross(centres, f_sub) - m_sub
    return np.einsum("bjki,bji->bjk", axes, m)


def _equilibrium_map(points: np.ndarray, com: np.ndarray) -> np.ndarray:
    """(B, 6, N, 3): whole-body force and moment about ``com`` per unit force at each point."""
    b, n, _ = points.shape
    r = points - com[:, None, :]
    eye = np.broadcast_to(np.eye(3), (b, n, 3, 3))  # [b, n, row, col]
    # moment row i of r x f: (r x e_col)_i
    mom = cross(r[:, :, None, :], np.eye(3)[None, None])  # [b, n, col, i]
    e = np.concatenate([eye, np.swapaxes(mom, -1, -2)], axis=2)  # (B, N, 6, 3)
    return np.moveaxis(e, 1, 2)  # (B, 6, N, 3)


def _tangents(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents per unit normal (C, 3) -> (C, 3), (C, 3)."""
    helper = np.where(np.abs(normal[:, [2]]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    t1 = cross(normal, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, cross(normal, t1)


def pyramid_generators(normal: np.ndarray, mu: np.ndarray, sides: int = 4) -> np.ndarray:
    """Edges of the linearised friction cones: (C, S, 3) ``n + mu (cos a t1 + sin a t2)``.

    The pyramid is inscribed in the cone (its edges lie on the cone). With
    ``mu = 0`` every edge is the normal.
    """
    t1, t2 = _tangents(normal)
    ang = 2.0 * np.pi * np.arange(sides) / sides
    tang = np.cos(ang)[None, :, None] * t1[:, None, :] + np.sin(ang)[None, :, None] * t2[:, None, :]
    return normal[:, None, :] + mu[:, None, None] * tang


# ---------------------------------------------------------------- the solver


@dataclass(frozen=True)
class Plan:
    """Everything about a constraints's statics that does not depend on the pose: built once per problem."""

    contact_model: str
    mask: np.ndarray  # (18, 19) subtree mask
    g_bodies: np.ndarray  # (G,) bodies carrying the weights (19 COMs, then the loads)
    g_masses: np.ndarray  # (G,) kg
    g_forces: np.ndarray  # (G, 3) N
    g_inside: np.ndarray  # (18, G) float: weight g on joint j's subtree
    bodies: np.ndarray  # (K,) bodies of the force points
    contact_of: np.ndarray  # (K,) their contacts
    names: tuple[str, ...]
    inside: np.ndarray  # (18, K) float
    rows: np.ndarray  # joints whose subtree holds a force point (friction model)
    rows_inside: np.ndarray  # (R, K) bool
    generators: np.ndarray | None  # (K, S, 3) pyramid edges (friction model)
    normals: np.ndarray  # (K, 3)


def make_plan(model: BodyModel, constraints: Constraints, contact_model: str, settings: StaticsSettings) -> Plan:
    """The pose-independent part of :func:`solve_statics`."""
    if contact_model not in CONTACT_MODELS:
        raise ValueError(f"contact model must be one of {CONTACT_MODELS}, got {contact_model!r}")
    mask = subtree_mask(model)
    g_masses = np.concatenate([model.mass, constraints.load_mass])
    g_bodies = np.concatenate([np.arange(model.n_bodies), constraints.load_body]).astype(int)
    if contact_model == "paper":
        bodies, contact_of = constraints.contact_body, np.arange(constraints.n_contacts)
        names = ("centroid",) * constraints.n_contacts
    else:
        bodies, contact_of = constraints.point_body, constraints.point_contact
        names = constraints.point_name
    rows = np.flatnonzero(mask[:, bodies].any(axis=1))
    gens = None
    if contact_model == "friction" and len(bodies):
        gens = pyramid_generators(constraints.contact_normal, constraints.contact_friction, settings.pyramid_sides)[contact_of]
    return Plan(
        contact_model=contact_model,
        mask=mask,
        g_bodies=g_bodies,
        g_masses=g_masses,
        g_forces=g_masses[:, None] * model.gravity,
        g_inside=mask[:, g_bodies].astype(float),
        bodies=np.asarray(bodies, dtype=int),
        contact_of=np.asarray(contact_of, dtype=int),
        names=tuple(names),
        inside=mask[:, bodies].astype(float),
        rows=rows,
        rows_inside=mask[rows][:, bodies],
        generators=gens,
        normals=constraints.contact_normal[contact_of].reshape(-1, 3),
    )


def solve_statics(
    model: BodyModel,
    constraints: Constraints,
    frames: Frames,
    joints: np.ndarray,
    passive: PassiveModel,
    contact_model: str = DEFAULT_CONTACT_MODEL,
    settings: StaticsSettings | None = None,
    joint_weight: np.ndarray | None = None,
    warm_start: np.ndarray | None = None,
    plan: Plan | None = None,
) -> Statics:
    """Contact forces, torques and residuals for the poses in ``frames``.

    ``joints`` (B, 18, 3) rad are the angles ``frames`` was computed from
    (for the joint axes and tau-hat). ``joint_weight`` (18,) are the w_i the
    friction model's force choice minimises with (default: the model's).
    ``warm_start`` (K * sides,) bool: the pyramid edges a nearby pose used
    (``Statics.support``); it only saves solver iterations. ``plan``: the
    pose-independent arrays (:func:`make_plan`), when evaluating many times;
    it fixes ``contact_model``.
    """
    settings = settings or StaticsSettings()
    if plan is None:
        plan = make_plan(model, constraints, contact_model, settings)
    joints = np.asarray(joints, dtype=float).reshape(frames.batch, model.n_joints, 3)
    weight_w = model.joint_weight if joint_weight is None else np.asarray(joint_weight, dtype=float)
    axes = joint_axes(model, frames, joints)  # (B, 18, 3, 3)
    tau_hat = passive.torque(joints)
    b, k = frames.batch, len(plan.bodies)

    # Positions relative to the root: keeps the moments well-conditioned far from the origin.
    here = frames.origin[:, :1]
    centres = frames.origin[:, 1:] - here  # joint j moves body j + 1; its centre is that body's origin
    g_points = frames.com - here
    if len(constraints.load_body):
        g_points = np.concatenate([g_points, constraints.loads_world(frames) - here], axis=1)
    total_mass = float(plan.g_masses.sum())
    weight = total_mass * float(np.linalg.norm(model.gravity))
    com = np.einsum("g,bgi->bi", plan.g_masses, g_points) / total_mass
    tau_g = subtree_torques(axes, centres, plan.g_inside, g_points, np.broadcast_to(plan.g_forces, g_points.shape))
    # Gravity's moment about the COM is zero by definition; its force is the weight.
    e_g = np.zeros((b, 6))
    e_g[:, :3] = plan.g_forces.sum(axis=0)

    if plan.contact_model == "paper":
        points = constraints.contact_points_world(frames) - here
    else:
        points = constraints.points_world(frames) - here
    converged = np.ones(b, dtype=bool)
    support = magnitudes = None
    if k == 0:
        forces = np.zeros((b, 0, 3))
    elif plan.contact_model == "paper":
        e = _equilibrium_map(points, com).reshape(b, 6, 3 * k)
        forces = -(np.linalg.pinv(e, rcond=1e-10) @ e_g[..., None])[..., 0].reshape(b, k, 3)
    else:
        # Only joints with a contact in their subtree have torques the forces change.
        rows = plan.rows
        forces, converged, magnitudes = _friction_forces(
            plan.generators, axes[:, rows], centres[:, rows], plan.rows_inside, points, com,
            (tau_g + tau_hat)[:, rows], e_g, weight_w[rows], settings, warm_start,
        )
        support = magnitudes > 0.0

    torque = tau_g + subtree_torques(axes, centres, plan.inside, points, forces)
    resid = e_g + np.concatenate([forces.sum(axis=1), cross(points - com[:, None], forces).sum(axis=1)], axis=1)
    fn = np.einsum("bni,ni->bn", forces, plan.normals)
    adhesion = np.where(fn < 0.0, np.linalg.norm(forces, axis=-1), 0.0).sum(axis=1)
    tol = settings.feasibility_tolerance * weight
    feasible = (np.linalg.norm(resid[:, :3], axis=1) <= tol) & (np.linalg.norm(resid[:, 3:], axis=1) <= tol)
    if plan.contact_model == "paper":
        feasible &= ~(fn < -settings.adhesion_tolerance * weight).any(axis=1)
    contact_model, bodies, contact_of, names = plan.contact_model, plan.bodies, plan.contact_of, plan.names
    return Statics(
        contact_model=contact_model,
        points=points + here,
        forces=forces,
        point_contact=np.asarray(contact_of),
        point_body=np.asarray(bodies),
        point_name=tuple(names),
        torque=torque,
        passive=tau_hat,
        residual_force=resid[:, :3],
        residual_moment=resid[:, 3:],
        feasible=feasible,
        adhesion=adhesion,
        com=com + here[:, 0],
        total_mass=total_mass,
        converged=converged,
        support=support,
        magnitudes=magnitudes,
    )


def _friction_forces(gen, axes, centres, inside, points, com, tau0, e0, joint_weight, settings, start):
    """NNLS over pyramid edge magnitudes -> forces (B, K, 3), converged (B,), magnitudes (B, K*S).

    The columns are the effects of a unit force along edge s at point k:
    on the torques, ``-a_j . ((x_k - o_j) x g_ks) = -(a_j . (x_k x g_ks) - (a_j x o_j) . g_ks)``
    (two batched matrix products), and on the whole-body force and moment.
    ``axes`` (B, R, 3, 3), ``centres`` (B, R, 3), ``inside`` (R, K) are for
    the R joints with a contact point in their subtree.
    """
    b, k = points.shape[:2]
    s = gen.shape[1]
    n = k * s
    g_flat = gen.reshape(n, 3)
    x_cross_g = cross(points[:, :, None, :], gen[None]).reshape(b, n, 3)  # (B, KS, 3)
    a_rows = axes.reshape(b, -1, 3)  # (B, 3R, 3)
    a_cross_o = cross(axes, centres[:, :, None, :]).reshape(b, -1, 3)  # (B, 3R, 3)
    ta = a_cross_o @ g_flat.T - a_rows @ x_cross_g.transpose(0, 2, 1)  # (B, 3R, KS)
    ta *= np.repeat(np.repeat(inside, 3, axis=0), s, axis=1)
    sw = np.repeat(np.sqrt(joint_weight), 3)
    ta *= sw[None, :, None]
    moment = x_cross_g - cross(com[:, None, :], g_flat[None])  # about the COM
    ea = np.concatenate([np.broadcast_to(g_flat.T, (b, 3, n)), moment.transpose(0, 2, 1)], axis=1)  # (B, 6, KS)
    t0 = tau0.reshape(b, -1) * sw
    h = ta.transpose(0, 2, 1) @ ta
    h += settings.ridge * np.eye(n)  # strictly convex: the edge magnitudes are unique
    g = -(ta.transpose(0, 2, 1) @ t0[..., None])[..., 0]
    root_k, root_r = np.sqrt(settings.k_equilibrium), np.sqrt(settings.ridge)

    def stacked(i):
        """Problem i as plain least squares [T; sqrt(k) E; sqrt(ridge) I] x ~ [-t0; -sqrt(k) e0; 0]."""
        m = np.concatenate([ta[i], root_k * ea[i], root_r * np.eye(n)], axis=0)
        return m, np.concatenate([-t0[i], -root_k * e0[i], np.zeros(n)])

    lam, converged = nnls(
        h, g, ea, -e0, settings.k_equilibrium, start=start, stacked=stacked if settings.solver == "hybrid" else None
    )
    forces = np.einsum("bks,ksi->bki", lam.reshape(b, k, s), gen)
    return forces, converged, lam
