"""The batch throughput benchmark: poses per second on one worker, on all of them, and on a local Ray.

The poses: the shipped scenarios, then each again with one joint turned 5
degrees further per round (:func:`dessin.benchmarks.optimizer.edited`), so no
two are the same. Each run is a whole ``dessin batch`` into an empty folder
(pool start, loading, optimizing, checks, writes, summary), timed by the wall
clock; one-worker and all-worker runs alternate, best of ``rounds`` each, so
both see the same load. The imports and the optimizer's solver builds (one
per contact layout, in :func:`dessin.batch.worker.optimizer`) are done before
the first run, timed apart: every run in one process shares them (forked
workers inherit them), so the runs measure solving, not start-up. Then: a re-run over the finished folder (resume),
and the same poses on a local Ray (its start-up timed apart, since a cluster
is started once for many batches), whose objectives are compared with the
pool's.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from dessin.batch import runner
from dessin.batch.worker import Options, optimizer, preload
from dessin.model.pose import load_pose, scenario_names
from dessin.benchmarks.optimizer import edited


def write_inputs(folder: Path, count: int) -> list[str]:
    """``count`` distinct pose files in ``folder``, the scenarios first."""
    names = scenario_names()
    paths = []
    for i in range(count):
        pose = load_pose(names[i % len(names)])
        for _ in range(i // len(names)):
            pose = edited(pose)
        path = folder / f"{names[i % len(names)]}-{i // len(names)}.json"
        pose.save(path)
        paths.append(str(path))
    return paths


def _build_solvers(inputs: list[str]) -> float:
    """Build the solvers every input needs in this process's batch Optimizer (the forked workers'
    then); returns the seconds it took."""
    t0 = time.perf_counter()
    for path in inputs:
        optimizer().prepare(load_pose(path))
    return time.perf_counter() - t0


def _timed(inputs, folder, workers, **kw) -> tuple[float, runner.Result]:
    t0 = time.perf_counter()
    result = runner.run(inputs, folder, Options(), workers=workers, progress=False, **kw)
    return time.perf_counter() - t0, result


def _rate(n: int, seconds: float, result: runner.Result) -> dict:
    """Wall time and rate; ``task_seconds`` / ``task_cpu_seconds``: the tasks' own wall and CPU
    times added up. Wall above CPU: other work took the cores; CPU above the one-worker run's:
    the workers slow each other down (shared caches, memory)."""
    return {"seconds": seconds, "poses_per_second": n / seconds,
            "task_seconds": sum(r["seconds"] or 0.0 for r in result.rows),
            "task_cpu_seconds": sum(r["cpu_seconds"] or 0.0 for r in result.rows)}


def _max_relative(a: runner.Result, b: runner.Result) -> float:
    """The largest relative difference of the two runs' objectives after, input by input."""
    out = 0.0
    for ra, rb in zip(a.rows, b.rows, strict=True):
        x, y = ra["objective_after"], rb["objective_after"]
        out = max(out, abs(x - y) / max(abs(x), abs(y), 1e-300))
    return out


def run(*, poses: int = 12, workers: int = 2, rounds: int = 2, ray: bool = True, progress=None) -> dict:
    """Run the benchmark; returns the JSON-able results (see :func:`table`)."""
    say = progress or (lambda m: None)
    if ray:
        from dessin.batch.cluster import import_ray

        import_ray()  # before the pool runs: without Ray, say so at once
    preload()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="dessin-bench-batch-") as tmp:
        tmp = Path(tmp)
        (tmp / "in").mkdir()
        inputs = write_inputs(tmp / "in", poses)
        build_s = _build_solvers(inputs)
        one, many = [], []
        for r in range(rounds):
            say(f"round {r + 1}/{rounds}: 1 worker, then {workers}")
            one.append(_timed(inputs, tmp / f"one-{r}", 1))
            many.append(_timed(inputs, tmp / f"many-{r}", workers))
        (t1, one_result), (tn, pool_result) = min(one, key=lambda m: m[0]), min(many, key=lambda m: m[0])
        resume_s, _ = _timed(inputs, tmp / f"many-{many.index((tn, pool_result))}", workers)
        results = {
            "poses": poses,
            "workers": workers,
            "rounds": rounds,
            "cores": os.cpu_count(),
            "load_average_before": list(load_before),
            "solver_build_seconds": build_s,
            "one_worker": _rate(poses, t1, one_result),
            "all_workers": _rate(poses, tn, pool_result),
            "speedup": t1 / tn,
            "scaling_efficiency": t1 / tn / workers,
            "resume_seconds": resume_s,
            "resume_fraction_of_first_run": resume_s / tn,
            "failed": pool_result.failed,
        }
        if ray:
            results["ray"] = _ray(inputs, tmp, workers, rounds, pool_result, say)
    results["load_average_after"] = list(os.getloadavg())
    return results


def _ray(inputs, tmp: Path, workers: int, rounds: int, pool_result: runner.Result, say) -> dict:
    from dessin.batch import cluster

    say(f"local Ray of {workers} CPUs")
    t0 = time.perf_counter()
    with cluster.connected(None, workers):
        start_s = time.perf_counter() - t0
        runs = [_timed(inputs, tmp / f"ray-{r}", workers, ray=True) for r in range(rounds)]
    seconds, result = min(runs, key=lambda m: m[0])
    return {
        "start_seconds": start_s,
        **_rate(len(inputs), seconds, result),
        "first_run_seconds": runs[0][0],
        "max_relative_objective_difference_to_pool": _max_relative(result, pool_result),
        "failed": result.failed,
    }


def table(results: dict) -> str:
    """The results as a table for people."""
    n, w = results["poses"], results["workers"]
    lines = [
        f"dessin batch throughput: {n} poses, fast method, best of {results['rounds']} runs; "
        f"load average before {results['load_average_before'][0]:.2f}, after {results['load_average_after'][0]:.2f}",
        f"{'run':<24}{'seconds':>9}{'poses/s':>9}{'speedup':>9}{'efficiency':>11}{'task s':>9}{'task cpu s':>11}",
    ]
    one = results["one_worker"]
    runs = [("pool, 1 worker", one, 1), (f"pool, {w} workers", results["all_workers"], w)]
    if "ray" in results:
        runs.append((f"local Ray, {w} CPUs", results["ray"], w))
    for name, r, k in runs:
        speedup = r["poses_per_second"] / one["poses_per_second"]
        lines.append(f"{name:<24}{r['seconds']:>9.2f}{r['poses_per_second']:>9.2f}{speedup:>9.2f}{speedup / k:>11.2f}"
                     f"{r['task_seconds']:>9.2f}{r['task_cpu_seconds']:>11.2f}")
    lines.append(f"solver builds before the runs (once per process, inherited by the pool's workers): "
                 f"{results['solver_build_seconds']:.2f} s")
    lines.append(f"re-run over the finished folder: {results['resume_seconds']:.3f} s "
                 f"({100 * results['resume_fraction_of_first_run']:.1f} % of the {w}-worker run)")
    if "ray" in results:
        ray = results["ray"]
        lines.append(f"Ray: start-up {ray['start_seconds']:.2f} s (apart), first batch {ray['first_run_seconds']:.2f} s; "
                     f"objectives vs the pool: max relative difference {ray['max_relative_objective_difference_to_pool']:.1e}")
    return "\n".join(lines)
