"""The button board's Model Number: the servo models' table is its one source in Python (host and
simulator); the C firmware's constant must say the same, in its header and in what it answers."""

import re
from pathlib import Path

from dessin.doll import servo_models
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
