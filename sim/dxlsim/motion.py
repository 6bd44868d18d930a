"""Motion profiles of X-series servos, in Present Position ticks.

Units on the wire: Profile Velocity in 0.229 rev/min, Profile Acceleration in
214.577 rev/min^2 (velocity-based profile, Drive Mode bit 2 = 0); with the
time-based profile (bit 2 = 1) Profile Velocity is the whole move's time in ms
and Profile Acceleration the acceleration time in ms.  Zero means "infinite":
here the servo's no-load speed and an instant change of speed.

A velocity-based move starts from the servo's present velocity (a goal
changed mid-move blends: speeds up, cruises, slows down; if the new goal is
behind, or too close to stop before, it first stops, then comes back).  A
time-based move starts from rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

VELOCITY_UNIT_RPM = 0.229  # one Profile/Present Velocity unit
ACCEL_UNIT_RPM2 = 214.577  # one Profile Acceleration unit


def velocity_unit_ticks_s(ticks_per_turn: int) -> float:
    """One Profile/Present Velocity unit in ticks/s, for a servo of ``ticks_per_turn``."""
    return VELOCITY_UNIT_RPM * ticks_per_turn / 60.0


def accel_unit_ticks_s2(ticks_per_turn: int) -> float:
    """One Profile Acceleration unit in ticks/s^2."""
    return ACCEL_UNIT_RPM2 * ticks_per_turn / 3600.0


@dataclass(frozen=True)
class Segment:
    """Constant acceleration ``a`` (ticks/s^2) from time ``t`` at position ``p``, velocity ``v``."""

    t: float
    p: float
    v: float
    a: float


@dataclass(frozen=True)
class Profile:
    """A move from ``start`` to ``goal``: consecutive segments, at rest on the goal from ``end_time``."""

    start: float
    goal: float
    t0: float
    end_time: float
    segments: tuple[Segment, ...]
    accelerated: bool  # False: a rectangular (instant speed change) profile

    @property
    def distance(self) -> float:
        return self.goal - self.start

    def at(self, now: float) -> tuple[float, float]:
        """(position ticks, velocity ticks/s) at time ``now``."""
        if not self.segments or now >= self.end_time:
            return self.goal, 0.0
        if now <= self.t0:
            return self.start, self.segments[0].v
        seg = self.segments[0]
        for s in self.segments:
            if s.t > now:
                break
            seg = s
        dt = now - seg.t
        return seg.p + seg.v * dt + 0.5 * seg.a * dt * dt, seg.v + seg.a * dt

    def shifted(self, dt: float) -> "Profile":
        """The same move ``dt`` seconds later (a change of clock)."""
        return replace(self, t0=self.t0 + dt, end_time=self.end_time + dt,
                       segments=tuple(replace(s, t=s.t + dt) for s in self.segments))


def _build(t0: float, start: float, goal: float, v_init: float, phases, accelerated: bool) -> Profile:
    """Profile from (duration s, acceleration) phases starting at velocity ``v_init``."""
    segments, t, p, v = [], t0, start, v_init
    for duration, acc in phases:
        if duration <= 0:
            continue
        segments.append(Segment(t, p, v, acc))
        p += v * duration + 0.5 * acc * duration * duration
        v += acc * duration
        t += duration
    return Profile(start, goal, t0, t, tuple(segments), accelerated)


def velocity_based(t0: float, start: float, goal: float, v_max: float, accel: float, v0: float = 0.0) -> Profile:
    """Move limited by speed ``v_max`` ticks/s and ``accel`` ticks/s^2 (inf: instant), from velocity ``v0``."""
    d = goal - start
    if v_max <= 0 or (d == 0 and v0 == 0):
        return _build(t0, start, goal, 0.0, [], False)
    if not math.isfinite(accel) or accel <= 0:
        return _build(t0, start, goal, math.copysign(v_max, d), [(abs(d) / v_max, 0.0)], False) if d else \
            _build(t0, start, goal, 0.0, [], False)
    a = accel
    s = math.copysign(1.0, d) if d else -math.copysign(1.0, v0)
    u = v0 * s  # speed towards the goal
    D = abs(d)
    if u < 0 or u * u / (2 * a) > D + 1e-9:  # moving away, or cannot stop in time: stop first
        t_stop = abs(v0) / a
        p_stop = start + v0 * t_stop / 2
        rest = velocity_based(t0 + t_stop, p_stop, goal, v_max, a)
        first = Segment(t0, start, v0, -math.copysign(a, v0))
        return Profile(start, goal, t0, rest.end_time, (first,) + rest.segments, True)
    if u <= v_max:
        v_peak = math.sqrt((2 * a * D + u * u) / 2)
        if v_peak <= v_max:  # triangle
            phases = [((v_peak - u) / a, s * a), (v_peak / a, -s * a)]
        else:
            cruise = D - (v_max * v_max - u * u) / (2 * a) - v_max * v_max / (2 * a)
            phases = [((v_max - u) / a, s * a), (cruise / v_max, 0.0), (v_max / a, -s * a)]
    else:  # faster than the new limit: slow down to it first
        cruise = D - (u * u - v_max * v_max) / (2 * a) - v_max * v_max / (2 * a)
        phases = [((u - v_max) / a, -s * a), (cruise / v_max, 0.0), (v_max / a, -s * a)]
    return _build(t0, start, goal, v0, phases, True)


def time_based(t0: float, start: float, goal: float, total_s: float, acc_s: float, v_cap: float) -> Profile:
    """Move from rest that takes ``total_s`` with ``acc_s`` of acceleration (capped at half).

    If that would need more than ``v_cap`` ticks/s, the motor goes at ``v_cap``
    and the move takes longer.
    """
    d = goal - start
    if total_s <= 0:
        return velocity_based(t0, start, goal, v_cap, math.inf)
    if d == 0:
        return _build(t0, start, goal, 0.0, [], False)
    acc_s = min(max(acc_s, 0.0), total_s / 2)
    if acc_s < 1e-6:  # below the servo's 1 ms resolution: no acceleration phase
        acc_s = 0.0
    s = math.copysign(1.0, d)
    v_peak = abs(d) / (total_s - acc_s)
    if v_peak > v_cap:
        return velocity_based(t0, start, goal, v_cap, v_cap / acc_s if acc_s > 0 else math.inf)
    if acc_s == 0:
        return _build(t0, start, goal, s * v_peak, [(total_s, 0.0)], False)
    a = v_peak / acc_s
    return _build(t0, start, goal, 0.0, [(acc_s, s * a), (total_s - 2 * acc_s, 0.0), (acc_s, -s * a)], True)
