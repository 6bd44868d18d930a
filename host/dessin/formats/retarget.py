"""Retargeting: dessin poses from frames of any motion-capture skeleton.

Only where the skeleton's joints are in each frame is used, never its rest
pose or its joints' local axes, so a T-pose skeleton and an A-pose skeleton
(or one whose bones all point along X at rest) give the same dessin pose for
the same motion:

1. Landmarks (:mod:`dessin.formats.landmarks`): the hip, knee, ankle,
   shoulder, elbow and wrist joints, and where present the neck, head, head
   top, clavicles, balls of the feet and knuckles, by the skeleton's naming
   scheme or a ``--map`` file. dessin's two spine joints are placed along the
   spine chain at the model's own proportions of arc length.
2. Axes and size: the up axis is the mean direction from the hips to the neck
   over the clip, snapped to the nearest file axis; the file's axes are turned
   so that it becomes Z (a Y-up file's Z, its usual forward, becomes X). The
   file is scaled by the ratio of dessin's leg length (hip to ankle) to the
   skeleton's, so units never matter (the nearest common unit is reported).
   A left-handed file (toes pointing backwards in its hips-and-spine frame)
   is mirrored back.
3. Fit: body by body from the pelvis outwards, each joint's ZXY angles are
   the least-squares fit of its segment's direction to the landmarks' (with a
   weaker pair fixing the twist: the bend plane of the next joint, the line
   of the hips or shoulders, the foot), on the joint's free axes only (the
   knee and elbow stay hinges), with a small pull towards 0 for what the
   landmarks leave open (the twist of a straight limb).
4. Placement: the root (pelvis) sits at the scaled hip position; the pose is
   then lowered or raised so that its lowest point rests on the floor
   (z = 0). Floor contacts go on the feet that touch the mocap's floor (the
   lowest its ankles and toes reach in the clip) and on every body whose
   lowest contact point lies within 3 cm of the floor
   (``model.floor.floor_contacts``, as for the doll).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from dessin.errors import UserError
from dessin.formats.skeleton import Skeleton, world_positions
from dessin.formats.landmarks import SIDES, only_child, spine_top, match, schemes, spine_chain
from dessin.model.body import BodyModel
from dessin.model.kinematics import forward
from dessin.model.pose import Contact, Pose
from dessin.model.floor import floor_contacts, lowest_heights
from dessin.model.rotation import euler_zxy_from_matrix, matrix_from_euler_zxy

ANALYSIS_FRAMES = 500  # frames sampled for the up axis, the scale and the floor
TWIST_PULL = 0.03  # weight of the pull towards 0 on each free angle
MISS_RETRY = 0.02  # a segment this far (about 1 degree) off its direction after the fit is fitted again from 0
FOOT_CONTACT_TOL = 0.04  # of the leg length: a foot this close to the clip's floor is on it
MIN_SEGMENT = 0.02  # of the leg length: shorter optional segments (a finger base at the wrist) are dropped

# Landmarks that are a dessin body's joint centre (its origin).
JOINT_BODY = {"neck": "neck", "head": "head"} | {
    f"{lm}_{s}": f"{body}_{s}"
    for s in SIDES
    for lm, body in (("hip", "thigh"), ("knee", "shank"), ("ankle", "foot"), ("clavicle", "clavicle"), ("shoulder", "upper_arm"), ("elbow", "forearm"), ("wrist", "hand"))
}
# Segments compared by the accuracy measure: (name, from landmark, to landmark).
LIMB_SEGMENTS = tuple(
    (f"{seg}_{s}", f"{a}_{s}", f"{b}_{s}")
    for s in SIDES
    for seg, a, b in (("upper_arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"), ("hand", "wrist", "hand"), ("thigh", "hip", "knee"), ("shank", "knee", "ankle"), ("foot", "ankle", "toe"))
)


# ---------------------------------------------------------------- axes and scale


AXIS_NAMES = ("X", "Y", "Z")


def axes_turn(up: str) -> np.ndarray:
    """Rotation taking the file's axes to dessin's: ``up`` ('Y', '-Z', ...) to +Z, the next axis in turn to +X."""
    sign = -1.0 if up.startswith("-") else 1.0
    k = AXIS_NAMES.index(up[-1].upper())
    z = np.zeros(3)
    z[k] = sign
    x = np.zeros(3)
    x[(k + 1) % 3] = 1.0
    return np.array([x, np.cross(z, x), z])


def detect_up(trunk: np.ndarray) -> str:
    """The file axis nearest the mean hips-to-neck direction, e.g. 'Y' or '-Z'."""
    d = (trunk / np.linalg.norm(trunk, axis=-1, keepdims=True)).mean(axis=0)
    k = int(np.argmax(np.abs(d)))
    return ("-" if d[k] < 0 else "") + AXIS_NAMES[k]


def is_mirrored(raw: np.ndarray, nodes: dict[str, int]) -> bool:
    """True when the file is left-handed: its toes point backwards in the frame its hips and
    spine make (X = left x up), as in some exports from left-handed tools."""
    left, right = raw[:, nodes["hip_l"]], raw[:, nodes["hip_r"]]
    forward = np.cross(left - right, raw[:, nodes.get("neck", nodes["shoulder_l"])] - 0.5 * (left + right))
    toes = [raw[:, nodes[f"{t}_{s}"]] - raw[:, nodes[f"ankle_{s}"]] for s in SIDES for t in ("toe", "toe_end") if f"{t}_{s}" in nodes]
    return bool(toes) and float(np.mean([np.sum(forward * t, axis=-1) for t in toes])) < 0


def detect_units(leg_file_units: float) -> str:
    units = dict(schemes()["units"])
    typical = units.pop("typical_leg_m")
    return min(units, key=lambda u: abs(np.log(leg_file_units * units[u] / typical)))


def _leg_length(pos: np.ndarray, nodes: dict[str, int]) -> float:
    legs = [
        np.linalg.norm(pos[:, nodes[f"knee_{s}"]] - pos[:, nodes[f"hip_{s}"]], axis=-1) + np.linalg.norm(pos[:, nodes[f"ankle_{s}"]] - pos[:, nodes[f"knee_{s}"]], axis=-1)
        for s in SIDES
    ]
    return float(np.median(np.concatenate(legs)))


def model_leg_length(model: BodyModel) -> float:
    return float(np.linalg.norm(model.offset[model.body_index("shank_l")]) + np.linalg.norm(model.offset[model.body_index("foot_l")]))


def _spine_fractions(model: BodyModel) -> tuple[float, float]:
    """Where dessin's abdomen and thorax joints lie along its spine from the hips to the neck, by arc length."""
    lengths = [np.linalg.norm(model.offset[model.body_index(b)]) for b in ("abdomen", "thorax", "neck")]
    total = sum(lengths)
    return lengths[0] / total, (lengths[0] + lengths[1]) / total


def _along(points: np.ndarray, fraction: float) -> np.ndarray:
    """The point at ``fraction`` of the arc length of polylines ``(F, K, 3)`` -> ``(F, 3)``."""
    seg = np.linalg.norm(np.diff(points, axis=1), axis=-1)  # (F, K-1)
    cum = np.concatenate([np.zeros((len(points), 1)), np.cumsum(seg, axis=1)], axis=1)
    target = fraction * cum[:, -1]
    out = np.empty((len(points), 3))
    for f in range(len(points)):
        k = int(np.clip(np.searchsorted(cum[f], target[f]) - 1, 0, points.shape[1] - 2))
        t = 0.0 if seg[f, k] < 1e-12 else (target[f] - cum[f, k]) / seg[f, k]
        out[f] = points[f, k] + t * (points[f, k + 1] - points[f, k])
    return out


# ---------------------------------------------------------------- the source skeleton


@dataclass
class Source:
    """A motion-capture skeleton, analysed once for all its frames."""

    sk: Skeleton
    where: str
    scheme: str
    nodes: dict[str, int]
    spine: list[int]
    up: str
    units: str
    turn: np.ndarray  # (3, 3) file axes -> dessin axes (a reflection for a left-handed file)
    scale: float  # file units -> dessin metres (leg-length ratio)
    fractions: tuple[float, float]  # where dessin's abdomen and thorax joints lie along the spine chain
    foot_floor: dict[str, float] = field(default_factory=dict)  # lowest height in the clip (dessin m) of ankle, toe

    @property
    def mirrored(self) -> bool:
        return bool(np.linalg.det(self.turn) < 0)

    def landmarks(self, frames) -> dict[str, np.ndarray]:
        """Landmarks ``(F, 3)`` in dessin's axes and scale (heights from the file's zero), plus ``abdomen``, ``thorax``."""
        pos = np.einsum("ij,fnj->fni", self.turn, world_positions(self.sk, frames)) * self.scale
        lm = {name: pos[:, i] for name, i in self.nodes.items()}
        hip_mid = 0.5 * (lm["hip_l"] + lm["hip_r"])
        chain = np.concatenate([hip_mid[:, None], pos[:, self.spine]], axis=1)
        if "neck" not in lm:  # the base of the neck: between the clavicles' inner ends (or the shoulders)
            pair = "clavicle" if "clavicle_l" in lm and "clavicle_r" in lm else "shoulder"
            lm["neck"] = 0.5 * (lm[f"{pair}_l"] + lm[f"{pair}_r"])
            chain = np.concatenate([chain, lm["neck"][:, None]], axis=1)
        lm["abdomen"] = _along(chain, self.fractions[0])
        lm["thorax"] = _along(chain, self.fractions[1])
        return lm


# Optional landmarks and the landmark their segment starts from.
SEGMENT_BASE = {"toe": "ankle", "toe_end": "ankle", "hand": "wrist", "clavicle": "shoulder", "head_top": "head"}


def _lengthy(sk: Skeleton, nodes: dict[str, int], raw: np.ndarray, leg: float) -> dict[str, int]:
    """``nodes`` without optional landmarks at their segment's base (a finger base at the wrist), which tell
    no direction; such a node's only child stands in for it where there is one."""
    out = dict(nodes)
    for lm in nodes:
        side = lm[-2:] if lm[-2:] in ("_l", "_r") else ""
        base = SEGMENT_BASE.get(lm[: len(lm) - len(side)])
        ref = nodes.get(f"{base}{side}") if base else None
        if ref is None:
            continue
        while np.median(np.linalg.norm(raw[:, out[lm]] - raw[:, ref], axis=-1)) < MIN_SEGMENT * leg:
            child = only_child(sk, out[lm]) if not lm.startswith("clavicle") else None
            if child is None:
                del out[lm]
                break
            out[lm] = child
    return out


def analyse(sk: Skeleton, model: BodyModel, *, where: str, skeleton_map: dict | None = None, up: str | None = None) -> Source:
    scheme, nodes = match(sk, where=where, skeleton_map=skeleton_map)
    spine = spine_chain(sk, nodes, where)
    sample = np.unique(np.linspace(0, sk.n_frames - 1, min(sk.n_frames, ANALYSIS_FRAMES)).astype(int))
    raw = world_positions(sk, sample)
    hip_mid = 0.5 * (raw[:, nodes["hip_l"]] + raw[:, nodes["hip_r"]])
    if up is None:
        up = detect_up(raw[:, spine_top(sk, nodes)] - hip_mid)
    leg = _leg_length(raw, nodes)
    if leg <= 0:
        raise UserError("the legs have no length (hip, knee and ankle at one point)", where=where)
    nodes = _lengthy(sk, nodes, raw, leg)
    turn = axes_turn(up)
    if is_mirrored(raw, nodes):  # mirror it back across the file's left-right plane
        turn = turn @ np.diag(np.where(np.abs(turn[1]) > 0.5, -1.0, 1.0))
    src = Source(sk, where, scheme, nodes, spine, up, detect_units(leg), turn, model_leg_length(model) / leg, _spine_fractions(model))
    heights = np.einsum("j,fnj->fn", src.turn[2], raw) * src.scale
    for lm in ("ankle", "toe", "toe_end"):
        cols = [src.nodes[f"{lm}_{s}"] for s in SIDES if f"{lm}_{s}" in src.nodes]
        if cols:
            src.foot_floor[lm] = float(heights[:, cols].min())
    return src


# ---------------------------------------------------------------- the fit


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v * 0.0


def _dessin_points(model: BodyModel) -> dict[str, tuple[str, np.ndarray]]:
    """Landmarks on dessin's bodies that are not joint centres: landmark -> (body, point in its frame)."""
    out = {}
    for lm, spec in schemes()["dessin"].items():
        for s in SIDES if spec["body"].endswith("_l") else ("",):
            body = spec["body"][:-2] + f"_{s}" if s else spec["body"]
            p = np.asarray(spec["point"], dtype=float) * ([1.0, -1.0, 1.0] if s == "r" else 1.0)
            out[f"{lm}_{s}" if s else lm] = (body, p)
    return out


def _toe(lm: dict, s: str) -> tuple[str, np.ndarray] | None:
    name = f"toe_{s}" if f"toe_{s}" in lm else f"toe_end_{s}" if f"toe_end_{s}" in lm else None
    return (name, lm[name]) if name else None


def _pairs(model: BodyModel, body: str, lm: dict[str, np.ndarray], points: dict) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """``(u, v, weight)``: the body's local direction ``u`` (zero pose) should point along world ``v``."""
    ex, ey, ez = np.eye(3)
    side = body[-1] if body[-2:] in ("_l", "_r") else ""

    def g(name):  # the landmark on this body's side
        return lm.get(f"{name}_{side}")

    if body == "abdomen":
        twist = _unit(_unit(lm["hip_l"] - lm["hip_r"]) + _unit(lm["shoulder_l"] - lm["shoulder_r"]))
        return [(ez, _unit(lm["thorax"] - lm["abdomen"]), 1.0), (ey, twist, 0.3)]
    if body == "thorax":
        return [(ez, _unit(lm["neck"] - lm["thorax"]), 1.0), (ey, _unit(lm["shoulder_l"] - lm["shoulder_r"]), 0.5)]
    if body == "neck":
        return [(ez, _unit(lm["head"] - lm["neck"]), 1.0)] if "head" in lm else []
    if body == "head":
        out = [(ez, _unit(lm["head_top"] - lm["head"]), 1.0)] if "head_top" in lm and "head" in lm else []
        return out + ([(ey, _unit(lm["eye_l"] - lm["eye_r"]), 0.5)] if "eye_l" in lm and "eye_r" in lm else [])
    stem = body[:-2]
    if stem == "clavicle":
        along = _unit(model.offset[model.body_index(f"upper_arm_{side}")])  # the clavicle's own line to the shoulder
        return [(along, _unit(g("shoulder") - g("clavicle")), 1.0)] if g("clavicle") is not None else []
    if stem == "upper_arm":
        a, b = _unit(g("elbow") - g("shoulder")), _unit(g("wrist") - g("elbow"))
        bend = np.cross(a, b)
        return [(-ez, a, 1.0), (-ey, _unit(bend), float(np.linalg.norm(bend)))]
    if stem == "forearm":
        return [(-ez, _unit(g("wrist") - g("elbow")), 1.0)]
    if stem == "hand":
        return [(-ez, _unit(g("hand") - g("wrist")), 1.0)] if g("hand") is not None else []
    toe = _toe(lm, side)
    foot = _unit(toe[1] - g("ankle")) if toe else None
    if stem == "thigh":
        a, b = _unit(g("knee") - g("hip")), _unit(g("ankle") - g("knee"))
        bend = np.cross(a, b)
        out = [(-ez, a, 1.0), (ey, _unit(bend), float(np.linalg.norm(bend)))]
        return out + ([(ex, _unit(foot - a * (foot @ a)), 0.2)] if foot is not None else [])
    if stem == "shank":
        # The knee is a hinge: once bent, the shank's direction fixes its twist, and the foot would
        # only pull it off; nearly straight, the knee's z turns the shank about itself and the foot tells how far.
        a = _unit(g("ankle") - g("knee"))
        straight = max(0.0, 1.0 - float(np.linalg.norm(np.cross(_unit(g("knee") - g("hip")), a))) / 0.2)
        return [(-ez, a, 1.0)] + ([(ex, _unit(foot - a * (foot @ a)), 0.2 * straight)] if foot is not None and straight > 0 else [])
    if stem == "foot" and toe:
        return [(_unit(points[toe[0]][1]), foot, 1.0)]
    return []


def _kabsch(pairs, weak_frame: np.ndarray | None = None) -> np.ndarray:
    """The rotation that best turns each ``u`` onto its ``v`` (weighted), pulled weakly towards ``weak_frame``."""
    h = np.zeros((3, 3))
    for u, v, w in pairs:
        h += w * np.outer(v, u)
    if weak_frame is not None:
        h += 0.05 * weak_frame
    u_, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(u_ @ vt)) or 1.0
    return u_ @ np.diag([1.0, 1.0, d]) @ vt


def _fit_joint(free: np.ndarray, parent_rot: np.ndarray, pairs) -> np.ndarray:
    """ZXY angles of one joint: least squares on its free axes, from two starts."""
    if not pairs:
        return np.zeros(3)

    def angles(x):
        th = np.zeros(3)
        th[free] = x
        return th

    def residual(x):
        r = parent_rot @ matrix_from_euler_zxy(angles(x))
        return np.concatenate([w * (r @ u - v) for u, v, w in pairs] + [TWIST_PULL * x])

    guess = euler_zxy_from_matrix(parent_rot.T @ _kabsch(pairs, parent_rot))[free]
    best = least_squares(residual, guess, method="lm")
    if np.linalg.norm(best.fun[:3]) > MISS_RETRY:  # a hinge the Kabsch guess misled: try again from straight
        again = least_squares(residual, np.zeros(int(free.sum())), method="lm")
        best = again if again.cost < best.cost else best
    th = angles(best.x)
    # The principal ZXY form of the same rotation (x within +-90 degrees) where all axes are free.
    return euler_zxy_from_matrix(matrix_from_euler_zxy(th)) if free.all() else (th + np.pi) % (2 * np.pi) - np.pi


def fit(model: BodyModel, lm: dict[str, np.ndarray]) -> Pose:
    """The pose (angles and root) whose segments point along the landmarks' ``lm`` (one frame, dessin axes)."""
    points = _dessin_points(model)
    ey, ez = np.eye(3)[1:]
    hip_mid = 0.5 * (lm["hip_l"] + lm["hip_r"])
    root = _kabsch([(ey, _unit(lm["hip_l"] - lm["hip_r"]), 1.0), (ez, _unit(lm["abdomen"] - hip_mid), 0.5)])
    rot = {0: root}
    joints = np.zeros((model.n_joints, 3))
    free = ~model.locked
    for i in range(1, model.n_bodies):
        p = model.parent[i]
        joints[i - 1] = _fit_joint(free[i - 1], rot[p], _pairs(model, model.body_names[i], lm, points))
        rot[i] = rot[p] @ matrix_from_euler_zxy(joints[i - 1])
    pose = Pose.zero(model)
    pose.root_rotation = euler_zxy_from_matrix(root)
    pose.root_position = hip_mid.copy()
    pose.joints = joints
    return pose


def dessin_landmarks(model: BodyModel, pose: Pose) -> dict[str, np.ndarray]:
    """The same landmarks on dessin's body in ``pose``."""
    fr = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    out = {lm: fr.origin[0, model.body_index(b)] for lm, b in JOINT_BODY.items()}
    for lm, (body, p) in _dessin_points(model).items():
        out[lm] = fr.point(model.body_index(body), p)[0]
    return out


def trunk_frame(lm: dict[str, np.ndarray]) -> np.ndarray:
    """Rows X (forward), Y (left), Z (up) of the frame built from the hips and the hips-to-neck line."""
    y = _unit(lm["hip_l"] - lm["hip_r"])
    z = _unit(lm["neck"] - 0.5 * (lm["hip_l"] + lm["hip_r"]))
    z = _unit(z - y * (z @ y))
    return np.array([np.cross(y, z), y, z])


def segment_errors(model: BodyModel, pose: Pose, lm: dict[str, np.ndarray]) -> dict[str, float]:
    """Degrees between each limb segment of ``pose`` and of the mocap (landmarks ``lm``), each in its own trunk frame."""
    ours = dessin_landmarks(model, pose)
    f_mocap, f_ours = trunk_frame(lm), trunk_frame(ours)
    out = {}
    for seg, a, b in LIMB_SEGMENTS:
        if b.startswith("toe_") and b not in lm:
            b = b.replace("toe_", "toe_end_")
        if a not in lm or b not in lm:
            continue
        d1 = f_mocap @ _unit(lm[b] - lm[a])
        d2 = f_ours @ _unit(ours[b] - ours[a])
        out[seg] = float(np.degrees(np.arccos(np.clip(d1 @ d2, -1.0, 1.0))))
    return out


# ---------------------------------------------------------------- poses


def _settle(model: BodyModel, src: Source, pose: Pose, lm: dict[str, np.ndarray]) -> list[Contact]:
    """Rest the pose's lowest point on the floor; contacts on the feet on the mocap's floor and the bodies on dessin's."""
    tol = FOOT_CONTACT_TOL * model_leg_length(model)
    feet = []
    for s in SIDES:
        gaps = [lm[f"{name}_{s}"] @ np.array([0, 0, 1.0]) - floor for name, floor in src.foot_floor.items() if f"{name}_{s}" in lm]
        if gaps and min(gaps) < tol:
            feet.append(f"foot_{s}")
    fr = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    pose.root_position = pose.root_position - np.array([0.0, 0.0, min(lowest_heights(model, fr).values())])
    near = {c.body for c in floor_contacts(model, fr)}  # heights above the lowest: the same after the shift
    return [Contact(body=b, normal=np.array([0.0, 0.0, 1.0])) for b in model.body_names if b in near or b in feet]


def poses(sk: Skeleton, frames: list[int], *, model: BodyModel, where: str, floor: bool = True, skeleton_map: dict | None = None, up: str | None = None) -> list[Pose]:
    src = analyse(sk, model, where=where, skeleton_map=skeleton_map, up=up)
    lms = src.landmarks(frames)
    out = []
    for n, k in enumerate(frames):
        lm = {name: v[n] for name, v in lms.items()}
        pose = fit(model, lm)
        contacts = _settle(model, src, pose, lm)
        if floor:
            pose.contacts = contacts
        pose.name = f"frame {k} of {where}"
        pose.extra["source"] = {"file": where, "frame": k, "skeleton": src.scheme, "units": src.units, "up": src.up, "mirrored": src.mirrored}
        out.append(pose)
    return out
