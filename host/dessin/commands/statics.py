"""``dessin statics POSE``: contact forces and joint torques of a pose, as JSON.

The output is pinned (docs/DESIGN.md, "Statics output"): world frame, SI units,
torques as generalized torques (z, x, y) about each joint's Euler axes,
``passive`` the paper's tau-hat. Added fields: ``feasible``,
``contact_model``, the objective's terms, and each contact point's name and
index of its contact in the pose file.
"""

from __future__ import annotations

import json
import sys

from dessin.optimize.objective import Problem
from dessin.model.pose import load_pose
from dessin.physics.statics import CONTACT_MODELS, DEFAULT_CONTACT_MODEL


def register(sub) -> None:
    p = sub.add_parser("statics", help="contact forces and joint torques of a pose (JSON on stdout)")
    p.add_argument("pose", metavar="POSE", help="a pose file, or a shipped scenario's name (e.g. pose1)")
    p.add_argument("--contact-model", choices=CONTACT_MODELS, default=DEFAULT_CONTACT_MODEL,
                   help="paper: Eq. 2 least squares; friction (default): friction pyramids, least joint torque")
    p.set_defaults(func=run)


def _vec(a) -> list[float]:
    return [round(float(v), 9) + 0.0 for v in a]


def statics_report(problem: Problem) -> dict:
    """The pinned statics JSON of ``problem``'s input pose."""
    ev = problem.evaluate(*problem.x0)
    st, model = ev.statics, problem.model
    return {
        "total_mass": round(st.total_mass, 9),
        "com": _vec(st.com[0]),
        "contact_model": problem.contact_model,
        "feasible": bool(st.feasible[0]),
        "contacts": [
            {
                "body": model.body_names[st.point_body[k]],
                "point": _vec(st.points[0, k]),
                "force": _vec(st.forces[0, k]),
                "contact": int(st.point_contact[k]),
                "name": st.point_name[k],
            }
            for k in range(len(st.point_body))
        ],
        "joints": {
            name: {"torque": _vec(st.torque[0, j]), "passive": _vec(st.passive[0, j])}
            for j, name in enumerate(model.joint_names)
        },
        "residual": {"force": _vec(st.residual_force[0]), "moment": _vec(st.residual_moment[0])},
        "objective": {"total": float(ev.total[0]), **ev.terms(0)},
    }


def run(args) -> int:
    pose = load_pose(args.pose)
    problem = Problem(pose, contact_model=args.contact_model, where=str(args.pose))
    json.dump(statics_report(problem), sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0
