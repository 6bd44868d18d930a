"""Physical checks of a suggestion: can a real body hold it still where it is?

The suggestion's statics under its input's contacts (the
:class:`~dessin.optimize.objective.Problem` built on the input), as figures
held to ``LIMITS``, one check each:

- ``contacts_held``: ``drift_m``, the largest distance of a contact point that
  touched in the input from its contact plane (neither floating nor sunk);
- ``no_pulling``: ``pull_n``, how far the most negative normal force goes
  below zero (a contact can push, not pull);
- ``in_friction_cones``: ``cone_excess_n``, the largest tangential force beyond
  mu times the normal force (the friction model's pyramids are inscribed in
  the cone, so only the paper model, whose forces may point anywhere, fails);
- ``residual_ok``: ``residual_force_n`` and ``residual_moment_nm``, what the
  contacts leave unbalanced.

``feasible`` is all four.
"""

from __future__ import annotations

import numpy as np

from dessin.model.pose import Pose

# A contact point 1 cm off its plane visibly floats or sinks; forces are exact to round-off
# where they are physical; a newton (metre) of imbalance is 0.2 % of the body's weight.
LIMITS = {"drift_m": 0.01, "pull_n": 1e-6, "cone_excess_n": 1e-6, "residual_force_n": 1.0, "residual_moment_nm": 1.0}
CHECKS = {"contacts_held": ("drift_m",), "no_pulling": ("pull_n",), "in_friction_cones": ("cone_excess_n",),
          "residual_ok": ("residual_force_n", "residual_moment_nm")}


def figures(problem, pose: Pose) -> dict:
    """The figures of ``LIMITS`` for ``pose`` under ``problem``'s contacts."""
    ev = problem.evaluate(pose.root_position[None], pose.joints[None])
    st, sc = ev.statics, problem.constraints
    forces = np.asarray(st.forces[0])
    normals = sc.contact_normal[st.point_contact] if len(forces) else np.zeros((0, 3))
    mu = sc.contact_friction[st.point_contact] if len(forces) else np.zeros(0)
    fn = np.einsum("ki,ki->k", forces, normals)
    ft = np.linalg.norm(forces - fn[:, None] * normals, axis=1)
    drift = np.asarray(ev.contact_drift)[0]
    return {
        "drift_m": float(drift.max()) if drift.size else 0.0,
        "pull_n": float(max(0.0, -fn.min())) if fn.size else 0.0,
        "cone_excess_n": float(max(0.0, (ft - mu * fn).max())) if fn.size else 0.0,
        "residual_force_n": float(np.linalg.norm(st.residual_force[0])),
        "residual_moment_nm": float(np.linalg.norm(st.residual_moment[0])),
    }


def checks(problem, suggestion: Pose) -> dict:
    """The four checks, ``feasible`` and the figures for ``suggestion``; ``problem`` is built on its input."""
    out = figures(problem, suggestion)
    for check, keys in CHECKS.items():
        out[check] = all(out[k] <= LIMITS[k] for k in keys)
    out["feasible"] = all(out[check] for check in CHECKS)
    return out
