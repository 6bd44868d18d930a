"""The doll loop: pose by hand, press, get a suggestion, see the doll take it.

One cycle of :meth:`Session.cycle`:
    torque off -> wait for a press (the board's Press Count; Enter without a
    board; the reading that saw it is the pose) -> record "captured" ->
    refuse a pose no body takes (doll/plausible.py: a calibration gone wrong) ->
    optimize, while a thread sets LED busy and holds the doll still (Goal =
    Present, torque on) -> refuse a suggestion no better than the capture ->
    move (safe motion, by way of intermediate goals where the straight path
    would pass a limb through the body: doll/path.py) -> verify -> record
    "suggested" (only a pose the doll reached) -> LED done.
Then the doll holds the suggestion until the next press, which releases
torque so the user can pose again; ``cycles`` ends there. A double press (a
second press within DOUBLE_PRESS_S) instead moves it, by the same safe motion,
to the next of up to ALTERNATIVES distinct valid suggestions of the captured
pose (:mod:`dessin.optimize.alternatives`, found in the background from the
moment the doll holds the suggestion), wrapping round; each one reached is
recorded as "suggested" with its ``alternative`` rank. A suggestion that is
not valid (:mod:`dessin.optimize.feasibility`) is not taken: the doll holds the
captured pose, the loop says why, and the next press releases it.

Any fault (hardware error, lost servo, blocked joint) or Ctrl-C: torque off,
LED error, the stage report so far, and :class:`~dessin.doll.bus.DollFault` (or
KeyboardInterrupt) to the caller, which exits non-zero. History records are
durable as soon as they are written, so nothing already captured is lost.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from dessin.model import scene as scenes
from dessin.model.volume import body_volume
from dessin.doll.search import alternatives_for, prepare_for, suggest
from dessin.optimize.nlp import ProgramSettings
from dessin.doll.history import History
from dessin.doll.link import LED_BUSY, LED_DONE, LED_ERROR, LED_IDLE, DollLink
from dessin.doll.drive_settings import configure
from dessin.doll.motion import MoveResult, NotArrived, hold_still
from dessin.doll.path import Plan, move_clear
from dessin.doll.plausible import pose_problem, refuse, suggestion_problem
from dessin.model.pose import Pose
from dessin.optimize.methods import Optimizer, Suggestion
from dessin.optimize.suggestion import headline
from dessin.stopping import uninterrupted

PRESS_POLL_S = 0.005
DOUBLE_PRESS_S = 0.6  # a second press this soon after the first is a double press
PRESS_COUNT_MODULUS = 1 << 16  # the board's Press Count is two bytes
ALTERNATIVES = 3  # how many suggestions a double press steps through
WARM_START_DEG = 10.0


@dataclass
class CycleReport:
    stages_s: dict[str, float] = field(default_factory=dict)  # read, optimize, move, ...
    press_to_first_motion_s: float | None = None
    captured: Pose | None = None
    captured_angles: np.ndarray | None = None  # the servo angles (rad, bus order) at the capture
    suggestion: Suggestion | None = None  # the optimizer's, its servo angles the doll's goals
    move: MoveResult | None = None
    route: Plan | None = None  # the path's check against the body's volume (doll/path.py)
    scene: str = ""
    refused: str | None = None  # why the suggestion was not valid: the doll held the captured pose

    @property
    def suggested(self) -> Pose | None:
        return self.suggestion.pose if self.suggestion is not None else None

    def lines(self) -> list[str]:
        out = [f"scene: {self.scene}"]
        out += [f"  {k:<22} {v * 1000:8.1f} ms" for k, v in self.stages_s.items()]
        if self.press_to_first_motion_s is not None:
            out.append(f"  {'press -> first motion':<22} {self.press_to_first_motion_s * 1000:8.1f} ms")
        if self.suggested is not None and self.suggested.report:
            r = self.suggested.report
            out.append(headline(r))
        if self.move is not None:
            errs = self.move.joint_error_deg
            worst = max(errs, key=errs.get) if errs else None
            out.append("arrival error (deg): " + ", ".join(f"{j} {e:.2f}" for j, e in errs.items()))
            if worst:
                out.append(f"worst joint: {worst} {errs[worst]:.2f} deg")
            if self.route is not None and len(self.route.goals) > 1:
                out.append(f"by way of {len(self.route.goals) - 1} intermediate goal(s), "
                           f"{', '.join(self.route.moved)} out of the way: the straight path passed "
                           + "; ".join(self.route.through))
            if self.move.clamped:
                out.append(self.move.clamped_line())
            if self.move.not_arrived:
                out.append("did not arrive (blocked?): " + "; ".join(self.move.not_arrived))
            held = self.move.hold_current_ma
            if held:
                worst = max(held, key=held.get)
                out.append(f"holding current: worst {worst} {held[worst]} mA of the {self.move.current_cap_ma:.0f} mA "
                           f"Goal Current cap; median {np.median(list(held.values())):.0f} mA")
        return out


class InBackground(threading.Thread):
    """``fn()`` on a thread; :meth:`result` waits for it and returns its value or raises its error."""

    def __init__(self, fn):
        super().__init__(name="dessin-bus", daemon=True)
        self.fn, self.value, self.error = fn, None, None
        self.start()

    def run(self):
        try:
            self.value = self.fn()
        except BaseException as e:  # handed to the caller by result()
            self.error = e

    def result(self):
        self.join()
        if self.error is not None:
            raise self.error
        return self.value


class Session:
    def __init__(self, link: DollLink, history: History, scene: scenes.Scene, *, method: str = "fast",
                 seed: int = 0, log=None, enter_key=None, confirm_eeprom=None):
        self.link = link
        self.history = history
        self.scene = scene
        self.method = method
        self.seed = seed
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.enter_key = enter_key or (lambda: sys.stdin.readline())
        self.confirm_eeprom = confirm_eeprom  # drive_settings.configure's: None refuses EEPROM writes
        self.last_press = None
        self.press_reading = None  # the reading that saw the press (None: the Enter key, or used)
        self.holding: InBackground | None = None  # the bus work that runs while the optimizer thinks
        self.last_suggested: Pose | None = None
        # every press's suggestion: solvers built once (before the press, for whatever pose the
        # user makes near the one the doll is in: ProgramSettings.reuse_wider), warm starts
        self.optimizer = Optimizer(ProgramSettings(reuse_wider=True), progress=self.log)

    # --- the button ---

    def arm(self) -> None:
        """Remember the press counter so the next wait sees only new presses."""
        self.last_press = self.link.read().press_count

    def wait_press(self) -> float:
        """Block until a new press; returns perf_counter when it was seen."""
        if self.link.doll.button_id is None:
            self.enter_key()
            return time.perf_counter()
        while True:
            reading = self.link.read()
            if reading.press_count != self.last_press:
                self.last_press = reading.press_count
                self.press_reading = reading  # the pose at the press: capture needs no second round trip
                return time.perf_counter()
            time.sleep(PRESS_POLL_S)

    def wait_presses(self) -> int:
        """Block until a new press, then count it and the presses within DOUBLE_PRESS_S
        after it (the Enter key, without a board: 1)."""
        before = self.last_press
        t = self.wait_press()
        if before is None:
            return 1
        while time.perf_counter() - t < DOUBLE_PRESS_S:
            time.sleep(PRESS_POLL_S)
            self.last_press = self.link.read().press_count
        return (self.last_press - before) % PRESS_COUNT_MODULUS

    # --- one cycle ---

    def warm_start(self, captured: Pose) -> Pose | None:
        """The previous suggestion, when the user only nudged it (every angle within
        WARM_START_DEG): the optimizer starts there instead of from scratch."""
        last = self.last_suggested
        if last is None or [c.body for c in last.contacts] != [c.body for c in captured.contacts]:
            return None
        if np.rad2deg(np.abs(last.joints - captured.joints).max()) > WARM_START_DEG:
            return None
        return captured.with_angles(root_position=last.root_position, joints=last.joints)

    def capture(self) -> tuple[Pose, np.ndarray]:
        reading, self.press_reading = self.press_reading or self.link.read(), None
        joints = self.link.joints(reading.angles)
        pose = scenes.place(joints, self.scene, self.link.doll.model, name="captured from the doll")
        return pose, reading.angles

    def prepare(self) -> None:
        """Build the optimizer for poses like the one the doll is in now (the same bodies
        touching), before the first prompt: the press then waits only for the solve."""
        pose, angles = self.capture()
        prepare_for(self.optimizer, pose, self.link.map, angles)
        body_volume(self.link.doll.model)  # the path check's spheres: made now, not after the press

    def cycle(self, report: CycleReport, t_press: float) -> CycleReport:
        link = self.link
        report.scene = self.scene.source
        t = time.perf_counter()
        captured, angles = self.capture()
        report.captured, report.captured_angles = captured, angles
        self.history.append("captured", captured)
        report.scene = scenes.describe(captured, self.scene)
        report.stages_s["read"] = time.perf_counter() - t
        if (problem := pose_problem(captured, link.doll.model)) is not None:
            raise refuse(problem)  # before torque on: a doll calibrated wrong does not even hold

        # The bus work before a move (LED busy, Goal = Present, torque on) runs while the
        # optimizer thinks: behind a U2D2's latency timer each round trip costs up to 16 ms.
        self.holding = holding = InBackground(lambda: (link.led(LED_BUSY), hold_still(link))[1])
        t = time.perf_counter()
        warm = self.warm_start(captured)
        suggestion = suggest(self.optimizer, captured, link.map, angles, method=self.method, seed=self.seed,
                             warm_start=warm)
        suggested, target = suggestion.pose, suggestion.servo_angles
        held = holding.result()
        if (problem := suggestion_problem(suggestion.report)) is not None:
            raise refuse(problem)  # no body pose: torque off, not held (an invalid suggestion of a body pose is)
        suggested.name = "suggested for the doll"
        report.suggestion = suggestion
        report.stages_s["optimize"] = time.perf_counter() - t
        if not suggested.report["valid"]:
            # no move and no "suggested" record (a record is written only for a step that happened):
            # the doll goes on holding what was captured, and the loop says why
            report.refused = suggested.report["invalid_reason"]
            link.led(LED_DONE)
            return report
        t = time.perf_counter()
        result, report.route = move_clear(link, target, held=held)
        report.move = result
        report.stages_s["move"] = result.t_done - t
        if result.t_first_motion is not None:
            report.press_to_first_motion_s = result.t_first_motion - t_press
        if not result.ok:
            raise NotArrived("did not arrive (blocked?): " + "; ".join(result.not_arrived))
        # recorded once the doll stands in it: a move cut short (a fault, Ctrl-C) is a step that did not happen
        self.last_suggested = suggested
        self.history.append("suggested", suggested)
        link.led(LED_DONE)
        return report

    def hold(self, report: CycleReport) -> InBackground | None:
        """Hold the suggestion until a single press; each double press moves to the next alternative.
        Returns the search for them (the caller releases the doll, then waits for it to end: the
        optimizer is one thread's at a time)."""
        finding, released = None, threading.Event()
        if self.method == "fast" and self.link.doll.button_id is not None:
            # the doll's suggestion is alternative 1 (not solved again); released: the search
            # ends after the solve under way, so the next press need not wait for the rest
            finding = InBackground(lambda: alternatives_for(self.optimizer, report.captured, self.link.map,
                                                            report.captured_angles, ALTERNATIVES, seed=self.seed,
                                                            first=report.suggestion, stop=released.is_set))
        self.log("holding the suggested pose; press again to release"
                 + (", twice quickly for the next alternative" if finding else ""))
        shown = 0
        try:
            while self.wait_presses() >= 2 and finding is not None:
                found = finding.result()
                if len(found) < 2:
                    self.log("no other valid suggestion of this pose; press again to release")
                    continue
                shown = (shown + 1) % len(found)
                self.take_alternative(found[shown], len(found))
        finally:  # released, or a fault or Ctrl-C
            released.set()
        return finding

    def take_alternative(self, alternative: Suggestion, count: int) -> None:
        """Move to ``alternative`` by the safe motion; recorded once the doll stands in it."""
        pose = alternative.pose
        rank, objective = alternative.report["alternative"], alternative.report["objective_after"]
        self.link.led(LED_BUSY)
        result, _ = move_clear(self.link, alternative.servo_angles)
        if not result.ok:
            raise NotArrived("did not arrive (blocked?): " + "; ".join(result.not_arrived))
        pose.name = "suggested for the doll"
        self.history.append("suggested", pose, alternative=rank)
        self.last_suggested = pose
        self.link.led(LED_DONE)
        worst = max(result.joint_error_deg.values(), default=0.0)
        self.log(f"alternative {rank} of {count}, objective {objective:.1f} (worst arrival error {worst:.2f} deg): "
                 "holding it; press again to release, twice quickly for the next")

    def run(self, *, cycles: int | None = None, on_report=None) -> list[CycleReport]:
        """The loop, ``cycles`` times (None: until stopped); returns the cycle reports (raises on
        faults, torque off first)."""
        link = self.link
        reports = []
        try:
            link.torque(False)
            configure(link, self.confirm_eeprom)
            link.led(LED_IDLE)
            self.arm()
            if self.method == "fast":
                self.prepare()
            while True:
                self.log("pose the doll, then press the button" + (" (Enter)" if link.doll.button_id is None else ""))
                t_press = self.wait_press()
                report = CycleReport()
                reports.append(report)
                try:
                    self.cycle(report, t_press)
                finally:
                    if on_report:
                        on_report(report)
                if report.refused:
                    self.log(f"no valid suggestion: {report.refused}; holding the captured pose, press again to release")
                    self.wait_press()
                    finding = None
                else:
                    finding = self.hold(report)
                link.torque(False)
                link.led(LED_IDLE)
                if finding is not None:
                    finding.join()
                if len(reports) == cycles:
                    return reports
        except BaseException:  # a fault, Ctrl-C or a bug: never leave torque on
            with uninterrupted():  # a second Ctrl-C only hurries it (dessin.stopping)
                if self.holding is not None:
                    self.holding.join()  # the bus is one thread's at a time
                link.torque_off_best_effort()
                link.led(LED_ERROR)
            raise
