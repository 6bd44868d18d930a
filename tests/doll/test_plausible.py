"""No goal from an implausible reading: the simulator replies a chosen wrong Present Position
(valid CRC, the `position` fault) and the link reads again instead of holding the doll there."""

import re

import numpy as np
import pytest

from dessin.doll.bus import DollFault
from dessin.doll.description import load_doll
from dessin.doll.motion import hold_still
from dessin.doll.plausible import rules

DOLL = load_doll()
# The servo with the widest range: a wrong reading can lie within its limits yet far away.
WIDE = int(np.argmax([np.ptp(s.limits) for s in DOLL.servos]))


def _ticks_at(reading, k: int, angle: float) -> int:
    """The Present Position servo k would read at ``angle`` (rad), in the turn of ``reading``."""
    return int(reading.ticks[k] + DOLL.servos[k].direction * np.rint((angle - reading.angles[k]) / (2 * np.pi / 4096)))


def _goal(sim, k: int) -> int:
    return sim.servo(DOLL.servos[k].id).mem.get("Goal Position")


def _wrong(sim, k: int, ticks: int, replies: int) -> None:
    sim.bus.fault("position", DOLL.servos[k].id, ticks, replies)


def _far_within_limits(link, k: int) -> int:
    """Ticks inside servo k's limits, at the end of its range furthest from where it stands."""
    reading = link.read_trusted()
    lo, hi = DOLL.servos[k].limits
    far = lo + np.deg2rad(1) if reading.angles[k] > (lo + hi) / 2 else hi - np.deg2rad(1)
    angles = reading.angles.copy()
    angles[k] = far
    return int(link.ticks.goal_ticks(angles, reading.ticks)[k]), int(reading.ticks[k])


def test_a_reading_faster_than_the_servo_turns_is_read_again(rig):
    sim, link = rig
    link.clock = lambda: 100.0  # a manual clock: the readings come 0 s apart, within the rule's slack only
    wrong, true = _far_within_limits(link, WIDE)  # the trusted reading just before is the reference
    assert abs(wrong - true) > 1000
    _wrong(sim, WIDE, wrong, 1)
    hold_still(link)
    assert abs(_goal(sim, WIDE) - true) <= 2  # held where it stands, not at the wrong reading
    assert sim.servo(DOLL.servos[WIDE].id).wrong_position is None  # the wrong reply was read (and dropped)


def test_a_reading_past_the_limits_is_read_again(rig):
    sim, link = rig
    k = 0
    reading = link.read_trusted()
    _wrong(sim, k, _ticks_at(reading, k, DOLL.servos[k].limits[1] + np.deg2rad(40)), 2)
    hold_still(link)
    assert abs(_goal(sim, k) - reading.ticks[k]) <= 2


def test_a_reading_that_stays_past_the_limits_is_a_fault_before_torque_on(rig):
    sim, link = rig
    k = 0
    reading = link.read_trusted()
    _wrong(sim, k, _ticks_at(reading, k, DOLL.servos[k].limits[1] + np.deg2rad(40)), 1000)
    with pytest.raises(DollFault, match=re.escape(f"{DOLL.servos[k].label} reads")):
        hold_still(link)
    assert not any(sim.servo(s.id).torque_on for s in DOLL.servos)


def test_a_jump_read_twice_alike_is_the_doll_moved_by_hand(rig):
    """The speed rule drops a reply that comes once; the same far reading twice is the doll itself
    (bent by hand with torque off), and it is held where it now stands."""
    sim, link = rig
    link.clock = lambda: 100.0
    wrong, _true = _far_within_limits(link, WIDE)
    sim.servo(DOLL.servos[WIDE].id).set_present_ticks(wrong)
    hold_still(link)
    assert abs(_goal(sim, WIDE) - wrong) <= 2


def test_hold_still_clamps_to_the_limits(rig):
    """A servo a hand pressed a little past its calibrated limit (within the reading margin) is
    held at the limit, not past it."""
    sim, link = rig
    k = 0
    s = DOLL.servos[k]
    margin = rules()["reading"]["limit_margin_deg"]
    reading = link.read_trusted()
    sim.servo(s.id).set_present_ticks(_ticks_at(reading, k, s.limits[1] + np.deg2rad(margin / 2)))
    hold_still(link)
    held = link.ticks.angles(np.array([_goal(sim, i) for i in range(len(DOLL.servos))]))[k]
    assert abs(np.rad2deg(held - s.limits[1])) < 0.1
