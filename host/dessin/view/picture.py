"""One call from poses to a picture: scene, camera, headless context, pixels.

:func:`picture` is what ``dessin render`` and the tests use. The EGL context
and the renderer are made once per process and reused (context creation is
the slow part: ~0.3 s on llvmpipe; a picture is then tens of milliseconds).
"""

from __future__ import annotations

import functools

import numpy as np

from dessin.view import camera as cameras
from dessin.model.pose import Pose
from dessin.view.render import Renderer, headless
from dessin.optimize.objective import pose_statics
from dessin.view.drawables import Drawing, build_drawing


@functools.cache
def shared_renderer() -> Renderer:
    return Renderer(headless())


def scene_for(pose: Pose, suggested: Pose | None = None, *, ghost: bool = True, statics: bool = True) -> Drawing:
    shown = suggested if suggested is not None else pose
    return build_drawing(pose, suggested, ghost=ghost, statics=pose_statics(pose, shown) if statics else None)


def camera_for(scene: Drawing, view: str, size) -> cameras.Camera:
    """A named view framing the figure and its floor marks."""
    box = scene.bounds.copy()
    box[0, 2] = min(box[0, 2], scene.floor_z)
    if len(scene.support):
        box[0, :2] = np.minimum(box[0, :2], scene.support[:, :2].min(0))
        box[1, :2] = np.maximum(box[1, :2], scene.support[:, :2].max(0))
    return cameras.fit(box, view, size[0] / size[1])


def picture(
    pose: Pose,
    suggested: Pose | None = None,
    *,
    camera: str = "three-quarter",
    size=(1280, 720),
    style: str = "shaded",
    ghost: bool = True,
    statics: bool = True,
    legend: bool = True,
) -> np.ndarray:
    """``(H, W, 3)`` uint8 picture of ``pose`` (ghosted under ``suggested`` if given).

    With statics (the pose has contacts) the shaded style gets the effort legend."""
    scene = scene_for(pose, suggested, ghost=ghost, statics=statics)
    image = shared_renderer().image(scene, camera_for(scene, camera, size), size, style)
    if legend and style == "shaded" and scene.has_effort:
        from dessin.view.legend import draw_legend

        image = draw_legend(image)
    return image
