"""The Optimizer holds its own solvers and warm state: callers and threads never see each other's."""

import threading

import numpy as np
import pytest

from dessin.benchmarks.optimizer import edited
from dessin.model.body import default_model
from dessin.model.pose import load_pose
from dessin.optimize.methods import Optimizer
from dessin.optimize.nlp import ProgramSettings
from dessin.optimize.objective import pose_statics

MODEL = default_model()


def _turned(pose, joint: str, axis: int, deg: float):
    """``pose`` with one angle changed (another user's edit than the benchmark's)."""
    joints = pose.joints.copy()
    joints[MODEL.joint_index(joint), axis] += np.deg2rad(deg)
    return pose.with_angles(joints=joints)


def _chain(name: str, edit):
    """The steps one caller takes: a cold suggestion, then warm re-solves after small edits, each
    from the last suggestion (the window's and the doll loop's pattern), then the input cold again."""
    pose = load_pose(name)
    steps = [(pose, False), (edit(pose), True), (edit(edit(pose)), True), (pose, False)]

    def run(optimizer: Optimizer, wait=lambda: None) -> list:
        out, last = [], None
        for p, warm in steps:
            wait()
            last = optimizer.suggest(p, warm_start=last.iterate if warm else None)
            out.append(last)
        return out

    return run


def _same(a, b) -> bool:
    """Bit for bit the same suggestion (pose and what the solver did)."""
    return (np.array_equal(a.pose.joints, b.pose.joints) and np.array_equal(a.pose.root_position, b.pose.root_position)
            and a.report["objective_after"] == b.report["objective_after"]
            and a.report["iterations"] == b.report["iterations"] and a.report["warm_dual"] == b.report["warm_dual"])


CHAINS = {
    "pose1": _chain("pose1", edited),
    "pose3": _chain("pose3", edited),
    # pose3's layout again with another edit: a caller whose warm state would collide with the
    # one above if the two shared any
    "pose3-elbow": _chain("pose3", lambda p: _turned(p, "elbow_l", 2, -4.0)),
}


def test_threads_optimizing_at_once_give_what_each_gives_alone():
    alone = {key: run(Optimizer()) for key, run in CHAINS.items()}
    # the warm steps are warm (pose1's first one is not: its suggestion comes near planes its input
    # was far from, so the program keeps more apart, a new one)
    assert all(alone[key][2].report["warm_dual"] for key in alone)
    # Each thread its own Optimizer; a barrier before every step interleaves them step by step.
    barrier = threading.Barrier(len(CHAINS))
    together, errors = {}, []

    def worker(key, run):
        try:
            together[key] = run(Optimizer(), lambda: barrier.wait(timeout=300))
        except BaseException as e:  # noqa: BLE001 - handed to the test below
            errors.append(e)
            barrier.abort()

    threads = [threading.Thread(target=worker, args=item) for item in CHAINS.items()]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for key in CHAINS:
        assert all(_same(a, b) for a, b in zip(alone[key], together[key], strict=True)), key


def test_a_callers_warm_state_is_its_own():
    pose = load_pose("pose3")
    changed = edited(pose)
    a, b = Optimizer(), Optimizer()
    first = a.suggest(pose)
    b.suggest(_turned(pose, "elbow_l", 2, -4.0))  # another caller solves the same layout in between
    warm = a.suggest(changed, warm_start=first.pose)
    assert warm.report["warm_dual"]  # a's own last solution, its forces and multipliers
    # b never solved from there: the same start is only a primal warm start for it, and its
    # result is what a fresh Optimizer gives, whatever a solved before
    other = b.suggest(changed, warm_start=first.pose)
    fresh = Optimizer().suggest(changed, warm_start=first.pose)
    assert not other.report["warm_dual"] and _same(other, fresh)
    assert not _same(other, warm)


def test_a_warm_start_in_one_optimizer_does_not_change_another_callers_result():
    # The doll loop's pattern (suggest, nudge, suggest warm) gives the same with a live view
    # re-solving the same layout beside it as it gives alone.
    run = CHAINS["pose3"]
    alone = run(Optimizer())
    neighbour, pose, nudges = Optimizer(), load_pose("pose3"), iter(range(1, 10))
    beside = run(Optimizer(), lambda: neighbour.suggest(_turned(pose, "elbow_l", 2, -4.0 * next(nudges))))
    assert all(_same(a, b) for a, b in zip(alone, beside, strict=True))


def test_the_program_is_a_setting_of_the_optimizer():
    # The benchmark's other layout, chosen by the constructor (no module flag to flip): another
    # graph, the same optimum.
    pose = load_pose("pose1")
    universal = Optimizer(ProgramSettings(universal_layout=True)).suggest(pose)
    shipped = Optimizer().suggest(pose)
    assert universal.report["nlp_layout"] == "universal" and shipped.report["nlp_layout"] == "bodies"
    assert universal.report["objective_after"] == pytest.approx(shipped.report["objective_after"], rel=1e-6)


def test_statics_reuse_only_the_problem_of_the_pose_asked_about():
    # The live view asks for a suggestion's statics right after it: the Optimizer's last
    # problem is reused only when it was made of that very pose; any other pose gets its own.
    optimizer = Optimizer()
    pose1, pose3 = load_pose("pose1"), load_pose("pose3")
    s1 = optimizer.suggest(pose1)
    s3 = optimizer.suggest(pose3)
    for pose, s in ((pose3, s3), (pose1, s1)):
        got, fresh = optimizer.statics(pose, s.pose), pose_statics(pose, s.pose)
        assert np.array_equal(got.contact, fresh.contact) and np.allclose(got.points, fresh.points, atol=1e-12)
        assert np.allclose(got.forces, fresh.forces, rtol=1e-6, atol=1e-6)


def test_a_caller_that_reuses_wider_programs_builds_none_for_a_nearby_pose():
    # the doll's pattern: prepare for the pose the doll is in, then the user bends an arm and
    # presses. The arm comes near parts the prepared pose kept no program for: a default
    # Optimizer builds one, one that reuses wider programs solves with the prepared one.
    pose = load_pose("pose3")
    bent = _turned(pose, "shoulder_r", 2, 20.0)
    builds = []
    for program in (ProgramSettings(), ProgramSettings(reuse_wider=True)):
        optimizer = Optimizer(program)
        optimizer.prepare(pose)
        out = optimizer.suggest(bent)
        assert out.report["valid"]
        builds.append(out.report["nlp_build_seconds"])
    assert builds[0] > 0 and builds[1] == 0
