"""The pose: the one object that travels the whole data flow, and its file.

A :class:`Pose` holds the root placement, the 18 joints' ZXY angles (radians,
``(18, 3)`` in the model's joint order), and the scene constraints of the
seed paper: contacts C, position targets P and hanging loads. The pose file
(``"format": "dessin.pose/1"``, docs/DESIGN.md) stores angles in degrees; a
joint it leaves out is at 0 (the zero pose's angle), so a file may list only
the joints it bends. An angle outside its joint's range of motion is accepted
with a warning; one outside by more than a turn is an error.

Reading validates everything a person can get wrong and raises
:class:`~dessin.errors.UserError` naming the file and the field.
"""

from __future__ import annotations

import copy
import json
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from dessin import atomic
from dessin.model.body import AXES, BodyModel, default_model
from dessin.errors import UserError, cannot_read
from dessin.fields import FieldReader

FORMAT = "dessin.pose/1"
DEFAULT_CONTACT_WEIGHT = 1000.0
DEFAULT_TARGET_WEIGHT = 1000.0


class RangeWarning(UserWarning):
    """A joint angle lies outside the model's range of motion (accepted)."""


@dataclass
class Contact:
    body: str
    normal: np.ndarray  # unit (3,), out of the surface towards the body
    weight: float = DEFAULT_CONTACT_WEIGHT
    friction: float | None = None  # coefficient; None: the contact model's default
    weight_given: bool = True  # False: the file gave none (the objective's option default applies)
    slide: bool = True  # False: the body may not slide within the contact plane ("slide": false)


@dataclass
class Target:
    body: str
    axes: np.ndarray  # (3,) of 0/1: which world coordinates are held
    weight: float = DEFAULT_TARGET_WEIGHT
    weight_given: bool = True  # False: the file gave none (the objective's option default applies)


@dataclass
class Load:
    body: str
    mass: float  # kg, hanging from the body's grasp point


@dataclass
class Pose:
    root_position: np.ndarray  # (3,) m
    root_rotation: np.ndarray  # (3,) ZXY rad
    joints: np.ndarray  # (18, 3) ZXY rad
    name: str = ""
    contacts: list[Contact] = field(default_factory=list)
    targets: list[Target] = field(default_factory=list)
    loads: list[Load] = field(default_factory=list)
    options: dict = field(default_factory=dict)  # objective weights and the like
    report: dict | None = None
    extra: dict = field(default_factory=dict)  # unknown top-level keys, kept on save

    @classmethod
    def zero(cls, model: BodyModel | None = None, *, name: str = "zero") -> "Pose":
        """Anatomical standing with the feet on the floor (z = 0 under the soles)."""
        model = model or default_model()
        sole = min(p[2] for p in model.points["foot_l"].values())
        height = -(model.offset[model.body_index("shank_l")][2] + model.offset[model.body_index("foot_l")][2] + sole)
        return cls(
            root_position=np.array([0.0, 0.0, height]),
            root_rotation=np.zeros(3),
            joints=np.zeros((model.n_joints, 3)),
            name=name,
        )

    def copy(self) -> "Pose":
        return copy.deepcopy(self)

    def with_angles(self, root_position=None, joints=None, root_rotation=None) -> "Pose":
        """A copy with the given parts replaced (scene constraints kept)."""
        p = self.copy()
        if root_position is not None:
            p.root_position = np.array(root_position, dtype=float)
        if root_rotation is not None:
            p.root_rotation = np.array(root_rotation, dtype=float)
        if joints is not None:
            p.joints = np.array(joints, dtype=float)
        return p

    def joint(self, model: BodyModel, name: str) -> np.ndarray:
        return self.joints[model.joint_index(name)]

    def to_dict(self, model: BodyModel | None = None) -> dict:
        model = model or default_model()
        d = dict(self.extra)
        d.update(
            {
                "format": FORMAT,
                "name": self.name,
                "root": {
                    "position": _floats(self.root_position),
                    "rotation": _floats(np.rad2deg(self.root_rotation)),
                },
                "joints": {
                    n: _floats(np.rad2deg(self.joints[i])) for i, n in enumerate(model.joint_names)
                },
                "contacts": [_contact_dict(c) for c in self.contacts],
                "targets": [_target_dict(t) for t in self.targets],
                "loads": [{"body": ld.body, "mass": ld.mass} for ld in self.loads],
            }
        )
        if self.options:
            d["options"] = self.options
        if self.report is not None:
            d["report"] = self.report
        return d

    def save(self, path, model: BodyModel | None = None) -> None:
        """Write the pose file atomically. A NaN or infinite angle or position is refused, nothing
        written: JSON has no such number, and a reader would take the pose for a real one."""
        model = model or default_model()
        bad = self._non_finite(model)
        if bad:
            raise UserError(f"cannot write: {bad} is not finite (NaN or inf); nothing was written", where=str(path))
        atomic.write_json(path, self.to_dict(model))

    def _non_finite(self, model: BodyModel) -> str | None:
        """The first field holding a NaN or an infinity, by its pose-file name, or None."""
        fields = [("root.position", self.root_position), ("root.rotation", self.root_rotation)]
        fields += [(f"joints.{n}", self.joints[i]) for i, n in enumerate(model.joint_names)]
        return next((name for name, v in fields if not np.isfinite(v).all()), None)


def _floats(a) -> list[float]:
    return [round(float(v), 10) + 0.0 for v in a]


def _contact_dict(c: Contact) -> dict:
    d = {"body": c.body, "normal": _floats(c.normal)}
    if c.weight_given:
        d["weight"] = c.weight
    if c.friction is not None:
        d["friction"] = c.friction
    if not c.slide:
        d["slide"] = False
    return d


def _target_dict(t: Target) -> dict:
    d = {"body": t.body, "axes": [int(a) for a in t.axes]}
    if t.weight_given:
        d["weight"] = t.weight
    return d


# ---------------------------------------------------------------- reading


class _Reader(FieldReader):
    """Validates one pose document; every error names the file and field."""

    def __init__(self, where: str, model: BodyModel):
        super().__init__(where)
        self.model = model

    def body(self, value, fieldname: str) -> str:
        return self.name(value, fieldname, self.model.body_names, "body", "bodies")

    def items(self, doc: dict, key: str) -> list:
        value = doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(key, "expected a list of objects")
        return value

    def pose(self, doc) -> Pose:
        if not isinstance(doc, dict):
            raise UserError("expected a JSON object (a dessin.pose/1 pose file)", where=self.where)
        if not {"format", "root", "joints"} & set(doc):
            raise UserError(
                f"not a {FORMAT} pose file: it has none of 'format', 'root', 'joints' "
                "(for an example: dessin optimize pose1 -o example.json)",
                where=self.where,
            )
        fmt = doc.get("format", FORMAT)
        if fmt != FORMAT:
            raise self.fail("format", f"expected {json.dumps(FORMAT)}, got {json.dumps(fmt)}")
        root = doc.get("root", {})
        if not isinstance(root, dict):
            raise self.fail("root", "expected an object with 'position' and 'rotation'")
        position = self.vector(root.get("position", [0.0, 0.0, 0.0]), "root.position")
        rotation = np.deg2rad(self.vector(root.get("rotation", [0.0, 0.0, 0.0]), "root.rotation"))
        joints = self.joints(doc.get("joints", {}))
        known = {"format", "name", "root", "joints", "contacts", "targets", "loads", "options", "report"}
        options = doc.get("options", {})
        if not isinstance(options, dict):
            raise self.fail("options", "expected an object")
        name = doc.get("name", "")
        return Pose(
            root_position=position,
            root_rotation=rotation,
            joints=joints,
            name=str(name),
            contacts=[self.contact(c, f"contacts[{i}]") for i, c in enumerate(self.items(doc, "contacts"))],
            targets=[self.target(t, f"targets[{i}]") for i, t in enumerate(self.items(doc, "targets"))],
            loads=[self.load(ld, f"loads[{i}]") for i, ld in enumerate(self.items(doc, "loads"))],
            options=options,
            report=doc.get("report"),
            extra={k: v for k, v in doc.items() if k not in known},
        )

    def joints(self, value) -> np.ndarray:
        """The ``joints`` object: a joint left out is at 0 (the pinned format's rule)."""
        if not isinstance(value, dict):
            raise self.fail("joints", "expected an object mapping joint names to [z, x, y] degrees")
        out = np.zeros((self.model.n_joints, 3))
        for name, angles in value.items():
            j = self.model.joint_index(self.name(name, f"joints.{name}", self.model.joint_names, "joint"))
            out[j] = np.deg2rad(self.vector(angles, f"joints.{name}"))
            self.check_range(name, out[j], self.model.joint_range[j])
        return out

    def check_range(self, name: str, angles: np.ndarray, joint_range: np.ndarray) -> None:
        """Outside the range of motion: a warning; by more than a turn: surely a mistake, an error."""
        lo, hi = joint_range[:, 0], joint_range[:, 1]
        beyond = (angles < lo - 2 * np.pi) | (angles > hi + 2 * np.pi)
        outside = (angles < lo - 1e-9) | (angles > hi + 1e-9)
        if not np.any(outside):
            return
        axes = ", ".join(
            f"{AXES[k]}={np.rad2deg(angles[k]):.1f} not in [{np.rad2deg(lo[k]):.0f}, {np.rad2deg(hi[k]):.0f}]"
            for k in np.flatnonzero(beyond if np.any(beyond) else outside)
        )
        if np.any(beyond):
            raise self.fail(f"joints.{name}", f"more than a turn outside the range of motion ({axes}); angles are [z, x, y] in degrees")
        warnings.warn(f"{self.where}: joints.{name}: outside the range of motion ({axes})", RangeWarning, stacklevel=3)

    def contact(self, c: dict, f: str) -> Contact:
        body = self.body(c.get("body"), f"{f}.body")
        normal = self.vector(c.get("normal"), f"{f}.normal")
        norm = float(np.linalg.norm(normal))
        if norm < 1e-9:
            raise self.fail(f"{f}.normal", "is zero; give the direction out of the surface, e.g. [0, 0, 1] for a floor")
        weight = self.number(c.get("weight", DEFAULT_CONTACT_WEIGHT), f"{f}.weight", positive=True)
        friction = c.get("friction")
        if friction is not None:
            friction = self.number(friction, f"{f}.friction")
            if friction < 0:
                raise self.fail(f"{f}.friction", f"must be 0 or more, got {friction}")
        slide = c.get("slide", True)
        if not isinstance(slide, bool):
            raise self.fail(f"{f}.slide", f"must be true or false, got {json.dumps(slide)}")
        return Contact(body=body, normal=normal / norm, weight=weight, friction=friction, weight_given="weight" in c,
                       slide=slide)

    def target(self, t: dict, f: str) -> Target:
        body = self.body(t.get("body"), f"{f}.body")
        axes = self.vector(t.get("axes"), f"{f}.axes")
        if not np.all(np.isin(axes, (0.0, 1.0))):
            raise self.fail(f"{f}.axes", "expected three 0/1 flags for world x, y, z")
        weight = self.number(t.get("weight", DEFAULT_TARGET_WEIGHT), f"{f}.weight", positive=True)
        return Target(body=body, axes=axes, weight=weight, weight_given="weight" in t)

    def load(self, ld: dict, f: str) -> Load:
        body = self.body(ld.get("body"), f"{f}.body")
        return Load(body=body, mass=self.number(ld.get("mass"), f"{f}.mass", positive=True))


def pose_from_dict(doc, *, where: str = "pose", model: BodyModel | None = None) -> Pose:
    return _Reader(where, model or default_model()).pose(doc)


def scenario_names() -> list[str]:
    """Names of the shipped scenarios (``dessin/data/scenarios/*.json``)."""
    folder = resources.files("dessin").joinpath("data/scenarios")
    if not folder.is_dir():
        return []
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def hold_contacts(pose: Pose) -> Pose:
    """Every contact of ``pose`` held in place (``--no-slide``: as ``"slide": false`` on each); returns it."""
    for c in pose.contacts:
        c.slide = False
    return pose


def load_pose(source: str | Path, model: BodyModel | None = None) -> Pose:
    """Read a pose file, or a shipped scenario by name (``"pose1"``)."""
    path = Path(source)
    if not path.exists() and str(source) in scenario_names():
        text = resources.files("dessin").joinpath(f"data/scenarios/{source}.json").read_text(encoding="utf-8")
        where = f"scenario {source}"
    else:
        where = str(source)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            names = ", ".join(scenario_names()) or "none shipped yet"
            raise UserError(f"no such file (nor a shipped scenario; scenarios: {names})", where=where) from None
        except (OSError, UnicodeDecodeError) as e:
            raise UserError(cannot_read(e), where=where) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise UserError(f"not JSON (line {e.lineno}, column {e.colno}: {e.msg})", where=where) from None
    return pose_from_dict(doc, where=where, model=model)
