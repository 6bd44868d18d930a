"""The same tasks on a Ray cluster: a local one, or the one at an address.

Ray is an optional dependency (``pip install 'dessin[cluster]'``) and big, so
it is imported here only, when ``--ray`` asks for it. Each task is the pool's
:func:`~dessin.batch.worker.solve` as a Ray task of one CPU, so both give the
same results. On a cluster every node needs dessin installed and the inputs
at the same paths; the results come back here and are written here.
"""

from __future__ import annotations

import logging
import os
import secrets
import shutil
import signal
import socket
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

from dessin.batch.tasks import Task
from dessin.batch.worker import Options, Outcome, solve
from dessin.errors import UserError

INSTALL_HINT = "pip install 'dessin[cluster]'"
# How long one wait for a result lasts before a noted signal is handled (see _signals_noted).
WAIT_S = 0.2
_NOTED = (signal.SIGTERM, signal.SIGHUP)
# Off, Ray binds "127.0.0.1" as given; on (its default on Linux) it swaps in the machine's network address
# and its servers listen on every interface.
_LOOPBACK_ONLY = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


def import_ray(address: str | None = None):
    """The ``ray`` module, or a :class:`UserError` saying how to get it; without an ``address`` (a
    local Ray), imported to stay on this machine."""
    if address is None:
        os.environ.update(_LOOPBACK_ONLY)  # read once, when ray is imported; the processes it starts inherit it
    try:
        import ray
    except ImportError:
        raise UserError(f"Ray is not installed; {INSTALL_HINT}", where="--ray") from None
    return ray


CONNECT_TIMEOUT_S = 5.0  # a head node answers at once; only a firewall that drops packets makes us wait


def check_address(address: str) -> None:
    """A :class:`UserError` now, before any folder is made, when nothing listens at a
    ``HOST:PORT`` (or ``ray://HOST:PORT``) address: Ray itself answers that with its
    token-authentication text, or retries for a minute. Other forms (``auto``) are Ray's to resolve."""
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise UserError(f"nothing answers at {hostport} ({e.strerror or 'no answer'}); start Ray there "
                        "(`ray start --head`) or give the address of its head node", where=f"--ray {address}") from None


@contextmanager
def connected(address: str | None, workers: int):
    """This process connected to Ray: to the one it already is, or else to ``address``, or else to a
    local Ray of ``workers`` CPUs of its own: listening on 127.0.0.1 only, without its dashboard, its
    sockets and logs in a private temporary folder, shut down and removed afterwards."""
    ray = import_ray(address)
    if ray.is_initialized():
        yield ray
        return
    private = tempfile.mkdtemp(prefix="dessin-ray-") if address is None else None  # mode 700
    token = _own_token() if private else None
    try:
        _init(ray, address, workers, private)
        yield ray
    finally:
        ray.shutdown()
        if private:
            shutil.rmtree(private, ignore_errors=True)
        if token:
            del os.environ["RAY_AUTH_TOKEN"]


def run(tasks: list[Task], options: Options, workers: int, address: str | None = None) -> Iterator[Outcome]:
    """Yield each task's outcome as it finishes on Ray (see :func:`connected`). Closing the iterator
    early cancels what is left."""
    if not tasks:
        return
    with connected(address, workers) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(solve)
        pending = {remote.remote(t, options): t for t in tasks}
        try:
            while pending:
                done = _next_done(ray, list(pending))
                task = pending.pop(done)
                try:
                    outcome = _signals_noted(lambda: ray.get(done))
                except ray.exceptions.RayError as e:  # the worker died, the node was lost
                    outcome = Outcome(task, None, f"{task.label}: Ray could not run it ({type(e).__name__}); run again to retry")
                yield outcome
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)


def _next_done(ray, refs: list):
    """The first of ``refs`` to finish (waits of WAIT_S, so a noted signal is handled soon)."""
    while True:
        done, _ = _signals_noted(lambda: ray.wait(refs, num_returns=1, timeout=WAIT_S))
        if done:
            return done[0]


def _signals_noted(call):
    """``call()`` (a call into Ray) with SIGTERM and SIGHUP only noted while it runs, then handled as
    they would have been: Ray turns whatever a handler raises inside its calls into a bare
    KeyboardInterrupt (exit 130, not 143), and a signal landing in ``ray.get`` was lost (the batch
    went on to exit 0)."""
    noted = []
    previous = {sig: signal.signal(sig, lambda signum, _: noted.append(signum)) for sig in _NOTED}
    try:
        return call()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if noted:
            signal.raise_signal(noted[0])


def _own_token() -> str | None:
    """A fresh token for a local Ray of our own, unless the user configured one.

    Ray authenticates its local processes with a token, and without one it
    makes ~/.ray/auth_token: a file in the user's home for a cluster that
    lives as long as this command. The workers inherit the variable.
    """
    if os.environ.get("RAY_AUTH_TOKEN") or os.environ.get("RAY_AUTH_TOKEN_PATH"):
        return None
    os.environ["RAY_AUTH_TOKEN"] = token = secrets.token_hex(32)
    return token


def _init(ray, address: str | None, workers: int, private: str | None) -> None:
    quiet = {"log_to_driver": False, "logging_level": logging.ERROR, "configure_logging": True}
    ours = signal.getsignal(signal.SIGTERM)  # ray.init puts in its own, which exits 15 mid-teardown
    try:
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, _node_ip_address="127.0.0.1",
                     _temp_dir=os.path.join(private, "ray"), **quiet)  # Ray makes its folders mode 777
        else:
            ray.init(address=address, **quiet)
    except (ConnectionError, RuntimeError, ValueError, OSError) as e:  # OSError: a socket path too long
        where = "--ray" if address is None else f"--ray {address}"
        raise UserError(f"cannot start Ray: {_reason(str(e))}", where=where) from None
    finally:
        signal.signal(signal.SIGTERM, ours)


def _reason(message: str) -> str:
    """Ray's error in one short line: its token advice is a paragraph."""
    if "token" in message.lower():
        return ("the cluster wants its token: run `ray get-auth-token` on its head node and set "
                "RAY_AUTH_TOKEN to it here")
    return message.splitlines()[0] if message else "no reason given"
