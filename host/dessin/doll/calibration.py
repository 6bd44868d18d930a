"""Calibrating a doll: zero ticks, directions, ranges; and checking a doll against its file.

The procedure (``dessin calibrate``), all with torque off:
1. zero: the user holds the doll in the zero pose (docs/DESIGN.md: standing, arms
   at the sides, palms to the thighs); each servo's Present Position, reduced
   to a single turn, becomes ``zero_ticks``. Reduced because Present Position
   counts whole turns while torque is off and falls back to one turn at
   power-up, reboot, or torque-on in position mode (docs/REFERENCE.md): a turn count
   captured now would be wrong after the next restart. ticks.py reduces
   every reading the same way.
2. directions: for each joint the user makes one named motion ("bend the
   left elbow"); a servo whose reading moved the other way gets
   ``direction = -1``. Servos the motion does not turn keep their direction.
3. range: the user sweeps every joint through its range while a live table
   shows each servo's angle, minimum and maximum; these become
   ``limits_deg``, and Min/Max Position Limit (EEPROM, used in position
   mode) are written with ``margin_deg`` outside them so the servo's own
   limit never clips a goal the host allows.
The new file is written atomically (temporary file, rename); the previous
file is kept beside it as FILE.bak.

Every step talks to the user only through callbacks (``prompt``, ``show``,
``done``), so the tests drive the same code with a simulated hand.
"""

from __future__ import annotations

import functools
import math
import shutil
import time
import tomllib
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import resources
from pathlib import Path

import numpy as np

from dessin import atomic
from dessin.doll.bus import item
from dessin.doll.description import Doll, FORMAT, TICKS_PER_TURN
from dessin.doll.link import DollLink
from dessin.doll.ticks import RAD_PER_TICK, Ticks

MARGIN_DEG = 5.0
MOVED_DEG = 5.0  # a servo moved in the direction step when it turned this much
SWEEP_POLL_S = 0.05


@functools.cache
def motions() -> dict:
    """The named motion per joint used by the direction check (data/motions.toml)."""
    text = resources.files("dessin").joinpath("data/motions.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)["motion"]


@dataclass
class Calibration:
    zero_ticks: np.ndarray  # (n,) single turn
    direction: np.ndarray  # (n,) +-1
    limits_deg: np.ndarray  # (n, 2)


def _angles(ticks, zero, direction) -> np.ndarray:
    """Servo angles relative to the zero capture, within (-180, 180] degrees."""
    a = direction * (np.asarray(ticks, dtype=float) - zero) * RAD_PER_TICK
    return np.rad2deg((a + np.pi) % (2 * np.pi) - np.pi)


def capture_zero(link: DollLink, prompt) -> np.ndarray:
    prompt("hold the doll in the zero pose (standing, arms at the sides, palms to the thighs), then confirm")
    return link.read().ticks % TICKS_PER_TURN


def check_directions(link: DollLink, zero, prompt) -> np.ndarray:
    """+-1 per servo from named motions (data/motions.toml); untouched servos keep theirs."""
    doll = link.doll
    direction = np.array([s.direction for s in doll.servos], dtype=float)
    for joint, idx in doll.chains.items():
        for spec in motions().get(joint, []):
            axes = [i for i in idx if doll.servos[i].axis in spec]
            if not axes:
                continue
            before = link.read().ticks
            prompt(f"{spec['ask']}, hold it there, then confirm")
            after = link.read().ticks
            prompt(f"let {joint} go back to the zero pose, then confirm")
            for i in axes:
                moved = _angles(after[i], before[i], 1.0)
                if abs(moved) >= MOVED_DEG:
                    direction[i] = 1.0 if np.sign(moved) == np.sign(spec[doll.servos[i].axis]) else -1.0
    return direction


def sweep_ranges(link: DollLink, zero, direction, show, done) -> np.ndarray:
    """Min/max angle of every servo while the user sweeps; ``show(lines)`` gets the live table."""
    doll = link.doll
    lo = np.full(len(doll.servos), np.inf)
    hi = np.full(len(doll.servos), -np.inf)
    while True:
        now = _angles(link.read().ticks, zero, direction)
        lo, hi = np.minimum(lo, now), np.maximum(hi, now)
        show(live_table(doll, now, lo, hi))
        if done():
            return np.stack([lo, hi], -1)
        time.sleep(SWEEP_POLL_S)


def live_table(doll: Doll, now, lo, hi) -> list[str]:
    lines = [f"{'servo':<26} {'now':>7} {'min':>7} {'max':>7}"]
    for s, a, l, h in zip(doll.servos, now, lo, hi):
        lines.append(f"{s.label:<26} {a:7.1f} {l:7.1f} {h:7.1f}")
    return lines


def position_limits(zero, direction, limits_deg, margin_deg: float = MARGIN_DEG):
    """Single-turn Min/Max Position Limit ticks per servo, or None where the range wraps past 0/4095."""
    out = []
    for z, d, (lo, hi) in zip(zero, direction, limits_deg):
        ends = sorted(z + d * np.deg2rad([lo - margin_deg, hi + margin_deg]) / RAD_PER_TICK)
        a, b = int(math.floor(ends[0])), int(math.ceil(ends[1]))
        out.append((a, b) if 0 <= a and b <= TICKS_PER_TURN - 1 else None)
    return out


def file_margin(doll: Doll) -> float:
    """Degrees between a doll file's limits and its servos' EEPROM Position Limits (its ``[calibration]``)."""
    return float(doll.raw.get("calibration", {}).get("margin_deg", MARGIN_DEG))


def file_position_limits(doll: Doll, margin_deg: float | None = None):
    """The Min/Max Position Limit ticks a doll file implies per servo (None: the range wraps)."""
    ticks = Ticks(doll)
    margin = file_margin(doll) if margin_deg is None else margin_deg
    return position_limits(ticks.zero, ticks.direction, np.rad2deg(ticks.limits), margin)


def write_position_limits(link: DollLink, cal: Calibration, margin_deg: float = MARGIN_DEG) -> list[str]:
    """EEPROM Min/Max Position Limit (torque off); returns the servos whose range wraps (left alone)."""
    link.torque(False)
    skipped = []
    mins, maxs = {}, {}
    for s, lim in zip(link.doll.servos, position_limits(cal.zero_ticks, cal.direction, cal.limits_deg, margin_deg)):
        if lim is None:
            skipped.append(s.label)
            continue
        mins[s.id], maxs[s.id] = lim
    link._group("min_position_limit", mins)
    link._group("max_position_limit", maxs)
    return skipped


def calibrate(link: DollLink, prompt, show, done) -> Calibration:
    zero = capture_zero(link, prompt)
    direction = check_directions(link, zero, prompt)
    prompt("now move every joint slowly through its whole range; confirm when done")
    limits = sweep_ranges(link, zero, direction, show, done)
    return Calibration(zero.astype(int), direction.astype(int), np.round(limits, 1))


# ---------------------------------------------------------------- the file


def render(doll: Doll, cal: Calibration, margin_deg: float = MARGIN_DEG) -> str:
    """The doll file with the new calibration (TOML text)."""
    raw = doll.raw
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    out = [
        f"# {doll.name}: doll description, calibrated by `dessin calibrate` on {stamp}.",
        "# Format: see dessin/data/dolls/reference.toml (the previous file is kept as .bak).",
        "",
        f'format = "{FORMAT}"',
        f"name = {_toml(doll.name)}",
    ]
    for key, value in raw.items():
        if key not in ("format", "name", "servo", "button", "motion", "calibration") and not isinstance(value, dict):
            out.append(f"{key} = {_toml(value)}")
    out += ["", "[calibration]", f'date = "{stamp}"', f"margin_deg = {margin_deg:g}", "", "[motion]"]
    out += [f"{k} = {_toml(v)}" for k, v in doll.motion.items()]
    if doll.button_id is not None:
        out += ["", "[button]", f"id = {doll.button_id}"]
    for s, z, d, (lo, hi) in zip(doll.servos, cal.zero_ticks, cal.direction, cal.limits_deg):
        out += [
            "", "[[servo]]", f"id = {s.id}", f'model = "{s.model}"', f'joint = "{s.joint}"', f'axis = "{s.axis}"',
            f"order = {s.order}", f"direction = {int(d)}", f"zero_ticks = {int(z)}", f"limits_deg = [{lo:g}, {hi:g}]",
        ]
    return "\n".join(out) + "\n"


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return f"{v:g}" if isinstance(v, float) else str(v)
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def save(path: Path, text: str) -> Path | None:
    """Atomic replace, the previous file kept as PATH.bak; returns the backup's path."""
    path = Path(path)
    backup = None
    if path.exists():
        backup = path.with_name(path.name + ".bak")
        shutil.copy2(path, backup)
    atomic.write_text(path, text)
    return backup


# ---------------------------------------------------------------- checking


def check(link: DollLink, margin_deg: float | None = None) -> list[str]:
    """Differences between the doll and its file: one line each (empty: all agree)."""
    doll = link.doll
    problems = []
    reading = link.read()
    deg = np.rad2deg(reading.angles)
    for s, a in zip(doll.servos, deg):
        lo, hi = np.rad2deg(s.limits)
        if not lo - 1.0 <= a <= hi + 1.0:
            problems.append(f"{s.label}: at {a:.1f} deg, outside its limits [{lo:g}, {hi:g}] (zero or direction wrong?)")
    limits = file_position_limits(doll, margin_deg)
    for name, k in (("min_position_limit", 0), ("max_position_limit", 1)):
        by_item = {}
        for s in doll.servos:
            by_item.setdefault(item(s.model, name), []).append(s.id)
        for (address, size), ids in by_item.items():
            values, _ = link.bus.read_values(address, size, ids)
            for s, lim in zip(doll.servos, limits):
                if lim is not None and s.id in values and abs(values[s.id] - lim[k]) > 2:
                    problems.append(f"{s.label}: {name.replace('_', ' ')} is {values[s.id]}, the file implies {lim[k]}")
    for name, want in (("homing_offset", 0),):
        by_item = {}
        for s in doll.servos:
            by_item.setdefault(item(s.model, name), []).append(s.id)
        for (address, size), ids in by_item.items():
            values, _ = link.bus.read_values(address, size, ids, signed=True)
            for i, v in values.items():
                if v != want:
                    problems.append(f"{doll.label(i)}: Homing Offset is {v}; the calibration assumes {want} (recalibrate)")
    return problems
