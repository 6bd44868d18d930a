"""``dessin import``: poses from other tools' formats (BVH)."""

from __future__ import annotations


def _bvh(args) -> int:
    from dessin import atomic
    from dessin.formats import bvh
    from dessin.errors import UserError

    atomic.check_writable(args.output)
    pose = bvh.load(args.file, frame=args.frame, scale=args.scale, floor=not args.no_floor)
    try:
        pose.save(args.output)
    except OSError as e:
        raise UserError(f"cannot write: {e.strerror or e}", where=args.output) from None
    return 0


def register(sub) -> None:
    p = sub.add_parser("import", help="a pose from another tool's format")
    fmt = p.add_subparsers(dest="format", metavar="FORMAT", required=True)
    q = fmt.add_parser("bvh", help="a pose from a BVH file of dessin's layout (dessin export bvh)")
    q.add_argument("file", metavar="FILE.bvh")
    q.add_argument("-o", "--output", required=True, metavar="POSE.json")
    q.add_argument("--frame", type=int, default=0, help="which MOTION frame (default 0)")
    q.add_argument("--scale", type=float, default=1.0, help="multiplies the root position (0.01 for a file in cm)")
    q.add_argument("--no-floor", action="store_true", help="add no floor contacts")
    q.set_defaults(func=_bvh)
