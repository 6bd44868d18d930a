"""Run a batch: skip what is done, hand the rest to the workers, write each result as it arrives.

Each output is written atomically the moment its task finishes, so a crash or
Ctrl-C loses at most the tasks still running, and a re-run does only what is
missing. The summary is written at the end, over every input, old and new.
"""

from __future__ import annotations

import sys
from contextlib import closing
from dataclasses import asdict, dataclass
from pathlib import Path

from dessin import atomic
from dessin.batch import summary
from dessin.batch.tasks import Task, expand, finished
from dessin.batch.worker import Options, Outcome
from dessin.errors import UserError
from dessin.optimize.alternatives import alternative_path


@dataclass
class Result:
    rows: list[dict]  # one per input task, in input order
    summary_paths: tuple[Path, Path]
    submitted: int  # tasks run this time (the others were done already)

    @property
    def failed(self) -> int:
        return sum(r["status"] == "failed" for r in self.rows)

    @property
    def new(self) -> int:
        return sum(r["status"] == "ok" and not r["resumed"] for r in self.rows)


def prepare_folder(folder: Path) -> None:
    """Create the output folder if need be; a :class:`UserError` if it cannot be written."""
    if folder.exists() and not folder.is_dir():
        raise UserError("is a file; give a folder for the results", where=str(folder))
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot create the output folder: {e.strerror or e}", where=str(folder)) from None
    atomic.check_writable(folder / summary.SUMMARY_NAMES[0])


def run(inputs: list[str], folder: Path, options: Options, *, workers: int, every: int = 1,
        ray: bool = False, ray_address: str | None = None, progress: bool | None = None,
        say=lambda line: print(line, file=sys.stderr)) -> Result:
    """Suggest a pose for every input; ``say`` gets one line per failed input.

    ``ray``: on a Ray cluster (``ray_address``, or a local one) instead of a
    process pool of ``workers``. ``progress``: the progress bar (None: only
    when stderr is a terminal).
    """
    folder = Path(folder)
    if ray:
        from dessin.batch.cluster import check_address, import_ray

        import_ray(ray_address)  # before any work: without Ray, or with no Ray at the address, say so at once
        if ray_address:
            check_address(ray_address)
    made = not folder.exists()
    prepare_folder(folder)
    try:
        return _run(inputs, folder, options, workers, every, ray, ray_address, progress, say)
    except BaseException:  # Ray could not start, or a signal came first: leave no empty folder behind
        if made and folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
        raise


def _run(inputs, folder, options, workers, every, ray, ray_address, progress, say) -> Result:
    tasks, unreadable = expand(inputs, every)
    rows, pending = _earlier(tasks, folder, asdict(options))
    for bad in unreadable:
        say(f"dessin: failed: {bad.reason}")
        rows[Task(bad.input, None, "")] = summary.row(Task(bad.input, None, ""), None, error=bad.reason)

    with _bar(len(pending), len(tasks) - len(pending), progress) as bar, \
            closing(_outcomes(pending, options, workers, ray, ray_address)) as outcomes:  # Ctrl-C: workers stop now
        tell = say if bar.disable else (lambda line: bar.write(line, file=sys.stderr))
        for outcome in outcomes:
            rows[outcome.task] = _record(folder, outcome, tell)
            bar.update(1)
    order = {source: i for i, source in enumerate(inputs)}
    ordered = sorted(rows.values(), key=lambda r: (order[r["input"]], -1 if r["frame"] is None else r["frame"]))
    settings = {**asdict(options), "every": every, "executor": "ray" if ray else "pool", "workers": workers}
    paths = summary.write(folder, ordered, settings)
    return Result(ordered, paths, len(pending))


def _earlier(tasks: list[Task], folder: Path, options: dict) -> tuple[dict[Task, dict], list[Task]]:
    """The summary rows of the tasks an earlier run finished with ``options``, and the tasks still to do."""
    rows, pending = {}, []
    for task in tasks:
        report = finished(folder / task.output, options)
        if report is None:
            pending.append(task)
        else:
            rows[task] = summary.row(task, report, resumed=True)
    return rows, pending


def _outcomes(tasks: list[Task], options: Options, workers: int, ray: bool, address: str | None):
    if ray:
        from dessin.batch import cluster

        return cluster.run(tasks, options, workers, address)
    from dessin.batch import pool

    return pool.run(tasks, options, workers)


def _record(folder: Path, outcome: Outcome, say) -> dict:
    task = outcome.task
    if outcome.pose is None:
        say(f"dessin: failed: {outcome.error}")
        return summary.row(task, None, error=outcome.error)
    for rank, pose in enumerate([outcome.pose, *outcome.more], 1):  # --alternatives: stem-2.json ...
        path = alternative_path(folder / task.output, rank)
        try:
            atomic.write_json(path, pose)
        except OSError as e:
            raise UserError(f"cannot write: {e.strerror or e}", where=str(path)) from None
    return summary.row(task, outcome.pose["report"])


def _bar(total: int, done: int, show: bool | None):
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: the pool forks its workers after this
    return tqdm(total=total, desc=f"batch ({done} done before)" if done else "batch", unit="pose",
                file=sys.stderr, disable=not sys.stderr.isatty() if show is None else not show,
                dynamic_ncols=True)
