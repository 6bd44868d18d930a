"""The simulated doll's mechanics, read from its doll file by the simulator itself.

What the physical doll is, as the doll file (``format = "dessin.doll/1"``)
describes it: each ``[[servo]]`` turns one joint about one joint-frame axis
(``joint``, ``axis``), a joint's servos form a chain from the parent body
outwards (``order``; the joint's rotation is the product of their rotations,
first servo leftmost), and ``direction`` (+1/-1) with ``zero_ticks`` relates
Present Position to the servo's angle: ``angle = direction * (ticks -
zero_ticks) * 2 pi / ticks_per_turn`` (the servo model's, from the servo
models' table).  ``limits_deg`` is where the joint stops (a
servo without it has no stop the simulator knows of).  Defaults as the format
gives them: order 1, direction 1, zero_ticks half a turn.

This module is the simulator's own reading of that contract, written apart
from the host's (scipy's rotations, a numerical nearest fit), so a test that
compares the host's reading of the doll with :meth:`DollMechanics.joints_zxy`
compares two implementations, not one with itself.  Joint angles are the pose
files' ZXY intrinsic Euler angles, ``R = Rz(z) Rx(x) Ry(y)``, in radians.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from dessin import servo_models


@dataclass(frozen=True)
class ServoMount:
    """One servo as the doll file places it."""

    id: int
    joint: str
    axis: str  # "x" | "y" | "z"
    order: int
    direction: int
    zero_ticks: int
    limits_rad: tuple[float, float]
    ticks_per_turn: int

    @property
    def rad_per_tick(self) -> float:
        return 2 * math.pi / self.ticks_per_turn


class DollMechanics:
    """The doll's joints from its servos' Present Position, and the hand's inverse."""

    def __init__(self, mounts: list[ServoMount]):
        self.mounts = mounts  # bus order (the file's)
        self.chains: dict[str, list[int]] = {}  # joint -> servo indices, from the body outwards
        for k in sorted(range(len(mounts)), key=lambda k: (mounts[k].joint, mounts[k].order)):
            self.chains.setdefault(mounts[k].joint, []).append(k)

    @classmethod
    def from_file(cls, path) -> "DollMechanics":
        path = Path(path)
        try:
            spec = tomllib.loads(path.read_text())
            turns = [servo_models.model(str(s["model"])).ticks_per_turn for s in spec.get("servo", [])]
            mounts = [ServoMount(int(s["id"]), str(s["joint"]), str(s["axis"]).lower(), int(s.get("order", 1)),
                                 int(s.get("direction", 1)), int(s.get("zero_ticks", turn // 2)),
                                 tuple(math.radians(float(v)) for v in s.get("limits_deg", (-180, 180))), turn)
                      for s, turn in zip(spec.get("servo", []), turns)]
        except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path}: cannot read the doll's servos ({e})") from None
        return cls(mounts)

    # ------------------------------------------------------------ reading
    def servo_angles(self, ticks) -> np.ndarray:
        """Present Position (any turn) -> each servo's joint-axis angle (rad), within half a turn of 0."""
        a = np.array([m.direction * (t - m.zero_ticks) * m.rad_per_tick for m, t in zip(self.mounts, ticks)])
        return (a + np.pi) % (2 * np.pi) - np.pi

    def rotations(self, ticks) -> dict[str, Rotation]:
        """Each joint's rotation from its servos' angles."""
        q = self.servo_angles(ticks)
        return {joint: Rotation.from_euler(self._seq(idx), q[idx]) for joint, idx in self.chains.items()}

    def joints_zxy(self, ticks, reference: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Each joint's ZXY angles (rad): of the two equivalent triples, the one nearest ``reference``
        (that joint's last hand-set angles, default 0)."""
        out = {}
        for joint, rot in self.rotations(ticks).items():
            first = _euler(rot, "ZXY")
            second = np.array([first[0] + np.pi, np.pi - first[1], first[2] + np.pi])
            ref = np.zeros(3) if reference is None or joint not in reference else np.asarray(reference[joint])
            cands = [ref + _wrap(c - ref) for c in (first, second)]
            out[joint] = min(cands, key=lambda c: float(np.sum((c - ref) ** 2)))
        return out

    # ------------------------------------------------------------ the hand
    def hand_ticks(self, joints_zxy: dict[str, np.ndarray], present_ticks) -> np.ndarray:
        """Present Position for every servo so each joint takes ``joints_zxy`` as nearly as its chain
        can (inside its limits), each servo moved the short way from ``present_ticks``."""
        present = np.asarray(present_ticks, dtype=float)
        now = self.servo_angles(present)
        target = now.copy()
        for joint, idx in self.chains.items():
            if joint in joints_zxy:
                want = Rotation.from_euler("ZXY", np.asarray(joints_zxy[joint], dtype=float))
                target[idx] = self._chain_angles(idx, want, now[idx])
        direction = np.array([m.direction for m in self.mounts], dtype=float)
        rad_per_tick = np.array([m.rad_per_tick for m in self.mounts])
        return np.rint(present + direction * _wrap(target - now) / rad_per_tick).astype(np.int64)

    def _chain_angles(self, idx: list[int], want: Rotation, now: np.ndarray) -> np.ndarray:
        seq = self._seq(idx)
        lo = np.array([self.mounts[k].limits_rad[0] for k in idx])
        hi = np.array([self.mounts[k].limits_rad[1] for k in idx])
        if len(idx) == 3:  # a full gimbal: exact, two solutions
            a = _euler(want, seq)
            cands = [a, np.array([a[0] + np.pi, np.pi - a[1], a[2] + np.pi])]
        else:  # fewer axes than a rotation has: the nearest reachable, by a numerical fit
            def misfit(q):
                return float(np.sum((Rotation.from_euler(seq, q).as_matrix() - want.as_matrix()) ** 2))
            # from where the joint is and from the full gimbal's angles with the missing axes dropped
            starts = [now, _euler(want, seq + "".join(a for a in "XYZ" if a not in seq))[:len(idx)]]
            cands = [minimize(misfit, s, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-12}).x
                     for s in starts]
            best = min(misfit(c) for c in cands)
            cands = [c for c in cands if misfit(c) <= best + 1e-9]
        cands = [np.clip(now + _wrap(c - now), lo, hi) for c in cands]
        # the one whose joint comes nearest the wish; then the least travel
        return min(cands, key=lambda c: (round(_angle(Rotation.from_euler(seq, c), want), 6),
                                         float(np.sum((c - now) ** 2))))

    def _seq(self, idx: list[int]) -> str:
        return "".join(self.mounts[k].axis.upper() for k in idx)  # upper case: intrinsic (moving) axes


def _euler(rot: Rotation, seq: str) -> np.ndarray:
    """Euler angles; at gimbal lock scipy warns and still returns a valid triple (the third angle 0)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return rot.as_euler(seq)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _angle(r1: Rotation, r2: Rotation) -> float:
    return float((r1.inv() * r2).magnitude())
