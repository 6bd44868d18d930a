"""The repository documents itself: every command is in docs/DESIGN.md, and nothing points outside."""

import argparse
import subprocess
from pathlib import Path

from dessin.cli import build_parser

REPO = Path(__file__).resolve().parents[1]


def test_every_command_is_in_the_design_document():
    design = (REPO / "docs" / "DESIGN.md").read_text()
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = [name for name in sub.choices if f"`dessin {name}" not in design]
    assert not missing, f"docs/DESIGN.md, Command names: add {missing}"


def test_nothing_refers_to_files_outside_the_repository():
    word = "shared"  # spelt apart, so that this file does not match itself
    pattern = "|".join([r"\.\./" + word, word + " folder", word + "/(seed|reference)"])
    found = subprocess.run(["git", "-C", str(REPO), "grep", "-n", "-I", "-E", pattern], capture_output=True, text=True)
    assert found.returncode == 1 and not found.stdout, found.stdout  # 1: git grep found nothing
