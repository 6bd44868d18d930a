"""The fast method's nonlinear program: the objective unchanged, the physics kept, every outcome handled."""

import subprocess
import sys

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.model.pose import load_pose, scenario_names
from dessin.optimize import nlp
from dessin.optimize.methods import FastSettings, Optimizer, PaperSettings, optimize
from dessin.optimize.objective import Problem
from dessin.optimize.search_space import SearchSpace
from dessin.optimize.suggestion import physical_checks, physically_ok
from waiting import HANG_GUARD_S

MODEL = default_model()


@pytest.fixture(scope="module")
def suggestions():
    return {name: optimize(load_pose(name)) for name in scenario_names()}


def test_nlp_value_at_its_solution_is_problem_evaluate(suggestions):
    for name, out in suggestions.items():
        r = out.report
        assert r["nlp_status"] == "Solve_Succeeded", name
        # the NLP's own T + D + Q (its forces are variables) against the nested force solve
        assert r["nlp_objective"] == pytest.approx(r["objective_after"], rel=1e-6), name


def test_the_nested_force_solve_gives_the_nlp_forces_torque_cost():
    pose = load_pose("pose3")
    problem = Problem(pose, objective="paper")  # the forces' program; the volume's layout depends on the pose
    space = SearchSpace(pose, MODEL)
    solvers = nlp.Solvers()
    x = nlp.solve(solvers, problem, space, space.encode_pose(pose))["x"]
    layout, at = nlp.layout_for(problem, space, solvers.settings)
    built = nlp.solver_for(solvers, MODEL, layout)
    last = solvers.last[nlp.solver_key(MODEL, layout)]
    decision = nlp.Decision(space, MODEL)
    p = nlp.parameters(built, at, problem, decision.base_joints)
    torque_nlp = float(built.terms(np.concatenate([last["q"], last["lam"], last["r"], last["y"]]), p)[0])
    ev = problem.evaluate(*space.decode(x))
    assert torque_nlp == pytest.approx(float(ev.T_torque[0]), rel=1e-5)


def test_every_suggestion_passes_the_physical_checks(suggestions):
    for name, out in suggestions.items():
        checks = physical_checks(Problem(load_pose(name)), out)
        assert physically_ok(checks), (name, checks)


def test_the_lifted_start_meets_the_liftings_equalities():
    # Each lifted quantity (frames, subtree sums, the COM) starts at its own value at the
    # input: the lifting's constraints hold there to round-off, so IPOPT starts feasible.
    pose = load_pose("pose2b")  # a load and hand targets: every kind of lifted quantity
    problem, space = Problem(pose, objective="paper"), SearchSpace(pose, MODEL)
    layout, at = nlp.layout_for(problem, space, nlp.ProgramSettings())
    built = nlp.solver_for(nlp.Solvers(), MODEL, layout)
    decision = nlp.Decision(space, MODEL)
    p = nlp.parameters(built, at, problem, decision.base_joints)
    zq = np.concatenate([decision.to_nlp(space.encode_pose(pose)), np.ones(built.nlam)])
    y = nlp.lifted_start(built, zq, p)
    assert built.ny > 300
    assert np.abs(np.asarray(built.lift(zq, p, y))).max() < 1e-12
    assert np.abs(np.asarray(built.lift(zq, p, np.zeros(built.ny)))).max() > 0.1  # a real check


@pytest.mark.parametrize("name", ["pose1", "pose3"])
def test_lifted_and_explicit_programs_reach_the_same_optimum(name):
    # The lifting adds variables and equalities, not a different objective: with the body
    # frames and force sums as plain expressions the solver lands on the same pose.
    pose = load_pose(name)
    lifted = optimize(pose)
    explicit = Optimizer(nlp.ProgramSettings(lifted=False)).suggest(pose).pose
    assert explicit.report["iterations"] != lifted.report["iterations"]  # another program was solved
    assert explicit.report["objective_after"] == pytest.approx(lifted.report["objective_after"], rel=1e-6)
    assert np.abs(explicit.joints - lifted.joints).max() < 1e-3


def test_never_worse_than_the_input_whatever_ipopt_says(suggestions, monkeypatch):
    # From a suggestion (a near-optimal input), no iteration allowed and the start pushed
    # 0.1 into the bounds' interior: IPOPT hands back a worse point at its iteration limit
    # (measured: 1010 against the input's 273). The report says so; the input comes back.
    monkeypatch.setattr(nlp, "IPOPT_OPTIONS", {**nlp.IPOPT_OPTIONS, "max_iter": 0, "bound_push": 0.1, "bound_frac": 0.5})
    out = optimize(suggestions["pose3"])
    r = out.report
    assert r["nlp_status"] == "Maximum_Iterations_Exceeded" and not r["nlp_success"]
    assert r["kept_input"] and r["objective_after"] == r["objective_before"]


def test_a_warm_step_cut_short_above_its_input_is_continued_warm_from_the_solvers_iterate(suggestions, monkeypatch):
    # The live view's case: a warm step stopped at its limit, worse than its (near-optimal)
    # input, shows the input; the suggestion's iterate keeps the next step warm (else it would
    # start cold from the input). No iteration allowed and the warm start pushed 0.1 into the
    # bounds: the step ends worse than its input.
    monkeypatch.setattr(nlp, "WARM_OPTIONS", {**nlp.WARM_OPTIONS, "warm_start_bound_push": 0.1,
                                              "warm_start_bound_frac": 0.5})
    pose = suggestions["pose3"]
    step = FastSettings(warm_max_iter=0)
    optimizer = Optimizer()
    first = optimizer.suggest(pose)
    assert first.iterate is first.pose  # converged: the next start is the suggestion
    cut = optimizer.suggest(pose, warm_start=first.pose, fast_settings=step)
    r = cut.report
    assert r["warm_dual"] and r["nlp_status"] == "Maximum_Iterations_Exceeded" and r["kept_input"]
    assert np.array_equal(cut.pose.joints, pose.joints) and not np.array_equal(cut.iterate.joints, pose.joints)
    again = optimizer.suggest(pose, warm_start=cut.iterate, fast_settings=step).report
    assert again["warm_dual"]


def test_a_warm_start_from_the_last_solution_reuses_its_multipliers(suggestions):
    from dessin.benchmarks.optimizer import edited

    pose = load_pose("pose6")
    optimizer = Optimizer()
    first = optimizer.suggest(pose).pose
    changed = edited(pose)
    warm = optimizer.suggest(changed, warm_start=first).pose
    cold = optimizer.suggest(changed).pose
    assert warm.report["warm_dual"] and not cold.report["warm_dual"]
    assert warm.report["iterations"] < cold.report["iterations"]
    # the warm step keeps apart what its last solve kept, the cold one what is near its start: the
    # same optimum, to the fifth digit (measured 1e-5)
    assert warm.report["objective_after"] <= cold.report["objective_after"] * (1 + 1e-4)


def test_the_warm_solver_on_the_cold_ones_derivatives_steps_as_one_that_makes_its_own(monkeypatch):
    # given the cold solver's derivative functions, the warm solver is made in a tenth of the time;
    # given another program's, or the wrong ones, its iterates would differ
    from dessin.benchmarks.optimizer import edited

    pose = load_pose("pose4")

    def warm_step():
        optimizer = Optimizer()
        first = optimizer.suggest(pose).pose
        return optimizer.suggest(edited(pose), warm_start=first)

    shared = warm_step()
    monkeypatch.setattr(nlp, "DERIVATIVES", {})
    own = warm_step()
    assert shared.report["warm_dual"] and own.report["warm_dual"] and shared.report["iterations"] > 3
    assert shared.report["iterations"] == own.report["iterations"]
    assert np.array_equal(shared.pose.joints, own.pose.joints)
    assert np.array_equal(shared.pose.root_position, own.pose.root_position)


def test_the_paper_contact_model_takes_the_sampled_path():
    settings = FastSettings(local_maxiter=3, paper_model_restart=PaperSettings(maxiter=2))
    out = optimize(load_pose("pose5"), contact_model="paper", fast_settings=settings)
    r = out.report
    assert "nlp_status" not in r and r["restarts"] == 1
    assert r["objective_after"] < r["objective_before"]


def test_a_residual_weight_the_nlp_cannot_state_takes_the_sampled_path():
    pose = load_pose("pose1")
    pose.options = {"k_residual": 10.0}
    assert not nlp.applicable(Problem(pose))


@pytest.mark.parametrize("argv", [["--help"], ["scenarios"]])
def test_commands_that_do_not_optimize_never_import_casadi(argv):
    code = ("import sys; from dessin.cli import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "print('casadi' in sys.modules, file=sys.stderr)")
    p = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=60)
    assert p.stderr.strip().splitlines()[-1] == "False"


def test_the_optimize_command_does_import_it(tmp_path):
    code = ("import sys; from dessin.cli import main\n"
            f"main(['optimize', 'pose1', '-o', {str(tmp_path / 'o.json')!r}])\n"
            "print('casadi' in sys.modules, file=sys.stderr)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.stderr.strip().splitlines()[-1] == "True"


def test_ctrl_c_during_a_solve_reaches_the_caller(capfd):
    """CasADi catches a Ctrl-C inside IPOPT, prints a warning and only ends that solve early:
    without the uninterrupted section around the solve (dessin.stopping) the doll loop went on and moved the doll (seen under load in
    tests/doll/test_commands.py), and a Ctrl-C'd batch printed CasADi's warning beside its one
    line. Most of a solve is IPOPT, so a SIGINT sent while solving in a loop lands there."""
    import os
    import signal
    import threading
    import time

    pose = load_pose("pose3")
    optimizer = Optimizer()
    optimizer.suggest(pose)  # the solver built: the loop below is solves
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own Ctrl-C (conftest restores the handler)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    end = time.monotonic() + HANG_GUARD_S  # the signal comes at 0.5 s; this only ends a hang
    with pytest.raises(KeyboardInterrupt):
        while time.monotonic() < end:
            optimizer.suggest(pose)
    timer.join()
    assert "KeyboardInterrupt" not in capfd.readouterr().err  # IPOPT was not interrupted
