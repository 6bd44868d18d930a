"""``dessin scenarios``: list the shipped scenarios."""

from __future__ import annotations

from dessin.model.pose import load_pose, scenario_names


def register(sub) -> None:
    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.set_defaults(func=run)


def run(args) -> int:
    for name in scenario_names():
        pose = load_pose(name)
        print(f"{name:10s} {pose.name}")
    return 0
