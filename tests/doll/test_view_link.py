"""The live view's doll link over the simulator: latest pose without waiting, send, close torque-off."""

import time

import numpy as np

from dessin.model.pose import load_pose
from dessin.doll.live_link import connect_sim


def test_view_link_reads_sends_and_releases():
    link = connect_sim(None)
    try:
        sim = link.sim
        sim.pose(load_pose("pose6").joints)
        time.sleep(0.2)
        t = time.perf_counter()
        pose = link.read_pose()
        assert time.perf_counter() - t < 0.005  # never waits for the bus
        knee = link.doll.model.joint_index("knee_l")
        assert np.allclose(pose.joints[knee], sim.joints()[knee], atol=np.deg2rad(0.5))
        target = load_pose("pose3")
        link.send(target)
        time.sleep(0.05)
        assert link.wait_idle(30) and link.error is None
        time.sleep(0.1)
        j = link.doll.model.joint_index("elbow_r")
        assert np.rad2deg(np.abs(link.read_pose().joints[j] - target.joints[j])).max() < 2.0
        assert all(sim.servo(i).torque_on for i in link.doll.ids)
    finally:
        link.close()
    assert not any(sim.servo(i).torque_on for i in link.doll.ids)
