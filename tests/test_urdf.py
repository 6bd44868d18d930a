"""URDF export: names, masses, limits, and forward kinematics composed from the file itself."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.formats.urdf import urdf_text

M = default_model()


@pytest.fixture(scope="module")
def robot():
    return ET.fromstring(urdf_text())


def _rot(axis, angle):
    """Rodrigues rotation about a unit axis (independent of dessin.model.rotation)."""
    k = np.asarray(axis, dtype=float)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def test_joints_and_links_are_named_as_pinned(robot):
    joints = {j.get("name"): j for j in robot.findall("joint")}
    links = {ln.get("name") for ln in robot.findall("link")}
    assert set(M.body_names) <= links
    assert len(joints) == 3 * 18
    for name in M.joint_names:
        chain = [joints[f"{name}_{ax}"] for ax in "zxy"]
        assert all(j.get("type") == "revolute" for j in chain)
        assert [j.find("axis").get("xyz") for j in chain] == ["0 0 1", "1 0 0", "0 1 0"]
        assert chain[0].find("child").get("link") == chain[1].find("parent").get("link")
        assert chain[1].find("child").get("link") == chain[2].find("parent").get("link")
        child = M.body_names[M.joint_index(name) + 1]
        assert chain[2].find("child").get("link") == child
        assert chain[0].find("parent").get("link") == M.body_names[M.parent[M.body_index(child)]]


def test_masses_sum_to_the_model_and_intermediate_links_are_massless(robot):
    total = 0.0
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if link.get("name") in M.body_names:
            mass = float(inertial.find("mass").get("value"))
            assert mass == M.mass[M.body_index(link.get("name"))]
            com = [float(v) for v in inertial.find("origin").get("xyz").split()]
            np.testing.assert_allclose(com, M.com[M.body_index(link.get("name"))])
            inertia = inertial.find("inertia")
            ixx, iyy, izz = (float(inertia.get(k)) for k in ("ixx", "iyy", "izz"))
            assert min(ixx, iyy, izz) > 0 and ixx + iyy >= izz and iyy + izz >= ixx
            total += mass
        else:
            assert inertial is None
    assert total == pytest.approx(52.7)


def test_limits_are_the_ranges_of_motion(robot):
    for j in robot.findall("joint"):
        name, ax = j.get("name").rsplit("_", 1)
        lo, hi = M.joint_range[M.joint_index(name), "zxy".index(ax)]
        lim = j.find("limit")
        assert float(lim.get("lower")) == pytest.approx(lo) and float(lim.get("upper")) == pytest.approx(hi)


def test_urdf_forward_kinematics_matches_dessin(robot):
    joints = {j.get("name"): j for j in robot.findall("joint")}
    by_child = {j.find("child").get("link"): j for j in joints.values()}
    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, size=(18, 3))
    root_p, root_r = np.array([0.3, -0.2, 0.9]), np.array([0.4, -0.3, 0.2])
    frames = forward(M, root_p, root_r, q)
    r0 = frames.rotation[0, 0]

    def pose_of(link):
        if link == "pelvis":
            return r0, root_p
        j = by_child[link]
        r_parent, o_parent = pose_of(j.find("parent").get("link"))
        name, ax = j.get("name").rsplit("_", 1)
        angle = q[M.joint_index(name), "zxy".index(ax)]
        xyz = np.array([float(v) for v in j.find("origin").get("xyz").split()])
        assert j.find("origin").get("rpy") == "0 0 0"
        axis = [float(v) for v in j.find("axis").get("xyz").split()]
        return r_parent @ _rot(axis, angle), o_parent + r_parent @ xyz

    for i, body in enumerate(M.body_names):
        r, o = pose_of(body)
        np.testing.assert_allclose(o, frames.origin[0, i], atol=1e-12)
        np.testing.assert_allclose(r, frames.rotation[0, i], atol=1e-12)


def test_cli_writes_the_file(tmp_path):
    out = tmp_path / "doll.urdf"
    r = subprocess.run([sys.executable, "-m", "dessin", "export", "urdf", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    robot = ET.parse(out).getroot()
    assert robot.get("name") == "dessin"
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temporary file and a rename
    # The whole model, not just a valid file: three revolute joints per joint, the paper's 52.7 kg
    # (its Table 1) over the links, and the joint names DESIGN.md pins.
    joints = [j for j in robot.findall("joint") if j.get("type") == "revolute"]
    assert sorted(j.get("name") for j in joints) == sorted(f"{n}_{a}" for n in M.joint_names for a in "zxy")
    total = sum(float(m.get("value")) for m in robot.iter("mass"))
    assert total == pytest.approx(52.7, abs=0.05)


def test_cli_unwritable_output_is_one_line_exit_2(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "dessin", "export", "urdf", "-o", str(tmp_path)],  # a directory
        capture_output=True, text=True,
    )
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and str(tmp_path) in r.stderr
