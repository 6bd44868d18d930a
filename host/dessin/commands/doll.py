"""The doll's commands: ``run``, ``read``, ``scan``, ``history`` (bring-up: commands/bringup.py).

Exit codes: 0 done; 2 a problem the user fixes before starting (bad file, no
port, missing or wrong servos: one line); 3 a fault while the doll ran
(hardware error, lost servo, blocked joint): torque off, the report, one
error line; 130 Ctrl-C (torque off first).
"""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING

from dessin import atomic
from dessin.arguments import METHOD_HELP, SEED_HELP, host_port
from dessin.doll.description import DOLL_HELP, load_doll
from dessin.errors import UserError
from dessin.model.scene import resolve
from dessin.optimize.methods import METHODS
from dessin.doll.history import History

# The bus, link, motion and session modules (dynamixel-sdk, the optimizer) are
# imported inside the commands that drive the doll, so `--help` starts fast.
if TYPE_CHECKING:
    from dessin.doll.link import DollLink

EXIT_FAULT = 3
YES_HELP = ("write the EEPROM settings dessin drives with (Return Delay Time 0, operating mode, drive mode) "
            "where a servo differs, without asking")


def _doll_args(p, *, doll: bool = True) -> None:
    p.add_argument("--port", help="serial device (default: the one U2D2 plugged in)")
    if doll:
        p.add_argument("--doll", help=DOLL_HELP)


def register(sub) -> None:
    p = sub.add_parser("run", help="the doll loop: wait for the button, read, optimize, move, verify")
    _doll_args(p)
    p.add_argument("--once", action="store_true", help="one cycle (pose, press, suggestion, press to release), then exit")
    p.add_argument("--scene", help="standing, sitting, desk, or a pose file whose contacts/targets/loads to use (default: detect floor contacts)")
    p.add_argument("--method", default="fast", choices=METHODS, help=METHOD_HELP)
    p.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    p.add_argument("--history", help="history file (default: $XDG_DATA_HOME/dessin/history.jsonl)")
    p.add_argument("--yes", action="store_true", help=YES_HELP)
    p.set_defaults(func=run)

    p = sub.add_parser("read", help="print the doll's current pose as a pose file")
    _doll_args(p)
    p.add_argument("--scene", help="as for `dessin run`")
    p.add_argument("-o", "--output", help="write the pose file here instead of stdout")
    p.add_argument("--serve", type=host_port, metavar="HOST:PORT", help="read the pose `dessin serve` serves there instead of a bus")
    p.add_argument("--token", help="with --serve: the token `dessin serve` printed (a non-loopback address)")
    p.set_defaults(func=read)

    p = sub.add_parser("scan", help="list the devices that answer on a bus")
    _doll_args(p, doll=False)
    p.add_argument("--baud", type=int, default=1_000_000)
    p.add_argument("--max-id", type=int, default=252, help="highest ID to ping")
    p.set_defaults(func=scan_cmd)

    p = sub.add_parser("history", help="list the captured and suggested poses; --send N moves the doll back to one")
    _doll_args(p)
    p.add_argument("--send", type=int, metavar="N", help="move the doll to entry N (then press Enter to release)")
    p.add_argument("--show", type=int, metavar="N", help="print entry N as a pose file")
    p.add_argument("--history", help="history file (default: $XDG_DATA_HOME/dessin/history.jsonl)")
    p.add_argument("--yes", action="store_true", help=YES_HELP)
    p.set_defaults(func=history_cmd)


def _print_report(report) -> None:
    for line in report.lines():
        print(line, flush=True)


def confirm(question: str) -> bool:
    """A [y/N] question on stderr; only y or yes (a line on stdin) is yes."""
    print(f"{question} [y/N]", file=sys.stderr, flush=True)
    return sys.stdin.readline().strip().lower() in ("y", "yes")


def confirm_eeprom(yes: bool, against: str = "what dessin drives with"):
    """``confirm`` for drive_settings.configure (and setup, ``against`` the doll file): --yes, else
    a [y/N] prompt when stdin is a terminal; otherwise no (a script never blocks, and the
    caller's error line says what to do)."""

    def ask(changes) -> bool:
        from dessin.doll.drive_settings import per_servo

        lines = per_servo(changes)
        if yes:
            for line in lines:
                print(f"{line}: writing to its EEPROM (--yes)", flush=True)
            return True
        if not sys.stdin.isatty():
            return False
        print(f"these EEPROM settings differ from {against}:", file=sys.stderr)
        for line in lines:
            print(f"  {line}", file=sys.stderr)
        return confirm(f"write them to the {len(lines)} servo(s)' EEPROM (torque off)?")

    return ask


def fault_exit(e: BaseException) -> int:
    print(f"dessin: error: {e}; torque is off", file=sys.stderr, flush=True)
    return EXIT_FAULT


def run(args) -> int:
    from dessin.doll.bus import DollFault, open_doll_bus
    from dessin.doll.link import DollLink
    from dessin.doll.session import Session

    doll = load_doll(args.doll)
    scene = resolve(args.scene)
    history = History(args.history)
    history.check_writable()
    bus = open_doll_bus(args.port, doll)
    try:
        link = DollLink(bus, doll)
        session = Session(link, history, scene, method=args.method, seed=args.seed,
                          confirm_eeprom=confirm_eeprom(args.yes))
        try:
            session.run(cycles=1 if args.once else None, on_report=_print_report)
        except DollFault as e:
            return fault_exit(e)
        return 0
    finally:
        bus.close()


def read(args) -> int:
    if args.output:
        atomic.check_writable(args.output)
    from dessin.doll.bus import DollFault

    try:
        pose = _read_served(args) if args.serve else _read_bus(args)
    except DollFault as e:
        return fault_exit(e)
    if args.output:
        pose.save(args.output)
    else:
        json.dump(pose.to_dict(), sys.stdout, indent=2)
        print()
    return 0


def _read_served(args):
    from dessin.live.client import Client
    from dessin.model.pose import pose_from_dict

    if args.port or args.doll or args.scene:
        raise UserError("--serve reads what `dessin serve` serves: its own --port, --doll and --scene apply, not these")
    with Client(*args.serve, token=args.token) as client:
        return pose_from_dict(client.request("pose")["pose"], where=f"dessin serve at {client.where}")


def _read_bus(args):
    from dessin.doll.bus import open_doll_bus
    from dessin.doll.link import DollLink
    from dessin.model.scene import place

    doll = load_doll(args.doll)
    bus = open_doll_bus(args.port, doll)
    try:
        link = DollLink(bus, doll)
        reading = link.read()
        return place(link.joints(reading.angles), resolve(args.scene), doll.model, name="read from the doll")
    finally:
        bus.close()


def scan_cmd(args) -> int:
    from dessin.doll.bus import Bus, find_port, model_name, scan

    port = find_port(args.port)
    with Bus(port, args.baud, retries=2) as bus:
        # Progress for a person watching (a scan takes seconds); a script's stderr keeps the one error line.
        shown = (lambda line: print(line, file=sys.stderr, flush=True)) if sys.stderr.isatty() else (lambda line: None)
        found = scan(bus, range(0, args.max_id + 1), progress=shown)
    if not found:
        raise UserError(
            f"nothing answers at {args.baud} baud (IDs 0-{args.max_id}); check power and cables, or try --baud 57600",
            where=port,
        )
    for i, model in found.items():
        print(f"{i:4d}  {model_name(model):<12} (model {model})")
    return 0


def history_cmd(args) -> int:
    history = History(args.history)
    if args.show is not None:
        json.dump(history.entry(args.show).pose, sys.stdout, indent=2)
        print()
        return 0
    if args.send is None:
        entries = history.entries()
        if not entries:
            print(f"no history yet ({history.path})")
        for e in entries:
            report = e.pose.get("report") or {}
            extra = f"  joint-torque reduction {report['torque_reduction_pct']:.1f} %" if "torque_reduction_pct" in report else ""
            print(f"{e.index:4d}  {e.time}  {e.kind:<9}  {e.pose.get('name', '')}{extra}")
        return 0
    pose = history.entry(args.send).to_pose()

    def send(link: DollLink) -> int:
        from dessin.doll.bus import DollFault
        from dessin.doll.drive_settings import configure
        from dessin.doll.motion import move

        configure(link, confirm_eeprom(args.yes))
        reading = link.read()
        # Unclamped: move() clamps, and names what it clamped.
        target = link.map.servos_from_joints(pose.joints, reference=reading.angles, clamp=False)
        result = move(link, target)
        print(f"moved to history entry {args.send}; arrival error, degrees from the goal:")
        print(f"  {'joint':<14} {'error':>6}")
        for j, err in result.joint_error_deg.items():
            print(f"  {j:<14} {err:6.2f} deg")
        if result.clamped:  # the errors above are from the clamped goals: say the entry was not reached there
            print(result.clamped_line())
        if not result.ok:
            raise DollFault("did not arrive (blocked?): " + "; ".join(result.not_arrived))
        print(f"the doll holds history entry {args.send}; press Enter to release", file=sys.stderr)
        sys.stdin.readline()
        return 0

    return _drive(args, send)


def _drive(args, action) -> int:
    """Open the doll with torque off and run ``action(link)``; whatever happens, torque
    off at the end; a fault is one error line and exit 3."""
    from dessin.doll.bus import DollFault, open_doll_bus
    from dessin.doll.link import DollLink

    from dessin.stopping import uninterrupted

    doll = load_doll(args.doll)
    bus = open_doll_bus(args.port, doll)
    link = DollLink(bus, doll)
    try:
        link.torque(False)
        return action(link)
    except DollFault as e:
        return fault_exit(e)
    finally:
        with uninterrupted():  # a second Ctrl-C only hurries it (dessin.stopping)
            link.torque_off_best_effort()
            bus.close()
