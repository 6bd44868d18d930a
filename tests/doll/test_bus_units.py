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
def test_the_host_knows_which_items_are_eeprom_as_the_servos_do(model):
    """bus.in_eeprom (the host's table) against the simulator's control table, from the e-manual."""
    from dxlsim.control_table import ControlTable

    from dessin.doll.bus import in_eeprom, table

    sim = ControlTable.load(model)
    by_address = {i.address: i for i in sim.by_name.values()}
    names = table()["item"][model]
    assert {n: in_eeprom(model, n) for n in names} == {n: by_address[a].area == "EEPROM" for n, (a, _) in names.items()}
    assert {"return_delay_time", "operating_mode", "drive_mode"} <= {n for n in names if in_eeprom(model, n)}
