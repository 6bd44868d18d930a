"""Measures of a suggestion against its input: the optimizer report's numbers.

All lengths in metres, in the world frame.

- ``objective_before`` / ``objective_after``: T + D + Q of the input and of the
  suggestion (the input's own Q is 0), with ``terms_before`` / ``terms_after``.
- ``torque_reduction_pct``: 100 (1 - T_after / T_before): how much of the
  weighted joint-torque cost (the paper's Eq. 10) the suggestion removes.
- ``contact_drift_m``: the largest distance, along its normal, by which any
  touching contact point left its contact plane (the objective's own
  ``contact_drift``: the points that touch in the input, each against the plane
  through it there).
- ``contact_slide_m``: the largest movement of a contact body's point within its plane.
- ``target_error_m``: the largest displacement of a target body's centre of
  mass along its held axes.
- ``physical_after``: :func:`physical_figures` of the suggestion, the figures
  the four physical checks hold to ``PHYSICAL_LIMITS``.
- ``feasible_before`` / ``feasible_after``: whether the pose passes all four
  physical checks (:mod:`dessin.optimize.feasibility`): its contacts held, none
  pulling, all inside their friction cones, at most 1 N and 1 N m unbalanced.
"""

from __future__ import annotations

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.pose import Pose
from dessin.optimize.objective import Evaluation
from dessin.physics.constraints import body_points


def contact_slide(model: BodyModel, before: Pose, frames_before, frames_after) -> float:
    """The largest movement of a contact body's point within its plane, from the two poses'
    frames (``(Frames, index in its batch)`` each: the objective's own, no second pass)."""
    (fb, ib), (fa, ia) = frames_before, frames_after
    slide = 0.0
    for c in before.contacts:
        i = model.body_index(c.body)
        _, pts = body_points(model, c.body)  # the points the objective holds (its COM when it has none)
        d = fa.point(i, pts)[ia] - fb.point(i, pts)[ib]
        normal = d @ c.normal
        slide = max(slide, float(np.linalg.norm(d - normal[:, None] * c.normal, axis=1).max()))
    return slide


def headline(report: dict) -> str:
    """The suggestion's result in the words every command uses: the torque reduction, and the objective explained."""
    return (
        f"joint-torque reduction {report['torque_reduction_pct']:.1f} % "
        f"(objective T+D+Q = effort + drift + change, lower is better: "
        f"{report['objective_before']:.4g} -> {report['objective_after']:.4g})"
    )


def _pair(problem, before: Pose, after: Pose):
    """``(evaluation of both, before, after)``: ``before`` and ``after`` in one evaluation, or
    only ``after`` beside the problem's own evaluation of its input when ``before`` is that
    input. ``before`` and ``after`` come as ``(Evaluation, index in its batch)``."""
    initial = getattr(problem, "initial", None)
    if initial is not None and before is problem.pose:
        ev = problem.evaluate(after.root_position[None], after.joints[None])
        return _Stacked(initial, ev), (initial, 0), (ev, 0)
    ev = problem.evaluate(np.stack([before.root_position, after.root_position]), np.stack([before.joints, after.joints]))
    return ev, (ev, 0), (ev, 1)


class _Stacked:
    """Two single-candidate evaluations read as one of two (only what :func:`measures` reads)."""

    def __init__(self, a, b):
        self.total = np.concatenate([a.total, b.total])
        self.T, self.D, self.Q, self.V = (np.concatenate([getattr(a, k), getattr(b, k)]) for k in "TDQV")
        self.contact_drift = np.concatenate([a.contact_drift, b.contact_drift])
        self.target_error = np.concatenate([a.target_error, b.target_error])
        self.statics = _StackedStatics(a.statics, b.statics)

    terms = Evaluation.terms


class _StackedStatics:
    def __init__(self, a, b):
        for k in ("residual_force", "residual_moment"):
            setattr(self, k, np.concatenate([getattr(a, k), getattr(b, k)]))


def measures(problem, before: Pose, after: Pose, model: BodyModel) -> dict:
    """The report's numbers for ``after`` as a suggestion for ``before`` (``problem`` built on
    ``before``; ``after`` keeps its root rotation, as every suggestion does)."""
    ev, (eb, ib), (ea, ia) = _pair(problem, before, after)
    physical_before, physical_after = physical_figures(problem, eb, ib), physical_figures(problem, ea, ia)
    tb, ta = ev.terms(0), ev.terms(1)
    drift, err = np.asarray(ev.contact_drift), np.asarray(ev.target_error)
    statics = ev.statics
    return {
        "objective_before": float(ev.total[0]),
        "objective_after": float(ev.total[1]),
        "terms_before": tb,
        "terms_after": ta,
        "torque_reduction_pct": 100.0 * (1.0 - ta["T"] / tb["T"]) if tb["T"] > 0 else 0.0,
        # the objective's own measures, on the points it constrains (the contact points touching in the input)
        "contact_drift_m": float(drift[1].max()) if drift.shape[1] else 0.0,
        "contact_slide_m": contact_slide(model, before, (eb.frames, ib), (ea.frames, ia)),
        "target_error_m": float(err[1].max()) if err.shape[1] else 0.0,
        "residual_after": {"force": [float(v) for v in statics.residual_force[1]],
                           "moment": [float(v) for v in statics.residual_moment[1]]},
        # all four physical checks (docs/DESIGN.md), not only the force balance
        "physical_after": physical_after,
        "feasible_before": physically_ok(physical_before),
        "feasible_after": physically_ok(physical_after),
    }


def physical_checks(problem, pose: Pose) -> dict:
    """The suggestion's statics under ``problem``'s contacts, as numbers to hold to a limit
    (:func:`physical_figures` of one evaluation of ``pose``)."""
    return physical_figures(problem, problem.evaluate(pose.root_position, pose.joints), 0)


def physical_figures(problem, ev, i: int) -> dict:
    """Candidate ``i`` of evaluation ``ev`` under ``problem``'s contacts, as numbers to hold to a
    limit: ``drift_m`` (largest contact point distance from its plane), ``pull_n`` (most negative
    normal force), ``cone_excess_n`` (largest tangential force beyond mu times the normal
    force), ``residual_force_n`` and ``residual_moment_nm`` (what the contacts leave unbalanced);
    and ``worst``: the contact (its index in the pose file) behind each of the first three, so
    that a failed check can name it."""
    st, sc = ev.statics, problem.constraints
    f = np.asarray(st.forces[i])
    normal = sc.contact_normal[st.point_contact] if len(f) else np.zeros((0, 3))
    mu = sc.contact_friction[st.point_contact] if len(f) else np.zeros(0)
    fn = np.einsum("ki,ki->k", f, normal)
    ft = np.linalg.norm(f - fn[:, None] * normal, axis=1)
    drift = np.asarray(ev.contact_drift[i])
    excess = ft - mu * fn
    return {
        "drift_m": float(drift.max()) if drift.size else 0.0,
        "pull_n": float(max(0.0, -fn.min())) if len(fn) else 0.0,
        "cone_excess_n": float(max(0.0, excess.max())) if len(fn) else 0.0,
        "residual_force_n": float(np.linalg.norm(st.residual_force[i])),
        "residual_moment_nm": float(np.linalg.norm(st.residual_moment[i])),
        "worst": {"drift_m": int(drift.argmax()) if drift.size else None,
                  "pull_n": int(st.point_contact[fn.argmin()]) if len(fn) else None,
                  "cone_excess_n": int(st.point_contact[excess.argmax()]) if len(fn) else None},
    }


# The limits every suggestion is held to (README, "Suggesting poses")
PHYSICAL_LIMITS = {"drift_m": 0.01, "pull_n": 1e-6, "cone_excess_n": 1e-6, "residual_force_n": 1.0, "residual_moment_nm": 1.0}


def physically_ok(checks: dict) -> bool:
    return all(checks[k] <= v for k, v in PHYSICAL_LIMITS.items())
