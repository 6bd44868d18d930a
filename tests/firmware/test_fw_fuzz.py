"""The button board's parser and instruction handler under fuzzing, built by the firmware's own
Makefile into a folder of the test's: libFuzzer (clang, coverage-guided, ASan and UBSan) for 10^6
inputs from a fixed seed, and the random-stream driver, whose seeds each give their own run."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"


def _make(build: Path, *targets: str, **variables) -> subprocess.CompletedProcess:
    assignments = [f"B={build}", *(f"{k}={v}" for k, v in variables.items())]
    return subprocess.run(["make", "-s", "-C", str(FIRMWARE), *assignments, *targets],
                          capture_output=True, text=True, timeout=1800)


@pytest.mark.slow
def test_libfuzzer_runs_a_million_inputs_through_the_parser(tmp_path):
    run = _make(tmp_path, "libfuzzer", LIBFUZZER_RUNS=1_000_000)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert re.search(r"^Done 1000000 runs", run.stderr, re.M), run.stderr[-3000:]
    assert int(re.search(r"stat::new_units_added:\s+(\d+)", run.stderr)[1]) > 100  # it found its way in


def test_the_random_driver_gives_each_seed_its_own_run(tmp_path):
    driver = tmp_path / "host" / "fuzz_parser"
    built = _make(tmp_path, str(driver))
    assert built.returncode == 0, built.stderr
    runs = {seed: subprocess.run([str(driver), "300", str(seed)], capture_output=True, text=True, check=True).stdout
            for seed in (1, 2, 3, 4)}
    assert len(set(runs.values())) == 4, runs  # seed | 1 made 2 and 3 (and 4 and 5) one run
