"""``dessin pose IN -o OUT``: edit a pose from the command line.

``--set``, ``--reach`` and ``--mirror`` are applied in the order given, and
every ``--pin`` holds in every reach (:mod:`dessin.model.pose_edits`, the same code the window uses). A
target out of reach ends as close as it gets: one warning line says how far,
and the output's report keeps it.
"""

from __future__ import annotations

import argparse
import math
import sys

from dessin.errors import UserError


def register(sub) -> None:
    p = sub.add_parser(
        "pose",
        help="edit a pose: set joints, reach with a body (IK), pin bodies, mirror a side",
        description="--set, --reach and --mirror are applied in the order given; every --pin holds in every --reach.",
    )
    p.add_argument("pose", metavar="IN", help="a pose file, or a shipped scenario's name")
    p.add_argument("-o", "--output", required=True, metavar="OUT.json",
                   help="where to write the edited pose (a pose file; its folder must exist)")
    p.add_argument("--set", dest="edits", action=_InOrder, type=_set, metavar="JOINT=Z,X,Y",
                   help="a joint's ZXY angles in degrees; later reaches keep them")
    p.add_argument("--reach", dest="edits", action=_InOrder, type=_reach, metavar="BODY=X,Y,Z",
                   help="move the body's centre of mass to this world point (m) by inverse kinematics")
    p.add_argument("--pin", dest="edits", action=_InOrder, type=_pin, metavar="BODY",
                   help="the body keeps its place (position and orientation) in every --reach")
    p.add_argument("--mirror", dest="edits", action=_InOrder, type=_mirror, metavar="left-to-right|right-to-left",
                   help="one side's joints onto the other's, mirrored about the sagittal plane")
    p.set_defaults(func=run, edits=None)


class _InOrder(argparse.Action):
    """All edit options append to one list, so their order is the command line's."""

    def __call__(self, parser, namespace, value, option_string=None):
        namespace.edits = [*(namespace.edits or []), value]


PLURAL = {"joint": "joints", "body": "bodies"}


def _named(text: str, kind: str, names) -> tuple[str, str]:
    name, eq, rest = text.partition("=")
    if not eq:
        raise argparse.ArgumentTypeError(f"expected {kind.upper()}=A,B,C, got {text!r}")
    if name not in names:
        raise argparse.ArgumentTypeError(f"unknown {kind} {name!r}; {PLURAL[kind]} are {', '.join(names)}")
    return name, rest


def _numbers(text: str, what: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected three numbers {what}, got {text!r}")
    return values


def _model():
    from dessin.model.body import default_model

    return default_model()


def _set(text: str):
    from dessin.model.pose_edits import SetJoint

    joint, rest = _named(text, "joint", _model().joint_names)
    return SetJoint(joint, tuple(math.radians(v) for v in _numbers(rest, f"Z,X,Y in degrees for {joint}")))


def _reach(text: str):
    from dessin.model.pose_edits import Reach

    body, rest = _named(text, "body", _model().body_names)
    return Reach(body, _numbers(rest, f"X,Y,Z in metres for {body}"))


def _pin(text: str):
    from dessin.model.pose_edits import Pin

    if text not in _model().body_names:
        raise argparse.ArgumentTypeError(f"unknown body {text!r}; bodies are {', '.join(_model().body_names)}")
    return Pin(text)


def _mirror(text: str):
    from dessin.model.pose_edits import MIRRORS, Mirror

    if text not in MIRRORS:
        raise argparse.ArgumentTypeError(f"expected {' or '.join(MIRRORS)}, got {text!r}")
    return Mirror(text)


def run(args) -> int:
    from dessin import atomic
    from dessin.model.pose import load_pose
    from dessin.model.pose_edits import apply_edits

    if not args.edits:
        raise UserError("nothing to do: give at least one of --set, --reach, --pin, --mirror (see dessin pose --help)")
    atomic.check_writable(args.output)
    pose = load_pose(args.pose)
    out, log = apply_edits(pose, args.edits)
    for entry in log:
        if "reach" in entry and not entry["reached"]:
            x, y, z = entry["target"]
            print(
                f"dessin: warning: --reach {entry['reach']}={x:g},{y:g},{z:g} is out of reach: "
                f"its centre of mass ends {1000 * entry['distance_m']:.1f} mm from it",
                file=sys.stderr,
            )
    out.report = {"edited_from": args.pose, "edits": log}
    try:
        out.save(args.output)
    except OSError as e:
        raise UserError(f"cannot write: {e.strerror or e}", where=args.output) from None
    return 0
