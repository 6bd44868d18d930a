"""A BVH file's skeleton, whatever tool wrote it: its nodes, channels and MOTION values.

:func:`parse_skeleton` reads the text (node names may hold spaces, channels in
any order); :func:`world_positions` places every node in each frame, reading
BVH's convention (a node's rotation is the product of its rotation channels in
the order listed, about the moving axes). Both the exact import of dessin's own
layout (:mod:`dessin.formats.bvh`) and the retargeting of any other skeleton
(:mod:`dessin.formats.retarget`) stand on this module; it knows no body model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.errors import UserError, cannot_read
from dessin.model.rotation import rot_axis


class _Tokens:
    def __init__(self, text: str, where: str):
        self.items = [(tok, n) for n, line in enumerate(text.split("\n"), 1) for tok in line.split()]
        self.pos = 0
        self.where = where

    def next(self, expect: str | None = None) -> str:
        if self.pos >= len(self.items):
            raise UserError(f"ends early{f' (expected {expect!r})' if expect else ''}", where=self.where)
        tok, line = self.items[self.pos]
        self.pos += 1
        if expect is not None and tok != expect:
            raise UserError(f"line {line}: expected {expect!r}, got {tok!r}", where=self.where)
        return tok

    def name(self) -> str:
        """The rest of the current line: node names may hold spaces ("Bip01 L Thigh")."""
        line = self.items[self.pos][1] if self.pos < len(self.items) else 0
        words = [self.next()]
        while self.pos < len(self.items) and self.items[self.pos][1] == line and self.items[self.pos][0] != "{":
            words.append(self.next())
        return " ".join(words)

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def numbers(self, n: int) -> np.ndarray:
        """The next ``n`` numbers at once (MOTION can hold millions)."""
        chunk = self.items[self.pos : self.pos + n]
        try:
            values = np.array([tok for tok, _ in chunk], dtype=float)
        except ValueError:
            values = None
        if values is None or len(chunk) < n or not np.isfinite(values).all():  # name the first bad or missing value
            return np.array([self.number() for _ in range(n)])
        self.pos += n
        return values

    def number(self) -> float:
        """The next finite number: float() also reads "nan" and "inf", which no pose can hold."""
        tok = self.next()
        try:
            value = float(tok)
        except ValueError:
            value = None
        if value is None or not np.isfinite(value):
            kind = "a number" if value is None else "a finite number"
            raise UserError(f"line {self.items[self.pos - 1][1]}: expected {kind}, got {tok!r}", where=self.where)
        return value


@dataclass
class Skeleton:
    """A parsed BVH file: its nodes (joints, then End Sites) and MOTION values.

    ``parent[i]`` is the index of node ``i``'s parent (-1 for the ROOT);
    End Sites are nodes named ``"<joint>/End"`` with no channels. ``columns[i]``
    lists ``(channel, column)`` pairs into ``frames`` (F, C).
    """

    names: list[str]
    parent: list[int]
    offset: np.ndarray  # (N, 3) in the file's units and axes
    channels: list[list[str]]
    columns: list[list[tuple[str, int]]]
    frames: np.ndarray
    end_site: list[bool]

    @property
    def n_frames(self) -> int:
        return len(self.frames)


def _parse_node(t: _Tokens, sk: dict, parent: int, n_channels: list) -> None:
    name = t.name()
    t.next("{")
    t.next("OFFSET")
    offset = [t.number() for _ in range(3)]
    chans: list[str] = []
    if t.peek() == "CHANNELS":
        t.next()
        n = int(t.number())
        chans = [t.next() for _ in range(n)]
        bad = [c for c in chans if c[:1].upper() not in "XYZ" or c[1:].lower() not in ("position", "rotation")]
        if bad:
            raise UserError(f"node {name!r}: unknown channel {bad[0]!r} (expected Xposition ... Zrotation)", where=t.where)
        chans = [c[0].upper() + c[1:].lower() for c in chans]
    me = _add_node(sk, name, parent, offset, chans, n_channels)
    while True:
        tok = t.next()
        if tok == "}":
            return
        if tok == "JOINT":
            _parse_node(t, sk, me, n_channels)
        elif tok == "End":
            t.next("Site")
            t.next("{")
            t.next("OFFSET")
            _add_node(sk, f"{name}/End", me, [t.number() for _ in range(3)], [], n_channels, end=True)
            t.next("}")
        else:
            raise UserError(f"unexpected {tok!r} in node {name!r}", where=t.where)


def _add_node(sk: dict, name, parent, offset, chans, n_channels, end=False) -> int:
    sk["names"].append(name)
    sk["parent"].append(parent)
    sk["offset"].append(offset)
    sk["channels"].append(chans)
    sk["columns"].append([(c, n_channels[0] + k) for k, c in enumerate(chans)])
    sk["end_site"].append(end)
    n_channels[0] += len(chans)
    return len(sk["names"]) - 1


def parse_skeleton(text: str, where: str = "bvh") -> Skeleton:
    t = _Tokens(text, where)
    t.next("HIERARCHY")
    t.next("ROOT")
    sk = {k: [] for k in ("names", "parent", "offset", "channels", "columns", "end_site")}
    n_channels = [0]
    _parse_node(t, sk, -1, n_channels)
    t.next("MOTION")
    t.next("Frames:")
    n_frames = int(t.number())
    t.next("Frame")
    t.next("Time:")
    t.number()
    values = t.numbers(n_frames * n_channels[0])
    return Skeleton(
        names=sk["names"], parent=sk["parent"], offset=np.array(sk["offset"], dtype=float).reshape(-1, 3),
        channels=sk["channels"], columns=sk["columns"], frames=values.reshape(n_frames, n_channels[0]), end_site=sk["end_site"],
    )


def parse(text: str, where: str = "bvh") -> tuple[list, list, np.ndarray]:
    """``(nodes, channels, frames)``: nodes ``(name, offset, channel names)``, channels ``(node, channel)``, frames ``(F, C)``."""
    sk = parse_skeleton(text, where)
    keep = [i for i in range(len(sk.names)) if not sk.end_site[i]]
    nodes = [(sk.names[i], list(sk.offset[i]), sk.channels[i]) for i in keep]
    channels = [(sk.names[i], c) for i in keep for c in sk.channels[i]]
    return nodes, channels, sk.frames


def world_positions(sk: Skeleton, frames=None) -> np.ndarray:
    """``(F, N, 3)`` world positions of every node (End Sites too) in the given frames (default all).

    BVH reading: a node's rotation is the product of its rotation channels in
    the order listed (rotations about the moving axes); position channels,
    where a node has them, replace its OFFSET.
    """
    values = sk.frames if frames is None else sk.frames[np.atleast_1d(frames)]
    f = len(values)
    n = len(sk.names)
    pos = np.zeros((f, n, 3))
    rot = np.zeros((f, n, 3, 3))
    for i in range(n):
        local_t = np.broadcast_to(sk.offset[i], (f, 3)).copy()
        local_r = np.broadcast_to(np.eye(3), (f, 3, 3)).copy()
        for chan, col in sk.columns[i]:
            axis = chan[0].lower()
            if chan.endswith("position"):
                local_t[:, "xyz".index(axis)] = values[:, col]
            elif chan.endswith("rotation"):
                local_r = local_r @ rot_axis(axis, np.deg2rad(values[:, col]))
        p = sk.parent[i]
        if p < 0:
            pos[:, i], rot[:, i] = local_t, local_r
        else:
            pos[:, i] = pos[:, p] + np.einsum("fij,fj->fi", rot[:, p], local_t)
            rot[:, i] = rot[:, p] @ local_r
    return pos


def read_text(path) -> str:
    try:
        return open(path, encoding="utf-8").read()
    except FileNotFoundError:
        raise UserError("no such file", where=str(path)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(cannot_read(e), where=str(path)) from None
