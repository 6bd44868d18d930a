"""``dessin view``: the live 3D window."""

from __future__ import annotations

import sys

from dessin import atomic
from dessin.view.camera import VIEWS
from dessin.commands.doll import YES_HELP, confirm_eeprom
from dessin.commands.render import parse_size, png_path
from dessin.doll.description import DOLL_HELP
from dessin.errors import UserError
from dessin.arguments import positive_int


def register(sub) -> None:
    p = sub.add_parser("view", help="the live 3D window (a pose file, a doll, or the simulated doll)")
    p.add_argument("pose", nargs="?", metavar="POSE", help="a pose file or shipped scenario (the start pose with --demo)")
    p.add_argument("--port", help="mirror the doll on this serial port")
    p.add_argument("--doll", metavar="FILE", help=DOLL_HELP)
    p.add_argument("--sim", action="store_true", help="mirror the built-in simulated doll")
    p.add_argument("--yes", action="store_true", help=YES_HELP)
    p.add_argument("--demo", action="store_true", help="a virtual user slowly bends the pose's joints")
    p.add_argument("--no-suggest", action="store_true", help="show the pose only, no background optimisation")
    p.add_argument("--camera", choices=sorted(VIEWS), default="three-quarter")
    p.add_argument("--style", choices=("shaded", "outline"), default="shaded")
    p.add_argument("--size", default="1280x720", metavar="WxH")
    p.add_argument("--frames", type=int, metavar="N", help="draw N frames, print the frame rate and exit (tests)")
    p.add_argument("--screenshot", metavar="FILE.png", help="save the last frame (with --frames)")
    p.add_argument("--settle", type=float, default=0.0, metavar="S", help="with --frames: first wait up to S seconds for the suggestion")
    p.add_argument("-o", "--output", metavar="FILE.json", help="where Ctrl+S saves the edited pose (default: the pose file itself; else dessin-pose.json)")
    p.add_argument("--alternatives", type=positive_int, default=3, metavar="K",
                   help="the A key steps through up to K distinct valid suggestions of the pose shown (default 3)")
    p.add_argument("--no-vsync", action="store_true", help="do not wait for the display between frames")
    p.set_defaults(func=run)


def _source(args):
    from dessin.view import pose_source
    from dessin.model.pose import Pose, load_pose

    if args.port or args.sim:
        from dessin.doll import live_link

        link = (live_link.connect_sim(args.doll) if args.sim
                else live_link.connect(args.port, args.doll, confirm_eeprom(args.yes)))
        return link.read_pose, link.send, link
    from pathlib import Path

    if args.pose and Path(args.pose).is_file() and not args.demo:
        return pose_source.FileSource(args.pose), None, None  # follows edits of the file
    pose = load_pose(args.pose) if args.pose else Pose.zero()
    src = pose_source.DemoSource(pose) if args.demo else pose_source.StaticSource(pose)
    return src, None, None


def _save_path(args) -> str:
    from pathlib import Path

    if args.output:
        from dessin import atomic

        atomic.check_writable(args.output)  # now, not at the first Ctrl+S
        return args.output
    return args.pose if args.pose and Path(args.pose).is_file() else "dessin-pose.json"


def run(args) -> int:
    from dessin.view.live_suggestion import LiveSuggester
    from dessin.view.window import Viewer

    save_path = _save_path(args)
    if args.screenshot and not args.frames:
        raise UserError("--screenshot needs --frames N (or press P in the window)")
    if args.screenshot:
        atomic.check_writable(png_path(args.screenshot, "--screenshot"))
    size = parse_size(args.size)
    source, send, link = _source(args)
    suggester = None if args.no_suggest else LiveSuggester()
    try:
        if suggester is not None and args.settle > 0:
            suggester.submit(source())
            suggester.wait_idle(args.settle)
        viewer = Viewer(source, suggester=suggester, on_send=send, size=size, style=args.style, view=args.camera, vsync=not (args.no_vsync or args.frames), save_path=save_path, alternatives=args.alternatives)
        if link is not None:
            from dessin.view.posing import doll_frozen_axes

            viewer.posing.frozen = doll_frozen_axes(link.doll)
        stats = viewer.run(frames=args.frames, screenshot=args.screenshot)
        if args.frames:
            print(f"{stats.frames} frames in {stats.seconds:.2f} s: {stats.fps:.1f} fps (render scale {viewer.scale:.2f}, smoothing {'on' if viewer.smooth else 'off'})", file=sys.stderr)
    finally:
        if suggester is not None:
            suggester.close()
        if link is not None:
            link.close()
    return 0
