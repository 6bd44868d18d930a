"""The servo models' table (data/dynamixel.toml): the one place a model's facts live."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from dessin import servo_models
from dessin.doll.description import load_doll
from dessin.errors import UserError

REPO = Path(__file__).resolve().parents[2]


def test_no_code_writes_a_model_number_of_its_own():
    """Host and simulator take every Model Number from the table: none is a literal in their code
    (the button board's 5100 was in three places, the servos' in two)."""
    numbers = {spec["number"] for spec in servo_models.table()["model"].values()}
    found = []
    for path in [*(REPO / "host" / "dessin").rglob("*.py"), *(REPO / "sim" / "dxlsim").glob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Constant) and type(node.value) is int and node.value in numbers:
                found.append(f"{path.relative_to(REPO)}:{node.lineno}: {node.value}")
    assert not found


def test_a_table_that_cannot_be_read_is_one_line_naming_it(tmp_path, monkeypatch):
    missing = tmp_path / "nowhere.toml"
    monkeypatch.setenv(servo_models.ENV, str(missing))
    with pytest.raises(UserError, match=f"^{missing}: cannot read the servo models .*unset it$"):
        load_doll()
    broken = tmp_path / "broken.toml"
    broken.write_text("[model\n")
    monkeypatch.setenv(servo_models.ENV, str(broken))
    with pytest.raises(UserError, match=f"^{broken}: not valid TOML"):
        load_doll()
