"""The simulator reads the doll file on its own (dxlsim.doll): it agrees with the host's reading."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from dessin.doll.description import load_doll, reference_doll_path
from dessin.doll.servo_angles import ServoMap
from dessin.doll.ticks import Ticks
from dessin.model.pose import load_pose
from dxlsim.doll import DollMechanics

DOLL = load_doll()


def _host_rotations(doll, ticks) -> dict[str, Rotation]:
    joints = ServoMap(doll).joints_from_servos(Ticks(doll).angles(ticks))
    return {j: Rotation.from_euler("ZXY", joints[doll.model.joint_index(j)]) for j in doll.chains}


def _worst_deg(a: dict, b: dict) -> float:
    return max(np.degrees((a[j].inv() * b[j]).magnitude()) for j in a)


def test_the_simulator_and_the_host_read_the_same_pose():
    mech = DollMechanics.from_file(reference_doll_path())
    rng = np.random.default_rng(4)
    for _ in range(20):
        ticks = 2048 + rng.integers(-500, 500, len(DOLL.servos)) + 4096 * rng.integers(-1, 2, len(DOLL.servos))
        sim = {j: Rotation.from_euler("ZXY", zxy) for j, zxy in mech.joints_zxy(ticks).items()}
        assert _worst_deg(sim, _host_rotations(DOLL, ticks)) < 1e-6


def test_a_mirrored_servo_is_read_mirrored(tmp_path):
    """Guard: the agreement above is not trivial; flip one direction in the file and only the host's copy follows."""
    text = reference_doll_path().read_text()
    at = text.index("id = 10\n")  # elbow_l, Y
    flipped = tmp_path / "flipped.toml"
    flipped.write_text(text[:at] + text[at:].replace("direction = 1", "direction = -1", 1))
    ticks = np.full(len(DOLL.servos), 2048)
    ticks[9] = 2048 + 512  # an eighth of a turn on servo 10
    elbow = DollMechanics.from_file(flipped).joints_zxy(ticks)["elbow_l"]
    assert np.allclose(np.degrees(elbow), [0, 0, -45])  # ZXY: -45 degrees about y, by the file's contract
    assert np.allclose(np.degrees(DollMechanics.from_file(reference_doll_path()).joints_zxy(ticks)["elbow_l"]), [0, 0, 45])
    assert _worst_deg({"elbow_l": Rotation.from_euler("ZXY", elbow)}, {"elbow_l": _host_rotations(DOLL, ticks)["elbow_l"]}) > 89


def test_the_hand_bends_the_doll_to_what_the_host_would_aim_for():
    mech = DollMechanics.from_file(reference_doll_path())
    for name in ("pose3", "pose6"):
        joints = load_pose(name).joints
        wish = {j: joints[DOLL.model.joint_index(j)] for j in DOLL.chains}
        ticks = mech.hand_ticks(wish, np.full(len(DOLL.servos), 2048))
        projected = ServoMap(DOLL).project(joints)  # the host's nearest reachable pose
        aim = {j: Rotation.from_euler("ZXY", projected[DOLL.model.joint_index(j)]) for j in DOLL.chains}
        assert _worst_deg(_host_rotations(DOLL, ticks), aim) < 0.15  # a tick is 0.088 degrees
