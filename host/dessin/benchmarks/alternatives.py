"""``dessin bench-alternatives``: ``--alternatives 3`` against a single suggestion, side by side.

Per scenario and objective, in one process with one
:class:`~dessin.optimize.methods.Optimizer` (its solvers built first, as a process that
suggests many poses keeps one): a single suggestion (the fast method from the input) and
the whole ``--alternatives 3`` search (its first suggestion included), alternately
``--repeats`` times, so that the machine's load slows both alike. The ratio of their
medians is what issue 20 holds to at most 5 (median and worst over the scenarios are
printed); the suggestions found, their objectives and the starts searched say what the
search found for that time. Wall and CPU seconds are both recorded: on a shared machine the
CPU ratio is the steadier. The first run of each comes before them, builds included (with the
body's volume a start near other spheres needs a program of its own): what a one-shot
``dessin optimize`` pays, shown beside the medians, not in them.
"""

from __future__ import annotations

import os
import statistics
import time

from dessin import atomic
from dessin.arguments import positive_int

TARGET_RATIO = 5.0
K = 3


def register(sub) -> None:
    from dessin.optimize.objective import OBJECTIVES

    p = sub.add_parser("bench-alternatives", help="benchmark --alternatives 3 against a single suggestion")
    p.add_argument("--json", metavar="FILE", default="bench-alternatives.json",
                   help="where to write the results (default bench-alternatives.json)")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="default: all shipped")
    p.add_argument("--objectives", nargs="+", choices=OBJECTIVES, default=list(OBJECTIVES),
                   help="default: every objective")
    p.add_argument("--repeats", type=positive_int, default=5, help="timed runs of each (default 5)")
    p.set_defaults(func=run)


def _timed(fn):
    t, c = time.perf_counter(), time.process_time()
    value = fn()
    return value, time.perf_counter() - t, time.process_time() - c


def measure(name: str, pose, objective: str, repeats: int) -> dict:
    """Scenario ``name`` (its ``pose``) under one objective: medians of ``repeats`` alternate runs of each."""
    from dessin.optimize.alternatives import alternatives
    from dessin.optimize.methods import Optimizer

    optimizer = Optimizer()
    # the first of each, its programs' builds included (what a one-shot process pays); then
    # only solves are timed
    _, first_single_s, _ = _timed(lambda: optimizer.suggest(pose, objective=objective))
    _, first_alternatives_s, _ = _timed(lambda: alternatives(pose, K, optimizer=optimizer, objective=objective))
    wall = {"single": [], "alternatives": []}
    cpu = {"single": [], "alternatives": []}
    for _ in range(repeats):
        _, w, c = _timed(lambda: optimizer.suggest(pose, objective=objective))
        wall["single"].append(w)
        cpu["single"].append(c)
        found, w, c = _timed(lambda: alternatives(pose, K, optimizer=optimizer, objective=objective))
        wall["alternatives"].append(w)
        cpu["alternatives"].append(c)
    med = {kind: {k: statistics.median(v) for k, v in times.items()} for kind, times in (("wall", wall), ("cpu", cpu))}
    return {
        "scenario": name, "objective": objective, "repeats": repeats,
        "single_s": med["wall"]["single"], "alternatives_s": med["wall"]["alternatives"],
        "ratio": med["wall"]["alternatives"] / med["wall"]["single"],
        "single_cpu_s": med["cpu"]["single"], "alternatives_cpu_s": med["cpu"]["alternatives"],
        "cpu_ratio": med["cpu"]["alternatives"] / med["cpu"]["single"],
        "first_single_s": first_single_s, "first_alternatives_s": first_alternatives_s,
        "found": [{"start": s.report["start"], "objective_after": s.report["objective_after"]} for s in found],
        "searched": found[0].report["alternatives_searched"] if found else [],
    }


def summarize(rows: list[dict]) -> dict:
    out = {}
    for key in ("ratio", "cpu_ratio"):
        values = [r[key] for r in rows]
        out[key] = {"median": statistics.median(values), "worst": max(values)}
    out["met"] = out["ratio"]["worst"] <= TARGET_RATIO
    return out


def table(rows: list[dict], summaries: dict) -> str:
    lines = [f"{'scenario':<8} {'objective':<9} {'single':>8} {'alt. 3':>8} {'ratio':>6} {'cpu':>5} "
             f"{'1st single':>10} {'1st alt.':>9}  found (objective, start)"]
    for r in rows:
        found = ", ".join(f"{f['objective_after']:.1f} {f['start']}" for f in r["found"])
        lines.append(f"{r['scenario']:<8} {r['objective']:<9} {r['single_s'] * 1000:5.0f} ms {r['alternatives_s'] * 1000:5.0f} ms "
                     f"{r['ratio']:6.1f} {r['cpu_ratio']:5.1f} {r['first_single_s']:8.2f} s {r['first_alternatives_s']:7.2f} s  {found}")
    for objective, s in summaries.items():
        lines.append(f"--objective {objective}: --alternatives {K} / single, median {s['ratio']['median']:.1f}x, "
                     f"worst {s['ratio']['worst']:.1f}x (CPU: median {s['cpu_ratio']['median']:.1f}x, worst "
                     f"{s['cpu_ratio']['worst']:.1f}x); target <= {TARGET_RATIO:g}x: {'met' if s['met'] else 'NOT met'}")
    return "\n".join(lines)


def run(args) -> int:
    import sys

    from dessin.model.pose import load_pose, scenario_names

    atomic.check_writable(args.json)
    poses = {name: load_pose(name) for name in args.scenarios or scenario_names()}  # a wrong name: before any work
    rows = []
    for objective in args.objectives:
        for name, pose in poses.items():
            print(f"  {name} --objective {objective} ...", file=sys.stderr, flush=True)
            rows.append(measure(name, pose, objective, args.repeats))
    summaries = {o: summarize([r for r in rows if r["objective"] == o]) for o in args.objectives}
    print(table(rows, summaries))
    atomic.write_json(args.json, {"k": K, "target_ratio": TARGET_RATIO, "load_average": os.getloadavg()[0],
                                  "scenarios": rows, "summary": summaries})
    print(f"wrote {args.json}")
    return 0
