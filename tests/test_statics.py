"""Statics: equilibrium, feasibility, and torques against an independent virtual-work computation."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dessin.model.body import default_model
from dessin.commands.statics import statics_report
from dessin.optimize.objective import Problem
from dessin.model.pose import Contact, Load, Pose
from independent import scalar_fk

M = default_model()
G = M.gravity
FLOOR = np.array([0.0, 0.0, 1.0])


def _standing(*bodies, normal=FLOOR, name="t", **joint_deg) -> Pose:
    p = Pose.zero(name=name)
    for j, angles in joint_deg.items():
        p.joints[M.joint_index(j)] = np.deg2rad(angles)
    p.contacts = [Contact(b, np.asarray(normal, dtype=float)) for b in bodies]
    return p


def _wide_stance(deg=15.0) -> Pose:
    """Feet apart, flat on the floor, the trunk upright."""
    p = _standing("foot_l", "foot_r", name="wide",
                  hip_l=[0, deg, 0], hip_r=[0, -deg, 0], ankle_l=[0, -deg, 0], ankle_r=[0, deg, 0])
    p.root_position[2] -= (0.81 - 0.064) * (1 - np.cos(np.deg2rad(deg)))  # soles back on the floor
    return p


# ------------------------------------------------------------ independent reference


def _potential(root_p, root_r, joints, fixed):
    """Potential energy of gravity, loads and fixed contact forces (J).

    ``fixed``: (body, local point, constant world force) for each contact
    force and load: V = -sum m g . c - sum f . x.
    """
    rot, org = scalar_fk(root_p, root_r, joints)
    v = 0.0
    for i in range(M.n_bodies):
        v -= M.mass[i] * G @ (org[i] + rot[i].apply(M.com[i]))
    for body, local, force in fixed:
        v -= force @ (org[body] + rot[body].apply(local))
    return v


def _virtual_work_torques(pose: Pose, fixed) -> np.ndarray:
    """dV/dtheta by a 5-point central difference: the generalized torques the joints must supply."""
    h = 1e-3
    out = np.zeros((M.n_joints, 3))
    for j in range(M.n_joints):
        for a in range(3):
            vals = []
            for step in (-2, -1, 1, 2):
                q = pose.joints.copy()
                q[j, a] += step * h
                vals.append(_potential(pose.root_position, pose.root_rotation, q, fixed))
            out[j, a] = (vals[0] - 8 * vals[1] + 8 * vals[2] - vals[3]) / (12 * h)
    return out


def _random_pose(rng) -> Pose:
    lo, hi = M.joint_range[..., 0], M.joint_range[..., 1]
    p = Pose.zero(name="random")
    p.joints = rng.uniform(lo, hi)
    p.root_rotation = rng.uniform(-0.5, 0.5, 3)
    p.root_position = rng.normal(size=3)
    bodies = rng.choice(list(M.body_names), size=3, replace=False)
    for b in bodies:
        n = rng.normal(size=3)
        p.contacts.append(Contact(str(b), n / np.linalg.norm(n), friction=float(rng.uniform(0.2, 1.0))))
    p.loads = [Load("hand_l", 2.0), Load("thigh_r", 1.0)]  # thigh: no grasp point, hangs at its COM
    return p


def _fixed_forces(problem: Problem, statics) -> list:
    """(body, local point, force) of every contact force and load, from the solver's output."""
    sc = problem.constraints
    if statics.contact_model == "paper":
        local = sc.contact_local
    else:
        local = sc.point_local
    fixed = [(int(b), local[k], statics.forces[0, k]) for k, b in enumerate(statics.point_body)]
    for b, m, loc in zip(sc.load_body, sc.load_mass, sc.load_local):
        fixed.append((int(b), loc, m * G))
    return fixed


# ------------------------------------------------------------ tests


@pytest.mark.parametrize("model", ["friction", "paper"])
def test_torques_match_virtual_work_on_random_poses(model):
    rng = np.random.default_rng(7 if model == "friction" else 8)
    for _ in range(3):
        pose = _random_pose(rng)
        problem = Problem(pose, contact_model=model)
        st = problem.evaluate(*problem.x0).statics
        expected = _virtual_work_torques(pose, _fixed_forces(problem, st))
        np.testing.assert_allclose(st.torque[0], expected, atol=1e-6, rtol=0)
        assert np.abs(st.forces).max() > 1.0  # the contacts carry load: the check is not trivial


def test_statics_json_matches_virtual_work():
    """The CLI's JSON (the pinned output) against the independent computation."""
    rng = np.random.default_rng(11)
    pose = _random_pose(rng)
    problem = Problem(pose)
    report = statics_report(problem)
    fixed = []
    pts = problem.constraints.point_local
    for k, c in enumerate(report["contacts"]):
        fixed.append((M.body_index(c["body"]), pts[k], np.array(c["force"])))
    for b, m, loc in zip(problem.constraints.load_body, problem.constraints.load_mass, problem.constraints.load_local):
        fixed.append((int(b), loc, m * G))
    expected = _virtual_work_torques(pose, fixed)
    got = np.array([report["joints"][j]["torque"] for j in M.joint_names])
    np.testing.assert_allclose(got, expected, atol=1e-6, rtol=0)
    assert report["total_mass"] == pytest.approx(52.7 + 3.0)


def test_residual_force_is_minus_root_gradient():
    """Translating the whole body: dV/dp0 = -(sum of external forces) = -residual."""
    rng = np.random.default_rng(3)
    pose = _random_pose(rng)
    problem = Problem(pose)
    st = problem.evaluate(*problem.x0).statics
    fixed = _fixed_forces(problem, st)
    h = 1e-4
    grad = np.zeros(3)
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        grad[a] = (
            _potential(pose.root_position + e, pose.root_rotation, pose.joints, fixed)
            - _potential(pose.root_position - e, pose.root_rotation, pose.joints, fixed)
        ) / (2 * h)
    np.testing.assert_allclose(-grad, st.residual_force[0], atol=1e-6)


@pytest.mark.parametrize("model", ["friction", "paper"])
def test_feasible_pose_is_balanced(model):
    # Paper model: three non-collinear contacts can balance any wrench.
    bodies = ("foot_l", "foot_r") if model == "friction" else ("foot_l", "foot_r", "head")
    pose = _standing(*bodies)
    if model == "paper":
        pose.contacts[2] = Contact("head", np.array([-1.0, 0.0, 0.0]))  # leaning back against a wall
    problem = Problem(pose, contact_model=model)
    st = problem.evaluate(*problem.x0).statics
    weight = 52.7 * 9.81
    assert np.linalg.norm(st.residual_force[0]) < 1e-6 * weight
    assert np.linalg.norm(st.residual_moment[0]) < 1e-6 * weight
    # Independent: the contact forces carry the whole weight.
    np.testing.assert_allclose(st.forces[0].sum(axis=0), -52.7 * G, atol=1e-5)
    if model == "friction":
        assert st.feasible[0]
        normals = problem.constraints.contact_normal[st.point_contact]
        fn = np.einsum("ki,ki->k", st.forces[0], normals)
        ft = np.linalg.norm(st.forces[0] - fn[:, None] * normals, axis=1)
        assert (fn >= -1e-9).all() and (ft <= 0.6 * fn + 1e-6).all()  # inside the friction cones


@pytest.mark.parametrize("model", ["friction", "paper"])
def test_com_outside_support_is_infeasible(model):
    """On the left foot alone, the COM (on the midline) is 8 cm to its right: it cannot stand."""
    problem = Problem(_standing("foot_l"), contact_model=model)
    st = problem.evaluate(*problem.x0).statics
    assert not st.feasible[0]
    assert np.linalg.norm(st.residual_moment[0]) > 10.0 or np.linalg.norm(st.residual_force[0]) > 10.0


def test_no_contacts_is_infeasible_with_the_weight_as_residual():
    pose = Pose.zero()
    problem = Problem(pose)
    st = problem.evaluate(*problem.x0).statics
    assert not st.feasible[0]
    np.testing.assert_allclose(st.residual_force[0], 52.7 * G, atol=1e-9)


def test_friction_lowers_the_hip_torque_of_a_wide_stance():
    """The paper's Section 5: friction lets the floor push towards the hips."""
    pose = _wide_stance(15.0)
    hip = [M.joint_index("hip_l"), M.joint_index("hip_r")]
    out = {}
    for model in ("friction", "paper"):
        problem = Problem(pose, contact_model=model)
        st = problem.evaluate(*problem.x0).statics
        out[model] = np.linalg.norm(st.effort[0, hip])
    assert out["friction"] < 0.5 * out["paper"]


def _mirror_pose(p: Pose) -> Pose:
    """The same pose reflected through the sagittal plane (Y negated; left and right swapped)."""
    flip = np.array([-1.0, -1.0, 1.0])  # z and x angles negate
    q = np.zeros_like(p.joints)
    for j, name in enumerate(M.joint_names):
        other = name[:-2] + {"_l": "_r", "_r": "_l"}[name[-2:]] if name[-2:] in ("_l", "_r") else name
        q[M.joint_index(other)] = p.joints[j] * flip
    swap = lambda b: b[:-2] + {"_l": "_r", "_r": "_l"}[b[-2:]] if b[-2:] in ("_l", "_r") else b  # noqa: E731
    m = p.copy()
    m.joints = q
    m.root_position = p.root_position * [1, -1, 1]
    m.root_rotation = p.root_rotation * flip
    m.contacts = [Contact(swap(c.body), c.normal * [1, -1, 1], c.weight, c.friction) for c in p.contacts]
    m.loads = [Load(swap(ld.body), ld.mass) for ld in p.loads]
    return m


@pytest.mark.parametrize("model", ["friction", "paper"])
def test_mirrored_pose_gives_mirrored_torques(model):
    rng = np.random.default_rng(5)
    pose = _standing("foot_l", "foot_r", "hand_r", name="asym")
    pose.contacts[2] = Contact("hand_r", np.array([-1.0, 0.0, 0.0]))  # right hand on a wall in front
    free = ~M.locked
    lo, hi = M.joint_range[..., 0], M.joint_range[..., 1]
    pose.joints = np.where(free, np.clip(rng.normal(scale=0.15, size=(18, 3)), lo, hi), 0.0)
    pose.loads = [Load("hand_l", 1.5)]
    mirrored = _mirror_pose(pose)
    a = Problem(pose, contact_model=model).evaluate(pose.root_position, pose.joints)
    b = Problem(mirrored, contact_model=model).evaluate(mirrored.root_position, mirrored.joints)
    flip = np.array([-1.0, -1.0, 1.0])
    for j, name in enumerate(M.joint_names):
        other = M.joint_index(name[:-2] + {"_l": "_r", "_r": "_l"}[name[-2:]]) if name[-2:] in ("_l", "_r") else j
        np.testing.assert_allclose(b.statics.torque[0, other], a.statics.torque[0, j] * flip, atol=1e-6)
        np.testing.assert_allclose(b.statics.passive[0, other], a.statics.passive[0, j] * flip, atol=1e-12)
    assert b.T[0] == pytest.approx(a.T[0], rel=1e-9, abs=1e-6)


def test_batch_equals_one_at_a_time():
    rng = np.random.default_rng(2)
    problem = Problem(_wide_stance(10.0))
    p0, q0 = problem.x0
    q = q0 + rng.normal(scale=0.05, size=(8, 18, 3)) * ~M.locked
    p = p0 + rng.normal(scale=0.005, size=(8, 3))
    batch = problem.evaluate(p, q)
    for i in range(8):
        one = problem.evaluate(p[i], q[i])
        np.testing.assert_allclose(one.total, batch.total[i : i + 1], rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(one.statics.torque[0], batch.statics.torque[i], atol=1e-6)


def _axes_and_centres(pose):
    """World Euler axes (a_z, a_x, a_y) and centres of every joint, from scipy rotations (test-only FK)."""
    rot, org = scalar_fk(pose.root_position, pose.root_rotation, pose.joints)
    axes = np.zeros((M.n_joints, 3, 3))
    for j in range(M.n_joints):
        parent = rot[M.parent[j + 1]]
        z, x, _ = pose.joints[j]
        axes[j, 0] = parent.apply([0, 0, 1])
        axes[j, 1] = (parent * Rotation.from_euler("Z", z)).apply([1, 0, 0])
        axes[j, 2] = (parent * Rotation.from_euler("ZX", [z, x])).apply([0, 1, 0])
    return axes, np.array(org[1:]), rot, org


def test_friction_forces_minimise_the_weighted_torques():
    """Against scipy's bounded least squares on a problem the test builds itself (pose 4 of the paper)."""
    from scipy.optimize import lsq_linear

    pose = _wide_stance(12.0)
    pose.joints[M.joint_index("shoulder_r"), 2] = np.deg2rad(-80)  # right arm forward to a wall
    pose.contacts.append(Contact("hand_r", np.array([-1.0, 0.0, 0.0])))
    problem = Problem(pose)
    ev = problem.evaluate(*problem.x0)
    sc, st = problem.constraints, ev.statics
    axes, centres, rot, org = _axes_and_centres(pose)
    inside = np.zeros((M.n_joints, M.n_bodies), bool)  # joint j moves body i: i descends from j + 1
    for i in range(1, M.n_bodies):
        k = i
        while k > 0:
            inside[k - 1, i] = True
            k = M.parent[k]
    pts = np.array([org[b] + rot[b].apply(loc) for b, loc in zip(sc.point_body, sc.point_local)])
    # Torque of a unit force along each pyramid edge at each point.
    mu = 0.6
    cols, edges = [], []
    for k, (b, x) in enumerate(zip(sc.point_body, pts)):
        n = sc.contact_normal[sc.point_contact[k]]
        t1 = np.cross(n, [0, 0, 1] if abs(n[2]) < 0.9 else [1, 0, 0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        for t in (t1, t2, -t1, -t2):
            f = n + mu * t
            tau = np.array([[a @ -np.cross(x - centres[j], f) if inside[j, b] else 0.0 for a in axes[j]] for j in range(18)])
            cols.append(tau)
            edges.append((x, f))
    # Torques of gravity alone, from the independent virtual work (no contact forces).
    tau_fixed = _virtual_work_torques(pose, [])
    w = problem.weights["joint_weight"]
    sw = np.sqrt(w)[:, None]
    a_t = np.stack([(c * sw).ravel() for c in cols], axis=1)
    b_t = -((tau_fixed + st.passive[0]) * sw).ravel()
    com = st.com[0]
    a_e = np.stack([np.concatenate([f, np.cross(x - com, f)]) for x, f in edges], axis=1)
    b_e = -np.concatenate([52.7 * G, np.zeros(3)])
    k_eq, ridge = problem.settings.k_equilibrium, problem.settings.ridge
    stacked = np.vstack([a_t, np.sqrt(k_eq) * a_e, np.sqrt(ridge) * np.eye(len(cols))])
    rhs = np.concatenate([b_t, np.sqrt(k_eq) * b_e, np.zeros(len(cols))])
    lam = lsq_linear(stacked, rhs, bounds=(0, np.inf), method="bvls", tol=1e-14).x
    tau_ref = tau_fixed + sum(lam[i] * cols[i] for i in range(len(cols)))
    t_ref = float(np.sum(w[:, None] * (tau_ref + st.passive[0]) ** 2))
    assert st.feasible[0]
    assert ev.T_torque[0] == pytest.approx(t_ref, rel=1e-6, abs=1e-6)
    assert (lam > 1e-6).sum() < len(lam)  # some pyramid edges unused: the bounds matter

def test_both_force_solvers_agree():
    rng = np.random.default_rng(9)
    pose = _wide_stance(12.0)
    base = Problem(pose)
    p0, q0 = base.x0
    q = q0 + rng.normal(scale=0.05, size=(12, 18, 3)) * ~M.locked
    p = np.repeat(p0, 12, axis=0)
    pose.options = {"force_solver": "hybrid" if base.weights["force_solver"] == "batched" else "batched"}
    a = base.evaluate(p, q)
    b = Problem(pose).evaluate(p, q)
    np.testing.assert_allclose(a.T, b.T, rtol=1e-9)
    np.testing.assert_allclose(a.statics.torque, b.statics.torque, atol=1e-5)
