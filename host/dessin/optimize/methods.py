"""Suggest a pose: minimise the objective T + D + Q over the decision vector.

Two methods, both deterministic for a given seed, both keeping every joint
within its range of motion (the bounds of :class:`~dessin.optimize.search_space.SearchSpace`):

``paper``  the seed paper's procedure reproduced: pycma CMA-ES with population
           16, sigma0 0.3 (radians / metres, see search_space), the paper's stop
           criteria (maxiter 50000, tolfun 1e-1, tolfunhist 1e-1, tolx 1e-2),
           root position plus every joint angle that has a range of motion, and
           ONE candidate evaluated at a time (``Problem.evaluate`` with B = 1).
           Bounds: pycma's own ``BoundTransform`` (candidates are mapped into
           the box before evaluation; no penalty term).

``fast``   (default) the same objective, reached sooner:
           1. local search from the start (the input pose, or ``warm_start``):
              - friction model: bounded Levenberg-Marquardt on T + D + Q written
                as a sum of squares, one statics solve per step and the residual
                Jacobian with the contact forces held (exact by the envelope
                theorem, :mod:`dessin.physics.envelope`) from N + 1 candidates in ONE
                batch; then L-BFGS-B (bounds), its gradient likewise one solve
                plus one held-force batch of 2N + 1 central differences;
              - paper model: L-BFGS-B with all 2N + 1 central-difference
                candidates in ONE batched ``Problem.evaluate`` call;
           2. cold starts only, restarts against local minima: a short CMA-ES
              (population 12, sigma 0.2, 5 generations) around the local
              solution, each generation ONE batch call, then a second local
              search from its best; the lowest wins. Paper contact model: the
              restart is the paper's own CMA-ES from the start instead (its
              Eq. 9 penalty has cliffs no gradient step crosses), each
              generation ONE batch call, then the local search from its best.
           Budgets (FastSettings) were chosen by measuring ``dessin bench``.

Seeds: pycma treats seed 0 as "random", so CMA gets ``seed + 1``.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass

import numpy as np

from dessin.model.body import BodyModel, default_model
from dessin.physics.envelope import FixedForces
from dessin.physics.statics import CONTACT_MODELS
from dessin.physics.envelope import applicable as envelope_gradient_applicable
from dessin.model.pose import Pose
from dessin.optimize.search_space import SearchSpace, Space


def _cma_module():
    """pycma, imported when a search needs it (it and scipy take most of a second: `--help` must not wait)."""
    with warnings.catch_warnings():  # pycma warns at import when matplotlib (plots only) is absent
        warnings.simplefilter("ignore")
        import cma
    return cma

METHODS = ("fast", "paper")
BUDGETS = ("full", "quick")  # see optimize(budget=...)
QUICK_LOCAL_MAXITER = 10  # fast, quick budget: one local search of this many L-BFGS-B iterations, no restarts
QUICK_PAPER_MAXITER = 60  # paper, quick budget: CMA-ES iterations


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
    """The fast method's knobs (chosen by measurement, see ``dessin bench``)."""

    fd_step: float = 1e-6  # central difference step, radians / metres
    local_maxiter: int = 20  # L-BFGS-B iterations after LM (cold starts)
    warm_local_maxiter: int = 0  # ... from a warm start: LM alone (measured: within 0.1 of LM + 10 L-BFGS-B, 2-3x cheaper)
    restart_local_maxiter: int = 20  # ... after LM from the restart's best
    lbfgs_only_maxiter: int = 60  # at least this many when there is no LM step (paper contact model)
    local_ftol: float = 1e-10  # L-BFGS-B relative decrease
    local_gtol: float = 1e-5
    local_maxcor: int = 20
    root_scale_m: float = 0.01
    local_method: str = "lm+lbfgs"  # "lm", "lm+lbfgs" (LM: friction model only) or "lbfgs"
    lm_damping: float = 1e-3
    lm_tries: int = 8
    lm_maxiter: int = 50  # (25: pose 3's root slides 12 cm and its objective loses to the paper's)
    warm_lm_maxiter: int = 15  # from a warm start (measured after w_slide: at 50 pose 5 took 0.10-0.16 s)
    lm_ftol: float = 1e-6
    restart: bool = True
    cma_popsize: int = 12
    cma_sigma0: float = 0.2  # radians / metres around the local solution (w_slide 1e-4: at 0.1 pose 3 lost to the paper, 897 vs 817)
    cma_maxiter: int = 5
    cma_tolfun: float = 1e-1
    # paper contact model: its adhesion penalty (Eq. 9) jumps by k_penalty |f| where a contact
    # force turns to pull, so the inputs sit at cliffs the gradient solver cannot cross (pose 6:
    # a 0.1 mm step costs 9e5) and a short CMA around the local solution stays in its basin
    # (measured: loses to the paper on poses 4 and 6). The restart there is the paper's own
    # global CMA-ES from the start (PaperSettings), each generation in one batch, then polished.
    paper_model_restart: PaperSettings = PaperSettings()


class Objective:
    """Counts evaluations of ``Problem.evaluate`` over decision vectors.

    ``evaluations``: candidate poses whose statics were solved (``Problem.evaluate``);
    ``fixed_force_evaluations``: candidates evaluated with forces held (gradients,
    see :mod:`dessin.physics.envelope`); ``calls``: batched calls of either.
    """

    def __init__(self, problem, space: Space, *, envelope: bool | None = None):
        self.problem = problem
        self.space = space
        self.evaluations = 0
        self.fixed_force_evaluations = 0
        self.calls = 0
        use = envelope_gradient_applicable(problem) if envelope is None else envelope
        self.fixed = FixedForces(problem) if use else None

    def evaluate(self, x):
        root, joints = self.space.decode(x)
        self.evaluations += root.shape[0]
        self.calls += 1
        return self.problem.evaluate(root, joints)

    def __call__(self, x) -> np.ndarray:
        total = np.asarray(self.evaluate(x).total, dtype=float)
        return np.where(np.isfinite(total), total, np.inf)

    def _steps(self, x, step: float):
        """Perturbed copies of x: +step and -step per coordinate, shortened to stay in the box."""
        n = x.size
        up = np.minimum(x + step, self.space.upper)
        down = np.maximum(x - step, self.space.lower)
        batch = np.repeat(x[None], 2 * n + 1, axis=0)
        batch[1 + np.arange(n), np.arange(n)] = up
        batch[1 + n + np.arange(n), np.arange(n)] = down
        return batch, up - down

    def value_and_gradient(self, x, step: float) -> tuple[float, np.ndarray]:
        """f(x) and its central-difference gradient; no perturbed candidate leaves the box.

        Friction model: one statics solve at x, then the 2N + 1 candidates with the
        contact forces held (exact by the envelope theorem, :mod:`dessin.physics.envelope`) in
        one batch. Otherwise all 2N + 1 candidates in one ``Problem.evaluate`` batch.
        """
        n = x.size
        batch, width = self._steps(x, step)
        if self.fixed is not None:
            ev = self.evaluate(x)
            f0 = float(ev.total[0])
            root, joints = self.space.decode(batch)
            self.fixed_force_evaluations += batch.shape[0]
            self.calls += 1
            f = self.fixed(root, joints, np.asarray(ev.statics.forces[0]))
        else:
            f = self(batch)
            f0 = float(f[0])
        safe = np.where(width > 0, width, 1.0)
        grad = np.where(width > 0, (f[1 : n + 1] - f[n + 1 :]) / safe, 0.0)
        if not np.isfinite(f0):
            return np.inf, np.zeros(n)
        return f0, np.nan_to_num(grad, nan=0.0, posinf=0.0, neginf=0.0)


# ---------------------------------------------------------------- the methods


def _cma(objective: Objective, x0: np.ndarray, seed: int, sigma0: float, options: dict, *, batched: bool):
    """pycma from ``x0`` within the bounds: the population in one batch call per generation, or one by one."""
    space = objective.space
    es = _cma_module().CMAEvolutionStrategy(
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
    x = space.clip(np.asarray(es.result.xbest if es.result.xbest is not None else x0))
    return x, float(es.result.fbest), es


def run_paper(objective: Objective, x0: np.ndarray, seed: int, settings: PaperSettings = PaperSettings(), *,
              batched: bool = False):
    """The paper's CMA-ES, one candidate per evaluation (``batched``: a generation per call). Returns (x, f, info)."""
    options = {"popsize": settings.popsize, "maxiter": settings.maxiter, "tolfun": settings.tolfun,
               "tolfunhist": settings.tolfunhist, "tolx": settings.tolx}
    x, f, es = _cma(objective, x0, seed, settings.sigma0, options, batched=batched)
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


def residual_jacobian(objective: Objective, x: np.ndarray, forces: np.ndarray, step: float):
    """r(x) (M,) and its forward-difference Jacobian (M, N), forces held, in one batch of N + 1."""
    space = objective.space
    n = x.size
    h = np.where(x + step <= space.upper, step, -step)
    batch = np.repeat(x[None], n + 1, axis=0)
    batch[1 + np.arange(n), np.arange(n)] += h
    root, joints = space.decode(batch)
    objective.fixed_force_evaluations += n + 1
    objective.calls += 1
    r = objective.fixed.residuals(root, joints, forces)
    return r[0], ((r[1:] - r[0]) / h[:, None]).T


def levenberg_marquardt(objective: Objective, x0: np.ndarray, settings: FastSettings):
    """Bounded Levenberg-Marquardt on T + D + Q = |r(x)|^2 (friction model). Returns (x, f, iterations).

    Each iteration: the forces solved at x (one ``Problem.evaluate``), the residual
    Jacobian with the forces held (:func:`residual_jacobian`: exact gradient J^T r by
    the envelope theorem), then a damped Gauss-Newton step on the variables not held
    at a bound (a bound holds a variable when the gradient pushes it outwards),
    clipped into the box; a step is kept only if the true objective decreases.
    """
    space = objective.space
    x = space.clip(x0)
    ev = objective.evaluate(x)
    f = float(ev.total[0])
    forces = np.asarray(ev.statics.forces[0])
    mu = settings.lm_damping
    it = 0
    for it in range(1, settings.lm_maxiter + 1):
        r, jac = residual_jacobian(objective, x, forces, settings.fd_step)
        g = jac.T @ r
        held = ((x <= space.lower) & (g > 0)) | ((x >= space.upper) & (g < 0))
        free = ~held
        jf = jac[:, free]
        h = jf.T @ jf
        d = np.diag(h).copy() + 1e-12
        improved = False
        for _ in range(settings.lm_tries):
            step = np.zeros_like(x)
            step[free] = -np.linalg.solve(h + mu * np.diag(d), g[free])
            x_new = space.clip(x + step)
            ev_new = objective.evaluate(x_new)
            f_new = float(ev_new.total[0])
            if np.isfinite(f_new) and f_new < f:
                improved = True
                break
            mu *= 4.0
        if not improved:
            break
        decrease = f - f_new
        x, f, forces = x_new, f_new, np.asarray(ev_new.statics.forces[0])
        mu = max(mu / 3.0, 1e-9)
        if decrease <= settings.lm_ftol * max(f, 1.0):
            break
    return x, f, it


def batched_cma(objective: Objective, x0: np.ndarray, seed: int, settings: FastSettings):
    """A short CMA-ES around ``x0`` whose whole population is evaluated in one call per generation."""
    options = {"popsize": settings.cma_popsize, "maxiter": settings.cma_maxiter, "tolfun": settings.cma_tolfun}
    x, f, es = _cma(objective, x0, seed, settings.cma_sigma0, options, batched=True)
    return x, f, int(es.result.iterations)


def local_search(objective: Objective, x0: np.ndarray, settings: FastSettings):
    """Levenberg-Marquardt for the big steps (friction model), then L-BFGS-B to polish.

    LM's Gauss-Newton model gets most of the decrease in a few iterations but stalls
    where the force solution changes regime; L-BFGS-B then carries on within the
    iteration budget. Returns (x, f, {solver: iterations}).
    """
    info = {}
    x, f = x0, np.inf
    if objective.fixed is not None and settings.local_method in ("lm", "lm+lbfgs"):
        x, f, info["lm"] = levenberg_marquardt(objective, x, settings)
    polish = settings.local_method in ("lbfgs", "lm+lbfgs") and settings.local_maxiter > 0
    if objective.fixed is None or polish:
        if objective.fixed is None:  # no LM for this contact model: L-BFGS-B does all the work
            settings = dataclasses.replace(settings, local_maxiter=max(settings.local_maxiter, settings.lbfgs_only_maxiter))
        x2, f2, info["lbfgs"] = local_solve(objective, x, settings)
        if f2 <= f:
            x, f = x2, f2
    return x, f, info


def run_fast(objective: Objective, x0: np.ndarray, seed: int, *, warm: bool, settings: FastSettings = FastSettings()):
    """Local search, then (cold starts only) a batched CMA restart and a second local search; the best wins."""
    if warm:
        settings = dataclasses.replace(settings, local_maxiter=settings.warm_local_maxiter,
                                       lm_maxiter=settings.warm_lm_maxiter)
    x, f, it = local_search(objective, x0, settings)
    info = {"local_iterations": [it], "restarts": 0}
    if warm or not settings.restart:
        return x, f, info
    if objective.fixed is None:  # paper contact model: the paper's global search, batched (see FastSettings)
        xc, fc, cinfo = run_paper(objective, x0, seed, settings.paper_model_restart, batched=True)
        cit = cinfo["iterations"]
    else:
        xc, fc, cit = batched_cma(objective, x, seed, settings)
    x2, f2, it2 = local_search(objective, xc, dataclasses.replace(settings, local_maxiter=settings.restart_local_maxiter))
    info.update(restarts=1, cma_iterations=cit, local_iterations=[it, it2])
    for xi, fi in ((xc, fc), (x2, f2)):
        if fi < f:
            x, f = xi, fi
    return x, f, info


# ---------------------------------------------------------------- the API


def make_problem(pose: Pose, model: BodyModel, contact_model: str):
    from dessin.optimize.objective import Problem  # the statics engineer's module

    return Problem(pose, model=model, contact_model=contact_model)


def settings_for(method: str, budget: str, paper_settings: PaperSettings | None = None,
                 fast_settings: FastSettings | None = None):
    """The method's settings for a budget; explicit settings win."""
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {BUDGETS}, got {budget!r}")
    quick = budget == "quick"
    if method == "paper":
        return paper_settings or (PaperSettings(maxiter=QUICK_PAPER_MAXITER) if quick else PaperSettings())
    return fast_settings or (FastSettings(restart=False, local_maxiter=QUICK_LOCAL_MAXITER) if quick else FastSettings())


def optimize(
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
) -> Pose:
    """Suggest a pose near ``pose`` that is cheaper to hold (lower T + D + Q).

    ``pose``: the input (its angles are the Q reference; its contacts and
    targets define D). ``warm_start``: a pose to start from instead of the
    input (e.g. the previous suggestion after the user moved one joint); with
    the fast method it also skips the restarts.

    What is searched: by default the root position and every joint angle with
    a range of motion (:class:`~dessin.optimize.search_space.SearchSpace`);
    ``free_axes``: optional (18, 3) booleans (joints x (z, x, y)) restricting
    which angles may move; ``free_root=False`` holds the pelvis still.
    ``search_space``: any other decision vector, an object with the interface
    of :class:`~dessin.optimize.search_space.Space` (e.g. the doll's servo angles,
    :class:`dessin.doll.search.DollSearchSpace`); build it around the start
    pose; ``free_axes`` and ``free_root`` do not apply to it.

    ``budget``: "full" (the method's settings) or "quick" (fast: one short
    local search, no restarts, the interactive default of the doll; paper:
    CMA-ES capped at QUICK_PAPER_MAXITER iterations). ``paper_settings`` /
    ``fast_settings`` override the budget's settings.

    Returns a copy of ``pose`` with the suggested root position and angles and
    a ``report`` dict: method, contact_model, budget, seconds, evaluations,
    objective_before/after, terms_before/after {"T","D","Q"}, the measures of
    :func:`dessin.optimize.suggestion.measures` and the search space's ``describe``.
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
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # small matrices: threads only add overhead
        out = _optimize(pose, start, space, method, contact_model, seed, warm_start is not None, model, settings)
    out.report["budget"] = budget
    return out


def _optimize(pose, start, space, method, contact_model, seed, warm, model, settings) -> Pose:
    t0 = time.perf_counter()
    c0 = time.process_time()
    problem = make_problem(pose, model, contact_model)
    objective = Objective(problem, space)
    x0 = space.encode_pose(start)
    if method == "paper":
        x, f, info = run_paper(objective, x0, seed, settings)
    else:
        x, f, info = run_fast(objective, x0, seed, warm=warm, settings=settings)
    seconds = time.perf_counter() - t0
    cpu_seconds = time.process_time() - c0
    evaluations = objective.evaluations

    from dessin.optimize.suggestion import measures

    out = space.pose(x, pose)
    out.report = {
        "method": method,
        "contact_model": contact_model,
        "seed": seed,
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "evaluations": evaluations,
        "fixed_force_evaluations": objective.fixed_force_evaluations,
        "batch_calls": objective.calls,
        "warm_start": warm,
        **measures(problem, pose, out, model),
        **info,
        **space.describe(x),
    }
    return out
