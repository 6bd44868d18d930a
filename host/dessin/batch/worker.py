"""One task, start to end, in whatever process runs it (a pool worker, a Ray worker).

The result travels back to the process that writes the files, so a Ray
worker on another machine needs the inputs (at the same path) but never
writes anywhere. Every failure of the task becomes its result: one input
that cannot be read or optimized must not stop the others. Each process
keeps one :class:`~dessin.optimize.methods.Optimizer` for all the tasks it
runs (:func:`optimizer`), so a contact layout's solver is built once per
process; every task is a cold start, so its result does not depend on the
tasks before it.
"""

from __future__ import annotations

import functools
import time
from dataclasses import asdict, dataclass, field

from threadpoolctl import threadpool_info, threadpool_limits

from dessin.batch.tasks import Task, is_bvh
from dessin.errors import UserError


@dataclass(frozen=True)
class Options:
    """How every task is optimized (the ``dessin optimize`` options)."""

    method: str = "fast"
    contact_model: str = "friction"
    seed: int = 0
    maxiter: int | None = None  # paper method's iteration limit; None: its default
    no_slide: bool = False  # every contact held in place (--no-slide)
    objective: str | None = None  # "paper" or "volume" (--objective); None: the default
    alternatives: int = 1  # distinct valid suggestions per task (--alternatives)


@dataclass
class Outcome:
    task: Task
    pose: dict | None  # the suggestion as a pose document, its report included
    error: str | None  # why the task failed, naming its input
    more: list[dict] = field(default_factory=list)  # with --alternatives: the 2nd, 3rd ... suggestions


def _load(task: Task):
    if is_bvh(task.input):
        from dessin.formats import bvh

        return bvh.load(task.input, frame=task.frame)
    from dessin.model.pose import load_pose

    return load_pose(task.input)


@functools.cache
def optimizer():
    """This process's Optimizer (a pool worker forked after :func:`preload` and the solver builds
    of ``dessin bench-batch`` inherits the parent's)."""
    from dessin.optimize.methods import Optimizer

    return Optimizer()


def _suggest(task: Task, options: Options):
    from dessin.model.pose import hold_contacts
    from dessin.optimize.feasibility import judged, require_valid
    from dessin.optimize.methods import PaperSettings

    pose = _load(task)
    if options.no_slide:
        hold_contacts(pose)
    if not pose.contacts:
        raise UserError("no contacts, so nothing holds the body up; add one (see dessin optimize)", where=task.label)
    settings = PaperSettings(maxiter=options.maxiter) if options.maxiter else None
    if options.alternatives > 1:
        from dessin.errors import NoValidSuggestion
        from dessin.optimize.alternatives import alternatives

        found = alternatives(pose, options.alternatives, seed=options.seed, optimizer=optimizer(),
                             contact_model=options.contact_model, objective=options.objective)
        if not found:
            raise NoValidSuggestion("no search found a valid pose near this one", where=task.label)
    else:
        found = [optimizer().suggest(pose, method=options.method, contact_model=options.contact_model,
                                     seed=options.seed, paper_settings=settings, objective=options.objective)]
    for out in found:
        out.report["feasibility"] = judged(out.report["physical_after"])
    require_valid(found[0].report, task.label)  # an invalid suggestion fails its row, with the reason
    return found


def preload() -> None:
    """Import what :func:`solve` needs, so forked workers share one import instead of each doing its own."""
    import dessin.formats.bvh  # noqa: F401
    import dessin.optimize.feasibility  # noqa: F401
    import dessin.optimize.methods  # noqa: F401
    import dessin.optimize.objective  # noqa: F401


def _blas_threads() -> int:
    return max((lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"), default=1)


def solve(task: Task, options: Options) -> Outcome:
    """The suggestion for ``task`` with its report, or why there is none."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        # Each worker gets one core; BLAS threads would only fight over it (the matrices are small).
        with threadpool_limits(limits=1, user_api="blas"):
            found = _suggest(task, options)
            blas_threads = _blas_threads()
    except UserError as e:
        return Outcome(task, None, _naming(task, str(e)))
    except Exception as e:  # a bug, but still only this input's: report it and go on
        return Outcome(task, None, f"{task.label}: {type(e).__name__}: {e}")
    batch = {
        "input": task.input,
        "frame": task.frame,
        "seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,  # below seconds when other work takes the core
        "blas_threads": blas_threads,
        "options": asdict(options),  # a re-run with other options does the task again
    }
    for out in found:
        out.report["batch"] = batch
    return Outcome(task, found[0].pose.to_dict(), None, [out.pose.to_dict() for out in found[1:]])


def _naming(task: Task, message: str) -> str:
    """``message`` led by the task's label (a UserError names the file, not the frame)."""
    for where in (task.label, task.input):
        if message.startswith(where + ": "):
            message = message[len(where) + 2:]
            break
    return f"{task.label}: {message}"
