"""The control channel of a running simulator (what ``dessin sim`` speaks).

First line out: ``{"event": "ready", "port": "/dev/pts/N"}`` (plus ``"link"``
when a symlink was made).  Then one plain-text command a line in (words
split as a shell does: ``hand 3 45``), one JSON object a line out:

| command | reply |
|---|---|
| ``state`` | ``{"event": "state", "servos": [{"id", "model", "torque", "present", "goal", ...}, ...], "packets": N}`` (every device; N instruction packets served so far) |
| ``press`` | press and release the button: ``{"event": "pressed", "devices": N}`` |
| ``fault KIND [ARGS]`` | ``{"event": "fault", "kind": KIND, "args": [...]}`` (kinds: :mod:`dxlsim.faults`) |
| ``hand ID DEG`` | the hand bends servo ID to DEG degrees of shaft angle (torque off only) |
| ``ticks ID TICKS`` | the hand bends servo ID until Present Position reads TICKS |
| ``load ID NM`` | load torque on servo ID |
| ``block ID TICKS`` / ``block ID none`` | an obstacle at Present Position TICKS / removed |
| ``plug [SLOT]`` | the next device of a factory bus (or the one in SLOT) onto the bus: ``{"event": "plugged", "slot", "model", "id", "left"}`` |
| ``unplug SLOT`` | the device in SLOT off the bus, keeping its settings: ``{"event": "unplugged", "slot", "id"}`` |
| ``quit`` | ``{"event": "bye"}``, and the channel ends (as it does when input closes) |

A command that fails answers ``{"event": "error", "command": NAME, "message": ...}``
and the channel goes on.  Extend it with :meth:`ControlChannel.add_command`
(``dessin sim`` adds ``pose FILE``) and :attr:`ControlChannel.state_hooks`
(functions that add fields, e.g. ``"pose"``, to the state reply).
"""

from __future__ import annotations

import json
import math
import shlex
import sys
from typing import Callable

Handler = Callable[[list[str]], dict]


class ControlChannel:
    def __init__(self, bus, server, *, inp=None, out=None):
        self.bus = bus
        self.server = server
        self.inp = inp if inp is not None else sys.stdin
        self.out = out if out is not None else sys.stdout
        self.commands: dict[str, Handler] = {
            "state": self._state, "press": self._press, "fault": self._fault, "hand": self._hand,
            "ticks": self._ticks, "load": self._load, "block": self._block, "plug": self._plug,
            "unplug": self._unplug,
        }
        self.state_hooks: list[Callable[[dict], None]] = []

    def add_command(self, name: str, handler: Handler) -> None:
        """``handler(args)`` gets the words after the command and returns the reply object."""
        self.commands[name] = handler

    def send(self, obj: dict) -> None:
        self.out.write(json.dumps(obj) + "\n")
        self.out.flush()

    def ready(self) -> dict:
        msg = {"event": "ready", "port": self.server.port}
        if getattr(self.server, "link", None):
            msg["link"] = str(self.server.link)
        return msg

    def run(self) -> int:
        """Serve until ``quit`` or end of input; returns 0."""
        self.send(self.ready())
        for line in self.inp:
            reply = self.execute(line)
            if reply is None:
                continue
            self.send(reply)
            if reply.get("event") == "bye":
                break
        return 0

    def execute(self, line: str) -> dict | None:
        """One command line -> its reply (None for a blank line)."""
        try:
            words = shlex.split(line)
        except ValueError as e:
            return {"event": "error", "command": "", "message": f"cannot parse the line: {e}"}
        if not words:
            return None
        name, args = words[0], words[1:]
        if name == "quit":
            return {"event": "bye"}
        handler = self.commands.get(name)
        if handler is None:
            return {"event": "error", "command": name,
                    "message": f"unknown command {name!r}; known: {', '.join(sorted(self.commands) + ['quit'])}"}
        try:
            return handler(args)
        except (ValueError, KeyError, IndexError, RuntimeError, OSError) as e:
            message = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
            return {"event": "error", "command": name, "message": message}

    # ---------------------------------------------------------- commands
    def _state(self, args: list[str]) -> dict:
        reply = {"event": "state", "servos": self.bus.snapshot(), "packets": self.server.packets}
        for hook in self.state_hooks:
            hook(reply)
        return reply

    def _press(self, args: list[str]) -> dict:
        n = self.bus.press_button()
        if n == 0:
            raise RuntimeError("no button board on this bus")
        return {"event": "pressed", "devices": n}

    def _fault(self, args: list[str]) -> dict:
        if not args:
            raise ValueError("usage: fault KIND [ARGS] (kinds: corrupt, drop, delay, missing, model, position, duplicate, hwerror, supply, clear)")
        return self.bus.fault(args[0], *args[1:])

    def _plug(self, args: list[str]) -> dict:
        if len(args) > 1:
            raise ValueError("usage: plug [SLOT] (default: the next device of the doll from the box)")
        return self.bus.plug(int(args[0]) if args else None)

    def _unplug(self, args: list[str]) -> dict:
        if len(args) != 1:
            raise ValueError("usage: unplug SLOT (the device's place in the doll file, 1 = the first servo)")
        return self.bus.unplug(int(args[0]))

    def _servo_arg(self, args: list[str], usage: str):
        if len(args) != 2:
            raise ValueError(f"usage: {usage}")
        return self.bus.servo(_number(args[0], "ID", usage, int)), args[1]

    def _hand(self, args: list[str]) -> dict:
        servo, deg = self._servo_arg(args, "hand ID DEGREES")
        servo.hand_set_angle(math.radians(_number(deg, "DEGREES", "hand ID DEGREES", float)))
        return {"event": "moved", "id": servo.id, "present": servo.snapshot()["present"]}

    def _ticks(self, args: list[str]) -> dict:
        servo, ticks = self._servo_arg(args, "ticks ID TICKS")
        servo.set_present_ticks(_number(ticks, "TICKS", "ticks ID TICKS", int))
        return {"event": "moved", "id": servo.id, "present": servo.snapshot()["present"]}

    def _load(self, args: list[str]) -> dict:
        servo, nm = self._servo_arg(args, "load ID NEWTON_METRES")
        torque = _number(nm, "NEWTON_METRES", "load ID NEWTON_METRES", float)
        servo.set_load_torque(torque)
        return {"event": "load", "id": servo.id, "torque_nm": torque}

    def _block(self, args: list[str]) -> dict:
        servo, at = self._servo_arg(args, "block ID TICKS|none")
        servo.block(None if at == "none" else float(at))
        return {"event": "block", "id": servo.id, "at": None if at == "none" else float(at)}


def _number(text: str, name: str, usage: str, kind=int):
    """``text`` as a number, or a ValueError naming the argument (not Python's "invalid literal")."""
    try:
        return kind(text)
    except ValueError:
        raise ValueError(f"{name} must be a{'n integer' if kind is int else ' number'}, not {text!r} "
                         f"(usage: {usage})") from None
