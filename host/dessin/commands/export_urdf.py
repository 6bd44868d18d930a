"""``dessin export urdf -o FILE``: the body model as URDF (written atomically)."""

from __future__ import annotations

from dessin import atomic
from dessin.errors import UserError
from dessin.formats.urdf import urdf_text


def register(formats) -> None:
    p = formats.add_parser("urdf", help="the body model as URDF (three revolute joints J_z, J_x, J_y per joint)")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the URDF file to write")
    p.set_defaults(func=run)


def run(args) -> int:
    atomic.check_writable(args.output)
    try:
        atomic.write_text(args.output, urdf_text())
    except OSError as e:
        raise UserError(f"cannot write: {e.strerror or e}", where=args.output) from None
    return 0
