"""`dessin serve` as a real process for the live tests, and the Blender (bpy) interpreter beside it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DESSIN = [sys.executable, "-m", "dessin"]


def env(tmp_path) -> dict:
    e = dict(os.environ)
    e["XDG_DATA_HOME"] = str(tmp_path / "data")
    e["XDG_CONFIG_HOME"] = str(tmp_path / "config")  # the reference doll, not a developer's
    return e


class Serve:
    """``dessin serve ARGS``: the serving line read; with --sim, ``control`` speaks to its stdin."""

    def __init__(self, tmp_path, *args):
        self.p = subprocess.Popen(DESSIN + ["serve", *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=env(tmp_path))
        line = self.p.stdout.readline()
        if not line:
            raise AssertionError(f"dessin serve ended: {self.p.stderr.read()}")
        self.ready = json.loads(line)
        assert self.ready["event"] == "serving", self.ready
        self.address = self.ready["address"]
        host, port = self.address.rsplit(":", 1)
        self.host, self.port = host, int(port)

    def control(self, command: str) -> dict:
        self.p.stdin.write(command + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> str:
        """Ctrl-C, as a user stops it; returns stderr."""
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
        try:
            _, err = self.p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.p.kill()
            _, err = self.p.communicate()
        return err


def blender_python() -> str:
    """The bpy wheel's interpreter that `make test`'s set-up makes (.venv-blender), or DESSIN_BLENDER_PYTHON."""
    path = os.environ.get("DESSIN_BLENDER_PYTHON") or str(REPO / ".venv-blender" / "bin" / "python")
    if not Path(path).exists():
        pytest.fail(f"{path}: no Blender (bpy) environment; run `make setup-test` (it makes .venv-blender with bpy 5.0; `make test` runs it)")
    return path


class Blender:
    """A Blender (bpy) process running tests/live/blender_script.py: one JSON command a line in,
    one ``RESULT {...}`` line out (Blender prints its own lines too)."""

    def __init__(self, tmp_path):
        e = env(tmp_path)
        e["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender")  # the add-on installs here, not in ~
        e["BLENDER_USER_SCRIPTS"] = str(tmp_path / "blender" / "scripts")
        self.p = subprocess.Popen([blender_python(), str(Path(__file__).with_name("blender_script.py"))],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=e)
        self.log: list[str] = []

    def __call__(self, cmd: str, **args) -> dict:
        self.p.stdin.write(json.dumps({"cmd": cmd, **args}) + "\n")
        self.p.stdin.flush()
        while True:
            line = self.p.stdout.readline()
            if not line:
                raise AssertionError(f"Blender ended during {cmd}: {''.join(self.log[-30:])}")
            if line.startswith("RESULT "):
                out = json.loads(line[len("RESULT "):])
                if "exception" in out:
                    raise AssertionError(f"Blender, {cmd}: {out['exception']}")
                return out
            self.log.append(line)

    def close(self) -> None:
        try:
            self.p.stdin.close()
            self.p.wait(timeout=30)
        except (subprocess.TimeoutExpired, BrokenPipeError):
            self.p.kill()
