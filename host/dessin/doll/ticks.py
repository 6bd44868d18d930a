"""Raw Present/Goal Position ticks <-> servo angles, through the calibration.

``angle = direction * (ticks - zero_ticks) * 2 pi / ticks_per_turn`` (the
servo model's, 4096 on the X series: data/dynamixel.toml), then shifted by
whole turns into the half turn around the middle of the servo's limits.

Why whole turns are dropped: with torque off an X-series servo counts whole
turns (Present Position can read 4096 k + r), and it falls back to a single
turn on power-up, reboot, torque-on in position mode or a change into position
mode (docs/REFERENCE.md). A doll joint never travels a
whole turn, so the turn count carries no information; the calibration stores
``zero_ticks`` as a single-turn value and every reading is reduced.

Goals are expressed in the servo's *present* turn: the goal ticks are the
present ticks plus the (limited) angle change, so a servo that reads
4096 k + r is never sent to the other end of a turn.

Arrays batch over servos: ``ticks`` and angles are ``(..., n)`` in the
doll's bus order.
"""

from __future__ import annotations

import numpy as np

from dessin.doll.description import Doll


class Ticks:
    """The calibration of one doll, as arrays."""

    def __init__(self, doll: Doll):
        self.zero = np.array([s.zero_ticks for s in doll.servos], dtype=float)
        self.direction = np.array([s.direction for s in doll.servos], dtype=float)
        self.per_turn = np.array([s.spec.ticks_per_turn for s in doll.servos], dtype=np.int64)
        self.rad_per_tick = 2.0 * np.pi / self.per_turn
        self.limits = doll.limits
        self.mid = self.limits.mean(-1)

    def angles(self, ticks) -> np.ndarray:
        """Raw ticks (any turn) -> servo angles (rad) within half a turn of the limits' middle."""
        a = self.direction * (np.asarray(ticks, dtype=float) - self.zero) * self.rad_per_tick
        return self.mid + (a - self.mid + np.pi) % (2.0 * np.pi) - np.pi

    def goal_ticks(self, angles, present_ticks) -> np.ndarray:
        """Servo angles -> Goal Position ticks in each servo's present turn, the
        angles first clamped to the calibrated limits."""
        present_ticks = np.asarray(present_ticks, dtype=float)
        target = np.clip(np.asarray(angles, dtype=float), self.limits[:, 0], self.limits[:, 1])
        delta = (target - self.angles(present_ticks)) / self.rad_per_tick * self.direction
        return np.rint(present_ticks + delta).astype(np.int64)

    def single_turn_ticks(self, angles) -> np.ndarray:
        """Servo angles -> single-turn ticks (0..ticks per turn - 1), e.g. for Min/Max Position Limit."""
        t = self.zero + self.direction * np.asarray(angles, dtype=float) / self.rad_per_tick
        return np.rint(t).astype(np.int64) % self.per_turn
