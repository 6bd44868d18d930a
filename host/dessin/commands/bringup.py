"""Bringing a doll up: ``setup`` (IDs and settings, one servo at a time), ``doctor``
(the checklist), ``calibrate`` (zero, directions, ranges; ``calibrate check``).

Exit codes: 0 done / all well; 1 something is wrong (doctor, calibrate check)
or the run did not pass and wrote nothing (calibrate); 2 it cannot run (one
line: no port, bad file, input ended); 3 a fault while the doll was driven.
"""

from __future__ import annotations

import sys
from pathlib import Path

from dessin.commands.doll import _doll_args, confirm, confirm_eeprom
from dessin.doll.description import load_doll, reference_doll_path, user_doll_path
from dessin.errors import UserError


def register(sub) -> None:
    p = sub.add_parser("setup", help="set up new servos one at a time: ID, 1 Mbps, Return Delay Time 0, the doll's settings",
                       description="Walks the doll file's servos (then the button board): connect each when asked "
                                   "and press Enter; it is found at any ID and baud rate and its EEPROM gets the "
                                   "doll's ID and settings, read back. Servos already set up are recognised, so a "
                                   "stopped walk goes on where it stopped.")
    _doll_args(p)
    p.add_argument("--yes", action="store_true",
                   help="write the doll file's settings into servos already set up whose EEPROM differs, without asking")
    p.set_defaults(func=setup_cmd)

    p = sub.add_parser("doctor", help="check the port, the bus, every servo, the supply, the calibration and the button")
    _doll_args(p)
    p.add_argument("--reboot", action="store_true", help="reboot servos with a latched hardware error, then check")
    p.set_defaults(func=doctor_cmd)

    p = sub.add_parser("calibrate", help="calibrate the doll (zero pose, directions, ranges); `calibrate check` compares it with its file")
    p.add_argument("action", nargs="?", choices=("check",), help="check: compare the doll with its file, change nothing")
    _doll_args(p)
    p.add_argument("-o", "--output", help="where to write the calibrated description (default: the --doll file if given, "
                                          "else ~/.config/dessin/doll.toml; the previous file kept as .bak)")
    p.add_argument("--margin", type=float, default=5.0, help="degrees between the calibrated limits and the EEPROM Position Limits")
    p.add_argument("--yes", action="store_true", help="write the new limits without asking (for scripts)")
    p.set_defaults(func=calibrate_cmd)


def _say(line: str) -> None:
    print(line, flush=True)


def _ask(line: str) -> bool:
    """Show a request on stderr and wait for Enter; False at the end of input."""
    print(f"{line} [Enter]", file=sys.stderr, flush=True)
    return sys.stdin.readline() != ""


# ---------------------------------------------------------------- setup


def setup_cmd(args) -> int:
    from dessin.commands.doll import EXIT_FAULT
    from dessin.doll.bus import Bus, DollFault, check_devices, find_port
    from dessin.doll.servo_setup import devices, set_up
    from dessin.stopping import uninterrupted

    doll = load_doll(args.doll)
    port = find_port(args.port)
    _say(f"dessin setup: {len(devices(doll))} devices of {doll.path}. Each gets, in its EEPROM, its ID, "
         f"{doll.baud_rate} bps, Return Delay Time 0 and the file's operating mode, drive mode and Position Limits; "
         f"each write is shown before it is made.")
    with Bus(port, doll.baud_rate) as bus:
        try:
            set_up(bus, doll, _ask, _say, confirm_eeprom(args.yes, against="the doll file"))
        except KeyboardInterrupt:  # Ctrl-C, kill: whatever is on the bus ends torque-off
            with uninterrupted():
                bus.broadcast_torque_off()
                bus.set_baud(doll.baud_rate)
                bus.broadcast_torque_off()
            raise
        except EOFError as e:
            raise UserError(f"input ended: {e}; run `dessin setup` again to go on where it stopped", where=port) from None
        except DollFault as e:
            print(f"dessin: error: {e}; run `dessin setup` again to go on where it stopped", file=sys.stderr)
            return EXIT_FAULT
        bus.set_baud(doll.baud_rate)
        check_devices(bus, doll)
    _say(f"all {len(devices(doll))} devices answer at {doll.baud_rate} bps with the doll's IDs; next: `dessin doctor`")
    return 0


# ---------------------------------------------------------------- doctor


def doctor_cmd(args) -> int:
    from dessin.doll.bus import Bus
    from dessin.doll.doctor import check_latency, check_port, run_checks, worst

    doll = load_doll(args.doll)
    check, port = check_port(args.port)
    print(check, flush=True)
    if port is None:
        return 2
    latency = check_latency(port)
    print(latency, flush=True)
    with Bus(port, doll.baud_rate) as bus:
        checks = run_checks(bus, doll, lambda c: print(c, flush=True), reboot=args.reboot)
    status = worst([check, latency] + checks)
    print("all well" if status == 0 else "something is wrong: see the FAIL lines above", flush=True)
    return status


# ---------------------------------------------------------------- calibrate


def calibrate_cmd(args) -> int:
    from dessin import atomic
    from dessin.commands.doll import _drive

    out = None
    if args.action != "check":  # before the procedure, not after it
        out = Path(args.output or args.doll or user_doll_path())
        if not args.output and out.resolve() == reference_doll_path().resolve():
            out = user_doll_path()  # the shipped reference is package data: never written
        if out == user_doll_path():
            out.parent.mkdir(parents=True, exist_ok=True)
        atomic.check_writable(out)
    return _drive(args, lambda link: _calibrate(link, args, out))


def _calibrate(link, args, out) -> int:
    import threading

    from dessin.doll import calibration
    from dessin.stopping import uninterrupted

    doll = link.doll
    if args.action == "check":
        problems = calibration.check(link)
        for line in problems:
            print(line)
        print(f"{doll.path}: " + ("the doll agrees with its file" if not problems else f"{len(problems)} difference(s)"))
        return 0 if not problems else 1
    finished = threading.Event()
    live = sys.stderr.isatty()

    def show(lines):
        if live:
            sys.stderr.write("\x1b[H\x1b[2J" + "\n".join(lines) + "\n(press Enter when every joint has been through its range)\n")
            sys.stderr.flush()

    def wait_enter():
        sys.stdin.readline()
        finished.set()

    def prompt(message):
        if not _ask(message):
            raise calibration.Aborted("input ended")

    def ask_sweep(message):  # the table and the recording start now: the sweep comes before the Enter
        print(f"{message} [Enter]", file=sys.stderr, flush=True)
        threading.Thread(target=wait_enter, daemon=True).start()

    try:
        cal = calibration.calibrate(link, prompt, show, finished.is_set, tell=_say, ask_sweep=ask_sweep)
    except calibration.Aborted as e:
        _say(f"calibration stopped: {e}. Nothing was written: the file and the servos keep their old limits.")
        return 1
    for line in calibration.limits_table(doll, cal):
        print(line)
    redo = cal.redo(doll)
    if not args.yes and not confirm(f"write these to {out} and the servos' EEPROM Position Limits?"):
        _say("Nothing was written: the file and the servos keep their old limits.")
        return 1
    beyond = calibration.beyond_body(doll, cal)
    for line in beyond:
        print(line)
    if beyond and not confirm(f"{len(beyond)} range(s) go past what a body can do (a joint bent the wrong way, "
                              f"or a servo reversed?): write them anyway?"):  # asked even with --yes
        _say("nothing was written: the file and the servos keep their old limits.")
        return 1
    with uninterrupted():  # Ctrl-C here would leave the servos and the file disagreeing (kill -9: the journal)
        skipped, backup = calibration.commit(link, cal, out, args.margin)
    if skipped:
        print("range wraps past 0/4095 ticks, EEPROM limits left alone (the host still clamps): " + ", ".join(skipped))
    print(f"wrote {out}" + (f" (previous file kept as {backup})" if backup else ""))
    if redo:
        _say("not swept far enough, old limits kept: " + ", ".join(redo) + "; run `dessin calibrate` again and sweep them")
        return 1
    return 0
