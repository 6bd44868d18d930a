"""The objective T + D + Q (Eqs. 1, 9-12): terms, weights from the pose file's options, errors."""

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.errors import UserError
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


def test_registered_foreign_options_pass():
    register_option("test_only_option", "used by a test")
    Problem(_pose(test_only_option={"anything": 1}))


def test_every_option_is_documented():
    for key, (_, doc) in OPTIONS.items():
        assert len(doc) > 10, key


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


def test_benchmark_rows():
    rows = benchmark_evaluate(Problem(_pose()), batch_sizes=(1, 4), repeats=2)
    assert [r["batch"] for r in rows] == [1, 4]
    assert all(r["seconds_per_call"] > 0 for r in rows)
