"""The optimizer benchmark: both methods on the shipped scenarios, side by side in one process.

Per scenario:
- ``paper``: the paper's CMA-ES from the input pose, once per seed (default
  five seeds); its lowest objective is the bar the fast method must reach;
- ``fast``: the NLP from the input pose, once per seed (it must give the same
  pose for every seed), its solver built beforehand (``build_s``: that build,
  once per process and layout; a one-shot process pays it, see :func:`one_shot`);
- ``warm``: the input with one joint turned by 5 degrees (the user's next
  small edit), warm-started from the fast suggestion (primal and dual);
- ``universal``: the same solve in the one graph that holds every candidate
  contact point (the layout not chosen, for the record);
- the physical checks of the fast suggestion (:func:`dessin.optimize.suggestion.physical_checks`).

Times are wall clock (``time.perf_counter``) inside one process, so their
ratio compares the methods on the same machine under the same load. Each
program (the shipped one and each variant) has its own
:class:`~dessin.optimize.methods.Optimizer` for the whole run, as a process
that suggests many poses keeps one.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import Pose, load_pose, scenario_names
from dessin.optimize.methods import Optimizer, settings_for
from dessin.optimize.nlp import ProgramSettings
from dessin.optimize.suggestion import physical_checks, physically_ok

EDIT_JOINT = "shoulder_r"  # the joint the warm re-optimisation turns
EDIT_AXIS = 2  # y: flexion/extension
EDIT_DEG = 5.0
SEEDS = (0, 1, 2, 3, 4)
TARGETS = {"fast_median_s": 0.060, "fast_worst_s": 0.150, "ratio_min": 400.0, "warm_median_s": 0.015,
           "one_shot_ratio": 50.0}


def edited(pose: Pose, model=None) -> Pose:
    """The input with EDIT_JOINT's flexion changed by 5 degrees (towards the middle of its range)."""
    model = model or default_model()
    j = model.joint_index(EDIT_JOINT)
    lo, hi = model.joint_range[j, EDIT_AXIS]
    joints = pose.joints.copy()
    step = np.deg2rad(EDIT_DEG)
    joints[j, EDIT_AXIS] += step if joints[j, EDIT_AXIS] + step <= hi else -step
    joints[j, EDIT_AXIS] = np.clip(joints[j, EDIT_AXIS], lo, hi)
    return pose.with_angles(joints=joints)


def feet_distance(pose: Pose, model=None) -> float:
    """Distance (m) between the two ankle centres: the stance width."""
    model = model or default_model()
    f = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    return float(np.linalg.norm(f.origin[0, model.body_index("foot_l")] - f.origin[0, model.body_index("foot_r")]))


def _row(pose: Pose, out: Pose) -> dict:
    r = dict(out.report)
    r["feet_distance_before_m"] = feet_distance(pose)
    r["feet_distance_after_m"] = feet_distance(out)
    return r


# The NLP's choices that `dessin bench` measures beside the shipped ones: record key ->
# (label, the program).
VARIANTS = {
    "universal": ("universal layout", ProgramSettings(universal_layout=True)),
    "not_lifted": ("not lifted", ProgramSettings(lifted=False)),
}


def _variant(optimizer: Optimizer, pose: Pose, contact_model: str, objective: str) -> dict:
    """The fast method with another program (``optimizer``'s), side by side with the shipped
    one: the build, the cold solve and the warm re-solve after the edit."""
    t = time.perf_counter()
    optimizer.prepare(pose, contact_model, objective=objective)
    build = time.perf_counter() - t
    cold = optimizer.suggest(pose, "fast", contact_model, objective=objective).pose
    warm = optimizer.suggest(edited(pose), "fast", contact_model, warm_start=cold, objective=objective).pose
    return {"seconds": cold.report["seconds"], "iterations": cold.report["iterations"], "build_s": build,
            "objective": cold.report["objective_after"], "warm_seconds": warm.report["seconds"],
            "warm_iterations": warm.report["iterations"], "warm_objective": warm.report["objective_after"]}


def run(scenarios=None, *, contact_model="friction", seeds=SEEDS, quick=False, progress=None,
        objective: str | None = None) -> dict:
    """Run the benchmark, both methods on ``objective`` (None: the default); returns the JSON-able
    results (see ``table``)."""
    names = list(scenarios or scenario_names())
    paper_budget = "quick" if quick else "full"
    paper = settings_for("paper", paper_budget)
    say = progress or (lambda m: None)
    shipped = Optimizer()
    variants = {key: Optimizer(program) for key, (_, program) in VARIANTS.items()}
    results = []
    for name in names:
        pose = load_pose(name)
        rec = {"scenario": name, "title": pose.name}
        say(f"{name}: paper, seeds {', '.join(map(str, seeds))} ...")
        rec["paper"] = [_row(pose, shipped.suggest(pose, "paper", contact_model, s, budget=paper_budget,
                                                   objective=objective).pose) for s in seeds]
        say(f"{name}: fast ...")
        t = time.perf_counter()
        shipped.prepare(pose, contact_model, objective=objective)
        build = time.perf_counter() - t
        runs = [shipped.suggest(pose, "fast", contact_model, s, objective=objective).pose for s in seeds]
        fast = runs[0]
        rec["fast"] = _row(pose, fast)
        rec["fast"]["build_s"] = build
        rec["fast_seconds"] = [r.report["seconds"] for r in runs]
        rec["fast_objectives"] = [r.report["objective_after"] for r in runs]
        rec["fast_identical_for_seeds"] = all(
            np.array_equal(r.joints, fast.joints) and np.array_equal(r.root_position, fast.root_position) for r in runs)
        changed = edited(pose)
        rec["warm"] = _row(changed, shipped.suggest(changed, "fast", contact_model, warm_start=fast, objective=objective).pose)
        if contact_model == "friction":
            for key, optimizer in variants.items():
                rec[key] = _variant(optimizer, pose, contact_model, objective)
            from dessin.optimize.methods import make_problem

            rec["physical"] = physical_checks(make_problem(pose, default_model(), contact_model, objective=objective), fast)
            rec["physical_ok"] = physically_ok(rec["physical"])
        paper_s = statistics.median(p["seconds"] for p in rec["paper"])
        fast_s = statistics.median(rec["fast_seconds"])
        rec["ratio_paper_over_fast"] = paper_s / fast_s
        rec["paper_lowest"] = min(p["objective_after"] for p in rec["paper"])
        rec["fast_at_or_below_lowest"] = fast.report["objective_after"] <= rec["paper_lowest"]
        results.append(rec)
        say(table_one(rec))
    return {
        "contact_model": contact_model,
        "objective": fast.report["objective"],
        "seeds": list(seeds),
        "quick": quick,
        "paper_maxiter": paper.maxiter,
        "load_average": list(os.getloadavg()),
        "warm_edit": {"joint": EDIT_JOINT, "axis": "zxy"[EDIT_AXIS], "degrees": EDIT_DEG},
        "scenarios": results,
        "summary": summarize(results),
    }


def summarize(results: list[dict]) -> dict:
    """The summary over scenario records (each measured side by side in its own process)."""
    fast_s = [statistics.median(r["fast_seconds"]) for r in results]
    warm_s = [r["warm"]["seconds"] for r in results]
    summary = {
        "fast_median_s": statistics.median(fast_s),
        "fast_worst_s": max(fast_s),
        "warm_median_s": statistics.median(warm_s),
        "warm_max_s": max(warm_s),
        "ratio_min": min(r["ratio_paper_over_fast"] for r in results),
        "ratio_median": statistics.median(r["ratio_paper_over_fast"] for r in results),
        "fast_at_or_below_lowest_everywhere": all(r["fast_at_or_below_lowest"] for r in results),
        "fast_identical_for_seeds_everywhere": all(r["fast_identical_for_seeds"] for r in results),
        "physical_ok_everywhere": all(r.get("physical_ok", True) for r in results),
        "build_median_s": statistics.median(r["fast"]["build_s"] for r in results),
    }
    for key in VARIANTS:
        rows = [r[key] for r in results if key in r]
        if len(rows) == len(results):
            summary[f"{key}_median_s"] = statistics.median(v["seconds"] for v in rows)
            summary[f"{key}_worst_s"] = max(v["seconds"] for v in rows)
            summary[f"{key}_build_s"] = max(v["build_s"] for v in rows)
            if all("warm_seconds" in v for v in rows):  # runs before the warm column: none
                summary[f"{key}_warm_median_s"] = statistics.median(v["warm_seconds"] for v in rows)
    return summary


def combine(parts: list[dict]) -> dict:
    """Results of several runs (e.g. scenarios split over processes, to share a loaded
    machine's cores) as one: their scenarios in order, the summary over all of them."""
    first = parts[0]
    for p in parts[1:]:
        for key in ("contact_model", "seeds", "quick", "paper_maxiter"):
            if p[key] != first[key]:
                raise ValueError(f"cannot combine runs with different {key}: {first[key]!r} and {p[key]!r}")
    scenarios = [r for p in parts for r in p["scenarios"]]
    return {**{k: first[k] for k in ("contact_model", "seeds", "quick", "paper_maxiter", "warm_edit")},
            "load_average": [run for p in parts for run in _runs(p["load_average"])], "combined_runs": len(parts),
            "scenarios": scenarios, "summary": summarize(scenarios)}


def one_shot(scenario: str = "pose3", *, repeats: int = 3, paper_maxiter: int | None = None) -> dict:
    """``dessin optimize SCENARIO -o OUT.json`` timed as whole processes (start, imports,
    build, solve, write): the fast method ``repeats`` times (median), then ``--method paper`` once."""
    def timed(*extra) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "dessin", "optimize", scenario, "-o", str(Path(tmp) / "out.json"), *extra],
                           check=True, capture_output=True)
            return time.perf_counter() - t

    fast = [timed() for _ in range(repeats)]
    paper = timed("--method", "paper", *(["--maxiter", str(paper_maxiter)] if paper_maxiter else []))
    return {"scenario": scenario, "fast_s": fast, "fast_median_s": statistics.median(fast), "paper_s": paper,
            "ratio": paper / statistics.median(fast), "paper_maxiter": paper_maxiter}


HEADER = (
    f"{'method':9s} {'seconds':>9s} {'iter':>5s} {'T':>10s} {'D':>9s} {'Q':>9s} {'T+D+Q':>10s} "
    f"{'torque-%':>8s} {'drift mm':>8s} {'target mm':>9s} {'feet m':>7s} {'feasible':>8s}"
)


def _line(label: str, r: dict) -> str:
    t = r["terms_after"]
    feas = r.get("feasible_after")
    it = r.get("iterations", 0)
    return (
        f"{label:9s} {r['seconds']:9.3f} {it:5d} {t['T']:10.3f} {t['D']:9.3f} {t['Q']:9.3f} "
        f"{r['objective_after']:10.3f} {r['torque_reduction_pct']:8.1f} {1000 * r['contact_drift_m']:8.2f} "
        f"{1000 * r['target_error_m']:9.2f} {r['feet_distance_after_m']:7.3f} {str(feas) if feas is not None else '-':>8s}"
    )


def table_one(rec: dict) -> str:
    p0 = rec["paper"][0]
    tb = p0["terms_before"]
    lines = [
        f"== {rec['scenario']}: {rec['title']}",
        HEADER,
        f"{'input':9s} {'':9s} {'':5s} {tb['T']:10.3f} {tb['D']:9.3f} {tb['Q']:9.3f} {p0['objective_before']:10.3f} "
        f"{'':8s} {'':8s} {'':9s} {p0['feet_distance_before_m']:7.3f} {str(p0.get('feasible_before', '-')):>8s}",
    ]
    lines += [_line(f"paper s{p['seed']}", p) for p in rec["paper"]]
    f = rec["fast"]
    lines.append(_line("fast", f) + f"   {f.get('nlp_status', '')}; seconds over seeds "
                 + " ".join(f"{s * 1000:.0f}" for s in rec["fast_seconds"]) + f" ms; build {f['build_s']:.2f} s")
    lines.append(_line("warm", rec["warm"]) + f"   (input with {EDIT_JOINT} y {EDIT_DEG:+.0f} deg, from the fast result)")
    for key, (label, _) in VARIANTS.items():
        if key in rec:
            u = rec[key]
            warm = (f"; warm {u['warm_seconds']:.3f} s, {u['warm_iterations']} iterations, objective "
                    f"{u['warm_objective']:.3f}" if "warm_seconds" in u else "")
            lines.append(f"{label}: {u['seconds']:.3f} s, {u['iterations']} iterations, objective {u['objective']:.3f} "
                         f"(build {u['build_s']:.2f} s){warm}")
    if "physical" in rec:
        c = rec["physical"]
        lines.append(f"physical checks: drift {1000 * c['drift_m']:.2f} mm, pull {c['pull_n']:.2g} N, cone excess "
                     f"{c['cone_excess_n']:.2g} N, residual {c['residual_force_n']:.2g} N / {c['residual_moment_nm']:.2g} N m: "
                     f"{'ok' if rec['physical_ok'] else 'FAILED'}")
    lines.append(
        f"paper/fast time ratio {rec['ratio_paper_over_fast']:.0f}x (medians); fast {f['objective_after']:.3f} <= lowest paper "
        f"{rec['paper_lowest']:.3f}: {rec['fast_at_or_below_lowest']}; same pose for seeds {rec['fast_identical_for_seeds']}"
    )
    return "\n".join(lines)


def _runs(load) -> list:
    """A run's load averages as a list of runs' (a combined run holds several)."""
    return load if load and isinstance(load[0], list) else [load]


def _loads(load) -> str:
    return "; ".join(" ".join(f"{v:.2f}" for v in run) for run in _runs(load))


def _verdict(value: float, target: float, *, at_least: bool = False) -> str:
    ok = value >= target if at_least else value <= target
    return "met" if ok else "NOT met"


def _ratio_verdict(value: float, target: float, paper_maxiter: int | None) -> str:
    """A paper/fast ratio target is the full budget's: --quick caps the paper method, so its ratio cannot reach it."""
    if paper_maxiter is not None:
        return (f"paper capped at {paper_maxiter} CMA-ES iterations by --quick: the >= {target:.0f}x "
                "target is for the full budget, not judged here")
    return f"target >= {target:.0f}: {_verdict(value, target, at_least=True)}"


def table(results: dict) -> str:
    """The whole benchmark as text. Columns: wall seconds; IPOPT iterations (fast) or
    CMA-ES generations (paper); the terms after; joint-torque reduction; contact drift and
    target error (mm); the distance between the ankles (m); feasibility."""
    s = results["summary"]
    parts = [table_one(r) for r in results["scenarios"]]
    lines = [
        f"== summary ({results['contact_model']}, seeds {results['seeds']}, paper maxiter {results['paper_maxiter']}, "
        f"load average at the end {_loads(results['load_average'])})",
        f"fast solve median {s['fast_median_s'] * 1000:.0f} ms (target <= {TARGETS['fast_median_s'] * 1000:.0f}: "
        f"{_verdict(s['fast_median_s'], TARGETS['fast_median_s'])}), worst {s['fast_worst_s'] * 1000:.0f} ms "
        f"(target <= {TARGETS['fast_worst_s'] * 1000:.0f}: {_verdict(s['fast_worst_s'], TARGETS['fast_worst_s'])}); "
        f"build once per layout, median {s['build_median_s']:.2f} s",
        f"paper/fast ratio min {s['ratio_min']:.0f}x ("
        f"{_ratio_verdict(s['ratio_min'], TARGETS['ratio_min'], results['paper_maxiter'] if results['quick'] else None)}), "
        f"median {s['ratio_median']:.0f}x",
        f"warm re-solve after {EDIT_DEG:.0f} degrees: median {s['warm_median_s'] * 1000:.1f} ms (target <= "
        f"{TARGETS['warm_median_s'] * 1000:.0f}: {_verdict(s['warm_median_s'], TARGETS['warm_median_s'])}), max {s['warm_max_s'] * 1000:.1f} ms",
        f"fast objective at or below the lowest paper seed everywhere: {s['fast_at_or_below_lowest_everywhere']}; "
        f"same pose for every seed: {s['fast_identical_for_seeds_everywhere']}; physical checks: {s['physical_ok_everywhere']}",
    ]
    for key, (label, _) in VARIANTS.items():
        if f"{key}_median_s" in s:
            warm = s.get(f"{key}_warm_median_s")
            lines.append(f"{label} (not chosen, same IPOPT options): solve median {s[f'{key}_median_s'] * 1000:.0f} ms, "
                         f"worst {s[f'{key}_worst_s'] * 1000:.0f} ms, build {s[f'{key}_build_s']:.2f} s"
                         + (f"; warm re-solve median {warm * 1000:.1f} ms" if warm is not None else ""))
    if "one_shot" in results:
        o = results["one_shot"]
        lines.append(f"one-shot `dessin optimize {o['scenario']} -o out.json` as a process: fast {o['fast_median_s']:.2f} s, "
                     f"paper {o['paper_s']:.1f} s: {o['ratio']:.0f}x "
                     f"({_ratio_verdict(o['ratio'], TARGETS['one_shot_ratio'], o.get('paper_maxiter'))})")
    if "live" in results:
        v = results["live"]
        lines.append(f"live view: {v['solves_per_s']:.1f} re-optimizations per second while the pose changes "
                     f"(target >= 30: {_verdict(v['solves_per_s'], 30, at_least=True)}), solve median {v['solve_median_s'] * 1000:.0f} ms"
                     + (f", {v['showed_input_share'] * 100:.0f} % of them showing the input (a step cut short above it)"
                        if "showed_input_share" in v else ""))
    parts.append("\n".join(lines))
    return "\n\n".join(parts)
