"""The settings the host drives the servos with, and the rule for the EEPROM ones.

Before it drives, the host sets every servo up (:func:`configure`, torque
off): Return Delay Time 0, the operating mode it drives in and the
time-based profile bit of Drive Mode, all in EEPROM; a stiffer Position P
Gain and the Goal Current cap, in RAM. The project's rule is that nothing is
written to a servo's EEPROM that the user did not confirm, so the EEPROM
items are read first and written only where they differ and only when the
caller's ``confirm`` says yes (the commands: a [y/N] prompt on a terminal, or
--yes); otherwise one :class:`~dessin.errors.UserError` line names every servo
and item, and nothing is written. Which items are EEPROM comes from the
control table (``bus.in_eeprom``). A doll `dessin setup` has set up has
nothing to change.
"""

from __future__ import annotations

from dataclasses import dataclass

from dessin import servo_models
from dessin.doll.bus import in_eeprom, item
from dessin.doll.link import DollLink
from dessin.errors import UserError


@dataclass(frozen=True)
class EepromChange:
    """One EEPROM item :func:`configure` would write on one servo."""

    servo_id: int
    label: str  # "servo 3 (thorax, Z)"
    item: str  # control-table name, "return_delay_time"
    now: int
    want: int


def settings(doll, model: str) -> dict:
    """What the host drives ``model`` with: item -> (value now -> value wanted; RAM items are
    written without reading, ``now`` None), in writing order (EEPROM first: a mode change
    resets the RAM gains)."""
    spec = servo_models.model(model)
    drive = spec.drive
    time_bit = servo_models.protocol()["time_based_bit"]
    out = {
        # Return Delay Time 0 (default 500 us a reply): 27 replies a read cost 13 ms otherwise.
        "return_delay_time": lambda now: 0,
        "operating_mode": lambda now: int(drive["operating_mode"]),
        "drive_mode": lambda now: now | time_bit,  # the time-based profile; the other bits (direction) kept
    }
    if "position_p_gain" in drive:  # stiffer than the default: a smaller sag under load
        out["position_p_gain"] = lambda now: int(drive["position_p_gain"])
    if spec.current_control:  # the cap in the model's current unit
        out["goal_current"] = lambda now: spec.current_units(doll.motion["goal_current_ma"])
    return out


def eeprom_changes(link: DollLink) -> list[EepromChange]:
    """The EEPROM items that differ from what the host drives with (read, nothing written)."""
    out = []
    for model, ids in link.doll.by_model().items():
        for name, want in settings(link.doll, model).items():
            if not in_eeprom(model, name):
                continue
            address, size = item(model, name)
            values, _ = link.bus.read_values(address, size, ids)
            out += [EepromChange(i, link.doll.label(i), name, v, want(v))
                    for i, v in sorted(values.items()) if want(v) != v]
    return out


def configure(link: DollLink, confirm=None) -> None:
    """Set the servos up for driving. EEPROM items are written only where they differ and only
    if ``confirm(changes)`` says yes (the project's rule: nothing reaches a servo's EEPROM that
    the user did not confirm); otherwise :class:`UserError` names them. RAM items (gains, the
    Goal Current cap) are always written: they reset at power-up."""
    changes = eeprom_changes(link)
    if changes and not (confirm is not None and confirm(changes)):
        raise UserError(unconfirmed(changes))
    if changes:
        link.torque(False)  # EEPROM is locked while torque is on
        for (model, name), values in _grouped(link.doll, changes).items():
            address, size = item(model, name)
            link.bus.sync_write_verified(address, size, values)
    for model, ids in link.doll.by_model().items():
        for name, want in settings(link.doll, model).items():
            if not in_eeprom(model, name):
                address, size = item(model, name)
                link.bus.sync_write_verified(address, size, {i: want(None) for i in ids})


def _grouped(doll, changes: list[EepromChange]) -> dict[tuple[str, str], dict[int, int]]:
    """(model, item) -> {id: value}, in the order the changes came: one Sync Write each."""
    model = {s.id: s.model for s in doll.servos}
    out: dict[tuple[str, str], dict[int, int]] = {}
    for c in changes:
        out.setdefault((model[c.servo_id], c.item), {})[c.servo_id] = c.want
    return out


def _by_servo(changes: list[EepromChange]) -> dict[int, tuple[str, str]]:
    """ID -> (label, "Return Delay Time 250 -> 0, Operating Mode 3 -> 5"), by ID."""
    by_id: dict[int, list[EepromChange]] = {}
    for c in changes:
        by_id.setdefault(c.servo_id, []).append(c)
    return {i: (cs[0].label, ", ".join(f"{c.item.replace('_', ' ').title()} {c.now} -> {c.want}" for c in cs))
            for i, cs in sorted(by_id.items())}


def per_servo(changes: list[EepromChange]) -> list[str]:
    """One line a servo: "servo 3 (thorax, Z): Return Delay Time 250 -> 0, ..." (what a prompt shows)."""
    return [f"{label}: {what}" for label, what in _by_servo(changes).values()]


def grouped(changes: list[EepromChange]) -> str:
    """Servos with the same changes together: "servos 1-26: Return Delay Time 250 -> 0; ..."."""
    groups: dict[str, list[tuple[int, str]]] = {}
    for i, (label, what) in _by_servo(changes).items():
        groups.setdefault(what, []).append((i, label))
    return "; ".join(f"{servos[0][1] if len(servos) == 1 else 'servos ' + id_ranges([i for i, _ in servos])}: {what}"
                     for what, servos in groups.items())


def unconfirmed(changes: list[EepromChange]) -> str:
    """The one error line."""
    return (f"EEPROM settings differ from what dessin drives with: {grouped(changes)}"
            ". Nothing was written; run `dessin setup`, or pass --yes to write them to EEPROM")


def id_ranges(ids: list[int]) -> str:
    """[1, 2, 3, 5] -> "1-3, 5"."""
    runs: list[list[int]] = []
    for i in sorted(ids):
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else str(r[0]) for r in runs)
