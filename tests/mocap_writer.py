"""BVH files of known poses in other skeletons' conventions, written independently of the importer.

A :class:`Convention` says how a motion-capture tool would write a skeleton:
its node names, rotation channel order, unit, up axis and rest pose. The
file's joints sit exactly where dessin's joint centres are in the pose (in
that tool's axes and unit), so the directions an importer should recover are
the pose's own, computed here with scipy's Rotation (``tests/independent``),
not with dessin's kinematics.

Rest poses: ``"zero"`` (arms at the sides), ``"T"`` (arms out, 90 degrees),
``"A"`` (45 degrees), ``"random"`` (every bone's rest frame turned at random,
as in files whose bones all point along one local axis at rest).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from dessin.model.body import default_model

from independent import scalar_fk

MODEL = default_model()

# dessin body -> node name, per naming scheme ({s}: the scheme's side word).
NAMES = {
    "mixamo": ("mixamorig:", {"pelvis": "Hips", "abdomen": "Spine", "thorax": "Spine1", "neck": "Neck", "head": "Head", "clavicle": "{s}Shoulder", "upper_arm": "{s}Arm", "forearm": "{s}ForeArm", "hand": "{s}Hand", "thigh": "{s}UpLeg", "shank": "{s}Leg", "foot": "{s}Foot", "eye": "{s}Eye"}, ("Left", "Right")),
    "biovision": ("", {"pelvis": "Hips", "abdomen": "Chest", "thorax": "Chest2", "neck": "Neck", "head": "Head", "clavicle": "{s}Collar", "upper_arm": "{s}Shoulder", "forearm": "{s}Elbow", "hand": "{s}Wrist", "thigh": "{s}Hip", "shank": "{s}Knee", "foot": "{s}Ankle"}, ("Left", "Right")),
    "smpl": ("", {"pelvis": "Pelvis", "abdomen": "Spine1", "thorax": "Spine3", "neck": "Neck", "head": "Head", "clavicle": "{s}_Collar", "upper_arm": "{s}_Shoulder", "forearm": "{s}_Elbow", "hand": "{s}_Wrist", "thigh": "{s}_Hip", "shank": "{s}_Knee", "foot": "{s}_Ankle"}, ("L", "R")),
    "blender": ("", {"pelvis": "spine", "abdomen": "spine.001", "thorax": "spine.003", "neck": "neck", "head": "head", "clavicle": "shoulder.{s}", "upper_arm": "upper_arm.{s}", "forearm": "forearm.{s}", "hand": "hand.{s}", "thigh": "thigh.{s}", "shank": "shin.{s}", "foot": "foot.{s}"}, ("L", "R")),
    "unity": ("", {"pelvis": "Hips", "abdomen": "Spine", "thorax": "Chest", "neck": "Neck", "head": "Head", "clavicle": "Shoulder_{s}", "upper_arm": "UpperArm_{s}", "forearm": "LowerArm_{s}", "hand": "Hand_{s}", "thigh": "UpperLeg_{s}", "shank": "LowerLeg_{s}", "foot": "Foot_{s}"}, ("L", "R")),
    "daz": ("", {"pelvis": "hip", "abdomen": "abdomen", "thorax": "chest", "neck": "neck", "head": "head", "clavicle": "{s}Collar", "upper_arm": "{s}Shldr", "forearm": "{s}ForeArm", "hand": "{s}Hand", "thigh": "{s}Thigh", "shank": "{s}Shin", "foot": "{s}Foot"}, ("l", "r")),
    "smpl-x": ("", {"pelvis": "pelvis", "abdomen": "spine1", "thorax": "spine3", "neck": "neck", "head": "head", "clavicle": "{s}_collar", "upper_arm": "{s}_shoulder", "forearm": "{s}_elbow", "hand": "{s}_wrist", "thigh": "{s}_hip", "shank": "{s}_knee", "foot": "{s}_ankle"}, ("left", "right")),
    "cmu-asf": ("", {"pelvis": "root", "abdomen": "lowerback", "thorax": "thorax", "neck": "lowerneck", "head": "head", "clavicle": "{s}clavicle", "upper_arm": "{s}humerus", "forearm": "{s}radius", "hand": "{s}wrist", "thigh": "{s}femur", "shank": "{s}tibia", "foot": "{s}foot"}, ("l", "r")),
    "custom": ("", {"pelvis": "jnt_root", "abdomen": "jnt_spine_a", "thorax": "jnt_spine_b", "neck": "jnt_neck", "head": "jnt_head", "clavicle": "jnt_clav_{s}", "upper_arm": "jnt_humerus_{s}", "forearm": "jnt_radius_{s}", "hand": "jnt_palm_{s}", "thigh": "jnt_femur_{s}", "shank": "jnt_tibia_{s}", "foot": "jnt_tarsus_{s}"}, ("lf", "rt")),
    "biped": ("", {"pelvis": "Bip01 Pelvis", "abdomen": "Bip01 Spine", "thorax": "Bip01 Spine1", "neck": "Bip01 Neck", "head": "Bip01 Head", "clavicle": "Bip01 {s} Clavicle", "upper_arm": "Bip01 {s} UpperArm", "forearm": "Bip01 {s} Forearm", "hand": "Bip01 {s} Hand", "thigh": "Bip01 {s} Thigh", "shank": "Bip01 {s} Calf", "foot": "Bip01 {s} Foot"}, ("L", "R")),
}
# Where each tip (End Site) lies in its body's frame.
TIPS = {"head": [0.0, 0.0, 0.185], "hand_l": [0.0, 0.0, -0.17], "hand_r": [0.0, 0.0, -0.17], "foot_l": [0.19, 0.0, -0.064], "foot_r": [0.19, 0.0, -0.064]}
EYE = [0.08, 0.032, 0.075]  # the left eye in the head's frame
UNITS = {"m": 1.0, "cm": 0.01, "inch": 0.0254}
MIXED = ("ZXY", "XYZ", "ZYX", "YXZ", "YZX", "XZY")


@dataclass
class Convention:
    names: str = "mixamo"
    order: str = "ZXY"  # rotation channel order, intrinsic (BVH's reading); "mixed": a different one node by node
    unit: str = "cm"
    up: str = "Y"  # Y: the file's X is dessin's Y, its Y dessin's Z, its Z dessin's X (forward)
    rest: str = "T"
    size: float = 1.0  # the performer's size relative to dessin's body
    mirrored: bool = False  # a left-handed file: its first axis negated

    def order_of(self, i: int) -> str:
        return MIXED[i % len(MIXED)] if self.order == "mixed" else self.order

    def node(self, body: str) -> str:
        prefix, names, sides = NAMES[self.names]
        stem, side = (body[:-2], body[-1]) if body[-2:] in ("_l", "_r") else (body, "")
        word = sides[0] if side == "l" else sides[1] if side == "r" else ""
        return prefix + names[stem].replace("{s}", word)

    def file_axes(self) -> np.ndarray:
        """``M`` with file coordinates = ``M @`` dessin coordinates."""
        turn = {"Y": np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float), "Z": np.eye(3)}[self.up]
        return np.diag([-1.0 if self.mirrored else 1.0, 1.0, 1.0]) @ turn.T


def rest_rotations(rest: str, seed: int = 0) -> list[Rotation]:
    """World rotation of every body in the rest pose."""
    if rest == "random":
        rng = np.random.default_rng(seed)
        return [Rotation.from_rotvec(rng.uniform(-np.pi, np.pi, 3) * 0.8) for _ in range(MODEL.n_bodies)]
    angle = {"zero": 0.0, "T": 90.0, "A": 45.0}[rest]
    joints = np.zeros((MODEL.n_joints, 3))
    joints[MODEL.joint_index("shoulder_l"), 1] = np.deg2rad(angle)
    joints[MODEL.joint_index("shoulder_r"), 1] = -np.deg2rad(angle)
    rot, _ = scalar_fk(np.zeros(3), np.zeros(3), joints)
    return rot


def write(poses, conv: Convention) -> str:
    """BVH text of ``poses`` (dessin Pose objects), one frame each, in the convention."""
    to_file = conv.file_axes()
    per = conv.size / UNITS[conv.unit]
    rest = rest_rotations(conv.rest)
    children = {i: [k for k in range(MODEL.n_bodies) if MODEL.parent[k] == i] for i in range(MODEL.n_bodies)}
    order: list[int] = []
    lines = ["HIERARCHY"]

    def vec(v):
        return " ".join(f"{x:.10f}" for x in v)

    def node(i, depth):
        order.append(i)
        pad = "  " * depth
        name = MODEL.body_names[i]
        offset = rest[MODEL.parent[i]].apply(MODEL.offset[i]) if i else np.zeros(3)
        lines.append(f"{pad}{'ROOT' if i == 0 else 'JOINT'} {conv.node(name)}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {vec(to_file @ offset * per)}")
        chans = " ".join(f"{a}rotation" for a in conv.order_of(i))
        lines.append(f"{pad}  CHANNELS {6 if i == 0 else 3} {'Xposition Yposition Zposition ' if i == 0 else ''}{chans}")
        for k in children[i]:
            node(k, depth + 1)
        if name == "head" and "eye" in NAMES[conv.names][1]:  # eyes: joints without channels, as Mixamo's never turn
            for s, sign in (("l", 1.0), ("r", -1.0)):
                eye = rest[i].apply(np.multiply(EYE, [1.0, sign, 1.0]))
                lines.extend([f"{pad}  JOINT {conv.node('eye_' + s)}", pad + "  {", f"{pad}    OFFSET {vec(to_file @ eye * per)}", f"{pad}    CHANNELS 0", pad + "  }"])
        if name in TIPS:
            tip = rest[i].apply(TIPS[name])
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET {vec(to_file @ tip * per)}", pad + "  }"])
        lines.append(pad + "}")

    node(0, 0)
    lines += ["MOTION", f"Frames: {len(poses)}", "Frame Time: 0.033333"]
    for pose in poses:
        rot, org = scalar_fk(pose.root_position, pose.root_rotation, pose.joints)
        # The file's node frames: world rotations seen in the file's axes (a rotation even in mirrored axes).
        world = [Rotation.from_matrix(to_file @ (rot[i] * rest[i].inv()).as_matrix() @ to_file.T) for i in range(MODEL.n_bodies)]
        values = list(to_file @ np.asarray(org[0]) * per)
        for i in order:
            local = world[i] if i == 0 else world[MODEL.parent[i]].inv() * world[i]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # gimbal lock in some orders: any one solution is the same rotation
                values += list(local.as_euler(conv.order_of(i), degrees=True))
        lines.append(" ".join(f"{v:.10f}" for v in values))
    return "\n".join(lines) + "\n"
