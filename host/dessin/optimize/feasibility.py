"""Physical checks of a suggestion: can a real body hold it still where it is?

Four checks, each on the suggestion's statics against its input's contacts
(the :class:`~dessin.optimize.objective.Problem` built on the input):

- ``contacts_held``: every contact point that touched in the input still lies
  within ``HELD_DRIFT_M`` of its contact plane (neither floating nor sunk);
- ``no_pulling``: no contact force pulls the body onto its surface
  (normal component below ``-adhesion_tolerance`` x the weight);
- ``in_friction_cones``: every contact force lies inside its friction cone,
  ``|f_t| <= mu f_n`` (the friction model's pyramids are inscribed in the
  cone, so only the paper model, whose forces may point anywhere, fails it);
- ``residual_ok``: the force and moment the contacts leave unbalanced are
  within the statics' ``feasibility_tolerance`` x the weight.

``feasible`` is all four.
"""

from __future__ import annotations

import numpy as np

from dessin.model.pose import Pose

# A contact point further than this off its plane visibly floats or sinks at human scale
# (the fast method keeps the six scenarios' drift under 1.5 mm; 20 mm, the objective's
# touching tolerance, would pass a foot hovering two centimetres above the floor).
HELD_DRIFT_M = 0.005
# Slack on the cone for round-off: forces on a pyramid edge lie exactly on the cone.
CONE_SLACK = 1e-6


def checks(problem, suggestion: Pose) -> dict:
    """The four checks and their figures for ``suggestion``; ``problem`` is built on its input."""
    ev = problem.evaluate(suggestion.root_position[None], suggestion.joints[None])
    st = ev.statics
    weight = st.total_mass * float(np.linalg.norm(problem.model.gravity))
    forces = np.asarray(st.forces[0])  # (K, 3)
    normals = np.asarray(problem.plan.normals)
    mu = np.asarray(problem.constraints.contact_friction)[np.asarray(st.point_contact, dtype=int)]
    fn = np.einsum("ki,ki->k", forces, normals)
    ft = np.linalg.norm(forces - fn[:, None] * normals, axis=1)
    drift = np.asarray(ev.contact_drift)[0]
    residual_force = float(np.linalg.norm(st.residual_force[0]))
    residual_moment = float(np.linalg.norm(st.residual_moment[0]))
    tol = problem.settings.feasibility_tolerance * weight
    out = {
        "contacts_held": bool(drift.size == 0 or drift.max() <= HELD_DRIFT_M),
        "contact_drift_m": float(drift.max()) if drift.size else 0.0,
        "no_pulling": bool(fn.size == 0 or fn.min() >= -problem.settings.adhesion_tolerance * weight),
        "min_normal_force_n": float(fn.min()) if fn.size else 0.0,
        "in_friction_cones": bool(np.all(ft <= mu * np.maximum(fn, 0.0) + CONE_SLACK * weight)),
        "max_tangential_excess_n": float(np.max(ft - mu * np.maximum(fn, 0.0), initial=0.0)),
        "residual_force_n": residual_force,
        "residual_moment_nm": residual_moment,
        "residual_ok": bool(residual_force <= tol and residual_moment <= tol),
    }
    out["feasible"] = out["contacts_held"] and out["no_pulling"] and out["in_friction_cones"] and out["residual_ok"]
    return out
