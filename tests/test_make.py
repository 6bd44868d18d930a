"""The README's two commands set up what each needs: `make demo` the runtime (no test extras, no
test-only system packages), `make test` everything; scripts/setup-system waits for apt's lock
instead of failing when another install holds it."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TEST_ONLY = {"xvfb", "xauth", "gcc-avr", "avr-libc", "binutils-avr", "simavr", "libsimavr-dev", "libcmocka-dev", "clang"}


def _dry_run(target: str, venv: Path) -> str:
    return subprocess.run(["make", "-n", "-C", str(REPO), target, f"VENV={venv}", f"BLENDER_VENV={venv}-blender"],
                          capture_output=True, text=True, check=True).stdout


def test_make_demo_installs_no_test_packages(tmp_path):
    demo = _dry_run("demo", tmp_path / "venv")
    assert "scripts/setup-system demo" in demo and "[test]" not in demo and "bpy" not in demo
    test = _dry_run("test", tmp_path / "venv")
    assert "scripts/setup-system test" in test and "'.[test]'" in test and "bpy" in test


def _apt_calls(tmp_path, which: str) -> list[list[str]]:
    """What setup-system asks apt for on a machine with none of its packages: `dpkg-query` finds
    nothing and `apt-get` only notes its arguments (bin/ first on PATH)."""
    bin_dir, log = tmp_path / "bin", tmp_path / "apt.log"
    bin_dir.mkdir(exist_ok=True)
    (bin_dir / "dpkg-query").write_text("#!/bin/sh\nexit 1\n")
    (bin_dir / "apt-get").write_text(f'#!/bin/sh\necho "$*" >> {log}\n')
    (bin_dir / "sudo").write_text('#!/bin/sh\nexec "$@"\n')
    for f in bin_dir.iterdir():
        f.chmod(0o755)
    log.unlink(missing_ok=True)
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}"}
    subprocess.run([str(REPO / "scripts" / "setup-system"), which], env=env, check=True, capture_output=True)
    return [line.split() for line in log.read_text().splitlines()]


def test_setup_system_waits_for_apts_lock_and_installs_per_target(tmp_path):
    for which in ("demo", "test"):
        calls = _apt_calls(tmp_path, which)
        assert [c[2] for c in calls] == ["update", "install"]
        assert all(c[:2] == ["-o", "DPkg::Lock::Timeout=600"] for c in calls), calls
        packages = {p for p in calls[1] if not p.startswith("-") and p not in ("install", "DPkg::Lock::Timeout=600")}
        if which == "demo":
            assert "libegl1" in packages and not packages & TEST_ONLY, packages
        else:
            assert TEST_ONLY <= packages, TEST_ONLY - packages
