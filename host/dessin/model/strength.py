"""Joint strengths and effort ratios for the effort colour.

A joint's *effort* is the magnitude of its whole torque, ``|torque + passive|``
(N m, the statics' generalized torques, docs/DESIGN.md), divided by its strength
(N m, ``data/strength.toml``, sources there). 0 is a relaxed joint, 1 is at
its strength.
"""

from __future__ import annotations

import functools
import tomllib
from importlib import resources

import numpy as np

from dessin.model import sides
from dessin.model.body import BodyModel


def _kind(joint: str) -> str:
    return sides.stem(joint)


@functools.cache
def _data() -> dict:
    text = resources.files("dessin").joinpath("data/strength.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def joint_strengths(model: BodyModel) -> np.ndarray:
    """``(18,)`` N m, in the model's joint order."""
    d = _data()
    scale = d["model_mass"] / d["reference_mass"]
    return np.array([scale * float(np.mean(d["joint"][_kind(j)]["nm"])) for j in model.joint_names])


def effort_ratio(model: BodyModel, torque, passive=None) -> np.ndarray:
    """``(..., 18)`` effort over strength from torques ``(..., 18, 3)``."""
    total = np.asarray(torque, dtype=float)
    if passive is not None:
        total = total + np.asarray(passive, dtype=float)
    return np.linalg.norm(total, axis=-1) / joint_strengths(model)


# Effort colour ramp: relaxed blue-grey, then amber, then red at full strength.
_RAMP_AT = np.array([0.0, 0.15, 0.5, 1.0])
_RAMP = np.array([[0.52, 0.58, 0.66], [0.45, 0.72, 0.55], [0.98, 0.74, 0.18], [0.90, 0.12, 0.10]])


def effort_color(ratio) -> np.ndarray:
    """``(..., 3)`` RGB for effort ratios (clipped to [0, 1])."""
    r = np.clip(np.asarray(ratio, dtype=float), 0.0, 1.0)
    return np.stack([np.interp(r, _RAMP_AT, _RAMP[:, k]) for k in range(3)], axis=-1)
