"""Safe motion: the doll moves itself to a pose without hurting anyone.

The sequence of :func:`move`:
1. with torque off, each servo is set up (:func:`dessin.doll.drive_settings.configure`): in EEPROM, and only
   where they differ and the user confirmed, Return Delay Time 0, current-based position
   mode (XL330; extended position for XL430) and the time-based profile bit of Drive
   Mode; in RAM a stiffer Position P Gain (XL330: less sag under load) and a Goal
   Current cap (doll file, [motion]);
2. Goal Position = Present Position (a trusted reading, doll/plausible.py, clamped to the
   limits), read back, *then* torque on: no jump;
3. goals are the target servo angles clamped to the calibrated limits, in
   each servo's present turn (ticks.py);
4. one duration for all (Profile Velocity in ms: the largest move at the
   speed cap, at least ``min_duration_s``), so every joint arrives together;
5. progress is watched (every reading checks the Alert bits) until all arrive
   or the profile's time plus a margin has passed;
6. the final pose is verified: every servo within ``tolerance_deg``; joints
   that did not arrive are named (blocked).

Faults raise :class:`~dessin.doll.bus.DollFault`; :class:`NotArrived` for a
blocked joint. The caller (session.py) turns torque off and exits non-zero.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from dessin.doll.bus import DollFault
from dessin.doll.link import DollLink
from dessin.doll.servo_angles import chain_rotation

POLL_S = 0.01  # between progress readings
MOTION_TICKS = 3  # a servo counts as moving once it left its start by this much
PROFILE_AND_GOAL = ("profile_acceleration", "profile_velocity", "goal_position")  # consecutive in the table


class NotArrived(DollFault):
    """Joints that did not reach their goals (blocked by a hand or an obstacle)."""


@dataclass
class MoveResult:
    goal_angles: np.ndarray  # (n,) rad, after clamping to the limits
    final_angles: np.ndarray  # (n,) rad
    duration_s: float  # the profile's planned time
    t_goals_sent: float  # perf_counter when the goals went out
    t_first_motion: float | None  # perf_counter of the first reading that showed motion
    t_done: float  # perf_counter when the watch ended
    clamped: list[str] = field(default_factory=list)  # servos whose target lay outside their limits
    joint_error_deg: dict[str, float] = field(default_factory=dict)  # per joint, rotation angle between goal and final
    not_arrived: list[str] = field(default_factory=list)  # "elbow_l (servo 10, Y: 14.2 deg short)"
    hold_current_ma: dict[str, int] = field(default_factory=dict)  # |Present Current| holding the pose, by servo label
    current_cap_ma: float = 0.0  # the Goal Current cap it holds with

    @property
    def ok(self) -> bool:
        return not self.not_arrived

    def clamped_line(self) -> str | None:
        """The servos held at a calibrated limit short of their target, in one line (None: none)."""
        return "clamped to the limits, short of the target: " + "; ".join(self.clamped) if self.clamped else None


def plan_duration(link: DollLink, start, goal) -> float:
    m = link.doll.motion
    largest = float(np.max(np.abs(np.asarray(goal) - np.asarray(start)))) if len(start) else 0.0
    return max(float(m["min_duration_s"]), largest / np.deg2rad(m["speed_cap_deg_s"]))


def joint_errors(link: DollLink, goal, final) -> dict[str, float]:
    """Per joint: the angle (deg) of the rotation between its goal and final orientation."""
    out = {}
    for joint, idx in link.doll.chains.items():
        axes = "".join(link.doll.servos[i].axis for i in idx)
        rg = chain_rotation(axes, np.asarray(goal)[idx])
        rf = chain_rotation(axes, np.asarray(final)[idx])
        c = (np.trace(rg.T @ rf) - 1.0) / 2.0
        out[joint] = float(np.rad2deg(np.arccos(np.clip(c, -1.0, 1.0))))
    return out


def hold_still(link: DollLink):
    """Goal = Present (a trusted reading, clamped to the limits), read back, then torque on: the
    doll holds the pose it stands in. Returns the reading: :func:`move` ``held=`` it starts from
    (the loop does this while it optimizes, so these round trips are not between the press and
    the first motion)."""
    start = link.read_trusted()
    goal = link.ticks.goal_ticks(start.angles, start.ticks)
    link.write_item("goal_position", dict(zip(link.servo_ids, goal.tolist())), signed=True)
    link.torque(True)
    return start


def move(link: DollLink, target_angles, *, torque_on: bool = True, held=None, stop=None) -> MoveResult:
    """Move every servo to ``target_angles`` (rad, bus order) and verify. ``held``: the reading
    :func:`hold_still` returned (torque is on already): the profile and the goal then go out
    together in one Sync Write. ``stop()`` true ends the watch early (the window closing: its
    torque off should not wait for the arrival)."""
    doll, ids = link.doll, link.servo_ids
    m = doll.motion
    target = np.asarray(target_angles, dtype=float)
    lo, hi = link.ticks.limits[:, 0], link.ticks.limits[:, 1]
    clamped = [doll.servos[k].label for k in np.flatnonzero((target < lo - 1e-9) | (target > hi + 1e-9))]

    # Round trips are what a U2D2's latency timer makes slow (16 ms each by
    # default): the profile and Goal = Present go out in one Sync Write of the
    # three consecutive items, verified by one Sync Read, before torque on.
    start = held if held is not None else link.read_trusted()
    goal_ticks = link.ticks.goal_ticks(target, start.ticks)
    goal = link.ticks.angles(goal_ticks)
    duration = plan_duration(link, start.angles, goal)
    ms = int(round(duration * 1000))
    first = link.ticks.goal_ticks(start.angles, start.ticks) if torque_on and held is None else goal_ticks
    link.write_block(PROFILE_AND_GOAL, {i: [ms // 4, ms, int(t)] for i, t in zip(ids, first)})
    if torque_on and held is None:
        link.torque(True)
        link.write_item("goal_position", dict(zip(ids, goal_ticks.tolist())), signed=True)
    t_sent = time.perf_counter()

    tol_ticks = np.deg2rad(m["tolerance_deg"]) / link.ticks.rad_per_tick
    deadline = t_sent + duration + float(m["timeout_margin_s"])
    t_first = None
    now = link.read()
    while True:
        if t_first is None and np.any(np.abs(now.ticks - start.ticks) >= MOTION_TICKS):
            t_first = time.perf_counter()
        t_now = time.perf_counter()
        # Arrived: the profile is over and every servo is within the tolerance
        # (before the profile's end a servo can pass within it and go on).
        arrived = np.all(np.abs(now.ticks - goal_ticks) <= tol_ticks) and t_now >= t_sent + duration
        if arrived or t_now > deadline or (stop is not None and stop()):
            break
        time.sleep(POLL_S)
        now = link.read()
    t_done = time.perf_counter()

    final = now.angles
    result = MoveResult(goal, final, duration, t_sent, t_first, t_done, clamped, joint_errors(link, goal, final))
    if torque_on:
        result.hold_current_ma = {doll.label(i): abs(v) for i, v in link.currents().items()}
        result.current_cap_ma = float(m["goal_current_ma"])
    short = np.abs(final - goal) > np.deg2rad(m["tolerance_deg"])
    for k in np.flatnonzero(short):
        s = doll.servos[k]
        result.not_arrived.append(f"{s.joint} ({s.label}: {np.rad2deg(abs(final[k] - goal[k])):.1f} deg short)")
    return result
