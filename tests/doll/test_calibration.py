"""`dessin calibrate` over the simulator: a simulated hand follows the prompts."""

import numpy as np
import pytest

from dessin.doll import calibration
from dessin.doll.bus import open_doll_bus
from dessin.doll.description import load_doll
from dessin.doll.link import DollLink
from dessin.doll.simulated import SimDoll
from waiting import wait_for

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
    lims = calibration.position_limits([2048, 100], [1, -1], [[-45, 90], [-45, 90]], [4096, 4096], margin_deg=5)
    assert lims[0] == (2048 - 569, 2048 + 1081)  # 50 and 95 degrees of 4096 ticks per turn, rounded outwards
    assert lims[1] is None  # 100 ticks + 50 degrees backwards passes 0: left to the host's clamp


def _limits(port, ids):
    from dessin.doll.bus import Bus, item
    out = {}
    with Bus(port) as bus:
        for name in ("min_position_limit", "max_position_limit"):
            address, size = item("XL330-M288", name)
            out[name] = bus.read_values(address, size, ids)[0]
    return out


def test_calibrate_fed_only_enter_writes_nothing(tmp_path, sim):
    from procs import run_process

    doll = load_doll()
    before = _limits(sim.port, doll.ids)
    p, out, err = run_process(tmp_path, "calibrate", "--port", sim.port)
    p.stdin.write("\n" * 200)
    p.stdin.close()
    assert p.wait(timeout=120) == 1
    text = out.rest()
    assert "turned 0.0 deg, at least 12 needed" in text  # the step said what was missing
    assert "Nothing was written" in text and "Traceback" not in err.rest()
    assert not (tmp_path / "config" / "dessin").exists() or not list((tmp_path / "config" / "dessin").iterdir())
    assert _limits(sim.port, doll.ids) == before


class LazyHand(Hand):
    """Does every step but sweeps the left knee only 5 degrees."""

    def __init__(self, sim, doll):
        super().__init__(sim, doll)
        self.knee = doll.chains["knee_l"][0]

    def set_angles(self, deg, turns=0):
        deg = np.array(deg, dtype=float)
        if self.sweeps:
            deg[self.knee] = 5.0 if self.sweeps == 2 else 0.0
        super().set_angles(deg, turns)


def test_a_joint_not_swept_keeps_its_limits_and_is_named(tmp_path):
    doll = load_doll()
    with SimDoll(doll) as sim:
        hand = LazyHand(sim, doll)
        bus = open_doll_bus(sim.port, doll)
        cal = calibration.calibrate(DollLink(bus, doll), hand.prompt, hand.show, hand.done, tell=lambda m: None)
        bus.close()
    k = hand.knee
    assert not cal.swept[k] and cal.swept.sum() == len(doll.servos) - 1
    assert cal.redo(doll) == ["knee_l"]
    assert np.allclose(cal.limits_deg[k], np.rad2deg(doll.servos[k].limits), atol=0.05)
    assert "kept: redo it" in calibration.limits_table(doll, cal)[k + 1]


def test_nothing_moved_in_the_direction_step_aborts():
    doll = load_doll()
    told = []
    with SimDoll(doll) as sim:
        bus = open_doll_bus(sim.port, doll)
        with pytest.raises(calibration.Aborted, match=r"servo 1 \(abdomen, Y\) turned 0.0 deg"):
            calibration.calibrate(DollLink(bus, doll), lambda m: None, lambda lines: None, lambda: True, tell=told.append)
        bus.close()
    assert len(told) == 3  # asked three times, then stopped


def test_the_written_file_keeps_comments_and_unknown_tables(tmp_path):
    ref = load_doll()
    path = tmp_path / "doll.toml"
    path.write_text(ref.path.read_text() + '\n# my notes\n[workshop]\nprinted = "2026-12-01"\n')
    doll = load_doll(path)
    n = len(doll.servos)
    cal = calibration.Calibration(np.full(n, 2000), -np.ones(n, int), np.tile([-30.0, 40.5], (n, 1)), np.ones(n, bool))
    text = calibration.render(doll, cal)
    assert "# my notes" in text and 'printed = "2026-12-01"' in text
    assert "# Cable order (one daisy chain per limb" in text  # the reference's own comments
    new = load_doll(_write(tmp_path / "new.toml", text))
    assert [s.zero_ticks for s in new.servos] == [2000] * n and {s.direction for s in new.servos} == {-1}
    assert np.allclose(np.rad2deg(new.limits), [[-30.0, 40.5]] * n)
    assert new.raw["workshop"] == {"printed": "2026-12-01"} and new.raw["calibration"]["margin_deg"] == 5.0


def _write(path, text):
    path.write_text(text)
    return path


def test_the_default_doll_is_the_users_calibrated_one(tmp_path, monkeypatch):
    from dessin.doll.description import default_doll_path, reference_doll_path, user_doll_path

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    assert default_doll_path() == reference_doll_path()
    user = user_doll_path()
    assert user == tmp_path / "cfg" / "dessin" / "doll.toml"
    user.parent.mkdir(parents=True)
    user.write_text(reference_doll_path().read_text().replace('name = "reference doll', 'name = "my doll'))
    assert default_doll_path() == user and load_doll().name.startswith("my doll")


def read_again(sim) -> None:
    """Until the doll has been read twice since this call (the simulator counts the packets it
    serves): the reading calibrate takes of the pose the hand holds, however slow the machine."""
    seen = sim.send("state")["packets"]
    wait_for(lambda: sim.send("state")["packets"] >= seen + 2, "calibrate reads the doll again")


def test_calibrate_end_to_end_writes_the_users_doll_after_confirmation(tmp_path, sim):
    """`dessin calibrate` as a process, a hand on the simulator's control channel following
    its prompts: the calibrated doll lands in ~/.config/dessin/doll.toml and becomes the default."""
    from procs import run_process

    doll = load_doll()
    zero = {s.id: s.zero_ticks for s in doll.servos}
    lo, hi = {s.id: -30.0 for s in doll.servos}, {s.id: 35.0 for s in doll.servos}

    def hand(deg):
        for s in doll.servos:
            sim.send(f"ticks {s.id} {int(round(zero[s.id] + deg.get(s.id, 0.0) / 360 * 4096))}")

    # Even named explicitly, the shipped reference is not written: the user's doll is.
    shipped = doll.path.read_text()
    p, out, err = run_process(tmp_path, "calibrate", "--port", sim.port, "--doll", str(doll.path))
    questions = []
    while True:
        line = err.wait_for("[", timeout=60)
        if "[y/N]" in line:  # the limits; then the ranges past the body's (the knees' -30)
            questions.append(line)
            p.stdin.write("y\n")
            p.stdin.flush()
            if len(questions) == 2:
                break
            continue
        if line.startswith("now move every joint"):
            # The sweep before the Enter its request asks for: the recording started with the request.
            for target in (lo, hi):  # each end held until calibrate has read it
                hand(target)
                read_again(sim)
        else:
            deg = {}
            for joint, specs in calibration.motions().items():
                for spec in specs:
                    if line.startswith(spec["ask"]):
                        deg = {doll.servos[i].id: 25.0 * spec.get(doll.servos[i].axis, 0) for i in doll.chains.get(joint, [])}
            hand(deg)
        p.stdin.write("\n")
        p.stdin.flush()
    assert p.wait(timeout=60) == 0, out.rest() + err.rest()
    written = tmp_path / "config" / "dessin" / "doll.toml"
    assert f"wrote {written}" in out.rest()
    assert "past what a body can do" in questions[1]
    knee = next(s for s in doll.servos if s.joint == "knee_l")
    assert f"{knee.label}: [-30, 35] goes 30 deg past the body's range of motion [0, 130] for knee_l Y" in out.rest()
    new = load_doll(written)
    assert np.allclose(np.rad2deg(new.limits), [[-30.0, 35.0]] * len(doll.servos), atol=0.2)
    assert "# Cable order" in written.read_text()
    assert doll.path.read_text() == shipped and not doll.path.with_name(doll.path.name + ".bak").exists()
    # The next command's default doll is the calibrated one, and the servos agree with it.
    p, out, err = run_process(tmp_path, "calibrate", "check", "--port", sim.port)
    assert p.wait(timeout=60) == 0, out.rest() + err.rest()
    assert f"{written}: the doll agrees with its file" in out.rest()


def test_a_range_past_the_body_is_named_only_beyond_the_rule():
    """The issue's sweep of +-25 degrees: the knee's [-25, 24.9] (25 degrees of hyperextension)
    and a shoulder's [-25, 25] against [0, 170] are named; 10 degrees past is still allowed."""
    doll = load_doll()
    n = len(doll.servos)
    body = np.rad2deg([doll.model.joint_range[doll.model.joint_index(s.joint), "zxy".index(s.axis)] for s in doll.servos])
    allowed = calibration.rules()["ranges"]["beyond_body_deg"]
    knee = next(k for k, s in enumerate(doll.servos) if s.joint == "knee_l")
    limits = body + [-allowed, allowed]  # everyone at the rule's edge: nothing named
    limits[knee] = [-25.0, 24.9]
    swept = np.ones(n, bool)
    cal = calibration.Calibration(np.full(n, 2048), np.ones(n, int), limits, swept)
    lines = calibration.beyond_body(doll, cal)
    assert lines == [f"{doll.servos[knee].label}: [-25, 24.9] goes 25 deg past the body's range of motion [0, 130] for knee_l Y"]
    swept[knee] = False  # not swept: its old limits stay, nothing to confirm
    assert calibration.beyond_body(doll, cal) == []
