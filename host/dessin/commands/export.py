"""``dessin export FORMAT ...``: the model or a pose in other tools' formats.

One subcommand per format, each in its own module
``dessin.commands.export_<format>`` exposing ``register(formats)``, where
``formats`` is this parser's sub-parser collection. To add a format, write
that module and add its name to :data:`FORMATS`.
"""

from __future__ import annotations

import importlib

from dessin.errors import EXIT_USAGE

# Formats, in help order; each is the module dessin.commands.export_<name>.
FORMATS = (
    "urdf",
    "bvh",
    "glb",
)


def register(sub) -> None:
    p = sub.add_parser("export", help="export the model or a pose (" + ", ".join(FORMATS) + ")")
    formats = p.add_subparsers(dest="format", metavar="FORMAT")
    for name in FORMATS:
        importlib.import_module(f"dessin.commands.export_{name}").register(formats)

    def no_format(args) -> int:
        p.print_help()
        return EXIT_USAGE

    p.set_defaults(func=no_format)


def register_pose_format(formats, name: str, help: str, writer: str) -> None:
    """Add ``dessin export NAME POSE -o FILE``: one pose written by ``writer``.

    ``writer`` is the module whose ``export(path, pose)`` writes the file,
    imported only when the command runs (rendering modules are heavy).
    """
    p = formats.add_parser(name, help=help)
    p.add_argument("pose", metavar="POSE", help="a pose file or a shipped scenario's name")
    p.add_argument("-o", "--output", required=True, metavar=f"FILE.{name}")
    p.set_defaults(func=lambda args: _export_pose(args, writer))


def _export_pose(args, writer: str) -> int:
    from dessin import atomic
    from dessin.errors import UserError
    from dessin.model.pose import load_pose

    atomic.check_writable(args.output)
    pose = load_pose(args.pose)
    try:
        importlib.import_module(writer).export(args.output, pose)
    except OSError as e:
        raise UserError(f"cannot write: {e.strerror or e}", where=args.output) from None
    return 0
