"""The real glfw window under Xvfb (xvfb-run): frames, keys, screenshots, the live suggestion."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dessin.view import png

from .conftest import figure_mask

XVFB = shutil.which("xvfb-run")
pytestmark = pytest.mark.skipif(XVFB is None, reason="xvfb-run is not installed (scripts/setup-system installs it)")
HERE = Path(__file__).parent
DESSIN = Path(sys.executable).with_name("dessin")


def xvfb(*cmd, timeout=240):
    return subprocess.run(
        [XVFB, "-a", "-s", "-screen 0 1280x800x24", *map(str, cmd)], capture_output=True, text=True, timeout=timeout
    )


def test_view_command_draws_frames_and_saves_a_screenshot(tmp_path):
    shot = tmp_path / "shot.png"
    r = xvfb(DESSIN, "view", "pose1", "--no-suggest", "--frames", "8", "--screenshot", shot, "--size", "480x320")
    assert r.returncode == 0, r.stderr
    assert "8 frames in" in r.stderr
    img = png.decode(shot.read_bytes())
    assert img.shape == (320, 480, 3)
    assert figure_mask(img).mean() > 0.01


def test_a_scripted_session_suggests_while_frames_flow(tmp_path):
    r = xvfb(sys.executable, HERE / "window_script.py", tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["error"] is None
    assert out["solves"] >= 2, "a suggestion came in the background, and another on O"
    assert out["busy_frames"] >= 3, "frames kept coming while the optimizer worked"
    assert out["sent"] == 1, "S handed the suggestion to the send hook"
    shots = out["shots"]
    assert "final.png" in shots and len(shots) == 2, "P saved a screenshot, and the last frame was saved"
    with_ghost = png.decode((tmp_path / [s for s in shots if s != "final.png"][0]).read_bytes())
    without = png.decode((tmp_path / "final.png").read_bytes())
    for img in (with_ghost, without):
        assert figure_mask(img).mean() > 0.01


def test_view_without_a_display_is_one_clear_error(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    r = subprocess.run([DESSIN, "view", "pose1", "--no-suggest", "--frames", "1"], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("dessin: error:")
    assert "xvfb-run" in r.stderr


def test_view_of_a_port_defaults_to_the_reference_doll():
    from dessin.doll.simulated import SimDoll

    with SimDoll() as sim:
        r = xvfb(DESSIN, "view", "--port", sim.port, "--no-suggest", "--frames", "3", "--size", "320x240")
    assert r.returncode == 0, r.stderr
    assert "3 frames in" in r.stderr


def test_the_a_key_steps_to_the_second_alternative_and_back():
    r = xvfb(sys.executable, HERE / "alternatives_script.py", timeout=400)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["error"] is None
    first, second = (np.array(a) for a in out["alternatives"])
    assert out["objectives"] == sorted(out["objectives"])
    assert np.rad2deg(np.abs(first - second)).max() >= 15.0, "two distinct minima of pose2"
    drawn = {k: np.array(v) for k, v in out["drawn"].items()}
    assert np.allclose(drawn["second"], second) and np.allclose(drawn["back"], first)
    assert out["titles"]["live"] == "finding alternatives..." or out["titles"]["live"] is None
    assert out["titles"]["second"].startswith("alternative 2 of 2, objective ")
    assert out["titles"]["back"].startswith("alternative 1 of 2, objective ")
    assert len(out["sent"]) == 1 and np.allclose(out["sent"][0], second), "S sent the alternative shown"
