"""The live link's benchmark: the doll to the Blender armature, and what serving adds to a solve.

    python -m dessin.benchmarks.live [--json FILE] [--changes N] [--solves N] [--blender-python PATH]

Prints a table and (with ``--json``) writes the numbers atomically. Both
against a real ``dessin serve --sim`` process:

- follow: the hand swings the simulated doll's left arm out or in (``ticks
  ID TICKS`` on the serve process's stdin, timed from just before it is
  written: a little more than the doll's own change) and real Blender (the bpy wheel, running the
  add-on's own timer function, data/blender/follow.py) sees its
  armature's left hand move: the time between the two on the machine's
  monotonic clock; target median <= 50 ms;
- solve: the same pose optimized (the fast method, cold, as `dessin
  optimize`) in this process and through the server's ``suggest`` (request
  to reply), alternating, side by side; target: serving adds <= 5 ms to the
  median.

The load average is recorded: on a shared machine the times scale with the
CPU left over.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

TARGET_FOLLOW_MS = 50.0
TARGET_SERVE_OVERHEAD_MS = 5.0
ARM_DEG = (20.0, 60.0)  # the hand swings the left arm out to these (the shoulder's x servo)
# Between changes: the simulator's gravity follows a change on a thread of the serve process (its
# statics take up to a second on a loaded machine), which would delay the next command's reading.
SETTLE_S = 1.0


def _arm_moves() -> list[str]:
    """``ID TICKS`` for the shoulder_l x servo of the reference doll at each of ARM_DEG."""
    from dessin.doll.description import load_doll

    servo = next(s for s in load_doll().servos if s.joint == "shoulder_l" and s.axis == "x")
    return [f"{servo.id} {round(servo.zero_ticks + servo.direction * deg * 4096 / 360)}" for deg in ARM_DEG]


def _blender_python(given: str | None) -> str:
    from dessin.errors import UserError

    repo = Path(__file__).resolve().parents[3]
    path = given or os.environ.get("DESSIN_BLENDER_PYTHON") or str(repo / ".venv-blender" / "bin" / "python")
    if not Path(path).exists():
        raise UserError(f"{path}: no Blender (bpy) environment; run `make setup-test` or give --blender-python")
    return path


class _Serve:
    def __init__(self):
        self.p = subprocess.Popen([sys.executable, "-m", "dessin", "serve", "--sim", "--address", "127.0.0.1:0"],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.address = json.loads(self.p.stdout.readline())["address"]

    def control(self, command: str) -> dict:
        self.p.stdin.write(command + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> None:
        self.control("quit")
        self.p.wait(timeout=30)


def _lines(stream) -> queue.Queue:
    q: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [q.put(line) for line in stream], daemon=True).start()
    return q


def _wait(q: queue.Queue, prefix: str, timeout: float = 120.0) -> str:
    end = time.monotonic() + timeout
    while True:
        line = q.get(timeout=max(0.01, end - time.monotonic()))
        if line.startswith(prefix):
            return line


def follow(serve: _Serve, blender_python: str, changes: int) -> list[float]:
    from dessin.live.addon import addon_zip
    from importlib import resources

    with tempfile.TemporaryDirectory() as tmp:
        zip_path = Path(tmp) / "dessin_blender.zip"
        zip_path.write_bytes(addon_zip())
        script = resources.files("dessin").joinpath("data/blender/follow.py")
        env = dict(os.environ, BLENDER_USER_RESOURCES=tmp, BLENDER_USER_SCRIPTS=str(Path(tmp) / "scripts"))
        p = subprocess.Popen([blender_python, str(script), str(zip_path), serve.address], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True, env=env)
        out = _lines(p.stdout)
        try:
            _wait(out, "READY")
            ms = []
            for k in range(changes + 1):
                time.sleep(SETTLE_S)
                t0 = time.monotonic()  # the hand turns one servo: ticks set as the command is read
                serve.control(f"ticks {_arm_moves()[k % 2]}")
                moved = float(_wait(out, "MOVED", 30.0).split()[1])
                if k:  # the first change also waits for Blender's first frames
                    ms.append((moved - t0) * 1000.0)
        finally:
            p.stdin.close()
            p.wait(timeout=30)
    return ms


def solves(serve: _Serve, n: int) -> tuple[list[float], list[float]]:
    from dessin.live.client import Client
    from dessin.model.pose import pose_from_dict
    from dessin.optimize.methods import Optimizer

    host, port = serve.address.rsplit(":", 1)
    serve.control("pose pose6")
    time.sleep(0.3)
    direct, served = [], []
    with Client(host, int(port)) as c:
        pose = pose_from_dict(c.request("pose")["pose"])
        optimizer = Optimizer()  # one for the run, as the serve process keeps one
        optimizer.suggest(pose)  # both processes build their solver first
        c.request("suggest")
        for _ in range(n):
            t = time.perf_counter()
            optimizer.suggest(pose)
            direct.append((time.perf_counter() - t) * 1000.0)
            t = time.perf_counter()
            c.request("suggest")
            served.append((time.perf_counter() - t) * 1000.0)
    return direct, served


def _row(name: str, ms: list[float]) -> dict:
    return {"name": name, "min_ms": min(ms), "median_ms": statistics.median(ms), "max_ms": max(ms), "n": len(ms)}


def run(changes: int, n_solves: int, blender_python: str) -> dict:
    serve = _Serve()
    try:
        follow_ms = follow(serve, blender_python, changes)
        direct, served = solves(serve, n_solves)
    finally:
        serve.close()
    overhead = statistics.median(served) - statistics.median(direct)
    return {
        "load_average": os.getloadavg(),
        "rows": [_row("doll pose change -> Blender armature moved", follow_ms),
                 _row("solve in this process (fast, cold)", direct),
                 _row("the same solve through dessin serve (suggest)", served)],
        "follow_median_ms": statistics.median(follow_ms),
        "follow_meets_target": statistics.median(follow_ms) <= TARGET_FOLLOW_MS,
        "serve_overhead_ms": overhead,
        "serve_meets_target": overhead <= TARGET_SERVE_OVERHEAD_MS,
        "targets": {"follow_median_ms": TARGET_FOLLOW_MS, "serve_overhead_ms": TARGET_SERVE_OVERHEAD_MS},
    }


def table(result: dict) -> str:
    lines = [f"{'':<48} {'min':>8} {'median':>8} {'max':>8} {'n':>4}"]
    for r in result["rows"]:
        lines.append(f"{r['name']:<48} {r['min_ms']:8.1f} {r['median_ms']:8.1f} {r['max_ms']:8.1f} {r['n']:4d}")
    lines.append(f"follow median {result['follow_median_ms']:.1f} ms (target <= {TARGET_FOLLOW_MS:g}): "
                 f"{'met' if result['follow_meets_target'] else 'NOT met'}")
    lines.append(f"serving adds {result['serve_overhead_ms']:+.1f} ms to the median solve (target <= "
                 f"{TARGET_SERVE_OVERHEAD_MS:g}): {'met' if result['serve_meets_target'] else 'NOT met'}")
    lines.append("load average {:.2f} {:.2f} {:.2f}".format(*result["load_average"]))
    return "\n".join(lines)


def main(argv=None) -> int:
    from dessin import atomic
    from dessin.errors import UserError

    ap = argparse.ArgumentParser(prog="python -m dessin.benchmarks.live", description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    ap.add_argument("--changes", type=int, default=20, help="doll pose changes timed (default 20)")
    ap.add_argument("--solves", type=int, default=15, help="solves each way (default 15)")
    ap.add_argument("--blender-python", metavar="PATH", help="the bpy interpreter (default .venv-blender/bin/python)")
    args = ap.parse_args(argv)
    try:
        if args.json:
            atomic.check_writable(args.json)
        result = run(args.changes, args.solves, _blender_python(args.blender_python))
    except UserError as e:
        print(f"live benchmark: error: {e}", file=sys.stderr)
        return 2
    print(table(result))
    if args.json:
        atomic.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
