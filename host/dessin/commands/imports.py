"""``dessin import``: poses from other tools' formats (BVH from any common skeleton)."""

from __future__ import annotations

from pathlib import Path

from dessin.errors import UserError


def _bvh(args) -> int:
    from dessin import atomic
    from dessin.formats import bvh, landmarks

    kw = {"scale": args.scale, "floor": not args.no_floor, "up": args.up}
    if args.map:
        kw["skeleton_map"] = landmarks.load_map(args.map)
    out = Path(args.output)
    # before the file is read: a file, or (--every) a file or a folder, can be made there
    atomic.check_writable(out / "frame.json" if args.every is not None and out.is_dir() else out)
    frames = [args.frame] if args.every is None else _every(args.file, args.every)
    if args.every is None or (len(frames) == 1 and _names_a_file(out)):
        targets = [(frames[0], out)]
    elif _names_a_file(out):
        raise UserError(f"--every {args.every} selects {len(frames)} frames, one pose file each: "
                        "-o names a folder for them; give a folder name", where=str(out))
    else:
        targets = [(k, out / f"{Path(args.file).stem}-{k}.json") for k in frames]
    poses = bvh.load_frames(args.file, [k for k, _ in targets], **kw)
    if targets[0][1] != out:
        out.mkdir(exist_ok=True)
    for pose, (_, path) in zip(poses, targets):
        try:
            pose.save(path)
        except OSError as e:
            raise UserError(f"cannot write: {e.strerror or e}", where=str(path)) from None
    print(_summary(args.file, poses, targets))
    return 0


def _every(file: str, step: int) -> list[int]:
    """Frames 0, step, 2 step, ... of the file."""
    from dessin.formats import bvh

    if step < 1:
        raise UserError(f"--every {step}: give a step of 1 or more frames")
    n = bvh.frame_count(file)
    if n == 0:
        raise UserError("the file has no MOTION frames", where=file)
    return list(range(0, n, step))


def _names_a_file(out: Path) -> bool:
    """-o names one pose file, not a folder: it ends in .json, or it is a file already."""
    return out.is_file() or (out.suffix.lower() == ".json" and not out.is_dir())


def _summary(file: str, poses, targets) -> str:
    src = poses[0].extra.get("source")
    how = f"{src['skeleton']} skeleton, {src['units']}, {src['up']} up{', mirrored' if src['mirrored'] else ''}" if src else "dessin's own layout"
    if len(poses) == 1:
        contacts = ", ".join(c.body for c in poses[0].contacts) or "none"
        return f"{file}: {how}; frame {targets[0][0]} -> {targets[0][1]} (floor contacts: {contacts})"
    return f"{file}: {how}; {len(poses)} frames ({targets[0][0]}..{targets[-1][0]}) -> {targets[0][1].parent}/"


def register(sub) -> None:
    p = sub.add_parser("import", help="a pose from another tool's format")
    fmt = p.add_subparsers(dest="format", metavar="FORMAT", required=True)
    q = fmt.add_parser(
        "bvh",
        help="poses from a BVH file: dessin's own layout, or any common skeleton retargeted (docs/bvh-import.md)",
    )
    q.add_argument("file", metavar="FILE.bvh")
    q.add_argument("-o", "--output", required=True, metavar="OUT", help="a pose file; with --every, a folder of FILE-K.json")
    which = q.add_mutually_exclusive_group()
    which.add_argument("--frame", type=int, default=0, metavar="K", help="which MOTION frame, counting from 0 (default 0)")
    which.add_argument("--every", type=int, metavar="N", help="frames 0, N, 2N, ...: one pose file each in the folder OUT (one frame and OUT ending in .json: that file)")
    q.add_argument("--map", metavar="FILE.toml", help="name the landmarks' nodes of a skeleton no built-in scheme knows")
    q.add_argument("--up", choices=("X", "Y", "Z", "-X", "-Y", "-Z"), help="the file's up axis (default: detected)")
    q.add_argument("--scale", type=float, default=1.0, help="dessin's own layout only: multiplies the root position")
    q.add_argument("--no-floor", action="store_true", help="add no floor contacts")
    q.set_defaults(func=_bvh)
