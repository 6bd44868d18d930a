"""``dessin bench-startup``: how long ``dessin --help`` takes next to ``import numpy``.

Both run as fresh interpreters, alternately, so a busy machine slows both
alike; the medians and their ratio are printed as a table and written as
JSON. Target: ``dessin --help`` at most 2x ``python -c "import numpy"``.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

from dessin import atomic
from dessin.arguments import positive_int

TARGET_RATIO = 2.0
CASES = {
    "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
    "dessin --help": [sys.executable, "-m", "dessin", "--help"],
}


def register(sub) -> None:
    p = sub.add_parser("bench-startup", help="benchmark start-up: `dessin --help` against `import numpy`")
    p.add_argument("--runs", type=positive_int, default=15, help="runs of each (default 15)")
    p.add_argument("--json", default="bench-startup.json", metavar="FILE", help="where to write the numbers (default bench-startup.json)")
    p.set_defaults(func=run)


def _seconds(argv: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t


def measure(runs: int) -> dict:
    """Median wall time of each case over ``runs`` alternating runs (after one warm-up each)."""
    times = {name: [] for name in CASES}
    for argv in CASES.values():
        _seconds(argv)  # warm the file cache
    for _ in range(runs):
        for name, argv in CASES.items():
            times[name].append(_seconds(argv))
    medians = {name: statistics.median(t) for name, t in times.items()}
    numpy_s, help_s = medians.values()
    return {
        "runs": runs,
        "median_s": medians,
        "ratio": help_s / numpy_s,
        "target_ratio": TARGET_RATIO,
        "met": help_s / numpy_s <= TARGET_RATIO,
        "load_average": os.getloadavg()[0],
    }


def run(args) -> int:
    atomic.check_writable(args.json)
    result = measure(args.runs)
    print(f"{'command':<28} {'median ms':>10}")
    for name, s in result["median_s"].items():
        print(f"{name:<28} {1000 * s:10.1f}")
    verdict = "met" if result["met"] else "NOT met"
    print(f"ratio {result['ratio']:.2f} (target <= {TARGET_RATIO:g}: {verdict}); "
          f"{result['runs']} runs each, load average {result['load_average']:.1f}")
    atomic.write_json(args.json, result)
    return 0
