"""The repository documents itself: every command is in docs/DESIGN.md, nothing points outside, and
the README is a user's guide (short, and every file it links to exists)."""

import argparse
import re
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


README_MAX_LINES = 250  # a user's guide; measured figures and long explanations live in docs/


def test_the_readme_is_a_short_guide():
    n = len((REPO / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}): move details to docs/"


def test_every_file_the_readme_links_to_exists():
    text = (REPO / "README.md").read_text()
    targets = {t.split("#")[0] for t in re.findall(r"\]\(([^)\s]+)\)", text) if "://" not in t}
    assert any(re.fullmatch(r"docs/[^/]+\.md", t) for t in targets), "README.md links to no docs/*.md file"
    missing = sorted(t for t in targets if t and not (REPO / t).exists())
    assert not missing, f"README.md links to missing files: {missing}"
