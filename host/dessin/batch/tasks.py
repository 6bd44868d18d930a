"""What to do: one task per pose file and per chosen BVH frame, each with its output name.

A pose file (or a shipped scenario's name) gives ``<stem>.json``; frame K of
a BVH file gives ``<stem>-K.json``, for K = 0, N, 2N, ... (``every`` = N).
Two inputs that would write the same output are a usage error: the second
would silently overwrite the first, and a re-run would take one for the other.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from dessin.errors import UserError

SUMMARY_NAMES = ("summary.csv", "summary.json")  # written beside the outputs, so no input may take them


@dataclass(frozen=True)
class Task:
    input: str  # as the user gave it: a path or a scenario name
    frame: int | None  # BVH frame (from 0); None for a pose file
    output: str  # file name inside the output folder

    @property
    def label(self) -> str:
        """How the task is named in messages."""
        return self.input if self.frame is None else f"{self.input} frame {self.frame}"


@dataclass(frozen=True)
class Unreadable:
    """An input that yields no task (a BVH file that cannot be read), and why."""

    input: str
    reason: str


def is_bvh(source: str) -> bool:
    return Path(source).suffix.lower() == ".bvh"


def expand(inputs: list[str], every: int = 1) -> tuple[list[Task], list[Unreadable]]:
    """The tasks of ``inputs`` in order, and the inputs that give none."""
    from dessin.formats import bvh

    if every < 1:
        raise UserError(f"must be 1 or more, got {every}", where="--every")
    tasks, unreadable = [], []
    for source in inputs:
        stem = Path(source).stem
        if not is_bvh(source):
            tasks.append(Task(source, None, f"{stem}.json"))
            continue
        try:
            count = bvh.frame_count(source)
        except UserError as e:
            unreadable.append(Unreadable(source, str(e)))
            continue
        tasks.extend(Task(source, k, f"{stem}-{k}.json") for k in range(0, count, every))
    _check_unique(tasks)
    return tasks, unreadable


def _check_unique(tasks: list[Task]) -> None:
    seen = {name: "the summary" for name in SUMMARY_NAMES}
    for t in tasks:
        if t.output in seen:
            raise UserError(
                f"{t.label} and {seen[t.output]} would both write {t.output}; rename one of them",
                where="INPUT",
            )
        seen[t.output] = t.label


def finished(path: Path, options: dict) -> dict | None:
    """The report of an output an earlier run wrote with these ``options``, or None if it must be (re)done.

    Outputs are written atomically, so one that exists is whole; one that does
    not read as a suggestion (edited by hand, say), or was made with other
    options (another method, seed, ...), is done again.
    """
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    report = doc.get("report") if isinstance(doc, dict) else None
    if not isinstance(report, dict) or not isinstance(report.get("batch"), dict):
        return None
    return report if report["batch"].get("options") == options else None
