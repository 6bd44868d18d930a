"""Several distinct valid suggestions for one input, ranked by objective (``--alternatives K``).

The objective can have minima close in value but far apart in pose (pose2: the box lifted
above the head, objective 1399.6, or the arms hanging, 1401.3, with less than half the effort).
One search from the input finds only the nearest: the first suggestion, alternative 1. Further
searches start from it with one joint group put back to the zero pose (``data/alternatives.toml``,
in order of promise). A start whose objective is more than ``start_within`` times the first
suggestion's is not searched: such a start has lifted a contact off its plane or put a limb in
the body, and every such search measured on the seven scenarios spent its iterations undoing
that and fell back into the first minimum. The searches stop once ``k`` distinct valid suggestions
(:mod:`dessin.optimize.feasibility`) are found, or once they have cost ``budget`` times the first
suggestion's objective evaluations (a count, not a clock: the same input finds the same
alternatives on any machine). Two suggestions are distinct when some joint differs by at least
``distinct_deg``.
"""

from __future__ import annotations

import functools
import time
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from dessin.model.body import BodyModel, default_model
from dessin.model.pose import Pose
from dessin.model.sides import stem
from dessin.optimize.methods import Optimizer, Suggestion


@functools.cache
def settings() -> dict:
    return tomllib.loads(resources.files("dessin").joinpath("data/alternatives.toml").read_text(encoding="utf-8"))


def starts(first: Pose, model: BodyModel) -> list[tuple[str, Pose]]:
    """``(name, start)`` of every further search, in order of promise: ``first`` with each
    ``[[start]]`` group's joints at the zero pose's angle."""
    out = []
    for spec in settings()["start"]:
        zero = [j for j, name in enumerate(model.joint_names) if stem(name) in spec["zero"] or name in spec["zero"]]
        joints = first.joints.copy()
        joints[zero] = 0.0
        out.append((spec["name"], first.with_angles(joints=joints)))
    return out


def promising(optimizer: Optimizer, first: Suggestion, pose: Pose, candidates: list[tuple[str, Pose]],
              **judge) -> list[tuple[str, Pose]]:
    """The ``candidates`` whose objective for ``pose`` (:meth:`Optimizer.objectives`, ``judge``
    its settings) is at most ``start_within`` times ``first``'s."""
    if not candidates:
        return []
    _, totals = optimizer.objectives(pose, [c for _, c in candidates], **judge)
    limit = settings()["start_within"] * first.report["objective_after"]
    return [c for c, total in zip(candidates, totals) if total <= limit]


def alternative_path(path, rank: int) -> Path:
    """Where suggestion ``rank`` (1 = the best) is written: ``path`` itself, then its stem with -2, -3 ..."""
    p = Path(path)
    return p if rank == 1 else p.with_name(f"{p.stem}-{rank}{p.suffix}")


def distinct(a: Pose, b: Pose) -> bool:
    """Whether two poses differ by at least ``distinct_deg`` at some joint."""
    return bool(np.rad2deg(np.abs(a.joints - b.joints)).max() >= settings()["distinct_deg"])


def alternatives(pose: Pose, k: int, *, seed: int = 0, model: BodyModel | None = None,
                 optimizer: Optimizer | None = None, first: Suggestion | None = None, stop=None,
                 contact_model: str = "friction", objective: str | None = None, **suggest_args) -> list[Suggestion]:
    """Up to ``k`` distinct valid suggestions for ``pose``, best objective first (fewer when the
    searches find fewer), from ``optimizer`` (default a new one: every search shares its solver).
    ``first``: the fast method's suggestion for ``pose`` when the caller has it (made with the
    same arguments), else it is made here. ``stop``: called before each further search; True
    ends the search with what it has found (the doll released meanwhile). Each report gains
    ``alternative`` (its rank, 1 = best), ``start`` (the search it came from), and of all the
    searches, the first's included: ``alternatives_seconds``, ``alternatives_searched`` (their
    starts' names, in order) and ``alternatives_evaluations`` (their objective evaluations)."""
    model = model or default_model()
    optimizer = optimizer or Optimizer()
    args = dict(seed=seed, model=model, contact_model=contact_model, objective=objective, **suggest_args)
    t0 = time.perf_counter() - (first.report["seconds"] if first is not None else 0.0)
    if first is None:
        first = optimizer.suggest(pose, "fast", **args)
    first.report["start"] = "input"
    found = [first] if first.report["valid"] else []
    searched, spent = ["input"], 0
    budget = settings()["budget"] * max(first.report["evaluations"], 1)
    judge = dict(contact_model=contact_model, model=model, objective=objective)
    for name, start in promising(optimizer, first, pose, starts(first.pose, model), **judge):
        if len(found) >= k or spent >= budget or (stop is not None and stop()):
            break
        out = optimizer.suggest(pose, "fast", warm_start=start, **args)
        searched.append(name)
        spent += out.report["evaluations"]
        if out.report["valid"] and all(distinct(out.pose, other.pose) for other in found):
            out.report["start"] = name
            found.append(out)
    kept = sorted(found, key=lambda s: s.report["objective_after"])
    record = {"alternatives_seconds": time.perf_counter() - t0, "alternatives_searched": searched,
              "alternatives_evaluations": first.report["evaluations"] + spent}
    for rank, out in enumerate(kept, 1):
        out.report.update(alternative=rank, **record)
    return kept
