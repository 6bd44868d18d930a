"""``python -m dxlsim [--doll FILE | --servos N [--button ID]] [--link PATH]``: a simulated bus
on a pty, driven by the JSON-lines control channel on stdin/stdout (see dxlsim.control)."""

from __future__ import annotations

import argparse
import sys

from dxlsim.bus import Bus, make_button_board
from dxlsim.control import ControlChannel
from dxlsim.pty_transport import PtyServer


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dxlsim", description=__doc__)
    ap.add_argument("--doll", help="doll description TOML ([[servo]] id+model, [button] id)")
    ap.add_argument("--servos", type=int, default=26, help="without --doll: N XL330-M288 with IDs 1..N")
    ap.add_argument("--model", default="XL330-M288")
    ap.add_argument("--button", type=int, metavar="ID", help="without --doll: add the button board with this ID")
    ap.add_argument("--rdt", type=int, metavar="UNITS", help="set every servo's Return Delay Time (2 us units)")
    ap.add_argument("--link", help="also make this symlink to the pty")
    ap.add_argument("--byte-time", action="store_true", help="pace replies at the client's baud rate")
    ap.add_argument("--baud", type=int, metavar="CODE", help="set every servo's Baud Rate code (3 = 1 Mbps)")
    ap.add_argument("--enforce-baud", action="store_true",
                    help="devices hear the client only at their own Baud Rate")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random faults")
    args = ap.parse_args(argv)
    eeprom = {}
    if args.rdt is not None:
        eeprom["Return Delay Time"] = args.rdt
    if args.baud is not None:
        eeprom["Baud Rate"] = args.baud
    try:
        if args.doll:
            bus = Bus.from_doll(args.doll, seed=args.seed, eeprom=eeprom)
        else:
            bus = Bus.from_models([(i, args.model) for i in range(1, args.servos + 1)], seed=args.seed, eeprom=eeprom)
            if args.button is not None:
                bus.add(make_button_board(args.button, bus.clock()))
    except (ValueError, RuntimeError, KeyError) as e:
        print(f"dxlsim: error: {e}", file=sys.stderr)
        return 2
    try:
        with PtyServer(bus, link=args.link, byte_time=args.byte_time, enforce_baud=args.enforce_baud) as server:
            return ControlChannel(bus, server).run()
    except KeyboardInterrupt:
        print("dxlsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
