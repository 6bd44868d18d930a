"""The batch's summary: one row per input, as CSV and as JSON.

A row is read from the output file's report (so inputs an earlier run
finished appear as they were, ``resumed`` true) or, for a failed task, its
error. Figures: objective (T + D + Q) before and after, joint-torque
reduction, the physical checks of :mod:`dessin.optimize.feasibility`, and the
seconds the task took in its worker (load, optimize, checks), wall clock and CPU.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from dessin import atomic
from dessin.batch.tasks import SUMMARY_NAMES, Task
from dessin.optimize import feasibility

CHECKS = ("feasible", *feasibility.CHECKS)
FIGURES = feasibility.FIGURES
COLUMNS = ("input", "frame", "output", "status", "resumed", "objective_before", "objective_after",
           "torque_reduction_pct", *CHECKS, *FIGURES, "seconds", "cpu_seconds", "error")


def row(task: Task, report: dict | None, *, resumed: bool = False, error: str | None = None) -> dict:
    """The summary row of one task: from its output's report, or its error."""
    out = dict.fromkeys(COLUMNS)
    out.update(input=task.input, frame=task.frame, output=task.output, resumed=resumed)
    if report is None:
        out.update(status="failed", error=error)
        return out
    physical = report.get("feasibility", {})
    out.update(
        status="ok",
        objective_before=report.get("objective_before"),
        objective_after=report.get("objective_after"),
        torque_reduction_pct=report.get("torque_reduction_pct"),
        seconds=report.get("batch", {}).get("seconds"),
        cpu_seconds=report.get("batch", {}).get("cpu_seconds"),
        **{k: physical.get(k) for k in (*CHECKS, *FIGURES)},
    )
    return out


def totals(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    return {
        "inputs": len(rows),
        "ok": len(ok),
        "failed": len(rows) - len(ok),
        "resumed": sum(bool(r["resumed"]) for r in ok),
        "feasible": sum(bool(r["feasible"]) for r in ok),
    }


def write(folder: Path, rows: list[dict], settings: dict) -> tuple[Path, Path]:
    """``summary.csv`` and ``summary.json`` in ``folder``, atomically; returns their paths."""
    csv_path, json_path = (folder / name for name in SUMMARY_NAMES)
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic.write_text(csv_path, text.getvalue())
    atomic.write_json(json_path, {"settings": settings, "totals": totals(rows), "rows": rows})
    return csv_path, json_path
