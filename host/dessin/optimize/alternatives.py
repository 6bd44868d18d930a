"""Several distinct valid suggestions for one input, ranked by objective (``--alternatives K``).

The objective can have minima close in value but far apart in pose (pose2: the box lifted
above the head, objective 1399.6, or the arms hanging, 1401.3, with less than half the effort).
One search from the input finds only the nearest. Here the fast method starts from the input,
from structured starts (joint groups put back to the zero pose, ``data/alternatives.toml``) and
from random perturbations of the input; the valid suggestions (:mod:`dessin.optimize.feasibility`)
are ranked by objective and kept when they differ from every better one by at least
``distinct_deg`` at some joint.
"""

from __future__ import annotations

import functools
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from dessin.model.body import BodyModel, default_model
from dessin.model.pose import Pose
from dessin.model.sides import stem


@functools.cache
def settings() -> dict:
    return tomllib.loads(resources.files("dessin").joinpath("data/alternatives.toml").read_text(encoding="utf-8"))


def starts(pose: Pose, model: BodyModel, seed: int) -> list[tuple[str, Pose]]:
    """``(name, start)`` of every search: the input, the structured starts, the perturbed ones."""
    s = settings()
    out = [("input", pose)]
    for spec in s["start"]:
        zero = [j for j, name in enumerate(model.joint_names) if stem(name) in spec["zero"] or name in spec["zero"]]
        joints = pose.joints.copy()
        joints[zero] = 0.0
        out.append((spec["name"], pose.with_angles(joints=joints)))
    rng = np.random.default_rng(seed)
    free = ~model.locked
    lo, hi = model.joint_range[..., 0], model.joint_range[..., 1]
    for k in range(int(s["perturbed"])):
        moved = pose.joints + rng.normal(scale=np.deg2rad(s["sigma_deg"]), size=pose.joints.shape) * free
        out.append((f"perturbed {k + 1}", pose.with_angles(joints=np.clip(moved, lo, hi))))
    return out


def alternative_path(path, rank: int) -> Path:
    """Where suggestion ``rank`` (1 = the best) is written: ``path`` itself, then its stem with -2, -3 ..."""
    p = Path(path)
    return p if rank == 1 else p.with_name(f"{p.stem}-{rank}{p.suffix}")


def distinct(a: Pose, b: Pose) -> bool:
    """Whether two poses differ by at least ``distinct_deg`` at some joint."""
    return bool(np.rad2deg(np.abs(a.joints - b.joints)).max() >= settings()["distinct_deg"])


def alternatives(pose: Pose, k: int, *, seed: int = 0, model: BodyModel | None = None, optimizer=None,
                 **suggest_args) -> list[Pose]:
    """Up to ``k`` distinct valid suggestions for ``pose``, best objective first (fewer when the
    searches find fewer), from ``optimizer`` (a :class:`~dessin.optimize.methods.Optimizer`;
    default a new one: every search shares its solver); each report gains ``alternative`` (its
    rank, 1 = best), ``start`` (the search it came from) and ``alternatives_seconds`` (all the
    searches)."""
    from dessin.optimize.methods import Optimizer

    model = model or default_model()
    optimizer = optimizer or Optimizer()
    found, seconds = [], 0.0
    for name, start in starts(pose, model, seed):
        if name != "input" and suggest_args.get("objective") != "paper":
            # The paper's program first, then the volume's from its minimum: the two share every
            # minimum where the body does not collide, and the volume's own path from a far start
            # misses some (measured: pose2's one arm raised, 2161, found only this way).
            first = optimizer.suggest(pose, "fast", seed=seed, model=model, warm_start=start,
                                      **{**suggest_args, "objective": "paper"})
            start, seconds = first.iterate, seconds + first.report["seconds"]
        out = optimizer.suggest(pose, "fast", seed=seed, model=model, warm_start=None if name == "input" else start,
                                **suggest_args).pose
        seconds += out.report["seconds"]
        if out.report["valid"]:
            out.report["start"] = name
            found.append(out)
    kept: list[Pose] = []
    for out in sorted(found, key=lambda o: o.report["objective_after"]):
        if len(kept) < k and all(distinct(out, other) for other in kept):
            kept.append(out)
    for rank, out in enumerate(kept, 1):
        out.report.update(alternative=rank, alternatives_seconds=seconds)
    return kept
