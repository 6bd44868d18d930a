"""The bus client's pure parts: signed items, the SDK stuffing guard, error names, ticks in the present turn."""

import numpy as np
import pytest

from dessin.doll.bus import DollFault, check_unstuffed, decode_hardware_error, decode_status_error, item, to_bytes, to_signed
from dessin.doll.description import load_doll
from dessin.doll.ticks import Ticks


def test_signed_items_are_twos_complement():
    assert to_signed(0xFFFFFFFF, 4) == -1 and to_signed(4095, 4) == 4095
    assert to_bytes(-1, 4) == [255, 255, 255, 255]
    assert to_signed(int.from_bytes(bytes(to_bytes(-70000, 4)), "little"), 4) == -70000


def test_values_the_sdk_would_send_malformed_are_refused():
    with pytest.raises(DollFault, match="FF FF FD"):
        check_unstuffed(to_bytes(-131073, 4), "goal")  # 0xFFFDFFFF
    check_unstuffed(to_bytes(2048, 4), "goal")


def test_error_names():
    assert decode_hardware_error(0x20) == ["overload"]
    assert decode_hardware_error(0x24) == ["overheating", "overload"]
    assert decode_status_error(0x87) == "access error"


def test_models_differ_where_the_tables_differ():
    assert item("XL330-M288", "goal_current") == (102, 2)
    with pytest.raises(KeyError):
        item("XL430-W250", "goal_current")
    assert item("button", "press_count") == (132, 2) == (item("XL330-M288", "present_position")[0], 2)


def test_goals_stay_in_the_present_turn_and_within_limits():
    doll = load_doll()
    t = Ticks(doll)
    n = len(doll.servos)
    present = np.full(n, 2048 + 3 * 4096)  # three whole turns counted while torque was off
    goal = t.goal_ticks(np.zeros(n), present)
    assert np.array_equal(goal, present)
    far = t.goal_ticks(np.full(n, 10.0), present)  # beyond every limit: clamped
    assert np.allclose(t.angles(far), doll.limits[:, 1], atol=np.pi / 4096)
    assert np.all(np.abs(far - present) < 4096 / 2)


@pytest.mark.parametrize("model", ["XL330-M288", "XL430-W250"])
def test_the_host_and_the_simulator_split_eeprom_and_ram_where_the_e_manual_does(model):
    """One table, two readers: the host's in_eeprom and the simulated servo's areas agree, and the
    split is the e-manual's (EEPROM 0-63, RAM from Torque Enable at 64)."""
    from dxlsim.control_table import ControlTable

    from dessin import servo_models
    from dessin.doll.bus import in_eeprom

    sim = ControlTable.load(model)
    names = servo_models.model(model).items
    assert {n: in_eeprom(model, n) for n in names} == {n: sim.owner(a).area == "EEPROM" for n, (a, _) in names.items()}
    assert {"return_delay_time", "operating_mode", "drive_mode"} <= {n for n in names if in_eeprom(model, n)}
    assert [i.name for i in sim.items if i.area == "RAM"][0] == "Torque Enable" == sim.owner(64).name
