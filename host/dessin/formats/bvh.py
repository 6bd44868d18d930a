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

Import reads files of this layout exactly (export then import gives back the
angles to the printed precision: 1e-9 degrees). It also accepts any other
rotation channel order on a node (the rotation is rebuilt and converted to
ZXY) and files that leave bodies out (those joints are 0); offsets in the file
are not used, the body model's geometry is. Contacts are not part of BVH; the
importer puts floor contacts on the bodies whose lowest contact point lies
within 3 cm (``model.floor.FLOOR_TOLERANCE_M``) of the lowest of all.

A file of any other skeleton (Mixamo, CMU, SMPL, Blender ...) is retargeted
by :mod:`dessin.formats.retarget`; :mod:`dessin.formats.skeleton` parses
any BVH file and places its nodes in each frame.
"""

from __future__ import annotations

import functools
import os

import numpy as np

from dessin import atomic
from dessin.model.body import BodyModel, default_model
from dessin.errors import UserError, cannot_read
from dessin.model.kinematics import forward
from dessin.model.pose import Pose
from dessin.model.floor import floor_contacts
from dessin.model.rotation import euler_zxy_from_matrix, rot_axis
from dessin.formats.skeleton import Skeleton, parse_skeleton, read_text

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


def is_own_layout(sk: Skeleton, model: BodyModel) -> bool:
    """True for dessin's own layout: a ROOT ``pelvis`` and every joint named as a body."""
    known = set(model.body_names)
    return sk.names[0] == "pelvis" and all(n in known for n, end in zip(sk.names, sk.end_site) if not end)


def pose_from_bvh(text: str, *, where: str = "bvh", frame: int = 0, model: BodyModel | None = None, floor: bool = True, **retarget_kw) -> Pose:
    """One frame of a BVH text as a pose: dessin's own layout exactly, any other skeleton retargeted."""
    return poses_from_bvh(text, [frame], where=where, model=model, floor=floor, **retarget_kw)[0]


def poses_from_bvh(text: str, frames, *, where: str = "bvh", **kw) -> list[Pose]:
    """Several frames (indices from 0) of a BVH text, the file parsed once."""
    return poses_from_skeleton(parse_skeleton(text, where), frames, where=where, **kw)


def poses_from_skeleton(sk: Skeleton, frames, *, where: str = "bvh", model: BodyModel | None = None, floor: bool = True, scale: float = 1.0, **retarget_kw) -> list[Pose]:
    """Poses of a parsed file: dessin's own layout exactly, any other skeleton retargeted (``skeleton_map``, ``up``)."""
    model = model or default_model()
    for k in frames:
        if not 0 <= k < sk.n_frames:
            raise UserError(f"--frame {k}: the file has {sk.n_frames} frame(s), numbered from 0", where=where)
    if not is_own_layout(sk, model):
        from dessin.formats import retarget  # retarget builds on this module's parser

        return retarget.poses(sk, list(frames), model=model, where=where, floor=floor, **retarget_kw)
    return [_own_pose(sk, k, model, where, floor, scale) for k in frames]


def _own_pose(sk: Skeleton, frame: int, model: BodyModel, where: str, floor: bool, scale: float) -> Pose:
    row = sk.frames[frame]
    pose = Pose.zero(model, name=f"imported from {where}")
    joints = np.zeros((model.n_joints, 3))
    for i, name in enumerate(sk.names):
        if sk.end_site[i]:
            continue
        vals = {c: float(row[col]) for c, col in sk.columns[i]}
        ang = _angles(sk.channels[i], vals)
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


def skeleton(path) -> Skeleton:
    """The parsed file, kept while the file is unchanged: one frame at a time (``dessin batch``) parses it once."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UserError("no such file", where=str(path)) from None
    except OSError as e:
        raise UserError(cannot_read(e), where=str(path)) from None
    return _parsed(os.path.abspath(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=4)
def _parsed(path: str, mtime_ns: int, size: int) -> Skeleton:
    return parse_skeleton(read_text(path), path)


def load(path, frame: int = 0, **kw) -> Pose:
    """Frame ``frame`` (from 0) of a BVH file as a pose (see :func:`poses_from_skeleton` for the options)."""
    return poses_from_skeleton(skeleton(path), [frame], where=str(path), **kw)[0]


def load_frames(path, frames, **kw) -> list[Pose]:
    """Several frames of a BVH file."""
    return poses_from_skeleton(skeleton(path), list(frames), where=str(path), **kw)


def frame_count(path) -> int:
    """How many MOTION frames a BVH file holds."""
    return skeleton(path).n_frames
