"""``python -m dxlsim [--doll FILE | --servos N [--button ID]] [--link PATH]``: a simulated bus
on a pty, driven by plain-text commands on stdin with one JSON reply a line on stdout (see dxlsim.control)."""

from __future__ import annotations

import argparse
import sys
import time

from dxlsim.bus import Bus, make_button_board
from dxlsim.control import ControlChannel
from dxlsim.pty_transport import LinkError, PtyServer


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
    ap.add_argument("--usb-latency-ms", type=float, default=0.0, metavar="MS",
                    help="deliver replies as a U2D2 (FTDI) with this latency timer does (Linux default 16; 0 = at once)")
    ap.add_argument("--factory", action="store_true",
                    help="devices as shipped (servos ID 1, 57600 bps) and off the bus until `plug`; implies --enforce-baud")
    args = ap.parse_args(argv)
    eeprom = {}
    if args.rdt is not None:
        eeprom["Return Delay Time"] = args.rdt
    if args.baud is not None:
        eeprom["Baud Rate"] = args.baud
    try:
        if args.doll:
            bus = Bus.from_doll(args.doll, seed=args.seed, eeprom=eeprom, factory=args.factory)
        else:
            board = None
            if args.button is not None:
                board = make_button_board(None if args.factory else args.button, time.monotonic())
            bus = Bus.from_models([(i, args.model) for i in range(1, args.servos + 1)], board=board, seed=args.seed,
                                  eeprom=eeprom, factory=args.factory)
    except (ValueError, RuntimeError, KeyError) as e:
        print(f"dxlsim: error: {e}", file=sys.stderr)
        return 2
    try:
        with PtyServer(bus, link=args.link, byte_time=args.byte_time, enforce_baud=args.enforce_baud or args.factory,
                       usb_latency_s=args.usb_latency_ms / 1000.0) as server:
            return ControlChannel(bus, server).run()
    except LinkError as e:
        print(f"dxlsim: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dxlsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
