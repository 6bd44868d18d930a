"""``dessin bench``: the optimizer benchmark (table on stdout, JSON written atomically)."""

from __future__ import annotations

import statistics
import sys
import time

from dessin import atomic
from dessin.benchmarks import optimizer as benchmark
from dessin.errors import UserError
from dessin.optimize.methods import CONTACT_MODELS, QUICK_PAPER_MAXITER
from dessin.optimize.objective import DEFAULT_OBJECTIVE, OBJECTIVES
from dessin.model.pose import load_pose, scenario_names

LIVE_POSE = "pose1"
LIVE_JOINT, LIVE_AXIS = "shoulder_r", 2  # the limb the virtual user swings
LIVE_AMPLITUDE_DEG, LIVE_SPEED_DEG_S = 20.0, 80.0  # a triangle wave: always moving, 2.7 degrees per 1/30 s


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmark both optimizer methods on the shipped scenarios")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="which scenarios (default: all shipped)")
    p.add_argument("--quick", action="store_true", help=f"cap the paper method at {QUICK_PAPER_MAXITER} iterations")
    p.add_argument("--contact-model", choices=CONTACT_MODELS, default="friction")
    p.add_argument("--objective", choices=OBJECTIVES, default=DEFAULT_OBJECTIVE,
                   help="both methods' objective: the paper's T + D + Q with the body's volume (the default) or without it")
    p.add_argument("--seeds", type=int, nargs="+", default=list(benchmark.SEEDS), metavar="N",
                   help="the paper method's seeds (the fast method runs each too: it must not change)")
    p.add_argument("--one-shot", action="store_true", help="also time `dessin optimize pose3` as whole processes, fast and paper")
    p.add_argument("--combine", nargs="+", metavar="JSON",
                   help="instead of running the scenarios, combine the JSON of earlier runs (e.g. split over processes)")
    p.add_argument("--live-seconds", type=float, default=0.0, metavar="S",
                   help="also measure the live view's re-optimization rate for S seconds while the pose changes")
    p.set_defaults(func=run)


def _swung(base, t: float):
    """``base`` with LIVE_JOINT's angle on a triangle wave at time ``t`` (s): never still."""
    import numpy as np

    from dessin.model.body import default_model

    model = default_model()
    j = model.joint_index(LIVE_JOINT)
    lo, hi = model.joint_range[j, LIVE_AXIS]
    amp = np.deg2rad(LIVE_AMPLITUDE_DEG)
    phase = (np.deg2rad(LIVE_SPEED_DEG_S) * t) % (4 * amp)
    offset = phase - amp if phase < 2 * amp else 3 * amp - phase
    joints = base.joints.copy()
    joints[j, LIVE_AXIS] = np.clip(joints[j, LIVE_AXIS] + offset, lo, hi)
    return base.with_angles(joints=joints)


def live_rate(seconds: float) -> dict:
    """Re-optimizations per second of the live view's suggester (its solver process, warm
    starts) while one arm swings without pause, the pose submitted at 60 Hz as the window does."""
    from dessin.view.live_suggestion import LiveSuggester

    base = load_pose(LIVE_POSE)
    sug = LiveSuggester()
    try:
        sug.submit(base)
        sug.wait_idle(120)  # the solver process started, its solver built
        first = sug.snapshot().solves
        times, showed_input = [], []
        t0 = time.perf_counter()
        last = None
        while time.perf_counter() - t0 < seconds:
            sug.submit(_swung(base, time.perf_counter() - t0))
            snap = sug.snapshot()
            if snap.solves != last and snap.seconds is not None:
                times.append(snap.seconds)
                showed_input.append(bool(snap.suggestion.report.get("kept_input")))
                last = snap.solves
            time.sleep(1 / 60)
        elapsed = time.perf_counter() - t0
        solves = sug.snapshot().solves - first
    finally:
        sug.close()
    # a step that ends above its input shows the input, not a suggestion (live_suggestion.py)
    return {"pose": LIVE_POSE, "seconds": elapsed, "solves": solves, "solves_per_s": solves / elapsed,
            "solve_median_s": statistics.median(times) if times else float("nan"),
            "showed_input_share": sum(showed_input) / len(showed_input) if showed_input else float("nan")}


def _read(path: str) -> dict:
    import json

    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError) as e:
        raise UserError(f"cannot read a benchmark result: {getattr(e, 'strerror', None) or e}", where=path) from None
    if not isinstance(doc, dict) or "scenarios" not in doc:
        raise UserError("not a `dessin bench --json` result (no 'scenarios')", where=path)
    return doc


def run(args) -> int:
    if args.json:
        atomic.check_writable(args.json)
    known = scenario_names()
    for name in args.scenarios or []:
        if name not in known:
            raise UserError(f"unknown scenario {name!r}; scenarios: {', '.join(known)}", where="--scenarios")
    if args.combine:
        results = benchmark.combine([_read(path) for path in args.combine])
    else:
        results = benchmark.run(
            args.scenarios, contact_model=args.contact_model, seeds=tuple(args.seeds), quick=args.quick,
            objective=args.objective,
            progress=lambda m: print(m, file=sys.stderr, flush=True) if not m.startswith("==") else None,
        )
    if args.one_shot:
        print("one-shot processes ...", file=sys.stderr, flush=True)
        results["one_shot"] = benchmark.one_shot(paper_maxiter=QUICK_PAPER_MAXITER if results["quick"] else None)
    if args.live_seconds > 0:
        print("live view ...", file=sys.stderr, flush=True)
        results["live"] = live_rate(args.live_seconds)
    print(benchmark.table(results), flush=True)
    if args.json:
        try:
            atomic.write_json(args.json, results)
        except OSError as e:
            raise UserError(f"cannot write: {e.strerror or e}", where=args.json) from None
    return 0
