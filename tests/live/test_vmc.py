"""`dessin serve --vmc`: a python-osc server receives the VMC bundles, 30 a second or more, and
their bone rotations, applied to a T-posed humanoid (this test's own forward kinematics, in Unity's
left-handed Y-up frame), point every limb where dessin's forward kinematics does (within 1 degree)."""

from __future__ import annotations

import threading
import time

import numpy as np
from scipy.spatial.transform import Rotation

from serve_proc import Serve

# Unity's humanoid: parent, the dessin body it stands for and where the bone points in the T-pose
# (X right, Y up, Z forward; the avatar's left is -X).
HUMANOID = {
    "Hips": (None, "pelvis", (0, 1, 0)),
    "Spine": ("Hips", "abdomen", (0, 1, 0)),
    "Chest": ("Spine", "thorax", (0, 1, 0)),
    "Neck": ("Chest", "neck", (0, 1, 0)),
    "Head": ("Neck", "head", (0, 1, 0)),
    "LeftShoulder": ("Chest", "clavicle_l", (-1, 0, 0)),
    "LeftUpperArm": ("LeftShoulder", "upper_arm_l", (-1, 0, 0)),
    "LeftLowerArm": ("LeftUpperArm", "forearm_l", (-1, 0, 0)),
    "LeftHand": ("LeftLowerArm", "hand_l", (-1, 0, 0)),
    "RightShoulder": ("Chest", "clavicle_r", (1, 0, 0)),
    "RightUpperArm": ("RightShoulder", "upper_arm_r", (1, 0, 0)),
    "RightLowerArm": ("RightUpperArm", "forearm_r", (1, 0, 0)),
    "RightHand": ("RightLowerArm", "hand_r", (1, 0, 0)),
    "LeftUpperLeg": ("Hips", "thigh_l", (0, -1, 0)),
    "LeftLowerLeg": ("LeftUpperLeg", "shank_l", (0, -1, 0)),
    "LeftFoot": ("LeftLowerLeg", "foot_l", (0, 0, 1)),
    "RightUpperLeg": ("Hips", "thigh_r", (0, -1, 0)),
    "RightLowerLeg": ("RightUpperLeg", "shank_r", (0, -1, 0)),
    "RightFoot": ("RightLowerLeg", "foot_r", (0, 0, 1)),
}
# Where each body's limb points in dessin: towards the joint centre of ..., or its own axis.
LIMB_END = {"pelvis": "abdomen", "abdomen": "thorax", "thorax": "neck", "neck": "head", "clavicle_l": "upper_arm_l",
            "upper_arm_l": "forearm_l", "forearm_l": "hand_l", "clavicle_r": "upper_arm_r", "upper_arm_r": "forearm_r",
            "forearm_r": "hand_r", "thigh_l": "shank_l", "shank_l": "foot_l", "thigh_r": "shank_r", "shank_r": "foot_r"}


def to_unity(v):
    """dessin (X forward, Y left, Z up) -> Unity (X right, Y up, Z forward)."""
    x, y, z = v
    return np.array([-y, z, x])


class Receiver:
    def __init__(self):
        from pythonosc.dispatcher import Dispatcher
        from pythonosc.osc_server import ThreadingOSCUDPServer

        self.frames = 0
        self.first = self.last = None
        self.bones: dict[str, tuple] = {}
        self.root = None
        self.ok = None
        d = Dispatcher()
        d.map("/VMC/Ext/T", self._time)
        d.map("/VMC/Ext/OK", lambda addr, *a: setattr(self, "ok", a))
        d.map("/VMC/Ext/Root/Pos", lambda addr, *a: setattr(self, "root", a))
        d.map("/VMC/Ext/Bone/Pos", lambda addr, name, *a: self.bones.__setitem__(name, a))
        self.server = ThreadingOSCUDPServer(("127.0.0.1", 0), d)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def _time(self, addr, t):
        now = time.monotonic()
        self.first = self.first or now
        self.last = now
        self.frames += 1


def test_vmc_bundles_at_30_hz_point_the_limbs_as_dessin(tmp_path):
    from dessin.model.body import default_model
    from dessin.model.kinematics import forward
    from dessin.model.pose import load_pose

    rx = Receiver()
    serve = Serve(tmp_path, "pose6", "--address", "127.0.0.1:0", "--vmc", f"127.0.0.1:{rx.port}")
    try:
        deadline = time.monotonic() + 30
        while rx.frames < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        start_frames, start = rx.frames, rx.last
        time.sleep(2.0)
        rate = (rx.frames - start_frames) / (rx.last - start)  # frames per second of the sender's own period
    finally:
        serve.close()
        rx.server.shutdown()
    assert rate >= 30, rate
    assert rx.ok == (1,) and rx.root[0] == "root"
    assert set(rx.bones) == set(HUMANOID)

    model = default_model()
    pose = load_pose("pose6")
    frames = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    world: dict[str, Rotation] = {}
    worst = 0.0
    for bone, (parent, body, tpose) in HUMANOID.items():  # parents come first
        px, py, pz, *q = rx.bones[bone]
        local = Rotation.from_quat(q)  # x, y, z, w
        world[bone] = (world[parent] * local) if parent else local
        i = model.body_index(body)
        if body in LIMB_END:
            d = frames.origin[0, model.body_index(LIMB_END[body])] - frames.origin[0, i]
        else:
            d = frames.rotation[0, i] @ model.axis[i]
        want = to_unity(d / np.linalg.norm(d))
        got = world[bone].apply(np.asarray(tpose, dtype=float))
        worst = max(worst, float(np.degrees(np.arccos(np.clip(want @ got, -1, 1)))))
    assert worst <= 1.0, worst
    hips = np.array(rx.bones["Hips"][:3])
    assert np.allclose(hips, to_unity(pose.root_position), atol=1e-5)
