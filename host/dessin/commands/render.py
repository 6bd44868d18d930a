"""``dessin render``: a picture of a pose (and its suggestion), without a display;
``--sheet`` the five named views in one picture; ``--gallery DIR`` the README's pictures."""

from __future__ import annotations

import argparse
import sys

from dessin.view.camera import VIEWS
from dessin.errors import UserError
from dessin.model.pose import load_pose


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size: expected WxH such as 1280x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise UserError(f"--size: each side must be 16..8192 pixels, got {text!r}")
    return w, h


def png_path(path: str, option: str = "-o") -> str:
    """``path`` if it names a PNG file (what dessin writes), else a UserError saying so."""
    if not path.lower().endswith(".png"):
        raise UserError(f"{option} {path}: pictures are written as PNG; give a file name ending in .png")
    return path


def register(sub) -> None:
    p = sub.add_parser("render", help="a picture of a pose (PNG), headless")
    p.add_argument("pose", metavar="POSE.json", nargs="?", help="a pose file or a shipped scenario's name")
    p.add_argument("--suggested", metavar="OUT.json", help="a suggested pose: drawn solid over the ghosted input")
    p.add_argument("-o", "--output", metavar="FILE.png")
    p.add_argument("--camera", choices=sorted(VIEWS), default="three-quarter")
    p.add_argument("--size", default="1280x720", metavar="WxH")
    p.add_argument("--style", choices=("shaded", "outline"), default="shaded")
    p.add_argument("--no-ghost", action="store_true", help="leave the input pose out when --suggested is given")
    p.add_argument("--no-statics", action="store_true", help="leave out contact forces, effort colours, centre of mass, its drop line and the support polygon")
    p.add_argument("--grid", action=argparse.BooleanOptionalAction, default=None, help="the floor grid (default: shaded style only)")
    p.add_argument("--sheet", action="store_true", help="front, side, back, three-quarter and top views in one picture")
    p.add_argument("--gallery", metavar="DIR", help="every shipped scenario before and after its suggestion, both styles, into DIR (640x360 PNGs)")
    p.add_argument("--no-legend", action="store_true", help="leave out the effort colour legend")
    p.set_defaults(func=run)


def run(args) -> int:
    from dessin import atomic
    from dessin.view import png
    from dessin.view.picture import picture, sheet

    if args.gallery:
        return _gallery(args)
    if not args.pose or not args.output:
        raise UserError("give a pose and -o FILE.png (or --gallery DIR)", where="dessin render")
    size = parse_size(args.size)
    atomic.check_writable(png_path(args.output))
    pose = load_pose(args.pose)
    suggested = load_pose(args.suggested) if args.suggested else None
    options = dict(size=size, style=args.style, ghost=not args.no_ghost, statics=not args.no_statics, grid=args.grid, legend=not args.no_legend)
    image = sheet(pose, suggested, **options) if args.sheet else picture(pose, suggested, camera=args.camera, **options)
    try:
        png.write(args.output, image)
    except OSError as e:
        raise UserError(f"cannot write: {e.strerror or e}", where=args.output) from None
    return 0


def _gallery(args) -> int:
    from dessin.view.gallery import gallery

    if args.pose or args.output or args.suggested or args.sheet:
        raise UserError("--gallery makes its own poses and file names: leave out POSE, -o, --suggested and --sheet", where="dessin render")
    try:
        files = gallery(args.gallery, log=lambda line: print(line, file=sys.stderr))
    except OSError as e:
        raise UserError(f"cannot write the gallery: {e.strerror or e}", where=args.gallery) from None
    print(f"{len(files)} pictures in {args.gallery}", file=sys.stderr)
    return 0
