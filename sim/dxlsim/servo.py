"""A simulated X-series servo: control table, instruction handling and motion.

Positions: Present Position (132) is in ticks, 4096 per turn (the model's ticks_per_turn), 2048 = 0 rad,
signed.  Inside, ``shaft`` is the physical output-shaft angle in ticks
(continuous, multi-turn, 2048 = 0 rad); the reading is

    Present = dir * shaft - turn_shift + homing_offset

with dir = -1 when Drive Mode bit 0 (reverse) is set (the reverse bit does not
flip the offset's sign), and turn_shift a whole number of turns chosen at a
"single-turn reset" so that dir * shaft - turn_shift lies in 0..4095.  The reset
happens at power-up, reboot, torque-on in position mode (3), a change to mode
3 and the Clear instruction; otherwise (torque off, modes 4/5) the reading
counts whole turns.  In mode 3 a Homing Offset beyond +-1024 is ignored.

Time: every method takes ``now`` in seconds (any monotonic clock, the bus's);
the model is advanced lazily to ``now``, so an idle servo costs nothing.

Load and stall: ``set_load_torque(nm)`` is the torque the servo must exert to
hold its joint (positive in the direction of increasing Present Position, e.g.
gravity on the doll); Present Current (XL330, mA) / Present Load (XL430,
0.1 %) follows it while torque is on.  A joint blocked by an obstacle
(``block(at_ticks)``), or loaded beyond what its current cap gives, stalls:
it draws the cap (Goal Current in mode 5, else Current Limit; the XL430's
stall torque) and after ``overload_after_s`` raises the overload bit
(Hardware Error Status bit 5) if the Shutdown mask has it: torque goes off and
stays off until Reboot.

Compliance: with Position I Gain 0 (the default) a position-controlled servo
holds a load with a steady-state error that its Position P Gain sets.  The
e-manual's controller gain is KPP = Position P Gain / 128; its output is the
desired current in mA in current-based position mode (5) and the desired PWM
(885 = 100 %) in modes 3 and 4, where at standstill the motor draws
PWM / 885 of its stall current.  So the joint sags against the load by
``need_mA / KPP`` ticks (mode 5) or ``need_mA / stall_mA * 885 / KPP``
(modes 3, 4); a non-zero I gain removes the sag (taken as at once).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from dxlsim import motion
from dxlsim import packet as P
from dxlsim.control_table import ControlTable, Memory

OVERLOAD_BIT = 0x20
PWM_FULL_SCALE = 885  # Goal/Present PWM units of 100 % duty
_CLEAR_KEY = bytes([0x01, 0x44, 0x58, 0x4C, 0x22])
_VOLATILE = (120, 146)  # addresses computed by the model on read
_RESET_ON_MODE_CHANGE = ("Velocity I Gain", "Velocity P Gain", "Position D Gain", "Position I Gain",
                         "Position P Gain", "Feedforward 2nd Gain", "Feedforward 1st Gain",
                         "Profile Acceleration", "Profile Velocity", "Goal PWM")
_POSITION_MODES = (3, 4, 5)
# Volatile control-table items -> the Servo method that computes them on a read.
_VOLATILE_ITEMS = {
    "Realtime Tick": "_v_tick", "Moving": "_v_moving", "Moving Status": "_v_moving_status",
    "Present PWM": "_v_pwm", "Present Current": "_v_load", "Present Load": "_v_load",
    "Present Velocity": "_v_velocity", "Present Position": "_v_position",
    "Velocity Trajectory": "_v_velocity_trajectory", "Position Trajectory": "_v_position_trajectory",
    "Present Input Voltage": "_v_voltage",
}


class TorqueOnError(RuntimeError):
    """A hand tried to move a servo that holds torque."""


@dataclass(frozen=True)
class Response:
    """What a device answers: its ID (at the time of the instruction), error byte, data."""

    id: int
    error: int
    data: bytes = b""


class Servo:
    """One XL330-M288 or XL430-W250 on the bus (see the module docstring for conventions)."""

    kind = "servo"
    _alert = False

    def __init__(self, dxl_id: int, model: str = "XL330-M288", *, angle_rad: float = 0.0,
                 overload_after_s: float = 1.0, clock=time.monotonic, lock=None):
        self.table = ControlTable.load(model)
        self.model = self.table.model
        self.mem = Memory(self.table)
        self.mem.set("ID", dxl_id)
        self.clock = clock
        self.lock = lock or threading.RLock()
        self.overload_after_s = overload_after_s
        self.turn = self.table.ticks_per_turn  # ticks in one turn; the shaft's middle is half of it
        self.velocity_unit = motion.velocity_unit_ticks_s(self.turn)
        self.accel_unit = motion.accel_unit_ticks_s2(self.turn)
        self.shaft = self.turn / 2 + angle_rad * self.turn / (2 * math.pi)
        self.load_torque_nm = 0.0
        self.obstacle: float | None = None
        self._obstacle_side = 0.0
        self.powered = True  # False: the "missing servo" fault
        self.model_number_override: int | None = None  # the "wrong model number" fault
        self.wrong_position: list[int] | None = None  # the "position" fault: [ticks, replies left]
        self.supply = None  # () -> volts at the connector (the bus sets it); None: the table's default
        self.kt_nm_per_ma = self.table.physics["stall_torque_nm"] / self.table.physics["stall_current_ma"]
        self._power_up(clock())

    # ------------------------------------------------------------------ state
    def _power_up(self, now: float) -> None:
        """Power-on or reboot: RAM to defaults, torque off, single-turn reset, Goal = Present."""
        ram = [i for i in self.table.items if i.area == "RAM"]
        for item in ram:
            self.mem.set(item.name, item.default)
        self._registered: tuple[int, bytes] | None = None
        self._profile: motion.Profile | None = None
        self._velocity = 0.0
        self._velocity_mode_v = 0.0
        self._sag = 0.0  # ticks the load holds the joint below its set-point now (see _sag_ticks)
        self._stall_since: float | None = None
        self._stalled_by_obstacle = False
        self._stall_time = now
        self._v_origin, self._v_t0 = 0.0, now
        self._t = now
        self._t_boot = now
        self._single_turn_reset()
        self.mem.set("Goal Position", self.present_ticks())

    def configure(self, name: str, value: int) -> None:
        """Set a control-table item directly (setup, not bus traffic): checked against its range."""
        with self.lock:
            item = self.table.item(name)
            if not item.check_range(value):
                raise ValueError(f"{self.model} {name}: {value} is outside its range")
            self.mem.set(name, value)
            if name in ("Drive Mode", "Operating Mode", "Homing Offset"):
                self._single_turn_reset()
                self.mem.set("Goal Position", self.present_ticks())

    def power_on(self, now: float | None = None) -> None:
        """Power comes back (after the "missing" fault): the servo boots as after a reboot."""
        with self.lock:
            self.powered = True
            self._power_up(self.clock() if now is None else now)

    def set_clock(self, clock) -> None:
        """Run on another clock (the bus's): the model's times move to the new clock's now."""
        with self.lock:
            self.advance(self.clock())
            shift = clock() - self._t
            self.clock = clock
            self._t += shift
            self._t_boot += shift
            self._v_t0 += shift
            self._stall_time += shift
            if self._stall_since is not None:
                self._stall_since += shift
            if self._profile is not None:
                self._profile = self._profile.shifted(shift)

    @property
    def id(self) -> int:
        return self.mem.get("ID")

    @property
    def model_number(self) -> int:
        return self.model_number_override if self.model_number_override is not None else self.table.model_number

    @property
    def torque_on(self) -> bool:
        return self.mem.bytes[64] != 0

    @property
    def mode(self) -> int:
        return self.mem.get("Operating Mode")

    @property
    def _dir(self) -> int:
        return -1 if self.mem.get("Drive Mode") & 1 else 1

    def _offset(self) -> int:
        off = self.mem.get("Homing Offset")
        return 0 if self.mode == 3 and abs(off) > 1024 else off

    def _single_turn_reset(self) -> None:
        self._shift = math.floor(self._dir * self.shaft / self.turn) * self.turn

    def _present(self) -> float:
        return self._dir * self.shaft - self._shift + self._offset()

    def _set_present(self, present: float) -> None:
        self.shaft = self._dir * (present - self._offset() + self._shift)

    def present_ticks(self) -> int:
        return int(round(self._present()))

    def hardware_error(self) -> int:
        return self.mem.bytes[70]

    def _current_cap_ma(self) -> float:
        """Most current the servo may draw now (mA)."""
        phys = self.table.physics
        if self.mem.has("Current Limit"):
            cap = self.mem.get("Current Limit")
            if self.mode == 5 and self.mem.has("Goal Current"):
                cap = min(cap, abs(self.mem.get("Goal Current")))
            return float(cap)
        return float(phys["stall_current_ma"])

    # ----------------------------------------------------------------- motion
    def advance(self, now: float) -> None:
        """Bring the model to time ``now``."""
        if now < self._t:
            now = self._t
        if self.torque_on:
            self._move(now)
            self._check_overload(now)
        else:
            self._velocity = 0.0
        self._t = now

    def _move(self, now: float) -> None:
        mode = self.mode
        if mode in _POSITION_MODES and self._profile is not None:
            p, v = self._profile.at(now)
        elif mode == 1:  # velocity mode: Goal Velocity from where it was set
            p = self._v_origin + self._velocity_mode_v * (now - self._v_t0)
            v = self._velocity_mode_v
        else:
            self._velocity = 0.0
            return
        self._sag = self._sag_ticks() if mode in _POSITION_MODES else 0.0
        p, v = self._apply_obstacle(p - self._sag, v, now)
        self._set_present(p)
        self._velocity = v
        load_over = abs(self.load_torque_nm) / self.kt_nm_per_ma > self._current_cap_ma()
        if load_over and self._stall_since is None:
            self._stall_since = now
        elif self._stalled_by_obstacle and self._stall_since is None:
            self._stall_since = self._stall_time
        elif not (load_over or self._stalled_by_obstacle):
            self._stall_since = None

    def _sag_ticks(self) -> float:
        """Steady-state position error holding the load (see the module docstring), in Present units."""
        if self.mem.get("Position I Gain"):
            return 0.0
        cap = self._current_cap_ma()
        need = max(-cap, min(cap, self.load_torque_nm / self.kt_nm_per_ma))
        kpp = max(self.mem.get("Position P Gain"), 1) / 128.0
        if self.mode == 5:
            return need / kpp
        return need / self.table.physics["stall_current_ma"] * PWM_FULL_SCALE / kpp

    def _apply_obstacle(self, p: float, v: float, now: float) -> tuple[float, float]:
        """Clamp at the obstacle: it forbids the half-line beyond ``obstacle`` seen from ``_obstacle_side``."""
        b = self.obstacle
        if b is None or not ((p - b) * self._obstacle_side < 0 or (self._obstacle_side == 0 and p != b)):
            self._stalled_by_obstacle = False
            return p, v
        if not self._stalled_by_obstacle:
            self._stall_time = self._crossing_time(b, now)
        self._stalled_by_obstacle = True
        return b, 0.0

    def _crossing_time(self, b: float, now: float) -> float:
        """When the unobstructed motion reached ``b`` (bisection on the profile)."""
        if self.mode == 1:
            v = self._velocity_mode_v
            return self._v_t0 + (b - self._v_origin) / v if v else now
        prof = self._profile
        lo, hi = max(prof.t0, self._t), now
        if (prof.at(lo)[0] - b) * self._obstacle_side <= 0:
            return lo
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if (prof.at(mid)[0] - b) * self._obstacle_side > 0:
                lo = mid
            else:
                hi = mid
        return hi

    def _check_overload(self, now: float) -> None:
        if self._stall_since is None:
            return
        t_trip = self._stall_since + self.overload_after_s
        if now >= t_trip and self.mem.get("Shutdown") & OVERLOAD_BIT:
            self.shutdown(OVERLOAD_BIT)

    def shutdown(self, bits: int) -> None:
        """Latch hardware error ``bits`` and drop torque (held until Reboot)."""
        self.mem.bytes[70] |= bits
        self._torque_off()

    def _torque_off(self) -> None:
        self.mem.bytes[64] = 0
        self._sag = 0.0
        self._profile = None
        self._velocity = 0.0
        self._stall_since = None
        self._stalled_by_obstacle = False

    def _start_move(self, now: float) -> None:
        goal = float(self.mem.get("Goal Position"))
        start = self._present() + self._sag  # the set-point it was holding, not where the load let it sag
        v0 = 0.0 if self._stalled_by_obstacle else self._velocity  # blend from the present motion
        v_cap = self.table.physics["no_load_speed_rpm"] * self.turn / 60.0
        pv = self.mem.get("Profile Velocity")
        pa = self.mem.get("Profile Acceleration")
        if self.mem.get("Drive Mode") & 4:
            self._profile = motion.time_based(now, start, goal, pv / 1000.0, pa / 1000.0, v_cap)
        else:
            v = v_cap if pv == 0 else min(pv, self.mem.get("Velocity Limit") or pv) * self.velocity_unit
            v = min(v, v_cap)
            a = math.inf if pa == 0 else pa * self.accel_unit
            self._profile = motion.velocity_based(now, start, goal, v, a, v0)
        # A stall goes on through new goals: the next advance ends it only if the joint gets free.

    def moving(self, now: float) -> bool:
        if not self.torque_on:
            return False
        if self._profile is not None and now < self._profile.end_time and not self._stalled_by_obstacle:
            return True
        if self.mode in _POSITION_MODES:
            # A sagging joint at rest is not moving (the e-manual's Moving follows velocity).
            return abs(self.mem.get("Goal Position") - self._present() - self._sag) > self.mem.get("Moving Threshold")
        return self.mode == 1 and self._velocity != 0

    def _refresh_volatile(self, now: float, address: int = 0, length: int = 1 << 16) -> None:
        """Compute the volatile items that a read of ``length`` bytes at ``address`` touches."""
        m = self.mem.bytes
        for item in self.table.volatile:
            if item.address < address + length and address < item.address + item.size:
                value = getattr(self, _VOLATILE_ITEMS[item.name])(now)
                m[item.address:item.address + item.size] = item.encode(value)

    def _v_tick(self, now: float) -> int:
        return int((now - self._t_boot) * 1000) % 32768

    def _v_moving(self, now: float) -> int:
        return int(self.moving(now))

    def _v_moving_status(self, now: float) -> int:
        status = 0
        if self.torque_on and abs(self.mem.get("Goal Position") - self._present()) <= self.mem.get("Moving Threshold"):
            status |= 1
        if self._profile is not None and now < self._profile.end_time:
            status |= 2 | (0x30 if self._profile.accelerated else 0x10)
        if self._stalled_by_obstacle:
            status |= 8
        return status

    def _v_pwm(self, now: float) -> int:
        return int(round(self._current_ma() / (self._current_cap_ma() or 1.0) * self.mem.get("PWM Limit")))

    def _v_load(self, now: float) -> int:
        current = self._current_ma()
        if self.table.current_unit_ma:  # Present Current
            return int(round(current / self.table.current_unit_ma))
        load = current * self.kt_nm_per_ma / self.table.physics["stall_torque_nm"] * 1000
        return int(round(max(-1000, min(1000, load))))

    def _v_velocity(self, now: float) -> int:
        return int(round(self._velocity / self.velocity_unit))

    def _v_voltage(self, now: float) -> int:
        if self.supply is None:
            return self.table.item("Present Input Voltage").default
        return int(round(self.supply() * 10))  # 0.1 V units

    def drawn_ma(self) -> float:
        """Current from the supply now (mA): the motor's plus the electronics' standby draw."""
        return abs(self._current_ma()) + self.table.physics.get("standby_current_ma", 0.0) if self.powered else 0.0

    def _v_position(self, now: float) -> int:
        return self.present_ticks()

    def _v_velocity_trajectory(self, now: float) -> int:
        return int(round(self._profile.at(now)[1] / self.velocity_unit)) if self._profile else 0

    def _v_position_trajectory(self, now: float) -> int:
        return int(round(self._profile.at(now)[0])) if self._profile else self.present_ticks()

    def _current_ma(self) -> float:
        if not self.torque_on:
            return 0.0
        cap = self._current_cap_ma()
        if self._stalled_by_obstacle and self._profile is not None:
            sign = 1.0 if self._profile.distance >= 0 else -1.0
            return sign * cap
        need = self.load_torque_nm / self.kt_nm_per_ma
        return max(-cap, min(cap, need))

    # ------------------------------------------------------- embedding API
    def hand_set_angle(self, angle_rad: float, now: float | None = None) -> None:
        """A hand bends the joint: the shaft goes to ``angle_rad`` (0 rad = 2048 ticks, no offset)."""
        self.hand_set_shaft_ticks(self.turn / 2 + angle_rad * self.turn / (2 * math.pi), now)

    def hand_set_shaft_ticks(self, shaft_ticks: float, now: float | None = None) -> None:
        with self.lock:
            self._hand_check(now)
            self.shaft = float(shaft_ticks)
            self._update_obstacle_side()

    def set_present_ticks(self, ticks: int, now: float | None = None) -> None:
        """A hand bends the joint until Present Position reads ``ticks``."""
        with self.lock:
            self._hand_check(now)
            self._set_present(float(ticks))
            self._update_obstacle_side()

    def _hand_check(self, now: float | None) -> None:
        self.advance(self.clock() if now is None else now)
        if self.torque_on:
            raise TorqueOnError(f"servo {self.id} holds torque: a hand cannot bend it (write Torque Enable 0 first)")

    def angle_rad(self) -> float:
        """Physical shaft angle (rad, 0 = 2048 shaft ticks)."""
        return (self.shaft - self.turn / 2) * 2 * math.pi / self.turn

    def set_load_torque(self, nm: float) -> None:
        with self.lock:
            now = self.clock()
            self.advance(now)
            self.load_torque_nm = float(nm)
            self.advance(now)  # a stall from the new load starts now

    def block(self, at_ticks: float | None) -> None:
        """Put an obstacle at Present Position ``at_ticks`` (None removes it)."""
        with self.lock:
            self.advance(self.clock())
            self.obstacle = None if at_ticks is None else float(at_ticks)
            self._update_obstacle_side()
            self.advance(self.clock())

    def _update_obstacle_side(self) -> None:
        if self.obstacle is not None:
            self._obstacle_side = math.copysign(1.0, self._present() - self.obstacle) if self._present() != self.obstacle else 0.0

    def snapshot(self, now: float | None = None) -> dict:
        with self.lock:
            now = self.clock() if now is None else now
            self.advance(now)
            return {"id": self.id, "model": self.model, "torque": int(self.torque_on),
                    "present": self.present_ticks(), "goal": self.mem.get("Goal Position"),
                    "moving": int(self.moving(now)), "hardware_error": self.hardware_error(),
                    "current": int(round(self._current_ma())), "powered": self.powered}

    # --------------------------------------------------------- the protocol
    def tick(self, now: float) -> None:
        self.advance(now)

    def feed(self, raw: bytes, now: float) -> bytes:
        """Device protocol: a raw instruction packet in, the raw status out (b"" for none)."""
        from dxlsim.packet import StreamParser
        pkts = [p for p in StreamParser().feed(raw, now) if isinstance(p, P.Packet)]
        out = b""
        for pkt in pkts:
            r = self.handle(pkt, now)
            if r is not None:
                out += P.encode_status(r.id, r.error, r.data)
        return out

    def handle(self, pkt: P.Packet, now: float) -> Response | None:
        """Act on a decoded instruction; return the status to send, or None."""
        if not self.powered:
            return None
        self.advance(now)
        self._alert = self.hardware_error() != 0  # the status reports the state the packet found
        my_id = self.id
        if self.mem.bytes[13] != 2:  # Protocol Type 1: it no longer understands Protocol 2.0
            return None
        # A packet to the Secondary ID (12, 255 = none) is obeyed like a broadcast: no status.
        secondary = self.mem.bytes[12]
        bcast = pkt.id == P.BROADCAST_ID or (pkt.id == secondary and secondary <= P.MAX_ID and pkt.id != my_id)
        if not bcast and pkt.id != my_id:
            return None
        inst, params = pkt.instruction, pkt.params
        if bcast and inst == P.PING and pkt.id != P.BROADCAST_ID:
            return None
        srl = self.mem.bytes[68]
        if inst == P.PING:
            return self._reply(my_id, 0, self.model_number.to_bytes(2, "little") + bytes([self.mem.bytes[6]]))
        if inst in (P.SYNC_READ, P.FAST_SYNC_READ, P.BULK_READ, P.FAST_BULK_READ):
            if not bcast:
                return self._reply(my_id, P.ERR_INSTRUCTION) if srl == 2 else None
            part = self._my_read(inst, params, my_id)
            if part is None or srl == 0:
                return None
            err, data = self._read(*part, now) if part[0] >= 0 else (P.ERR_DATA_LENGTH, b"")
            return self._reply(my_id, err, data)
        if inst in (P.SYNC_WRITE, P.BULK_WRITE):
            if bcast:
                part = self._my_write(inst, params, my_id)
                if part is not None:
                    self._write(part[0], part[1], now)
            return None
        err, data = self._unicast(inst, params, bcast, now)
        if bcast or err is None:
            return None
        if inst == P.READ and srl >= 1 or srl == 2:
            return self._reply(my_id, err, data)
        return None

    def _reply(self, dxl_id: int, err: int, data: bytes = b"") -> Response:
        if self._alert or self.hardware_error():
            err |= P.ALERT
        return Response(dxl_id, err, data)

    def _unicast(self, inst: int, params: bytes, bcast: bool, now: float) -> tuple[int | None, bytes]:
        """Read/Write/Reg Write/Action/Factory Reset/Reboot/Clear: (error, data); error None = ignore."""
        if inst == P.READ:
            if len(params) != 4:
                return P.ERR_DATA_LENGTH, b""
            if bcast:
                return None, b""
            return self._read(int.from_bytes(params[:2], "little"), int.from_bytes(params[2:], "little"), now)
        if inst in (P.WRITE, P.REG_WRITE):
            if len(params) < 3:
                return P.ERR_DATA_LENGTH, b""
            address, data = int.from_bytes(params[:2], "little"), params[2:]
            if inst == P.WRITE:
                return self._write(address, data, now), b""
            err = self._check(address, data)[0]
            if not err:
                self._registered = (address, bytes(data))
                self.mem.bytes[69] = 1
            return err, b""
        if inst == P.ACTION:
            if self._registered is None:
                return P.ERR_INSTRUCTION, b""
            address, data = self._registered
            self._registered = None
            self.mem.bytes[69] = 0
            return self._write(address, data, now), b""
        if inst == P.REBOOT:
            self._power_up(now)
            return 0, b""
        if inst == P.FACTORY_RESET:
            return self._factory_reset(params, bcast, now), b""
        if inst == P.CLEAR:
            if len(params) != 5:
                return P.ERR_DATA_LENGTH, b""
            if params != _CLEAR_KEY:
                return P.ERR_DATA_RANGE, b""
            if self.moving(now):
                return P.ERR_RESULT_FAIL, b""
            self._single_turn_reset()
            return 0, b""
        return P.ERR_INSTRUCTION, b""

    def _factory_reset(self, params: bytes, bcast: bool, now: float) -> int:
        if len(params) != 1:
            return P.ERR_DATA_LENGTH
        option = params[0]
        if option not in (0xFF, 0x01, 0x02):
            return P.ERR_DATA_RANGE
        if bcast and option == 0xFF:  # e-manual: never reset every ID on a bus to 1 at once
            return 0
        keep = {"ID": self.mem.get("ID"), "Baud Rate": self.mem.get("Baud Rate")}
        self.mem.bytes[:] = self.table.defaults()
        if option in (0x01, 0x02):
            self.mem.set("ID", keep["ID"])
        if option == 0x02:
            self.mem.set("Baud Rate", keep["Baud Rate"])
        self._power_up(now)
        return 0

    @staticmethod
    def _my_read(inst: int, params: bytes, my_id: int) -> tuple[int, int] | None:
        if inst in (P.SYNC_READ, P.FAST_SYNC_READ):
            if len(params) < 5:
                return None
            if my_id not in params[4:]:
                return None
            return int.from_bytes(params[:2], "little"), int.from_bytes(params[2:4], "little")
        for k in range(0, len(params) - 4, 5):
            if params[k] == my_id:
                return int.from_bytes(params[k + 1:k + 3], "little"), int.from_bytes(params[k + 3:k + 5], "little")
        return None

    @staticmethod
    def _my_write(inst: int, params: bytes, my_id: int) -> tuple[int, bytes] | None:
        if inst == P.SYNC_WRITE:
            if len(params) < 4:
                return None
            address, length = int.from_bytes(params[:2], "little"), int.from_bytes(params[2:4], "little")
            if length == 0:
                return None
            for k in range(4, len(params) - length, length + 1):
                if params[k] == my_id:
                    return address, params[k + 1:k + 1 + length]
            return None
        k = 0
        while k + 5 <= len(params):
            dxl_id = params[k]
            address, length = int.from_bytes(params[k + 1:k + 3], "little"), int.from_bytes(params[k + 3:k + 5], "little")
            if dxl_id == my_id:
                return address, params[k + 5:k + 5 + length]
            k += 5 + length
        return None

    def _read(self, address: int, length: int, now: float) -> tuple[int, bytes]:
        err, _ = self.mem.read(address, length)
        if err:
            return err, b""
        if address < _VOLATILE[1] and address + length > _VOLATILE[0]:
            self._refresh_volatile(now, address, length)
        out = bytearray(self.mem.bytes[address:address + length])
        self._patch_model_number(out, address)
        self._patch_position(out, address)
        for i, target in self._indirect_targets(address, length):
            if _VOLATILE[0] <= target < _VOLATILE[1]:
                self._refresh_volatile(now, target, 1)
            byte = bytearray(self.mem.bytes[target:target + 1])
            self._patch_model_number(byte, target)
            out[i - address] = byte[0]
        return 0, bytes(out)

    def _patch_model_number(self, out: bytearray, address: int) -> None:
        """The wrong-model fault: bytes 0..1 read as the override."""
        if self.model_number_override is None or address >= 2:
            return
        fake = self.model_number_override.to_bytes(2, "little")
        for a in range(address, min(2, address + len(out))):
            out[a - address] = fake[a]

    def _patch_position(self, out: bytearray, address: int) -> None:
        """The wrong-position fault: a read that carries the whole Present Position carries the
        chosen ticks instead (a reply whose position bytes went wrong and still pass CRC-16)."""
        item = self.table.item("Present Position")
        if self.wrong_position is None or not (address <= item.address and item.address + item.size <= address + len(out)):
            return
        ticks, left = self.wrong_position
        at = item.address - address
        out[at:at + item.size] = item.encode(ticks)
        self.wrong_position = [ticks, left - 1] if left > 1 else None

    def _indirect_targets(self, address: int, length: int) -> list[tuple[int, int]]:
        """[(Indirect Data address, the address it maps to)] within a range."""
        ind = self.table.indirect
        if ind is None:
            return []
        a0, d0, n = ind
        m = self.mem.bytes
        return [(i, m[a0 + 2 * (i - d0)] | m[a0 + 2 * (i - d0) + 1] << 8)
                for i in range(max(address, d0), min(address + length, d0 + n))]

    def _check(self, address: int, data: bytes):
        """Validate a write (indirect data resolved to its targets): (error, [(item, value)])."""
        targets = self._indirect_targets(address, len(data))
        if not targets:
            return self._check_direct(address, data)
        d0 = targets[0][0]
        changes = []
        if address < d0:
            err, direct = self._check_direct(address, data[:d0 - address])
            if err:
                return err, []
            changes += direct
        if address + len(data) > targets[-1][0] + 1:
            return P.ERR_DATA_RANGE, []
        runs: list[tuple[int, bytearray]] = []  # consecutive target addresses -> one write each
        for i, target in targets:
            if runs and runs[-1][0] + len(runs[-1][1]) == target:
                runs[-1][1].append(data[i - address])
            else:
                runs.append((target, bytearray([data[i - address]])))
        for target, chunk in runs:
            err, more = self._check_direct(target, bytes(chunk))
            if err:
                return err, []
            changes += more
        return 0, changes

    def _check_direct(self, address: int, data: bytes):
        err, changes = self.mem.check_write(address, data)
        if err:
            return err, []
        mode = next((v for i, v in changes if i.name == "Operating Mode"), self.mode)
        for item, value in changes:
            if item.name == "Goal Position" and mode == 3:
                lo, hi = self.mem.get("Min Position Limit"), self.mem.get("Max Position Limit")
                if not lo <= value <= hi:
                    return P.ERR_DATA_LIMIT, []
        return 0, changes

    def _write(self, address: int, data: bytes, now: float) -> int:
        err, changes = self._check(address, data)
        if err:
            return err
        old_mode, old_drive, was_on = self.mode, self.mem.get("Drive Mode"), self.torque_on
        for item, value in changes:
            self.mem.set(item.name, value)
        names = {item.name for item, _ in changes}
        if "Drive Mode" in names and (self.mem.get("Drive Mode") ^ old_drive) & 1:
            self._single_turn_reset()
        if "Operating Mode" in names and self.mode != old_mode:
            for name in _RESET_ON_MODE_CHANGE:
                if self.mem.has(name):
                    self.mem.set(name, self.table.item(name).default)
            if self.mode == 3:
                self._single_turn_reset()
            self.mem.set("Goal Position", int(round(self._present())))
        if "Torque Enable" in names:
            self._torque_written(was_on, now)
        elif "Goal Position" in names:
            if not self.torque_on and self.mem.get("Drive Mode") & 8 and not self.hardware_error():
                self.mem.bytes[64] = 1
                self._torque_written(False, now)
            elif self.torque_on and self.mode in _POSITION_MODES:
                self._start_move(now)
        if "Goal Velocity" in names:
            self._start_velocity(now)
        return 0

    def _start_velocity(self, now: float) -> None:
        self._v_origin, self._v_t0 = self._present(), now
        self._velocity_mode_v = self.mem.get("Goal Velocity") * self.velocity_unit

    def _torque_written(self, was_on: bool, now: float) -> None:
        on = self.torque_on
        if on and self.hardware_error():  # shutdown holds until reboot
            self.mem.bytes[64] = 0
            return
        if on and not was_on:
            if self.mode == 3:
                self._single_turn_reset()
            if self.mode in _POSITION_MODES:
                self._start_move(now)
            self._start_velocity(now)
        elif not on and was_on:
            self._torque_off()
