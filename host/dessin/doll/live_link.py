"""The doll as a live pose source with a way back: what the window (and any live client) links to.

``connect(port, doll)`` (``dessin view --port P --doll F``) and
``connect_sim(doll)`` (``dessin view --sim``: the built-in simulated doll)
return a :class:`LiveLink`:
- ``read_pose()``: the latest pose, never waiting for the bus: a reader
  thread reads the doll about 50 times a second (one Sync Read) and places
  it in the detected scene (model.scene);
- ``send(pose)``: moves the doll to ``pose`` with safe motion
  (motion.py) on a worker thread, nearest the present servo angles; the
  doll then holds it. A fault turns torque off and is kept in ``error``;
- ``close()``: torque off, the port closed (and the simulator stopped).
"""

from __future__ import annotations

import sys
import threading
import time

from dessin.model import scene as doll_scene
from dessin.doll.bus import DollFault, open_doll_bus
from dessin.doll.description import load_doll
from dessin.doll.link import DollLink
from dessin.doll.drive_settings import configure
from dessin.doll.motion import move
from dessin.model.pose import Pose
from dessin.stopping import uninterrupted

READ_PERIOD_S = 0.02


class LiveLink:
    def __init__(self, bus, doll, sim=None, confirm_eeprom=None):
        self.bus, self.doll, self.sim = bus, doll, sim
        self.link = DollLink(bus, doll)
        self.scene = doll_scene.resolve(None)
        self.lock = threading.Lock()  # one transaction at a time on the bus
        self.error: str | None = None
        self.moving = False
        with self.lock:
            self.link.torque(False)
            configure(self.link, confirm_eeprom)
            self._latest = self._read()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name="doll-reader", daemon=True)
        self._reader.start()

    def _read(self) -> Pose:
        reading = self.link.read()
        return doll_scene.place(self.link.joints(reading.angles), self.scene, self.doll.model, name="the doll")

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                with self.lock:
                    self._latest = self._read()
            except DollFault as e:
                self._fail(e)
            self._stop.wait(READ_PERIOD_S)

    def _fail(self, e: Exception) -> None:
        self.error = str(e)
        print(f"dessin: doll: {e}; torque is off", file=sys.stderr, flush=True)
        self.link.torque_off_best_effort()

    def read_pose(self) -> Pose:
        return self._latest

    def send(self, pose: Pose) -> None:
        if self.moving:
            return
        self.moving = True
        threading.Thread(target=self._move, args=(pose,), name="doll-move", daemon=True).start()

    def _move(self, pose: Pose) -> None:
        try:
            with self.lock:
                present = self.link.read().angles
                target = self.link.map.servos_from_joints(pose.joints, reference=present)
                result = move(self.link, target, stop=self._stop.is_set)
            if not result.ok and not self._stop.is_set():  # closing cut the watch short: no fault
                raise DollFault("did not arrive (blocked?): " + "; ".join(result.not_arrived))
        except DollFault as e:
            self._fail(e)
        finally:
            self.moving = False

    def wait_idle(self, timeout: float = 30.0) -> bool:
        end = time.monotonic() + timeout
        while self.moving and time.monotonic() < end:
            time.sleep(0.01)
        return not self.moving

    def close(self) -> None:
        """Torque off and the port closed; a Ctrl-C during it only hurries it (dessin.stopping)."""
        with uninterrupted():
            self._stop.set()  # a move under way ends its watch at the next reading
            self._reader.join(timeout=2)
            self.wait_idle(10)
            with self.lock:
                self.link.torque_off_best_effort()
            self.bus.close()
            if self.sim is not None:
                self.sim.close()


def connect(port: str, doll: str | None, confirm_eeprom=None) -> LiveLink:
    """``confirm_eeprom``: drive_settings.configure's (None: EEPROM that differs is an error)."""
    d = load_doll(doll)
    bus = open_doll_bus(port, d)
    try:
        return LiveLink(bus, d, confirm_eeprom=confirm_eeprom)
    except BaseException:
        bus.close()
        raise


def connect_sim(doll: str | None) -> LiveLink:
    from dessin.doll.simulated import SimDoll

    d = load_doll(doll)
    sim = SimDoll(d).start()
    try:
        return LiveLink(open_doll_bus(sim.port, d), d, sim)
    except BaseException:
        sim.close()
        raise
