"""What the doll loop believes: a reading it may turn into a goal, a pose it may act on.

A reading becomes a goal (Goal Position = Present Position before torque on,
the turn a move's goals are taken in). One with a corrupted position that still
passed CRC-16, or from a doll calibrated wrong, must not: :class:`ReadingCheck`
names a servo whose reading lies past its calibrated limits (beyond a small
margin), or further from its previous reading than the servo can turn in the
time between (its no-load speed, data/dynamixel.toml's physics, plus a margin)
unless the next reading confirms the jump. The link reads again; the rules
are data/plausible.toml.

A captured pose is acted on only if it is a body pose: :func:`pose_problem`
(joints far past the body model's ranges of motion) before the optimizer,
:func:`suggestion_problem` (an objective no body pose has) before the move. Either is an
:class:`ImplausiblePose`: the loop moves nothing and turns torque off.
"""

from __future__ import annotations

import functools
import tomllib
from importlib import resources

import numpy as np

from dessin import servo_models
from dessin.doll.bus import DollFault
from dessin.doll.description import Doll
from dessin.model.body import AXES
from dessin.model.pose import Pose

CHECK_HINT = "the calibration looks wrong: check it with `dessin calibrate check` (and `dessin calibrate` to redo it)"


class ImplausiblePose(DollFault):
    """The captured pose (or its suggestion) is no body pose: nothing moved."""


@functools.cache
def rules() -> dict:
    return tomllib.loads(resources.files("dessin").joinpath("data/plausible.toml").read_text(encoding="utf-8"))


class ReadingCheck:
    """Per servo, whether a reading (rad, bus order, at time ``t`` s) is one to believe."""

    def __init__(self, doll: Doll, limits):
        r = rules()["reading"]
        self.labels = [s.label for s in doll.servos]
        self.limits = np.asarray(limits, dtype=float)
        self.margin = np.deg2rad(r["limit_margin_deg"])
        rpm = np.array([servo_models.model(s.model).no_load_speed_rpm for s in doll.servos], dtype=float)
        self.speed = r["speed_margin"] * rpm * 2 * np.pi / 60  # rad/s
        self.slack = np.deg2rad(r["speed_slack_deg"])
        self.tries = int(r["tries"])
        self.previous: tuple[np.ndarray, float] | None = None  # the last reading believed
        self.jumped: tuple[np.ndarray, float] | None = None  # the last one that was too far from it

    def problems(self, angles, t: float) -> list[str]:
        """One line per servo not to believe (empty: all plausible). A believed reading becomes the
        one the next is compared with. A jump read twice alike is believed: the doll was moved (by
        hand, torque off, or the simulator's hand), where a corrupted reply comes once."""
        a = np.asarray(angles, dtype=float)
        out = [f"{self.labels[k]} reads {np.rad2deg(a[k]):.1f} deg, past its limits "
               f"[{np.rad2deg(self.limits[k, 0]):.1f}, {np.rad2deg(self.limits[k, 1]):.1f}]"
               for k in np.flatnonzero((a < self.limits[:, 0] - self.margin) | (a > self.limits[:, 1] + self.margin))]
        if self.previous is not None:
            far = self._too_far(a, t, self.previous)
            if self.jumped is not None and not self._too_far(a, t, self.jumped).any():
                far[:] = False
            self.jumped = (a, t) if far.any() else None
            before, t0 = self.previous
            out += [f"{self.labels[k]} reads {np.rad2deg(a[k] - before[k]):+.1f} deg from its reading {t - t0:.3f} s "
                    f"before, faster than it can turn" for k in np.flatnonzero(far)]
        if not out:
            self.previous = (a, t)
        return out

    def _too_far(self, a: np.ndarray, t: float, then: tuple[np.ndarray, float]) -> np.ndarray:
        before, t0 = then
        return np.abs(a - before) > self.speed * max(t - t0, 0.0) + self.slack


def _beyond_range(joints, model) -> np.ndarray:
    """(18, 3) rad each joint axis lies past the body model's range (a hinge's locked axes: past 0)."""
    rng = model.joint_range
    past = np.maximum(rng[..., 0] - joints, joints - rng[..., 1])
    return np.where(model.locked, np.abs(joints), np.maximum(past, 0.0))


def pose_problem(pose: Pose, model) -> str | None:
    """Why ``pose`` is no body pose (joints far past their ranges), or None."""
    past = np.rad2deg(_beyond_range(pose.joints, model))
    far = np.argwhere(past > rules()["pose"]["beyond_range_deg"])
    if not len(far):
        return None
    names = [f"{model.joint_names[j]} {AXES[a]} {past[j, a]:.0f} deg" for j, a in far]
    return f"the captured pose is no body pose, its joints past their range of motion: {', '.join(names)}"


def suggestion_problem(report: dict) -> str | None:
    """Why the captured pose is no body pose, judged by its objective (the optimizer's report), or
    None. A suggestion worse than the capture is the optimizer's own verdict (report["valid"]):
    the loop holds the capture then, a body pose, instead of stopping."""
    before = report["objective_before"]
    if before > rules()["pose"]["objective_max"]:
        return f"the captured pose is no body pose, its objective {before:.2g} (a body's: below {rules()['pose']['objective_max']:.0e})"
    return None


def refuse(problem: str) -> ImplausiblePose:
    return ImplausiblePose(f"nothing moved: {problem}; {CHECK_HINT}")
