"""Gravity on the simulated doll: each servo's load is the statics of the pose it stands in,
Present Current (read with the real SDK) follows it as the pose changes, and a load beyond the
Goal Current cap trips the overload the safe motion reports."""

import re
import time

import numpy as np
import pytest

from dessin.doll.bus import DollFault
from dessin.doll.description import doll_from_dict, load_doll
from dessin.doll.gravity import DollGravity
from dessin.model.kinematics import forward
from dessin.doll.motion import move
from dessin.model.pose import load_pose
from dessin.doll.servo_angles import ServoMap

from procs import connected
from waiting import wait_for

DOLL = load_doll()
KT_NM_PER_MA = 0.52 / 1470  # XL330-M288 stall torque / stall current (its datasheet)


def _potential(doll, smap, q) -> float:
    """The doll's gravitational energy (J) at servo angles q: sum m g z of its bodies at its scale."""
    m = doll.model
    frames = forward(m, np.zeros(3), np.zeros(3), smap.joints_from_servos(q))
    mass = m.mass * doll.mass_kg / m.total_mass
    return float(-(mass @ frames.com[0]) @ m.gravity) * doll.scale


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_servo_holds_the_slope_of_the_potential_energy(seed):
    smap = ServoMap(DOLL)
    rng = np.random.default_rng(seed)
    lo, hi = DOLL.limits[:, 0], DOLL.limits[:, 1]
    q = lo + (hi - lo) * rng.uniform(0.2, 0.8, len(lo))
    eps = 1e-6
    slope = np.array([(_potential(DOLL, smap, q + eps * e) - _potential(DOLL, smap, q - eps * e)) / (2 * eps)
                      for e in np.eye(len(q))])
    direction = np.array([s.direction for s in DOLL.servos])
    hold = DollGravity(DOLL).hold_torques(q)
    assert np.abs(hold).max() > 0.02  # a bent doll loads its servos
    assert np.allclose(hold, direction * slope, atol=1e-7)


def test_a_mirrored_servo_holds_the_opposite_sign_and_the_mass_scales_it():
    raw = dict(DOLL.raw)
    raw["servo"] = [dict(s) for s in DOLL.raw["servo"]]
    k = next(i for i, s in enumerate(raw["servo"]) if s["joint"] == "shoulder_l" and s["axis"] == "x")
    raw["servo"][k]["direction"] = -raw["servo"][k].get("direction", 1)
    raw["mass_kg"] = 2 * DOLL.mass_kg
    flipped = doll_from_dict(raw)
    q = ServoMap(DOLL).servos_from_joints(load_pose("pose6").joints)
    a, b = DollGravity(DOLL).hold_torques(q), DollGravity(flipped).hold_torques(q)
    sign = np.ones(len(a))
    sign[k] = -1
    assert abs(a[k]) > 1e-3 and np.allclose(b, 2 * sign * a)


def test_upright_doll_hangs_almost_free():
    hold = DollGravity(DOLL).hold_torques(np.zeros(len(DOLL.servos)))
    assert np.abs(hold).max() / KT_NM_PER_MA < 10  # mA: nothing leans in the zero pose


def loads_applied(sim) -> None:
    """Until the simulated doll's gravity thread has given every servo the load of the pose it
    stands in (it follows every 40 ms; how soon is not what these tests check)."""
    wait_for(lambda: np.allclose([servo.load_torque_nm for servo in sim.slots], sim.loads()),
             "the servos carry the pose's loads")


def test_present_current_follows_the_pose_through_the_sdk():
    with connected("pose6") as (sim, link):
        start = link.read().angles
        result = move(link, start)  # torque on where it stands: hold pose6
        assert result.ok
        loads_applied(sim)
        want = sim.loads() / KT_NM_PER_MA
        got = link.currents()
        assert max(abs(v) for v in got.values()) > 100  # pose6 leans: the abdomen holds > 100 mA
        for s, mA in zip(DOLL.servos, want):
            assert got[s.id] == pytest.approx(mA, abs=2), s.label
        abdomen = DOLL.servos[DOLL.chains["abdomen"][0]].id
        assert result.hold_current_ma[DOLL.label(abdomen)] == pytest.approx(abs(got[abdomen]), abs=3)
        move(link, np.zeros(len(DOLL.servos)))  # upright: the load goes as the pose changes
        loads_applied(sim)
        assert max(abs(v) for v in link.currents().values()) < 10


def test_a_load_beyond_the_goal_current_cap_trips_an_overload(tmp_path):
    text = DOLL.path.read_text().replace("goal_current_ma = 350", "goal_current_ma = 100")
    path = tmp_path / "weak.toml"
    path.write_text(text)
    weak = load_doll(path)
    abdomen = weak.servos[weak.chains["abdomen"][0]]
    with connected("pose6", weak) as (sim, link):
        assert abs(sim.loads()[weak.chains["abdomen"][0]]) / KT_NM_PER_MA > 150
        loads_applied(sim)
        move(link, link.read().angles)
        time.sleep(1.3)  # the simulator's overload trips after 1 s at the cap (on its clock, this one)
        with pytest.raises(DollFault, match=f"overload on {re.escape(abdomen.label)}"):
            link.raise_hardware_errors()
        assert sim.servo(abdomen.id).torque_on is False


def test_dessin_sim_reports_the_loads_and_adds_a_test_load(sim):
    sim.send("pose pose6")
    before = sim.send("state")["loads_nm"]
    assert sim.send("load 9 0.2") == {"event": "load", "id": 9, "torque_nm": 0.2}
    after = sim.send("state")["loads_nm"]
    assert after["9"] == pytest.approx(before["9"] + 0.2, abs=1e-4)
    assert sim.send("load 100 0.1")["event"] == "error"  # the button board is no servo
