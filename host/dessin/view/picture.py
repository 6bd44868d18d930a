"""One call from poses to a picture: scene, camera, headless context, pixels.

:func:`picture` is what ``dessin render`` and the tests use; :func:`sheet` puts
the five named views of one scene into one picture. The EGL context and the
renderer are made once per process and reused (context creation is the slow
part: ~0.3 s on llvmpipe; a picture is then tens of milliseconds).
"""

from __future__ import annotations

import functools

import numpy as np

from dessin.model.pose import Pose
from dessin.view.render import Renderer, headless
from dessin.optimize.objective import pose_statics
from dessin.view.drawables import TARGET_RGBA, Drawing, build_drawing
from dessin.view.framing import camera_for

SHEET_VIEWS = ("front", "side", "back", "three-quarter", "top")


@functools.cache
def shared_renderer() -> Renderer:
    return Renderer(headless())


def scene_for(pose: Pose, suggested: Pose | None = None, *, ghost: bool = True, statics: bool = True) -> Drawing:
    shown = suggested if suggested is not None else pose
    return build_drawing(pose, suggested, ghost=ghost, statics=pose_statics(pose, shown) if statics else None, show_statics=statics)


def picture(
    pose: Pose,
    suggested: Pose | None = None,
    *,
    camera: str = "three-quarter",
    size=(1280, 720),
    style: str = "shaded",
    ghost: bool = True,
    statics: bool = True,
    grid: bool | None = None,
    legend: bool = True,
) -> np.ndarray:
    """``(H, W, 3)`` uint8 picture of ``pose`` (ghosted under ``suggested`` if given).

    ``grid``: the floor grid; by default in the shaded style only (line art has none unless
    asked). With statics (the pose has contacts) the shaded style gets the effort legend; a pose
    with targets gets the target's legend entry in both styles."""
    scene = scene_for(pose, suggested, ghost=ghost, statics=statics)
    image = shared_renderer().image(scene, camera_for(scene, camera, size), size, style, grid)
    return _with_legend(image, scene, style) if legend else image


def _with_legend(image: np.ndarray, scene: Drawing, style: str) -> np.ndarray:
    """``image`` with the legend its scene needs: the effort bar (shaded, statics known), the target entry."""
    from dessin.view.legend import INK, draw_legend

    effort = style == "shaded" and scene.has_effort
    target = (TARGET_RGBA if style == "shaded" else INK / 255.0) if len(scene.target_lines) else None
    return draw_legend(image, effort=effort, target_rgb=target) if effort or target is not None else image


def sheet(pose: Pose, suggested: Pose | None = None, *, size=(1280, 720), style: str = "shaded", ghost: bool = True, statics: bool = True, grid: bool | None = None, legend: bool = True) -> np.ndarray:
    """The five named views of one scene in one ``(H, W, 3)`` picture: front, side and back
    above, three-quarter (twice as wide) and top below, each labelled."""
    from dessin.view.legend import draw_text

    width, height = int(size[0]), int(size[1])
    w, h = width // 3, height // 2  # the last column and row take what the division leaves
    scene = scene_for(pose, suggested, ghost=ghost, statics=statics)
    renderer = shared_renderer()
    out = np.full((height, width, 3), 255, dtype=np.uint8)
    tiles = [("front", 0, 0, w, h), ("side", 0, w, w, h), ("back", 0, 2 * w, width - 2 * w, h),
             ("three-quarter", h, 0, 2 * w, height - h), ("top", h, 2 * w, width - 2 * w, height - h)]
    scale = max(1, round(h / 240))
    for view, y, x, tw, th in tiles:
        out[y : y + th, x : x + tw] = renderer.image(scene, camera_for(scene, view, (tw, th)), (tw, th), style, grid)
        draw_text(out, view, x + 6 * scale, y + 6 * scale, scale)
    out[h - 1 : h + 1] = 160  # the tiles' borders, in grey (no colour in line art)
    for x in (w, 2 * w):
        out[:h, x - 1 : x + 1] = 160
    out[h:, 2 * w - 1 : 2 * w + 1] = 160
    if legend:
        out[h:, : 2 * w] = _with_legend(out[h:, : 2 * w], scene, style)
    return out
