"""A Python client of the live protocol (``dessin read --serve``, the tests, the benchmark).

The Blender add-on has its own few lines of the same (Blender's Python has no dessin).
"""

from __future__ import annotations

import json
import socket

from dessin.errors import UserError
from dessin.live import protocol


class Client:
    def __init__(self, host: str, port: int, token: str | None = None, timeout: float = 30.0):
        self.where = f"{host}:{port}"
        try:
            self.sock = socket.create_connection((host, port), timeout=timeout)
        except OSError as e:
            raise UserError(f"cannot connect: {e.strerror or e}; is `dessin serve` running there?", where=self.where) from None
        self.file = self.sock.makefile("rb")
        self.hello = self.request("hello", token=token) if token is not None else None

    def request(self, op: str, **fields) -> dict:
        """One request and its reply (a UserError when the reply is an error)."""
        reply = self.raw(protocol.encode({"op": op, **fields}))
        if not reply.get("ok"):
            raise UserError(f"{op}: {reply.get('error')}", where=self.where)
        return reply

    def raw(self, line: bytes) -> dict:
        try:
            self.sock.sendall(line)
            answer = self.file.readline()
        except OSError as e:
            raise UserError(f"connection lost: {e.strerror or e}", where=self.where) from None
        if not answer:
            raise UserError("the server closed the connection", where=self.where)
        return json.loads(answer)

    def close(self) -> None:
        self.file.close()
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
