"""What a person gets wrong on the command line: one line naming the file,
field or device and what to do, exit code 2, no traceback, nothing written,
and the check made before any long work (optimizing, benchmarking, the doll).
Ctrl-C of the bus simulator: exit 130, no traceback."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from dessin import atomic
from dessin.cli import main


def _fails(capsys, *argv) -> str:
    """Run ``dessin ARGV``; it must exit 2 with one line on stderr and nothing on stdout."""
    try:
        code = main(list(argv))
    except SystemExit as e:  # argparse
        code = e.code
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == ""
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def test_written_files_get_the_usual_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        atomic.write_json(tmp_path / "new.json", {"a": 1})
        (tmp_path / "kept.json").write_text("{}")
        os.chmod(tmp_path / "kept.json", 0o640)
        atomic.write_json(tmp_path / "kept.json", {"a": 2})
    finally:
        os.umask(old)
    assert (tmp_path / "new.json").stat().st_mode & 0o777 == 0o644  # mkstemp alone gives 0600
    assert (tmp_path / "kept.json").stat().st_mode & 0o777 == 0o640
    assert json.loads((tmp_path / "kept.json").read_text()) == {"a": 2}


def _cpu_seconds() -> float:
    import resource

    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


@pytest.mark.parametrize(
    "argv",
    [
        ["optimize", "pose4", "-o", "{missing}/out.json"],
        ["optimize", "pose4", "-o", "{missing}/out.json", "--method", "paper"],
        ["render", "pose4", "-o", "{missing}/out.png"],
        ["export", "bvh", "pose4", "-o", "{missing}/out.bvh"],
        ["export", "glb", "pose4", "-o", "{missing}/out.glb"],
        ["export", "urdf", "-o", "{missing}/out.urdf"],
        ["bench", "--quick", "--json", "{missing}/bench.json"],
        ["bench-doll", "--json", "{missing}/bench-doll.json"],
        ["read", "--port", "/dev/ttyNOPE", "-o", "{missing}/pose.json"],
        # the same rule for every output (docs/DESIGN.md, Conventions): a history file, a folder, a screenshot
        ["run", "--once", "--port", "/dev/ttyNOPE", "--history", "{missing}/history.jsonl"],
        ["demo", "--out", "{missing}/demo"],
        ["view", "pose4", "--frames", "1", "--screenshot", "{missing}/shot.png"],
        ["import", "bvh", "{bvh}", "-o", "{missing}/pose.json"],
        ["import", "bvh", "{bvh}", "--every", "1", "-o", "{missing}/single.json"],
        ["bench-startup", "--json", "{missing}/startup.json"],
        ["bench-alternatives", "--json", "{missing}/alternatives.json"],
        ["render", "--gallery", "{missing}/pictures"],
    ],
)
def test_an_output_in_a_missing_folder_fails_at_once(tmp_path, capsys, argv):
    missing = tmp_path / "no" / "such"
    bvh = tmp_path / "in.bvh"
    if "{bvh}" in argv:
        assert main(["export", "bvh", "pose4", "-o", str(bvh)]) == 0
    cpu = _cpu_seconds()
    err = _fails(capsys, *[a.format(missing=missing, bvh=bvh) for a in argv])
    assert f"no folder {missing}" in err
    # Before the optimizer / benchmark / bus: the CPU this process (and any child it waited for)
    # spent, which other work on the machine does not inflate as it does the wall clock.
    assert _cpu_seconds() - cpu < 2.0
    assert not (tmp_path / "no").exists()  # no folders made for a mistyped path


def test_an_output_that_is_a_folder(tmp_path, capsys):
    err = _fails(capsys, "optimize", "pose4", "-o", str(tmp_path))
    assert str(tmp_path) in err and "folder" in err


def test_render_bench_json_in_a_missing_folder(tmp_path, capsys):
    from dessin.benchmarks import render as render_bench

    assert render_bench.main(["--json", str(tmp_path / "no" / "rb.json"), "--no-window"]) == 2
    err = capsys.readouterr().err
    assert "no folder" in err and len(err.strip().splitlines()) == 1


def test_an_empty_pose_file(tmp_path, capsys):
    path = tmp_path / "empty.json"
    path.write_text("{}")
    for argv in (["optimize", str(path), "-o", str(tmp_path / "o.json")], ["render", str(path), "-o", str(tmp_path / "o.png")]):
        err = _fails(capsys, *argv)
        assert f"{path}: not a dessin.pose/1 pose file" in err
    assert not (tmp_path / "o.json").exists() and not (tmp_path / "o.png").exists()


def test_optimize_needs_a_contact(tmp_path, capsys):
    path = tmp_path / "floating.json"
    path.write_text(json.dumps({"format": "dessin.pose/1", "joints": {}}))
    err = _fails(capsys, "optimize", str(path), "-o", str(tmp_path / "o.json"))
    assert "field 'contacts'" in err and "foot_l" in err
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["render", "pose4", "-o", "x.png", "--camera", "nope"], "--camera"),
        (["optimize"], "POSE"),
        (["nope"], "nope"),
    ],
)
def test_usage_mistakes_are_one_line(capsys, argv, words):
    err = _fails(capsys, *argv)
    assert words in err and "--help" in err


@pytest.fixture()
def silent_pty():
    """A serial device nobody answers on."""
    master, slave = os.openpty()
    yield os.ttyname(slave)
    os.close(slave)
    os.close(master)


def test_scan_on_a_silent_bus_names_the_port(capsys, silent_pty):
    err = _fails(capsys, "scan", "--port", silent_pty, "--max-id", "3")
    assert err.startswith(f"dessin: error: {silent_pty}: nothing answers") and "cables" in err


def test_a_port_that_is_not_a_serial_device(tmp_path, capsys):
    err = _fails(capsys, "scan", "--port", str(tmp_path))
    assert f"{tmp_path}: cannot open" in err and "U2D2" in err


def test_an_unwritable_history_fails_before_the_doll(tmp_path, capsys):
    # The history check comes before the port is opened: the doll never moves.
    err = _fails(capsys, "run", "--once", "--port", "/dev/ttyNOPE", "--history", str(tmp_path))
    assert f"{tmp_path}: cannot write the history" in err and "--history" in err


def test_ctrl_c_stops_the_bus_simulator_without_a_traceback():
    p = subprocess.Popen(
        [sys.executable, "-m", "dxlsim", "--servos", "2"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert json.loads(p.stdout.readline())["event"] == "ready"
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=10)
    p.stdin.close()
    assert p.returncode == 130
    assert "Traceback" not in err and "interrupted" in err


def test_view_without_a_display_is_one_line():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "dessin", "view", "pose4", "--frames", "2"],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "dessin: error: cannot open a window: no display (run under xvfb-run, or use 'dessin render' for pictures)"
    ]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_kill_or_a_closed_terminal_turns_the_doll_off(tmp_path, sig):
    """Like Ctrl-C: the doll holding a suggestion goes limp, exit 128 + the signal, one line."""
    env = {**os.environ, "XDG_DATA_HOME": str(tmp_path)}
    dessin = [sys.executable, "-m", "dessin"]
    sim = subprocess.Popen(dessin + ["sim"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)

    def send(command):
        sim.stdin.write(command + "\n")
        sim.stdin.flush()
        return json.loads(sim.stdout.readline())

    try:
        port = json.loads(sim.stdout.readline())["port"]
        send("pose pose3")
        run = subprocess.Popen(dessin + ["run", "--port", port, "--scene", "pose3"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, env=env)
        assert "press the button" in run.stderr.readline()
        send("press")
        assert "holding the suggested pose" in run.stderr.readline()
        assert all(s.get("torque") for s in send("state")["servos"] if s["id"] != 100)
        run.send_signal(sig)
        assert run.wait(timeout=30) == 128 + sig
        assert run.stderr.read().strip() == f"dessin: stopped by {signal.Signals(sig).name}"
        assert not any(s.get("torque") for s in send("state")["servos"])
    finally:
        sim.stdin.close()
        sim.wait(timeout=10)


@pytest.mark.parametrize("command", [["optimize", "{f}", "-o", "{o}"], ["import", "bvh", "{f}", "-o", "{o}"], ["run", "--doll", "{f}"]])
def test_unreadable_inputs_say_why_in_words(tmp_path, capsys, command):
    binary = tmp_path / "binary"
    binary.write_bytes(bytes(range(128, 256)))
    for f, why in ((binary, "not a text file (UTF-8)"), (tmp_path, "it is a folder")):
        err = _fails(capsys, *[a.format(f=f, o=tmp_path / "o.json") for a in command])
        assert f"{f}: cannot read: {why}" in err and "Errno" not in err and "codec" not in err


def test_each_command_module_registers_the_commands_the_cli_maps_to_it():
    # A run of one command registers only its module (dessin.cli.COMMANDS): a wrong map would
    # make a command unknown when given first.
    import argparse
    import importlib

    from dessin.cli import COMMANDS, module_path

    for module, commands in COMMANDS.items():
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module_path(module)).register(sub)
        assert tuple(sub.choices) == commands, module


def test_a_command_given_first_imports_only_its_module():
    code = ("import sys; from dessin.cli import main; main(['scenarios']); "
            "print(sorted(m for m in sys.modules if m.startswith('dessin.commands.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "['dessin.commands.scenarios']"
