"""The fast method: T + D + Q as one nonlinear program, solved by IPOPT with exact derivatives.

Variables: the pose (root position and the free joint angles, or the doll's
servo angles), the magnitudes ``lambda >= 0`` of the friction-pyramid edges
of every touching contact point, and the six equilibrium residuals ``r``,
tied to the forces by six equality constraints (putting ``k |r|^2`` of the
forces straight into the objective is badly conditioned), and, lifted
(:class:`~dessin.optimize.symbolic.Lifting`), the body frames, the subtree
force and moment sums and the whole-body centre of mass, each tied to its
expression by equalities. The objective is
:class:`~dessin.optimize.objective.Problem`'s with the friction contact
model, term for term (:mod:`dessin.optimize.symbolic`): at a solution the
forces are the force problem's own minimiser (the same convex problem, the
pose held), so its T + D + Q is ``Problem.evaluate``'s. The NLP's objective
also carries that problem's ridge tie-breaker ``ridge |lambda|^2`` (1e-6 per
N^2: about 1e-4 of the objective), which T leaves out; :func:`solve` reports
the objective without it.

Built once per caller and layout (:class:`Solvers`, which
:class:`dessin.optimize.methods.Optimizer` holds); everything that differs
between poses is a parameter (:func:`parameters`). Which program is built (lifted
or not, the universal layout) is a :class:`ProgramSettings`. Start: the given
pose, its forces from the force problem's solution there. A warm start from the
pose the same :class:`Solvers` solved last for that layout also reuses that
solution's forces and multipliers (primal and dual), with IPOPT's warm-start
options.

Outcomes: IPOPT's return status goes into the report; whatever the status,
:mod:`dessin.optimize.methods` keeps the solver's last iterate only if
``Problem.evaluate`` finds it no worse than the input.
"""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.kinematics import forward
from dessin.model.rotation import matrix_from_euler_zxy, rot_axis
from dessin.optimize import keep_apart
from dessin.optimize.keep_apart import Kept
from dessin.optimize.symbolic import Layout, build_expressions, decision_size
from dessin.physics.constraints import body_points, load_point
from dessin.stopping import uninterrupted

# IPOPT settings. No time limit: the result must not depend on the machine's load.
MAX_ITER = 500
TOL = 1e-8
WARM_MU_INIT = 1e-6  # a warm start begins near the old solution's barrier
# The start is a good point (the input, its forces the force problem's exact solution):
# pushed only 1e-6 into the bounds' interior it keeps them (measured: 201 iterations over
# the six scenarios against 235 with IPOPT's 1e-2).
# MUMPS without its scaling and permuting (a weighted matching, at every solve's analysis): measured
# side by side, the seven scenarios' solves 3-13 % faster (a one-iteration warm step 7.6 against 9.0
# ms), the same iterations and optima to 1e-15.
IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "max_iter": MAX_ITER, "tol": TOL, "mu_strategy": "adaptive",
                 "bound_push": 1e-6, "bound_frac": 1e-6, "mumps_permuting_scaling": 0, "mumps_scaling": 0}
# mu_oracle probing: measured side by side on the lifted NLP, warm re-solves after the
# benchmark's edit take 4 and 6 iterations on pose1 and pose4 instead of 6 and 11 (the others
# the same); on cold starts it costs iterations (pose6 26 against 16), so only here.
WARM_OPTIONS = {"warm_start_init_point": "yes", "mu_init": WARM_MU_INIT, "warm_start_bound_push": 1e-9,
                "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9, "mu_oracle": "probing"}
# CasADi's IPOPT options for the derivative functions, and the names it gives those it generates
DERIVATIVES = {"hess_lag": "nlp_hess_l", "jac_g": "nlp_jac_g", "grad_f": "nlp_grad_f"}
LIFT_SWEEPS = 16  # see lifted_start
# solves of one suggestion with the volume (see keep_apart): the first, seven more at most (only
# where each solution still overlaps somewhere: four left a foot through the other in a colliding input)
MAX_ROUNDS = 8
# a round from a solution deep inside (_pushed_apart): the share of its overlap there a newly
# carried sphere pair may keep, solve after solve, before the last solve keeps it out
PUSH_SHARES = (1.0, 0.5)


@dataclass(frozen=True)
class ProgramSettings:
    """Which nonlinear program is built; `dessin bench` measures the choices not made."""

    # Lifted: measured side by side (docs/optimizer.md, `dessin bench`'s "not lifted" row), IPOPT
    # needs far fewer iterations (pose3 72 -> 18 cold, 26 -> 4 warm after the benchmark's edit)
    # and the Hessian's graph is a quarter.
    lifted: bool = True
    # One graph per pose layout (its touching points, targets, loads), not one holding every
    # candidate point with unused ones zeroed: measured (dessin bench, docs/optimizer.md) the
    # universal graph builds in 0.37 s instead of 0.22 s and solves slower on every scenario
    # (median 43 against 33 ms, worst 137 against 58 ms).
    universal_layout: bool = False
    # With the body's volume, which pairs of bodies a program keeps apart is its structure
    # (keep_apart): a pose near other ones needs a new program, a build of 0.2-0.6 s. A caller
    # that cannot wait for one (the doll at its button) sets this: it prepares a program keeping
    # apart what comes within keep_apart.PREPARE_M of the pose it prepares for, and solves with
    # any program it has that keeps apart all that is near the start.
    reuse_wider: bool = False

    @property
    def near_m(self) -> float:
        """What a program keeps apart when it is prepared or widened (after a solution): what comes
        this close (a caller that reuses wider programs: its next steps come near the same parts)."""
        return keep_apart.PREPARE_M if self.reuse_wider else keep_apart.NEAR_M


def applicable(problem) -> bool:
    """Whether the NLP states ``problem`` exactly: the friction model, with T's residual
    weight the force problem's own (the default); else :mod:`dessin.optimize.methods`
    falls back to its sampled path."""
    w = problem.weights
    return problem.contact_model == "friction" and w["k_residual"] == w["k_equilibrium"]


# ---------------------------------------------------------------- layouts


@dataclass(frozen=True)
class Slots:
    """Where a problem's touching points, targets and loads sit in a layout: (K,), (P,), (L,) indices."""

    point: np.ndarray
    target: np.ndarray
    load: np.ndarray


def _key(b, local) -> tuple:
    return int(b), tuple(float(v) for v in local)


def body_layout(problem, sides: int, chains=None, n_servos: int = 0) -> tuple[Layout, Slots]:
    """Every candidate point of each contact's body (per contact), the problem's targets and loads.

    Which of a body's points touch, and everything numeric, are parameters: poses
    with contacts on the same bodies (a nudged limb, another standing pose) share
    the graph.
    """
    model, sc = problem.model, problem.constraints
    slots, first = [], []
    for c in range(sc.n_contacts):
        first.append(len(slots))
        name = model.body_names[sc.contact_body[c]]
        slots += [_key(sc.contact_body[c], p) for p in body_points(model, name)[1]]
    point = np.array([first[c] + body_points(model, model.body_names[sc.contact_body[c]])[0].index(n)
                      for c, n in zip(sc.point_contact, sc.point_name)], dtype=int)
    loads = tuple(_key(b, p) for b, p in zip(sc.load_body, sc.load_local))
    layout = Layout(tuple(slots), tuple(int(b) for b in sc.target_body), loads, sides, chains, n_servos)
    return layout, Slots(point, np.arange(len(sc.target_body)), np.arange(len(sc.load_body)))


def universal_layout(problem, sides: int, chains=None, n_servos: int = 0) -> tuple[Layout, Slots] | None:
    """Every body's candidate points, a target and a load slot on every body (None when a
    problem has two contacts on one body: one slot per point cannot carry both)."""
    model, sc = problem.model, problem.constraints
    slots = [_key(b, p) for b, name in enumerate(model.body_names) for p in body_points(model, name)[1]]
    index = {k: i for i, k in enumerate(slots)}
    keys = [_key(b, p) for b, p in zip(sc.point_body, sc.point_local)]
    if len(set(keys)) < len(keys) or len(set(sc.load_body.tolist())) < len(sc.load_body):
        return None
    loads = tuple(_key(b, load_point(model, name)) for b, name in enumerate(model.body_names))
    layout = Layout(tuple(slots), tuple(range(model.n_bodies)), loads, sides, chains, n_servos)
    return layout, Slots(np.array([index[k] for k in keys], dtype=int), sc.target_body.copy(), sc.load_body.copy())


def _chains(space):
    """The space's joint chains (None: the model's angles) and how many angles they turn."""
    if space.chains is None:
        return None, 0
    return tuple(space.chains), space.size - space.n_root


def layout_for(problem, space, settings: ProgramSettings, kept: Kept = Kept()) -> tuple[Layout, Slots]:
    """``problem``'s layout (universal when ``settings`` say so and it can be) and its slots;
    with the volume, keeping apart what ``kept`` says (:mod:`dessin.optimize.keep_apart`)."""
    chains, n_servos = _chains(space)
    sides = int(problem.weights["pyramid_sides"])
    out = universal_layout(problem, sides, chains, n_servos) if settings.universal_layout else None
    layout, slots = out if out is not None else body_layout(problem, sides, chains, n_servos)
    if problem.volume is not None:
        bodies = problem.volume.pairs.bodies
        kept = kept if kept.planes else Kept(kept.groups, ((),) * problem.constraints.n_contacts)
        layout = replace(layout, volume=True, planes=kept.planes,
                         pair_bodies=tuple((int(bodies[g, 0]), int(bodies[g, 1]), n) for g, n in kept.groups))
    return layout, slots


# ---------------------------------------------------------------- a layout's solver


@dataclass
class Built:
    layout: Layout
    P: object  # symbolic.Params
    nq: int  # pose variables
    nlam: int
    ny: int  # lifted quantities (0: not lifted)
    napart: int  # the volume's constraints (<= 0), after the equalities
    nlp: dict  # the SX problem, for the other solvers built on first use
    cold: object  # casadi nlpsol
    warm: dict  # max_iter -> nlpsol with IPOPT's warm-start options
    terms: object  # casadi Function w, p -> the objective's terms (torque, contact, slide, target, pose, ridge)
    lift: object  # casadi Function z, p, y -> the lifting's constraint residuals (see lifted_start)
    sweeps: object  # casadi Function y, z, p -> y after LIFT_SWEEPS sweeps (see lifted_start)
    build_seconds: float


def lifted_program(layout: Layout, settings: ProgramSettings) -> bool:
    """Whether ``layout``'s program is lifted: the model's joint angles, as ``settings`` say; a
    doll's servo chains, no. Measured side by side (`dessin bench-doll`, load ~0.8): the doll's
    solves take 44-64 ms not lifted against 54-84 ms lifted (press to first motion median 85
    against 98 ms); its joint angles come through asin/atan2 of each chain, which lifting
    leaves as they are."""
    return settings.lifted and layout.chains is None


@dataclass
class Solvers:
    """One caller's nonlinear programs (the model/data split: the settings say which program,
    the rest is what solving leaves behind): the solvers built on first use, and each layout's
    last solution (a warm start's forces and multipliers), both under :func:`solver_key`.
    Nothing is shared with another :class:`Solvers`; one is not for two threads at once."""

    settings: ProgramSettings = ProgramSettings()
    built: dict = field(default_factory=dict)  # solver_key -> Built
    last: dict = field(default_factory=dict)  # solver_key -> the last solution (for warm starts)
    kept: dict = field(default_factory=dict)  # solver_key of a layout without the volume -> the Kept last solved
    programs: dict = field(default_factory=dict)  # the same key -> every Kept built (ProgramSettings.reuse_wider)


def solver_key(model: BodyModel, layout: Layout) -> tuple:
    """What a built solver (and the last solution, for warm starts) is kept under."""
    return id(model), layout


def solver_for(solvers: Solvers, model: BodyModel, layout: Layout) -> Built:
    """The IPOPT solvers of ``layout`` (cold and warm options), built on first use by ``solvers``."""
    key = solver_key(model, layout)
    if key not in solvers.built:
        solvers.built[key] = _build(model, layout, lifted_program(layout, solvers.settings))
    return solvers.built[key]


def _one_blas_thread() -> None:
    """CasADi's own OpenBLAS (MUMPS's; threadpoolctl does not know its name) on one thread. The
    KKT systems are small: measured, its worker thread spun a second core through every pose1
    solve (59 ms CPU on each of two threads for a 58 ms solve), and one thread solves as fast."""
    import casadi as ca

    lib = Path(ca.__file__).parent / "libcasadi-tp-openblas.so.0"
    if lib.exists():  # a casadi built against another BLAS has none of its own
        ctypes.CDLL(str(lib)).openblas_set_num_threads(1)


def _build(model: BodyModel, layout: Layout, lifted: bool) -> Built:
    import casadi as ca

    t0 = time.perf_counter()
    _one_blas_thread()
    z, par, terms, residual, apart, P, lift = build_expressions(model, layout, lifted)
    r = ca.SX.sym("r", 6)
    y = lift.stacked(lift.symbols)
    w = ca.vertcat(z, r, y)
    f = terms["torque"] + terms["contact"] + terms["slide"] + terms["target"] + terms["pose"] + terms["ridge"]
    f += par[P.index["k_equilibrium"]] * ca.sumsqr(r)
    nlp = {"x": w, "p": par, "f": f, "g": ca.vertcat(r - residual, lift.stacked(lift.constraints), apart)}
    base = {"print_time": False, "ipopt": dict(IPOPT_OPTIONS)}
    cold = ca.nlpsol("dessin_cold", "ipopt", nlp, base)
    names = list(terms)
    term_fn = ca.Function("terms", [w, par], [terms[n] for n in names], ["w", "p"], names)
    lift_fn = ca.Function("lift", [z, par, y], [lift.stacked(lift.constraints)])
    ym, zm, pm = ca.MX.sym("y", y.numel()), ca.MX.sym("z", z.numel()), ca.MX.sym("p", par.numel())
    sweeps = ca.Function("sweep", [ym, zm, pm], [ym - lift_fn(zm, pm, ym)]).fold(LIFT_SWEEPS)
    nq = decision_size(model, layout)
    return Built(layout, P, nq, len(layout.slots) * layout.sides, y.numel(), apart.numel(), nlp, cold, {}, term_fn,
                 lift_fn, sweeps, time.perf_counter() - t0)


def lifted_start(built: Built, zq: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The lifted quantities' values at the pose and forces ``zq``: each constraint is
    ``y_i - expr_i(earlier y) = 0``, so sweeping ``y <- y - h(y)`` is exact after as many
    sweeps as the longest chain of quantities (about 15: the tree's depth, twice): LIFT_SWEEPS of
    them in one call (a call each was 4.5 ms of pose1's cold start, the fold 0.9 ms), then one at
    a time until one changes nothing."""
    y = np.asarray(built.sweeps(np.zeros(built.ny), zq, p)).ravel()
    for _ in range(built.ny + 1):
        nxt = y - np.asarray(built.lift(zq, p, y)).ravel()
        if np.array_equal(nxt, y):
            break
        y = nxt
    return y


def _warm_solver(built: Built, max_iter: int = MAX_ITER):
    """The solver with IPOPT's warm-start options and an iteration limit (options are fixed
    when a solver is made, so each limit is one more solver; only the live loops need them).
    It takes the cold solver's derivatives: generating them again was 0.38 s of a new
    program's first warm step (pose1), given they are 0.02 s, and the iterates bit for bit the same."""
    import casadi as ca

    if max_iter not in built.warm:
        derivatives = {option: built.cold.get_function(name) for option, name in DERIVATIVES.items()}
        opts = {"print_time": False, "ipopt": {**IPOPT_OPTIONS, **WARM_OPTIONS, "max_iter": int(max_iter)},
                **derivatives}
        built.warm[max_iter] = ca.nlpsol("dessin_warm", "ipopt", built.nlp, opts)
    return built.warm[max_iter]


def prepare(solvers: Solvers, problem, space) -> None:
    """Build ``problem``'s cold and warm solvers now (see :meth:`dessin.optimize.methods.Optimizer.prepare`)."""
    kept = Kept()
    if problem.volume is not None:
        kept = keep_apart.near(problem, _centres(problem, space, space.encode_pose(problem.pose))[None],
                               solvers.settings.near_m)
        _remember(solvers, solver_key(problem.model, layout_for(problem, space, solvers.settings)[0]), kept)
    layout, _ = layout_for(problem, space, solvers.settings, kept)
    _warm_solver(solver_for(solvers, problem.model, layout))


# ---------------------------------------------------------------- numbers of one problem


def _centres(problem, space, x) -> np.ndarray:
    """The volume's sphere centres (S, 3) at ``x`` (a vector of ``space``)."""
    root, joints = space.decode(x)
    frames = forward(problem.model, root, problem.root_rotation, joints)
    return problem.volume.spheres.world(frames)[0]


def parameters(built: Built, at: Slots, problem, base_joints: np.ndarray, branch=None, turns=None,
               carried: keep_apart.Carried | None = None) -> np.ndarray:
    """The parameter vector of ``problem`` for ``built``'s layout (``at``: where its parts go;
    ``carried``: the volume's spheres the layout's volume terms carry)."""
    lay, P = built.layout, built.P
    w = problem.weights
    sc = problem.constraints
    p = np.zeros(P.size)

    def put(name, value):
        p[P.index[name]] = np.ravel(value)

    put("root_rotation", matrix_from_euler_zxy(problem.root_rotation))  # row-major
    put("base_joints", base_joints)
    put("theta0", problem.theta0)
    put("joint_weight", w["joint_weight"])
    put("w_pose", w["w_pose"])
    put("k_equilibrium", w["k_equilibrium"])
    put("ridge", w["ridge"])
    put("inv_scale", 1.0 / w["displacement_scale"])
    k, s = len(lay.slots), lay.sides
    slot = at.point
    gens = np.zeros((k, s, 3))
    normal, plane, x_in, cw, sw = np.zeros((k, 3)), np.zeros(k), np.zeros((k, 3)), np.zeros(k), np.zeros(k)
    if sc.n_points:
        gens[slot] = problem.plan.generators
        normal[slot] = sc.contact_normal[sc.point_contact]
        plane[slot] = sc.point_offset
        x_in[slot] = sc.point_input
        count = np.bincount(sc.point_contact, minlength=sc.n_contacts)
        cw[slot] = problem._contact_a[sc.point_contact] / count[sc.point_contact]
        sw[slot] = problem.slide_a[sc.point_contact] / count[sc.point_contact]
    put("generators", gens)
    put("normal", normal)
    put("plane", plane)
    put("point_input", x_in)
    put("contact_weight", cw)
    put("slide_weight", sw)
    tpos, tw = np.zeros((len(lay.targets), 3)), np.zeros((len(lay.targets), 3))
    for t, i in enumerate(at.target):
        tpos[i] = sc.target_position[t]
        tw[i] += problem._target_a[t] * sc.target_axes[t]
    put("target_position", tpos)
    put("target_weight", tw)
    masses = np.zeros(len(lay.loads))
    for li, i in enumerate(at.load):
        masses[i] += sc.load_mass[li]
    put("load_mass", masses)
    if lay.volume:
        put("plane_normal", sc.contact_normal)
        put("plane_offset", sc.contact_offset)
        for name, value in keep_apart.parameters(problem, carried).items():
            put(name, value)
    if lay.chains is not None:
        put("branch", branch)
        put("turns", turns)
    return p


# ---------------------------------------------------------------- decision vectors


class Decision:
    """The search space's vector <-> the NLP's pose variables, with their bounds.

    The NLP always has the root and every unlocked angle (or every servo);
    what the space holds still is a variable with equal bounds (IPOPT takes
    it as a constant).
    """

    def __init__(self, space, model: BodyModel):
        self.space = space
        self.model = model
        self.chains = _chains(space)[0]
        free_root = space.n_root == 3
        base_root = np.asarray(space.base_root, dtype=float)
        if self.chains is None:
            self.base_joints = np.asarray(space.base_joints, dtype=float)
            self.unlocked = np.flatnonzero((~model.locked).ravel())
            pos = {flat: i for i, flat in enumerate(self.unlocked)}
            self.angle_slot = np.array([pos[f] for f in space.angle_index], dtype=int)
            n_angles = self.unlocked.size
            base_angles = self.base_joints.ravel()[self.unlocked]
            lo, hi = base_angles.copy(), base_angles.copy()
            lo[self.angle_slot] = space.lower[space.n_root:]
            hi[self.angle_slot] = space.upper[space.n_root:]
        else:
            self.base_joints = np.zeros((model.n_joints, 3))
            self.angle_slot = np.arange(space.size - space.n_root)
            n_angles = self.angle_slot.size
            lo, hi = space.lower[space.n_root:], space.upper[space.n_root:]
        rlo = space.lower[:3] if free_root else base_root
        rhi = space.upper[:3] if free_root else base_root
        self.lower = np.concatenate([rlo, lo])
        self.upper = np.concatenate([rhi, hi])
        self.base_root = base_root
        self.n_angles = n_angles

    def to_nlp(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        sp = self.space
        root = x[:3] if sp.n_root == 3 else self.base_root
        if self.chains is None:
            angles = self.base_joints.ravel()[self.unlocked].copy()
        else:
            angles = np.zeros(self.n_angles)
        angles[self.angle_slot] = x[sp.n_root:]
        return np.concatenate([root, angles])

    def from_nlp(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        parts = [q[:3]] if self.space.n_root == 3 else []
        return self.space.clip(np.concatenate(parts + [q[3:][self.angle_slot]]))


def _euler_branch(r: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray]:
    """The branch (+1 principal, -1 the other) and whole turns that put the symbolic
    ZXY extraction of ``r`` on ``target`` (the space's own decoding)."""
    best = None
    for s in (1.0, -1.0):
        x = (1 - s) / 2 * np.pi + s * np.arcsin(np.clip(r[2, 1], -1, 1))
        z = np.arctan2(-s * r[0, 1], s * r[1, 1])
        y = np.arctan2(-s * r[2, 0], s * r[2, 2])
        raw = np.array([z, x, y])
        turns = 2 * np.pi * np.round((target - raw) / (2 * np.pi))
        err = np.abs(raw + turns - target).max()
        if best is None or err < best[0]:
            best = (err, s, turns)
    return best[1], best[2]


def _doll_branches(decision: Decision, x0) -> tuple[np.ndarray, np.ndarray]:
    sp = decision.space
    _, joints = sp.decode(x0)
    q = np.asarray(x0, dtype=float)[sp.n_root:]
    branch, turns = [], []
    for j, axes, idx in decision.chains:
        r = np.eye(3)
        for ax, i in zip(axes, idx):
            r = r @ rot_axis(ax, q[i])
        s, t = _euler_branch(r, joints[0, j])
        branch.append(s)
        turns.append(t)
    return np.array(branch), np.array(turns).ravel()


# ---------------------------------------------------------------- solving


def solve(solvers: Solvers, problem, space, x0: np.ndarray, *, warm: bool = False, start=None,
          warm_max_iter: int = MAX_ITER) -> dict:
    """Minimise ``problem``'s T + D + Q over ``space`` from ``x0`` (a vector of ``space``) with
    ``solvers``' program, solvers and last solutions.

    ``start``: ``problem``'s Evaluation at ``x0`` when the caller has it (its forces
    start the NLP's); ``warm``: when ``x0`` is the last solution of this layout, its
    forces and multipliers start the NLP too (``warm_dual``), and IPOPT stops after
    ``warm_max_iter`` iterations (the live view's steps, see ``FastSettings``). Returns ``{"x",
    "status", "success", "iterations", "nlp_objective", "build_seconds",
    "evaluations", "warm_dual", "layout"}``: ``x`` IPOPT's last iterate, whatever
    its status (the caller compares it with the input), ``nlp_objective`` the NLP's
    own T + D + Q there (its ridge tie-breaker left out).
    """
    model = problem.model
    decision = Decision(space, model)
    branch = turns = None
    if decision.chains is not None:
        branch, turns = _doll_branches(decision, x0)
    q0 = np.clip(decision.to_nlp(x0), decision.lower, decision.upper)
    volume = problem.volume is not None
    seen = keep_apart.Seen(problem, _centres(problem, space, x0)) if volume else None  # whose nearest are carried
    plain = solver_key(model, layout_for(problem, space, solvers.settings)[0])  # the layout without the volume
    kept = _kept_for(solvers, problem, space, plain, seen.centres[0], q0, warm) if volume else Kept()
    iterations = evaluations = rounds = 0
    build_seconds = 0.0
    # a round that goes on from the last round's solution: its point and multipliers; whether
    # what that left out is deep inside (then pushed out share by share)
    resume, deep = None, False
    while True:
        layout, at = layout_for(problem, space, solvers.settings, kept)
        key = solver_key(model, layout)
        if key not in solvers.built:
            build_seconds += solver_for(solvers, model, layout).build_seconds
        built = solvers.built[key]
        carried = keep_apart.carried_at(problem, seen, kept) if volume else None
        p = parameters(built, at, problem, decision.base_joints, branch, turns, carried)
        ubl = np.zeros(built.nlam)
        cols = (at.point[:, None] * layout.sides + np.arange(layout.sides)).ravel()
        ubl[cols] = np.inf
        args = {"p": p, "lbg": np.concatenate([np.zeros(6 + built.ny), np.full(built.napart, -np.inf)]), "ubg": 0.0,
                "lbx": np.concatenate([decision.lower, np.zeros(built.nlam), np.full(6 + built.ny, -np.inf)]),
                "ubx": np.concatenate([decision.upper, ubl, np.full(6 + built.ny, np.inf)])}
        last = solvers.last.get(key)
        dual = rounds == 0 and warm and last is not None and np.allclose(last["q"], q0, atol=1e-6, rtol=0)
        if dual:  # the start is the last solution: its forces and multipliers too
            result, solver = _run(built, key, solvers, args, last, warm_max_iter)
        elif resume is not None and deep:  # from there, the pairs it leaves out pushed apart step by step
            result, solver, pushed = _pushed_apart(built, key, solvers, args, problem, carried, seen.centres[-1],
                                                   _resumed(resume, built))
            iterations, evaluations = iterations + pushed[0], evaluations + pushed[1]
        elif resume is not None:  # the last round's solution, its multipliers where they carry over
            result, solver = _run(built, key, solvers, args, _resumed(resume, built))
        else:  # the forces of the force problem at the start
            args["x0"] = _cold_start(built, problem, space, x0, q0, cols, p, start)
            result, solver = _run(built, key, solvers, args)
        stats = solver.stats()
        iterations, evaluations, rounds = iterations + int(stats["iter_count"]), evaluations + int(stats["n_call_nlp_f"]), rounds + 1
        if not volume or rounds == MAX_ROUNDS or not stats["success"]:  # a step cut short: the next goes on
            break
        seen.add(_centres(problem, space, decision.from_nlp(solvers.last[key]["q"])))
        wider, depth = keep_apart.next_kept(problem, seen.centres[-1], carried, kept, solvers.settings.near_m)
        # nothing left out, or nothing more to carry and what is left out shallow (deep inside, the
        # same pairs of bodies carry other sphere pairs, the nearest at this solution too)
        if wider is None or wider == kept and len(seen) > 2 and depth <= keep_apart.RESUME_M:
            break
        # Again, carrying the spheres nearest to overlapping anywhere so far, from the solution:
        # where what it left out is only just inside (pose6: the head 2 mm past a plane) in one
        # solve of a few iterations, else step by step (_pushed_apart).
        resume, deep = solvers.last[key], depth > keep_apart.RESUME_M
        kept = wider
    if volume:
        solvers.kept[plain] = kept
        _remember(solvers, plain, kept)
    lam = solvers.last[key]["lam"]
    ridge = float(p[built.P.index["ridge"]][0] * lam @ lam)
    problem.hint_support(lam[cols])  # the caller's evaluation of the result starts from these edges
    return {
        "x": decision.from_nlp(solvers.last[key]["q"]), "status": stats["return_status"],
        "success": bool(stats["success"]), "iterations": iterations, "nlp_objective": float(result["f"]) - ridge,
        "build_seconds": build_seconds, "evaluations": evaluations,
        "warm_dual": bool(dual), "volume_rounds": rounds if volume else 0,
        "layout": "universal" if solvers.settings.universal_layout and len(layout.targets) == model.n_bodies else "bodies",
    }


def _remember(solvers: Solvers, plain, kept: Kept) -> None:
    """Note that ``solvers`` has a program keeping apart ``kept`` for the layout ``plain`` (once:
    the doll prepares before every press)."""
    known = solvers.programs.setdefault(plain, [])
    if kept not in known:
        known.append(kept)


def _kept_for(solvers: Solvers, problem, space, plain, centres: np.ndarray, q0, warm: bool) -> Kept:
    """What a solve from ``q0`` (its spheres at ``centres``) keeps apart at first: what is near.
    A warm step from the last solution (the live view's) keeps what that solve kept: its program,
    warm (what then overlaps is carried in another round, as always); a caller that reuses wider
    programs (ProgramSettings.reuse_wider), the smallest it has that covers what is near. Any
    other start's result is what a fresh caller's is."""
    kept = keep_apart.near(problem, centres[None])
    last_kept = solvers.kept.get(plain)
    if warm and last_kept is not None:
        last = solvers.last.get(solver_key(problem.model, layout_for(problem, space, solvers.settings, last_kept)[0]))
        if last is not None and np.allclose(last["q"], q0, atol=1e-6, rtol=0):
            return last_kept
    if solvers.settings.reuse_wider:
        wider = [k for k in solvers.programs.get(plain, []) if k.covers(kept)]
        return min(wider, key=lambda k: len(k.groups)) if wider else kept
    return kept


def _resumed(last: dict, built: Built) -> dict:
    """``last`` (a round's solution) as the start of the next round, whose program carries other
    volume constraints after the same equalities: their multipliers start at zero."""
    equalities = 6 + built.ny
    return {**last, "lam_g": np.concatenate([last["lam_g"][:equalities], np.zeros(built.napart)])}


def _pushed_apart(built: Built, key, solvers: Solvers, args: dict, problem, carried: keep_apart.Carried,
                  centres: np.ndarray, resume: dict):
    """A round from a solution (``resume``, its spheres at ``centres``) where what the last round
    left out is deep inside. Started there, a newly carried pair deep inside took IPOPT hundreds
    of iterations where feet cross; started again from the input, the feet went through each
    other at other sphere pairs. So each carried pair may first keep as much of its overlap there
    as PUSH_SHARES says, share after share, and then none, each solve warm from the one before:
    the start is inside every constraint and the pairs come out the way they are nearest to.
    Returns the last solve's (result, solver) and the earlier solves' (iterations, evaluations)."""
    vol, gap = problem.volume, built.P.index["pair_gap"]
    a, b = vol.pairs.a[carried.pairs], vol.pairs.b[carried.pairs]
    inside = np.maximum(0.0, vol.pairs.gap[carried.pairs] - np.linalg.norm(centres[a] - centres[b], axis=1))
    iterations = evaluations = 0
    for share in PUSH_SHARES:
        p = args["p"].copy()
        p[gap] -= share * inside
        stats = _run(built, key, solvers, {**args, "p": p}, resume)[1].stats()
        iterations, evaluations = iterations + int(stats["iter_count"]), evaluations + int(stats["n_call_nlp_f"])
        resume = solvers.last[key]
    return (*_run(built, key, solvers, args, resume), (iterations, evaluations))


def _cold_start(built: Built, problem, space, x0, q0, cols, p, start) -> np.ndarray:
    """The NLP's start at ``x0``: the pose, the force problem's forces there (``start``: its
    Evaluation when the caller has it), their residual, and the lifted quantities."""
    ev0 = start if start is not None else problem.evaluate(*space.decode(x0))
    lam0 = np.zeros(built.nlam)
    if cols.size:
        lam0[cols] = ev0.statics.magnitudes[0]
    r0 = np.concatenate([ev0.statics.residual_force[0], ev0.statics.residual_moment[0]])
    zq = np.concatenate([q0, lam0])
    return np.concatenate([zq, r0, lifted_start(built, zq, p)])


def _run(built: Built, key, solvers: Solvers, args: dict, warm_from: dict | None = None, warm_max_iter: int = MAX_ITER):
    """One IPOPT solve of ``built`` (cold, or warm from ``warm_from``, a last solution: its point
    and multipliers), kept as ``key``'s last solution. Returns (result, the solver)."""
    if warm_from is not None:
        args = {**args, "x0": np.concatenate([warm_from["q"], warm_from["lam"], warm_from["r"], warm_from["y"]]),
                "lam_x0": warm_from["lam_x"], "lam_g0": warm_from["lam_g"]}
        solver = _warm_solver(built, warm_max_iter)
    else:
        solver = built.cold
    # CasADi catches the exception a signal handler raises inside IPOPT, prints a warning of
    # its own and only ends the solve early: the doll loop would go on and move the doll after
    # a Ctrl-C. The signals that come during the solve (tens of milliseconds) are raised after it.
    with uninterrupted():
        result = solver(**args)
    w = np.asarray(result["x"]).ravel()
    nz = built.nq + built.nlam
    solvers.last[key] = {"q": w[: built.nq].copy(), "lam": w[built.nq: nz].copy(), "r": w[nz: nz + 6].copy(),
                         "y": w[nz + 6:].copy(), "lam_x": np.asarray(result["lam_x"]).ravel(),
                         "lam_g": np.asarray(result["lam_g"]).ravel()}
    return result, solver
