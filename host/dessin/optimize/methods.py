"""Suggest a pose: minimise the objective T + D + Q over the decision vector.

Two methods, both keeping every joint within its range of motion (the bounds
of :class:`~dessin.optimize.search_space.SearchSpace`):

``paper``  the seed paper's procedure reproduced: pycma CMA-ES with population
           16, sigma0 0.3 (radians / metres, see search_space), the paper's stop
           criteria (maxiter 50000, tolfun 1e-1, tolfunhist 1e-1, tolx 1e-2),
           root position plus every joint angle that has a range of motion, and
           ONE candidate evaluated at a time (``Problem.evaluate`` with B = 1).
           Bounds: pycma's own ``BoundTransform`` (candidates are mapped into
           the box before evaluation; no penalty term). Deterministic for a seed.

``fast``   (default) the same objective as one nonlinear program with exact
           derivatives, solved by IPOPT (:mod:`dessin.optimize.nlp`): the pose,
           the contact forces and the equilibrium residuals are its variables.
           No randomness: every seed gives the same pose. Where the NLP cannot
           state the objective exactly -- the paper contact model, whose Eq. 9
           penalty jumps where a force turns to pull, or a ``k_residual`` other
           than the force problem's weight -- the sampled path: L-BFGS-B on
           central differences (all 2N + 1 candidates in one batched
           ``Problem.evaluate``), then on cold starts the paper's CMA-ES from the
           start with each generation in one batch, polished the same way; the
           lowest wins (measured in docs/bench/).

Seeds: pycma treats seed 0 as "random", so CMA gets ``seed + 1``.
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np

from dessin.model.body import BodyModel, default_model
from dessin.physics.statics import CONTACT_MODELS
from dessin.model.pose import Pose
from dessin.optimize import nlp
from dessin.optimize.nlp import MAX_ITER as NLP_MAX_ITER, ProgramSettings
from dessin.optimize.search_space import SearchSpace, Space

METHODS = ("fast", "paper")
BUDGETS = ("full", "quick")  # the paper method's (optimize(budget=...)); the fast method has one
QUICK_PAPER_MAXITER = 60  # paper, quick budget: CMA-ES iterations
PROGRESS_EVERY = 50  # CMA-ES generations between two progress lines


@dataclass(frozen=True)
class PaperSettings:
    """The paper's CMA-ES (Section 3.7)."""

    popsize: int = 16
    sigma0: float = 0.3
    maxiter: int = 50000
    tolfun: float = 1e-1
    tolfunhist: float = 1e-1
    tolx: float = 1e-2


@dataclass(frozen=True)
class FastSettings:
    """The fast method's knobs: the NLP's warm-start iteration limit, and the sampled path
    (where the NLP does not apply, see the module doc)."""

    # A warm start from the last solution stops after this many IPOPT iterations and reports
    # Maximum_Iterations_Exceeded if it had to (the live view's steps: it keeps re-solving,
    # warm, until a step converges). Default: IPOPT's own limit, i.e. to convergence.
    warm_max_iter: int = NLP_MAX_ITER
    fd_step: float = 1e-6  # central difference step, radians / metres
    local_maxiter: int = 60  # L-BFGS-B iterations
    local_ftol: float = 1e-10  # L-BFGS-B relative decrease
    local_gtol: float = 1e-5
    local_maxcor: int = 20
    root_scale_m: float = 0.01
    restart: bool = True  # cold starts: the paper's CMA-ES in batches, then L-BFGS-B from its best
    # The paper contact model's adhesion penalty (Eq. 9) jumps by k_penalty |f| where a contact
    # force turns to pull, so inputs sit at cliffs no gradient step crosses (pose 6: a 0.1 mm
    # step costs 9e5); the restart is the paper's own global CMA-ES, each generation in one batch.
    paper_model_restart: PaperSettings = PaperSettings()


class Objective:
    """Counts evaluations of ``Problem.evaluate`` over decision vectors.

    ``evaluations``: candidate poses whose statics were solved; ``calls``: batched calls.
    """

    def __init__(self, problem, space: Space):
        self.problem = problem
        self.space = space
        self.evaluations = 0
        self.calls = 0

    def evaluate(self, x):
        root, joints = self.space.decode(x)
        self.evaluations += root.shape[0]
        self.calls += 1
        return self.problem.evaluate(root, joints)

    def __call__(self, x) -> np.ndarray:
        total = np.asarray(self.evaluate(x).total, dtype=float)
        return np.where(np.isfinite(total), total, np.inf)

    def value_and_gradient(self, x, step: float) -> tuple[float, np.ndarray]:
        """f(x) and its central-difference gradient from 2N + 1 candidates in one batch;
        no perturbed candidate leaves the box."""
        n = x.size
        up = np.minimum(x + step, self.space.upper)
        down = np.maximum(x - step, self.space.lower)
        batch = np.repeat(x[None], 2 * n + 1, axis=0)
        batch[1 + np.arange(n), np.arange(n)] = up
        batch[1 + n + np.arange(n), np.arange(n)] = down
        width = up - down
        f = self(batch)
        f0 = float(f[0])
        safe = np.where(width > 0, width, 1.0)
        grad = np.where(width > 0, (f[1 : n + 1] - f[n + 1 :]) / safe, 0.0)
        if not np.isfinite(f0):
            return np.inf, np.zeros(n)
        return f0, np.nan_to_num(grad, nan=0.0, posinf=0.0, neginf=0.0)


# ---------------------------------------------------------------- the methods


def _cma(objective: Objective, x0: np.ndarray, seed: int, sigma0: float, options: dict, *, batched: bool,
         progress=None):
    """pycma from ``x0`` within the bounds: the population in one batch call per generation, or one by one.
    ``progress`` (a line's callable) hears every :data:`PROGRESS_EVERY` generations: the paper's full
    budget runs for a minute or more."""
    with warnings.catch_warnings():  # pycma warns at import when matplotlib (plots only) is absent
        warnings.simplefilter("ignore")
        import cma  # here, not at the top: half a second of imports the fast method does not need

    space = objective.space
    es = cma.CMAEvolutionStrategy(
        x0, sigma0,
        {**options, "bounds": [space.lower.tolist(), space.upper.tolist()], "seed": seed + 1, "verbose": -9},
    )
    while not es.stop():
        candidates = es.ask()
        if batched:
            values = objective(np.asarray(candidates)).tolist()
        else:
            values = [float(objective(np.asarray(c))[0]) for c in candidates]
        es.tell(candidates, values)
        if progress is not None and es.countiter % PROGRESS_EVERY == 0:
            progress(f"paper method (CMA-ES): generation {es.countiter}, best objective {es.result.fbest:.4g}")
    x = space.clip(np.asarray(es.result.xbest if es.result.xbest is not None else x0))
    return x, float(es.result.fbest), es


def run_paper(objective: Objective, x0: np.ndarray, seed: int, settings: PaperSettings = PaperSettings(), *,
              batched: bool = False, progress=None):
    """The paper's CMA-ES, one candidate per evaluation (``batched``: a generation per call). Returns (x, f, info)."""
    options = {"popsize": settings.popsize, "maxiter": settings.maxiter, "tolfun": settings.tolfun,
               "tolfunhist": settings.tolfunhist, "tolx": settings.tolx}
    x, f, es = _cma(objective, x0, seed, settings.sigma0, options, batched=batched, progress=progress)
    return x, f, {"iterations": int(es.result.iterations), "stop": sorted(es.stop())}


def local_solve(objective: Objective, x0: np.ndarray, settings: FastSettings):
    """L-BFGS-B within the bounds from ``x0``. Returns (x, f, iterations).

    Solved in scaled coordinates ``z = x / scale``: the root in units of
    ``settings.root_scale_m`` (1 cm, the length unit of D: a contact weight
    a = 1000 costs 1000 per cm^2 while an angle costs w_pose = 1000 per rad^2),
    so the curvatures of both kinds of variable are alike and L-BFGS-B needs
    far fewer iterations than in raw metres.
    """
    from scipy.optimize import minimize

    space = objective.space
    scale = np.ones(space.size)
    scale[: space.n_root] = settings.root_scale_m

    def fun(z):
        f, g = objective.value_and_gradient(space.clip(z * scale), settings.fd_step)
        return f, g * scale

    res = minimize(
        fun,
        space.clip(x0) / scale,
        jac=True,
        method="L-BFGS-B",
        bounds=list(zip(space.lower / scale, space.upper / scale)),
        options={"maxiter": settings.local_maxiter, "ftol": settings.local_ftol, "gtol": settings.local_gtol,
                 "maxcor": settings.local_maxcor},
    )
    return space.clip(res.x * scale), float(res.fun), int(res.nit)


def run_sampled(objective: Objective, x0: np.ndarray, seed: int, *, warm: bool, settings: FastSettings = FastSettings()):
    """L-BFGS-B from ``x0``; on cold starts also the paper's CMA-ES in batches and L-BFGS-B from its best. The best wins."""
    x, f, it = local_solve(objective, x0, settings)
    info = {"local_iterations": [it], "restarts": 0}
    if warm or not settings.restart:
        return x, f, info
    xc, fc, cinfo = run_paper(objective, x0, seed, settings.paper_model_restart, batched=True)
    x2, f2, it2 = local_solve(objective, xc, settings)
    info.update(restarts=1, cma_iterations=cinfo["iterations"], local_iterations=[it, it2])
    for xi, fi in ((xc, fc), (x2, f2)):
        if fi < f:
            x, f = xi, fi
    return x, f, info


def run_nlp(solvers: nlp.Solvers, problem, space: Space, x0: np.ndarray, *, warm: bool, max_iter: int = NLP_MAX_ITER):
    """The NLP (:mod:`dessin.optimize.nlp`) from ``x0`` with ``solvers``. Returns (x, None, info):
    its objective is judged by the caller, with the input's."""
    out = nlp.solve(solvers, problem, space, x0, warm=warm, start=None if warm else problem.initial,
                    warm_max_iter=max_iter)
    info = {"nlp_status": out["status"], "nlp_success": out["success"], "iterations": out["iterations"],
            "nlp_objective": out["nlp_objective"], "nlp_build_seconds": out["build_seconds"],
            "nlp_layout": out["layout"], "warm_dual": out["warm_dual"], "nlp_evaluations": out["evaluations"],
            "volume_rounds": out["volume_rounds"]}
    return out["x"], None, info


# ---------------------------------------------------------------- the API


def make_problem(pose: Pose, model: BodyModel, contact_model: str, support=None, objective: str | None = None):
    from dessin.optimize.objective import DEFAULT_OBJECTIVE, Problem  # the statics engineer's module

    objective = objective or DEFAULT_OBJECTIVE
    return Problem(pose, model=model, contact_model=contact_model, support=support, objective=objective)


def settings_for(method: str, budget: str, paper_settings: PaperSettings | None = None,
                 fast_settings: FastSettings | None = None):
    """The method's settings for a budget; explicit settings win."""
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {BUDGETS}, got {budget!r}")
    if method == "paper":
        return paper_settings or (PaperSettings(maxiter=QUICK_PAPER_MAXITER) if budget == "quick" else PaperSettings())
    return fast_settings or FastSettings()


@dataclass(frozen=True)
class Suggestion:
    """What :meth:`Optimizer.suggest` gives back."""

    pose: Pose  # the suggested pose (a copy of the input's); its ``report`` is ``report``
    report: dict  # what the output pose file's "report" holds (docs/DESIGN.md, pinned)
    # The space's chain angles (rad) when its angles turn joints through chains: the doll's
    # servo angles, in bus order (dessin.doll.search); None for the model's own angles.
    servo_angles: np.ndarray | None
    # Where the next warm start begins: the suggestion, or where the solver stood when a warm
    # step cut short at its iteration limit ended above its input and the input came back
    # (continuing from the input would be a cold start: measured 22-33 iterations instead of 8).
    iterate: Pose


class Optimizer:
    """Suggests poses, keeping what a caller's later suggestions reuse: the NLP's solvers, built
    once per contact layout, and the warm state (each layout's last solution, the last input's
    loaded pyramid edges, the last problem for :meth:`statics`). ``program``: which NLP is
    built (:class:`dessin.optimize.nlp.ProgramSettings`).

    One per caller or thread: two Optimizers share nothing, so what one solved never changes
    another's result; one is not to be used by two threads at once. A process that suggests
    many poses (a batch worker, the live view's solver, the doll loop) keeps one; a cold start
    gives the same result from any Optimizer.
    """

    def __init__(self, program: ProgramSettings = ProgramSettings(), progress=None):
        self.program = program
        self.progress = progress  # a line every PROGRESS_EVERY generations of the paper method (None: quiet)
        self._solvers = nlp.Solvers(program)
        # The loaded pyramid edges of the last input: a warm-started next input's force solve
        # starts there (the live view's inputs follow each other closely). Cold starts never
        # use it, so that their result does not depend on what was solved before.
        self._input_support = None
        self._problem = None  # the last suggestion's problem, for :meth:`statics`
        self._blas: dict = {}  # see _blas_controller

    def suggest(
        self,
        pose: Pose,
        method: str = "fast",
        contact_model: str = "friction",
        seed: int = 0,
        *,
        warm_start: Pose | None = None,
        free_axes=None,
        free_root: bool = True,
        search_space: Space | None = None,
        budget: str = "full",
        model: BodyModel | None = None,
        paper_settings: PaperSettings | None = None,
        fast_settings: FastSettings | None = None,
        objective: str | None = None,
    ) -> Suggestion:
        """Suggest a pose near ``pose`` that is cheaper to hold (lower T + D + Q).

        ``pose``: the input (its angles are the Q reference; its contacts and
        targets define D). ``warm_start``: a pose to start from instead of the
        input (e.g. the previous suggestion's ``iterate`` after the user moved one
        joint); the fast method then also reuses this Optimizer's last solution's
        forces and multipliers when the warm start is that solution, and the
        sampled path skips its restart.

        What is searched: by default the root position and every joint angle with
        a range of motion (:class:`~dessin.optimize.search_space.SearchSpace`);
        ``free_axes``: optional (18, 3) booleans (joints x (z, x, y)) restricting
        which angles may move; ``free_root=False`` holds the pelvis still.
        ``search_space``: any other decision vector, an object with the interface
        of :class:`~dessin.optimize.search_space.Space` (e.g. the doll's servo angles,
        :class:`dessin.doll.search.DollSearchSpace`); build it around the start
        pose; ``free_axes`` and ``free_root`` do not apply to it.

        ``objective``: "paper" (the paper's T + D + Q exactly) or "volume" (T + D +
        Q and the body's volume V, see :mod:`dessin.optimize.objective`); None: the
        default, ``objective.DEFAULT_OBJECTIVE``.

        ``budget``: the paper method's, "full" or "quick" (CMA-ES capped at
        QUICK_PAPER_MAXITER iterations); the fast method has one budget and
        ignores it. ``paper_settings`` / ``fast_settings`` (the sampled path's)
        override the settings.

        The suggestion's pose is a copy of ``pose`` with the suggested root position
        and angles; its report: method, contact_model, budget, seconds, evaluations,
        objective_before/after, terms_before/after {"T","D","Q"}, the measures of
        :func:`dessin.optimize.suggestion.measures`, the solver's outcome
        (``nlp_status`` and ``iterations`` for the NLP) and the search space's
        ``describe``. The fast method's suggestion is never worse than the input:
        if the solver ends above it, the input comes back (``kept_input``).
        ``valid``: whether the suggestion passes the four physical checks and is no
        worse than the input; ``invalid_reason``, when it is not, why, in words
        (:func:`dessin.optimize.feasibility.why_invalid`).
        """
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if contact_model not in CONTACT_MODELS:
            raise ValueError(f"contact_model must be one of {CONTACT_MODELS}, got {contact_model!r}")
        if search_space is not None and (free_axes is not None or not free_root):
            raise ValueError("free_axes / free_root restrict the default search space; give them to search_space instead")
        settings = settings_for(method, budget, paper_settings, fast_settings)
        model = model or default_model()
        start = warm_start if warm_start is not None else pose
        space = search_space or SearchSpace(start, model, free_axes=free_axes, free_root=free_root)
        with self._blas_controller().limit(limits=1, user_api="blas"):  # small matrices: threads only add overhead
            out = self._suggest(pose, start, space, method, contact_model, seed, warm_start is not None, model, settings,
                                objective)
        out.report["budget"] = budget
        return out

    def prepare(self, pose: Pose, contact_model: str = "friction", *, search_space: Space | None = None,
                model: BodyModel | None = None, objective: str | None = None) -> None:
        """Build the fast method's solvers for poses like ``pose`` (its contact, target and load
        bodies) ahead of time, e.g. while the doll loop waits for the button: the first
        :meth:`suggest` then only solves."""
        model = model or default_model()
        problem = make_problem(pose, model, contact_model, objective=objective)
        if nlp.applicable(problem):
            nlp.prepare(self._solvers, problem, search_space or SearchSpace(pose, model))

    def statics(self, pose: Pose, shown: Pose | None = None, *, contact_model: str = "friction",
                model: BodyModel | None = None):
        """:func:`dessin.optimize.objective.pose_statics` of ``shown`` under ``pose``'s contacts,
        from the last suggestion's problem when it was made of this very pose (unchanged) with
        these settings: the live view asks for a suggestion's statics right after it (saves a
        force solve)."""
        from dessin.optimize.objective import pose_statics

        return pose_statics(pose, shown, contact_model=contact_model, model=model,
                            problem=self._problem_of(pose, contact_model, model))

    def objectives(self, pose: Pose, candidates: list[Pose], *, contact_model: str = "friction",
                   model: BodyModel | None = None, objective: str | None = None) -> tuple[float, np.ndarray]:
        """The objective of ``pose`` and of each of ``candidates`` under ``pose``'s contacts (one
        evaluation), from the last suggestion's problem when it was made of this very pose with
        these settings (the alternatives' starts are judged right after the first suggestion)."""
        from dessin.optimize.objective import DEFAULT_OBJECTIVE

        model = model or default_model()
        p = self._problem_of(pose, contact_model, model)
        if p is None or p.objective != (objective or DEFAULT_OBJECTIVE):
            p = make_problem(pose, model, contact_model, objective=objective)
        ev = p.evaluate(np.stack([c.root_position for c in candidates]), np.stack([c.joints for c in candidates]))
        return float(p.initial.total[0]), np.asarray(ev.total, dtype=float)

    def _problem_of(self, pose: Pose, contact_model: str, model: BodyModel | None):
        """The last suggestion's problem if it was made of this very pose (unchanged) with these settings, else None."""
        p = self._problem
        same = (p is not None and p.pose is pose and p.model is (model or default_model())
                and p.contact_model == contact_model and np.array_equal(p.theta0, pose.joints)
                and np.array_equal(p.pose.root_position, pose.root_position))
        return p if same else None

    def _blas_controller(self):
        """threadpoolctl's view of the loaded BLAS libraries, made again only when casadi (and its
        libraries) has been loaded since: making it scans every loaded library, 2-3 ms a call
        once casadi is in, which was a tenth of a live-view step."""
        from threadpoolctl import ThreadpoolController  # not at import: start-up time (bench-startup)

        key = "casadi" in sys.modules
        if key not in self._blas:
            self._blas[key] = ThreadpoolController()
        return self._blas[key]

    def _suggest(self, pose, start, space, method, contact_model, seed, warm, model, settings, objective) -> Suggestion:
        from dessin.optimize.feasibility import why_invalid
        from dessin.optimize.suggestion import measures

        t0 = time.perf_counter()
        c0 = time.process_time()
        problem = make_problem(pose, model, contact_model, self._input_support if warm else None, objective)
        if problem.initial.statics.support is not None:
            self._input_support = problem.initial.statics.support[0]
        self._problem = problem
        objective = Objective(problem, space)
        x0 = space.encode_pose(start)
        if method == "paper":
            x, _, info = run_paper(objective, x0, seed, settings, progress=self.progress)
        elif nlp.applicable(problem):
            x, _, info = run_nlp(self._solvers, problem, space, x0, warm=warm, max_iter=settings.warm_max_iter)
        else:
            x, _, info = run_sampled(objective, x0, seed, warm=warm, settings=settings)
        out = space.pose(x, pose)
        iterate = out
        measured = measures(problem, pose, out, model)
        # The fast method is never worse than the input, whatever the solver said (NaN too);
        # the paper method reports what its CMA-ES found, as the paper does.
        kept_input = method == "fast" and not measured["objective_after"] <= measured["objective_before"]
        if kept_input:
            x = space.encode_pose(pose)
            out = space.pose(x, pose)
            measured = measures(problem, pose, out, model)
            # A warm step cut short (the live view's) may pass above its input on its way down:
            # the next step continues from where the solver stood (Suggestion.iterate).
            if not (warm and info.get("nlp_status") == "Maximum_Iterations_Exceeded"):
                iterate = out
        out.report = {
            "method": method,
            "contact_model": contact_model,
            "objective": problem.objective,
            "seed": seed,
            "seconds": time.perf_counter() - t0,
            "cpu_seconds": time.process_time() - c0,
            "evaluations": objective.evaluations + info.pop("nlp_evaluations", 0),
            "batch_calls": objective.calls,
            "warm_start": warm,
            "kept_input": kept_input,
            **measured,
            **info,
            **space.describe(x),
        }
        out.report["invalid_reason"] = why_invalid(pose, out.report)
        out.report["valid"] = out.report["invalid_reason"] is None
        angles = None if space.chains is None else np.array(x, dtype=float)[space.n_root:]
        return Suggestion(out, out.report, angles, iterate)


def optimize(pose: Pose, method: str = "fast", contact_model: str = "friction", seed: int = 0, **options) -> Pose:
    """One suggestion from a fresh :class:`Optimizer` (one-shot: it builds its solver, and no
    warm state carries over): :meth:`Optimizer.suggest`'s pose, its report attached. A caller
    that suggests many poses keeps an Optimizer instead."""
    return Optimizer().suggest(pose, method, contact_model, seed, **options).pose
