"""The benchmark command: its table and JSON agree, and its figures obey the wire's physics.

The rates themselves depend on the machine; what cannot depend on it: each
rate is reads over seconds, a Return Delay Time of 250 (500 us) costs every
device half a millisecond per read, byte-time pacing at 1 Mbps costs 10 us a
byte, and the pass verdict is the targets applied to the figures.
"""

from __future__ import annotations

import json
import subprocess
import sys

SERVOS = 4
REPLY_BYTES = 15  # a status packet carrying 4 bytes of data


def test_bench_prints_a_table_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    run = subprocess.run([sys.executable, "-m", "dessin.benchmarks.bus", "--servos", str(SERVOS), "--seconds", "0.3",
                          "--idle-seconds", "0.2", "--json", str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    rows = result["rows"]
    assert set(rows) == {"sync_read_rdt0", "sync_read_rdt250", "sync_read_rdt0_byte_time_1M",
                         "fast_sync_read_servos_rdt0"}
    devices = SERVOS + int(result["button_board"])
    assert rows["sync_read_rdt0"]["devices"] == devices and rows["fast_sync_read_servos_rdt0"]["devices"] == SERVOS
    table = run.stdout.splitlines()
    for name, r in rows.items():
        assert r["reads"] > 10 * r["failures"], (name, r)
        # hz is reads / seconds (seconds rounded to 1 ms, hz to 0.1)
        assert abs(r["hz"] * r["seconds"] - r["reads"]) <= r["hz"] * 0.0005 + 0.05 * r["seconds"], (name, r)
        line = next(line for line in table if line.startswith(name + " "))
        assert line.split()[1:4] == [str(r["devices"]), f"{r['hz']:.1f}", str(r["failures"])]
    # Physics of the wire, not the machine's speed:
    assert rows["sync_read_rdt250"]["latency_ms_p50"] >= SERVOS * 0.5  # 500 us of Return Delay per servo (the board has its own)
    assert rows["sync_read_rdt0_byte_time_1M"]["latency_ms_p50"] >= devices * REPLY_BYTES * 0.010
    main = rows["sync_read_rdt0"]
    assert 0 <= main["idle_cpu_percent"] <= 100
    assert result["pass"] == (main["hz"] >= result["targets"]["sync_read_hz"]
                              and main["idle_cpu_percent"] < result["targets"]["idle_cpu_percent"])
    assert ("PASS" if result["pass"] else "FAIL") in run.stdout and f"{main['idle_cpu_percent']:.2f} %" in run.stdout
