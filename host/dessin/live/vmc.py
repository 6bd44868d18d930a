"""The Virtual Motion Capture protocol out (``dessin serve --vmc HOST:PORT``).

VMC is OSC over UDP; a Performer sends a Marionette (VSeeFace, Warudo, VNyan,
a VMC add-on for Blender or Unity; port 39539 by custom) one bundle a frame:
``/VMC/Ext/OK 1`` (a model is loaded), ``/VMC/Ext/T`` (the sender's time, s),
``/VMC/Ext/Root/Pos "root" p.x p.y p.z q.x q.y q.z q.w`` and, per Unity
humanoid bone, ``/VMC/Ext/Bone/Pos NAME p.x p.y p.z q.x q.y q.z q.w``: its
local position and rotation. Sent with python-osc, :data:`PERIOD_S` apart.

Frames. VMC's are Unity's: left-handed, X right, Y up, Z forward; dessin's
are right-handed X forward, Y left, Z up, so a vector maps as
``unity = C @ dessin`` with ``C`` = [[0, -1, 0], [0, 0, 1], [1, 0, 0]]
(det -1: the handedness flips) and a rotation as ``C R C^T`` (a proper
rotation again; its quaternion is written x, y, z, w).

Rest. A VRM avatar's normalized bones are identity in its T-pose; dessin's
rest is its zero pose (arms hanging). ``T_i``, the smallest rotation that
turns body i's zero-pose segment into its T-pose direction (``data/vmc.toml``),
relates the two: the avatar bone's world rotation is ``A_i = W_i T_i^-1``
(``W_i`` dessin's world rotation of the body) and its local rotation
``A_parent^-1 A_i``; a T-posed humanoid so turned points every limb where
dessin's own forward kinematics does.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np
from scipy.spatial.transform import Rotation

from dessin.model.body import BodyModel
from dessin.model.kinematics import forward
from dessin.model.pose import Pose

C = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # dessin -> Unity axes
PERIOD_S = 1 / 60  # twice the 30 Hz a Marionette needs


@dataclass(frozen=True)
class BoneMap:
    names: tuple[str, ...]  # Unity bone name of each body, the model's order
    to_tpose: np.ndarray  # (19, 3, 3) T_i: body frame -> the avatar bone's T-pose frame (dessin axes)


def _smallest_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The rotation turning unit ``u`` onto unit ``v`` about their common normal."""
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(u @ v)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        s = np.linalg.norm(axis)
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()


def bone_map(model: BodyModel) -> BoneMap:
    text = resources.files("dessin").joinpath("data/vmc.toml").read_text(encoding="utf-8")
    bones = tomllib.loads(text)["bone"]
    names, to_tpose = [], []
    for i, body in enumerate(model.body_names):
        b = bones[body]
        d = model.axis[i] if b["toward"] == "axis" else model.offset[model.body_index(b["toward"])]
        tpose = C.T @ np.asarray(b["tpose"], dtype=float)  # Unity -> dessin axes
        names.append(b["unity"])
        to_tpose.append(_smallest_rotation(d / np.linalg.norm(d), tpose / np.linalg.norm(tpose)))
    return BoneMap(tuple(names), np.array(to_tpose))


def bone_transforms(pose: Pose, model: BodyModel, bm: BoneMap) -> list[tuple[str, list[float], list[float]]]:
    """(Unity bone name, local position (x, y, z), local rotation (x, y, z, w)) per body, Unity axes."""
    frames = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    avatar = frames.rotation[0] @ np.transpose(bm.to_tpose, (0, 2, 1))  # A_i = W_i T_i^-1
    parent = np.maximum(model.parent, 0)
    local = np.transpose(avatar[parent], (0, 2, 1)) @ avatar  # A_parent^-1 A_i
    local[0] = avatar[0]
    position = np.einsum("ij,njk,nk->ni", C, bm.to_tpose[parent], model.offset)
    position[0] = C @ pose.root_position
    quats = Rotation.from_matrix(C @ local @ C.T).as_quat()  # one call: a tenth of the per-bone cost
    return [(name, position[i].tolist(), quats[i].tolist()) for i, name in enumerate(bm.names)]


def bundle(pose: Pose, model: BodyModel, bm: BoneMap, seconds: float) -> bytes:
    """One frame's OSC bundle."""
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    def message(address: str, *args):
        m = OscMessageBuilder(address=address)
        for a in args:
            m.add_arg(a)
        return m.build()

    b = OscBundleBuilder(IMMEDIATELY)
    b.add_content(message("/VMC/Ext/OK", 1))
    b.add_content(message("/VMC/Ext/T", float(seconds)))
    b.add_content(message("/VMC/Ext/Root/Pos", "root", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    for name, position, quat in bone_transforms(pose, model, bm):
        b.add_content(message("/VMC/Ext/Bone/Pos", name, *position, *quat))
    return b.build().dgram


class VmcSender:
    """Sends the source's latest pose to ``(host, port)`` every PERIOD_S on a thread."""

    def __init__(self, source, model: BodyModel, host: str, port: int):
        self.source, self.model, self.bones = source, model, bone_map(model)
        self.address = (host, port)
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM)
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="vmc-sender", daemon=True)

    def start(self) -> "VmcSender":
        self._thread.start()
        return self

    def _run(self) -> None:
        t0 = time.monotonic()
        due = t0
        warned = False
        while not self._stop.is_set():
            try:
                self.sock.sendto(bundle(self.source.read_pose(), self.model, self.bones, time.monotonic() - t0), self.address)
                self.sent += 1
            except OSError as e:  # nobody listening yet (ICMP refused), a network down: keep trying
                if not warned:
                    print(f"dessin serve: --vmc {self.address[0]}:{self.address[1]}: {e.strerror or e}; still sending",
                          file=sys.stderr, flush=True)
                    warned = True
            due += PERIOD_S
            self._stop.wait(max(0.0, due - time.monotonic()))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()
