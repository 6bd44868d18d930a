"""The suggestion that follows the user: re-optimised in the background.

:class:`LiveSuggester` takes the latest input pose from the window
(:meth:`submit`, never blocking) and keeps a suggestion for it. A worker
thread waits for a pose that differs from the last one it solved (by more
than ``tolerance`` in any joint angle, radians, or in the root position, m)
and has stayed still for ``settle`` seconds (default 0: the suggestion follows
the pose while it moves, a warm re-solve takes milliseconds), then runs the
optimizer in a separate *process* (:class:`SolverProcess`, so the window's
frames are not starved of the interpreter lock), warm-started from the
previous suggestion's iterate (DESIGN: "re-optimized from the last solution";
the solver process keeps one :class:`~dessin.optimize.methods.Optimizer`,
with that solution's forces and multipliers, so the re-solve is warm in both).
:meth:`request` (the window's O key) asks for a fresh, cold-started solve of
the current pose.

The statics of what is shown, for the arrows and colours: the suggestion's
come with it from the solver process; the input's, while nothing is
suggested yet, are computed in the worker thread a few times a second.

``optimize`` is injectable (any ``f(optimizer, pose, warm_start) ->
Suggestion``, picklable when the solver has its own process); the default is
:func:`default_optimize`.
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
import time
from dataclasses import dataclass

import numpy as np

from dessin.optimize.objective import PoseStatics, pose_statics
from dessin.model.pose import Pose


INPUT_STATICS_PERIOD_S = 0.3  # how often the input's statics are refreshed before any suggestion
LOOK_PERIOD_S = 1 / 60  # the worker looks for a new pose at most this often: twice the 30 Hz it must follow
# A warm re-solve stops after this many IPOPT iterations (a step that passes parts near others
# can take a hundred); an unfinished step is continued, warm, until one converges (at most
# LIVE_MAX_STEPS in a row). Measured while an arm swings (docs/optimizer.md): a step from the last
# suggestion takes a median 12 iterations; at 8 half the steps were cut short above their input
# and showed the input instead of a suggestion.
LIVE_MAX_ITER = 30
LIVE_MAX_STEPS = 50
UNFINISHED = "Maximum_Iterations_Exceeded"


def default_optimize(optimizer, pose: Pose, warm_start: Pose | None):
    """``optimizer``'s fast method: from the previous suggestion in steps of LIVE_MAX_ITER
    iterations when there is one, else to convergence."""
    from dessin.optimize.methods import FastSettings

    return optimizer.suggest(pose, method="fast", warm_start=warm_start,
                             fast_settings=FastSettings(warm_max_iter=LIVE_MAX_ITER))


class Solver:
    """Suggestions in the calling thread from an Optimizer of its own: ``suggest(pose, warm_start)``
    -> (the Suggestion, the statics of its pose); ``alternatives(pose, k)`` -> ``(pose, statics)``
    of each of up to ``k`` distinct valid suggestions, best first."""

    def __init__(self, optimize):
        from dessin.optimize.methods import Optimizer  # not at import: the window's start-up

        self.optimize = optimize
        # Programs that keep apart only what is near (not ProgramSettings.reuse_wider): a dragged
        # limb that comes near another part costs one build (0.3-0.5 s), but every step in a
        # wider program cost more (measured while an arm swings: 11 steps a second, half of them
        # cut short, against 14 a second, all but 1 in 140 converged).
        self.optimizer = Optimizer()

    def suggest(self, pose: Pose, warm: Pose | None):
        result = self.optimize(self.optimizer, pose, warm)
        return result, _safe_statics(self.optimizer.statics, pose, result.pose)

    def alternatives(self, pose: Pose, k: int):
        from dessin.optimize.alternatives import alternatives

        return [(alt.pose, _safe_statics(self.optimizer.statics, pose, alt.pose))
                for alt in alternatives(pose, k, optimizer=self.optimizer)]

    def close(self) -> None:
        """Nothing to stop: it solves in the caller's thread."""


class SolverProcess:
    """A :class:`Solver` in a process of its own for the whole session (one Optimizer: its
    solvers built once, its warm state kept), with the same methods."""

    def __init__(self, optimize):
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child, optimize), name="dessin-solver", daemon=True)
        self._process.start()
        child.close()

    def suggest(self, pose: Pose, warm: Pose | None):
        return self._ask("suggest", pose, warm)

    def alternatives(self, pose: Pose, k: int):
        return self._ask("alternatives", pose, k)

    def _ask(self, method: str, *args):
        try:
            self._conn.send((method, args))
            ok, value = self._conn.recv()
        except (EOFError, OSError):
            raise RuntimeError("the solver process ended") from None
        if not ok:
            raise value
        return value

    def close(self) -> None:
        # A solve may be minutes from done: stop its process rather than wait for it.
        self._process.terminate()
        self._process.join(timeout=2.0)
        self._conn.close()


def _serve(conn, optimize) -> None:
    """The solver process: one request at a time until the window's end of the pipe closes."""
    # Ctrl-C reaches the whole process group: the window acts on it and ends this process.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    solve = Solver(optimize)
    while True:
        try:
            method, args = conn.recv()
        except EOFError:
            return
        try:
            reply = (True, getattr(solve, method)(*args))
        except Exception as e:  # noqa: BLE001 - the window shows it and goes on
            reply = (False, e)
        conn.send(reply)


@dataclass
class Snapshot:
    input: Pose | None  # the input the suggestion belongs to
    suggestion: Pose | None
    statics: PoseStatics | None  # of the suggestion (else of the latest input)
    statics_of_input: Pose | None  # the input pose whose statics are shown when there is no suggestion
    busy: bool
    seconds: float | None  # the last solve's duration
    solves: int
    error: str | None
    alternatives: tuple = ()  # ((pose, statics), ...) of alternatives_input, best first
    alternatives_input: Pose | None = None


def changed(a: Pose | None, b: Pose | None, tolerance: float) -> bool:
    if a is None or b is None:
        return a is not b
    return bool(
        np.max(np.abs(a.joints - b.joints)) > tolerance
        or np.max(np.abs(a.root_position - b.root_position)) > tolerance * 0.1
        or np.max(np.abs(a.root_rotation - b.root_rotation)) > tolerance
    )


class LiveSuggester:
    def __init__(
        self,
        optimize=default_optimize,
        *,
        tolerance: float = np.deg2rad(1.0),
        settle: float = 0.0,
        auto: bool = True,
        use_process: bool = True,
    ):
        self.settle = settle
        self.tolerance = tolerance
        self.auto = auto
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._latest: Pose | None = None
        self._fresh = False
        self._alternatives_k = 0  # alternatives asked for (0: none)
        self._stop = False
        self._snap = Snapshot(None, None, None, None, False, None, 0, None)
        self._steps = 0  # unfinished warm steps in a row on the same input
        self._continue: Pose | None = None  # where the next warm step starts (see _solve)
        # The solver process runs at the window's priority: at nice 10 it waited behind every
        # other program on a shared 2-core machine (measured in docs/optimizer.md).
        self._in_process = use_process
        self._solver = SolverProcess(optimize) if use_process else Solver(optimize)
        self._thread = threading.Thread(target=self._run, name="dessin-suggest", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------ window side

    def submit(self, pose: Pose) -> None:
        """The latest input pose (cheap; the worker picks it up when free)."""
        with self._wake:
            if pose is not self._latest:
                self._latest = pose
                self._wake.notify()

    def request(self) -> None:
        """Solve the latest pose now, from scratch (the O key)."""
        with self._wake:
            self._fresh = True
            self._wake.notify()

    def ask_alternatives(self, k: int) -> None:
        """Find up to ``k`` distinct valid suggestions of the latest pose (the window's A key);
        they come in the snapshot's ``alternatives``."""
        with self._wake:
            self._alternatives_k = k
            self._wake.notify()

    def snapshot(self) -> Snapshot:
        with self._lock:
            return self._snap

    def wait_idle(self, timeout: float) -> bool:
        """Block until no solve is pending (tests, --frames runs)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                pending = self._fresh or self._alternatives_k or (self.auto and (changed(self._snap.input, self._latest, self.tolerance)
                                                         or self._unfinished(self._snap)))
                if not pending and not self._snap.busy:
                    return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        with self._wake:
            self._stop = True
            self._wake.notify()
        self._solver.close()
        self._thread.join(timeout=2.0)

    # ------------------------------------------------------------ worker side

    def _set(self, **kw) -> None:
        with self._lock:
            self._snap = Snapshot(**{**self._snap.__dict__, **kw})

    def _run(self) -> None:
        handled = None  # the last input object the worker looked at
        last_input_statics = -1e9
        still_since, previous = time.monotonic(), None  # when the input last moved
        while True:
            with self._wake:
                while not self._stop and not self._fresh and not self._alternatives_k and self._latest is handled:
                    self._wake.wait(timeout=max(self.settle, 0.05))  # wake up to notice the pose has settled
                    if self._latest is handled and self._due(self._snap.input, handled, still_since):
                        break
                if self._stop:
                    return
                pose, fresh, self._fresh = self._latest, self._fresh, False
                k, self._alternatives_k = self._alternatives_k, 0
            handled = pose
            if pose is None:
                continue
            if k:
                self._find_alternatives(pose, k)
            now = time.monotonic()
            if changed(previous, pose, self.tolerance):
                still_since, previous = now, pose
            snap = self.snapshot()
            if snap.suggestion is None and now - last_input_statics > INPUT_STATICS_PERIOD_S:
                # Nothing suggested yet: show the input's own statics (a few times a second:
                # the force solve holds the interpreter lock the window needs too).
                self._set(statics=_safe_statics(pose_statics, pose, pose), statics_of_input=pose)
                last_input_statics = time.monotonic()
            solved = fresh or self._due(snap.input, pose, still_since)
            if solved:
                self._solve(pose, None if fresh or snap.suggestion is None else self._continue)
            if not (solved and self._in_process):
                # Leave the interpreter to the window between looks. Not after a solve in the
                # solver process: the thread waited on it then, and a pause would only cap the
                # rate (at most 1 / (solve + 17 ms), under 30 Hz for any solve).
                time.sleep(LOOK_PERIOD_S)

    def _due(self, solved: Pose | None, pose: Pose | None, still_since: float) -> bool:
        """An automatic solve is due when the input differs from the last solved one and has
        been still for ``settle`` seconds (0: follow the pose as it moves), or when the last
        step stopped at its iteration limit."""
        return (
            self.auto
            and pose is not None
            and (changed(solved, pose, self.tolerance) or self._unfinished(self._snap))
            and time.monotonic() - still_since >= self.settle
        )

    def _unfinished(self, snap: Snapshot) -> bool:
        report = snap.suggestion.report if snap.suggestion is not None else {}
        return report.get("nlp_status") == UNFINISHED and self._steps < LIVE_MAX_STEPS

    def _solve(self, pose: Pose, warm: Pose | None) -> None:
        self._set(busy=True)
        t0 = time.perf_counter()
        try:
            result, statics = self._solver.suggest(pose, warm)
        except Exception as e:  # noqa: BLE001 - shown in the window title, the loop goes on
            self._set(busy=False, error=f"{type(e).__name__}: {e}", input=pose)
            return
        same = self.snapshot().input is pose
        # A step cut short above its input shows the input but continues from the solver's
        # iterate, which keeps the next step warm.
        self._continue = result.iterate
        self._steps = self._steps + 1 if same and result.report.get("nlp_status") == UNFINISHED else 0
        self._set(
            input=pose,
            suggestion=result.pose,
            statics=statics,
            busy=False,
            seconds=time.perf_counter() - t0,
            solves=self.snapshot().solves + 1,
            error=None,
        )


    def _find_alternatives(self, pose: Pose, k: int) -> None:
        self._set(busy=True)
        try:
            found = self._solver.alternatives(pose, k)
        except Exception as e:  # noqa: BLE001 - shown in the window title, the loop goes on
            self._set(busy=False, error=f"{type(e).__name__}: {e}")
            return
        self._set(busy=False, alternatives=tuple(found), alternatives_input=pose, error=None)


def _safe_statics(statics, pose: Pose, shown: Pose) -> PoseStatics | None:
    """``statics(pose, shown)`` (:func:`~dessin.optimize.objective.pose_statics` or an Optimizer's)."""
    try:
        return statics(pose, shown)
    except Exception:  # noqa: BLE001 - a view without arrows is better than no view
        return None
