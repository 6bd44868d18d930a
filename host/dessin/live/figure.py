"""The model message: the armature and the mannequin mesh a 3D tool builds once.

Rest pose: dessin's zero pose standing on the floor (``Pose.zero``), where
every body frame is parallel to the world, so a vertex's rest position is its
body-frame position plus its body's joint centre. Per body: ``head`` (its
joint centre, m, Z up), ``tail`` (the segment's far end: ``axis * length``
from the head), ``parent`` (a body name or null), and its part of the
mannequin (the glTF export's shapes, model/mannequin.py): ``vertices`` (flat
x, y, z list, rest positions) and ``faces`` (flat triangle list, indices into
that body's own vertices).
"""

from __future__ import annotations

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.kinematics import forward
from dessin.model.mannequin import build_mannequin
from dessin.model.pose import Pose

MESH_LEVEL = "live"  # the live window's level of detail: a 3D tool redraws it at 30 Hz


def _flat(a: np.ndarray, digits: int | None = None) -> list:
    a = a.reshape(-1)
    return [round(float(v), digits) for v in a] if digits is not None else [int(v) for v in a]


def model_message(model: BodyModel) -> dict:
    rest = Pose.zero(model)
    heads = forward(model, rest.root_position, rest.root_rotation, rest.joints).origin[0]
    man = build_mannequin(model, level=MESH_LEVEL)
    bodies = []
    for i, name in enumerate(model.body_names):
        axis = model.axis[i] / np.linalg.norm(model.axis[i])
        mesh = man.body_mesh(i)
        bodies.append({
            "name": name,
            "parent": model.body_names[model.parent[i]] if model.parent[i] >= 0 else None,
            "head": _flat(heads[i], 6),
            "tail": _flat(heads[i] + axis * model.length[i], 6),
            "vertices": _flat(mesh.positions + heads[i], 5),
            "faces": _flat(mesh.indices),
        })
    return {"rest_root": _flat(rest.root_position, 6), "bodies": bodies}
