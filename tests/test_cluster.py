"""``dessin batch --ray``: a local Ray stays on this machine (its servers listen on the loopback
only, its sockets and logs in a folder only its user can enter), SIGTERM ends it like any other
command (exit 143, one line, its folder gone), and an address that does not answer is one error
line, exit 2, with no output folder left behind. A real local Ray, in a real ``dessin`` process."""

from __future__ import annotations

import ipaddress
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from dessin.benchmarks.batch import write_inputs

pytest.importorskip("ray")
DESSIN = [sys.executable, "-m", "dessin"]
LISTEN = "0A"  # the TCP state in /proc/net/tcp*


def _descendants(root: int) -> set[int]:
    parents = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                parents[int(d)] = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
    found, grown = {root}, True
    while grown:
        more = {p for p, parent in parents.items() if parent in found} - found
        found |= more
        grown = bool(more)
    return found


def _socket_inodes(pids: set[int]) -> set[str]:
    inodes = set()
    for pid in pids:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    return inodes


def _listening(inodes: set[str]) -> list[ipaddress.IPv4Address | ipaddress.IPv6Address]:
    """The local addresses of the listening TCP sockets among ``inodes``."""
    addresses = []
    for table, width in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        for line in open(table).read().splitlines()[1:]:
            fields = line.split()
            if fields[3] == LISTEN and fields[9] in inodes:
                raw = bytes.fromhex(fields[1].split(":")[0])
                words = b"".join(raw[i:i + 4][::-1] for i in range(0, width, 4))  # each 32-bit word host-endian
                addresses.append(ipaddress.ip_address(words))
    return addresses


def _loopback(address) -> bool:
    mapped = getattr(address, "ipv4_mapped", None)
    return (mapped or address).is_loopback


@pytest.fixture
def inputs(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    # Work for far longer than the look at Ray's sockets takes on a loaded machine: the SIGTERM must
    # land mid-batch (with 40 poses a loaded run finished before the signal was sent)
    return [str(p) for p in write_inputs(folder, 400)]


@pytest.fixture
def temp():
    """A short TMPDIR: Ray's socket paths must fit in 107 bytes."""
    folder = tempfile.mkdtemp(prefix="dt", dir="/tmp")
    yield Path(folder)
    shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.slow
def test_a_local_ray_stays_here_and_sigterm_ends_it_in_one_line(inputs, tmp_path, temp):
    proc = subprocess.Popen([*DESSIN, "batch", *inputs, "-o", str(tmp_path / "out"), "--workers", "1", "--ray"],
                            env={**os.environ, "TMPDIR": str(temp)}, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 180  # a guard against a hang, not a measurement
        while not list((tmp_path / "out").glob("*.json")) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert proc.poll() is None, proc.stderr.read()
        addresses = _listening(_socket_inodes(_descendants(proc.pid)))
        sockets = list(temp.glob("dessin-ray-*/ray/session_latest/sockets"))
        private = list(temp.glob("dessin-ray-*"))
        modes = [stat.S_IMODE(p.stat().st_mode) for p in private]
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=120)
    finally:
        proc.kill()
    assert addresses, "Ray's servers were not found"
    assert [a for a in addresses if not _loopback(a)] == []
    assert len(sockets) == 1 and len(private) == 1
    assert modes == [0o700]  # the way to Ray's sockets and logs
    assert (code, proc.stderr.read().strip().splitlines()) == (143, ["dessin: stopped by SIGTERM"])
    assert not private[0].exists()


@pytest.mark.parametrize("token", [None, "0" * 64])
def test_an_address_that_does_not_answer_is_one_line_with_a_token_too(tmp_path, token):
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    if token:
        env["RAY_AUTH_TOKEN"] = token  # with a token, Ray itself retried for minutes
    out = tmp_path / "out"
    proc = subprocess.run([*DESSIN, "batch", "pose1", "-o", str(out), "--ray", "127.0.0.1:1"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "dessin: error: --ray 127.0.0.1:1: nothing answers at 127.0.0.1:1 (Connection refused); start Ray there "
        "(`ray start --head`) or give the address of its head node"]
    assert not out.exists()
