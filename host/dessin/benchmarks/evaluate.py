#!/usr/bin/env python3
"""Micro-benchmark of Problem.evaluate (statics + objective): a table on stdout, JSON to a file.

    .venv/bin/python -m dessin.benchmarks.evaluate [POSE ...] [-o bench_evaluate.json]

POSE: pose files or shipped scenario names (default: every shipped
scenario). For each pose and contact model: one candidate at a time (the
paper method's use), a batch of 64 finite-difference-like candidates
(spread 1e-6 rad) and a batch of 64 CMA-ES-like candidates (spread 0.05
rad). Times are CPU milliseconds per call of this process (best of three),
with BLAS limited to one thread as the optimizer runs it.
"""

from __future__ import annotations

import argparse
import contextlib
import platform
from pathlib import Path

from dessin import atomic
from dessin.optimize.objective import Problem, benchmark_evaluate
from dessin.model.pose import load_pose, scenario_names
from dessin.physics.statics import CONTACT_MODELS


def _one_blas_thread():
    """Small matrices: one BLAS thread (threadpoolctl, the optimizer's dependency, when installed)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("poses", nargs="*")
    ap.add_argument("-o", "--output", default="bench_evaluate.json")
    ap.add_argument("--force-solver", choices=("hybrid", "batched"), default="batched",
                    help="the friction model's NNLS path (pose option force_solver)")
    args = ap.parse_args()
    poses = args.poses or scenario_names()
    rows = []
    print(f"{'pose':10s} {'model':9s} {'points':>6s} {'B=1 ms':>8s} {'B=64 fd ms':>11s} {'B=64 cma ms':>12s}")
    with _one_blas_thread():
        for name in poses:
            for model in CONTACT_MODELS:
                pose = load_pose(name)
                pose.options = {**pose.options, "force_solver": args.force_solver}
                problem = Problem(pose, contact_model=model)
                one = benchmark_evaluate(problem, (1,), repeats=20)[0]
                fd = benchmark_evaluate(problem, (64,), repeats=5, sigma=1e-6)[0]
                cma = benchmark_evaluate(problem, (64,), repeats=5, sigma=0.05)[0]
                k = problem.constraints.n_points if model == "friction" else problem.constraints.n_contacts
                label = Path(name).stem
                row = {"pose": label, "contact_model": model, "force_solver": args.force_solver, "force_points": k, "b1": one, "b64_fd": fd, "b64_cma": cma}
                rows.append(row)
                print(
                    f"{label[:10]:10s} {model:9s} {k:6d} {one['cpu_seconds_per_call'] * 1e3:8.2f} "
                    f"{fd['cpu_seconds_per_call'] * 1e3:11.2f} {cma['cpu_seconds_per_call'] * 1e3:12.2f}"
                )
    atomic.write_json(args.output, {"machine": platform.platform(), "processor": platform.processor(), "rows": rows})


if __name__ == "__main__":
    main()
