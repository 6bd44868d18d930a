"""Overlaps of suggestions on the exported GLB mannequin, under the paper's objective and with the volume.

    python tests/measure_volume.py [RANDOM_STARTS] [--json FILE]

Inputs: the seven scenarios, the poses in tests/data/volume (placed on the floor: each body
within 3 cm of the lowest point touches it) and RANDOM_STARTS random poses (default 40: every
joint uniform within its range of motion, the legs within 30 % of theirs, placed the same way).
For each input and objective: the worst overlap of two non-adjacent parts beyond their
zero-pose overlap (tests/glb_overlap), of the input and of the suggestion, whether the
suggestion is valid, its solve time and IPOPT's iterations. Prints a table; writes JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import glb_overlap
from dessin.model.body import default_model
from dessin.model.floor import floor_contacts, lowest_heights
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose
from dessin.optimize.methods import optimize

SCENARIOS = ("pose1", "pose2", "pose2b", "pose3", "pose4", "pose5", "pose6")
OWN = Path(__file__).parent / "data" / "volume"
LEGS = ("hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r")
LEG_SHARE = 0.3


def placed(pose):
    """``pose`` lowered onto the floor, touching it wherever a body is within 3 cm of the lowest point."""
    model = default_model()
    f = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    pose.root_position = pose.root_position - [0.0, 0.0, min(lowest_heights(model, f).values())]
    pose.contacts = floor_contacts(model, forward(model, pose.root_position, pose.root_rotation, pose.joints))
    return pose


def random_starts(n: int, seed: int = 1):
    model = default_model()
    rng = np.random.default_rng(seed)
    lo, hi = model.joint_range[..., 0], model.joint_range[..., 1]
    legs = [model.joint_index(j) for j in LEGS]
    for k in range(n):
        pose = load_pose("pose3")
        pose.root_rotation, pose.loads, pose.targets, pose.name = np.zeros(3), [], [], f"random {k}"
        joints = rng.uniform(lo, hi)
        joints[legs] *= LEG_SHARE
        pose.joints = joints
        yield f"random{k}", placed(pose)


def inputs(n_random: int):
    for name in SCENARIOS:
        yield name, load_pose(name)
    for path in sorted(OWN.glob("*.json")):
        yield path.stem, placed(load_pose(str(path)))
    yield from random_starts(n_random)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("random", nargs="?", type=int, default=40)
    ap.add_argument("--json", default="measure-volume.json")
    args = ap.parse_args(argv)
    zero = load_pose("pose3").with_angles(joints=np.zeros((18, 3)))
    zero.root_rotation = np.zeros(3)
    base = glb_overlap.overlaps(zero)
    rows = []
    print(f"{'input':<18} {'objective':<8} {'in mm':>6} {'out mm':>7} {'valid':>5} {'solve s':>8} {'iter':>5}")
    for name, pose in inputs(args.random):
        gain_in, _ = glb_overlap.worst_gain(pose, base)
        for objective in ("paper", "volume"):
            out = optimize(pose, objective=objective)
            r = out.report
            gain, _ = glb_overlap.worst_gain(out, base)
            row = {"input": name, "objective": objective, "input_gain_m": gain_in, "gain_m": gain, "valid": r["valid"],
                   "solve_seconds": r["seconds"] - r.get("nlp_build_seconds", 0.0), "iterations": r.get("iterations"),
                   "status": r.get("nlp_status")}
            rows.append(row)
            print(f"{name:<18} {objective:<8} {1000 * gain_in:6.1f} {1000 * gain:7.1f} {str(r['valid']):>5} "
                  f"{row['solve_seconds']:8.2f} {str(row['iterations']):>5}", flush=True)
    Path(args.json).write_text(json.dumps(rows, indent=1))
    for objective in ("paper", "volume"):
        mine = [r for r in rows if r["objective"] == objective and r["valid"]]
        over = [r["input"] for r in mine if r["gain_m"] > 0.01]
        times = sorted(r["solve_seconds"] for r in mine)
        print(f"{objective}: {len(mine)} valid, {len(over)} over 1 cm beyond the zero pose {over}; "
              f"solve median {np.median(times):.3f} s, worst {times[-1]:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
