"""Left and right: the sides' names and the sagittal mirror, in one place.

A body or joint on a side ends in ``_l`` or ``_r``; one in the middle has no
suffix. The mirror is the reflection through the sagittal (XZ) plane: a point's
or direction's Y negates (:data:`SAGITTAL`), and a joint's ZXY angles
(z, x, y) become (-z, -x, y) (:data:`ANGLES_ZXY`): turns about Z and X reverse
in the mirror, turns about Y (flexion) do not.
"""

from __future__ import annotations

import numpy as np

SIDES = ("l", "r")
SAGITTAL = np.array([1.0, -1.0, 1.0])  # a point or direction in the mirror
ANGLES_ZXY = np.array([-1.0, -1.0, 1.0])  # a joint's ZXY angles in the mirror


def side(name: str) -> str | None:
    """``"l"``, ``"r"`` or None (the middle)."""
    return name[-1] if name[-2:] in ("_l", "_r") else None


def stem(name: str) -> str:
    """The name without its side: ``knee_l`` -> ``knee``; a middle name unchanged."""
    return name[:-2] if side(name) else name


def on_side(stem_name: str, s: str | None) -> str:
    """``stem_name`` on side ``s`` (None: the middle)."""
    return f"{stem_name}_{s}" if s else stem_name


def other(name: str) -> str:
    """The mirror image's name: ``hand_l`` <-> ``hand_r``; a middle name unchanged."""
    s = side(name)
    return on_side(stem(name), {"l": "r", "r": "l"}[s]) if s else name


def left_of(name: str) -> str:
    """The left side's name for ``name`` (data files describe the left side; the right is its mirror)."""
    return on_side(stem(name), "l") if side(name) else name
