"""A non-editable install works from an empty folder: `dessin sim`, `dessin demo`, `dessin run`.

The repository is installed (`pip install REPO`, not editable) into a fresh
virtual environment that sees no repository path: its data files, the
reference doll and the button board's C sources must all come from the
installed package, and the board's library is built into $XDG_CACHE_HOME.
The third-party dependencies are borrowed from the test's own environment
through a .pth file (downloading scipy and moderngl would take minutes);
pip still resolves them against the project's requirements.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _clean_copy(dest: Path) -> Path:
    """The repository's files as a fresh clone has them (no build/ or egg-info left by earlier builds)."""
    files = subprocess.run(["git", "-C", str(REPO), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           capture_output=True, text=True, check=True).stdout.split("\0")
    for name in filter(None, files):
        src, dst = REPO / name, dest / name
        if not src.is_symlink() and not src.is_file():
            continue  # deleted in the work tree
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            dst.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, dst)
    return dest


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = tmp_path_factory.mktemp("install")
    source = _clean_copy(root / "clone")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    Path(purelib, "borrowed_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    pip = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", str(source)],
                         capture_output=True, text=True, timeout=300)
    assert pip.returncode == 0, pip.stderr
    assert "Warning" not in pip.stderr and "deprecated" not in pip.stderr, pip.stderr
    empty = root / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DESSIN_BUTTONBOARD_LIB")}
    env.update(HOME=str(root / "home"), XDG_CACHE_HOME=str(root / "cache"), XDG_DATA_HOME=str(root / "data"),
               XDG_CONFIG_HOME=str(root / "config"))
    return {"root": root, "bin": venv / "bin", "cwd": empty, "env": env}


def _popen(inst, *args):
    return subprocess.Popen([str(inst["bin"] / "dessin"), *args], cwd=inst["cwd"], env=inst["env"], text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_the_install_is_not_the_checkout(installed):
    code = "import dessin, dxlsim.button_board as b; print(dessin.__file__); print(b.FIRMWARE)"
    out = subprocess.run([str(installed["bin"] / "python"), "-c", code], cwd=installed["cwd"], env=installed["env"],
                         capture_output=True, text=True, check=True).stdout.split()
    for path in out:
        assert Path(path).is_relative_to(installed["root"] / "venv"), path
        assert not Path(path).resolve().is_relative_to(REPO) and "clone" not in Path(path).resolve().parts, path


def test_every_data_file_is_installed(installed):
    site = Path(subprocess.run([str(installed["bin"] / "python"), "-c", "import dessin, pathlib; print(pathlib.Path(dessin.__file__).parent.parent)"],
                               cwd=installed["cwd"], env=installed["env"], capture_output=True, text=True, check=True).stdout.strip())
    tracked = subprocess.run(["git", "-C", str(REPO), "ls-files", "host/dessin/data", "sim/dxlsim/data", "firmware/core",
                              "firmware/host", "firmware/Makefile"], capture_output=True, text=True, check=True).stdout.split()
    assert len(tracked) > 30
    for name in tracked:
        package_path = name.removeprefix("host/").removeprefix("sim/")
        if name.startswith("firmware/"):
            package_path = "dxlsim/" + name
        assert (site / package_path).is_file(), package_path


@pytest.mark.slow
def test_sim_run_and_demo_from_an_empty_folder(installed):
    sim = _popen(installed, "sim")
    try:
        ready = json.loads(sim.stdout.readline())
        assert ready["event"] == "ready", ready

        def send(command):
            sim.stdin.write(command + "\n")
            sim.stdin.flush()
            return json.loads(sim.stdout.readline())

        assert send("pose pose3")["event"] == "posed"
        run = _popen(installed, "run", "--once", "--port", ready["port"])
        for line in run.stderr:  # the defaults: the shipped doll, detected floor contacts, the history under XDG
            if "press the button" in line:
                break
        assert send("press")["event"] == "pressed"
        for line in run.stderr:
            if "holding the suggested pose" in line:
                break
        assert send("press")["event"] == "pressed"  # release
        assert run.wait(timeout=60) == 0, run.stderr.read()
    finally:
        sim.communicate("quit\n", timeout=30)
    history = (installed["root"] / "data" / "dessin" / "history.jsonl").read_text().splitlines()
    assert [json.loads(h)["kind"] for h in history] == ["captured", "suggested"]
    # The button board is the installed C core, built in the user's cache.
    assert list((installed["root"] / "cache" / "dessin" / "buttonboard").glob("*/host/libbuttonboard.so"))

    demo = _popen(installed, "demo")
    out, err = demo.communicate(timeout=300)
    assert demo.returncode == 0, err
    report = json.loads((installed["cwd"] / "demo-output" / "report.json").read_text())
    assert report["torque_reduction_pct"] > 10 and max(report["arrival_error_deg"].values()) < 2.0
    assert [Path(p).name for p in report["pictures"]] == ["before.png", "after.png"], out  # rendered with the installed data
