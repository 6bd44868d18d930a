"""Triangle meshes and the shape generators the mannequin is built from.

A :class:`Mesh` is plain arrays: ``positions`` ``(N, 3)``, ``normals``
``(N, 3)`` (unit, outward), ``indices`` ``(M, 3)`` counter-clockwise seen
from outside. Generators build shapes in the frame they are given (metres);
nothing here knows about bodies.

The basic solid is the *ovoid*: a surface of revolution about the segment
``start -> end`` whose radius follows a superellipse profile
``r(t) = radius * (1 - |2t - 1|^p)^(1/p) * (1 + (taper - 1) t)``, ``t`` in
``[0, 1]`` along the segment. ``p = 2`` is an ellipsoid; larger ``p`` gives a
capsule-like, flatter-sided shape (a wooden drawing mannequin's segments).
An optional per-axis ``section`` scale squashes the cross-section in the
frame's axes (a flat hand, a broad chest).
"""

from __future__ import annotations

from dataclasses import dataclass

import functools

import numpy as np

from dessin.model.rotation import cross


@dataclass
class Mesh:
    positions: np.ndarray  # (N, 3)
    normals: np.ndarray  # (N, 3)
    indices: np.ndarray  # (M, 3) int

    @property
    def n_vertices(self) -> int:
        return len(self.positions)

    def transformed(self, rotation, translation) -> "Mesh":
        r = np.asarray(rotation, dtype=float)
        return Mesh(self.positions @ r.T + translation, self.normals @ r.T, self.indices)


def merge(meshes: list[Mesh]) -> tuple[Mesh, np.ndarray]:
    """One mesh from many, and the index of the source mesh of every vertex."""
    if not meshes:
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)), np.zeros(0, dtype=np.int64)
    offsets = np.cumsum([0] + [m.n_vertices for m in meshes[:-1]])
    mesh = Mesh(
        np.concatenate([m.positions for m in meshes]),
        np.concatenate([m.normals for m in meshes]),
        np.concatenate([m.indices + o for m, o in zip(meshes, offsets)]),
    )
    source = np.repeat(np.arange(len(meshes)), [m.n_vertices for m in meshes])
    return mesh, source


def vertex_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (outward for counter-clockwise faces)."""
    p = positions[indices]
    face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n = np.zeros_like(positions)
    for k in range(3):
        np.add.at(n, indices[:, k], face)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


def _grid_indices(rings: int, around: int) -> np.ndarray:
    """Quads between consecutive rings of ``around`` vertices, as triangles."""
    i = np.arange(rings - 1)[:, None] * around
    j = np.arange(around)[None, :]
    a = i + j
    b = i + (j + 1) % around
    c = a + around
    d = b + around
    tri = np.stack([np.stack([a, b, c], -1), np.stack([b, d, c], -1)], axis=2)
    return tri.reshape(-1, 3)


def frame_of(direction) -> np.ndarray:
    """A right-handed orthonormal frame (rows u, v, w) with ``w`` along ``direction``."""
    w = np.asarray(direction, dtype=float)
    w = w / np.sqrt(w @ w)
    helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = cross(helper, w)
    u /= np.sqrt(u @ u)
    return np.stack([u, cross(w, u), w])


@functools.cache
def _circle(around: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    return np.cos(a), np.sin(a)


def lathe(start, end, radii, t, *, around: int = 24, section=(1.0, 1.0, 1.0)) -> Mesh:
    """Surface of revolution about ``start -> end``: ring ``k`` at fraction ``t[k]`` with radius ``radii[k]``."""
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    u, v, w = frame_of(end - start)
    a = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    ring = np.cos(a)[:, None] * u + np.sin(a)[:, None] * v  # (around, 3)
    centre = start + np.asarray(t, dtype=float)[:, None] * (end - start)  # (rings, 3)
    radial = np.asarray(radii, dtype=float)[:, None, None] * ring[None] * np.asarray(section, dtype=float)
    pos = (centre[:, None, :] + radial).reshape(-1, 3)
    idx = _grid_indices(len(t), around)
    return Mesh(pos, vertex_normals(pos, idx), idx)


def ovoid(
    start,
    end,
    radius: float,
    *,
    roundness: float = 2.0,
    taper: float = 1.0,
    section=(1.0, 1.0, 1.0),
    around: int = 24,
    along: int = 16,
) -> Mesh:
    """A rounded segment spanning exactly ``start`` to ``end`` (see the module docstring)."""
    k = np.arange(along + 1)
    t = 0.5 - 0.5 * np.cos(np.pi * k / along)  # rings crowd at the rounded ends
    return lathe(start, end, ovoid_radius(t, radius, roundness, taper), t, around=around, section=section)


def ovoid_radius(t, radius: float, roundness: float, taper: float) -> np.ndarray:
    """The ovoid's radius at fractions ``t`` of its length: a superellipse, tapering towards the end."""
    s = np.abs(2.0 * np.asarray(t, dtype=float) - 1.0)
    return radius * np.clip(1.0 - s**roundness, 0.0, None) ** (1.0 / roundness) * (1.0 + (taper - 1.0) * t)


@functools.cache
def _unit_sphere(around: int, along: int) -> Mesh:
    return ovoid(np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]), 1.0, around=around, along=along)


def sphere(centre, radius: float, *, section=(1.0, 1.0, 1.0), around: int = 20, along: int = 12) -> Mesh:
    c = np.asarray(centre, dtype=float)
    if tuple(section) != (1.0, 1.0, 1.0):
        axis = np.array([0.0, 0.0, radius])
        return ovoid(c - axis, c + axis, radius, section=section, around=around, along=along)
    unit = _unit_sphere(around, along)
    return Mesh(unit.positions * radius + c, unit.normals, unit.indices)


def _band(origin, frame, p0, p1, around: int) -> Mesh:
    """A conical band between profile points ``(axial, radial)`` p0 and p1 (metres), analytic normals."""
    u, v, w = frame
    cos, sin = _circle(around)
    radial = cos[:, None] * u + sin[:, None] * v  # (around, 3)
    (z0, r0), (z1, r1) = p0, p1
    n = (z1 - z0) * radial - (r1 - r0) * w
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    pos = np.concatenate([origin + z0 * w + r0 * radial, origin + z1 * w + r1 * radial])
    return Mesh(pos, np.concatenate([n, n]), _grid_indices(2, around))


def arrow(tail, head, radius: float, *, head_fraction: float = 0.28, around: int = 16) -> Mesh:
    """A shaft and a cone from ``tail`` to ``head`` (the tip)."""
    tail = np.asarray(tail, dtype=float)
    d = np.asarray(head, dtype=float) - tail
    length = float(np.sqrt(d @ d))
    frame = frame_of(d if length > 0 else (0.0, 0.0, 1.0))
    h = min(head_fraction * length, 6.0 * radius)
    z = length - h
    profile = [(0.0, 0.0), (0.0, radius), (z, radius), (z, 2.4 * radius), (length, 0.0)]
    return merge([_band(tail, frame, profile[i], profile[i + 1], around) for i in range(4)])[0]


def disc(centre, normal, radius: float, *, around: int = 32) -> Mesh:
    """A flat disc facing ``normal``."""
    u, v, w = frame_of(normal)
    a = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    rim = np.asarray(centre) + radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    pos = np.vstack([centre, rim])
    idx = np.stack([np.zeros(around, int), 1 + np.arange(around), 1 + (np.arange(around) + 1) % around], -1)
    return Mesh(pos, np.broadcast_to(w, pos.shape).copy(), idx)


def polygon(points, normal) -> Mesh:
    """A convex polygon (points in order) as a triangle fan."""
    pts = np.asarray(points, dtype=float)
    n = len(pts)
    idx = np.stack([np.zeros(n - 2, int), np.arange(1, n - 1), np.arange(2, n)], -1)
    return Mesh(pts, np.broadcast_to(np.asarray(normal, float), pts.shape).copy(), idx)


def cuboid(centre, half, frame=np.eye(3)) -> Mesh:
    """A box of half-extents ``half`` along the rows of ``frame`` (flat faces: 4 vertices each, so
    every edge is a crease)."""
    c, h, f = np.asarray(centre, float), np.asarray(half, float), np.asarray(frame, float)
    pos, nrm, idx = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = sign * f[axis]
            a, b = f[(axis + 1) % 3] * h[(axis + 1) % 3], f[(axis + 2) % 3] * h[(axis + 2) % 3]
            centre_face = c + n * h[axis]
            quad = [centre_face - a - b, centre_face + a - b, centre_face + a + b, centre_face - a + b]
            if sign < 0:
                quad = quad[::-1]  # counter-clockwise seen from outside
            base = len(pos)
            pos += quad
            nrm += [n] * 4
            idx += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return Mesh(np.array(pos), np.array(nrm), np.array(idx, dtype=np.int64))


def cuboid_edges(box: Mesh) -> np.ndarray:
    """The 12 edges ``(12, 2, 3)`` of a :func:`cuboid` (its faces are consecutive quads)."""
    quads = box.positions.reshape(6, 4, 3)
    seg = np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2, 3)  # each edge twice
    _, keep = np.unique(np.round(seg.mean(axis=1), 7), axis=0, return_index=True)  # a box's edges have distinct middles
    return seg[np.sort(keep)]
