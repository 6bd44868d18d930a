"""``dessin batch``: every input gets a suggestion file, a re-run does only what is missing,
failures are reported without stopping the rest, Ctrl-C stops the workers and loses
nothing, and a local Ray gives the pool's results. Real worker processes and a real
local Ray (2 CPUs, no dashboard, logs in a temporary folder, shut down after)."""

from __future__ import annotations

import csv
import fcntl
import json
import os
import pty
import re
import signal
import struct
import subprocess
import sys
import termios
import time

import numpy as np
import pytest

from dessin.batch import runner
from dessin.benchmarks.batch import write_inputs
from dessin.batch.worker import Options
from dessin.cli import main
from dessin.model.pose import load_pose

from mocap_writer import Convention, write
from waiting import HANG_GUARD_S, wait_for

DESSIN = [sys.executable, "-m", "dessin"]


def _outputs(folder) -> dict[str, dict]:
    return {p.name: json.loads(p.read_text()) for p in sorted(folder.glob("*.json")) if not p.name.startswith("summary")}


def _group(pgid: int) -> list[int]:
    """Processes of a process group (the command and its workers)."""
    members = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid:
                members.append(int(d))
    return members


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for its parent to collect it has ended)."""
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.fixture(scope="module")
def twelve(tmp_path_factory):
    """Twelve distinct pose files: the six scenarios, then each with a shoulder turned 5 degrees."""
    return write_inputs(tmp_path_factory.mktemp("inputs"), 12)


@pytest.fixture(scope="module")
def pool_run(twelve, tmp_path_factory):
    """``dessin batch`` over the twelve on two workers, in a fresh folder."""
    out = tmp_path_factory.mktemp("pool") / "out"
    code = main(["batch", *twelve, "-o", str(out), "--workers", "2"])
    return code, out


def test_twelve_poses_on_two_workers_give_twelve_suggestions(pool_run, twelve):
    code, out = pool_run
    assert code == 0
    outputs = _outputs(out)
    assert sorted(outputs) == sorted(os.path.basename(p) for p in twelve)
    for name, doc in outputs.items():
        report = doc["report"]
        assert report["objective_after"] < report["objective_before"], name
        assert report["batch"]["blas_threads"] == 1, name  # one BLAS thread per worker ...
        assert 0 < report["batch"]["cpu_seconds"] <= 1.1 * report["batch"]["seconds"] + 0.05, name  # ... and no more
        source = load_pose(report["batch"]["input"])
        assert doc["contacts"] == source.to_dict()["contacts"]  # the input's scene, kept
    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["output"] for r in rows] == [os.path.basename(p) for p in twelve]
    by_name = {r["output"]: r for r in rows}
    for name, doc in outputs.items():
        assert float(by_name[name]["objective_after"]) == pytest.approx(doc["report"]["objective_after"], rel=1e-12)
        assert by_name[name]["feasible"] == str(doc["report"]["feasibility"]["feasible"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["totals"] == {"inputs": 12, "ok": 12, "failed": 0, "resumed": 0,
                                 "feasible": sum(d["report"]["feasibility"]["feasible"] for d in outputs.values())}


def test_a_rerun_does_only_what_is_missing(pool_run, twelve):
    _, out = pool_run
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    (out / os.path.basename(twelve[3])).unlink()
    (out / os.path.basename(twelve[7])).write_text("{half a file")  # not a finished result: done again
    result = runner.run(twelve, out, Options(), workers=2, progress=False)
    assert result.submitted == 2 and result.failed == 0
    after = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    redone = {os.path.basename(twelve[3]), os.path.basename(twelve[7]), "summary.csv", "summary.json"}
    assert {n for n in after if after[n] != before.get(n)} == redone
    assert [r["resumed"] for r in result.rows] == [i not in (3, 7) for i in range(12)]


def test_a_rerun_with_other_options_does_everything_again(tmp_path):
    first = runner.run(["pose5", "pose6"], tmp_path, Options(), workers=2, progress=False)
    again = runner.run(["pose5", "pose6"], tmp_path, Options(seed=1), workers=2, progress=False)
    assert (first.submitted, again.submitted) == (2, 2)
    assert [r["resumed"] for r in again.rows] == [False, False]
    assert all(d["report"]["seed"] == 1 for d in _outputs(tmp_path).values())


def test_failing_inputs_are_reported_and_the_rest_done(tmp_path, capsys):
    frames = [load_pose(name) for name in ("pose3", "pose5", "pose3")]
    (tmp_path / "walk.bvh").write_text(write(frames, Convention("mixamo", "ZYX", "cm", "Y", "T")))  # a mocap tool's file
    (tmp_path / "broken.bvh").write_text("HIERARCHY\nROOT pelvis\n")
    (tmp_path / "floating.json").write_text(json.dumps({"format": "dessin.pose/1", "root": {"position": [0, 0, 1]}}))
    inputs = ["pose5", str(tmp_path / "missing.json"), str(tmp_path / "walk.bvh"), str(tmp_path / "broken.bvh"),
              str(tmp_path / "floating.json")]
    code = main(["batch", *inputs, "-o", str(tmp_path / "out"), "--workers", "2", "--every", "2"])
    err = capsys.readouterr().err
    assert code == 1
    failed = [line for line in err.splitlines() if line.startswith("dessin: failed:")]
    assert len(failed) == 3, err
    for name, why in (("missing.json", "no such file"), ("broken.bvh", "ends early"), ("floating.json", "no contacts")):
        assert any(name in line and why in line for line in failed), (name, err)
    assert "Traceback" not in err
    assert sorted(_outputs(tmp_path / "out")) == ["pose5.json", "walk-0.json", "walk-2.json"]
    rows = json.loads((tmp_path / "out" / "summary.json").read_text())["rows"]
    assert [(r["input"].rsplit("/", 1)[-1], r["frame"], r["status"]) for r in rows] == [
        ("pose5", None, "ok"), ("missing.json", None, "failed"), ("walk.bvh", 0, "ok"), ("walk.bvh", 2, "ok"),
        ("broken.bvh", None, "failed"), ("floating.json", None, "failed"),
    ]
    # frames 0 and 2 are the same pose: the same suggestion
    walk = _outputs(tmp_path / "out")
    assert walk["walk-0.json"]["report"]["objective_after"] == walk["walk-2.json"]["report"]["objective_after"]


def test_two_inputs_for_one_output_are_refused(tmp_path, capsys):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        load_pose("pose1").save(tmp_path / d / "pose.json")
    code = main(["batch", str(tmp_path / "a" / "pose.json"), str(tmp_path / "b" / "pose.json"), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "pose.json" in err and "rename" in err
    assert not list((tmp_path / "out").glob("*"))


def test_ctrl_c_stops_the_workers_and_loses_nothing(twelve, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([*DESSIN, "batch", *twelve, "-o", str(out), "--workers", "2"],
                            start_new_session=True, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not _outputs(out) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    members = _group(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C does: the whole group
    assert proc.wait(timeout=30) == 130
    assert proc.stderr.read() == "dessin: interrupted\n"
    assert len(members) == 3  # the command and its two workers ...
    wait_for(lambda: not [m for m in members if _alive(m)], "the command and its workers gone")  # ... all gone
    kept = _outputs(out)
    assert 1 <= len(kept) < 12
    assert all("report" in doc for doc in kept.values())  # whole files only
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    result = runner.run(twelve, out, Options(), workers=2, progress=False)
    assert result.submitted == 12 - len(kept) and result.failed == 0 and len(_outputs(out)) == 12


def test_progress_bar_shows_rate_and_eta(tmp_path):
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal 100 wide
    proc = subprocess.Popen([*DESSIN, "batch", "pose5", "pose6", "-o", str(tmp_path / "out"), "--workers", "2"],
                            stderr=follower, stdout=subprocess.DEVNULL)
    os.close(follower)
    seen = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the command closed its end
            break
        if not chunk:
            break
        seen += chunk
    assert proc.wait(timeout=60) == 0
    text = seen.decode()
    assert re.search(r"2/2 \[\d\d:\d\d<\d\d:\d\d, +[\d.]+ ?s?/?pose", text), text  # elapsed<ETA, rate


def test_ray_gives_the_pool_objectives(pool_run, twelve, tmp_path, monkeypatch):
    pytest.importorskip("ray")
    _, pool_out = pool_run
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    chosen = twelve[:3]
    code = main(["batch", *chosen, "-o", str(tmp_path / "ray"), "--workers", "2", "--ray"])
    assert code == 0
    ray_out, pool = _outputs(tmp_path / "ray"), _outputs(pool_out)
    assert sorted(ray_out) == sorted(os.path.basename(p) for p in chosen)
    for name, doc in ray_out.items():
        assert doc["report"]["batch"]["blas_threads"] == 1
        assert doc["report"]["objective_after"] == pytest.approx(pool[name]["report"]["objective_after"], rel=1e-6)
        assert np.allclose(doc["joints"]["hip_l"], pool[name]["joints"]["hip_l"], rtol=1e-6, atol=1e-9)
    assert not (tmp_path / "home" / ".ray").exists()  # its token lived in the environment, not the home


def test_ray_missing_says_how_to_get_it(tmp_path):
    script = "import sys; sys.modules['ray'] = None\nfrom dessin.cli import main\nsys.exit(main(sys.argv[1:]))"
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", script, "batch", "pose1", "-o", str(out), "--ray"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["dessin: error: --ray: Ray is not installed; pip install 'dessin[cluster]'"]
    assert not out.exists()


def test_an_output_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "results").write_text("not a folder")
    assert main(["batch", "pose1", "-o", str(tmp_path / "results")]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [f"dessin: error: {tmp_path / 'results'}: is a file; give a folder for the results"]
    assert (tmp_path / "results").read_text() == "not a folder"


def test_workers_end_when_the_batch_is_killed(twelve, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([*DESSIN, "batch", *twelve, "-o", str(out), "--workers", "2"],
                            start_new_session=True, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not _outputs(out) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    workers = [m for m in _group(proc.pid) if m != proc.pid]
    assert len(workers) == 2
    proc.kill()  # no finally runs: a crash
    proc.wait()
    deadline = time.monotonic() + HANG_GUARD_S  # how soon they notice is not the question
    while [w for w in workers if _alive(w)] and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [w for w in workers if _alive(w)]
    for w in left:  # do not leave them running when the test fails
        os.kill(w, signal.SIGKILL)
    assert not left
    assert all("report" in doc for doc in _outputs(out).values())


def test_ray_at_an_address_with_nothing_listening_is_one_line_and_no_folder(tmp_path):
    pytest.importorskip("ray")
    import socket

    with socket.socket() as s:  # a port nothing listens on: bound, then closed
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    proc = subprocess.run([*DESSIN, "batch", "pose1", "-o", str(out), "--ray", f"127.0.0.1:{port}"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"dessin: error: --ray 127.0.0.1:{port}: nothing answers at 127.0.0.1:{port} (Connection refused); "
        "start Ray there (`ray start --head`) or give the address of its head node"]
    assert not out.exists()


def test_ray_that_cannot_start_leaves_no_empty_folder(tmp_path):
    """Something listens, but it is no Ray: Ray's own error, one line, and the folder this run made is gone."""
    pytest.importorskip("ray")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        address = f"127.0.0.1:{s.getsockname()[1]}"
        out = tmp_path / "out"
        proc = subprocess.run([*DESSIN, "batch", "pose1", "-o", str(out), "--ray", address],
                              capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"dessin: error: --ray {address}: cannot start Ray: ")
    assert not out.exists()
