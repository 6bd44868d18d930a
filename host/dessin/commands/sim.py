"""``dessin sim [--doll FILE] [--link PATH]``: the simulated doll on a pty.

Prints ``{"event": "ready", "port": "/dev/pts/N"}``, then serves the JSON-lines
control channel of :mod:`dxlsim.control` on stdin/stdout, plus:
- ``pose FILE.json`` (a pose file or scenario name): the hand poses the doll
  (torque-off joints only) -> ``{"event": "posed", "posed": [ids], "held": [ids]}``;
- ``state`` gains ``"pose"``: the doll's pose as a pose file's ``joints``
  (ZXY degrees), ``{"format": "dessin.pose/1", "joints": {...}}``, and
  ``"loads_nm"``: each servo's load torque now, by ID;
- ``load ID NM`` puts NM newton-metres on servo ID on top of gravity (the
  simulated doll loads every servo with the statics of its pose).
Runs until stdin closes or ``quit``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dessin.doll.description import load_doll
from dessin.errors import UserError
from dessin.model.pose import load_pose

# dessin.doll.simulated (dxlsim, the bus client) is imported by run(), so `--help` starts fast.
if TYPE_CHECKING:
    from dessin.doll.simulated import SimDoll


def register(sub) -> None:
    p = sub.add_parser("sim", help="run the simulated doll on a pty (JSON-lines control on stdin)")
    p.add_argument("--doll", help="doll description (default: the shipped reference doll)")
    p.add_argument("--link", help="also make this symlink to the pty")
    p.add_argument("--seed", type=int, default=0, help="seed of the random faults")
    p.add_argument("--byte-time", action="store_true", help="pace replies at the client's baud rate")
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
    with SimDoll(doll, link=args.link, seed=args.seed, byte_time=args.byte_time) as sim:
        channel = ControlChannel(sim.bus, sim.server)
        add_pose_commands(channel, sim)
        return channel.run()
