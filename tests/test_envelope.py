"""The fast optimizer's fixed-force objective against the statics engineer's full objective."""

import numpy as np
import pytest

from dessin.physics.envelope import FixedForces
from dessin.optimize.objective import Problem
from dessin.model.pose import load_pose


def _near(problem, noise, seed=0):
    rng = np.random.default_rng(seed)
    r0, j0 = problem.x0
    joints = j0 + rng.normal(0.0, noise, j0.shape) * ~problem.model.locked
    lo, hi = problem.model.joint_range[..., 0], problem.model.joint_range[..., 1]
    return r0 + rng.normal(0.0, 0.002, r0.shape), np.clip(joints, lo, hi)


@pytest.mark.parametrize("name", ["pose1", "pose2", "pose4", "pose6"])
def test_value_at_the_solved_forces_is_the_objective(name):
    problem = Problem(load_pose(name))
    root, joints = _near(problem, 0.05)
    ev = problem.evaluate(root, joints)
    fixed = FixedForces(problem)
    value = fixed(root, joints, ev.statics.forces[0], residual_weight=problem.weights["k_residual"])
    assert value[0] == pytest.approx(ev.total[0], rel=1e-10, abs=1e-8)


@pytest.mark.parametrize("name", ["pose2", "pose4", "pose6"])
def test_held_force_gradient_matches_the_full_objective(name):
    """Envelope theorem: differences with the forces held = differences of T + D + Q with re-solved forces."""
    problem = Problem(load_pose(name))
    root, joints = _near(problem, 0.02, seed=1)
    ev = problem.evaluate(root, joints)
    assert ev.statics.feasible[0]
    fixed = FixedForces(problem)
    forces = ev.statics.forces[0]
    h = 1e-5
    rng = np.random.default_rng(2)
    free = np.argwhere(~problem.model.locked)
    for j, k in free[rng.choice(len(free), 6, replace=False)]:
        up, down = joints.copy(), joints.copy()
        up[0, j, k] += h
        down[0, j, k] -= h
        full = (problem.evaluate(root, up).total[0] - problem.evaluate(root, down).total[0]) / (2 * h)
        held = (fixed(root, up, forces)[0] - fixed(root, down, forces)[0]) / (2 * h)
        assert held == pytest.approx(full, rel=1e-2, abs=1.0), (j, k)  # the full side re-solves NNLS: noisier


def test_held_forces_bound_the_objective_from_above():
    """The held forces stay admissible elsewhere, so they can only cost more than re-solved ones."""
    problem = Problem(load_pose("pose4"))
    root, joints = _near(problem, 0.02, seed=3)
    forces = problem.evaluate(root, joints).statics.forces[0]
    root2, joints2 = _near(problem, 0.05, seed=4)
    fixed = FixedForces(problem)
    held = fixed(root2, joints2, forces)[0]
    ev2 = problem.evaluate(root2, joints2)
    solved = fixed(root2, joints2, ev2.statics.forces[0])[0]
    assert held >= solved - 1e-6 * abs(solved)
