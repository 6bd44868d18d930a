"""`dessin doctor`: what stands between a plugged-in doll and a working one, one check a line.

Each check is passed (``ok``), failed (``FAIL``, with what to do) or not
applicable (``--``): the port (the U2D2 by its USB IDs, readable and writable
by the user), its latency timer, every device of the doll file at its ID and
baud rate with its model, nothing answering at another rate, latched hardware
errors, Return Delay Time, the supply voltage at rest and while holding, the
temperature, the calibration against the file (as `calibrate check` does) and
the button board with its press counter. Reads are batched (one Sync Read an
item for all servos). Nothing is written to EEPROM; holding the pose (Goal =
Present, the Goal Current cap, then torque on for a moment) is RAM only.
"""

from __future__ import annotations

import os
import stat
import time
from dataclasses import dataclass
from pathlib import Path

from dessin import servo_models
from dessin.doll.bus import Bus, DollFault, decode_hardware_error, item, model_name, u2d2_ports
from dessin.servo_models import a_model
from dessin.doll.description import Doll
from dessin.doll.servo_setup import baud_rates, devices, rules, search_wait_s

OK, FAIL, SKIP = "ok", "FAIL", "--"
DUPLICATE_TRIES = 4  # Sync Read rounds before a servo's garbled replies count as two devices on its ID
GARBLED = "garbled"  # what Doctor._ping gives for an ID two devices answer


@dataclass
class Check:
    status: str  # OK, FAIL or SKIP
    text: str

    def __str__(self) -> str:
        return f"{self.status:<5} {self.text}"


# ---------------------------------------------------------------- the port


def check_port(port: str | None) -> tuple[Check, str | None]:
    """The serial device: ``--port``, else the one U2D2 found by its USB IDs."""
    ids = servo_models.protocol()["u2d2"]
    usb = f"USB {ids['vid']:04x}:{ids['pid']:04x}"
    if port is None:
        found = u2d2_ports()
        if not found:
            return Check(FAIL, f"port: no U2D2 ({usb}) found: plug it in, or pass --port PORT"), None
        if len(found) > 1:
            return Check(FAIL, f"port: {len(found)} U2D2s found ({', '.join(found)}): pass --port PORT"), None
        port, how = found[0], f"the U2D2 ({usb})"
    else:
        how = "from --port"
    if not Path(port).exists():
        return Check(FAIL, f"port {port}: no such device: plug the U2D2 in, or leave --port out to find it"), None
    if not os.access(port, os.R_OK | os.W_OK):
        return Check(FAIL, f"port {port}: you may not open it: `sudo usermod -aG dialout $USER`, then log in again"), None
    kind = _not_serial(port)
    if kind:
        return Check(FAIL, f"port {port}: {kind}, not a serial device: pass the U2D2's (e.g. /dev/ttyUSB0), "
                           "or leave --port out to find it"), None
    return Check(OK, f"port {port} ({how}), readable and writable"), port


def _not_serial(port: str) -> str | None:
    """What ``port`` is when it is not a serial device (None: it is one): a terminal's settings
    can be read only from a terminal."""
    import termios

    if Path(port).is_dir():
        return "a folder"
    if not stat.S_ISCHR(os.stat(port).st_mode):
        return "a regular file" if Path(port).is_file() else "not a device"
    try:
        fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as e:
        return f"cannot be opened ({e.strerror})"
    try:
        termios.tcgetattr(fd)
        return None
    except termios.error:
        return "a device that is no terminal"
    finally:
        os.close(fd)


def latency_knob(port: str) -> Path:
    name = Path(os.path.realpath(port)).name
    return Path(f"/sys/bus/usb-serial/devices/{name}/latency_timer")


def check_latency(port: str) -> Check:
    knob = latency_knob(port)
    udev = rules()["udev"]
    if not knob.exists():
        return Check(SKIP, f"latency timer: {port} is not a USB serial adapter (nothing to set)")
    value = knob.read_text().strip()
    if value == "1":
        return Check(OK, "latency timer 1 ms")
    return Check(FAIL, f"latency timer {value} ms (every reply waits for it): `echo 1 | sudo tee {knob}`; for every "
                       f"plug-in put this line in {udev['file']}: {udev['rule']}")


# ---------------------------------------------------------------- the devices


class Doctor:
    """The checks that talk to the bus; ``present``: the doll's device IDs that answered."""

    def __init__(self, bus: Bus, doll: Doll):
        self.bus = bus
        self.doll = doll
        self.present: list[int] = []
        self.latched: list[int] = []  # servos with a hardware error: torque stays off until a reboot

    def servos_present(self) -> list:
        return [s for s in self.doll.servos if s.id in self.present]

    def named(self, ids: list[int]) -> str:
        """Devices for a message: each with its joint when few, else by ID."""
        if len(ids) <= 3:
            return ", ".join(self.doll.label(i) for i in ids)
        return f"{len(ids)} servos (IDs {', '.join(map(str, ids))})"

    def read(self, name: str, servos=None, *, signed: bool = False) -> dict[int, int]:
        """{id: value} of one item from every (present) servo that has it, a Sync Read per address."""
        by_item: dict[tuple[int, int], list[int]] = {}
        for s in self.servos_present() if servos is None else servos:
            if servo_models.model(s.model).has(name):
                by_item.setdefault(item(s.model, name), []).append(s.id)
        out = {}
        for (address, size), ids in by_item.items():
            out.update(self.bus.read_values(address, size, ids, signed=signed)[0])
        return out

    def check_devices(self) -> Check:
        devs = devices(self.doll)
        self.bus.set_baud(self.doll.baud_rate)
        seen, garbled = self.bus.broadcast_ping(search_wait_s(self.doll.baud_rate))
        problems, silent, collided = [], [], []
        for dev in devs:
            model = seen.get(dev.id)
            if model is None:
                model = self._ping(dev.id)  # a reply the broadcast lost (or garbled: it skips those)
            if model == GARBLED:
                collided.append(dev.id)
            elif model is None:
                silent.append(dev)
            elif model != dev.model_number:
                problems.append(f"{dev.label} is {a_model(model)}, the file says {model_name(dev.model_number)}")
            else:
                self.present.append(dev.id)
        shared = [self._shared(i, silent) for i in collided + self.garbled()]
        problems += [f"{dev.label} does not answer" for dev in silent]
        strangers = sorted(set(seen) - {d.id for d in devs})
        problems += [f"ID {i} ({model_name(seen[i])}) answers but is not in the doll file" for i in strangers]
        if garbled and not shared:
            problems.append("garbled replies: two devices share an ID")
        cure = ": check power and cables; set up new servos with `dessin setup`" if problems else ""
        if shared or problems:
            return Check(FAIL, f"devices at {self.doll.baud_rate} bps: " + "; ".join(shared + problems) + cure)
        return Check(OK, f"all {len(devs)} devices answer at {self.doll.baud_rate} bps with their IDs and models")

    def _ping(self, dxl_id: int, tries: int = 6) -> int | str | None:
        """The model number of ``dxl_id``, :data:`GARBLED` when its replies collide, or None."""
        import dynamixel_sdk as sdk

        garbled = False
        for _ in range(tries):
            self.bus.settle()
            model, result, _err = self.bus.ph.ping(self.bus.port, dxl_id)
            if result == sdk.COMM_SUCCESS:
                return model
            garbled |= result == sdk.COMM_RX_CORRUPT
        return GARBLED if garbled else None

    def _shared(self, dxl_id: int, silent: list) -> str:
        """Two devices on ``dxl_id``: the one the file gives it and, most likely, a device of the same
        model that does not answer at its own ID (taken off ``silent``), with the way out."""
        model = {s.id: s.model for s in self.doll.servos}.get(dxl_id)
        twins = [d for d in silent if d.model == model][:1]
        other = twins[0].label if twins else "another device"
        silent[:] = [d for d in silent if d not in twins]
        return (f"two devices share ID {dxl_id}: {self.doll.label(dxl_id)} and {other}"
                + (" (which does not answer at its own ID)" if twins else "")
                + ": unplug both, run `dessin setup` and connect each when it asks for it, one at a time: "
                  "setup gives each its own ID")

    def garbled(self) -> list[int]:
        """Present servos whose Present Position comes garbled: identical servos on one ID send
        identical ping replies that merge into one, but their positions differ. Dropped from
        ``present``."""
        from dessin.doll.bus import LostDevices

        servos = self.servos_present()
        retries, self.bus.retries = self.bus.retries, DUPLICATE_TRIES
        try:
            self.read("present_position", servos)
            return []
        except LostDevices as e:
            self.present = [i for i in self.present if i not in e.ids]
            return e.ids
        finally:
            self.bus.retries = retries

    def check_other_rates(self) -> Check:
        stray = []
        for baud in baud_rates(self.doll.baud_rate)[1:]:
            self.bus.set_baud(baud)
            seen, garbled = self.bus.broadcast_ping(search_wait_s(baud))
            stray += [f"ID {i} ({model_name(m)}) at {baud} bps" for i, m in seen.items()]
            if garbled:
                stray.append(f"garbled replies at {baud} bps")
        self.bus.set_baud(self.doll.baud_rate)
        if stray:
            return Check(FAIL, "answering at another baud rate: " + "; ".join(stray) + ": set it up with `dessin setup`")
        return Check(OK, "nothing answers at another baud rate")

    def check_hardware_errors(self, reboot: bool = False) -> Check:
        errors = {i: v for i, v in self.read("hardware_error_status").items() if v}
        if errors and reboot:
            for i in errors:
                self.bus.reboot(i)
            time.sleep(0.5)
            errors = {i: v for i, v in self.read("hardware_error_status").items() if v}
        if not errors:
            return Check(OK, "no hardware error latched" + (" (after a reboot)" if reboot else ""))
        self.latched = sorted(errors)
        causes = rules()["doctor"]["hardware_error_cause"]
        parts = []
        for i, bits in errors.items():
            why = [causes[str(b)] for b in range(8) if bits >> b & 1 and str(b) in causes]
            parts.append(f"{' and '.join(decode_hardware_error(bits))} on {self.doll.label(i)} "
                         f"(Hardware Error Status {bits:#04x}{': ' + '; '.join(why) if why else ''})")
        return Check(FAIL, "hardware error: " + "; ".join(parts) + "; torque stays off until the servo reboots: "
                     "`dessin doctor --reboot` (or power the doll off and on)")

    def check_return_delay(self) -> Check:
        want = int(rules()["setup"]["return_delay_time"])
        slow = {i: v for i, v in self.read("return_delay_time").items() if v != want}
        if slow:
            by_value: dict[int, list[int]] = {}
            for i, v in slow.items():
                by_value.setdefault(v, []).append(i)
            parts = [f"{v} on {self.named(ids)}" for v, ids in by_value.items()]
            return Check(FAIL, "Return Delay Time " + "; ".join(parts)
                         + f" (should be {want}: every reply waits): run `dessin setup`")
        return Check(OK, f"Return Delay Time {want} on every servo")

    def voltages(self) -> dict[int, float]:
        unit = float(rules()["doctor"]["voltage_unit_v"])
        return {i: v * unit for i, v in self.read("present_input_voltage").items()}

    def check_voltage(self, volts: dict[int, float], when: str) -> Check:
        bad = []
        for s in self.servos_present():
            rng = rules()["doctor"]["voltage"].get(s.model)
            if rng and s.id in volts and not rng["min_v"] <= volts[s.id] <= rng["max_v"]:
                bad.append(f"{volts[s.id]:.1f} V on {s.label} (needs {rng['min_v']}-{rng['max_v']} V)")
        if not volts:
            return Check(SKIP, f"input voltage {when}: no servo answers")
        lo, hi = min(volts.values()), max(volts.values())
        if bad:
            return Check(FAIL, f"input voltage {when}: " + "; ".join(bad)
                         + ": check the supply (5 V, 4 A for the XL330s), its polarity and the hub's cables")
        return Check(OK, f"input voltage {when} {lo:.1f}-{hi:.1f} V")

    def hold(self) -> tuple[dict[int, float], dict[int, int], list[int]]:
        """Hold the present pose for a moment (RAM only); (volts, currents, ids held)."""
        modes = self.read("operating_mode")
        servos = [s for s in self.servos_present()
                  if modes.get(s.id) == s.spec.drive["operating_mode"] and s.id not in self.latched]
        ids = [s.id for s in servos]
        if not ids:
            return {}, {}, []
        self.write("goal_current", {s.id: s.spec.current_units(self.doll.motion["goal_current_ma"])
                                    for s in servos if s.spec.current_control})
        present = self.read("present_position", servos, signed=True)
        self.write("goal_position", present, signed=True)
        try:
            self.write("torque_enable", {i: 1 for i in ids})
            time.sleep(float(rules()["doctor"]["hold_s"]))
            currents = self.read("present_current", servos, signed=True)  # in each model's unit
            return self.voltages(), {i: self.doll.servo(i).spec.current_ma(v) for i, v in currents.items()}, ids
        finally:
            self.write("torque_enable", {i: 0 for i in ids})

    def write(self, name: str, values: dict[int, int], *, signed: bool = False) -> None:
        by_item: dict[tuple[int, int], dict[int, int]] = {}
        for i, v in values.items():
            by_item.setdefault(item(self.doll.servo(i).model, name), {})[i] = int(v)
        for (address, size), group in by_item.items():
            self.bus.sync_write_verified(address, size, group, signed=signed)

    def check_holding(self) -> list[Check]:
        volts, currents, held = self.hold()
        if not held:
            return [Check(SKIP, "input voltage while holding: no servo is in its operating mode yet (`dessin setup`)")]
        check = self.check_voltage(volts, f"while {len(held)} servos hold the pose")
        if currents and check.status == OK:
            worst = max(currents, key=lambda i: abs(currents[i]))
            check.text += f" (worst {abs(currents[worst])} mA on {self.doll.label(worst)})"
        return [check]

    def check_temperature(self) -> Check:
        margin = float(rules()["doctor"]["temperature_margin_c"])
        temps = self.read("present_temperature")
        limits = self.read("temperature_limit")
        hot = [f"{t} C on {self.doll.label(i)} (limit {limits[i]} C)" for i, t in temps.items()
               if i in limits and t > limits[i] - margin]
        if not temps:
            return Check(SKIP, "temperature: no servo answers")
        if hot:
            return Check(FAIL, "temperature: " + "; ".join(hot) + ": let the doll cool down, torque off")
        return Check(OK, f"temperature {min(temps.values())}-{max(temps.values())} C")

    def check_calibration(self) -> Check:
        from dessin.doll.calibration import check
        from dessin.doll.link import DollLink

        if len(self.present) < len(devices(self.doll)):
            return Check(SKIP, "calibration: not checked while devices are missing")
        if self.latched:  # its reads fail with the hardware error, which is named above
            return Check(SKIP, f"calibration: not checked while {self.named(self.latched)} holds a hardware error")
        problems = check(DollLink(self.bus, self.doll))
        if problems:
            more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
            return Check(FAIL, f"calibration differs from {self.doll.path}: " + "; ".join(problems[:3]) + more
                         + ": run `dessin calibrate`")
        return Check(OK, f"calibration agrees with {self.doll.path}")

    def check_button(self) -> Check:
        board = self.doll.button_id
        if board is None:
            return Check(SKIP, "button board: none in the doll file (Enter stands in for it)")
        if board not in self.present:
            return Check(FAIL, f"button board {board} does not answer: check its cable (the hub's last port)")
        address, size = item("button", "press_count")
        count = self.bus.read(board, address, size)
        return Check(OK, f"button board {board} answers; press count {count} (press it and run doctor again: it counts up)")


def run_checks(bus: Bus, doll: Doll, report, *, reboot: bool = False) -> list[Check]:
    """Every bus check in order, each given to ``report`` as it is known."""
    doctor = Doctor(bus, doll)
    out = []

    def add(what: str, check) -> None:
        try:
            checks = check()
        except DollFault as e:  # a device that fails mid-check fails that check, not the doctor
            checks = Check(FAIL, f"{what}: {e}: check power and cables, then run `dessin doctor` again")
        for c in checks if isinstance(checks, list) else [checks]:
            out.append(c)
            report(c)

    add("devices", doctor.check_devices)
    add("other baud rates", doctor.check_other_rates)
    if not doctor.present:
        return out
    add("hardware errors", lambda: doctor.check_hardware_errors(reboot))
    add("Return Delay Time", doctor.check_return_delay)
    add("input voltage at rest", lambda: doctor.check_voltage(doctor.voltages(), "at rest"))
    add("input voltage while holding", doctor.check_holding)
    add("temperature", doctor.check_temperature)
    add("calibration", doctor.check_calibration)
    add("button board", doctor.check_button)
    return out


def worst(checks: list[Check]) -> int:
    """Exit status: 0 all passed, 1 something failed."""
    return 1 if any(c.status == FAIL for c in checks) else 0

