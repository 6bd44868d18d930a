"""The simulated doll: the simulator's bus (sim/dxlsim) seen through a doll description.

:class:`SimDoll` builds a :mod:`dxlsim` bus from a doll file, serves it on a
pty, and plays the user's hand in the doll's own terms: ``pose(joints)`` bends
every torque-off servo so the doll takes the given ZXY joint angles, and
``joints()`` reports the doll's pose. Both go through the simulator's own
reading of the doll file's chains (:mod:`dxlsim.doll`), not the host's
ServoMap and Ticks, so a test that compares what the host reads with
``joints()`` compares two implementations. Gravity loads
it: while it runs, every servo's load torque (what Present Current follows,
and what the Goal Current cap must cover) is the statics of the pose it
stands in (:mod:`dessin.doll.gravity`), recomputed whenever a servo has
moved, plus any extra load a test puts on a servo (``extra_load``). Used by
``dessin sim`` (its ``pose`` command and the ``pose`` field of ``state``),
``dessin demo`` and the tests.
"""

from __future__ import annotations

import threading

import numpy as np

from dessin.doll.description import Doll, load_doll
from dessin.doll.gravity import DollGravity
from dessin.errors import UserError
from dessin.doll.servo_angles import ServoMap


def _dxlsim():
    try:
        import dxlsim
    except ImportError:
        raise UserError("the simulator (sim/dxlsim) is not installed; run `make setup`") from None
    return dxlsim


GRAVITY_PERIOD_S = 0.04  # how often the loads follow the pose (a moving doll's servos travel < 4 degrees meanwhile)


class SimDoll:
    """``factory``: the servos and the board as shipped, off the bus until plugged
    (:meth:`dxlsim.Bus.plug`); otherwise as `dessin setup` and `dessin calibrate`
    leave them: the doll's IDs at its baud rate and every EEPROM setting setup
    writes (Return Delay Time 0, the drive modes, the calibrated Position Limits).
    Devices hear the host only at their own Baud Rate, as on a real bus."""

    def __init__(self, doll: Doll | None = None, *, link: str | None = None, seed: int = 0, byte_time: bool = False,
                 factory: bool = False, usb_latency_ms: float = 0.0):
        dxlsim = _dxlsim()
        self.doll = doll or load_doll()
        try:
            from dxlsim.doll import DollMechanics
            self.mechanics = DollMechanics.from_file(self.doll.path)
            configured = {"Baud Rate": dxlsim.baud_code(self.doll.baud_rate)}
            self.bus = dxlsim.Bus.from_doll(self.doll.path, seed=seed, factory=factory, eeprom=configured)
        except Exception as e:  # an unreadable doll file, a baud rate no servo has, the firmware library not building
            raise UserError(f"cannot start the simulated doll: {e}") from None
        self.slots = self.bus.doll_devices[:len(self.doll.servos)]  # the servo in each joint slot, bus order
        if not factory:
            self._set_up_eeprom()
        if self.doll.button_id is not None and len(self.bus.doll_devices) == len(self.doll.servos):
            raise UserError("the simulated button board (sim/dxlsim/button_board.py) is not available")
        self.server = dxlsim.PtyServer(self.bus, link=link, byte_time=byte_time, enforce_baud=True,
                                       usb_latency_s=usb_latency_ms / 1000.0)
        self.gravity = DollGravity(self.doll, ServoMap(self.doll))
        self.hand_zxy: dict[str, np.ndarray] = {}  # what the hand last set, per joint: the ZXY branch to report in
        self.extra_load: dict[int, float] = {}  # N m added to gravity on a servo (a finger, a test)
        self._stop = threading.Event()
        self._loads = threading.Thread(target=self._follow_pose, name="doll-gravity", daemon=True)

    def _set_up_eeprom(self) -> None:
        """Each servo's EEPROM as `dessin setup` leaves it on a physical doll (Return Delay Time,
        operating mode, drive mode, Homing Offset, the calibrated Position Limits): the very
        settings setup writes, so the host finds nothing to change and asks nothing."""
        from dessin.doll.servo_setup import devices

        for servo, dev in zip(self.slots, devices(self.doll)):  # the servos; the board comes last
            for name, value in dev.settings:
                servo.configure(name.replace("_", " ").title(), value)

    @property
    def port(self) -> str:
        return self.server.port

    def start(self) -> "SimDoll":
        from dxlsim.pty_transport import LinkError

        self.apply_loads()
        try:
            self.server.start()
        except LinkError as e:
            raise UserError(str(e)) from None
        self._loads.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._loads.is_alive():
            self._loads.join()
        self.server.close()

    def loads(self, ticks=None) -> np.ndarray:
        """(n,) N m each servo must hold now (gravity + extra), bus order."""
        ticks = self.present_ticks() if ticks is None else ticks
        torque = self.gravity.hold_torques(self.mechanics.servo_angles(ticks))
        return torque + np.array([self.extra_load.get(s.id, 0.0) for s in self.doll.servos])

    def apply_loads(self, ticks=None) -> None:
        for servo, nm in zip(self.slots, self.loads(ticks)):
            servo.set_load_torque(float(nm))

    def set_extra_load(self, servo_id: int, nm: float) -> None:
        if servo_id not in self.doll.ids:
            raise KeyError(f"no servo {servo_id} in the doll (IDs: {', '.join(map(str, self.doll.ids))})")
        self.extra_load[servo_id] = float(nm)
        self.apply_loads()

    def _follow_pose(self) -> None:
        last = None
        while not self._stop.wait(GRAVITY_PERIOD_S):
            ticks = self.present_ticks()
            if last is None or not np.array_equal(ticks, last):
                self.apply_loads(ticks)
                last = ticks

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    def servo(self, servo_id: int):
        return self.bus.servo(servo_id)

    def present_ticks(self) -> np.ndarray:
        with self.bus.lock:
            return np.array([servo.snapshot()["present"] for servo in self.slots], dtype=np.int64)

    def angles(self) -> np.ndarray:
        """(n,) each servo's joint-axis angle (rad) as the simulator reads the doll file."""
        return self.mechanics.servo_angles(self.present_ticks())

    def joints(self) -> np.ndarray:
        """(18, 3) ZXY radians of the doll as it stands (joints without servos: 0)."""
        out = np.zeros((self.doll.model.n_joints, 3))
        for joint, zxy in self.mechanics.joints_zxy(self.present_ticks(), self.hand_zxy).items():
            out[self.doll.model.joint_index(joint)] = zxy
        return out

    def pose(self, joints) -> dict:
        """The hand bends the doll to ``joints`` ((18, 3) ZXY rad): torque-off servos only.

        Returns ``{"posed": [ids], "held": [ids with torque on, left alone]}``.
        """
        joints = np.asarray(joints, dtype=float)
        wish = {j: joints[self.doll.model.joint_index(j)] for j in self.mechanics.chains}
        ticks = self.mechanics.hand_ticks(wish, self.present_ticks())
        self.hand_zxy = wish
        posed, held = [], []
        with self.bus.lock:
            for s, servo, t in zip(self.doll.servos, self.slots, ticks):
                if servo.torque_on:
                    held.append(s.id)
                    continue
                servo.set_present_ticks(int(t))
                posed.append(s.id)
        return {"posed": posed, "held": held}

    def joints_deg(self) -> dict[str, list[float]]:
        theta = np.rad2deg(self.joints())
        return {n: [round(float(v), 4) + 0.0 for v in theta[i]] for i, n in enumerate(self.doll.model.joint_names)}
