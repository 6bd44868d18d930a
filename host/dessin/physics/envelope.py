"""The objective with the contact forces held fixed: a cheap, exact gradient for the fast optimizer.

Why this works. With the friction contact model the contact forces are the
minimiser of a convex problem: ``G*(x) = min_{lambda >= 0} G(x, lambda)``,
``G = sum_j w_j |tau_j + tau_hat_j|^2 + k_equilibrium |residual|^2`` (+ a tiny
ridge), forces ``f = sum lambda * generator`` (generators fixed in the world
frame by the contact normals). By the envelope theorem (Danskin), ``dG*/dx``
equals ``dG/dx (x, lambda*(x))``: the derivative with the forces held at
their optimum. T differs from G* only by the residual's weight (T uses the
smaller ``k_residual``) and where the contacts hold the pose that difference
and its derivative are O(1 / k_equilibrium). So the gradient needs no force
solve at the perturbed candidates: one solve at ``x`` (``Problem.evaluate``,
B = 1), then the N perturbations from plain kinematics in one batch.

The torques here are computed from scratch (the cut-the-tree moments of
docs/DESIGN.md: ``m_j = -sum over joint j's subtree of (p - o_j) x F`` for every
force F at point p -- gravity at the centres of mass, loads at their hanging
points, contact forces at their points; ``tau_jk = a_jk . m_j``), not through
the statics module's solver; ``tests/test_envelope.py`` checks that both
agree at the solved forces and that the gradient matches finite differences
of the full objective.

T weighs the residual less than the force solution does (``k_residual`` <
``k_equilibrium``); see :meth:`FixedForces.residuals` for why the gradient
uses the force solution's weight. The paper model's forces are a
pseudo-inverse, not a minimiser of T, so the optimizer differentiates that
one in full (it is cheap).
"""

from __future__ import annotations

import numpy as np

from dessin.model.kinematics import forward, joint_axes, subtree_mask
from dessin.model.rotation import cross


def applicable(problem) -> bool:
    """Whether the forces are a minimiser of (nearly) T, so that holding them gives its gradient."""
    return problem.contact_model == "friction"


class FixedForces:
    """T + D + Q of a batch of candidates with the contact forces of one solved pose."""

    def __init__(self, problem):
        self.problem = problem
        m = problem.model
        sc = problem.constraints
        self.mask = subtree_mask(m).astype(float)  # (18, 19) joint j moves body i
        g = m.gravity
        self.body_weight = m.mass[:, None] * g  # (19, 3)
        self.load_weight = sc.load_mass[:, None] * g  # (L, 3)
        self.load_inside = self.mask[:, sc.load_body]  # (18, L)
        self.point_inside = self.mask[:, sc.point_body]  # (18, K)
        self.total_mass = float(m.mass.sum() + sc.load_mass.sum())
        # D's weights as the objective uses them: a_j averaged over the contact's points
        contact_a = np.asarray(getattr(problem, "_contact_a", [c.weight for c in problem.pose.contacts]), dtype=float)
        target_a = np.asarray(getattr(problem, "_target_a", [t.weight for t in problem.pose.targets]), dtype=float)
        count = np.bincount(sc.point_contact, minlength=sc.n_contacts)
        self.point_root_weight = np.sqrt(contact_a[sc.point_contact] / count[sc.point_contact])
        self.target_root_weight = np.sqrt(target_a)

    def __call__(self, root, joints, forces, residual_weight=None) -> np.ndarray:
        """``root`` (B, 3), ``joints`` (B, 18, 3), ``forces`` (K, 3) world N at the constraints' points -> (B,) |r|^2."""
        r = self.residuals(root, joints, forces, residual_weight)
        return np.sum(r**2, axis=1)

    def residuals(self, root, joints, forces, residual_weight=None) -> np.ndarray:
        """(B, M): the objective as a sum of squares, ``|r|^2``.

        With ``residual_weight`` = ``k_residual`` this is T + D + Q exactly. The
        default is the force solution's own weight ``k_equilibrium``: that makes
        |r|^2 the value the forces minimise (plus D + Q), whose derivative with the
        forces held is exact (envelope theorem) -- and equal to T + D + Q's up to
        O(1 / k_equilibrium) wherever the contacts hold the pose (residual ~ 0),
        because the equilibrium term then acts as the Lagrange multiplier term of
        a hard constraint, which T's smaller weight would drop.

        r = [sqrt(w_j) (tau_j + tau_hat_j) (54), sqrt(weight) residual force, moment (6),
             sqrt(a_j / K_j) (n . p - d) / s per contact point,
             sqrt(w_slide a_j / K_j) t / s per contact point and axis (t: the in-plane slide),
             sqrt(a_j) disp / s per target axis,
             sqrt(w_pose) (theta - theta_0) (54)]
        """
        p = self.problem
        m, sc, w = p.model, p.constraints, p.weights
        root = np.asarray(root, dtype=float)
        joints = np.asarray(joints, dtype=float)
        fr = forward(m, root, p.root_rotation, joints)
        axes = joint_axes(m, fr, joints)  # (B, 18, 3, 3)
        centre = fr.origin[:, 1:]  # (B, 18, 3)

        # every force and where it acts: gravity at the COMs, loads, contacts
        loads_at = sc.loads_world(fr)  # (B, L, 3)
        points = sc.points_world(fr)  # (B, K, 3)
        moment_about_origin = (
            np.einsum("jn,bni->bji", self.mask, cross(fr.com, self.body_weight[None]))
            + np.einsum("jl,bli->bji", self.load_inside, cross(loads_at, self.load_weight[None]))
            + np.einsum("jk,bki->bji", self.point_inside, cross(points, forces[None]))
        )
        force_sum = (
            self.mask @ self.body_weight + self.load_inside @ self.load_weight + self.point_inside @ forces
        )  # (18, 3)
        mom = -(moment_about_origin - cross(centre, force_sum[None]))  # about each joint centre
        tau = np.einsum("bjki,bji->bjk", axes, mom)
        effort = (tau + p.passive.torque(joints)) * np.sqrt(w["joint_weight"])[None, :, None]
        b = joints.shape[0]

        # whole-body residual: force, and moment about the whole-body COM (loads included)
        com = (np.einsum("n,bni->bi", m.mass, fr.com) + np.einsum("l,bli->bi", sc.load_mass, loads_at)) / self.total_mass
        rf = np.broadcast_to(self.body_weight.sum(0) + self.load_weight.sum(0) + forces.sum(0), (b, 3))
        rm = (
            cross(fr.com - com[:, None], self.body_weight[None]).sum(1)
            + cross(loads_at - com[:, None], self.load_weight[None]).sum(1)
            + cross(points - com[:, None], forces[None]).sum(1)
        )
        k = w["k_equilibrium"] if residual_weight is None else residual_weight
        resid = np.sqrt(k) * np.concatenate([rf, rm], axis=1)

        scale = w["displacement_scale"]
        h = np.einsum("bki,ki->bk", points, sc.contact_normal[sc.point_contact]) - sc.point_offset
        d_contact = h * self.point_root_weight / scale
        normal = sc.contact_normal[sc.point_contact]
        move = points - sc.point_input
        tangential = move - np.einsum("bki,ki->bk", move, normal)[..., None] * normal
        d_slide = (tangential * (np.sqrt(w["w_slide"]) * self.point_root_weight / scale)[None, :, None]).reshape(b, -1)
        disp = (fr.com[:, sc.target_body] - sc.target_position) * sc.target_axes  # (B, P, 3)
        d_target = (disp * self.target_root_weight[None, :, None] / scale).reshape(b, -1)
        q = np.sqrt(w["w_pose"]) * (joints - p.theta0).reshape(b, -1)
        return np.concatenate([effort.reshape(b, -1), resid, d_contact, d_slide, d_target, q], axis=1)
