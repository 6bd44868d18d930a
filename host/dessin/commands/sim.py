"""``dessin sim [--doll FILE] [--link PATH] [--factory]``: the simulated doll on a pty.

Prints ``{"event": "ready", "port": "/dev/pts/N"}``, then reads plain-text
commands on stdin, one a line (``press``, ``pose pose3``, ``plug``, ...: the
control channel of :mod:`dxlsim.control`), and answers each with one JSON
object a line on stdout. ``dessin sim`` adds:
- ``pose FILE.json`` (a pose file or scenario name): the hand poses the doll
  (torque-off joints only) -> ``{"event": "posed", "posed": [ids], "held": [ids]}``;
- ``state`` gains ``"pose"``: the doll's pose as a pose file's ``joints``
  (ZXY degrees), ``{"format": "dessin.pose/1", "joints": {...}}``, and
  ``"loads_nm"``: each servo's load torque now, by ID;
- ``load ID NM`` puts NM newton-metres on servo ID on top of gravity (the
  simulated doll loads every servo with the statics of its pose).
With ``--factory`` every servo starts as shipped (ID 1, 57600 bps, Return
Delay Time 250, the factory control table) and the button board with a
blank EEPROM, all off the bus: each ``plug`` connects the next one in the
doll file's order (what `dessin setup` walks). Runs until stdin closes or
``quit``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dessin.doll.description import DOLL_HELP, load_doll
from dessin.errors import UserError
from dessin.model.pose import load_pose

# dessin.doll.simulated (dxlsim, the bus client) is imported by run(), so `--help` starts fast.
if TYPE_CHECKING:
    from dessin.doll.simulated import SimDoll


def register(sub) -> None:
    p = sub.add_parser("sim", help="run the simulated doll on a pty (text commands on stdin, JSON replies on stdout)",
                       description="The simulated doll on a pty. Prints a JSON ready line, then reads plain-text "
                                   "commands on stdin, one a line (state, press, pose FILE, plug [SLOT], unplug SLOT, hand ID DEG, "
                                   "ticks ID TICKS, load ID NM, block ID TICKS|none, fault KIND ARGS, quit; "
                                   "see sim/README.md), and answers each with one JSON object a line.")
    p.add_argument("--doll", help=DOLL_HELP)
    p.add_argument("--link", help="also make this symlink to the pty")
    p.add_argument("--seed", type=int, default=0, help="seed of the random faults")
    p.add_argument("--byte-time", action="store_true", help="pace replies at the client's baud rate")
    p.add_argument("--usb-latency-ms", type=float, default=0.0, metavar="MS",
                   help="deliver replies as a U2D2 with this FTDI latency timer does (Linux default 16 ms; default 0: at once)")
    p.add_argument("--factory", action="store_true",
                   help="servos as shipped (ID 1, 57600 bps) and off the bus; `plug` connects the next one")
    p.set_defaults(func=run)


def add_pose_commands(channel, sim: SimDoll) -> None:
    def pose(args):
        if len(args) != 1:
            raise ValueError("usage: pose FILE.json")
        try:
            p = load_pose(args[0], sim.doll.model)
        except UserError as e:
            raise ValueError(str(e)) from None
        return {"event": "posed", **sim.pose(p.joints)}

    def load(args):
        if len(args) != 2:
            raise ValueError("usage: load ID NEWTON_METRES")
        sim.set_extra_load(int(args[0]), float(args[1]))
        return {"event": "load", "id": int(args[0]), "torque_nm": float(args[1])}

    def state_pose(reply):
        reply["pose"] = {"format": "dessin.pose/1", "joints": sim.joints_deg()}
        reply["loads_nm"] = {str(s.id): round(float(nm), 5) for s, nm in zip(sim.doll.servos, sim.loads())}

    channel.add_command("pose", pose)
    channel.add_command("load", load)
    channel.state_hooks.append(state_pose)


def run(args) -> int:
    from dxlsim.control import ControlChannel

    from dessin.doll.simulated import SimDoll

    doll = load_doll(args.doll)
    if args.usb_latency_ms < 0:
        raise UserError(f"--usb-latency-ms {args.usb_latency_ms:g}: must be 0 or more (milliseconds)")
    with SimDoll(doll, link=args.link, seed=args.seed, byte_time=args.byte_time, factory=args.factory,
                 usb_latency_ms=args.usb_latency_ms) as sim:
        channel = ControlChannel(sim.bus, sim.server)
        add_pose_commands(channel, sim)
        return channel.run()
