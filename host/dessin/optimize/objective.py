"""The objective of the pose search: T + D + Q (the paper's Eqs. 1 and 9-12).

For a candidate pose (root position p_0 and the 18 joints' ZXY angles; the
root's rotation is the input's):

    T = sum_i w_i |tau_i + tau_hat_i|^2 + E_contact + E_residual       (Eq. 10)
        tau_i: generalized joint torques (N m) from dessin.physics.statics;
        tau_hat_i: passive resistance (Eqs. 7-8); w_i: joint weights
        (Table 2, body.toml, option "joint_weights").
        E_contact = k_penalty * sum |f_i| over contacts pulling, f_i . n_i < 0
        (Eq. 9; only the paper contact model can pull).
        E_residual = k_residual * (|residual force|^2 + |residual moment / 1 m|^2):
        what the contacts cannot balance. Not in the paper (its Eq. 2 is a
        least-squares solve whose residual it ignores), so 0 for the paper
        model. For the friction model it defaults to the weight the force
        solution itself uses (k_equilibrium, 1e6 per N^2), so T is exactly
        the optimal value of the force problem: continuous, and by the
        envelope theorem its gradient is the one with the forces held fixed.
        Feasible poses come out balanced to ~1e-4 N; a pose that cannot be
        balanced pays 1e6 per N^2 (a 1 mm COM overhang ~ 0.25e6).
    D = sum_C a_j mean_points ((n . (x_p - x_p0)) / s)^2
      + sum_P a_j sum_axes c ((p_j - p_0j) / s)^2                       (Eq. 11)
        Squared displacements (docs/DESIGN.md: as printed Eq. 11 is unbounded).
        Contacts: each touching point's displacement along the normal from
        where it was in the input pose (the contact plane through it);
        targets: the held world coordinates of the body's centre of mass.
        s = "displacement_scale" (default 1 cm), so a_j is the cost of a
        1 cm displacement: the paper's a = 1000 holds a foot within ~1 cm.
      + sum_C w_slide a_j mean_points (|t_p| / s)^2                      (ours)
        t_p: the point's displacement within its contact plane. The paper
        lets a contact slide freely; then a pose on a floor can translate
        at no cost, and a search wanders along that flat direction (we saw
        suggestions half a metre from where the user put the doll). A slide
        costing w_slide (default 1e-4) of a normal displacement removes that
        flat direction yet leaves the stance free to change where it pays:
        10 cm of slide costs 10 at a = 1000. Measured on the six scenarios:
        the root stays within 6 cm unless the input cannot stand (pose5),
        and pose1 keeps 46 % torque reduction of the 58 % that free sliding
        reached by wandering 0.7 m. "w_slide": 0 restores the paper's Eq. 11.
        A contact that says "slide": false (or every contact, --no-slide)
        pays w_held instead (default 100: 1 mm costs as much as 1 cm of
        normal displacement), so its body stays where the user put it.
    Q = w_pose sum_i |theta_0i - theta_i|^2 (rad^2)                    (Eq. 12)
    V = w_volume (sum_pairs (overlap / s)^3 + sum_planes (through / s)^3)     (ours)
        The body's volume (:mod:`dessin.model.volume`, spheres fitted to the
        mannequin): ``overlap``, how far two spheres of parts that are not
        parent and child come inside each other beyond their zero-pose
        overlap; ``through``, how far a sphere of a body goes through a
        contact plane of another body, beyond where it was in the input; each
        beyond OVERLAP_TOLERANCE_M. The paper's objective
        (``objective="paper"``) is T + D + Q alone: V = 0. The NLP keeps the
        volume as constraints instead (:mod:`dessin.optimize.keep_apart`): its
        suggestions have V = 0, and an input that collides scores its V, so
        a suggestion that does not collide is better than it. The sampled
        methods (the paper's CMA-ES) minimise T + D + Q + V as it stands.

Every weight is documented in :data:`OPTIONS` and can be overridden in the
pose file's ``"options"`` object; an unknown key is a UserError naming it.
Other modules (e.g. the optimizer) declare their own option keys with
:func:`register_option`.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

import numpy as np

from dessin.model.body import BodyModel, default_model
from dessin.errors import UserError
from dessin.model.kinematics import Frames, forward
from dessin.model.passive import passive_model
from dessin.model.pose import DEFAULT_CONTACT_WEIGHT, DEFAULT_TARGET_WEIGHT, Pose
from dessin.physics.constraints import DEFAULT_CONTACT_TOLERANCE, DEFAULT_FRICTION, Constraints, compile_constraints
from dessin.physics.statics import CONTACT_MODELS, DEFAULT_CONTACT_MODEL, Statics, StaticsSettings, make_plan, solve_statics

# The slide weight of a contact that may not slide, as a fraction of a_j: 100 holds it within a
# millimetre or two where sliding would pay (docs/optimizer.md, "Contacts that stay put").
W_HELD = 100.0

# name -> (default, what it is). None: depends on the contact model (see doc).

# Which objective: "volume" (the default), T + D + Q with the body's volume V (the NLP keeps the
# parts apart, dessin.optimize.keep_apart), or "paper", the paper's T + D + Q exactly.
OBJECTIVES = ("volume", "paper")
DEFAULT_OBJECTIVE = "volume"
DEFAULT_W_VOLUME = 1e5  # cubed: 1 cm of overlap costs 1e5, 1 mm 100, 5 mm 12500
PLANE_SLACK_M = 0.02  # a sphere this far through a contact plane in the input still keeps out of it
# Overlaps under this cost nothing: the NLP keeps the volume as constraints, met to IPOPT's
# tolerance (micrometres), so its solutions' V is 0 exactly, not 1e-4.
OVERLAP_TOLERANCE_M = 5e-4
COPLANAR_M = 0.01  # two contact planes this close (and parallel) are one surface

OPTIONS: dict[str, tuple[object, str]] = {
    "w_pose": (1000.0, "Eq. 12 weight of the squared joint-angle change (N^2 m^2 per rad^2)"),
    "k_penalty": (1e4, "Eq. 9 adhesion penalty per newton of pulling contact force (paper model)"),
    "k_residual": (None, "weight of the unbalanced force^2 + moment^2 in T; default 0 (paper), k_equilibrium (friction)"),
    "contact_weight": (DEFAULT_CONTACT_WEIGHT, "a_j of contacts whose entry gives no weight (cost of 1 displacement_scale)"),
    "target_weight": (DEFAULT_TARGET_WEIGHT, "a_j of targets whose entry gives no weight"),
    "displacement_scale": (0.01, "m: the length unit of the squared displacements of Eq. 11"),
    "w_slide": (1e-4, "in-plane slide of a contact point, as a fraction of a_j (0: slide freely, as the paper)"),
    "w_volume": (DEFAULT_W_VOLUME, "V: cost of 1 displacement_scale of overlap between body parts or through a contact plane (0: none)"),
    "w_held": (W_HELD, "in-plane slide of a contact point whose contact says \"slide\": false, as a fraction of a_j"),
    "joint_weights": ({}, "per-joint w_i overriding the paper's Table 2, e.g. {\"hip_l\": 2.0}"),
    "friction": (DEFAULT_FRICTION, "friction coefficient of contacts that give none"),
    "contact_tolerance": (DEFAULT_CONTACT_TOLERANCE, "m: a body's points this close to the surface in the input pose touch it"),
    "k_equilibrium": (StaticsSettings.k_equilibrium, "friction model: weight of the residual in the force solution"),
    "ridge": (StaticsSettings.ridge, "friction model: weight of |generator magnitudes|^2 (tie-breaker)"),
    "pyramid_sides": (StaticsSettings.pyramid_sides, "friction model: edges of the linearised friction cone"),
    "feasibility_tolerance": (StaticsSettings.feasibility_tolerance, "residual / total weight above which a pose is infeasible"),
    "force_solver": (StaticsSettings.solver, "friction model's NNLS: \"batched\" (lock-step, default) or \"hybrid\" (batched guess, then compiled per candidate)"),
}

_FOREIGN_OPTIONS: dict[str, str] = {}  # keys other modules own (register_option)


def register_option(name: str, doc: str) -> None:
    """Declare a pose-file option owned by another module, so that validation accepts it."""
    _FOREIGN_OPTIONS[name] = doc


def _number(value, key: str, where: str, *, minimum: float = 0.0, integer: bool = False) -> float:
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    if not ok or value < minimum or (integer and int(value) != value):
        kind = "an integer" if integer else "a finite number"
        raise UserError(f"field 'options.{key}': expected {kind} >= {minimum:g}, got {json.dumps(value)}", where=where)
    return int(value) if integer else float(value)


def resolve_options(options: dict, model: BodyModel, contact_model: str, where: str = "pose") -> dict:
    """Defaults merged with a pose file's ``options``, validated; the ``weights`` of a Problem."""
    if not isinstance(options, dict):
        raise UserError("field 'options': expected an object", where=where)
    for key in options:
        if key not in OPTIONS and key not in _FOREIGN_OPTIONS:
            known = ", ".join(sorted([*OPTIONS, *_FOREIGN_OPTIONS]))
            raise UserError(f"field 'options.{key}': unknown option; options are {known}", where=where)
    out = {k: v[0] for k, v in OPTIONS.items()}
    for key, value in options.items():
        if key == "joint_weights":
            if not isinstance(value, dict):
                raise UserError("field 'options.joint_weights': expected an object of joint name -> weight", where=where)
            for j, w in value.items():
                if j not in model.joint_names:
                    raise UserError(
                        f"field 'options.joint_weights.{j}': unknown joint; joints are {', '.join(model.joint_names)}",
                        where=where,
                    )
                _number(w, f"joint_weights.{j}", where)
            out[key] = {j: float(w) for j, w in value.items()}
        elif key == "force_solver":
            if value not in ("hybrid", "batched"):
                raise UserError(f"field 'options.force_solver': expected \"hybrid\" or \"batched\", got {json.dumps(value)}", where=where)
            out[key] = value
        elif key == "pyramid_sides":
            out[key] = _number(value, key, where, minimum=3, integer=True)
        elif key in ("displacement_scale",):
            out[key] = _number(value, key, where, minimum=1e-9)
        elif key in OPTIONS:
            out[key] = _number(value, key, where)
        else:
            out[key] = value  # another module's option, validated there
    if out["k_residual"] is None:
        out["k_residual"] = 0.0 if contact_model == "paper" else out["k_equilibrium"]
    w = model.joint_weight.copy()
    for j, v in out["joint_weights"].items():
        w[model.joint_index(j)] = v
    out["joint_weight"] = w  # (18,) resolved w_i
    return out


@dataclass
class Evaluation:
    """T + D + Q of a batch of B candidates, and what they are made of. Every term (B,)."""

    total: np.ndarray
    T: np.ndarray
    D: np.ndarray
    Q: np.ndarray
    statics: Statics
    frames: Frames
    T_torque: np.ndarray  # sum w |tau + tau_hat|^2
    E_contact: np.ndarray  # Eq. 9 adhesion penalty
    E_residual: np.ndarray  # unbalanced force / moment penalty
    D_contact: np.ndarray
    D_slide: np.ndarray
    D_target: np.ndarray
    contact_drift: np.ndarray  # (B, C) m: largest displacement of a contact's points along its normal
    target_error: np.ndarray  # (B, P) m: norm of the held coordinates' displacement
    V: np.ndarray | None = None  # the body's volume (zeros with the paper's objective)

    @property
    def batch(self) -> int:
        return self.total.shape[0]

    def terms(self, i: int = 0) -> dict:
        """``{"T": .., "D": .., "Q": .., "V": ..}`` of candidate ``i`` (for reports)."""
        return {"T": float(self.T[i]), "D": float(self.D[i]), "Q": float(self.Q[i]), "V": float(self.V[i])}


class Problem:
    """The optimisation problem of one input pose: evaluate T + D + Q for candidates.

    ``pose`` gives the input angles theta_0, the root rotation (held fixed),
    the constraints (contacts, targets, loads) and the ``options``. Candidates are
    ``root_position`` (B, 3) m and ``joints`` (B, 18, 3) ZXY rad.
    """

    def __init__(
        self,
        pose: Pose,
        model: BodyModel | None = None,
        contact_model: str = DEFAULT_CONTACT_MODEL,
        *,
        where: str | None = None,
        support=None,
        objective: str = DEFAULT_OBJECTIVE,
    ):
        """``support``: a guess of the pyramid edges the input's forces load (a nearby input's
        ``statics.support``), used if its length fits: speed only. ``objective``: "volume"
        (the default: T + D + Q + V) or "paper" (T + D + Q, ``w_volume`` 0)."""
        self.model = model or default_model()
        self.pose = pose
        self.where = where or (f"pose {pose.name!r}" if pose.name else "pose")
        if contact_model not in CONTACT_MODELS:
            raise UserError(f"unknown contact model {contact_model!r}; use one of {', '.join(CONTACT_MODELS)}")
        self.contact_model = contact_model
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        self.objective = objective
        self.weights = resolve_options(pose.options, self.model, contact_model, self.where)
        if objective == "paper":
            self.weights["w_volume"] = 0.0
        w = self.weights
        self.settings = StaticsSettings(
            k_equilibrium=w["k_equilibrium"],
            ridge=w["ridge"],
            pyramid_sides=w["pyramid_sides"],
            feasibility_tolerance=w["feasibility_tolerance"],
            solver=w["force_solver"],
        )
        self.passive = passive_model(self.model)
        self.constraints: Constraints = compile_constraints(
            pose, self.model, friction=w["friction"], contact_tolerance=w["contact_tolerance"]
        )
        self.plan = make_plan(self.model, self.constraints, contact_model, self.settings)
        # a_j: an entry's own weight, or the option default when the file gave none.
        self._contact_a = np.array(
            [c.weight if getattr(c, "weight_given", True) else w["contact_weight"] for c in pose.contacts], dtype=float
        )
        # the slide's weight of each contact: w_slide of a_j, or w_held of it where the contact
        # may not slide ("slide": false, --no-slide)
        self.slide_a = self._contact_a * np.array([w["w_slide"] if getattr(c, "slide", True) else w["w_held"]
                                                   for c in pose.contacts], dtype=float)
        self._target_a = np.array(
            [t.weight if getattr(t, "weight_given", True) else w["target_weight"] for t in pose.targets], dtype=float
        )
        self.theta0 = np.asarray(pose.joints, dtype=float)
        self.root_rotation = np.asarray(pose.root_rotation, dtype=float)
        self.volume, self.plane_required = self._volume_setup() if w["w_volume"] > 0 else (None, None)
        # The friction solver starts from the set of loaded pyramid edges of the
        # best candidate of the previous call (first: the input pose); nearby
        # candidates mostly share it. Speed only: the optimum is unique.
        n_edges = self.constraints.n_points * int(w["pyramid_sides"])
        self._warm = None if support is None or len(support) != n_edges else np.asarray(support, dtype=bool)
        self.initial = self.evaluate(*self.x0)  # the input's own evaluation, for the optimizer's start

    def hint_support(self, magnitudes) -> None:
        """Start the next force solve from the pyramid edges ``magnitudes`` (K * sides,) loads
        (e.g. the NLP's forces at its solution): speed only, the optimum is unique."""
        m = np.asarray(magnitudes, dtype=float)
        self._warm = m > 1e-9 * max(float(m.max(initial=0.0)), 1.0)

    @property
    def x0(self) -> tuple[np.ndarray, np.ndarray]:
        """The input pose as a batch of one: ``(root_position (1, 3), joints (1, 18, 3))``."""
        return np.asarray(self.pose.root_position, dtype=float)[None], self.theta0[None]

    def evaluate(self, root_position, joints, root_rotation=None) -> Evaluation:
        """T + D + Q of candidates: ``root_position`` (B, 3) m, ``joints`` (B, 18, 3) rad.

        Unbatched ``(3,)`` / ``(18, 3)`` inputs give B = 1. ``root_rotation``
        (B, 3) ZXY rad defaults to the input pose's.
        """
        joints = np.asarray(joints, dtype=float)
        if joints.ndim == 2:
            joints = joints[None]
        b = joints.shape[0]
        if joints.shape[1:] != (self.model.n_joints, 3):
            raise ValueError(f"joints must be (B, {self.model.n_joints}, 3), got {joints.shape}")
        root_position = np.broadcast_to(np.asarray(root_position, dtype=float).reshape(-1, 3), (b, 3))
        rr = self.root_rotation if root_rotation is None else root_rotation
        frames = forward(self.model, root_position, rr, joints)
        w = self.weights
        st = solve_statics(
            self.model, self.constraints, frames, joints, self.passive, self.contact_model, self.settings,
            w["joint_weight"], warm_start=self._warm, plan=self.plan,
        )

        effort = st.torque + st.passive
        t_torque = np.einsum("j,bj->b", w["joint_weight"], np.sum(effort**2, axis=-1))
        e_contact = w["k_penalty"] * st.adhesion
        e_resid = w["k_residual"] * (np.sum(st.residual_force**2, axis=1) + np.sum(st.residual_moment**2, axis=1))
        t = t_torque + e_contact + e_resid

        d_contact, d_slide, d_target, drift, err = self._displacements(frames)
        d = d_contact + d_slide + d_target
        q = w["w_pose"] * np.sum((joints - self.theta0) ** 2, axis=(1, 2))
        v = self._volume_cost(frames)
        if st.support is not None:
            self._warm = st.support[int(np.argmin(t + d + q + v))]
        return Evaluation(
            total=t + d + q + v, T=t, D=d, Q=q, V=v, statics=st, frames=frames,
            T_torque=t_torque, E_contact=e_contact, E_residual=e_resid,
            D_contact=d_contact, D_slide=d_slide, D_target=d_target, contact_drift=drift, target_error=err,
        )

    def _volume_setup(self):
        """The body's volume, and how far each sphere may be through each contact plane (C, S)
        (m, as a clearance): as far as it is in the input, at most touching. No limit (-inf) for
        the contact's own body, which touches by definition, nor for a sphere already more than
        PLANE_SLACK_M through the plane in the input: it lies beyond the surface's edge (legs
        under a desk, thighs behind a chair's front), since a contact plane is not a wall."""
        from dessin.model.volume import body_volume  # the reach sampling: only when V is on

        vol = body_volume(self.model)
        sc = self.constraints
        frames = forward(self.model, self.pose.root_position, self.root_rotation, self.theta0)
        clear = vol.plane_clearance(vol.spheres.world(frames), sc.contact_normal, sc.contact_offset)[0]
        required = np.where(clear >= -PLANE_SLACK_M, np.minimum(0.0, clear), -np.inf)
        # Each body touching a plane (its own contact's, or another's on the same surface: both
        # feet on the floor) rests on it as its contact says, not as the volume's spheres do.
        same = (sc.contact_normal @ sc.contact_normal.T > 1.0 - 1e-9) & \
            (np.abs(sc.contact_offset[:, None] - sc.contact_offset[None, :]) < COPLANAR_M)
        touching = (same[:, :, None] & (sc.contact_body[None, :, None] == vol.spheres.body[None, None, :])).any(axis=1)
        required[touching] = -np.inf
        return vol, required

    def _volume_cost(self, frames: Frames) -> np.ndarray:
        """V of each candidate (zeros when the objective has no volume)."""
        if self.volume is None:
            return np.zeros(frames.batch)
        s = self.weights["displacement_scale"]
        centres = self.volume.spheres.world(frames)
        through = np.maximum(0.0, self.plane_required - OVERLAP_TOLERANCE_M - self.volume.plane_clearance(
            centres, self.constraints.contact_normal, self.constraints.contact_offset))
        # the pairs that may overlap only: every evaluation (the paper's CMA-ES: whole batches)
        overlap = np.maximum(0.0, self.volume.overlapping(centres)[1] - OVERLAP_TOLERANCE_M)
        return self.weights["w_volume"] * (np.sum((overlap / s) ** 3, axis=1) + np.sum((through / s) ** 3, axis=(1, 2)))

    def _displacements(self, frames: Frames):
        sc, s = self.constraints, self.weights["displacement_scale"]
        b = frames.batch
        if sc.n_contacts:
            x = sc.points_world(frames)  # (B, K, 3)
            h = np.einsum("bki,ki->bk", x, sc.contact_normal[sc.point_contact]) - sc.point_offset
            count = np.bincount(sc.point_contact, minlength=sc.n_contacts)
            per = np.zeros((b, sc.n_contacts))
            np.add.at(per.T, sc.point_contact, ((h / s) ** 2).T)
            d_contact = (per / count) @ self._contact_a
            move = x - sc.point_input
            tangential = move - (np.einsum("bki,ki->bk", move, sc.contact_normal[sc.point_contact]))[..., None] * sc.contact_normal[sc.point_contact]
            per_slide = np.zeros((b, sc.n_contacts))
            np.add.at(per_slide.T, sc.point_contact, (np.sum(tangential**2, axis=2) / s**2).T)
            d_slide = (per_slide / count) @ self.slide_a
            drift = np.zeros((b, sc.n_contacts))
            np.maximum.at(drift.T, sc.point_contact, np.abs(h).T)
        else:
            d_contact, d_slide, drift = np.zeros(b), np.zeros(b), np.zeros((b, 0))
        if len(sc.target_body):
            disp = (frames.com[:, sc.target_body] - sc.target_position) * sc.target_axes  # (B, P, 3)
            d_target = np.sum((disp / s) ** 2, axis=2) @ self._target_a
            err = np.linalg.norm(disp, axis=2)
        else:
            d_target, err = np.zeros(b), np.zeros((b, 0))
        return d_contact, d_slide, d_target, drift, err


def benchmark_evaluate(problem: Problem, batch_sizes=(1, 64), *, repeats: int = 20, seed: int = 0, sigma: float = 0.05) -> list[dict]:
    """Time :meth:`Problem.evaluate` on random candidates near the input pose.

    Candidates: the input angles plus N(0, ``sigma``) rad on every free axis
    and N(0, 1 cm) on the root (``sigma`` ~ 1e-6 mimics a finite-difference
    batch, ~0.05 a CMA-ES population). Returns one row per batch size:
    ``{"batch", "sigma", "seconds_per_call", "cpu_seconds_per_call",
    "seconds_per_candidate", "repeats"}``, each the best of three rounds of
    ``repeats`` calls (CPU time is this process's, less sensitive to other
    load on the machine than wall time).
    """
    rng = np.random.default_rng(seed)
    p0, q0 = problem.x0
    free = ~problem.model.locked
    rows = []
    for b in batch_sizes:
        q = q0 + rng.normal(scale=sigma, size=(b,) + q0.shape[1:]) * free
        p = p0 + rng.normal(scale=0.01, size=(b, 3))
        problem.evaluate(p, q)  # warm caches
        best_wall = best_cpu = math.inf
        for _ in range(3):
            t, c = time.perf_counter(), time.process_time()
            for _ in range(repeats):
                problem.evaluate(p, q)
            best_wall = min(best_wall, (time.perf_counter() - t) / repeats)
            best_cpu = min(best_cpu, (time.process_time() - c) / repeats)
        rows.append({
            "batch": b, "sigma": sigma, "seconds_per_call": best_wall, "cpu_seconds_per_call": best_cpu,
            "seconds_per_candidate": best_wall / b, "repeats": repeats,
        })
    return rows


@dataclass
class PoseStatics:
    """The statics of one pose, as a picture draws them (one row of an :class:`Evaluation`)."""

    points: np.ndarray  # (K, 3) contact points, world
    forces: np.ndarray  # (K, 3) N, the force the surface exerts on the body
    torque: np.ndarray | None = None  # (18, 3) generalized joint torques, N m
    passive: np.ndarray | None = None  # (18, 3)
    contact: np.ndarray | None = None  # (K,) index of each point's contact in the pose


def pose_statics(pose: Pose, shown: Pose | None = None, *, contact_model: str = "friction", model: BodyModel | None = None,
                 problem: Problem | None = None) -> PoseStatics | None:
    """The statics of ``shown`` (default ``pose``) under the contacts of ``pose``
    (:class:`Problem`; ``problem``: ``pose``'s own, when the caller has it, saves its force
    solve); None when the pose has no contacts."""
    if not pose.contacts:
        return None
    shown = shown if shown is not None else pose
    problem = problem or Problem(pose, model=model, contact_model=contact_model)
    ev = problem.evaluate(shown.root_position[None], shown.joints[None], shown.root_rotation[None])
    st = ev.statics
    return PoseStatics(points=st.points[0], forces=st.forces[0], torque=st.torque[0], passive=st.passive[0], contact=st.point_contact)
