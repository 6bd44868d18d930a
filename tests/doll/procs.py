"""Helpers: `dessin sim` and `dessin run` as real processes with the pty between them, the
simulated doll in-process with a link to it, and the history a run leaves."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
from contextlib import contextmanager

from dessin.doll.bus import open_doll_bus
from dessin.doll.description import load_doll
from dessin.doll.link import DollLink
from dessin.doll.drive_settings import configure
from dessin.model.pose import load_pose
from dessin.doll.simulated import SimDoll

DESSIN = [sys.executable, "-m", "dessin"]


def env(tmp_path) -> dict:
    e = dict(os.environ)
    e["XDG_DATA_HOME"] = str(tmp_path / "data")
    e["XDG_CONFIG_HOME"] = str(tmp_path / "config")  # no calibrated doll of the user's: the reference
    return e


class Lines:
    """A stream read line by line on a thread, so a test can wait for a line with a timeout."""

    def __init__(self, stream):
        self.q: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream):
        for line in stream:
            self.q.put(line)
        self.q.put(None)

    def wait_for(self, text: str, timeout: float = 60.0) -> str:
        end = time.monotonic() + timeout
        while True:
            try:
                line = self.q.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"timed out waiting for {text!r}; saw: {''.join(self.seen)[-2000:]}") from None
            if line is None:
                raise AssertionError(f"stream ended before {text!r}; saw: {''.join(self.seen)[-2000:]}")
            self.seen.append(line)
            if text in line:
                return line

    def rest(self, timeout: float = 5.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.q.get(timeout=0.1)
            except queue.Empty:
                continue
            if line is None:
                break
            self.seen.append(line)
        return "".join(self.seen)


class Sim:
    """`dessin sim` as a process: send a command, get its JSON reply."""

    def __init__(self, tmp_path, *args):
        self.p = subprocess.Popen(DESSIN + ["sim", *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=env(tmp_path))
        self.ready = json.loads(self.p.stdout.readline())
        assert self.ready["event"] == "ready", self.ready
        self.port = self.ready["port"]

    def send(self, command: str) -> dict:
        self.p.stdin.write(command + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self):
        try:
            self.send("quit")
        except (BrokenPipeError, ValueError):
            pass
        try:
            self.p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.p.kill()


def run_process(tmp_path, *args) -> tuple[subprocess.Popen, Lines, Lines]:
    p = subprocess.Popen(DESSIN + list(args), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env(tmp_path))
    return p, Lines(p.stdout), Lines(p.stderr)


def history_path(tmp_path):
    """Where `dessin run` (XDG_DATA_HOME under tmp_path) keeps its history; its folder made, as
    the default location's is, so a test may write the history itself."""
    path = tmp_path / "data" / "dessin" / "history.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def read_history(tmp_path) -> list[dict]:
    path = history_path(tmp_path)
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines()]  # every line parses: intact


@contextmanager
def connected(scenario: str, doll=None):
    """A simulated doll (in-process) bent into ``scenario``, and a configured link to it, torque off."""
    doll = doll or load_doll()
    with SimDoll(doll) as sim:
        sim.pose(load_pose(scenario).joints)
        bus = open_doll_bus(sim.port, doll)
        link = DollLink(bus, doll)
        try:
            link.torque(False)
            configure(link)
            yield sim, link
        finally:
            link.torque_off_best_effort()
            bus.close()
