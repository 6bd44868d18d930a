"""The doll on its bus: servo angles and the button, in the doll's terms.

:class:`DollLink` joins a :class:`~dessin.doll.bus.Bus`, a doll description and
its calibration. One Sync Read at Present Position (132, 4 bytes) reads every
servo's position and the button board's Press Count + Button State together
(the board's table puts them at 132 for exactly this). Every reply's error
byte is checked: an Alert bit means a latched hardware error, decoded from
Hardware Error Status and raised as :class:`~dessin.doll.bus.DollFault` naming the
servo and its joint ("overload on servo 7 (shoulder_l, X)").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from dessin.doll.bus import (ALERT_BIT, Bus, DollFault, LostDevices, decode_hardware_error, decode_status_error, item,
                             to_bytes, to_signed)
from dessin import servo_models
from dessin.doll.description import Doll
from dessin.doll.plausible import ReadingCheck
from dessin.doll.servo_angles import ServoMap
from dessin.doll.ticks import Ticks
from dessin.stopping import hurried

LED_OFF, LED_IDLE, LED_BUSY, LED_DONE, LED_ERROR = 0, 1, 2, 3, 4
HURRIED_TRIES = 2  # rounds a hurried shutdown waits for a reply (the bus's own retries: 40)


@dataclass
class Reading:
    ticks: np.ndarray  # (n,) raw Present Position, signed, bus order
    angles: np.ndarray  # (n,) servo angles, rad
    press_count: int | None  # the button board's counter (None without a board)
    button_held: bool


class DollLink:
    def __init__(self, bus: Bus, doll: Doll):
        self.bus = bus
        self.doll = doll
        self.ticks = Ticks(doll)
        self.map = ServoMap(doll)
        self.servo_ids = doll.ids
        self.read_ids = self.servo_ids + ([doll.button_id] if doll.button_id is not None else [])
        self.position_item = item(doll.servos[0].model, "present_position")
        self.check = ReadingCheck(doll, self.ticks.limits)
        self.clock = time.monotonic  # when each reading came, for the check's speed rule (tests: a manual clock)

    # --- reading ---

    def read(self) -> Reading:
        """A fresh reading of every servo (and the button) in one Sync Read, plausible or not (a
        plausible one is what the next :meth:`read_trusted` is compared with)."""
        reading = self._read()
        self.check.problems(reading.angles, self.clock())
        return reading

    def read_trusted(self) -> Reading:
        """A reading to build goals from: one past the calibrated limits or further from the
        previous than the servo can turn (doll/plausible.py) is read again, and never returned."""
        for _ in range(self.check.tries):
            reading = self._read()
            problems = self.check.problems(reading.angles, self.clock())
            if not problems:
                return reading
        raise DollFault(f"{'; '.join(problems)} ({self.check.tries} readings): no goal is taken from it; "
                        f"check the cable, or the calibration (`dessin calibrate check`)")

    def _read(self) -> Reading:
        address, size = self.position_item
        try:
            replies = self.bus.sync_read(address, size, self.read_ids)
        except LostDevices as e:
            raise self.lost(e) from None
        self._check_errors({i: r.error for i, r in replies.items()})
        ticks = np.array(
            [to_signed(int.from_bytes(bytes(replies[i].data), "little"), size) for i in self.servo_ids], dtype=np.int64
        )
        press, held = None, False
        if self.doll.button_id is not None:
            data = replies[self.doll.button_id].data
            press, held = data[0] | data[1] << 8, bool(data[2])
        return Reading(ticks, self.ticks.angles(ticks), press, held)

    def lost(self, e: LostDevices) -> LostDevices:
        """The bus's lost devices named with their joints."""
        names = ", ".join(self.doll.label(i) for i in e.ids)
        return LostDevices(f"lost {names}: no reply after {self.bus.retries} tries (power or cable?)", e.ids)

    def _write_verified(self, address: int, size: int, group: dict[int, int], signed: bool = False) -> None:
        try:
            self.bus.sync_write_verified(address, size, group, signed=signed)
        except LostDevices as e:
            raise self.lost(e) from None
        except DollFault:
            self.raise_hardware_errors(list(group))  # a latched error refuses Torque Enable: name the cause
            raise

    def currents(self) -> dict[int, int]:
        """{id: Present Current (mA, signed)} of the servos that measure current (XL330)."""
        out: dict[int, float] = {}
        for model, ids in self.doll.by_model().items():
            spec = servo_models.model(model)
            if spec.current_control:
                address, size = spec.item("present_current")
                values, _ = self.bus.read_values(address, size, ids, signed=True)
                out.update({i: spec.current_ma(v) for i, v in values.items()})
        return out

    def joints(self, angles, reference=None) -> np.ndarray:
        """Servo angles -> (18, 3) ZXY joint angles."""
        return self.map.joints_from_servos(angles, reference=reference)

    def _check_errors(self, errors: dict[int, int]) -> None:
        alerts = [i for i, e in errors.items() if e & ALERT_BIT]
        if alerts:
            self.raise_hardware_errors(alerts)
        bad = {i: e for i, e in errors.items() if e & 0x7F}
        if bad:
            i, e = next(iter(bad.items()))
            raise DollFault(f"{self.doll.label(i)} answered with a {decode_status_error(e)}")

    def hardware_errors(self, ids=None) -> dict[int, int]:
        """{id: Hardware Error Status} of the servos that have one latched."""
        address, size = item(self.doll.servos[0].model, "hardware_error_status")
        values, _ = self.bus.read_values(address, size, list(ids or self.servo_ids))
        return {i: v for i, v in values.items() if v}

    def raise_hardware_errors(self, ids=None) -> None:
        errors = self.hardware_errors(ids)
        if not errors:
            return
        parts = [f"{' and '.join(decode_hardware_error(bits))} on {self.doll.label(i)}" for i, bits in errors.items()]
        raise DollFault("; ".join(parts))

    # --- writing ---

    def write_item(self, name: str, values: dict[int, int], *, signed: bool = False) -> None:
        """The control-table item ``name`` written to many servos, each its own value
        ({id: value}): one verified Sync Write per address (the models' tables can differ)."""
        by_item: dict[tuple[int, int], dict[int, int]] = {}
        for sid, v in values.items():
            by_item.setdefault(item(self.doll.servo(sid).model, name), {})[sid] = int(v)
        for (address, size), group in by_item.items():
            self._write_verified(address, size, group, signed)

    def write_block(self, names: tuple[str, ...], values: dict[int, list[int]]) -> None:
        """Consecutive items (4-byte, signed or not) written together: one verified Sync
        Write of their bytes per model, instead of one per item."""
        by_block: dict[tuple[int, int], dict[int, int]] = {}
        for sid, vals in values.items():
            spans = [item(self.doll.servo(sid).model, n) for n in names]
            address = spans[0][0]
            if any(a != address + sum(size for _, size in spans[:k]) for k, (a, _) in enumerate(spans)):
                raise ValueError(f"{', '.join(names)} are not consecutive in the {self.doll.servo(sid).model} table")
            packed = b"".join(bytes(to_bytes(int(v), size)) for v, (_, size) in zip(vals, spans))
            by_block.setdefault((address, len(packed)), {})[sid] = int.from_bytes(packed, "little")
        for (address, size), group in by_block.items():
            self._write_verified(address, size, group)

    def torque(self, on: bool, ids=None) -> None:
        ids = list(ids or self.servo_ids)
        self.write_item("torque_enable", {i: int(on) for i in ids})

    def torque_off_best_effort(self) -> bool:
        """Torque off every servo, whatever state the bus is in (cleanup path).

        Sends the Sync Write a few times (a corrupted one is dropped silently)
        and then tries to confirm; returns whether it was confirmed. A second
        Ctrl-C (dessin.stopping) shortens the confirmation, never the writes.
        """
        self.bus.recover()
        address, size = item(self.doll.servos[0].model, "torque_enable")
        for _ in range(3):
            try:
                self.bus.sync_write(address, size, {i: 0 for i in self.servo_ids})
            except Exception:
                pass
        try:
            values, _ = self.bus.read_values(address, size, self.servo_ids, retries=HURRIED_TRIES if hurried() else None)
            left = [i for i, v in values.items() if v]
            if left:
                self.write_item("torque_enable", {i: 0 for i in left})
            return True
        except Exception:
            return False

    def led(self, mode: int) -> None:
        """The button board's LED (idle, busy, done, error); silently absent without a board."""
        if self.doll.button_id is None:
            return
        address, size = item("button", "led_mode")
        try:
            self.bus.write(self.doll.button_id, address, size, mode, tries=HURRIED_TRIES if hurried() else None)
        except DollFault:
            pass  # the LED is a courtesy: never fail a move over it
