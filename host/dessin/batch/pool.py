"""Tasks on a pool of worker processes on this machine, results in the order they finish."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from dessin.batch.tasks import Task
from dessin.batch.worker import Options, Outcome, preload, solve


PARENT_CHECK_S = 0.5  # how often a worker looks whether the batch that started it is still there


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _worker_start() -> None:
    # Ctrl-C reaches the whole process group: only the parent acts on it (it stops the
    # workers). A worker the parent terminates just ends: the CLI's SIGTERM handler,
    # inherited through fork, would turn that into an exception the worker outlives.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    threading.Thread(target=_end_with_parent, args=(os.getppid(),), daemon=True).start()


def _end_with_parent(parent: int) -> None:
    """End this worker when its parent is gone (killed, crashed): nobody would take its results,
    and it would wait for work forever (it holds its own end of the task queue open)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)


def run(tasks: list[Task], options: Options, workers: int) -> Iterator[Outcome]:
    """Yield each task's outcome as it finishes. Closing the iterator early stops the workers at once."""
    if not tasks:
        return
    preload()
    executor = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), initializer=_worker_start)
    pending = {executor.submit(solve, t, options): t for t in tasks}
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                task = pending.pop(future)
                try:
                    yield future.result()
                except BrokenProcessPool:
                    yield Outcome(task, None, f"{task.label}: a worker process died (out of memory?) before it finished; run again to retry")
    finally:
        _stop(executor)


def _stop(executor: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now, not after their current task."""
    processes = list((getattr(executor, "_processes", None) or {}).values())  # no public way before Python 3.14
    executor.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()
    for p in processes:
        p.join()
