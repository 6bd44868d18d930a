"""``dessin blender-addon -o FILE.zip``: the Blender add-on ``dessin_blender``, ready to install.

Blender: Edit > Preferences > Add-ons > Install from Disk (or
``bpy.ops.preferences.addon_install(filepath=...)`` then
``addon_enable(module="dessin_blender")``); docs/blender.md.
"""

from __future__ import annotations

from dessin.errors import UserError


def register(sub) -> None:
    p = sub.add_parser("blender-addon", help="write the Blender add-on (dessin live in Blender) as a zip to install")
    p.add_argument("-o", "--output", required=True, metavar="FILE.zip", help="where to write the add-on")
    p.set_defaults(func=run)


def run(args) -> int:
    from dessin import atomic
    from dessin.live.addon import addon_zip

    if not args.output.endswith(".zip"):
        raise UserError("the add-on is a .zip (Blender installs it from disk as one)", where=args.output)
    atomic.check_writable(args.output)
    atomic.write_bytes(args.output, addon_zip())
    print(f"wrote {args.output}: in Blender, Edit > Preferences > Add-ons > Install from Disk, then enable 'dessin'")
    return 0
