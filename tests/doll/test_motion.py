"""Safe motion over the simulator: no jump at torque-on, arriving together, the current cap, clamped goals."""

import threading
import time

import numpy as np
import pytest

from dessin.doll.description import load_doll
from dessin.doll.drive_settings import configure
from dessin.doll.motion import move

DOLL = load_doll()


class Recorder:
    """Samples every servo's Present Position from the simulator's side while a move runs, stamped
    with the servos' own clock (their motion is a function of it: a loaded machine samples less
    often, never at the wrong time)."""

    def __init__(self, sim):
        self.sim, self.samples, self.stop = sim, [], threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self.stop.is_set():
            self.samples.append((self.sim.bus.clock(), self.sim.present_ticks()))
            time.sleep(0.002)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join()


def test_set_up_is_current_based_position_with_the_cap(rig):
    sim, link = rig
    for s in DOLL.servos:  # as shipped (the simulated doll starts as `dessin setup` leaves it)
        for name, value in (("Return Delay Time", 250), ("Operating Mode", 3), ("Drive Mode", 0)):
            sim.servo(s.id).configure(name, value)
    asked = []
    configure(link, lambda changes: asked.extend(changes) or True)
    assert sorted((c.servo_id, c.item, c.now, c.want) for c in asked) == sorted(
        (s.id, name, now, want) for s in DOLL.servos
        for name, now, want in (("return_delay_time", 250, 0), ("operating_mode", 3, 5), ("drive_mode", 0, 4)))
    for s in DOLL.servos:
        servo = sim.servo(s.id)
        assert servo.mem.get("Operating Mode") == 5
        assert servo.mem.get("Goal Current") == DOLL.motion["goal_current_ma"]
        assert servo.mem.get("Drive Mode") & 4  # time-based profile
        assert servo.mem.get("Return Delay Time") == 0


def test_no_jump_at_torque_on_even_with_a_stale_goal(rig):
    sim, link = rig
    for s in DOLL.servos:  # a far goal left over in RAM from an earlier session
        sim.servo(s.id).mem.set("Goal Position", 3900)
    start = sim.present_ticks()
    with Recorder(sim) as rec:
        result = move(link, link.read().angles)  # stay where you are
    drift = np.max([np.abs(t - start) for _, t in rec.samples], axis=0)
    # A joint may sag by what its load explains (hold current / (Position P Gain / 128) ticks,
    # e-manual), never jump towards the stale goal 3900 (hundreds of ticks away).
    held_ma = np.array([abs(sim.servo(s.id).snapshot()["current"]) for s in DOLL.servos])
    p_gain = np.array([sim.servo(s.id).mem.get("Position P Gain") for s in DOLL.servos])
    assert np.all(drift <= held_ma * 128 / p_gain + 1) and result.ok


def test_every_joint_arrives_together(rig):
    sim, link = rig
    start = link.read()
    rng = np.random.default_rng(3)
    target = np.clip(start.angles + np.deg2rad(rng.uniform(-40, 40, len(DOLL.servos))), DOLL.limits[:, 0], DOLL.limits[:, 1])
    with Recorder(sim) as rec:
        result = move(link, target)
    assert result.ok and max(result.joint_error_deg.values()) < 2.0
    # The duration by what it must mean, not by plan_duration's formula again: every servo holds one
    # time-based profile of that length (read back from the simulated servos), no joint's planned mean
    # speed exceeds the cap, and the profile is no longer than needed: at the cap or at the minimum.
    assert {sim.servo(s.id).mem.get("Profile Velocity") for s in DOLL.servos} == {round(1000 * result.duration_s)}
    largest = np.rad2deg(np.abs(result.goal_angles - start.angles).max())
    cap, shortest = DOLL.motion["speed_cap_deg_s"], DOLL.motion["min_duration_s"]
    assert result.duration_s >= shortest and largest / result.duration_s <= cap * (1 + 1e-9)
    assert largest / result.duration_s == pytest.approx(cap) or result.duration_s == pytest.approx(shortest)
    goal_ticks = np.array([sim.servo(s.id).mem.get("Goal Position") for s in DOLL.servos])
    moved = np.abs(goal_ticks - rec.samples[0][1]) > 50
    arrival = []
    final = rec.samples[-1][1]  # where each servo came to rest (a loaded one sags short of its goal)
    for k in np.flatnonzero(moved):
        t = next(t for t, ticks in rec.samples if abs(ticks[k] - final[k]) <= 12)  # within 1 degree
        arrival.append(t)
    assert len(arrival) > 10 and max(arrival) - min(arrival) < 0.2  # together, not each at its own pace (0.05-0.44 s)


def test_goals_beyond_the_limits_are_clamped(rig):
    sim, link = rig
    target = link.read().angles.copy()
    k = DOLL.ids.index(10)  # elbow_l Y, limits [-145, 5]
    target[k] = np.deg2rad(60)
    result = move(link, target)
    assert result.clamped == ["servo 10 (elbow_l, Y)"]
    assert np.rad2deg(link.read().angles[k]) == pytest.approx(5.0, abs=0.2)


def test_a_nudged_pose_warm_starts_from_the_last_suggestion(rig, tmp_path):
    from dessin.model import scene as doll_scene
    from dessin.doll.history import History
    from dessin.doll.session import CycleReport, Session

    sim, link = rig
    session = Session(link, History(tmp_path / "history.jsonl"), doll_scene.resolve("pose2"), log=lambda m: None)
    first = session.cycle(CycleReport(), time.perf_counter())
    assert first.suggested.report["warm_start"] is False
    link.torque(False)
    joints = sim.joints()
    joints[DOLL.model.joint_index("elbow_l"), 2] += np.deg2rad(5)  # the user nudges one joint
    sim.pose(joints)
    second = session.cycle(CycleReport(), time.perf_counter())
    assert second.suggested.report["warm_start"] is True
    assert second.move.ok


def test_write_item_gives_each_servo_its_own_value_and_verifies_it(rig):
    # The link's public write of one item to many servos (motion's goals, calibration's limits).
    sim, link = rig
    wanted = {s.id: 1000 + 37 * s.id for s in DOLL.servos}
    link.write_item("goal_position", wanted, signed=True)
    assert {s.id: sim.servo(s.id).mem.get("Goal Position") for s in DOLL.servos} == wanted
