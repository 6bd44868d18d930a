"""The pose history: every captured and suggested pose, one JSON object a line.

``$XDG_DATA_HOME/dessin/history.jsonl`` (default ``~/.local/share/dessin/``),
pinned in docs/DESIGN.md::

    {"time": "2026-12-12T10:00:00+00:00", "kind": "captured" | "suggested", "pose": {...}}

Each record is appended, flushed and fsynced before the call returns, so a
crash or a Ctrl-C loses nothing already recorded. Reading tolerates a torn
line (a crash mid-write) and says so; the next append starts on a fresh
line, so a torn line costs only itself.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from dessin.errors import UserError
from dessin.model.pose import Pose, pose_from_dict
from dessin.stopping import uninterrupted

KINDS = ("captured", "suggested")


def default_path() -> Path:
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "dessin" / "history.jsonl"


@dataclass
class Entry:
    index: int  # 1-based line number: what `dessin history` shows and takes
    time: str
    kind: str
    pose: dict
    extra: dict

    def to_pose(self) -> Pose:
        return pose_from_dict(self.pose, where=f"history entry {self.index}")


class History:
    def __init__(self, path: str | os.PathLike | None = None):
        self.path = Path(path) if path is not None else default_path()
        self.default_location = path is None  # only a default location's folders are created (dessin.atomic)

    def append(self, kind: str, pose: Pose | dict, **extra) -> None:
        """Append one record and make it durable before returning."""
        if kind not in KINDS:
            raise ValueError(f"history kind {kind!r}")
        record = {
            "time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "kind": kind,
            "pose": pose.to_dict() if isinstance(pose, Pose) else pose,
        }
        record.update(extra)
        line = json.dumps(record, separators=(",", ":")) + "\n"
        with uninterrupted(), self._open() as f:  # a Ctrl-C does not tear the record
            if _ends_torn(f):
                line = "\n" + line  # glued onto a torn line, this record would be lost with it
            f.write(line.encode("utf-8"))
            f.flush()
            os.fsync(f.fileno())

    def check_writable(self) -> None:
        """Raise a :class:`UserError` now if records cannot be appended (before the doll moves)."""
        with self._open():
            pass

    def _open(self):
        if not self.default_location and not self.path.parent.is_dir():  # the one rule of dessin.atomic
            raise UserError(f"cannot write the history: no folder {self.path.parent}; create it first or pass another --history FILE",
                            where=str(self.path))
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            return open(self.path, "ab+")
        except OSError as e:
            raise UserError(f"cannot write the history: {e.strerror or e}; pass --history FILE", where=str(self.path)) from None

    def entries(self) -> list[Entry]:
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines()
        except FileNotFoundError:
            return []
        except OSError as e:
            raise UserError(f"cannot read the history: {e}", where=str(self.path)) from None
        out = []
        for n, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                entry = Entry(n, rec["time"], rec["kind"], rec["pose"], {k: v for k, v in rec.items() if k not in ("time", "kind", "pose")})
            except (json.JSONDecodeError, KeyError, TypeError):
                warnings.warn(f"{self.path}: line {n} is not a history record (torn by a crash?); skipped")
                continue
            out.append(entry)
        return out

    def entry(self, index: int) -> Entry:
        for e in self.entries():
            if e.index == index:
                return e
        raise UserError(f"no history entry {index}; `dessin history` lists them", where=str(self.path))


def _ends_torn(f) -> bool:
    """Whether the file (open "ab+") ends inside a line: a crash tore its last record."""
    size = f.seek(0, os.SEEK_END)
    if size == 0:
        return False
    f.seek(size - 1)
    return f.read(1) != b"\n"
