"""A servo model added by docs/DESIGN.md's recipe alone ("A servo model": one [model."NAME"]
table in the servo models' file) works in the host and in the simulator, with nothing else changed."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import numpy as np
import pytest
import tomlkit

from dessin import servo_models
from dessin.doll.bus import open_doll_bus
from dessin.doll.description import load_doll, reference_doll_path
from dessin.doll.drive_settings import configure, settings
from dessin.doll.link import DollLink
from dessin.doll.simulated import SimDoll
from dessin.doll.ticks import Ticks
from dessin.errors import UserError
from dessin.model.pose import load_pose
from sdk_timing import prompt_sdk_threads

NEW, NUMBER = "XL330-T288", 1299  # a copy of the XL330-M288 under a new name and Model Number


def shipped() -> dict:
    return tomllib.loads(resources.files("dessin").joinpath("data/dynamixel.toml").read_text(encoding="utf-8"))


@pytest.fixture
def doll_file(tmp_path):
    """The reference doll with every servo the new model."""
    path = tmp_path / "doll.toml"
    path.write_text(reference_doll_path().read_text().replace('"XL330-M288"', f'"{NEW}"'))
    return path


@pytest.fixture
def added(tmp_path, monkeypatch):
    """The recipe, done to a copy of the table that $DESSIN_SERVO_MODELS points the code at."""
    table = shipped()
    table["model"][NEW] = {**copy.deepcopy(table["model"]["XL330-M288"]), "number": NUMBER}
    path = tmp_path / "dynamixel.toml"
    path.write_text(tomlkit.dumps(table))
    monkeypatch.setenv(servo_models.ENV, str(path))
    return path


def test_a_doll_naming_a_model_not_in_the_table_is_refused(doll_file):
    with pytest.raises(UserError, match=f'servo id 1.model.: unknown model "{NEW}"'):
        load_doll(doll_file)


@pytest.mark.usefixtures("added")
def test_the_host_validates_ticks_and_drives_the_added_model(doll_file):
    doll = load_doll(doll_file)
    assert {s.model for s in doll.servos} == {NEW} and {s.model_number for s in doll.servos} == {NUMBER}
    assert np.array_equal(Ticks(doll).per_turn, [4096] * len(doll.servos))
    drive = {name: want(0) for name, want in settings(doll, NEW).items()}
    assert drive == {"return_delay_time": 0, "operating_mode": 5, "drive_mode": 4, "position_p_gain": 2500,
                     "goal_current": doll.motion["goal_current_ma"]}


@pytest.mark.usefixtures("added")
def test_the_simulator_answers_as_the_added_model_and_the_host_drives_it(doll_file):
    doll = load_doll(doll_file)
    with prompt_sdk_threads(), SimDoll(doll) as sim:  # in this process: tests/sdk_timing.py
        sim.servo(doll.ids[0]).configure("Operating Mode", 3)  # as shipped: the host must set it up
        bus = open_doll_bus(sim.port, doll)  # every servo pinged: it answers the new Model Number
        try:
            assert bus.ping(doll.ids[0]) == NUMBER
            link = DollLink(bus, doll)
            configure(link, confirm=lambda changes: [c.item for c in changes] == ["operating_mode"])
            first = sim.servo(doll.ids[0])
            assert (first.mem.get("Operating Mode"), first.mem.get("Position P Gain")) == (5, 2500)
            assert first.mem.get("Goal Current") == doll.motion["goal_current_ma"]
            sim.pose(load_pose("pose2").joints)  # the hand bends it; the host reads it back
            off = link.read().angles - sim.angles()
            assert np.abs((off + np.pi) % (2 * np.pi) - np.pi).max() <= np.pi / 4096
        finally:
            bus.close()
