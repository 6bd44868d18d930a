"""Shared helpers of the view tests: poses and figure masks from real renders."""

from __future__ import annotations

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.model.pose import Contact, Pose


def standing(**joints_deg) -> Pose:
    """The zero pose on the floor, with some joints bent (degrees, ZXY)."""
    model = default_model()
    p = Pose.zero(model)
    for name, zxy in joints_deg.items():
        p.joints[model.joint_index(name)] = np.deg2rad(zxy)
    p.contacts = [Contact("foot_l", np.array([0.0, 0.0, 1.0])), Contact("foot_r", np.array([0.0, 0.0, 1.0]))]
    return p


def figure_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the mannequin's warm wood colour in a shaded render.

    Everything else in the picture (background, grid, shadow, joint balls,
    arrows, support polygon) is grey, blue or green, so red clearly above
    blue marks the figure.
    """
    img = image.astype(int)
    return (img[..., 0] - img[..., 2]) > 25


def bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


@pytest.fixture(scope="session")
def renderer():
    from dessin.view.picture import shared_renderer

    return shared_renderer()
