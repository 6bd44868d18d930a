"""The body model: 19 rigid bodies in a tree, 18 three-axis joints.

Everything numeric comes from ``data/body.toml`` (masses, geometry, ranges of
motion, contact points, and their sources); this module only resolves the
left/right mirroring and lays the data out as arrays for batched kernels.

Order: bodies are in the file's order, parents before children, pelvis first.
Joint ``j`` moves body ``j + 1``; joint angle arrays are ``(18, 3)`` in the
ZXY order ``(z, x, y)``.
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from dessin.model import sides

AXES = ("z", "x", "y")  # column order of every joint-angle array
GRASP = "grasp"  # the body point a load hangs from (not a contact point)


@dataclass(frozen=True)
class BodyModel:
    body_names: tuple[str, ...]
    parent: np.ndarray  # (19,) index of each body's parent, -1 for the root
    offset: np.ndarray  # (19, 3) joint centre in the parent's frame (zero pose)
    com: np.ndarray  # (19, 3) centre of mass in the body's own frame
    mass: np.ndarray  # (19,) kg
    length: np.ndarray  # (19,) m, for drawing
    radius: np.ndarray  # (19,) m, for drawing
    axis: np.ndarray  # (19, 3) the segment's long direction in its frame
    joint_names: tuple[str, ...]
    joint_weight: np.ndarray  # (18,) the paper's w_i
    joint_range: np.ndarray  # (18, 3, 2) [min, max] radians, axes (z, x, y)
    points: dict[str, dict[str, np.ndarray]]  # body -> point name -> (3,) in body frame
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    data: dict = field(default_factory=dict, repr=False)  # the parsed file, for extensions

    @property
    def n_bodies(self) -> int:
        return len(self.body_names)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    def body_index(self, name: str) -> int:
        return self._body_index[name]

    def joint_index(self, name: str) -> int:
        return self._joint_index[name]

    @functools.cached_property
    def _body_index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.body_names)}

    @functools.cached_property
    def _joint_index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.joint_names)}

    @functools.cached_property
    def locked(self) -> np.ndarray:
        """(18, 3) True where an axis has no range of motion (a hinge's other axes)."""
        return self.joint_range[..., 1] <= self.joint_range[..., 0]

    def joint_of_body(self, body: str) -> str | None:
        """The joint that moves ``body`` (None for the root)."""
        i = self.body_index(body)
        return None if i == 0 else self.joint_names[i - 1]


def _mirror_range(rng: dict) -> dict:
    """Right side from left: X and Z angles negate, so [a, b] becomes [-b, -a]."""
    out = dict(rng)
    for ax in ("z", "x"):
        lo, hi = rng[ax]
        out[ax] = [-hi, -lo]
    return out


def _resolve_bodies(raw: list[dict]) -> list[dict]:
    by_name = {b["name"]: b for b in raw}
    out = []
    for b in raw:
        if "mirror" in b:
            src = by_name[b["mirror"]]
            b = dict(src, name=b["name"], parent=sides.other(src["parent"]))
            for key in ("offset", "com", "axis"):
                if key in b:
                    b[key] = list(np.asarray(src[key]) * sides.SAGITTAL)
        out.append(b)
    return out


def _resolve_joints(raw: dict) -> dict[str, dict]:
    out = {}
    for name, j in raw.items():
        if "mirror" in j:
            src = raw[j["mirror"]]
            j = dict(src, child=sides.other(src["child"]), range_deg=_mirror_range(src["range_deg"]))
        out[name] = j
    return out


def _resolve_points(raw: dict) -> dict[str, dict[str, np.ndarray]]:
    out = {}
    for body, pts in raw.items():
        out[body] = {k: np.asarray(v, dtype=float) for k, v in pts.items()}
        if sides.side(body) == "l":
            out[sides.other(body)] = {k: np.asarray(v, dtype=float) * sides.SAGITTAL for k, v in pts.items()}
    return out


def build_model(data: dict) -> BodyModel:
    """A :class:`BodyModel` from the parsed contents of a body file."""
    bodies = _resolve_bodies(data["body"])
    names = tuple(b["name"] for b in bodies)
    index = {n: i for i, n in enumerate(names)}
    parent = np.array([index[b["parent"]] if b["parent"] else -1 for b in bodies])
    if parent[0] != -1 or any(parent[i] >= i for i in range(1, len(names))):
        raise ValueError("body file: bodies must list each parent before its children, root first")

    joints = _resolve_joints(data["joint"])
    by_child = {j["child"]: name for name, j in joints.items()}
    joint_names = tuple(by_child[n] for n in names[1:])
    jrange = np.array(
        [[joints[j]["range_deg"][ax] for ax in AXES] for j in joint_names], dtype=float
    )

    def col(key, default):
        return np.array([b.get(key, default) for b in bodies], dtype=float)

    return BodyModel(
        body_names=names,
        parent=parent,
        offset=col("offset", [0.0, 0.0, 0.0]),
        com=col("com", [0.0, 0.0, 0.0]),
        mass=col("mass", 0.0),
        length=col("length", 0.1),
        radius=col("radius", 0.03),
        axis=col("axis", [0.0, 0.0, -1.0]),
        joint_names=joint_names,
        joint_weight=np.array([joints[j]["weight"] for j in joint_names], dtype=float),
        joint_range=np.deg2rad(jrange),
        points=_resolve_points(data.get("points", {})),
        gravity=np.asarray(data.get("gravity", [0.0, 0.0, -9.81]), dtype=float),
        data=data,
    )


@functools.cache
def default_model() -> BodyModel:
    """The shipped ~160 cm, 52.7 kg model (``dessin/data/body.toml``)."""
    text = resources.files("dessin").joinpath("data/body.toml").read_text(encoding="utf-8")
    return build_model(tomllib.loads(text))
