"""How fast posing answers the mouse: ``python -m dessin.benchmarks.posing [--json FILE]``.

For each shipped scenario and each kind of drag (a hand with nothing pinned,
a hand with both feet pinned, a foot), a scripted drag moves the body's
target 1 cm a frame for 30 frames; each frame costs one IK solve of
``DRAG_ITERATIONS`` from the previous frame's pose (what the window does),
plus one pick of the live mannequin under the cursor. The release's full
solve, the command line's one-shot reach, is timed too. Prints a table and
writes JSON; a frame of the window has 33 ms at 30 fps, so the IK's share
should be well inside that.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from dessin import atomic
from dessin.model.body import default_model
from dessin.model.inverse_kinematics import MAX_ITERATIONS, reach
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose, scenario_names
from dessin.model.mannequin import default_mannequin
from dessin.view.picking import pick
from dessin.view.posing import DRAG_ITERATIONS

# (body, pins, target's move a frame: about 1 cm, forward, out and up)
DRAGS = (
    ("hand_l", (), (0.006, 0.004, 0.007)),
    ("hand_l", ("foot_l", "foot_r"), (0.006, 0.004, 0.007)),
    ("foot_r", (), (0.008, -0.002, 0.005)),
)
FRAMES = 30


def _drag(pose, body: str, pins, step) -> dict:
    model = default_model()
    man = default_mannequin("live")
    start = forward(model, pose.root_position, pose.root_rotation, pose.joints).com[0, model.body_index(body)]
    frame_s, cpu_s, pick_s = [], [], []
    for k in range(1, FRAMES + 1):
        target = start + k * np.asarray(step)
        t0 = time.perf_counter()
        fr = forward(model, pose.root_position, pose.root_rotation, pose.joints)
        eye = target + np.array([2.0, -1.5, 0.8])
        pick(man, fr, eye, (target - eye) / np.linalg.norm(target - eye))
        t1, c1 = time.perf_counter(), time.process_time()
        pose = reach(pose, body, target, pins=pins, max_iterations=DRAG_ITERATIONS).pose
        frame_s.append(time.perf_counter() - t1)
        cpu_s.append(time.process_time() - c1)
        pick_s.append(t1 - t0)
    t0 = time.perf_counter()
    final = reach(pose, body, target, pins=pins, max_iterations=MAX_ITERATIONS)
    release_s = time.perf_counter() - t0
    return {
        "ik_median_ms": 1000 * float(np.median(frame_s)),
        "ik_p95_ms": 1000 * float(np.percentile(frame_s, 95)),
        "ik_max_ms": 1000 * float(np.max(frame_s)),
        "ik_cpu_p95_ms": 1000 * float(np.percentile(cpu_s, 95)),
        "pick_median_ms": 1000 * float(np.median(pick_s)),
        "release_ms": 1000 * release_s,
        "release_miss_mm": 1000 * final.distance_m,
        "pin_shift_um": 1e6 * final.pin_shift_m,
    }


def run() -> dict:
    rows = []
    for name in scenario_names():
        pose = load_pose(name)
        for body, pins, step in DRAGS:
            rows.append({"scenario": name, "body": body, "pins": list(pins), **_drag(pose, body, pins, step)})
    return {
        "frames_per_drag": FRAMES,
        "iterations_per_frame": DRAG_ITERATIONS,
        "rows": rows,
        "worst_p95_frame_ms": max(r["ik_p95_ms"] + r["pick_median_ms"] for r in rows),
        "worst_cpu_p95_frame_ms": max(r["ik_cpu_p95_ms"] + r["pick_median_ms"] for r in rows),
        "median_frame_ms": float(np.median([r["ik_median_ms"] + r["pick_median_ms"] for r in rows])),
        "load_average": os.getloadavg()[0],
    }


def _table(result: dict) -> str:
    head = f"{'scenario':<10} {'drag':<8} {'pins':<16} {'IK med':>7} {'IK p95':>7} {'IK max':>7} {'CPU p95':>8} {'pick':>6} {'release':>8} {'miss mm':>8}"
    lines = [head, "-" * len(head)]
    for r in result["rows"]:
        lines.append(
            f"{r['scenario']:<10} {r['body']:<8} {','.join(r['pins']) or '-':<16} {r['ik_median_ms']:>6.1f}ms {r['ik_p95_ms']:>6.1f}ms "
            f"{r['ik_max_ms']:>6.1f}ms {r['ik_cpu_p95_ms']:>6.1f}ms {r['pick_median_ms']:>5.1f}ms {r['release_ms']:>7.1f}ms {r['release_miss_mm']:>8.3f}"
        )
    lines.append(
        f"IK + pick per frame: median {result['median_frame_ms']:.1f} ms, worst p95 {result['worst_p95_frame_ms']:.1f} ms wall, "
        f"{result['worst_cpu_p95_frame_ms']:.1f} ms CPU (a 30 fps frame: 33 ms; load average {result['load_average']:.1f})"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dessin.benchmarks.posing", description=__doc__.splitlines()[0])
    parser.add_argument("--json", default="posing-bench.json", metavar="FILE")
    args = parser.parse_args(argv)
    atomic.check_writable(args.json)
    result = run()
    print(_table(result))
    atomic.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
