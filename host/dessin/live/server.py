"""The ``dessin serve`` server: the live protocol (protocol.py) over TCP, one thread a client.

Operations (docs/DESIGN.md, "Live protocol"):

| op | request fields | reply fields |
|---|---|---|
| ``hello`` | ``token`` (when the server has one) | ``format``, ``bodies`` |
| ``model`` | | ``rest_root``, ``bodies`` (figure.py) |
| ``pose`` | ``since`` (optional: the seq the client has) | ``seq``, ``moving``, ``error``; ``figure`` and ``pose`` (a pose file) unless ``since`` is ``seq`` |
| ``suggest`` | | ``figure``, ``pose`` (the optimizer output), ``summary`` |
| ``send`` | ``figure`` | ``moving`` (the doll moves with safe motion) |
| ``status`` | | ``seq``, ``moving``, ``error`` |

A server on a non-loopback address has a token: a connection's first request
must then be ``hello`` with it; otherwise one error line and the connection
is closed. A malformed request gets an error reply and the connection goes on.
"""

from __future__ import annotations

import concurrent.futures as futures
import hmac
import multiprocessing
import ipaddress
import secrets
import signal
import socket
import socketserver
import sys
import threading

from dessin.errors import UserError
from dessin.live import protocol
from dessin.live.figure import model_message
from dessin.live.protocol import ProtocolError
from dessin.live.source import Changes
from dessin.model.body import BodyModel, default_model
from dessin.model.pose import Pose


def needs_token(host: str) -> bool:
    """Every address but a loopback one (127.0.0.0/8, ::1, localhost) needs a token."""
    if host == "localhost":
        return False
    try:
        return not ipaddress.ip_address(host).is_loopback
    except ValueError:
        return True  # a host name: whatever it resolves to, treat it as reachable from outside


_optimizer = None  # the solver process's own Optimizer: its solvers built once, kept for the session


def _start_solver() -> None:
    """The solver process's start: Ctrl-C reaches the whole process group, and the server ends
    this process itself (a KeyboardInterrupt here would only print a traceback)."""
    global _optimizer
    from dessin.optimize.methods import Optimizer

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _optimizer = Optimizer()


def default_suggest(pose: Pose) -> Pose:
    """In the solver process: the fast method, cold, as `dessin optimize` of the same pose."""
    return _optimizer.suggest(pose, method="fast").pose


class Service:
    """The operations, whatever the transport: ``handle(request) -> reply``."""

    def __init__(self, source, model: BodyModel | None = None, suggest=default_suggest):
        self.source, self.model = source, model or default_model()
        self.changes = Changes(source)
        self.suggest_fn = suggest
        self._model_message = None
        self._served: tuple[int | None, dict] = (None, {})  # the pose reply's parts for one seq
        # The solver in a process of its own: in this one, the doll's reader (and with --sim the
        # simulator) would share the interpreter lock with every solve. Warmed up at once on the
        # present pose, so the first Suggest only solves.
        self.solver = futures.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                                  initializer=_start_solver)
        self.solver.submit(suggest, self.changes.pose)
        self.ops = {"hello": self.hello, "model": self.model_op, "pose": self.pose, "suggest": self.suggest,
                    "send": self.send, "status": self.status}

    def handle(self, msg: dict) -> dict:
        op = msg["op"]
        if op not in self.ops:
            raise ProtocolError(f"unknown op {op!r} (one of {', '.join(self.ops)})")
        return {"ok": True, "op": op, **self.ops[op](msg)}

    def hello(self, msg) -> dict:
        return {"format": protocol.FORMAT, "bodies": list(self.model.body_names)}

    def model_op(self, msg) -> dict:
        if self._model_message is None:  # built once (a tenth of a second), at the first client's ask
            self._model_message = model_message(self.model)
        return self._model_message

    def _state(self, seq: int) -> dict:
        return {"seq": seq, "moving": bool(self.source.moving), "error": self.source.error}

    def status(self, msg) -> dict:
        return self._state(self.changes.latest()[0])

    def close(self) -> None:
        self.solver.shutdown(wait=False, cancel_futures=True)

    def pose(self, msg) -> dict:
        seq, pose = self.changes.latest()
        if msg.get("since") == seq:  # the client has this pose: a short reply
            return self._state(seq)
        with self.changes.lock:
            if self._served[0] != seq:  # the add-on asks 60 times a second; the pose changes less often
                self._served = (seq, {"figure": protocol.figure(pose, self.model), "pose": pose.to_dict(self.model)})
            served = self._served[1]
        return {**self._state(seq), **served}

    def suggest(self, msg) -> dict:
        from dessin.optimize.suggestion import headline

        _, pose = self.changes.latest()
        out = self.solver.submit(self.suggest_fn, pose).result()  # one worker: one solve at a time
        return {"figure": protocol.figure(out, self.model), "pose": out.to_dict(self.model),
                "summary": headline(out.report)}

    def send(self, msg) -> dict:
        _, like = self.changes.latest()
        target = protocol.pose_from_figure(msg.get("figure"), like, self.model)
        if self.source.moving:
            raise ProtocolError("the doll is still moving to the last pose sent; send again when status says moving false")
        self.source.send(target)
        return {"moving": bool(self.source.moving)}


class _Handler(socketserver.StreamRequestHandler):
    server: "LiveServer"

    def handle(self) -> None:
        service, token = self.server.service, self.server.token
        authenticated = token is None
        while True:
            try:
                line = self.rfile.readline(protocol.MAX_LINE + 1)
            except OSError:  # the client went away (reset)
                return
            if not line:
                return
            if not line.strip():
                continue
            if not authenticated:
                if not _has_token(line, token):
                    self._reply({"ok": False, "op": _op_of(line), "error": WRONG_TOKEN})
                    return
                authenticated = True
            try:
                if len(line) > protocol.MAX_LINE:
                    raise ProtocolError(f"a request is at most {protocol.MAX_LINE} bytes")
                reply = service.handle(protocol.parse(line))
            except (ProtocolError, UserError) as e:
                reply = {"ok": False, "op": _op_of(line), "error": str(e)}
            except Exception as e:  # a bug must not stop the server: say it, keep serving
                print(f"dessin serve: internal error: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
                reply = {"ok": False, "op": _op_of(line), "error": f"internal error: {type(e).__name__}: {e}"}
            self._reply(reply)

    def _reply(self, reply: dict) -> None:
        try:
            self.wfile.write(protocol.encode(reply))
        except OSError:
            pass  # the client went away


WRONG_TOKEN = ("wrong or missing token: send {\"op\": \"hello\", \"token\": ...} first, "
               "with the token dessin serve printed at start")


def _has_token(line: bytes, token: str) -> bool:
    """Whether the line is the hello with the server's token (compared in constant time)."""
    try:
        msg = protocol.parse(line)
    except ProtocolError:
        return False
    return msg["op"] == "hello" and hmac.compare_digest(str(msg.get("token", "")).encode(), token.encode())


def _op_of(line: bytes):
    try:
        return protocol.parse(line)["op"]
    except ProtocolError:
        return None


class LiveServer(socketserver.ThreadingTCPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, host: str, port: int, service: Service):
        self.service = service
        self.token = secrets.token_urlsafe(16) if needs_token(host) else None
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.address_family = family
        try:
            super().__init__((host, port), _Handler)
        except OSError as e:
            raise UserError(f"cannot listen: {e.strerror or e}", where=f"--address {host}:{port}") from None
        self.thread = threading.Thread(target=self.serve_forever, name="live-server", daemon=True)

    @property
    def address(self) -> str:
        host, port = self.server_address[:2]
        return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"

    def start(self) -> "LiveServer":
        self.thread.start()
        return self

    def close(self) -> None:
        self.shutdown()
        self.server_close()
        self.service.close()
