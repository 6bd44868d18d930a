"""Benchmark: sync-read rate over the pty and the simulator's CPU use.

    python -m dessin.benchmarks.bus [--servos 26] [--seconds 3] [--json build/bench/dxlsim.json]

The simulator runs in its own process (``python -m dxlsim``), as ``dessin sim``
does; this process is the host, using the real dynamixel-sdk.  Rows:

- GroupSyncRead of address 132, length 4 over the servos and the button board
  (Present Position; the board's Press Count + Button State), Return Delay
  Time 0 (what a host configures) and at the factory 250 (500 us per device);
  also with ``--byte-time`` pacing (10 bits per byte at 1 Mbps, a real wire's floor);
- Fast Sync Read of the servos (the board does not implement it);
- the simulator's CPU: idle over a window (target < 5 % of a core) and while
  serving the reads, from /proc/PID/stat (utime + stime).

Prints a table and writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

TARGET_HZ = 200.0
TARGET_IDLE_CPU = 5.0


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class SimProcess:
    def __init__(self, servos: int, button: bool, rdt: int | None, byte_time: bool):
        cmd = [sys.executable, "-m", "dxlsim", "--servos", str(servos)]
        if button:
            cmd += ["--button", "100"]
        if rdt is not None:
            cmd += ["--rdt", str(rdt)]
        if byte_time:
            cmd += ["--byte-time"]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"dxlsim bench: the simulator did not start ({' '.join(cmd)})")
        self.port = json.loads(line)["port"]

    def close(self) -> None:
        try:
            self.proc.stdin.write("quit\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass
        self.proc.wait(timeout=5)


def _sync_read_rate(port_name: str, ids: list[int], seconds: float, fast: bool = False) -> dict:
    from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, PacketHandler, PortHandler

    port = PortHandler(port_name)
    if not port.openPort():
        raise SystemExit(f"dxlsim bench: cannot open {port_name}")
    ph = PacketHandler(2.0)
    read = GroupSyncRead(port, ph, 132, 4)
    for i in ids:
        read.addParam(i)
    run = read.fastSyncRead if fast else read.txRxPacket
    for _ in range(20):  # warm up
        run()
    ok = fail = 0
    lat = []
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        t = time.perf_counter()
        if run() == COMM_SUCCESS:
            ok += 1
            lat.append(time.perf_counter() - t)
        else:
            fail += 1
    elapsed = time.perf_counter() - t0
    port.closePort()
    lat.sort()
    return {"devices": len(ids), "reads": ok, "failures": fail, "seconds": round(elapsed, 3),
            "hz": round(ok / elapsed, 1),
            "latency_ms_p50": round(1000 * statistics.median(lat), 3) if lat else None,
            "latency_ms_p99": round(1000 * lat[int(0.99 * (len(lat) - 1))], 3) if lat else None}


def _measure(args, *, rdt: int | None, byte_time: bool, fast: bool, button: bool, idle: bool = False) -> dict:
    sim = SimProcess(args.servos, button, rdt, byte_time)
    try:
        ids = list(range(1, args.servos + 1)) + ([100] if button else [])
        row = {}
        if idle:  # a host holds the port open but sends nothing
            from dynamixel_sdk import PortHandler

            port = PortHandler(sim.port)
            port.openPort()
            time.sleep(0.3)
            c0, t0 = _cpu_seconds(sim.proc.pid), time.perf_counter()
            time.sleep(args.idle_seconds)
            c1, t1 = _cpu_seconds(sim.proc.pid), time.perf_counter()
            port.closePort()
            row["idle_cpu_percent"] = round(100 * (c1 - c0) / (t1 - t0), 2)
        c0, t0 = _cpu_seconds(sim.proc.pid), time.perf_counter()
        row.update(_sync_read_rate(sim.port, ids, args.seconds, fast))
        c1, t1 = _cpu_seconds(sim.proc.pid), time.perf_counter()
        row["busy_cpu_percent"] = round(100 * (c1 - c0) / (t1 - t0), 1)
        return row
    finally:
        sim.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dessin.benchmarks.bus", description=__doc__.split("\n\n")[0])
    ap.add_argument("--servos", type=int, default=26)
    ap.add_argument("--seconds", type=float, default=3.0, help="per row")
    ap.add_argument("--idle-seconds", type=float, default=3.0)
    ap.add_argument("--json", default="build/bench/dxlsim.json", help="where to write the results")
    args = ap.parse_args(argv)
    try:
        from dxlsim.bus import make_button_board
        make_button_board(100)
        button = True
    except RuntimeError:  # the C core cannot be built here: servos only
        button = False
    rows = {
        "sync_read_rdt0": _measure(args, rdt=0, byte_time=False, fast=False, button=button, idle=True),
        "sync_read_rdt250": _measure(args, rdt=None, byte_time=False, fast=False, button=button),
        "sync_read_rdt0_byte_time_1M": _measure(args, rdt=0, byte_time=True, fast=False, button=button),
        "fast_sync_read_servos_rdt0": _measure(args, rdt=0, byte_time=False, fast=True, button=False),
    }
    main_row = rows["sync_read_rdt0"]
    result = {
        "benchmark": "dxlsim", "servos": args.servos, "button_board": button, "rows": rows,
        "targets": {"sync_read_hz": TARGET_HZ, "idle_cpu_percent": TARGET_IDLE_CPU},
        "pass": main_row["hz"] >= TARGET_HZ and main_row["idle_cpu_percent"] < TARGET_IDLE_CPU,
        "python": sys.version.split()[0], "cpus": os.cpu_count(),
    }
    print(f"dxlsim benchmark: GroupSyncRead 132/4 over {args.servos} servos"
          f"{' + button board' if button else ' (no button board)'} on a pty, real dynamixel-sdk")
    print(f"{'row':34} {'devices':>7} {'Hz':>8} {'fail':>5} {'p50 ms':>8} {'p99 ms':>8} {'sim CPU %':>9}")
    for name, r in rows.items():
        print(f"{name:34} {r['devices']:7d} {r['hz']:8.1f} {r['failures']:5d} {r['latency_ms_p50'] or 0:8.3f} "
              f"{r['latency_ms_p99'] or 0:8.3f} {r['busy_cpu_percent']:9.1f}")
    print(f"idle simulator CPU: {main_row['idle_cpu_percent']:.2f} % of a core over {args.idle_seconds:g} s "
          f"(target < {TARGET_IDLE_CPU:g} %)")
    print(f"sync read target >= {TARGET_HZ:g} Hz: {'PASS' if result['pass'] else 'FAIL'}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
