"""The live view's doll link over the simulator: latest pose without waiting, send, close torque-off."""

import numpy as np

from dessin.model.pose import load_pose
from dessin.doll.live_link import connect_sim
from sdk_timing import prompt_sdk_threads
from waiting import wait_for


def fresh_reads(link) -> None:
    """Until the reader has read the doll twice more: the second read started after the first was
    placed, so the latest pose is no older than this call."""
    seen = link.sim.server.packets
    wait_for(lambda: link.sim.server.packets >= seen + 2, "the reader reads the doll")
    assert link.error is None  # (a reader that failed turns torque off: packets, but no reading)


def test_view_link_reads_sends_and_releases():
    with prompt_sdk_threads():  # the simulator's pty thread shares this process (tests/sdk_timing.py)
        _reads_sends_and_releases()


def _reads_sends_and_releases():
    link = connect_sim(None)
    try:
        sim = link.sim
        sim.pose(load_pose("pose6").joints)
        fresh_reads(link)
        with link.lock:  # no transaction can run now: the reader and the mover wait for this lock
            packets = sim.server.packets
            pose = link.read_pose()
            assert sim.server.packets == packets  # the latest pose, never a read of the bus
        knee = link.doll.model.joint_index("knee_l")
        assert np.allclose(pose.joints[knee], sim.joints()[knee], atol=np.deg2rad(0.5))
        target = load_pose("pose3")
        link.send(target)
        assert link.wait_idle(30) and link.error is None
        fresh_reads(link)
        j = link.doll.model.joint_index("elbow_r")
        assert np.rad2deg(np.abs(link.read_pose().joints[j] - target.joints[j])).max() < 2.0
        assert all(sim.servo(i).torque_on for i in link.doll.ids)
    finally:
        link.close()
    assert not any(sim.servo(i).torque_on for i in link.doll.ids)
