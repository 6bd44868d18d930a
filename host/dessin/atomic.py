"""Atomic file writes: a reader sees the old file or the new one, never half.

The data is fsynced before the rename and the folder after it, so after a
crash or a power cut the file is the old one or the whole new one.
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from pathlib import Path

from dessin.errors import UserError


# The one rule for output paths, in every command: dessin makes the file you
# name (or, for `demo --out`, the folder you name) but never the folders above
# it, so a typo in a path is an error, not a new tree of folders. Only default
# locations (e.g. $XDG_DATA_HOME/dessin/) are created as needed.


def check_writable(path: str | os.PathLike) -> None:
    """Raise a :class:`UserError` now if ``path`` cannot be written later
    (its folder is missing or read-only, or it is a folder itself), so a
    long run does not end in a write error."""
    path = Path(path)
    if path.is_dir():
        raise UserError("cannot write: it is a folder; give a file name", where=str(path))
    _check_folder(path)
    if path.exists() and not os.access(path, os.W_OK):
        raise UserError("cannot write: permission denied", where=str(path))


def make_folder(path: str | os.PathLike) -> Path:
    """The output folder ``path``, created if missing (its parent must exist, as for a file)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError("cannot write: it is a file, not a folder; give a folder name", where=str(path))
    _check_folder(path)
    path.mkdir(exist_ok=True)
    return path


def _check_folder(path: Path) -> None:
    folder = path.parent
    if not folder.is_dir():
        raise UserError(f"cannot write: no folder {folder}; create it first", where=str(path))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UserError("cannot write: permission denied", where=str(path))


def _mode(path: Path) -> int:
    """The existing file's mode, else what a plain ``open`` would give (0666 less the umask)."""
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fchmod(f.fileno(), _mode(path))
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)


def fsync_folder(folder: str | os.PathLike) -> None:
    """Make a rename or a new file in ``folder`` durable (the folder's entry is data too)."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj) -> None:
    write_text(path, json.dumps(obj, indent=2) + "\n")
