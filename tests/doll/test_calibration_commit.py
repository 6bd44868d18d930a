"""The calibration commit under kill -9: at each of its steps and at random moments, the doll file
is the old or the new one, its .bak whole, and the servos agree with the file or `calibrate check`
names each servo whose EEPROM is behind it and the interrupted commit."""

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from dessin.doll import calibration
from dessin.doll.bus import open_doll_bus
from dessin.doll.description import load_doll
from dessin.doll.link import DollLink
from dessin.doll.simulated import SimDoll

from procs import Lines

REFERENCE = load_doll()
WIDER_DEG = 5.0  # the new calibration: every range 5 degrees wider at both ends (zero pose still inside)

# The commit in a process of its own, so it can be killed: its own bus to the simulator's pty.
COMMIT = """
import sys
import numpy as np
from dessin.doll import calibration
from dessin.doll.bus import open_doll_bus
from dessin.doll.description import load_doll
from dessin.doll.link import DollLink

port, path, wider = sys.argv[1], sys.argv[2], float(sys.argv[3])
doll = load_doll(path)
link = DollLink(open_doll_bus(port, doll), doll)
n = len(doll.servos)
limits = np.rad2deg(doll.limits) + [-wider, wider]
cal = calibration.Calibration(np.array([s.zero_ticks for s in doll.servos]), np.array([s.direction for s in doll.servos]),
                              limits, np.ones(n, bool))
print("go", flush=True)
calibration.commit(link, cal, path)
print("done", flush=True)
"""


@pytest.fixture(scope="module")
def doll_sim():
    with SimDoll(REFERENCE) as sim:
        yield sim


def _reset(sim, path):
    """The old calibration everywhere: the reference file, its EEPROM limits, no journal or backup."""
    for leftover in (calibration.journal_path(path), path.with_name(path.name + ".bak")):
        leftover.unlink(missing_ok=True)
    path.write_text(REFERENCE.path.read_text())
    bus = open_doll_bus(sim.port, REFERENCE)
    try:
        cal = calibration.Calibration(np.array([s.zero_ticks for s in REFERENCE.servos]),
                                      np.array([s.direction for s in REFERENCE.servos]),
                                      np.rad2deg(REFERENCE.limits), np.ones(len(REFERENCE.servos), bool))
        calibration.write_position_limits(DollLink(bus, REFERENCE), cal, calibration.file_margin(REFERENCE))
    finally:
        bus.close()


def _commit(sim, path, env=None):
    e = dict(os.environ, **(env or {}))
    p = subprocess.Popen([sys.executable, "-c", COMMIT, sim.port, str(path), str(WIDER_DEG)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=e)
    return p, Lines(p.stdout)


def _kill(p):
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)


def _invariant(sim, path) -> str:
    """Assert the invariant; returns which state the kill left ("old", "new", "behind")."""
    doll = load_doll(path)  # parses: never half a file
    limits = np.rad2deg(doll.limits)
    old = np.rad2deg(REFERENCE.limits)
    assert np.allclose(limits, old) or np.allclose(limits, old + [-WIDER_DEG, WIDER_DEG])
    backup = path.with_name(path.name + ".bak")
    assert not backup.exists() or backup.read_text() == REFERENCE.path.read_text()  # whole, never torn
    bus = open_doll_bus(sim.port, doll)
    try:
        problems = calibration.check(DollLink(bus, doll))
    finally:
        bus.close()
    if not problems:
        return "old" if np.allclose(limits, old) else "new"
    *servos, last = problems
    assert calibration.journal_path(path).exists() and "was interrupted" in last and "`dessin calibrate`" in last
    assert servos and all("position limit is" in line for line in servos), problems
    return "behind"


@pytest.mark.slow
@pytest.mark.parametrize("step, state", [("file written", "behind"), ("eeprom written", "new")])
def test_a_kill_at_each_step_leaves_file_and_servos_agreeing_or_named(tmp_path, doll_sim, step, state):
    path = tmp_path / "doll.toml"
    _reset(doll_sim, path)
    p, out = _commit(doll_sim, path, {"DESSIN_TEST_COMMIT_PAUSE_S": "30"})
    out.wait_for(f"commit: {step}", timeout=60)
    _kill(p)
    assert _invariant(doll_sim, path) == state


def test_kills_at_random_moments_never_break_the_invariant(tmp_path, doll_sim):
    path = tmp_path / "doll.toml"
    rng = random.Random(18)
    seen = []
    for _ in range(10):
        _reset(doll_sim, path)
        p, out = _commit(doll_sim, path)
        out.wait_for("go", timeout=60)
        time.sleep(rng.uniform(0.0, 0.2))  # the commit takes about 0.1 s after its "go"
        _kill(p)
        seen.append(_invariant(doll_sim, path))
    # A commit run to its end afterwards agrees, and leaves no journal and no temporary file.
    _reset(doll_sim, path)
    p, out = _commit(doll_sim, path)
    assert p.wait(timeout=60) == 0
    assert _invariant(doll_sim, path) == "new"
    assert not calibration.journal_path(path).exists()
    assert sorted(f.name for f in tmp_path.iterdir()) == ["doll.toml", "doll.toml.bak"], seen


def test_the_backup_replaces_a_link_never_writes_through_it(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_text("not yours\n")
    path = tmp_path / "doll.toml"
    path.write_text("old\n")
    path.with_name("doll.toml.bak").symlink_to(target)
    calibration.save(path, "new\n")
    assert target.read_text() == "not yours\n"
    backup = path.with_name("doll.toml.bak")
    assert not backup.is_symlink() and backup.read_text() == "old\n" and path.read_text() == "new\n"
