"""Physical checks of a suggestion, as yes/no: can a real body hold it still where it is?

The figures are :func:`dessin.optimize.suggestion.physical_checks` (the
suggestion's statics under its input's contacts), each held to its
``PHYSICAL_LIMITS`` entry; one check per figure or pair:

- ``contacts_held``: ``drift_m``, the largest distance of a contact point that
  touched in the input from its contact plane (neither floating nor sunk);
- ``no_pulling``: ``pull_n``, how far the most negative normal force goes
  below zero (a contact can push, not pull);
- ``in_friction_cones``: ``cone_excess_n``, the largest tangential force beyond
  mu times the normal force (the friction model's pyramids are inscribed in
  the cone, so only the paper model, whose forces may point anywhere, fails);
- ``residual_ok``: ``residual_force_n`` and ``residual_moment_nm``, what the
  contacts leave unbalanced.

``feasible`` is all four (:func:`~dessin.optimize.suggestion.physically_ok`).
"""

from __future__ import annotations

from dessin.model.pose import Pose
from dessin.optimize.suggestion import PHYSICAL_LIMITS, physical_checks, physically_ok

CHECKS = {"contacts_held": ("drift_m",), "no_pulling": ("pull_n",), "in_friction_cones": ("cone_excess_n",),
          "residual_ok": ("residual_force_n", "residual_moment_nm")}
FIGURES = tuple(PHYSICAL_LIMITS)


def checks(problem, suggestion: Pose) -> dict:
    """The four checks, ``feasible`` and the figures for ``suggestion``; ``problem`` is built on its input."""
    out = physical_checks(problem, suggestion)
    for check, keys in CHECKS.items():
        out[check] = all(out[k] <= PHYSICAL_LIMITS[k] for k in keys)
    out["feasible"] = physically_ok(out)
    return out
