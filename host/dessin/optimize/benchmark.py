"""The optimizer benchmark: both methods on the shipped scenarios, side by side in one process.

Per scenario: the paper's CMA-ES and the fast method from the input pose, then
a warm re-optimisation: the input with one joint turned by 5 degrees (the
user's next small edit), started from the fast suggestion. Times are wall
clock (``time.perf_counter``) inside one process, so their ratio compares the
methods on the same machine under the same load.
"""

from __future__ import annotations

import statistics

import numpy as np

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.optimize.methods import optimize, settings_for
from dessin.model.pose import Pose, load_pose, scenario_names

EDIT_JOINT = "shoulder_r"  # the joint the warm re-optimisation turns
EDIT_AXIS = 2  # y: flexion/extension
EDIT_DEG = 5.0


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


def run(scenarios=None, *, contact_model="friction", seed=0, quick=False, progress=None) -> dict:
    """Run the benchmark; returns the JSON-able results (see ``table``)."""
    names = list(scenarios or scenario_names())
    paper_budget = "quick" if quick else "full"
    paper = settings_for("paper", paper_budget)
    results = []
    for name in names:
        pose = load_pose(name)
        rec = {"scenario": name, "title": pose.name}
        if progress:
            progress(f"{name}: paper ...")
        rec["paper"] = _row(pose, optimize(pose, "paper", contact_model, seed, budget=paper_budget))
        if progress:
            progress(f"{name}: fast ...")
        fast = optimize(pose, "fast", contact_model, seed)
        rec["fast"] = _row(pose, fast)
        changed = edited(pose)
        rec["warm"] = _row(changed, optimize(changed, "fast", contact_model, seed, warm_start=fast))
        rec["ratio_paper_over_fast"] = rec["paper"]["seconds"] / rec["fast"]["seconds"]
        rec["cpu_ratio_paper_over_fast"] = rec["paper"]["cpu_seconds"] / max(rec["fast"]["cpu_seconds"], 1e-9)
        rec["fast_not_worse"] = rec["fast"]["objective_after"] <= rec["paper"]["objective_after"]
        results.append(rec)
        if progress:
            progress(table_one(rec))
    fast_s = [r["fast"]["seconds"] for r in results]
    warm_s = [r["warm"]["seconds"] for r in results]
    return {
        "contact_model": contact_model,
        "seed": seed,
        "quick": quick,
        "paper_maxiter": paper.maxiter,
        "warm_edit": {"joint": EDIT_JOINT, "axis": "zxy"[EDIT_AXIS], "degrees": EDIT_DEG},
        "scenarios": results,
        "summary": {
            "fast_median_s": statistics.median(fast_s),
            "warm_median_s": statistics.median(warm_s),
            "warm_max_s": max(warm_s),
            "ratio_min": min(r["ratio_paper_over_fast"] for r in results),
            "ratio_median": statistics.median(r["ratio_paper_over_fast"] for r in results),
            "cpu_ratio_min": min(r.get("cpu_ratio_paper_over_fast", float("nan")) for r in results),
            "fast_median_cpu_s": statistics.median(r["fast"].get("cpu_seconds", float("nan")) for r in results),
            "warm_median_cpu_s": statistics.median(r["warm"].get("cpu_seconds", float("nan")) for r in results),
            "fast_not_worse_everywhere": all(r["fast_not_worse"] for r in results),
        },
    }


HEADER = (
    f"{'method':6s} {'seconds':>9s} {'cpu s':>7s} {'evals':>8s} {'held':>7s} {'T':>10s} {'D':>9s} {'Q':>9s} {'T+D+Q':>10s} "
    f"{'reduction':>9s} {'drift mm':>8s} {'target mm':>9s} {'feet m':>7s} {'feasible':>8s}"
)


def _line(label: str, r: dict) -> str:
    t = r["terms_after"]
    feas = r.get("feasible_after")
    return (
        f"{label:6s} {r['seconds']:9.3f} {r.get('cpu_seconds', float('nan')):7.3f} {r['evaluations']:8d} "
        f"{r.get('fixed_force_evaluations', 0):7d} {t['T']:10.3f} {t['D']:9.3f} {t['Q']:9.3f} "
        f"{r['objective_after']:10.3f} {r['torque_reduction_pct']:9.1f} {1000 * r['contact_drift_m']:8.2f} "
        f"{1000 * r['target_error_m']:9.2f} {r['feet_distance_after_m']:7.3f} {str(feas) if feas is not None else '-':>8s}"
    )


def table_one(rec: dict) -> str:
    p = rec["paper"]
    tb = p["terms_before"]
    lines = [
        f"== {rec['scenario']}: {rec['title']}",
        HEADER,
        f"{'input':6s} {'':9s} {'':7s} {'':8s} {'':7s} {tb['T']:10.3f} {tb['D']:9.3f} {tb['Q']:9.3f} {p['objective_before']:10.3f} "
        f"{'':9s} {'':8s} {'':9s} {p['feet_distance_before_m']:7.3f} {str(p.get('feasible_before', '-')):>8s}",
        _line("paper", p),
        _line("fast", rec["fast"]),
        _line("warm", rec["warm"]) + f"   (input with {EDIT_JOINT} y {EDIT_DEG:+.0f} deg, from the fast result)",
        f"paper/fast time ratio {rec['ratio_paper_over_fast']:.1f}x (CPU "
        f"{rec['paper'].get('cpu_seconds', 0) / max(rec['fast'].get('cpu_seconds', 1), 1e-9):.1f}x); "
        f"fast objective <= paper: {rec['fast_not_worse']}",
    ]
    return "\n".join(lines)


def table(results: dict) -> str:
    """The whole benchmark as text. Columns: wall and CPU seconds; evals: candidates whose
    statics were solved; held: candidates evaluated with the contact forces held (the fast
    method's gradients, dessin.physics.envelope); the terms after; joint-torque reduction; contact
    drift and target error (mm); the distance between the ankles (m); feasibility."""
    s = results["summary"]
    parts = ["objective T+D+Q = effort T + drift D + change Q, lower is better; "
             "reduction = joint-torque reduction in % of the input's T"]
    parts += [table_one(r) for r in results["scenarios"]]
    parts.append(
        f"== summary ({results['contact_model']}, seed {results['seed']}, paper maxiter {results['paper_maxiter']})\n"
        f"fast median {s['fast_median_s']:.3f} s (CPU {s.get('fast_median_cpu_s', float('nan')):.3f} s); "
        f"warm median {s['warm_median_s']:.3f} s (CPU {s.get('warm_median_cpu_s', float('nan')):.3f} s, max {s['warm_max_s']:.3f} s); "
        f"paper/fast ratio min {s['ratio_min']:.1f}x, median {s['ratio_median']:.1f}x; "
        f"fast objective <= paper everywhere: {s['fast_not_worse_everywhere']}"
    )
    return "\n\n".join(parts)
