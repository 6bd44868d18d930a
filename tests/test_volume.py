"""The body's volume (dessin.model.volume): spheres inside the mannequin the GLB export writes, and
the objective with the volume keeping limbs apart where the paper's lets them pass (measured on
the exported GLB's convex parts, tests/glb_overlap)."""

from pathlib import Path

import numpy as np
import pytest

import glb_overlap
from dessin.formats import gltf
from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose
from dessin.model.volume import body_volume
from dessin.optimize.methods import optimize
from dessin.optimize.objective import Problem

VOLUME = Path(__file__).parent / "data" / "volume"
OVERLAP_M = 0.01  # the bound: no part pair more than 1 cm beyond its zero-pose overlap


@pytest.fixture(scope="module")
def zero_pose():
    pose = load_pose("pose3")
    pose = pose.with_angles(joints=np.zeros_like(pose.joints))
    pose.root_rotation = np.zeros(3)
    return pose


@pytest.fixture(scope="module")
def zero_overlaps(zero_pose):
    return glb_overlap.overlaps(zero_pose)


def test_every_sphere_lies_inside_its_body_in_the_glb(zero_pose):
    model, vol = default_model(), body_volume(default_model())
    frames = forward(model, zero_pose.root_position, zero_pose.root_rotation, zero_pose.joints)
    centres = vol.spheres.world(frames)[0] @ gltf.TO_GLTF.T  # the GLB's axes
    hulls = {}
    for body, hull in glb_overlap.parts(zero_pose):
        hulls.setdefault(body, []).append(hull)
    for s, (b, c, r) in enumerate(zip(vol.spheres.body, centres, vol.spheres.radius)):
        # the centre is at least the radius inside one of its body's parts, less 2 mm: the mesh is facets
        # (22 around a ring, 14 rings) inscribed in the smooth shape the spheres are fitted to
        depth = max(glb_overlap.depth(c[None], h) for h in hulls[model.body_names[b]])
        assert depth >= r - 0.002, (model.body_names[b], s, depth, r)


def test_pairs_are_every_pair_of_bodies_not_parent_and_child():
    model, vol = default_model(), body_volume(default_model())
    ba, bb = vol.spheres.body[vol.pairs.a], vol.spheres.body[vol.pairs.b]
    assert not np.any(ba == bb)
    assert not np.any((model.parent[bb] == ba) | (model.parent[ba] == bb))
    joined = {(int(x), int(y)) for x, y in zip(ba, bb)}
    n = model.n_bodies
    assert len(joined) == n * (n - 1) // 2 - (n - 1)  # every pair of bodies but the 18 joints'
    # a forearm and its own side's thigh meet in a crouch (400 random poses never brought them together)
    assert (model.body_index("forearm_r"), model.body_index("thigh_r")) in joined


def test_distances_worked_out_only_near_are_the_brute_force_ones():
    model, vol = default_model(), body_volume(default_model())
    joints = np.random.default_rng(3).uniform(model.joint_range[..., 0], model.joint_range[..., 1], size=(6, 18, 3))
    centres = vol.spheres.world(forward(model, np.zeros((6, 3)), np.zeros(3), joints))
    p = vol.pairs
    brute = np.linalg.norm(centres[:, p.a] - centres[:, p.b], axis=2) - p.gap  # (B, M), every pair
    assert np.array_equal(vol.overlaps(centres), np.maximum(0.0, -brute))
    assert (brute < 0).any()  # the random poses do put limbs through the body
    slack = vol.slack(centres, within=0.05)
    near = brute.min(axis=0) < 0.05
    assert np.array_equal(slack[near], brute.min(axis=0)[near])
    assert np.all(slack[~near] >= 0.05)  # worked out, or +inf: never a false "near"


@pytest.mark.slow
def test_the_volume_keeps_crossing_feet_apart_where_the_paper_does_not(zero_overlaps):
    pose = load_pose(str(VOLUME / "feet_crossing.json"))
    paper = optimize(pose, objective="paper")
    volume = optimize(pose, objective="volume")
    assert volume.report["valid"] and volume.report["objective"] == "volume"
    gain_paper, _ = glb_overlap.worst_gain(paper, zero_overlaps)
    gain_volume, _ = glb_overlap.worst_gain(volume, zero_overlaps)
    assert gain_paper > OVERLAP_M >= gain_volume, (gain_paper, gain_volume)


def test_what_a_solution_brings_together_is_kept_apart_in_another_round(zero_overlaps, monkeypatch):
    # the crossing feet are not near each other at the start: the first solve carries no pair of
    # them, crosses them, and the next round (from that solution, carrying them) keeps them apart
    from dessin.optimize import nlp

    pose = load_pose(str(VOLUME / "feet_crossing.json"))
    rounds = optimize(pose)
    assert rounds.report["volume_rounds"] >= 2 and glb_overlap.worst_gain(rounds, zero_overlaps)[0] <= OVERLAP_M
    monkeypatch.setattr(nlp, "MAX_ROUNDS", 1)
    once = optimize(pose)
    assert once.report["volume_rounds"] == 1 and glb_overlap.worst_gain(once, zero_overlaps)[0] > OVERLAP_M


def test_a_round_whose_left_out_overlap_is_shallow_goes_on_from_its_solution_in_one_solve(monkeypatch):
    # pose6's first solve puts the head 2 mm past the plane of the chair's front (which it did not
    # carry): the next round carries it, from the solution, in one solve; were that deep, the round
    # would push it out share by share (nlp.PUSH_SHARES), to the same pose
    from dessin.optimize import keep_apart, nlp

    solves = []
    run = nlp._run
    monkeypatch.setattr(nlp, "_run", lambda *a, **k: solves.append(1) or run(*a, **k))
    pose = load_pose("pose6")
    resumed = optimize(pose)
    once = len(solves)
    monkeypatch.setattr(keep_apart, "RESUME_M", 0.0)
    pushed = optimize(pose)
    assert resumed.report["volume_rounds"] == pushed.report["volume_rounds"] == 2
    assert once == 2 and len(solves) - once == 2 + len(nlp.PUSH_SHARES)
    assert resumed.report["valid"] and pushed.report["valid"]
    assert resumed.report["objective_after"] == pytest.approx(pushed.report["objective_after"], rel=1e-6)


@pytest.mark.parametrize("name", ["random4", "random20"])
def test_an_input_that_already_collides_gets_a_suggestion_that_does_not(name, zero_overlaps):
    # the first solve puts the feet 40 and 27 mm through each other: pushed apart from there share
    # by share (nlp._pushed_apart), with the sphere pairs nearest at each solution in turn
    # (keep_apart), they come apart. Before, they ended 28.9 and 18.6 mm in on the GLB.
    pose = load_pose(str(VOLUME / "colliding" / f"{name}.json"))
    assert glb_overlap.worst_gain(pose, zero_overlaps)[0] > 0.03  # the input: 44.3 and 30.4 mm in
    out = optimize(pose)
    assert out.report["valid"]
    assert glb_overlap.worst_gain(out, zero_overlaps)[0] <= OVERLAP_M


@pytest.mark.slow
def test_the_nlp_reports_the_objective_with_the_volume_term_for_term():
    pose = load_pose(str(VOLUME / "feet_crossing.json"))
    out = optimize(pose, objective="volume")
    again = Problem(pose, objective="volume").evaluate(out.root_position, out.joints)
    assert out.report["terms_after"]["V"] == pytest.approx(float(again.V[0]), rel=1e-9, abs=1e-9)
    # the NLP's own objective at its solution is Problem's (its forces are the force problem's there, to
    # IPOPT's tolerance): a V stated differently in the two (squared in one, say) shows here
    assert out.report["nlp_objective"] == pytest.approx(out.report["objective_after"], rel=1e-3)


def test_the_paper_objective_has_no_volume():
    pose = load_pose(str(VOLUME / "feet_crossing.json"))
    out = optimize(pose, objective="paper")
    assert out.report["objective"] == "paper" and out.report["terms_after"]["V"] == 0.0
    overlapping = Problem(pose, objective="volume").evaluate(out.root_position, out.joints)
    assert overlapping.V[0] > 0  # the paper's suggestion overlaps, which only the volume's objective counts
