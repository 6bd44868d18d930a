"""The live parts without a window: pose sources and the background suggester (real optimizer)."""

from __future__ import annotations

import os
import time

import numpy as np

from dessin.view.live_suggestion import LiveSuggester, changed, default_optimize
from dessin.view.pose_source import DemoSource, FileSource

from .conftest import standing


def test_demo_source_bends_joints_over_time_within_range():
    clock = [0.0]
    src = DemoSource(standing(), clock=lambda: clock[0])
    a = src()
    clock[0] = 1.3
    b = src()
    assert changed(a, b, np.deg2rad(1.0))
    from dessin.model.body import default_model

    rng = default_model().joint_range
    free = rng[..., 1] > rng[..., 0]
    assert np.all((b.joints >= rng[..., 0] - 1e-9) | ~free) and np.all((b.joints <= rng[..., 1] + 1e-9) | ~free)


def test_file_source_follows_edits_and_survives_a_half_written_file(tmp_path):
    path = tmp_path / "p.json"
    standing().save(path)
    clock = [0.0]
    src = FileSource(path, period=0.1, clock=lambda: clock[0])
    first = src()
    standing(elbow_l=(0, 0, -90)).save(path)
    os.utime(path, ns=(time.time_ns(), time.time_ns() + 10**9))
    clock[0] = 1.0
    second = src()
    assert changed(first, second, np.deg2rad(1.0))
    path.write_text("{ not json")
    os.utime(path, ns=(time.time_ns(), time.time_ns() + 2 * 10**9))
    clock[0] = 2.0
    assert src() is second and "not JSON" in src.error


def test_suggester_solves_in_the_background_then_warm_starts():
    optimize = default_optimize
    sug = LiveSuggester(optimize, use_process=False)
    try:
        pose = standing(elbow_l=(0, 0, -50), shoulder_r=(0, 0, -40))
        sug.submit(pose)
        assert sug.wait_idle(120)
        snap = sug.snapshot()
        assert snap.error is None and snap.solves == 1
        assert snap.suggestion is not None and snap.input is pose
        rep = snap.suggestion.report
        # A real suggestion: a clearly lower objective, reached by moving joints (not the input back).
        assert rep["objective_after"] < 0.9 * rep["objective_before"], rep
        assert np.abs(snap.suggestion.joints - pose.joints).max() > np.deg2rad(1.0)
        assert snap.statics is not None and len(snap.statics.points)
        # A small change of the input: a warm-started update from the last suggestion.
        moved = standing(elbow_l=(0, 0, -60), shoulder_r=(0, 0, -40))
        sug.submit(moved)
        assert sug.wait_idle(120)
        snap = sug.snapshot()
        assert snap.solves == 2 and snap.input is moved
        assert snap.suggestion.report.get("warm_start") is True
        assert snap.suggestion.report["objective_after"] < snap.suggestion.report["objective_before"]
        # The same pose again (a new object, equal angles) does not trigger a solve.
        sug.submit(moved.copy())
        time.sleep(0.3)
        assert sug.wait_idle(30) and sug.snapshot().solves == 2
    finally:
        sug.close()


def test_a_swinging_arm_is_followed_by_suggestions_not_by_its_input():
    # Each step warm from the last one's iterate, as the window's worker runs them, the arm moved
    # 4 degrees between steps (80 degrees a second, a step every 50 ms; no clock involved): a step
    # that stops short above its input shows the input, as half the steps did at 8 iterations in
    # programs that kept apart everything within 15 cm.
    from dessin.commands.bench import LIVE_POSE, _swung
    from dessin.model.pose import load_pose
    from dessin.view.live_suggestion import Solver

    base = load_pose(LIVE_POSE)
    solver = Solver(default_optimize)
    result, _ = solver.suggest(base, None)
    showed_input = []
    for k in range(1, 21):
        result, _ = solver.suggest(_swung(base, 0.05 * k), result.iterate)
        showed_input.append(result.report["kept_input"])
        assert result.report["warm_start"]
    assert sum(showed_input) <= 2, showed_input


def test_the_solver_process_keeps_one_optimizer_for_the_session():
    # The window's default: the solver in a process of its own, which keeps its Optimizer, so a
    # re-solve after a small change starts from the last solution's forces and multipliers too.
    sug = LiveSuggester(default_optimize)
    try:
        sug.submit(standing(elbow_l=(0, 0, -50), shoulder_r=(0, 0, -40)))
        assert sug.wait_idle(180)
        first = sug.snapshot()
        assert first.error is None and not first.suggestion.report["warm_start"]
        moved = standing(elbow_l=(0, 0, -60), shoulder_r=(0, 0, -40))
        sug.submit(moved)
        assert sug.wait_idle(180)
        snap = sug.snapshot()
        assert snap.error is None and snap.input is moved and snap.solves > first.solves
        assert snap.suggestion.report["warm_dual"]
        assert snap.statics is not None and len(snap.statics.points)
    finally:
        sug.close()
