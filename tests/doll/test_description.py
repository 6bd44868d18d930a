"""The doll description: the reference doll, and bad files refused with one clear line."""

import subprocess
import sys
from pathlib import Path

import pytest

from dessin.doll.description import load_doll, reference_doll_path
from dessin.errors import UserError

REF = reference_doll_path().read_text()


def test_reference_doll_matches_the_issue():
    doll = load_doll()
    assert len(doll.servos) == 26 and {s.model for s in doll.servos} == {"XL330-M288"}
    assert doll.button_id == 100
    chains = {j: "".join(doll.servos[i].axis for i in idx) for j, idx in doll.chains.items()}
    assert chains == {
        "neck": "yx", "head": "z", "abdomen": "yx", "thorax": "z",
        "shoulder_l": "yxz", "shoulder_r": "yxz", "elbow_l": "y", "elbow_r": "y",
        "hip_l": "yxz", "hip_r": "yxz", "knee_l": "y", "knee_r": "y",
        "ankle_l": "yx", "ankle_r": "yx",
    }
    assert not {"sternoclavicular_l", "wrist_l", "sternoclavicular_r", "wrist_r"} & set(chains)


def _write(tmp_path, text) -> Path:
    p = tmp_path / "doll.toml"
    p.write_text(text)
    return p


def _with_servo(extra: str) -> str:
    return REF + "\n[[servo]]\n" + extra


@pytest.mark.parametrize(
    "text, words",
    [
        (_with_servo('id = 40\nmodel = "XL330-M288"\njoint = "tail"\naxis = "y"\n'), ["servo id 40", 'unknown joint "tail"']),
        (_with_servo('id = 7\nmodel = "XL330-M288"\njoint = "wrist_l"\naxis = "y"\n'), ["ID 7 is repeated"]),
        (_with_servo('id = 41\nmodel = "XL330-M288"\njoint = "elbow_l"\naxis = "y"\norder = 2\n'), ["elbow_l has two servos on axis y", "41"]),
        (_with_servo('id = 42\nmodel = "MX-28"\njoint = "wrist_l"\naxis = "y"\n'), ['unknown model "MX-28"']),
        (_with_servo('id = 43\nmodel = "XL330-M288"\njoint = "wrist_l"\naxis = "w"\n'), ["axis"]),
        (_with_servo('id = 44\nmodel = "XL330-M288"\njoint = "wrist_l"\naxis = "y"\nlimits_deg = [10, -10]\n'), ["limits_deg"]),
        (REF.replace("id = 100", "id = 3"), ["button.id", "also a servo"]),
        ("[[servo]\n", ["not valid TOML"]),
    ],
)
def test_bad_doll_files_are_refused_clearly(tmp_path, text, words):
    path = _write(tmp_path, text)
    with pytest.raises(UserError) as e:
        load_doll(path)
    msg = str(e.value)
    assert str(path) in msg and "\n" not in msg
    for w in words:
        assert w in msg


def test_cli_reports_a_bad_doll_in_one_line_exit_2(tmp_path):
    path = _write(tmp_path, _with_servo('id = 40\nmodel = "XL330-M288"\njoint = "tail"\naxis = "y"\n'))
    p = subprocess.run([sys.executable, "-m", "dessin", "read", "--doll", str(path), "--port", "/dev/null"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and 'unknown joint "tail"' in p.stderr and "Traceback" not in p.stderr


def test_another_doll_is_another_file(tmp_path):
    text = """
format = "dessin.doll/1"
[[servo]]
id = 1
model = "XL430-W250"
joint = "elbow_r"
axis = "y"
[[servo]]
id = 2
model = "XL430-W250"
joint = "shoulder_r"
axis = "z"
order = 1
direction = -1
zero_ticks = 1000
[[servo]]
id = 3
model = "XL430-W250"
joint = "shoulder_r"
axis = "x"
order = 2
"""
    doll = load_doll(_write(tmp_path, text))
    assert doll.button_id is None and doll.chains["shoulder_r"] == [1, 2]
    assert doll.servo(2).label == "servo 2 (shoulder_r, Z)"
