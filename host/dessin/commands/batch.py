"""``dessin batch INPUT... -o DIR``: a suggestion for every pose of a library; ``dessin bench-batch``: its throughput.

The optimizer, the pool and Ray are imported when a command runs, not when
the parser is built, so ``dessin --help`` stays quick.
"""

from __future__ import annotations

import sys
from pathlib import Path

from dessin.arguments import positive_int
from dessin.commands.optimize import add_method_arguments
from dessin.errors import UserError


def register(sub) -> None:
    p = sub.add_parser("batch", help="suggest poses for many pose files and BVH frames at once (resumable)")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="pose files, shipped scenario names, BVH files")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder of the results: DIR/<stem>.json, DIR/<stem>-<frame>.json for BVH frames, "
                        "DIR/summary.csv and summary.json (created if missing; finished results are kept)")
    p.add_argument("--workers", type=positive_int, metavar="N", help="worker processes (default: the cores)")
    p.add_argument("--every", type=positive_int, default=1, metavar="N", help="BVH files: frames 0, N, 2N, ... (default 1: all)")
    p.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                   help="run on a Ray cluster at ADDRESS, or on a local one (needs pip install 'dessin[cluster]')")
    add_method_arguments(p)
    p.set_defaults(func=run)

    b = sub.add_parser("bench-batch", help="batch throughput: poses per second on one worker, all, and Ray")
    b.add_argument("--json", metavar="FILE", default="bench-batch.json", help="where to write the results (default bench-batch.json)")
    b.add_argument("--poses", type=positive_int, default=12, metavar="N", help="poses per run (default 12)")
    b.add_argument("--workers", type=positive_int, metavar="N", help="the 'all' run's workers (default: the cores)")
    b.add_argument("--rounds", type=positive_int, default=2, metavar="N", help="runs of each kind, best kept (default 2)")
    b.add_argument("--no-ray", action="store_true", help="skip the Ray runs")
    b.set_defaults(func=bench)


def run(args) -> int:
    from dessin.batch import runner
    from dessin.batch.pool import default_workers
    from dessin.batch.worker import Options

    if args.alternatives > 1 and args.method != "fast":
        raise UserError("--alternatives searches with the fast method from its own starts; leave out --method paper")
    options = Options(method=args.method, contact_model=args.contact_model, seed=args.seed, maxiter=args.maxiter,
                      no_slide=args.no_slide, objective=args.objective, alternatives=args.alternatives)
    folder = Path(args.output)
    result = runner.run(
        args.inputs, folder, options, workers=args.workers or default_workers(), every=args.every,
        ray=args.ray is not None, ray_address=args.ray or None,
    )
    ok = len(result.rows) - result.failed
    print(
        f"batch: {ok} suggestion(s) in {folder} ({result.new} new), {result.failed} failed; "
        f"summary {result.summary_paths[0]}, {result.summary_paths[1].name}",
        file=sys.stderr,
    )
    return 1 if result.failed else 0


def bench(args) -> int:
    from dessin import atomic
    from dessin.benchmarks import batch as throughput
    from dessin.batch.pool import default_workers

    atomic.check_writable(args.json)
    results = throughput.run(
        poses=args.poses, workers=args.workers or default_workers(), rounds=args.rounds, ray=not args.no_ray,
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    print(throughput.table(results), flush=True)
    atomic.write_json(args.json, results)
    return 0
