"""``dessin bench``: the optimizer benchmark (table on stdout, JSON written atomically)."""

from __future__ import annotations

import sys

from dessin import atomic
from dessin.optimize import benchmark
from dessin.errors import UserError
from dessin.optimize.methods import CONTACT_MODELS, QUICK_PAPER_MAXITER
from dessin.model.pose import scenario_names


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmark both optimizer methods on the shipped scenarios")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="which scenarios (default: all shipped)")
    p.add_argument("--quick", action="store_true", help=f"cap the paper method at {QUICK_PAPER_MAXITER} iterations")
    p.add_argument("--contact-model", choices=CONTACT_MODELS, default="friction")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args) -> int:
    if args.json:
        atomic.check_writable(args.json)
    known = scenario_names()
    for name in args.scenarios or []:
        if name not in known:
            raise UserError(f"unknown scenario {name!r}; scenarios: {', '.join(known)}", where="--scenarios")
    results = benchmark.run(
        args.scenarios, contact_model=args.contact_model, seed=args.seed, quick=args.quick,
        progress=lambda m: print(m, file=sys.stderr, flush=True) if not m.startswith("==") else None,
    )
    print(benchmark.table(results), flush=True)
    if args.json:
        try:
            atomic.write_json(args.json, results)
        except OSError as e:
            raise UserError(f"cannot write: {e.strerror or e}", where=args.json) from None
    return 0
