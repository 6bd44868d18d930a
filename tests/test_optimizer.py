"""The optimizer on the real objective: both methods lower it, deterministically, within bounds.

The paper method runs with a small iteration budget here (its full run is the
benchmark's job); the fast method runs as shipped.
"""

import json

import numpy as np
import pytest

from dessin.benchmarks.optimizer import edited, feet_distance, table as table_of
from dessin.model.body import default_model
from dessin.cli import main
from dessin.optimize.methods import QUICK_PAPER_MAXITER, PaperSettings, optimize
from dessin.model.pose import load_pose

MODEL = default_model()
SMALL = PaperSettings(maxiter=20)
REPORT_KEYS = {"method", "contact_model", "seconds", "evaluations", "objective_before", "objective_after",
               "terms_before", "terms_after"}


def _within_rom(pose):
    lo, hi = MODEL.joint_range[..., 0], MODEL.joint_range[..., 1]
    return np.all(pose.joints >= lo - 1e-9) and np.all(pose.joints <= hi + 1e-9)


@pytest.fixture(scope="module")
def fast2():
    return optimize(load_pose("pose2"), "fast", "friction", seed=0)


def test_fast_lowers_objective_and_joint_torque(fast2):
    r = fast2.report
    assert REPORT_KEYS <= set(r)
    assert r["objective_after"] < r["objective_before"]
    assert r["terms_after"]["T"] < r["terms_before"]["T"]
    assert r["torque_reduction_pct"] > 0
    assert _within_rom(fast2)
    assert set(r["terms_after"]) == {"T", "D", "Q", "V"} and r["terms_after"]["V"] == 0.0  # the paper's objective
    assert r["objective_after"] == pytest.approx(sum(r["terms_after"].values()))


def test_paper_lowers_objective_one_candidate_at_a_time():
    # pose5's input cannot stand on one foot (large residual): even 20 generations find better.
    # (From a balanced input, sigma0 = 0.3 needs hundreds of generations to come back below it.)
    out = optimize(load_pose("pose5"), "paper", "friction", seed=3, paper_settings=SMALL)
    r = out.report
    assert r["objective_after"] < r["objective_before"]
    assert r["terms_after"]["T"] < r["terms_before"]["T"]
    assert r["evaluations"] == r["batch_calls"] == 16 * r["iterations"]  # B = 1 per call, population 16
    assert _within_rom(out)


def test_both_methods_are_deterministic_for_a_seed(fast2):
    for seed in (0, 3):  # the fast method has no randomness: every seed gives the same pose
        again = optimize(load_pose("pose2"), "fast", "friction", seed=seed)
        assert np.array_equal(again.joints, fast2.joints) and np.array_equal(again.root_position, fast2.root_position)
    a = optimize(load_pose("pose5"), "paper", "paper", seed=7, paper_settings=SMALL)
    b = optimize(load_pose("pose5"), "paper", "paper", seed=7, paper_settings=SMALL)
    c = optimize(load_pose("pose5"), "paper", "paper", seed=8, paper_settings=SMALL)
    assert np.array_equal(a.joints, b.joints)
    assert not np.array_equal(a.joints, c.joints)


def test_warm_start_after_a_small_edit_is_cheaper(fast2):
    # the paper's objective: with the volume the cold start from the edited input finds the arms
    # hanging (1311), 11 % below the box above the head the warm start stays with (1477)
    changed = edited(load_pose("pose2"))
    cold = optimize(changed, "fast", "friction", seed=0, objective="paper")
    warm = optimize(changed, "fast", "friction", seed=0, warm_start=fast2, objective="paper")
    assert warm.report["warm_start"] and not cold.report["warm_start"]
    assert warm.report["evaluations"] < cold.report["evaluations"]
    assert warm.report["objective_after"] < warm.report["objective_before"]
    assert warm.report["objective_after"] <= cold.report["objective_after"] * 1.05


def test_pose4_with_friction_keeps_the_stance():
    pose = load_pose("pose4")
    out = optimize(pose, "fast", "friction", seed=0)
    assert feet_distance(out) >= feet_distance(pose) - 1e-3


def test_free_axes_restrict_the_search():
    pose = load_pose("pose3")
    mask = np.zeros((18, 3), bool)
    for j in ("shoulder_l", "elbow_l"):
        mask[MODEL.joint_index(j)] = True
    out = optimize(pose, "fast", "friction", free_axes=mask, free_root=False)
    assert np.array_equal(out.root_position, pose.root_position)
    assert np.array_equal(out.joints[~mask], pose.joints[~mask])
    assert out.report["objective_after"] < out.report["objective_before"]


def test_cli_round_trip(tmp_path, capsys):
    out1 = tmp_path / "a.json"
    assert main(["optimize", "pose5", "-o", str(out1), "--seed", "1"]) == 0
    assert "pose5: fast/friction" in capsys.readouterr().err
    doc = json.loads(out1.read_text())
    assert REPORT_KEYS <= set(doc["report"])
    out2 = tmp_path / "b.json"
    # three CMA-ES iterations end above the input (1789 -> 223231): not a valid suggestion, exit 3, no file
    assert main(["optimize", str(out1), "-o", str(out2), "--method", "paper", "--maxiter", "3",
                 "--contact-model", "paper"]) == 3
    assert not out2.exists()
    assert main(["optimize", str(out1), "-o", str(out2)]) == 0  # an output read back as an input
    back = load_pose(out2)
    assert back.report["method"] == "fast"
    assert len(back.contacts) == len(load_pose("pose5").contacts)


def test_cli_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["optimize", "pose1", "-o", str(tmp_path / "x.json"), "--method", "nope"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["optimize", "pose1", "-o", str(tmp_path / "x.json"), "--maxiter", "0"])
    assert e.value.code == 2
    assert "positive integer" in capsys.readouterr().err
    assert main(["optimize", str(tmp_path / "missing.json"), "-o", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "missing.json" in err and "Traceback" not in err
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["optimize", str(tmp_path / "bad.json"), "-o", str(tmp_path / "x.json")]) == 2
    assert not (tmp_path / "x.json").exists()


@pytest.mark.slow
def test_bench_quick_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--scenarios", "pose3", "--seeds", "0", "1", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "paper/fast time ratio" in table and "pose3" in table
    # a capped paper method cannot reach the full budget's ratio target: no verdict on it, the cap said instead
    assert "ratio min" in table and "target >= 400" not in table
    assert f"capped at {QUICK_PAPER_MAXITER} CMA-ES iterations by --quick" in table
    doc = json.loads(out.read_text())
    full = table_of({**doc, "quick": False})  # the same figures from a full run are judged
    assert "target >= 400: " in full and "capped" not in full
    shot = {"scenario": "pose3", "fast_median_s": 0.3, "paper_s": 1.5, "ratio": 5.0}  # --one-shot's line, likewise
    assert "target >= 50: NOT met" in table_of({**doc, "one_shot": {**shot, "paper_maxiter": None}})
    capped = table_of({**doc, "one_shot": {**shot, "paper_maxiter": QUICK_PAPER_MAXITER}}).splitlines()[-1]
    assert "target >= 50" not in capped and "capped at" in capped
    rec = doc["scenarios"][0]
    assert {"paper", "fast", "warm", "ratio_paper_over_fast", "universal", "physical"} <= set(rec)
    assert [p["seed"] for p in rec["paper"]] == [0, 1] and len(rec["fast_seconds"]) == 2
    assert rec["warm"]["warm_start"] is True and rec["warm"]["warm_dual"] is True
    assert rec["universal"]["objective"] == pytest.approx(rec["fast"]["objective_after"], rel=1e-6)
    both = tmp_path / "both.json"  # runs split over processes, combined
    assert main(["bench", "--combine", str(out), str(out), "--json", str(both)]) == 0
    doc2 = json.loads(both.read_text())
    assert len(doc2["scenarios"]) == 2 and doc2["summary"]["ratio_min"] == doc["summary"]["ratio_min"]
    assert main(["bench", "--combine", str(tmp_path / "none.json")]) == 2


@pytest.mark.parametrize("name", ["pose1", "pose3"])
def test_suggestion_stays_where_the_user_put_the_body(name):
    # A floor lets the whole body translate at no torque cost; the in-plane
    # slide term must keep the search from wandering along that flat direction.
    pose = load_pose(name)
    out = optimize(pose, "fast", "friction", seed=0)
    assert np.linalg.norm(out.root_position[:2] - pose.root_position[:2]) < 0.1  # free sliding: 0.7 m
    assert out.report["contact_slide_m"] < 0.2
    assert out.report["torque_reduction_pct"] > 10


def test_search_space_argument_searches_only_that_space():
    # A caller's own decision vector: here the left arm's angles only, root held.
    from dessin.optimize.search_space import SearchSpace, axes_mask

    pose = load_pose("pose3")
    space = SearchSpace(pose, MODEL, free_axes=axes_mask({"shoulder_l": "zxy", "elbow_l": "y"}, MODEL), free_root=False)
    out = optimize(pose, search_space=space)
    moved = np.any(np.abs(out.joints - pose.joints) > 1e-12, axis=1)
    assert set(np.flatnonzero(moved)) <= {MODEL.joint_index("shoulder_l"), MODEL.joint_index("elbow_l")}
    assert moved.any() and np.array_equal(out.root_position, pose.root_position)
    r = out.report
    assert r["search_space"] == "joints" and r["nlp_status"] == "Solve_Succeeded"
    assert r["objective_after"] < r["objective_before"]


def test_search_space_and_budget_misuse_are_refused():
    from dessin.optimize.search_space import SearchSpace

    pose = load_pose("pose3")
    with pytest.raises(ValueError, match="budget"):
        optimize(pose, budget="huge")
    with pytest.raises(ValueError, match="search_space"):
        optimize(pose, search_space=SearchSpace(pose, MODEL), free_root=False)
