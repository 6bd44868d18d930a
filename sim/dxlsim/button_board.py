"""The simulated button board: the firmware's own C core, loaded with ctypes.

The board is a *raw* device on the simulated bus (see dxlsim.device): it gets
each complete instruction packet exactly as on the wire and answers with the
raw status bytes the firmware core emits, so the host's SDK talks to the same
code that runs on the ATmega328P (firmware/core/, firmware/host/virtual_board.c).

Time: every call takes the bus clock in seconds (``now_s``); the core's HAL
``millis()`` is ``int(now_s * 1000)`` (mod 2**32), so debounce and LED
patterns follow the simulated clock, not the wall clock.

The shared library is built on first use with the firmware's own Makefile
(``make -C FIRMWARE B=CACHE host-lib``) from the C sources in
``dxlsim/firmware``: in a checkout that is a symlink to the repository's
``firmware/`` (one copy of the C code), in an installed package the sources
shipped as package data. The build goes to
``$XDG_CACHE_HOME/dessin/buttonboard/<hash of the sources>/`` (default
``~/.cache``), never into the package, under a file lock so parallel test
processes do not race. Set ``DESSIN_BUTTONBOARD_LIB`` to use a prebuilt
library instead.

    board = ButtonBoard()                  # ID 100, blank EEPROM
    reply = board.feed(packet, now_s)      # b"" when the firmware stays silent
    board.press(); board.tick(t + 0.03)    # debounced after 20 ms of sim time
    board.press_count, board.button_state, board.led_mode, board.id
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import subprocess
from pathlib import Path

from dxlsim.device import Device

FIRMWARE = Path(__file__).parent / "firmware"
LIBRARY_NAME = "libbuttonboard.so"

ADDR_ID, ADDR_BAUD, ADDR_RETURN_DELAY = 7, 8, 9
ADDR_LED_MODE, ADDR_STATUS_RETURN_LEVEL, ADDR_DEBOUNCE_MS = 65, 68, 80
ADDR_PRESS_COUNT, ADDR_BUTTON_STATE = 132, 134
TABLE_SIZE = 136
EEPROM_SIZE = 64
_OUT_CAP = 4096


class FirmwareBuildError(RuntimeError):
    """The firmware's host library could not be built or loaded (one line: what to do)."""


def _sources() -> list[Path]:
    """What the host library is built from (the Makefile's CORE_SRC, VB_SRC and their headers)."""
    return sorted([*(FIRMWARE / "core").glob("*.[ch]"), *(FIRMWARE / "host").glob("*.[ch]"),
                   FIRMWARE / "Makefile"])


def build_folder() -> Path:
    """The cache folder for the library built from exactly these sources."""
    digest = hashlib.sha256()
    for src in _sources():
        digest.update(src.name.encode() + b"\0" + src.read_bytes())
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "dessin" / "buttonboard" / digest.hexdigest()[:16]


def library_path() -> Path:
    """Path of libbuttonboard.so, building it first when missing."""
    override = os.environ.get("DESSIN_BUTTONBOARD_LIB")
    if override:
        return Path(override)
    if not (FIRMWARE / "Makefile").exists():
        raise FirmwareBuildError(f"firmware sources not found at {FIRMWARE}; "
                                 "set DESSIN_BUTTONBOARD_LIB to a built libbuttonboard.so")
    folder = build_folder()
    library = folder / "host" / LIBRARY_NAME
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise FirmwareBuildError(f"cannot create {folder} ({e.strerror or e}); set XDG_CACHE_HOME "
                                 "to a writable folder or DESSIN_BUTTONBOARD_LIB to a built library") from None
    command = ["make", "-s", "-C", str(FIRMWARE), f"B={folder}", "host-lib"]
    with open(folder / ".build.lock", "w") as lock:  # also while checking: the linker writes in place
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not library.exists():
            try:
                run = subprocess.run(command, capture_output=True, text=True)
            except FileNotFoundError as e:
                raise FirmwareBuildError("make not found: install make and gcc "
                                         "(scripts/setup-system)") from e
            if run.returncode != 0:
                last = (run.stderr or run.stdout).strip().splitlines()[-1:] or ["?"]
                raise FirmwareBuildError(f"building {library} failed: {last[0]} "
                                         f"(run {' '.join(command)} to see why)")
    return library


_lib = None


def load_library() -> ctypes.CDLL:
    """The core as a ctypes library with its prototypes declared (loaded once)."""
    global _lib
    if _lib is not None:
        return _lib
    lib = ctypes.CDLL(str(library_path()))
    vp, u8, u16, u32, sz = ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_size_t
    buf = ctypes.c_char_p
    protos = {
        "vb_new": (vp, [buf, sz, u32]),
        "vb_free": (None, [vp]),
        "vb_power_cycle": (None, [vp, u32]),
        "vb_tick": (None, [vp, u32]),
        "vb_set_button": (None, [vp, u8]),
        "vb_feed": (u16, [vp, buf, sz, u32]),
        "vb_take_output": (u16, [vp, ctypes.c_void_p, sz]),
        "vb_parser_reset": (None, [vp]),
        "vb_table_byte": (u8, [vp, u16]),
        "vb_led": (u8, [vp]),
        "vb_baud": (u8, [vp]),
        "vb_last_delay_us": (u32, [vp]),
        "vb_last_wait_id": (u8, [vp]),
        "vb_eeprom_copy": (sz, [vp, ctypes.c_void_p, sz]),
        "vb_encode": (u16, [ctypes.c_void_p, u16, u8, u8, buf, u16, buf, u16]),
        "vb_decode": (ctypes.c_int, [buf, sz, ctypes.POINTER(u8), ctypes.c_void_p, sz]),
        "dxl_crc16": (u16, [u16, buf, u16]),
    }
    for name, (res, args) in protos.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    _lib = lib
    return lib


def _ms(now_s: float) -> int:
    return int(now_s * 1000.0) & 0xFFFFFFFF


def encode(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A packet encoded by the firmware's C codec (for tests and vectors)."""
    lib = load_library()
    out = ctypes.create_string_buffer(len(params) * 2 + 16)
    n = lib.vb_encode(out, len(out), dxl_id, instruction, None, 0, bytes(params), len(params))
    return out.raw[:n]


def decode(raw: bytes) -> tuple[int, int, bytes] | None:
    """(id, instruction, unstuffed params) of the first valid packet, by the C parser; None if none."""
    lib = load_library()
    body = ctypes.create_string_buffer(len(raw) + 1)
    dxl_id = ctypes.c_uint8()
    n = lib.vb_decode(bytes(raw), len(raw), ctypes.byref(dxl_id), body, len(body))
    if n < 0:
        return None
    return dxl_id.value, body.raw[0], body.raw[1:n]


class ButtonBoard(Device):
    """One button board running the firmware core (a raw device for dxlsim's bus).

    ``dxl_id``: written through the firmware (as a host would) when it differs
    from the EEPROM's; ``eeprom``: the board's persistent bytes (default blank,
    as from the factory); ``now_s``: the bus clock at power-up.
    """

    model = "button-board"

    def __init__(self, dxl_id: int | None = None, *, eeprom: bytes | None = None, now_s: float = 0.0):
        self._lib = load_library()
        ee = bytes(eeprom or b"")
        self._vb = self._lib.vb_new(ee if ee else None, len(ee), _ms(now_s))
        if not self._vb:
            raise MemoryError("button board: out of memory")
        self._now_s = now_s
        self._out = ctypes.create_string_buffer(_OUT_CAP)
        if dxl_id is not None and dxl_id != self.id:
            self.set_id(dxl_id)

    def __del__(self):
        vb, self._vb = getattr(self, "_vb", None), None
        if vb:
            self._lib.vb_free(vb)

    # ------------------------------------------------------------ raw device
    def feed(self, packet: bytes, now_s: float) -> bytes:
        """One complete instruction packet as on the wire -> the status bytes sent (b"" for none)."""
        self._now_s = now_s
        self._lib.vb_parser_reset(self._vb)
        self._lib.vb_feed(self._vb, bytes(packet), len(packet), _ms(now_s))
        n = self._lib.vb_take_output(self._vb, self._out, _OUT_CAP)
        return self._out.raw[:n]

    def tick(self, now_s: float) -> None:
        """Time passes: debounce and LED pattern advance to ``now_s``."""
        self._now_s = now_s
        self._lib.vb_tick(self._vb, _ms(now_s))

    def press(self, now_s: float | None = None) -> None:
        """Close the button contact (raw level; counts once held for the debounce time)."""
        self._set_button(1, now_s)

    def release(self, now_s: float | None = None) -> None:
        self._set_button(0, now_s)

    def _set_button(self, level: int, now_s: float | None) -> None:
        now = self._now_s if now_s is None else now_s
        # The old level lasted until now: let the debounce see that (the bus may
        # tick sparsely), then sample the new level so its edge is timed from now.
        self.tick(now)
        self._lib.vb_set_button(self._vb, level)
        self.tick(now)

    def power_cycle(self, now_s: float | None = None) -> None:
        """Power off and on: RAM items back to defaults, EEPROM kept."""
        if now_s is not None:
            self._now_s = now_s
        self._lib.vb_power_cycle(self._vb, _ms(self._now_s))

    def set_id(self, dxl_id: int) -> None:
        """Change the ID through a Write instruction (persisted in EEPROM, as on the board)."""
        if not 0 <= dxl_id <= 252:
            raise ValueError(f"button board ID {dxl_id} is outside 0..252")
        old = self.id
        pkt = encode(old, 0x03, bytes([ADDR_ID, 0, dxl_id]))
        self.feed(pkt, self._now_s)
        if self.id != dxl_id:
            raise RuntimeError(f"button board refused ID {dxl_id}")

    # ------------------------------------------------------------ state
    def read_table(self, addr: int, n: int = 1) -> bytes:
        """Control table bytes as the firmware holds them (no bus traffic)."""
        return bytes(self._lib.vb_table_byte(self._vb, a) for a in range(addr, addr + n))

    def _u8(self, addr: int) -> int:
        return self._lib.vb_table_byte(self._vb, addr)

    @property
    def model_number(self) -> int:
        """What the firmware answers (board.h; tests/firmware checks it against the servo models' table)."""
        return int.from_bytes(self.read_table(0, 2), "little")

    @property
    def id(self) -> int:
        return self._u8(ADDR_ID)

    @property
    def led_mode(self) -> int:
        """0 off, 1 idle, 2 busy, 3 done, 4 error."""
        return self._u8(ADDR_LED_MODE)

    @property
    def led_on(self) -> bool:
        """Whether the LED is lit right now (the mode's pattern at the last tick)."""
        return bool(self._lib.vb_led(self._vb))

    @property
    def press_count(self) -> int:
        return self._u8(ADDR_PRESS_COUNT) | (self._u8(ADDR_PRESS_COUNT + 1) << 8)

    @property
    def button_state(self) -> int:
        """1 while the debounced button is held."""
        return self._u8(ADDR_BUTTON_STATE)

    @property
    def return_delay_s(self) -> float:
        """Return Delay Time (item 9, units of 2 us) in seconds."""
        return self._u8(ADDR_RETURN_DELAY) * 2e-6

    @property
    def reply_delay_s(self) -> float:
        """Delay of the last reply: return delay, plus the ID slot for a broadcast ping."""
        return self._lib.vb_last_delay_us(self._vb) * 1e-6

    @property
    def reply_after_id(self) -> int | None:
        """For the last sync/bulk read reply: the ID whose status it followed (None: first)."""
        w = self._lib.vb_last_wait_id(self._vb)
        return None if w == 0xFF else w

    @property
    def baud_code(self) -> int:
        """Baud Rate code the UART runs at now (changes after the reply to a write)."""
        return self._lib.vb_baud(self._vb)

    @property
    def eeprom(self) -> bytes:
        """The board's EEPROM (pass it to a new ButtonBoard to keep ID, baud, return delay)."""
        out = ctypes.create_string_buffer(EEPROM_SIZE)
        n = self._lib.vb_eeprom_copy(self._vb, out, EEPROM_SIZE)
        return out.raw[:n]
