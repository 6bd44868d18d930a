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

A suggestion is *valid* when it is feasible and its objective is no higher than
its input's; :func:`why_invalid` says, in a person's words, why one is not (the
command exits 3 with that line and writes nothing, :func:`require_valid`).
"""

from __future__ import annotations

from dessin.errors import NoValidSuggestion
from dessin.model.pose import Pose
from dessin.optimize.suggestion import PHYSICAL_LIMITS, physical_checks, physically_ok

CHECKS = {"contacts_held": ("drift_m",), "no_pulling": ("pull_n",), "in_friction_cones": ("cone_excess_n",),
          "residual_ok": ("residual_force_n", "residual_moment_nm")}
FIGURES = tuple(PHYSICAL_LIMITS)


# A contact normal's upward component above which the surface can hold the body up (a floor,
# a seat, a desk); below minus this it is a ceiling, between the two a wall.
UPWARD = 0.5


def checks(problem, suggestion: Pose) -> dict:
    """The four checks, ``feasible`` and the figures for ``suggestion``; ``problem`` is built on its input."""
    return judged(physical_checks(problem, suggestion))


def judged(figures: dict) -> dict:
    """``figures`` (:func:`~dessin.optimize.suggestion.physical_figures`) with the four checks and ``feasible``."""
    out = dict(figures)
    for check, keys in CHECKS.items():
        out[check] = all(out[k] <= PHYSICAL_LIMITS[k] for k in keys)
    out["feasible"] = physically_ok(out)
    return out


def surface(normal) -> str:
    """What a contact's surface is, from its normal (out of the surface, towards the body)."""
    up = normal[2] / (sum(v * v for v in normal) ** 0.5)
    return "floor" if up >= UPWARD else "ceiling" if up <= -UPWARD else "wall"


def why_invalid(pose: Pose, report: dict) -> str | None:
    """None when ``report``'s suggestion for ``pose`` is valid; else its cause, one line in a
    person's words: nothing holds the body up, else the first failed check (a contact left,
    pulling, slipping, unbalanced) or the objective above the input's. The paper's CMA-ES
    is a random search, so its failures say so and point to another seed."""
    fig = judged(report["physical_after"])
    contacts = pose.contacts
    before, after = report["objective_before"], report["objective_after"]
    worse = not after <= before
    if fig["feasible"] and not worse:
        return None
    if not fig["feasible"] and not contacts:
        return "nothing holds the body up: the pose has no contacts; add the one it stands on (a floor is [0, 0, 1])"
    if not fig["feasible"] and not any(surface(c.normal) == "floor" for c in contacts):
        kinds = sorted({surface(c.normal) for c in contacts})
        return (f"no pose of this body keeps these contacts: {_bodies(c.body for c in contacts)} push against "
                f"{' and '.join('a ' + k for k in kinds)}, and nothing holds the body up; add a contact "
                "below it (a floor is [0, 0, 1])")
    causes = [_physical_cause(fig, contacts)] if not fig["feasible"] else []
    if worse:
        causes.append(f"its objective is above the input's ({before:.6g} -> {after:.6g})")
    if report["method"] == "paper":
        return (f"the paper's CMA-ES (seed {report['seed']}) ended where {' and '.join(causes)}; "
                "try another --seed or --method fast")
    return f"no pose near this one holds still on these contacts: {' and '.join(causes)}; add the contacts the body rests on"


def _physical_cause(fig: dict, contacts) -> str:
    """The first failed physical check of ``fig`` (:func:`judged`), naming its contact."""
    worst = fig["worst"]
    if not fig["contacts_held"]:
        c = contacts[worst["drift_m"]]
        return f"{c.body} is {1000 * fig['drift_m']:.0f} mm off its {surface(c.normal)} (at most 10)"
    if not fig["no_pulling"]:
        c = contacts[worst["pull_n"]]
        return f"{c.body} would have to pull on its {surface(c.normal)} ({fig['pull_n']:.1f} N; a contact only pushes)"
    if not fig["in_friction_cones"]:
        c = contacts[worst["cone_excess_n"]]
        return f"{c.body} would slip on its {surface(c.normal)} (friction {fig['cone_excess_n']:.1f} N short)"
    return (f"the contacts leave {fig['residual_force_n']:.1f} N and {fig['residual_moment_nm']:.1f} N m "
            "unbalanced (at most 1 N and 1 N m)")


def _bodies(names) -> str:
    names = list(dict.fromkeys(names))
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def require_valid(report: dict, where: str) -> None:
    """Raise :class:`~dessin.errors.NoValidSuggestion` (exit 3) naming ``where`` when the suggestion is not valid."""
    if not report["valid"]:
        raise NoValidSuggestion(report["invalid_reason"], where=where)
