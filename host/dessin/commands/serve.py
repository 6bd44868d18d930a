"""``dessin serve``: the live pose, suggestions and "send this pose to the doll" for other programs.

One long-running process owns a pose source (``--sim``, ``--port P`` or a
pose file) and the optimizer and serves them over the live protocol
(``dessin.live``, docs/blender.md) on ``--address`` (default
127.0.0.1:7007). Any address but a loopback one gets a token, printed at
start, that a client must send first. ``--vmc HOST:PORT`` also sends the
live pose as the VMC protocol. stdout's first line:
``{"event": "serving", "address": "HOST:PORT", "token": null|"..."}``;
with ``--sim`` stdin then takes the simulator's control commands (``pose
pose3``, ``press``, ``state`` ...) as ``dessin sim`` does, one JSON reply
a line. Runs until Ctrl-C (or ``quit`` with --sim): the doll torque-off.
"""

from __future__ import annotations

import json
import sys
import threading

from dessin.arguments import host_port
from dessin.commands.doll import YES_HELP, confirm_eeprom
from dessin.doll.description import DOLL_HELP
from dessin.errors import UserError

DEFAULT_ADDRESS = "127.0.0.1:7007"


def register(sub) -> None:
    p = sub.add_parser("serve", help="serve the live pose, suggestions and sending to the doll (Blender add-on, VMC)")
    p.add_argument("pose", nargs="?", metavar="POSE", help="serve this pose file or scenario (without --sim / --port)")
    p.add_argument("--sim", action="store_true", help="the built-in simulated doll (stdin: its control commands)")
    p.add_argument("--port", help="the doll on this serial port")
    p.add_argument("--doll", metavar="FILE", help=DOLL_HELP)
    p.add_argument("--yes", action="store_true", help=YES_HELP)
    p.add_argument("--address", type=host_port, default=host_port(DEFAULT_ADDRESS), metavar="HOST:PORT",
                   help=f"where to listen (default {DEFAULT_ADDRESS}; any other than loopback needs the token printed at start)")
    p.add_argument("--vmc", type=host_port, metavar="HOST:PORT",
                   help="also send the live pose as the VMC protocol (OSC over UDP) to this Marionette, e.g. 127.0.0.1:39539")
    p.set_defaults(func=run)


def _source(args):
    from dessin.model.pose import load_pose

    if sum(map(bool, (args.sim, args.port, args.pose))) != 1:
        raise UserError("give one pose source: --sim, --port PORT or a pose file")
    if args.pose:
        from dessin.live.source import PoseFile

        return PoseFile(load_pose(args.pose))
    from dessin.doll import live_link

    return live_link.connect_sim(args.doll) if args.sim else live_link.connect(args.port, args.doll, confirm_eeprom(args.yes))


def _control(sim) -> None:
    """The simulator's control commands on stdin until ``quit``; at end of input, serve on."""
    from dxlsim.control import ControlChannel

    from dessin.commands.sim import add_pose_commands

    channel = ControlChannel(sim.bus, sim.server)
    add_pose_commands(channel, sim)
    for line in sys.stdin:
        reply = channel.execute(line)
        if reply is not None:
            channel.send(reply)
            if reply.get("event") == "bye":
                return
    threading.Event().wait()  # no more commands: serve until a signal


def run(args) -> int:
    from dessin.live.server import LiveServer, Service
    from dessin.live.vmc import VmcSender

    source = _source(args)
    server = vmc = None
    try:
        server = LiveServer(*args.address, Service(source)).start()
        if args.vmc:
            vmc = VmcSender(source, server.service.model, *args.vmc).start()
        print(json.dumps({"event": "serving", "address": server.address, "token": server.token}), flush=True)
        if server.token:
            print(f"dessin serve: {server.address} is not loopback: clients must send the token {server.token}",
                  file=sys.stderr, flush=True)
        if args.sim:
            _control(source.sim)
        else:
            threading.Event().wait()
    finally:
        if vmc is not None:
            vmc.close()
        if server is not None:
            server.close()
        source.close()
    return 0
