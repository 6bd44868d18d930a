"""The suite's own order (tests/conftest.py): the tests marked slow are collected first, the rest
keep the files' order, so `make test`'s workers start the long ones together."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

PLAIN = "def test_one():\n    pass\n\ndef test_two():\n    pass\n"
SLOW = "import pytest\n\ndef test_quick():\n    pass\n\n@pytest.mark.slow\ndef test_long():\n    pass\n"


def test_the_slow_tests_are_collected_first_and_the_rest_keep_their_order(tmp_path):
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "test_a.py").write_text(PLAIN)
    (tmp_path / "test_b.py").write_text(SLOW)
    (tmp_path / "pytest.ini").write_text("[pytest]\nmarkers = slow: long\n")  # the folder is its own root
    run = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                          str(tmp_path)], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    ids = [line for line in run.stdout.splitlines() if "::" in line]
    assert ids == ["test_b.py::test_long", "test_a.py::test_one", "test_a.py::test_two", "test_b.py::test_quick"]
