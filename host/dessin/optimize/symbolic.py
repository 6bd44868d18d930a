"""The objective T + D + Q written symbolically (CasADi SX), for the NLP method.

The same quantities as :class:`dessin.optimize.objective.Problem` with the
friction contact model, as expressions of the decision variables, so that
IPOPT gets exact first and second derivatives:

- forward kinematics of the body tree (``R_i = R_parent E(theta)``, ZXY);
- generalized torques ``tau_jk = a_jk . m_j`` from the cut-the-tree moments
  of gravity (centres of mass and loads) and of the contact forces, each
  force ``f_k = sum_s lambda_ks g_ks`` along the edges of its friction
  pyramid, the edge magnitudes ``lambda >= 0`` being variables;
- the passive resistance (Eq. 7), D (Eq. 11, with the slide term) and Q;
- the six equilibrium residuals (force; moment about the whole-body centre
  of mass), returned as expressions for the caller to tie to variables.

What is structure (fixed while the expression graph lives) and what is a
parameter (changes from pose to pose without a rebuild) is a :class:`Layout`:
which body carries each contact slot, target slot and load slot; the number
of pyramid edges; how the decision vector maps to joint angles. Everything
numeric about a pose (normals and friction through the pyramid edges, the
contact planes, weights, target positions, load masses, the input angles,
the root rotation) enters through the parameter vector built by
:mod:`dessin.optimize.nlp`.

CasADi is imported by the functions that build, never at module import, so
commands that do not optimize never load it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.passive import passive_model


@dataclass(frozen=True)
class Layout:
    """What the expression graph is built for (hashable: the cache key with the model).

    ``slots``: (body index, local point (3,)) of every contact point the
    graph can carry; ``targets``: body indices of the target slots;
    ``loads``: (body index, hanging point) of the load slots; ``sides``:
    pyramid edges per point; ``chains``: None for the model's joint angles as
    variables, else the doll's servo chains ((joint index, axes, servo
    indices), ...) with ``n_servos`` servo angles as variables; ``volume``:
    whether the program keeps the body's volume, with ``planes``, for each
    contact, the bodies that stay out of its plane with how many of their
    spheres ((body, count), ...), and ``pair_bodies`` the pairs of bodies kept
    apart with how many sphere pairs of each ((body, body, count), ...):
    which spheres is a parameter (:mod:`dessin.optimize.keep_apart`).
    """

    slots: tuple[tuple[int, tuple[float, float, float]], ...]
    targets: tuple[int, ...]
    loads: tuple[tuple[int, tuple[float, float, float]], ...]
    sides: int
    chains: tuple[tuple[int, str, tuple[int, ...]], ...] | None = None
    n_servos: int = 0
    volume: bool = False
    planes: tuple[tuple[tuple[int, int], ...], ...] = ()
    pair_bodies: tuple[tuple[int, int, int], ...] = ()


def _rot(ca, axis: str, a):
    c, s = ca.cos(a), ca.sin(a)
    if axis == "x":
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == "y":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


class Params:
    """Named slices of the parameter vector, allocated in order (the numeric side fills them by name)."""

    def __init__(self):
        self.size = 0
        self.index: dict[str, slice] = {}

    def take(self, name: str, n: int) -> slice:
        s = slice(self.size, self.size + n)
        self.index[name] = s
        self.size += n
        return s


def decision_size(model: BodyModel, layout: Layout) -> int:
    """Length of the NLP's pose variables: root (3) + free angles or servo angles."""
    return 3 + (layout.n_servos if layout.chains is not None else int((~model.locked).sum()))


def parameter_layout(model: BodyModel, layout: Layout) -> Params:
    """Where each pose-dependent number sits in the parameter vector."""
    p = Params()
    nj = model.n_joints
    for name, n in (("root_rotation", 9), ("base_joints", 3 * nj), ("theta0", 3 * nj), ("joint_weight", nj),
                    ("w_pose", 1), ("k_equilibrium", 1), ("ridge", 1), ("inv_scale", 1)):
        p.take(name, n)
    k = len(layout.slots)
    p.take("generators", k * layout.sides * 3)
    p.take("normal", 3 * k)
    p.take("plane", k)  # each point's own plane offset n . x in the input
    p.take("point_input", 3 * k)
    p.take("contact_weight", k)  # a_j / (points of contact j); 0: slot unused
    p.take("slide_weight", k)  # the slide's: contact_weight times w_slide, or w_held where the contact may not slide
    p.take("target_position", 3 * len(layout.targets))
    p.take("target_weight", 3 * len(layout.targets))  # a_j per held axis; 0: not held
    p.take("load_mass", len(layout.loads))
    if layout.volume:
        p.take("plane_normal", 3 * len(layout.planes))
        p.take("plane_offset", len(layout.planes))
        carried = sum(n for _, _, n in layout.pair_bodies)
        p.take("pair_a", 3 * carried)  # each carried sphere pair's centres, in their bodies' frames
        p.take("pair_b", 3 * carried)
        p.take("pair_gap", carried)
        carried = sum(n for bodies in layout.planes for _, n in bodies)  # plane by plane, body by body
        p.take("plane_point", 3 * carried)  # a carried sphere's centre, in its body's frame
        p.take("plane_need", carried)  # the clearance its centre keeps from the plane (radius + required)
    if layout.chains is not None:
        # per chain joint: branch (+1: |x| <= 90 deg, -1: the other ZXY solution) and whole turns (3)
        p.take("branch", len(layout.chains))
        p.take("turns", 3 * len(layout.chains))
    return p


def _joints_from_decision(ca, model: BodyModel, layout: Layout, q, par, P):
    """The joints from the decision's angle part ``q``: (18, 3) list of SX ZXY angles, and
    per joint its rotation when a servo chain gives it directly (else None)."""
    nj = model.n_joints
    base = par[P.index["base_joints"]]
    theta = [[base[3 * j + a] for a in range(3)] for j in range(nj)]
    chain_rot = [None] * nj
    if layout.chains is None:
        free = np.flatnonzero((~model.locked).ravel())
        for i, flat in enumerate(free):
            theta[flat // 3][flat % 3] = q[i]
        return theta, chain_rot
    # The doll: each joint's rotation is its servo chain; its ZXY angles the
    # branch of the Euler solution the start pose is on, shifted by whole turns.
    # Joints without servos stay at the base's angles (0 for the doll).
    br, turns = par[P.index["branch"]], par[P.index["turns"]]
    for c, (j, axes, idx) in enumerate(layout.chains):
        r = ca.SX.eye(3)
        for ax, i in zip(axes, idx):
            r = ca.mtimes(r, _rot(ca, ax, q[i]))
        s = br[c]
        x = (1 - s) / 2 * np.pi + s * ca.asin(r[2, 1])  # s = -1: pi - asin
        z = ca.atan2(-s * r[0, 1], s * r[1, 1])
        y = ca.atan2(-s * r[2, 0], s * r[2, 2])
        theta[j] = [z + turns[3 * c], x + turns[3 * c + 1], y + turns[3 * c + 2]]
        chain_rot[j] = r
    return theta, chain_rot


class Lifting:
    """Intermediate quantities (body frames, subtree force sums, the whole-body COM), either
    kept as expressions or *lifted*: each made a variable ``y`` tied to its expression by an
    equality ``y - expr = 0``.

    Lifting makes every expression local (a body's frame depends on its parent's frame and
    its own angles, not on every angle above it), so the Hessian of the Lagrangian is sparse
    and cheap to evaluate, at the price of more variables and constraints (sparse ones, which
    MUMPS factors quickly). Each constraint's expression involves only quantities lifted
    before it, which is how :func:`dessin.optimize.nlp.lifted_start` finds their values.
    """

    def __init__(self, ca, on: bool):
        self.ca, self.on = ca, on
        self.symbols, self.constraints = [], []

    def __call__(self, expr, name: str):
        ca = self.ca
        if not self.on:
            return expr
        v = ca.SX.sym(name, *expr.shape)
        self.symbols.append(ca.vec(v))
        self.constraints.append(ca.vec(v - expr))
        return v

    def stacked(self, parts):
        return self.ca.vertcat(*parts) if parts else self.ca.SX(0, 1)


def build_expressions(model: BodyModel, layout: Layout, lifted: bool = False):
    """SX expressions of one pose: returns ``(z, p, terms, residual, apart, P, lifting)``.

    ``z`` = [pose variables, lambda (slots x sides)], ``p`` the parameters;
    ``terms``: dict of SX scalars (torque, slide, contact, target, pose, ridge);
    ``residual``: the (6,) SX equilibrium residual (force, moment about the COM);
    ``apart``: the body's volume as constraints ``<= 0`` (:func:`volume_constraints`; empty
    without the volume);
    ``lifting``: the :class:`Lifting` (``lifted``: its symbols are more variables,
    its constraints more equalities, and the terms are expressions of them too).
    """
    import casadi as ca

    lift = Lifting(ca, lifted)

    P = parameter_layout(model, layout)
    nq = decision_size(model, layout)
    k, sides = len(layout.slots), layout.sides
    z = ca.SX.sym("z", nq + k * sides)
    par = ca.SX.sym("p", P.size)
    q, lam = z[3:nq], z[nq:]
    root = z[:3]
    theta, chain_rot = _joints_from_decision(ca, model, layout, q, par, P)

    # forward kinematics
    n = model.n_bodies
    rot = [None] * n
    org = [None] * n
    rot[0] = ca.reshape(par[P.index["root_rotation"]], 3, 3).T  # row-major in the vector
    org[0] = root
    axes = [None] * model.n_joints
    for i in range(1, n):
        pa = model.parent[i]
        j = i - 1
        org[i] = lift(org[pa] + ca.mtimes(rot[pa], ca.DM(model.offset[i])), f"o{i}")
        rz = ca.mtimes(rot[pa], _rot(ca, "z", theta[j][0]))
        if chain_rot[j] is None:
            rzx = ca.mtimes(rz, _rot(ca, "x", theta[j][1]))
            rot[i] = lift(ca.mtimes(rzx, _rot(ca, "y", theta[j][2])), f"R{i}")
        else:  # the servos' own product: the same rotation without going through asin/atan2
            rot[i] = lift(ca.mtimes(rot[pa], chain_rot[j]), f"R{i}")
        # the ZXY axes; the y axis is the body's own (Ry leaves it where R_parent Rz Rx put it)
        axes[j] = (rot[pa][:, 2], rz[:, 0], rot[i][:, 1])
    com = [org[i] + ca.mtimes(rot[i], ca.DM(model.com[i])) for i in range(n)]

    g = ca.DM(model.gravity)
    # point masses: the 19 bodies' COMs, then the load slots (mass parameters)
    masses = [float(m) for m in model.mass]
    points = list(com)
    load_m = par[P.index["load_mass"]]
    for li, (b, local) in enumerate(layout.loads):
        masses.append(load_m[li])
        points.append(org[b] + ca.mtimes(rot[b], ca.DM(local)))
    mass_body = list(range(n)) + [b for b, _ in layout.loads]
    total = sum(masses)
    whole_com = lift(sum(m * x for m, x in zip(masses, points)) / total, "com")

    # contact forces
    gens = ca.reshape(par[P.index["generators"]], 3, k * sides)  # column (k * sides + s)
    x_pts, f_pts = [], []
    for kk, (b, local) in enumerate(layout.slots):
        x_pts.append(org[b] + ca.mtimes(rot[b], ca.DM(local)))
        f_pts.append(ca.mtimes(gens[:, kk * sides:(kk + 1) * sides], lam[kk * sides:(kk + 1) * sides]))

    # Cut-the-tree moments m_j = -sum_subtree (x - o_j) x F = -(S_j - o_j x F_j), with the
    # subtree sums F_j = sum F and S_j = sum x x F folded from the leaves up: O(bodies)
    # expressions instead of O(joints x bodies) (unlifted, the Hessian's graph 14 % smaller),
    # and the sums are what the lifting makes variables.
    force_sum = [ca.SX.zeros(3) for _ in range(n)]
    moment_sum = [ca.SX.zeros(3) for _ in range(n)]
    for mm, x, b in zip(masses, points, mass_body):
        weight = mm * g
        force_sum[b] += weight
        moment_sum[b] += ca.cross(x, weight)
    for (b, _), x, f in zip(layout.slots, x_pts, f_pts):
        force_sum[b] += f
        moment_sum[b] += ca.cross(x, f)
    for i in range(n - 1, 0, -1):  # children after parents: body i's subtree is complete
        force_sum[i] = lift(force_sum[i], f"F{i}")
        moment_sum[i] = lift(moment_sum[i], f"S{i}")
        force_sum[model.parent[i]] += force_sum[i]
        moment_sum[model.parent[i]] += moment_sum[i]
    km = passive_model(model)
    w_joint = par[P.index["joint_weight"]]
    torque_cost = 0
    for j in range(model.n_joints):
        m = ca.cross(org[j + 1], force_sum[j + 1]) - moment_sum[j + 1]
        e = 0
        for a in range(3):
            tau = ca.dot(axes[j][a], m)
            if km.active[j, a]:
                k1, k2, k3, k4 = km.k[j, a]
                tau += ca.exp(k1 * (theta[j][a] - k2)) - ca.exp(k3 * (k4 - theta[j][a]))
            e += tau**2
        torque_cost += w_joint[j] * e

    # equilibrium residual
    force = total * g + (sum(f_pts) if f_pts else 0)
    moment = sum((ca.cross(x - whole_com, f) for x, f in zip(x_pts, f_pts)), ca.SX.zeros(3))
    residual = ca.vertcat(force, moment)

    # D: contact points along their normals and within their planes; targets
    inv_s = par[P.index["inv_scale"]]
    normal = par[P.index["normal"]]
    plane = par[P.index["plane"]]
    x_in = par[P.index["point_input"]]
    cw = par[P.index["contact_weight"]]
    sw = par[P.index["slide_weight"]]
    d_contact = d_slide = 0
    for kk, x in enumerate(x_pts):
        nk = normal[3 * kk:3 * kk + 3]
        h = ca.dot(nk, x) - plane[kk]
        move = x - x_in[3 * kk:3 * kk + 3]
        t = move - ca.dot(move, nk) * nk
        d_contact += cw[kk] * (h * inv_s) ** 2
        d_slide += sw[kk] * ca.sumsqr(t) * inv_s**2
    tp, tw = par[P.index["target_position"]], par[P.index["target_weight"]]
    d_target = 0
    for ti, b in enumerate(layout.targets):
        d = com[b] - tp[3 * ti:3 * ti + 3]
        d_target += ca.dot(tw[3 * ti:3 * ti + 3], (d * inv_s) ** 2)

    theta0 = par[P.index["theta0"]]
    q_cost = sum((theta[j][a] - theta0[3 * j + a]) ** 2 for j in range(model.n_joints) for a in range(3))
    terms = {
        "torque": torque_cost,
        "contact": d_contact,
        "slide": d_slide,
        "target": d_target,
        "pose": par[P.index["w_pose"]] * q_cost,
        "ridge": par[P.index["ridge"]] * ca.sumsqr(lam),
    }
    apart = volume_constraints(ca, model, layout, rot, org, par, P) if layout.volume else ca.SX(0, 1)
    return z, par, terms, residual, apart, P, lift


def volume_constraints(ca, model: BodyModel, layout: Layout, rot, org, par, P):
    """The body's volume as constraints ``<= 0`` on the body frames ``rot``, ``org``, in units of
    the displacement scale, over the sphere pairs and plane spheres the parameters carry: each
    pair's centres at least their least distance apart, each sphere on the free side of the other
    bodies' contact planes (as far as the parameters say). Constraints, not a penalty in the
    objective: a penalty steep enough to keep 1 cm took IPOPT hundreds of iterations where feet
    cross (314 against 25 as constraints)."""
    inv_s = par[P.index["inv_scale"]]
    pa, pb, gap = par[P.index["pair_a"]], par[P.index["pair_b"]], par[P.index["pair_gap"]]

    def world(b, local):
        return org[b] + ca.mtimes(rot[b], local)

    out = []
    owners = [(ba, bb) for ba, bb, n in layout.pair_bodies for _ in range(n)]  # the bodies of each carried pair
    for i, (ba, bb) in enumerate(owners):
        d = ca.sqrt(ca.sumsqr(world(ba, pa[3 * i:3 * i + 3]) - world(bb, pb[3 * i:3 * i + 3])) + 1e-12)
        out.append((gap[i] - d) * inv_s)
    normal, offset = par[P.index["plane_normal"]], par[P.index["plane_offset"]]
    point, need = par[P.index["plane_point"]], par[P.index["plane_need"]]
    owners = [(c, b) for c, bodies in enumerate(layout.planes) for b, n in bodies for _ in range(n)]
    for i, (c, b) in enumerate(owners):
        clear = ca.dot(normal[3 * c:3 * c + 3], world(b, point[3 * i:3 * i + 3])) - offset[c]
        out.append((need[i] - clear) * inv_s)
    return ca.vertcat(*out) if out else ca.SX(0, 1)
