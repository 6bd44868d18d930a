"""The objective T + D + Q (Eqs. 1, 9-12): terms, weights from the pose file's options, errors."""

import time

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.errors import UserError
from dessin.optimize import objective
from dessin.optimize.objective import OPTIONS, Problem, benchmark_evaluate, register_option
from dessin.model.pose import Contact, Pose, Target, pose_from_dict

M = default_model()
FLOOR = np.array([0.0, 0.0, 1.0])


def _pose(**options) -> Pose:
    p = Pose.zero(name="obj")
    p.contacts = [Contact("foot_l", FLOOR), Contact("foot_r", FLOOR)]
    p.targets = [Target("hand_r", np.array([0.0, 0.0, 1.0]))]
    p.options = options
    return p


def test_input_pose_has_no_displacement_or_pose_cost():
    problem = Problem(_pose())
    ev = problem.evaluate(*problem.x0)
    assert ev.D[0] == 0.0 and ev.Q[0] == 0.0
    assert ev.total[0] == ev.T[0] > 0.0
    assert ev.statics.feasible[0]


def test_displacement_terms_are_squared_in_units_of_the_scale():
    problem = Problem(_pose())
    p0, q0 = problem.x0
    lift = p0 + [0.0, 0.0, 0.01]  # everything 1 cm up: each foot point 1 cm off its plane, the hand 1 cm up
    ev = problem.evaluate(lift, q0)
    assert ev.D_contact[0] == pytest.approx(2 * 1000.0)  # two feet, a = 1000 per 1 cm^2
    assert ev.D_target[0] == pytest.approx(1000.0)
    np.testing.assert_allclose(ev.contact_drift[0], 0.01)
    np.testing.assert_allclose(ev.target_error[0], 0.01)
    down = problem.evaluate(p0 - [0.0, 0.0, 0.02], q0)  # squared: sinking is as bad as lifting, 4x for 2x
    assert down.D_contact[0] == pytest.approx(4 * ev.D_contact[0])
    slide = problem.evaluate(p0 + [0.05, 0.0, 0.0], q0)  # sliding along the floor: no normal displacement
    assert slide.D_contact[0] == pytest.approx(0.0, abs=1e-18)
    # ... but a small in-plane cost: two feet, a = 1000, w_slide = 1e-4, (5 cm / 1 cm)^2
    assert slide.D_slide[0] == pytest.approx(2 * 1000.0 * 1e-4 * 25.0)
    free = Problem(_pose(w_slide=0.0))  # the paper's Eq. 11: sliding is free
    assert free.evaluate(p0 + [0.05, 0.0, 0.0], q0).D_slide[0] == 0.0


def test_target_holds_only_its_axes():
    problem = Problem(_pose())
    p0, q0 = problem.x0
    ev = problem.evaluate(p0 + [0.03, 0.02, 0.0], q0)
    assert ev.D_target[0] == pytest.approx(0.0, abs=1e-18)


def test_pose_term_is_eq12():
    problem = Problem(_pose(w_pose=250.0))
    p0, q0 = problem.x0
    q = q0.copy()
    q[0, M.joint_index("knee_l"), 2] += 0.2
    q[0, M.joint_index("hip_r"), 0] -= 0.1
    ev = problem.evaluate(p0, q)
    assert ev.Q[0] == pytest.approx(250.0 * (0.2**2 + 0.1**2))


def test_torque_term_is_weighted_sum_of_squared_efforts():
    weights = {"hip_l": 3.0, "knee_r": 0.5}
    problem = Problem(_pose(joint_weights=weights))
    ev = problem.evaluate(*problem.x0)
    w = M.joint_weight.copy()
    for j, v in weights.items():
        w[M.joint_index(j)] = v
    effort = ev.statics.torque[0] + ev.statics.passive[0]
    expected = float(np.sum(w * np.sum(effort**2, axis=1)))
    assert ev.T_torque[0] == pytest.approx(expected, rel=1e-12)
    assert ev.T[0] == pytest.approx(ev.T_torque[0] + ev.E_residual[0] + ev.E_contact[0])


def test_adhesion_penalty_eq9_in_the_paper_model():
    """Standing, the head touching a wall in front: the minimum-norm Eq. 2 solve pulls on the wall."""
    p = Pose.zero(name="pull")
    p.contacts = [Contact("foot_l", FLOOR), Contact("foot_r", FLOOR), Contact("head", np.array([-1.0, 0.0, 0.0]))]
    for k_pen in (1e3, 1e5):
        p.options = {"k_penalty": k_pen}
        ev = Problem(p, contact_model="paper").evaluate(*Problem(p, contact_model="paper").x0)
        st = ev.statics
        normals = np.array([c.normal for c in p.contacts])
        fn = np.einsum("ki,ki->k", st.forces[0], normals)
        pulling = np.linalg.norm(st.forces[0], axis=1)[fn < 0].sum()
        assert ev.E_contact[0] == pytest.approx(k_pen * pulling)
    assert pulling > 0 and not st.feasible[0]  # the case exercises the penalty; pulling is not standing
    friction = Problem(p).evaluate(*Problem(p).x0)
    assert friction.E_contact[0] == 0.0  # pyramids never pull


def test_contact_weight_option_only_replaces_missing_weights():
    doc = {
        "format": "dessin.pose/1",
        "root": {"position": Pose.zero().root_position.tolist(), "rotation": [0, 0, 0]},
        "contacts": [{"body": "foot_l", "normal": [0, 0, 1]}, {"body": "foot_r", "normal": [0, 0, 1], "weight": 10}],
        "options": {"contact_weight": 50},
    }
    problem = Problem(pose_from_dict(doc))
    p0, q0 = problem.x0
    ev = problem.evaluate(p0 + [0, 0, 0.01], q0)
    assert ev.D_contact[0] == pytest.approx(50 + 10)


def test_unknown_option_is_a_user_error_naming_it():
    with pytest.raises(UserError, match=r"options\.w_psoe"):
        Problem(_pose(w_psoe=1.0), where="p.json")
    with pytest.raises(UserError, match=r"options\.joint_weights\.hip"):
        Problem(_pose(joint_weights={"hip": 1.0}))
    with pytest.raises(UserError, match=r"options\.k_penalty"):
        Problem(_pose(k_penalty=-1))
    with pytest.raises(UserError, match="contact model"):
        Problem(_pose(), contact_model="magic")


def test_registered_foreign_options_pass(monkeypatch):
    monkeypatch.setattr(objective, "_FOREIGN_OPTIONS", {})  # the registry is global: leave it as it was
    with pytest.raises(UserError, match=r"options\.test_only_option"):
        Problem(_pose(test_only_option={"anything": 1}))
    register_option("test_only_option", "used by a test")
    problem = Problem(_pose(test_only_option={"anything": 1}))
    assert problem.weights["test_only_option"] == {"anything": 1}  # passed through to its owner untouched


# A value other than the default for each option, and the term it must move
# at a candidate that is displaced, turned and slid (see _moved). The others
# (friction, pyramid sides, tolerances, the solver) show only at a friction
# limit or on an infeasible pose; their defaults are checked all the same.
CHANGED = {
    "w_pose": (10.0, "Q"),
    "contact_weight": (50.0, "D"),
    "target_weight": (50.0, "D"),
    "displacement_scale": (0.05, "D"),
    "w_slide": (0.5, "D"),
    "joint_weights": ({"hip_l": 5.0, "abdomen": 3.0}, "T"),
    "k_residual": (1.0, "T"),
    "k_equilibrium": (1e2, "T"),
    "ridge": (1e2, "T"),
}


def _moved(problem):
    p0, q0 = problem.x0
    return p0 + [0.03, 0.0, 0.01], q0 + 0.1 * ~M.locked


def _unweighted(**options) -> Pose:
    """_pose() as a file that gives no contact or target weights (the options' defaults apply)."""
    p = _pose(**options)
    p.contacts = [Contact(c.body, c.normal, weight_given=False) for c in p.contacts]
    p.targets = [Target(t.body, t.axes, weight_given=False) for t in p.targets]
    return p


def test_every_documented_option_is_the_one_in_use():
    """Each option's documented default is what applies when the file gives none, and changing it
    changes the term it is documented to weigh (no documented option that does nothing)."""
    plain = Problem(_unweighted())
    base = plain.evaluate(*_moved(plain))
    for key, (default, doc) in OPTIONS.items():
        assert len(doc) > 10 and doc not in [d for k, (_, d) in OPTIONS.items() if k != key], key
        if default is not None:
            explicit = Problem(_unweighted(**{key: default}))
            ev = explicit.evaluate(*_moved(explicit))
            assert ev.total[0] == pytest.approx(base.total[0], rel=1e-12), key
    assert set(CHANGED) <= set(OPTIONS)
    for key, (value, term) in CHANGED.items():
        changed = Problem(_unweighted(**{key: value}))
        ev = changed.evaluate(*_moved(changed))
        assert getattr(ev, term)[0] != pytest.approx(getattr(base, term)[0], rel=1e-6), key


def test_infeasible_candidates_cost_more_than_feasible_ones():
    problem = Problem(_pose())
    p0, q0 = problem.x0
    q = np.repeat(q0, 2, axis=0)
    for side in "lr":  # legs swung back, feet kept flat: the COM ends up ahead of the toes
        q[1, M.joint_index("hip_" + side), 2] = 0.6
        q[1, M.joint_index("ankle_" + side), 2] = -0.6
    ev = problem.evaluate(np.repeat(p0, 2, axis=0), q)
    assert ev.statics.feasible[0] and not ev.statics.feasible[1]
    assert ev.E_residual[1] > 1e3 * ev.T_torque[0]


def test_benchmark_times_the_batches_it_names():
    problem = Problem(_pose())
    calls, evaluate = [], problem.evaluate

    def counted(p, q):
        calls.append((len(p), len(q)))
        return evaluate(p, q)

    problem.evaluate = counted
    t = time.perf_counter()
    rows = benchmark_evaluate(problem, batch_sizes=(1, 4), repeats=2)
    wall = time.perf_counter() - t
    assert [r["batch"] for r in rows] == [1, 4]
    assert calls == [(1, 1)] * 7 + [(4, 4)] * 7  # per batch size: a warm-up, then three rounds of 2 calls
    for r in rows:
        assert r["seconds_per_candidate"] == pytest.approx(r["seconds_per_call"] / r["batch"])
        assert 0 < 3 * r["repeats"] * r["seconds_per_call"] < wall  # the best round, not more than all of them
