"""The scene around the doll: where it touches, what it holds.

The servos give joint angles only. Contacts, targets and loads come from:
- a shipped scene by name (``dessin/data/scenes/NAME.json``: standing,
  sitting, desk, ...),
- any pose file or shipped scenario (its contacts, targets, loads and root
  rotation are taken, its angles ignored),
- or, with neither, detection: every body with a contact point within
  ``floor_tolerance_m`` of the lowest point becomes a floor contact.

The pelvis orientation is the doll stand's: upright (ZXY 0, 0, 0) unless the
scene gives ``root.rotation``. The body is placed with its lowest contact
point on the floor (z = 0), centred at x = y = 0. The optimizer reasons about
the full-size body model at the doll's angles (the doll's scale plays no part).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from dessin.model.body import BodyModel, default_model
from dessin.errors import UserError
from dessin.model.kinematics import forward
from dessin.model.pose import Contact, Pose, load_pose, pose_from_dict, scenario_names
from dessin.model.floor import FLOOR_TOLERANCE_M, floor_contacts, lowest_heights

SCENE_FORMAT = "dessin.scene/1"


def scene_names() -> list[str]:
    folder = resources.files("dessin").joinpath("data/scenes")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


@dataclass
class Scene:
    name: str
    source: str  # "scene standing", "pose file x.json", "floor detection"
    template: Pose | None  # contacts/targets/loads/root rotation; None: detect


def resolve(spec: str | None) -> Scene:
    """A scene from ``--scene``: a shipped scene name, a pose file or scenario, or None (detect)."""
    if spec is None:
        return Scene("detected", "floor detection", None)
    if spec in scene_names() and not Path(spec).exists():
        text = resources.files("dessin").joinpath(f"data/scenes/{spec}.json").read_text(encoding="utf-8")
        doc = json.loads(text)
        doc = {k: v for k, v in doc.items() if k not in ("format", "description")}
        return Scene(spec, f"scene {spec}", pose_from_dict(doc, where=f"scene {spec}"))
    if Path(spec).exists() or spec in scenario_names():
        return Scene(Path(spec).stem, f"pose file {spec}", load_pose(spec))
    raise UserError(
        f"--scene {spec!r}: not a shipped scene ({', '.join(scene_names())}), a pose file nor a scenario"
    )


def place(joints, scene: Scene, model: BodyModel | None = None, *, name: str = "doll",
          floor_tolerance_m: float = FLOOR_TOLERANCE_M) -> Pose:
    """The pose the optimizer starts from: the doll's joint angles in ``scene``."""
    model = model or default_model()
    joints = np.asarray(joints, dtype=float)
    t = scene.template
    root_rotation = t.root_rotation.copy() if t is not None else np.zeros(3)
    frames = forward(model, np.zeros(3), root_rotation, joints)
    lowest = min(lowest_heights(model, frames).values())
    pose = Pose(root_position=np.array([0.0, 0.0, -lowest]), root_rotation=root_rotation, joints=joints, name=name)
    if t is not None:
        pose.contacts = [Contact(c.body, c.normal.copy(), c.weight, c.friction, slide=c.slide) for c in t.contacts]
        pose.targets = list(t.targets)
        pose.loads = list(t.loads)
        pose.options = dict(t.options)
    else:
        pose.contacts = floor_contacts(model, frames, floor_tolerance_m)
    return pose


def describe(pose: Pose, scene: Scene) -> str:
    """One line for the report: which contacts were used and where they came from."""
    contacts = ", ".join(c.body for c in pose.contacts) or "none"
    extra = ""
    if pose.targets:
        extra += f"; targets: {', '.join(t.body for t in pose.targets)}"
    if pose.loads:
        extra += f"; loads: {', '.join(f'{ld.mass:g} kg on {ld.body}' for ld in pose.loads)}"
    return f"{scene.source}: contacts {contacts}{extra}"
