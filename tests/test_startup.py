"""`dessin --help` and every `dessin CMD --help` import nothing heavy.

Each help runs in a fresh interpreter, which then reports the third-party
modules it holds. Two checks: none of the known heavy packages, and nothing
outside a short list of light ones, so a new top-level `import casadi` (or
any other dependency) in a module the help reaches fails here too.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = {"scipy", "cma", "casadi", "moderngl", "glfw", "dynamixel_sdk", "serial", "threadpoolctl", "ray", "pygltflib"}
LIGHT = {"numpy", "dessin", "tomlkit"}  # what a --help may load besides the standard library

PROBE = r"""
import json, sys
from dessin.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
roots = {name.partition(".")[0] for name in sys.modules}
third_party = sorted(r for r in roots if r not in sys.stdlib_module_names and not r.startswith("_"))
print("\n" + json.dumps(third_party))
"""


def _help_modules(argv: list[str]) -> set[str]:
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=60, check=True)
    assert "usage:" in out.stdout, out.stdout + out.stderr  # the help really printed
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def _commands() -> list[list[str]]:
    """Every command path in the parser: [], [optimize], [export], [export, urdf], ..."""
    import argparse

    from dessin.cli import build_parser

    paths = []

    def walk(parser, prefix):
        paths.append(prefix)
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, [*prefix, name])

    walk(build_parser(), [])
    return paths


COMMANDS = _commands()


def test_the_walk_finds_every_command_family():
    names = {p[0] for p in COMMANDS if p}
    assert {"optimize", "render", "run", "sim", "demo", "export", "import", "view", "bench-doll"} <= names
    assert ["export", "urdf"] in COMMANDS


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda p: " ".join(p) or "dessin")
def test_help_imports_nothing_heavy(argv):
    loaded = _help_modules([*argv, "--help"])
    assert not loaded & HEAVY, f"dessin {' '.join(argv)} --help imports {sorted(loaded & HEAVY)}"
    assert loaded <= LIGHT, f"dessin {' '.join(argv)} --help imports {sorted(loaded - LIGHT)} (import it inside the command)"


def test_the_probe_sees_what_a_command_imports(tmp_path):
    """The check is not trivial: running a command does load its heavy parts (here scipy and cma)."""
    argv = ["optimize", "pose1", "-o", str(tmp_path / "out.json"), "--method", "paper", "--maxiter", "1"]
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=120, check=True)
    assert {"scipy", "cma"} <= set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_bench_startup_writes_its_table_and_json(tmp_path):
    out = tmp_path / "startup.json"
    p = subprocess.run([sys.executable, "-m", "dessin", "bench-startup", "--runs", "2", "--json", str(out)],
                       capture_output=True, text=True, timeout=120, check=True)
    result = json.loads(out.read_text())
    numpy_s, help_s = result["median_s"]["python -c 'import numpy'"], result["median_s"]["dessin --help"]
    assert 0 < numpy_s and 0 < help_s
    assert abs(result["ratio"] - help_s / numpy_s) < 1e-9
    assert result["met"] == (result["ratio"] <= 2.0)
    assert f"{1000 * help_s:.1f}" in p.stdout and f"ratio {result['ratio']:.2f}" in p.stdout
