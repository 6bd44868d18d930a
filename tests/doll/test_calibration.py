"""`dessin calibrate` over the simulator: a simulated hand follows the prompts."""

import numpy as np
import pytest

from dessin.doll import calibration
from dessin.doll.bus import open_doll_bus
from dessin.doll.description import doll_from_dict, load_doll
from dessin.doll.link import DollLink
from dessin.doll.simulated import SimDoll

RNG = np.random.default_rng(11)


class Hand:
    """A doll whose servos read ``zero`` in the zero pose, are mounted with ``true_dir``,
    and reach ``lo``/``hi`` degrees; the hand does what each prompt asks."""

    def __init__(self, sim, doll):
        self.sim, self.doll = sim, doll
        n = len(doll.servos)
        self.zero = RNG.integers(1100, 3000, n)  # ranges clear of the 0/4095 seam
        self.true_dir = RNG.choice([-1, 1], n)
        self.lo = RNG.uniform(-80, -20, n)
        self.hi = RNG.uniform(20, 80, n)
        self.sweeps = 0
        self.set_angles(np.zeros(n), turns=1)  # a whole turn counted while torque was off

    def set_angles(self, deg, turns=0):
        ticks = self.zero + self.true_dir * np.asarray(deg) / 360 * 4096 + 4096 * turns
        for s, t in zip(self.doll.servos, ticks):
            self.sim.servo(s.id).set_present_ticks(int(round(t)))

    def prompt(self, message):
        n = len(self.doll.servos)
        if message.startswith("let ") or message.startswith("hold the doll"):
            self.set_angles(np.zeros(n), turns=1)
            return
        for joint, specs in calibration.motions().items():
            for spec in specs:
                if message.startswith(spec["ask"]):
                    deg = np.zeros(n)
                    for i in self.doll.chains.get(joint, []):
                        deg[i] = 25.0 * spec.get(self.doll.servos[i].axis, 0)
                    self.set_angles(deg, turns=1)
                    return

    def show(self, lines):
        self.sweeps += 1
        if self.sweeps == 1:
            self.set_angles(self.lo)
        elif self.sweeps == 2:
            self.set_angles(self.hi)
        else:
            self.set_angles(np.zeros(len(self.doll.servos)))

    def done(self):
        return self.sweeps >= 3


def test_calibrate_finds_zero_directions_ranges_and_check_agrees(tmp_path):
    ref = load_doll()
    path = tmp_path / "doll.toml"
    path.write_text(ref.path.read_text())
    doll = load_doll(path)
    with SimDoll(doll) as sim:
        hand = Hand(sim, doll)
        bus = open_doll_bus(sim.port, doll)
        link = DollLink(bus, doll)
        cal = calibration.calibrate(link, hand.prompt, hand.show, hand.done)
        assert np.array_equal(cal.zero_ticks, hand.zero)
        assert np.array_equal(cal.direction, hand.true_dir)
        assert np.abs(cal.limits_deg[:, 0] - hand.lo).max() < 0.2
        assert np.abs(cal.limits_deg[:, 1] - hand.hi).max() < 0.2
        assert calibration.write_position_limits(link, cal) == []
        backup = calibration.save(path, calibration.render(doll, cal))
        assert backup.read_text() == ref.path.read_text()
        new = load_doll(path)
        assert [s.zero_ticks for s in new.servos] == hand.zero.tolist()
        assert [s.direction for s in new.servos] == hand.true_dir.tolist()
        # The calibrated file reads the doll right: zero pose -> zero angles, and check agrees.
        link2 = DollLink(bus, new)
        assert np.rad2deg(np.abs(link2.read().angles)).max() < 0.1
        assert calibration.check(link2) == []
        # A servo re-zeroed by someone else is caught.
        sim.servo(doll.servos[3].id).set_present_ticks(int(hand.zero[3] + 1500))
        problems = calibration.check(link2)
        assert any(doll.servos[3].label in p for p in problems)
        bus.close()


def test_position_limits_have_the_margin_and_skip_a_wrapping_range():
    lims = calibration.position_limits([2048, 100], [1, -1], [[-45, 90], [-45, 90]], margin_deg=5)
    assert lims[0] == (2048 - 569, 2048 + 1081)  # 50 and 95 degrees of 4096 ticks per turn, rounded outwards
    assert lims[1] is None  # 100 ticks + 50 degrees backwards passes 0: left to the host's clamp
