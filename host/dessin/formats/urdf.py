"""The body model as URDF (docs/DESIGN.md, "URDF export").

The pelvis link is the base (a floating base is implied). Each joint J
becomes three revolute joints ``J_z``, ``J_x``, ``J_y`` in that order, all at
the joint centre, with axes (0 0 1), (1 0 0), (0 1 0): exactly the ZXY Euler
angles of the pose file, so a URDF joint position vector is the pose's
angles in radians. Between them are massless links ``J_zx`` and ``J_xy``; the
last joint's child is the body link, named as the body, carrying the
model's mass and centre of mass. In the zero pose every frame is parallel to
the world, so all joint origins have rpy 0 and xyz = the body's offset from
its parent's joint centre. Limits are the model's ranges of motion (a locked
axis has lower = upper = 0).

Inertia is not used by the statics; each body link carries that of a solid
cylinder of the body's drawing length and radius along its long axis, so
that simulators accept the file.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from dessin.model.body import AXES, BodyModel, default_model

AXIS_XYZ = {"z": "0 0 1", "x": "1 0 0", "y": "0 1 0"}
EFFORT_NM = 200.0  # URDF requires an effort limit; not used by dessin
VELOCITY_RAD_S = 10.0


def _f(v) -> str:
    return " ".join(f"{float(a):.9g}" for a in np.atleast_1d(v))


def cylinder_inertia(mass: float, length: float, radius: float, axis) -> np.ndarray:
    """(3, 3) inertia about the COM of a solid cylinder along unit ``axis``."""
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    along = 0.5 * mass * radius**2
    across = mass * (3.0 * radius**2 + length**2) / 12.0
    return across * (np.eye(3) - np.outer(u, u)) + along * np.outer(u, u)


def _body_link(robot: ET.Element, model: BodyModel, i: int) -> None:
    link = ET.SubElement(robot, "link", name=model.body_names[i])
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_f(model.com[i]), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{model.mass[i]:.9g}")
    inertia = cylinder_inertia(model.mass[i], model.length[i], model.radius[i], model.axis[i])
    ET.SubElement(
        inertial, "inertia",
        ixx=f"{inertia[0, 0]:.9g}", ixy=f"{inertia[0, 1]:.9g}", ixz=f"{inertia[0, 2]:.9g}",
        iyy=f"{inertia[1, 1]:.9g}", iyz=f"{inertia[1, 2]:.9g}", izz=f"{inertia[2, 2]:.9g}",
    )


def urdf_tree(model: BodyModel | None = None, name: str = "dessin") -> ET.ElementTree:
    """The URDF document of ``model``."""
    model = model or default_model()
    robot = ET.Element("robot", name=name)
    robot.append(ET.Comment(" dessin body model: ZXY Euler joints as three revolute joints each; SI units "))
    _body_link(robot, model, 0)
    for j, joint in enumerate(model.joint_names):
        child = j + 1
        parent = model.body_names[model.parent[child]]
        links = [parent, f"{joint}_zx", f"{joint}_xy", model.body_names[child]]
        for a, ax in enumerate(AXES):
            if a < 2:
                ET.SubElement(robot, "link", name=links[a + 1])  # massless
            else:
                _body_link(robot, model, child)
            el = ET.SubElement(robot, "joint", name=f"{joint}_{ax}", type="revolute")
            ET.SubElement(el, "parent", link=links[a])
            ET.SubElement(el, "child", link=links[a + 1])
            xyz = model.offset[child] if a == 0 else np.zeros(3)
            ET.SubElement(el, "origin", xyz=_f(xyz), rpy="0 0 0")
            ET.SubElement(el, "axis", xyz=AXIS_XYZ[ax])
            lo, hi = model.joint_range[j, a]
            ET.SubElement(
                el, "limit", lower=f"{lo:.9g}", upper=f"{hi:.9g}",
                effort=f"{EFFORT_NM:g}", velocity=f"{VELOCITY_RAD_S:g}",
            )
    tree = ET.ElementTree(robot)
    ET.indent(tree)
    return tree


def urdf_text(model: BodyModel | None = None) -> str:
    """The URDF as a string (UTF-8 XML with declaration)."""
    body = ET.tostring(urdf_tree(model).getroot(), encoding="unicode")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + body + "\n"
