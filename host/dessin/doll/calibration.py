"""Calibrating a doll: zero ticks, directions, ranges; and checking a doll against its file.

The procedure (``dessin calibrate``), all with torque off. Each step checks
that the user did what it asked (thresholds: data/calibration.toml) and asks
again, at most ``attempts`` times, before the run stops with
:class:`Aborted`, having written nothing:
1. zero: the user holds the doll in the zero pose (docs/DESIGN.md: standing, arms
   at the sides, palms to the thighs); the readings must be steady (held
   still) and plausible (near the zero the file has); each servo's Present
   Position, reduced to a single turn, becomes ``zero_ticks``. Reduced
   because Present Position counts whole turns while torque is off and falls
   back to one turn at power-up, reboot, or torque-on in position mode
   (docs/REFERENCE.md): a turn count captured now would be wrong after the next
   restart. ticks.py reduces every reading the same way.
2. directions: for each joint the user makes named motions ("bend the left
   elbow"); the named servo must turn by a clear margin, and no other servo
   much; one that turned the other way gets ``direction = -1``.
3. range: the user sweeps every joint through its range while a live table
   shows each servo's angle, minimum and maximum; a servo that swept at
   least the minimum span gets these as ``limits_deg``, the others keep
   their old limits and are named to be redone.
Only then, after the user saw the table of new limits and confirmed (and
confirmed again any range more than ``beyond_body_deg`` past the body model's
range of motion for its joint axis: a sweep that bent a knee backwards), is the
calibration committed (:func:`commit`): a journal FILE.journal, then the file
(atomically, the previous file kept as FILE.bak, written atomically too, its
comments and unknown tables kept), then Min/Max Position Limit (EEPROM, used
in position mode) with ``margin_deg`` outside the limits (so the servo's own
limit never clips a goal the host allows), then the journal removed. A kill
at any moment leaves the servos agreeing with the file, or :func:`check`
naming each servo whose EEPROM is behind the file and the interrupted commit.

Every step talks to the user only through callbacks (``prompt``, ``show``,
``done``, ``tell``), so the tests drive the same code with a simulated hand.
"""

from __future__ import annotations

import functools
import math
import os
import time
import tomllib
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import resources
from pathlib import Path

import numpy as np

from dessin import atomic
from dessin.doll.bus import item
from dessin.doll.description import Doll
from dessin.doll.link import DollLink
from dessin.doll.ticks import Ticks
from dessin.model.body import AXES

MARGIN_DEG = 5.0
SWEEP_POLL_S = 0.05
SWEEP_REQUEST = "now move every joint slowly through its whole range; confirm when done"


class Aborted(Exception):
    """The run stopped before it passed: nothing was written, the old calibration stands."""


@functools.cache
def motions() -> dict:
    """The named motion per joint used by the direction check (data/motions.toml)."""
    return _data("motions.toml")["motion"]


@functools.cache
def rules() -> dict:
    """What each step accepts (data/calibration.toml)."""
    return _data("calibration.toml")


def _data(name: str) -> dict:
    return tomllib.loads(resources.files("dessin").joinpath(f"data/{name}").read_text(encoding="utf-8"))


@dataclass
class Calibration:
    zero_ticks: np.ndarray  # (n,) single turn
    direction: np.ndarray  # (n,) +-1
    limits_deg: np.ndarray  # (n, 2): the swept range, or the old limits where ``swept`` is False
    swept: np.ndarray  # (n,) bool: the servo swept at least the minimum span

    def redo(self, doll: Doll) -> list[str]:
        """The joints to sweep again (a servo of theirs did not sweep far enough)."""
        return list(dict.fromkeys(s.joint for s, ok in zip(doll.servos, self.swept) if not ok))


def _angles(ticks, zero, direction, per_turn) -> np.ndarray:
    """Servo angles relative to the zero capture, within (-180, 180] degrees."""
    a = direction * (np.asarray(ticks, dtype=float) - zero) * 2 * np.pi / per_turn
    return np.rad2deg((a + np.pi) % (2 * np.pi) - np.pi)


def _attempts(step, tell):
    """Run ``step()`` until it returns a result (not a list of complaints), at most ``attempts`` times."""
    for _ in range(int(rules()["attempts"])):
        result = step()
        if not isinstance(result, list):
            return result
        for line in result:
            tell(line)
    raise Aborted(result[0] if result else "the step did not pass")


def capture_zero(link: DollLink, prompt, tell=print) -> np.ndarray:
    r = rules()["zero"]
    doll = link.doll
    file_zero = np.array([s.zero_ticks for s in doll.servos])

    def step():
        prompt("hold the doll in the zero pose (standing, arms at the sides, palms to the thighs), then confirm")
        samples = []
        for k in range(int(r["samples"])):
            if k:
                time.sleep(float(r["interval_s"]))
            samples.append(link.read().ticks)
        samples = np.array(samples)
        spread = np.ptp(samples, axis=0)
        zero = samples[-1] % link.ticks.per_turn
        off = np.abs(_angles(zero, file_zero, 1.0, link.ticks.per_turn))
        problems = [f"{s.label} moved {d} ticks while it should be held still: hold the doll still and confirm again"
                    for s, d in zip(doll.servos, spread) if d > r["steady_ticks"]]
        problems += [f"{s.label} reads {a:.0f} deg from the zero in {doll.path.name if doll.path else 'the file'}: "
                     f"is the doll in the zero pose? (a horn a quarter turn off must be remounted)"
                     for s, a in zip(doll.servos, off) if a > r["plausible_deg"]]
        return problems or zero

    return _attempts(step, tell)


def check_directions(link: DollLink, zero, prompt, tell=print) -> np.ndarray:
    """+-1 per servo from named motions (data/motions.toml); each named servo must turn clearly, alone."""
    doll = link.doll
    r = rules()["directions"]
    direction = np.array([s.direction for s in doll.servos], dtype=float)
    for joint, idx in doll.chains.items():
        for spec in motions().get(joint, []):
            named = [i for i in idx if doll.servos[i].axis in spec]
            if not named:
                continue

            def step():
                before = link.read().ticks
                prompt(f"{spec['ask']}, hold it there, then confirm")
                after = link.read().ticks
                prompt(f"let {joint} go back to the zero pose, then confirm")
                moved = _angles(after, before, 1.0, link.ticks.per_turn)
                problems = [f"{doll.servos[i].label} turned {abs(moved[i]):.1f} deg, at least {r['clear_deg']:g} needed: "
                            f"{spec['ask']} further" for i in named if abs(moved[i]) < r["clear_deg"]]
                problems += [f"{s.label} turned too ({abs(m):.1f} deg): {spec['ask']}, and move nothing else"
                             for k, (s, m) in enumerate(zip(doll.servos, moved))
                             if k not in named and abs(m) >= r["others_max_deg"]]
                return problems or moved

            moved = _attempts(step, tell)
            for i in named:
                direction[i] = 1.0 if np.sign(moved[i]) == np.sign(spec[doll.servos[i].axis]) else -1.0
    return direction


def min_spans(doll: Doll) -> np.ndarray:
    """(n,) degrees each servo's sweep must cover: the rule's span, or half the old one if smaller."""
    old = np.rad2deg(np.ptp(doll.limits, axis=1))
    return np.minimum(float(rules()["ranges"]["min_span_deg"]), old / 2)


def sweep_ranges(link: DollLink, zero, direction, show, done) -> np.ndarray:
    """Min/max angle of every servo while the user sweeps; ``show(lines)`` gets the live table."""
    doll = link.doll
    lo = np.full(len(doll.servos), np.inf)
    hi = np.full(len(doll.servos), -np.inf)
    need = min_spans(doll)
    while True:
        now = _angles(link.read().ticks, zero, direction, link.ticks.per_turn)
        lo, hi = np.minimum(lo, now), np.maximum(hi, now)
        show(live_table(doll, now, lo, hi, need))
        if done():
            return np.stack([lo, hi], -1)
        time.sleep(SWEEP_POLL_S)


def live_table(doll: Doll, now, lo, hi, need=None) -> list[str]:
    lines = [f"{'servo':<26} {'now':>7} {'min':>7} {'max':>7}"]
    for k, (s, a, l, h) in enumerate(zip(doll.servos, now, lo, hi)):
        todo = "" if need is None or h - l >= need[k] else f"  sweep {need[k]:.0f}+ deg"
        lines.append(f"{s.label:<26} {a:7.1f} {l:7.1f} {h:7.1f}{todo}")
    return lines


def limits_table(doll: Doll, cal: Calibration) -> list[str]:
    """What the run would write, old next to new: what the user confirms."""
    lines = [f"{'servo':<26} {'zero':>5} {'dir':>4}   {'old limits':>16}   {'new limits':>16}"]
    for s, z, d, (lo, hi), ok in zip(doll.servos, cal.zero_ticks, cal.direction, cal.limits_deg, cal.swept):
        old = "[{:g}, {:g}]".format(*np.round(np.rad2deg(s.limits), 1))
        new = f"[{lo:g}, {hi:g}]" if ok else "kept: redo it"
        lines.append(f"{s.label:<26} {int(z):5d} {int(d):+4d}   {old:>16}   {new:>16}")
    return lines


def position_limits(zero, direction, limits_deg, per_turn, margin_deg: float = MARGIN_DEG):
    """Single-turn Min/Max Position Limit ticks per servo, or None where the range wraps past
    0 / ``per_turn`` - 1 (each servo's ticks per turn)."""
    out = []
    for z, d, (lo, hi), turn in zip(zero, direction, limits_deg, per_turn):
        ends = sorted(z + d * np.deg2rad([lo - margin_deg, hi + margin_deg]) * turn / (2 * np.pi))
        a, b = int(math.floor(ends[0])), int(math.ceil(ends[1]))
        out.append((a, b) if 0 <= a and b <= turn - 1 else None)
    return out


def file_margin(doll: Doll) -> float:
    """Degrees between a doll file's limits and its servos' EEPROM Position Limits (its ``[calibration]``)."""
    return float(doll.raw.get("calibration", {}).get("margin_deg", MARGIN_DEG))


def file_position_limits(doll: Doll, margin_deg: float | None = None):
    """The Min/Max Position Limit ticks a doll file implies per servo (None: the range wraps)."""
    ticks = Ticks(doll)
    margin = file_margin(doll) if margin_deg is None else margin_deg
    return position_limits(ticks.zero, ticks.direction, np.rad2deg(ticks.limits), ticks.per_turn, margin)


def write_position_limits(link: DollLink, cal: Calibration, margin_deg: float = MARGIN_DEG) -> list[str]:
    """EEPROM Min/Max Position Limit (torque off), one verified Sync Write each; returns the
    servos whose range wraps (left alone)."""
    link.torque(False)
    skipped = []
    mins, maxs = {}, {}
    for s, lim in zip(link.doll.servos, position_limits(cal.zero_ticks, cal.direction, cal.limits_deg,
                                                                link.ticks.per_turn, margin_deg)):
        if lim is None:
            skipped.append(s.label)
            continue
        mins[s.id], maxs[s.id] = lim
    link.write_item("min_position_limit", mins)
    link.write_item("max_position_limit", maxs)
    return skipped


def calibrate(link: DollLink, prompt, show, done, tell=print, ask_sweep=None) -> Calibration:
    """The three checked steps; raises :class:`Aborted` (nothing written) when one does not pass.
    ``ask_sweep(request)`` shows the range step's request without waiting (default ``tell``):
    the table and the recording start with it, and ``done()`` ends them."""
    zero = capture_zero(link, prompt, tell)
    direction = check_directions(link, zero, prompt, tell)
    (ask_sweep or tell)(SWEEP_REQUEST)
    swept = np.round(sweep_ranges(link, zero, direction, show, done), 1)
    ok = swept[:, 1] - swept[:, 0] >= min_spans(link.doll) - 1e-9
    if not ok.any():
        raise Aborted("no joint was moved through its range")
    old = np.round(np.rad2deg(link.doll.limits), 1)
    limits = np.where(ok[:, None], swept, old)
    return Calibration(zero.astype(int), direction.astype(int), limits, ok)


def beyond_body(doll: Doll, cal: Calibration) -> list[str]:
    """One line per swept servo whose new range goes more than the rule's degrees past the body
    model's range of motion for its joint axis (a knee swept backwards, a reversed servo)."""
    allowed = float(rules()["ranges"]["beyond_body_deg"])
    model = doll.model
    out = []
    for s, (lo, hi), ok in zip(doll.servos, cal.limits_deg, cal.swept):
        rlo, rhi = np.round(np.rad2deg(model.joint_range[model.joint_index(s.joint), AXES.index(s.axis)]), 1)
        past = max(rlo - lo, hi - rhi)
        if ok and past > allowed:
            out.append(f"{s.label}: [{lo:g}, {hi:g}] goes {past:.0f} deg past the body's range of motion "
                       f"[{rlo:g}, {rhi:g}] for {s.joint} {s.axis.upper()}")
    return out


# ---------------------------------------------------------------- the file


def render(doll: Doll, cal: Calibration, margin_deg: float = MARGIN_DEG) -> str:
    """The doll file with the new calibration (TOML text): the file as it was, comments and
    tables this module does not know included, with each servo's calibration fields and the
    ``[calibration]`` table replaced."""
    import tomlkit

    doc = tomlkit.parse(doll.path.read_text(encoding="utf-8")) if doll.path else tomlkit.document()
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    table = doc.get("calibration")
    if table is None:
        table = tomlkit.table()
        doc["calibration"] = table
    table["date"] = stamp
    table["margin_deg"] = float(margin_deg)
    by_id = {int(t["id"]): t for t in doc["servo"]}
    for s, z, d, (lo, hi) in zip(doll.servos, cal.zero_ticks, cal.direction, cal.limits_deg):
        t = by_id[s.id]
        t["direction"] = int(d)
        t["zero_ticks"] = int(z)
        t["limits_deg"] = [_number(lo), _number(hi)]
    return tomlkit.dumps(doc)


def _number(v: float):
    return int(v) if float(v).is_integer() else float(v)


def save(path: Path, text: str) -> Path | None:
    """Atomic replace, the previous file kept as PATH.bak (written atomically too: a link at
    PATH.bak is replaced, never followed); returns the backup's path."""
    path = Path(path)
    backup = None
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        backup = path.with_name(path.name + ".bak")
        atomic.write_bytes(backup, path.read_bytes())
    atomic.write_text(path, text)
    return backup


def journal_path(path: Path) -> Path:
    return Path(path).with_name(Path(path).name + ".journal")


def commit(link: DollLink, cal: Calibration, path: Path, margin_deg: float = MARGIN_DEG) -> tuple[list[str], Path | None]:
    """The file, then the EEPROM, under a journal: a kill at any moment leaves the servos agreeing
    with the file, or :func:`check` naming each servo whose EEPROM limits are behind it and the
    interrupted commit. Returns (the servos whose range wraps, the backup's path)."""
    path = Path(path)
    _remove_leftovers(path)  # a write killed mid-way leaves its temporary file
    journal = journal_path(path)
    atomic.write_json(journal, {"format": "dessin.calibration-commit/1", "file": str(path),
                                "started": datetime.now(timezone.utc).isoformat(timespec="seconds")})
    backup = save(path, render(link.doll, cal, margin_deg))
    commit_step("file written")
    skipped = write_position_limits(link, cal, margin_deg)
    commit_step("eeprom written")
    journal.unlink()
    atomic.fsync_folder(path.parent)
    return skipped, backup


def commit_step(name: str) -> None:
    """Where a commit stands; with DESSIN_TEST_COMMIT_PAUSE_S set, it waits there that long, so a
    test can kill it at each step (the kill -9 test of the journal)."""
    pause = os.environ.get("DESSIN_TEST_COMMIT_PAUSE_S")
    if pause:
        print(f"commit: {name}", flush=True)
        time.sleep(float(pause))


def _remove_leftovers(path: Path) -> None:
    for name in (path.name, path.name + ".bak", path.name + ".journal"):
        for tmp in path.parent.glob(f".{name}.*.tmp"):  # dessin.atomic's temporary names
            tmp.unlink(missing_ok=True)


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
    return problems + interrupted(doll, problems)


def interrupted(doll: Doll, problems: list[str]) -> list[str]:
    """The line that names an interrupted commit (its journal left behind) as the cause of
    ``problems``; none when all agree (the commit had finished, or had not changed anything)."""
    journal = journal_path(doll.path) if doll.path else None
    if not problems or journal is None or not journal.exists():
        return []
    return [f"{journal}: the calibration written to {doll.path.name} was interrupted before every servo's EEPROM "
            f"Position Limits were: run `dessin calibrate` again (the file keeps the new calibration; "
            f"{doll.path.name}.bak the one before)"]
