"""The servo model through the SDK: profiles, multi-turn, offsets, load, stall and shutdown.

The bus runs on a manual clock, so motion is checked at exact instants without waiting.
"""

from __future__ import annotations

import math

import pytest
from dynamixel_sdk import COMM_SUCCESS

from dxlsim import TorqueOnError
from dxlsim import motion
from dxlsim import packet as P

XL330, XL430 = "XL330-M288", "XL430-W250"
DRIVE, MODE, OFFSET, TORQUE, HWERR = 10, 11, 20, 64, 70
GOAL_CURRENT, GOAL_VELOCITY, PROFILE_ACC, PROFILE_VEL, GOAL = 102, 104, 108, 112, 116
MOVING, CURRENT, VELOCITY, PRESENT = 122, 126, 128, 132


def s32(v):
    return v - (1 << 32) if v & 0x80000000 else v


def s16(v):
    return v - (1 << 16) if v & 0x8000 else v


class Link:
    """Small typed helpers over the real SDK for one servo."""

    def __init__(self, sim, dxl_id=1):
        self.ph, self.port, self.id = sim.ph, sim.port, dxl_id

    def w(self, address, value, size):
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[size]
        result, error = fn(self.port, self.id, address, value & ((1 << (8 * size)) - 1))
        assert result == COMM_SUCCESS, self.ph.getTxRxResult(result)
        return error

    def r(self, address, size, signed=True):
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx, 4: self.ph.read4ByteTxRx}[size]
        value, result, error = fn(self.port, self.id, address)
        assert result == COMM_SUCCESS, self.ph.getTxRxResult(result)
        if signed and size == 4:
            return s32(value)
        return s16(value) if signed and size == 2 else value


@pytest.fixture
def one(make_sim, clock):
    sim = make_sim([(1, XL330), (2, XL430)], clock=clock)
    return sim, Link(sim, 1), clock


def test_velocity_based_profile_without_acceleration(one):
    sim, s, clock = one
    s.w(PROFILE_VEL, 100, 4)  # 100 x 0.229 rpm = 1563 ticks/s
    s.w(TORQUE, 1, 1)
    s.w(GOAL, 3048, 4)
    v = 100 * motion.velocity_unit_ticks_s(4096)
    clock.advance(0.25)
    assert s.r(PRESENT, 4) == round(2048 + v * 0.25)
    assert s.r(MOVING, 1) == 1 and s.r(VELOCITY, 4) == 100
    clock.advance(1000 / v)
    assert (s.r(PRESENT, 4), s.r(MOVING, 1), s.r(VELOCITY, 4)) == (3048, 0, 0)


def test_velocity_based_profile_accelerates_and_is_symmetric(one):
    sim, s, clock = one
    s.w(PROFILE_VEL, 200, 4)
    s.w(PROFILE_ACC, 50, 4)
    s.w(TORQUE, 1, 1)
    s.w(GOAL, 1048, 4)  # downwards
    v, a = 200 * motion.velocity_unit_ticks_s(4096), 50 * motion.accel_unit_ticks_s2(4096)
    assert a * (v / a) ** 2 < 1000  # reaches Profile Velocity: a trapezoid, not a triangle
    t_acc = v / a
    clock.advance(t_acc / 2)
    assert s.r(PRESENT, 4) == round(2048 - 0.5 * a * (t_acc / 2) ** 2)
    assert -200 < s.r(VELOCITY, 4) < -50
    duration = t_acc + 1000 / v
    clock.advance(duration / 2 - t_acc / 2)
    assert s.r(PRESENT, 4) == 1548  # half way at half time
    clock.advance(duration)
    assert s.r(PRESENT, 4) == 1048 and s.r(MOVING, 1) == 0


def test_time_based_profile_takes_the_given_time(one):
    sim, s, clock = one
    s.w(DRIVE, 4, 1)
    s.w(PROFILE_VEL, 1000, 4)  # ms for the move
    s.w(PROFILE_ACC, 250, 4)  # ms of acceleration
    s.w(TORQUE, 1, 1)
    s.w(GOAL, 2648, 4)
    clock.advance(0.5)
    assert s.r(PRESENT, 4) == 2348
    peak = round(600 / 0.75 / motion.velocity_unit_ticks_s(4096))
    assert s.r(VELOCITY, 4) == peak
    clock.advance(0.499)
    assert s.r(MOVING, 1) == 1
    clock.advance(0.002)
    assert (s.r(PRESENT, 4), s.r(MOVING, 1)) == (2648, 0)


def test_torque_on_moves_to_a_stale_goal(one):
    """Goal Position = Present at power-up; a hand moves the joint; torque-on drives it back."""
    sim, s, clock = one
    sim.servo(1).set_present_ticks(2500)
    assert s.r(GOAL, 4) == 2048
    s.w(TORQUE, 1, 1)
    clock.advance(5)
    assert s.r(PRESENT, 4) == 2048


def test_multi_turn_counts_with_torque_off_and_resets_on_torque_on_in_position_mode(one):
    sim, s, clock = one
    servo = sim.servo(1)
    servo.hand_set_shaft_ticks(4095 + 105)
    assert s.r(PRESENT, 4) == 4200
    s.w(GOAL, 104, 4)
    s.w(TORQUE, 1, 1)
    assert s.r(PRESENT, 4) == 104  # single-turn again
    s.w(TORQUE, 0, 1)
    servo.hand_set_shaft_ticks(4096 - 300)  # the hand turns it back 404 ticks past zero
    assert s.r(PRESENT, 4) == -300
    s.w(MODE, 4, 1)  # extended position keeps counting through torque-on
    s.w(GOAL, -300, 4)
    s.w(TORQUE, 1, 1)
    assert s.r(PRESENT, 4) == -300
    s.w(TORQUE, 0, 1)
    s.w(MODE, 3, 1)  # back to position mode: single turn
    assert s.r(PRESENT, 4) == 4096 - 300


def test_homing_offset_and_its_1024_limit_in_position_mode(one):
    sim, s, clock = one
    s.w(OFFSET, -500, 4)
    assert s.r(PRESENT, 4) == 1548
    s.w(OFFSET, 2000, 4)
    assert s.r(PRESENT, 4) == 2048  # ignored beyond +-1024 in mode 3
    s.w(MODE, 4, 1)
    assert s.r(PRESENT, 4) == 4048


def test_reverse_drive_mode_mirrors_motion_but_not_the_offset(one):
    sim, s, clock = one
    servo = sim.servo(1)
    s.w(DRIVE, 1, 1)
    assert s.r(PRESENT, 4) == 2048
    servo.hand_set_shaft_ticks(2148)
    assert s.r(PRESENT, 4) == 1948
    s.w(OFFSET, 100, 4)
    assert s.r(PRESENT, 4) == 2048
    assert math.isclose(servo.angle_rad(), 100 * 2 * math.pi / 4096)


def test_present_current_and_load_follow_the_load_torque(one):
    sim, s, clock = one
    xl430 = Link(sim, 2)
    sim.servo(1).set_load_torque(0.2)
    sim.servo(2).set_load_torque(-0.7)
    assert s.r(CURRENT, 2) == 0 and xl430.r(CURRENT, 2) == 0  # torque off: the motor carries nothing
    s.w(TORQUE, 1, 1)
    xl430.w(TORQUE, 1, 1)
    assert s.r(CURRENT, 2) == round(0.2 / (0.52 / 1470))
    assert xl430.r(CURRENT, 2) == -500  # 0.1 % of the stall torque


def test_a_blocked_joint_stalls_at_goal_current_then_overload_shuts_it_down(one):
    sim, s, clock = one
    servo = sim.servo(1)
    servo.block(2300)
    s.w(MODE, 5, 1)
    s.w(GOAL_CURRENT, 300, 2)
    s.w(PROFILE_VEL, 100, 4)
    s.w(TORQUE, 1, 1)
    s.w(GOAL, 3000, 4)
    clock.advance(0.5)
    assert s.r(PRESENT, 4) == 2300
    assert s.r(MOVING, 1) == 1 and s.r(VELOCITY, 4) == 0
    assert s.r(CURRENT, 2) == 300
    clock.advance(servo.overload_after_s)
    _, result, error = sim.ph.ping(sim.port, 1)
    assert error & P.ALERT
    assert s.r(HWERR, 1) == 0x20 and s.r(TORQUE, 1) == 0 and s.r(CURRENT, 2) == 0
    assert sim.ph.reboot(sim.port, 1)[0] == COMM_SUCCESS
    assert s.r(HWERR, 1) == 0


def test_a_stall_shorter_than_the_overload_time_is_harmless(one):
    sim, s, clock = one
    servo = sim.servo(1)
    servo.block(2300)
    s.w(PROFILE_VEL, 100, 4)
    s.w(TORQUE, 1, 1)
    s.w(GOAL, 3000, 4)
    clock.advance(0.5)
    assert s.r(CURRENT, 2) == 1750  # Current Limit outside mode 5
    s.w(GOAL, 2100, 4)  # back off before the overload time
    clock.advance(servo.overload_after_s * 2)
    assert s.r(HWERR, 1) == 0 and s.r(PRESENT, 4) == 2100 and s.r(TORQUE, 1) == 1


def test_velocity_mode_follows_goal_velocity(one):
    sim, s, clock = one
    s.w(MODE, 1, 1)
    s.w(TORQUE, 1, 1)
    s.w(GOAL_VELOCITY, -50, 4)
    clock.advance(2.0)
    assert s.r(PRESENT, 4) == round(2048 - 2.0 * 50 * motion.velocity_unit_ticks_s(4096))
    assert s.r(VELOCITY, 4) == -50


def test_changing_operating_mode_resets_profiles(one):
    sim, s, clock = one
    s.w(PROFILE_VEL, 77, 4)
    s.w(MODE, 4, 1)
    assert s.r(PROFILE_VEL, 4) == 0


def test_drive_mode_bit_3_turns_torque_on_with_a_goal(one):
    sim, s, clock = one
    s.w(DRIVE, 8, 1)
    s.w(GOAL, 2100, 4)
    assert s.r(TORQUE, 1) == 1
    clock.advance(1)
    assert s.r(PRESENT, 4) == 2100


def test_a_hand_cannot_bend_a_servo_holding_torque(one):
    sim, s, clock = one
    s.w(TORQUE, 1, 1)
    with pytest.raises(TorqueOnError, match="servo 1 holds torque"):
        sim.servo(1).hand_set_angle(0.5)
    assert s.r(PRESENT, 4) == 2048
    s.w(TORQUE, 0, 1)
    sim.servo(1).hand_set_angle(math.pi / 2)
    assert s.r(PRESENT, 4) == 3072


def test_a_load_beyond_the_current_cap_trips_overload(one):
    sim, s, clock = one
    servo = sim.servo(1)
    s.w(MODE, 5, 1)
    s.w(GOAL_CURRENT, 350, 2)  # what the reference doll's motion uses
    s.w(TORQUE, 1, 1)
    servo.set_load_torque(0.1)  # 283 mA: held
    clock.advance(3 * servo.overload_after_s)
    assert s.r(CURRENT, 2) == round(0.1 / servo.kt_nm_per_ma) and s.r(HWERR, 1) == 0
    servo.set_load_torque(-0.3)  # 848 mA needed, 350 allowed
    clock.advance(0.5 * servo.overload_after_s)
    assert s.r(CURRENT, 2) == -350 and s.r(TORQUE, 1) == 1
    clock.advance(0.6 * servo.overload_after_s)
    assert s.r(HWERR, 1) == 0x20 and s.r(TORQUE, 1) == 0


def test_current_based_position_mode_counts_turns(one):
    sim, s, clock = one
    s.w(MODE, 5, 1)
    sim.servo(1).hand_set_shaft_ticks(2048 + 3 * 4096)
    s.w(GOAL, 2048 + 3 * 4096, 4)
    s.w(TORQUE, 1, 1)
    assert s.r(PRESENT, 4) == 2048 + 3 * 4096  # no single-turn reset outside mode 3
    s.w(GOAL, 2048 + 2 * 4096, 4)
    clock.advance(5)
    assert s.r(PRESENT, 4) == 2048 + 2 * 4096


def test_rewriting_the_goal_does_not_reset_the_overload_timer(one):
    sim, s, clock = one
    servo = sim.servo(1)
    servo.block(2300)
    s.w(TORQUE, 1, 1)
    s.w(GOAL, 3000, 4)
    for _ in range(4):
        clock.advance(0.3 * servo.overload_after_s)
        s.w(GOAL, 2990, 4)  # a host retrying its move, still into the obstacle
    assert s.r(HWERR, 1) == 0x20 and s.r(TORQUE, 1) == 0


def test_backing_off_the_obstacle_ends_the_stall(one):
    sim, s, clock = one
    servo = sim.servo(1)
    servo.block(2300)
    s.w(TORQUE, 1, 1)
    s.w(GOAL, 3000, 4)
    clock.advance(0.8 * servo.overload_after_s)
    s.w(GOAL, 2200, 4)
    clock.advance(0.8 * servo.overload_after_s)
    s.w(GOAL, 3000, 4)  # into it again: a fresh stall
    clock.advance(0.8 * servo.overload_after_s)
    assert s.r(HWERR, 1) == 0 and s.r(PRESENT, 4) == 2300


P_GAIN, I_GAIN = 84, 82


def test_a_loaded_servo_sags_as_its_position_p_gain_says(one):
    """e-manual: KPP = Position P Gain / 128; its output is mA (mode 5) or PWM (885 = 100 %, modes 3/4)."""
    sim, s, clock = one
    xl430 = Link(sim, 2)
    kt = 0.52 / 1470  # XL330 N m per mA at stall
    s.w(MODE, 5, 1)
    s.w(GOAL_CURRENT, 350, 2)
    s.w(TORQUE, 1, 1)
    sim.servo(1).set_load_torque(0.05)  # 141 mA to hold
    clock.advance(0.1)
    assert s.r(P_GAIN, 2) == 400
    assert s.r(PRESENT, 4) == round(2048 - (0.05 / kt) / (400 / 128))  # 45 ticks below the goal
    assert s.r(CURRENT, 2) == round(0.05 / kt)
    s.w(P_GAIN, 1600, 2)
    assert s.r(PRESENT, 4) == round(2048 - (0.05 / kt) / (1600 / 128))  # four times stiffer
    sim.servo(1).set_load_torque(-0.05)
    assert s.r(PRESENT, 4) == round(2048 + (0.05 / kt) / (1600 / 128))  # sags the other way
    s.w(I_GAIN, 100, 2)
    assert s.r(PRESENT, 4) == 2048  # an integral term holds the goal
    # XL430 in position mode: the PID gives PWM; at standstill the motor draws PWM/885 of stall current.
    xl430.w(TORQUE, 1, 1)
    sim.servo(2).set_load_torque(0.7)  # half its stall torque
    assert xl430.r(PRESENT, 4) == round(2048 - 0.5 * 885 / (640 / 128))
    sim.servo(2).set_load_torque(0.0)
    assert xl430.r(PRESENT, 4) == 2048


VOLTAGE = 144


def test_input_voltage_sags_with_the_whole_bus_current(make_sim, clock):
    """Present Input Voltage (0.1 V) = 5 V less 0.3 ohm x every servo's current (motor + 17 mA standby)."""
    sim = make_sim([(1, XL330), (2, XL330), (3, XL330)], clock=clock)
    links = [Link(sim, i) for i in (1, 2, 3)]
    kt = 0.52 / 1470
    at_rest = 5.0 - 0.3 * 3 * 0.017
    assert [s.r(VOLTAGE, 2) for s in links] == [round(at_rest * 10)] * 3
    for s in links[:2]:
        s.w(MODE, 5, 1)
        s.w(GOAL_CURRENT, 1750, 2)
        s.w(TORQUE, 1, 1)
    sim.servo(1).set_load_torque(0.35)  # ~990 mA
    sim.servo(2).set_load_torque(-0.35)  # the same, the other way: currents add up, whatever their sign
    sim.servo(3).set_load_torque(0.35)  # torque off: draws only its standby current
    holding = 5.0 - 0.3 * (2 * 0.35 / kt / 1000 + 3 * 0.017)
    assert [s.r(VOLTAGE, 2) for s in links] == [round(holding * 10)] * 3  # 4.4 V: every servo sees the sag
    assert sim.bus.fault("supply", "3.3")["kind"] == "supply"
    assert links[2].r(VOLTAGE, 2) == round((3.3 - 0.3 * (2 * 0.35 / kt / 1000 + 3 * 0.017)) * 10)
