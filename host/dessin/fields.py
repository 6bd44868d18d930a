"""Checking the fields of a file a person wrote (a pose file, a doll file).

Every error is a :class:`~dessin.errors.UserError` naming the file and the
field and saying what was expected. The reader of each format subclasses
:class:`FieldReader` and adds its own parts.
"""

from __future__ import annotations

import json
import math

import numpy as np

from dessin.errors import UserError


def _shown(value) -> str:
    """A value as the file spells it (JSON and TOML both quote strings with ")."""
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


class FieldReader:
    """The checks every file format shares; ``where`` names the file."""

    def __init__(self, where: str):
        self.where = where

    def fail(self, fieldname: str, what: str) -> UserError:
        return UserError(f"field '{fieldname}': {what}", where=self.where)

    def number(self, value, fieldname: str, *, positive: bool = False) -> float:
        if not _is_number(value):
            raise self.fail(fieldname, f"expected a finite number, got {_shown(value)}")
        if positive and value <= 0:
            raise self.fail(fieldname, f"must be greater than 0, got {value}")
        return float(value)

    def integer(self, value, fieldname: str, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise self.fail(fieldname, f"expected an integer in {lo}..{hi}, got {_shown(value)}")
        return value

    def vector(self, value, fieldname: str, n: int = 3) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(fieldname, f"expected a list of {n} numbers, got {_shown(value)}")
        if not all(_is_number(v) for v in value):
            raise self.fail(fieldname, f"expected finite numbers, got {_shown(value)}")
        return np.array(value, dtype=float)

    def name(self, value, fieldname: str, names, kind: str, plural: str | None = None) -> str:
        """``value`` if it is one of ``names`` (the joints, the bodies, the servo models ...)."""
        if value not in names:
            raise self.fail(fieldname, f"unknown {kind} {_shown(value)}; {plural or kind + 's'} are {', '.join(names)}")
        return value
