"""The ``dessin`` command line.

Each subcommand lives in its own module under :mod:`dessin.commands` and
exposes ``register(subparsers)``, which adds its parser and sets ``func``.
A :class:`~dessin.errors.UserError` anywhere becomes one line on stderr and
exit code 2 (3 for :class:`~dessin.errors.NoValidSuggestion`); Ctrl-C exits 130, SIGTERM/SIGHUP 143/129 (the modules that drive hardware make the doll
safe in their own ``finally`` blocks first; a second signal only hurries them: dessin.stopping).
"""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
import warnings

from dessin import __version__, stopping
from dessin.errors import EXIT_USAGE, UserError
from dessin.stopping import Stopped

# Modules under dessin.commands (or, named with their package, dessin.benchmarks), one per command family, in help order, with the commands each
# registers: a run of one command imports only its own module (the others' imports cost a
# tenth of a second, a tenth of a one-shot `dessin optimize`); tests/test_cli_errors.py checks
# the names against what the modules register.
COMMANDS = {
    "scenarios": ("scenarios",),
    "optimize": ("optimize",),
    "batch": ("batch", "bench-batch"),
    "bench": ("bench",),
    "statics": ("statics",),
    "pose": ("pose",),
    "render": ("render",),
    "export": ("export",),
    "imports": ("import",),
    "view": ("view",),
    "doll": ("run", "read", "scan", "history"),
    "bringup": ("setup", "doctor", "calibrate"),
    "sim": ("sim",),
    "demo": ("demo",),
    "serve": ("serve",),
    "blender_addon": ("blender-addon",),
    "benchmarks.doll": ("bench-doll",),
    "benchmarks.startup": ("bench-startup",),
    "benchmarks.alternatives": ("bench-alternatives",),
}
_MODULE_OF = {command: module for module, commands in COMMANDS.items() for command in commands}


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"dessin: warning: {message}", file=sys.stderr)


class _Parser(argparse.ArgumentParser):
    """Usage mistakes as one line (and exit 2), like every other error."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # A value that starts with a minus and a digit (--size -5x10, --seed -1) is a value,
        # so its own check can say what is wrong with it, not "expected one argument".
        self._negative_number_matcher = re.compile(r"^-\d")

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def module_path(name: str) -> str:
    """The module a ``COMMANDS`` key names: ``batch`` is dessin.commands.batch, ``benchmarks.doll`` dessin.benchmarks.doll."""
    return f"dessin.{name}" if "." in name else f"dessin.commands.{name}"


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; when ``argv`` starts with a command, only that command's module is registered."""
    parser = _Parser(prog="dessin", description="A drawing doll that suggests natural poses.")
    parser.add_argument("--version", action="version", version=f"dessin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    first = _MODULE_OF.get(argv[0]) if argv else None
    for name in (first,) if first else COMMANDS:
        importlib.import_module(module_path(name)).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    warnings.showwarning = _one_line_warning
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    previous = stopping.install()
    try:
        return int(args.func(args) or 0)
    except UserError as e:
        print(f"dessin: error: {e}", file=sys.stderr)
        return getattr(e, "exit_code", EXIT_USAGE)
    except Stopped as e:
        print(f"dessin: stopped by {signal.Signals(e.signum).name}", file=sys.stderr)
        return 128 + e.signum
    except KeyboardInterrupt:
        print("dessin: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    finally:
        stopping.uninstall(previous)
