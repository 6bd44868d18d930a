"""Fixtures shared by the doll tests: the simulated doll as its own process, or in-process with a link."""

import pytest

from procs import Sim, connected


@pytest.fixture(autouse=True)
def no_user_doll(tmp_path, monkeypatch):
    """The default doll is the user's calibrated one when it exists: keep the developer's out."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))


@pytest.fixture
def sim(tmp_path):
    """`dessin sim` as a process (the pty and the JSON-lines control channel)."""
    s = Sim(tmp_path)
    yield s
    s.close()


@pytest.fixture
def rig():
    """The reference doll simulated in-process, posed in pose2, and a configured link to it (torque off)."""
    with connected("pose2") as pair:
        yield pair
