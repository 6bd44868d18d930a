"""The physical checks of a suggestion, against the pinned statics JSON (`dessin statics`) and
against poses moved by a known amount."""

from __future__ import annotations

import numpy as np
import pytest

from dessin.commands.statics import statics_report
from dessin.model.pose import load_pose
from dessin.optimize.feasibility import checks
from dessin.optimize.suggestion import PHYSICAL_LIMITS as LIMITS
from dessin.optimize.objective import Problem
from dessin.physics.constraints import DEFAULT_FRICTION


def _from_statics_json(pose, contact_model):
    """Min normal force, max excess of |f_t| over mu f_n and residual norms, from `dessin statics`' output."""
    report = statics_report(Problem(pose, contact_model=contact_model))
    fn, excess = [], []
    for c in report["contacts"]:
        contact = pose.contacts[c["contact"]]
        mu = DEFAULT_FRICTION if contact.friction is None else contact.friction
        f, n = np.array(c["force"]), contact.normal / np.linalg.norm(contact.normal)
        fn.append(f @ n)
        excess.append(np.linalg.norm(f - (f @ n) * n) - mu * (f @ n))
    return min(fn), max(max(excess), 0.0), np.linalg.norm(report["residual"]["force"]), np.linalg.norm(report["residual"]["moment"])


@pytest.mark.parametrize("name, contact_model", [("pose4", "paper"), ("pose6", "paper"), ("pose1", "friction"), ("pose5", "friction")])
def test_forces_and_residuals_agree_with_the_statics_output(name, contact_model):
    pose = load_pose(name)
    c = checks(Problem(pose, contact_model=contact_model), pose)
    min_fn, excess, res_f, res_m = _from_statics_json(pose, contact_model)
    assert c["pull_n"] == pytest.approx(max(0.0, -min_fn), abs=1e-6)
    assert c["cone_excess_n"] == pytest.approx(excess, abs=1e-6)
    assert c["residual_force_n"] == pytest.approx(res_f, abs=1e-6)
    assert c["residual_moment_nm"] == pytest.approx(res_m, abs=1e-6)
    assert c["no_pulling"] == (min_fn >= -1e-6)
    assert c["in_friction_cones"] == (excess <= 1e-6)
    assert c["residual_ok"] == (res_f <= 1.0 and res_m <= 1.0)
    assert c["feasible"] == (c["contacts_held"] and c["no_pulling"] and c["in_friction_cones"] and c["residual_ok"])


def test_the_paper_model_pulls_and_slides_where_friction_cannot():
    pose = load_pose("pose4")  # a hand on a wall, feet wide apart
    paper = checks(Problem(pose, contact_model="paper"), pose)
    friction = checks(Problem(pose, contact_model="friction"), pose)
    assert not paper["no_pulling"] and not paper["in_friction_cones"] and not paper["feasible"]
    assert friction["no_pulling"] and friction["in_friction_cones"] and friction["feasible"]


@pytest.mark.parametrize("lift_m, held", [(0.002, True), (0.02, False)])
def test_a_lifted_body_no_longer_holds_its_contacts(lift_m, held):
    pose = load_pose("pose3")  # standing: both feet on the floor
    lifted = pose.with_angles(root_position=pose.root_position + [0.0, 0.0, lift_m])
    c = checks(Problem(pose), lifted)
    assert c["drift_m"] == pytest.approx(lift_m, abs=1e-9)
    assert c["contacts_held"] is held is (lift_m <= LIMITS["drift_m"])
