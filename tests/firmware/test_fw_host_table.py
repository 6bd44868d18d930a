"""The button board in the servo models' table (its one source in Python, host and simulator)
against the C firmware: the Model Number in the header and in what the built core answers, and the
address, size and access of every item the host uses."""

import re
from pathlib import Path

from dessin import servo_models
from dxlsim import button_board as bb

HEADER = Path(__file__).resolve().parents[2] / "firmware" / "core" / "board.h"


def header_model_number(text: str) -> int:
    found = re.findall(r"^#define BOARD_MODEL_NUMBER (\d+)u?\s*$", text, re.M)
    assert len(found) == 1, f"{HEADER}: expected one '#define BOARD_MODEL_NUMBER N'"
    return int(found[0])


def test_the_firmware_header_has_the_tables_model_number():
    assert header_model_number(HEADER.read_text()) == servo_models.model("button").number


def test_the_built_firmware_answers_the_tables_model_number():
    board = bb.ButtonBoard()  # the C core, compiled from the header above
    ping = bb.decode(board.feed(bb.encode(board.id, 0x01, b""), now_s=0.0))
    assert ping[2][1:3] == servo_models.model("button").number.to_bytes(2, "little")  # after the error byte
    assert board.model_number == servo_models.model("button").number


# The firmware's names for the items the host's table lists (board.h's enum).
C_NAMES = {"Model Number": "ADDR_MODEL_NUMBER", "ID": "ADDR_ID", "Baud Rate": "ADDR_BAUD_RATE",
           "Return Delay Time": "ADDR_RETURN_DELAY", "LED Mode": "ADDR_LED_MODE",
           "Hardware Error Status": "ADDR_HARDWARE_ERROR", "Press Count": "ADDR_PRESS_COUNT",
           "Button State": "ADDR_BUTTON_STATE"}


def test_the_tables_button_items_are_the_firmwares():
    """Address, size and access of every button item in the table, against board.h and control_table.c;
    the items the firmware keeps in EEPROM (RW_PERSIST) lie below the table's ram_start."""
    addresses = {name: int(a) for name, a in re.findall(r"\b(ADDR_\w+) = (\d+)", HEADER.read_text())}
    rows = re.findall(r"\{(ADDR_\w+),\s*(\d+),\s*(ACCESS_\w+),", (HEADER.parent / "control_table.c").read_text())
    firmware = {name: (addresses[name], int(size), access) for name, size, access in rows}
    spec = servo_models.table()["model"]["button"]
    for item in spec["items"]:
        address, size, access = firmware[C_NAMES[item["name"]]]
        assert (item["address"], item["size"]) == (address, size), item["name"]
        assert item["access"] == ("R" if access == "ACCESS_R" else "RW"), item["name"]
        assert (access == "ACCESS_RW_PERSIST") == (address < spec["ram_start"]) or access == "ACCESS_R", item["name"]
