"""The live protocol, ``dessin.live/1``: JSON lines over TCP (pinned in docs/DESIGN.md).

Every message is one JSON object on one line (UTF-8, ending in a newline),
a request ``{"op": NAME, ...}`` from the client and one reply to each, in
order, ``{"ok": true, "op": NAME, ...}`` or ``{"ok": false, "op": NAME,
"error": "..."}``. A pose travels as a *figure* (what a 3D tool's armature
needs, no Euler angles):

    {"root": [x, y, z], "rotations": {"pelvis": [w, x, y, z], "abdomen": [...], ...},
     "heads": {"pelvis": [x, y, z], ...}}

``root`` the pelvis origin (m, world: X forward, Y left, Z up);
``rotations`` per body its unit quaternion (w first): the pelvis's the root
orientation in the world, every other body's its joint's rotation in its
parent's frame (dessin's joint rotation Rz Rx Ry); ``heads`` each body's
joint centre in the world (sent by the server; ignored when received). A
figure a client sends may leave bodies out (their joints are 0).
"""

from __future__ import annotations

import json
import math

import numpy as np
from scipy.spatial.transform import Rotation

from dessin.model.body import BodyModel
from dessin.model.kinematics import forward
from dessin.model.pose import Pose
from dessin.model.rotation import euler_zxy_from_matrix, matrix_from_euler_zxy

FORMAT = "dessin.live/1"
MAX_LINE = 1 << 20  # a request longer than this is refused (a figure is about 2 kB)


class ProtocolError(ValueError):
    """A malformed request: answered with an error reply, the connection goes on."""


def parse(line: bytes) -> dict:
    """One request line -> its object (ProtocolError when it is not a JSON object with an op)."""
    try:
        msg = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ProtocolError(f"not a JSON line: {e}") from None
    if not isinstance(msg, dict):
        raise ProtocolError("a request is a JSON object, e.g. {\"op\": \"pose\"}")
    if not isinstance(msg.get("op"), str):
        raise ProtocolError("field 'op': missing or not a string")
    return msg


def encode(obj: dict) -> bytes:
    return (json.dumps(obj, separators=(",", ":")) + "\n").encode("utf-8")


def _quat_wxyz(r: np.ndarray) -> list[float]:
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return [round(float(v), 9) for v in (w, x, y, z)]


def _rounded(v) -> list[float]:
    return [round(float(a), 7) for a in v]


def figure(pose: Pose, model: BodyModel) -> dict:
    """The figure of ``pose`` (see the module doc)."""
    local = matrix_from_euler_zxy(pose.joints)
    rot = [matrix_from_euler_zxy(pose.root_rotation)] + list(local)
    heads = forward(model, pose.root_position, pose.root_rotation, pose.joints).origin[0]
    names = model.body_names
    return {
        "root": _rounded(pose.root_position),
        "rotations": {n: _quat_wxyz(rot[i]) for i, n in enumerate(names)},
        "heads": {n: _rounded(heads[i]) for i, n in enumerate(names)},
    }


def _numbers(value, n: int, where: str) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise ProtocolError(f"{where}: expected {n} finite numbers")
    return np.asarray(value, dtype=float)


def _matrix(quat, where: str) -> np.ndarray:
    w, x, y, z = _numbers(quat, 4, where)
    if abs(math.sqrt(w * w + x * x + y * y + z * z) - 1.0) > 1e-3:
        raise ProtocolError(f"{where}: not a unit quaternion [w, x, y, z]")
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def pose_from_figure(fig, like: Pose, model: BodyModel) -> Pose:
    """A client's figure as a pose with ``like``'s scene; the ZXY angles nearest ``like``'s."""
    if not isinstance(fig, dict):
        raise ProtocolError("field 'figure': missing or not an object")
    rotations = fig.get("rotations", {})
    if not isinstance(rotations, dict):
        raise ProtocolError("field 'figure.rotations': not an object")
    unknown = sorted(set(rotations) - set(model.body_names))
    if unknown:
        raise ProtocolError(f"field 'figure.rotations': unknown body {unknown[0]!r}")
    root = _numbers(fig.get("root", list(like.root_position)), 3, "field 'figure.root'")
    mats = np.tile(np.eye(3), (model.n_bodies, 1, 1))
    for name, quat in rotations.items():
        mats[model.body_index(name)] = _matrix(quat, f"field 'figure.rotations.{name}'")
    root_rotation = euler_zxy_from_matrix(mats[0], reference=like.root_rotation)
    joints = euler_zxy_from_matrix(mats[1:], reference=like.joints)
    return like.with_angles(root_position=root, root_rotation=root_rotation, joints=joints)
