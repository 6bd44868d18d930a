"""BVH (Biovision hierarchy) export and import of poses.

Layout (docs/DESIGN.md, pinned):

- One node per body, named as the body (``pelvis``, ``thigh_l``, ...), placed
  at its joint centre: ``OFFSET`` is the body model's offset from the parent's
  joint centre, in metres. The tree is the body model's tree.
- The pelvis is the ``ROOT`` with ``CHANNELS 6 Xposition Yposition Zposition
  Zrotation Xrotation Yrotation``; every other node has ``CHANNELS 3
  Zrotation Xrotation Yrotation``. The rotation channels are the pose's ZXY
  Euler angles in degrees, in that order (R = Rz Rx Ry, rotations about the
  moving axes, BVH's usual reading of the channel order); the root's position
  channels are ``root.position`` (m) and its rotation channels
  ``root.rotation``.
- Leaf bodies (head, hands, feet) end in an ``End Site`` at the segment's far
  end (``axis * length``), for tools that draw bones.
- Rest pose (all channels 0) = the model's zero pose: anatomical standing,
  arms at the sides, palms facing the thighs; every joint frame parallel to
  the world frame, so the offsets are world vectors.
- Axes are the project's world frame: X forward, Y left, Z up (not BVH's
  customary Y up). In Blender (File > Import > Motion Capture (.bvh)) set
  **Up: Z** and **Forward: Y**, which imports the axes unchanged (Blender is
  Z-up too), Scale 1.0 (the file is in metres), Rotation: Euler. The figure
  then faces Blender's +X.
- ``MOTION`` holds one frame per exported pose.

Import reads files of this layout (export then import gives back the angles
exactly, to the printed precision: 1e-9 degrees). It also accepts any other
rotation channel order on a node (the rotation is rebuilt and converted to
ZXY) and files that leave bodies out (those joints are 0). Offsets in the file
are not used: the body model's geometry is. Contacts are not part of BVH; the
importer puts floor contacts on the bodies whose lowest contact point lies
within 3 cm (``physics.constraints.FLOOR_TOLERANCE_M``) of the lowest of all.
"""

from __future__ import annotations

import re

import numpy as np

from dessin import atomic
from dessin.model.body import BodyModel, default_model
from dessin.errors import UserError, cannot_read
from dessin.model.kinematics import forward
from dessin.model.pose import Pose
from dessin.physics.constraints import floor_contacts
from dessin.model.rotation import euler_zxy_from_matrix, rot_axis

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
FRAME_TIME = 1.0 / 30.0


def _num(v: float) -> str:
    s = f"{v:.10f}".rstrip("0").rstrip(".")
    return "0" if s in ("", "-0") else s


def hierarchy(model: BodyModel) -> str:
    children = {i: [k for k in range(model.n_bodies) if model.parent[k] == i] for i in range(model.n_bodies)}
    lines = ["HIERARCHY"]

    def node(i: int, depth: int) -> None:
        pad = "  " * depth
        kind = "ROOT" if i == 0 else "JOINT"
        chans = ROOT_CHANNELS if i == 0 else JOINT_CHANNELS
        lines.append(f"{pad}{kind} {model.body_names[i]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(_num(v) for v in model.offset[i])}")
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}")
        if children[i]:
            for k in children[i]:
                node(k, depth + 1)
        else:
            tip = model.axis[i] / np.linalg.norm(model.axis[i]) * model.length[i]
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {' '.join(_num(v) for v in tip)}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    node(0, 0)
    return "\n".join(lines)


def frame_values(model: BodyModel, pose: Pose) -> list[float]:
    """One MOTION line's channel values, in the hierarchy's order."""
    values = list(pose.root_position) + list(np.rad2deg(pose.root_rotation))
    order = _depth_first(model)
    for i in order[1:]:
        values += list(np.rad2deg(pose.joints[i - 1]))
    return values


def _depth_first(model: BodyModel) -> list[int]:
    out = []

    def visit(i):
        out.append(i)
        for k in range(model.n_bodies):
            if model.parent[k] == i:
                visit(k)

    visit(0)
    return out


def dumps(poses: list[Pose], model: BodyModel | None = None) -> str:
    model = model or default_model()
    lines = [hierarchy(model), "MOTION", f"Frames: {len(poses)}", f"Frame Time: {FRAME_TIME:.6f}"]
    for p in poses:
        lines.append(" ".join(_num(v) for v in frame_values(model, p)))
    return "\n".join(lines) + "\n"


def export(path, pose: Pose, model: BodyModel | None = None) -> None:
    atomic.write_text(path, dumps([pose], model))


# ---------------------------------------------------------------- import


class _Tokens:
    def __init__(self, text: str, where: str):
        self.items = [(m.group(), text.count("\n", 0, m.start()) + 1) for m in re.finditer(r"\S+", text)]
        self.pos = 0
        self.where = where

    def next(self, expect: str | None = None) -> str:
        if self.pos >= len(self.items):
            raise UserError(f"ends early{f' (expected {expect!r})' if expect else ''}", where=self.where)
        tok, line = self.items[self.pos]
        self.pos += 1
        if expect is not None and tok != expect:
            raise UserError(f"line {line}: expected {expect!r}, got {tok!r}", where=self.where)
        return tok

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def number(self) -> float:
        tok = self.next()
        try:
            return float(tok)
        except ValueError:
            raise UserError(f"line {self.items[self.pos - 1][1]}: expected a number, got {tok!r}", where=self.where) from None


def _parse_node(t: _Tokens, nodes: list, channels: list) -> None:
    name = t.next()
    t.next("{")
    t.next("OFFSET")
    offset = [t.number() for _ in range(3)]
    chans: list[str] = []
    if t.peek() == "CHANNELS":
        t.next()
        n = int(t.number())
        chans = [t.next() for _ in range(n)]
    nodes.append((name, offset, chans))
    for c in chans:
        channels.append((name, c))
    while True:
        tok = t.next()
        if tok == "}":
            return
        if tok == "JOINT":
            _parse_node(t, nodes, channels)
        elif tok == "End":
            t.next("Site")
            t.next("{")
            t.next("OFFSET")
            for _ in range(3):
                t.number()
            t.next("}")
        else:
            raise UserError(f"unexpected {tok!r} in node {name!r}", where=t.where)


def parse(text: str, where: str = "bvh") -> tuple[list, list, np.ndarray]:
    """``(nodes, channels, frames)``: nodes ``(name, offset, channel names)``, channels ``(node, channel)``, frames ``(F, C)``."""
    t = _Tokens(text, where)
    t.next("HIERARCHY")
    t.next("ROOT")
    nodes, channels = [], []
    _parse_node(t, nodes, channels)
    t.next("MOTION")
    t.next("Frames:")
    n_frames = int(t.number())
    t.next("Frame")
    t.next("Time:")
    t.number()
    values = np.array([t.number() for _ in range(n_frames * len(channels))])
    return nodes, channels, values.reshape(n_frames, len(channels))


def _rotation(chans: list[str], values_deg: dict[str, float]) -> np.ndarray:
    r = np.eye(3)
    for c in chans:
        if c.endswith("rotation"):
            r = r @ rot_axis(c[0].lower(), np.deg2rad(values_deg[c]))
    return r


def _angles(chans: list[str], vals: dict[str, float]) -> np.ndarray:
    rot = [c for c in chans if c.endswith("rotation")]
    if tuple(rot) == JOINT_CHANNELS:
        return np.deg2rad([vals[c] for c in JOINT_CHANNELS])
    return euler_zxy_from_matrix(_rotation(rot, vals))


def pose_from_bvh(text: str, *, where: str = "bvh", frame: int = 0, scale: float = 1.0, model: BodyModel | None = None, floor: bool = True) -> Pose:
    model = model or default_model()
    nodes, channels, frames = parse(text, where)
    if not 0 <= frame < len(frames):
        raise UserError(f"--frame {frame}: the file has {len(frames)} frame(s)", where=where)
    known = set(model.body_names)
    unknown = [n for n, _, _ in nodes if n not in known]
    if unknown:
        raise UserError(f"node {unknown[0]!r} is not a body of the model (expected names such as pelvis, thigh_l; see 'dessin export bvh')", where=where)
    if nodes[0][0] != "pelvis":
        raise UserError(f"the ROOT must be 'pelvis', got {nodes[0][0]!r}", where=where)
    row = frames[frame]
    per_node: dict[str, dict[str, float]] = {}
    for (name, chan), v in zip(channels, row):
        per_node.setdefault(name, {})[chan] = float(v)
    pose = Pose.zero(model, name=f"imported from {where}")
    joints = np.zeros((model.n_joints, 3))
    for name, _, chans in nodes:
        vals = per_node.get(name, {})
        ang = _angles(chans, vals)
        if name == "pelvis":
            pose.root_rotation = ang
            if all(c in vals for c in ROOT_CHANNELS[:3]):
                pose.root_position = scale * np.array([vals[c] for c in ROOT_CHANNELS[:3]])
        else:
            joints[model.body_index(name) - 1] = ang
    pose.joints = joints
    if floor:
        pose.contacts = floor_contacts(model, forward(model, pose.root_position, pose.root_rotation, pose.joints))
    return pose


def load(path, **kw) -> Pose:
    try:
        text = open(path, encoding="utf-8").read()
    except FileNotFoundError:
        raise UserError("no such file", where=str(path)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(cannot_read(e), where=str(path)) from None
    return pose_from_bvh(text, where=str(path), **kw)
