"""The legend of a picture: the effort colour bar, and the target mark.

Drawn into the finished pixels (after OpenGL), in the lower left corner:
the word "effort", the ramp of :func:`dessin.model.strength.effort_color` and the
ticks 0, 50 % and 100 % of each joint's strength; above it, when the pose
holds targets, the target's mark (a diamond on a cross, as the picture draws
it) and the word "target". The glyphs are a 5x7 bitmap font in
``data/font5x7.txt``, scaled by whole pixels. The ink is grey, so line art
stays colourless.
"""

from __future__ import annotations

import functools
from importlib import resources

import numpy as np

from dessin.model.strength import effort_color

INK = np.array([40, 40, 40], dtype=np.uint8)


@functools.cache
def _font() -> dict[str, np.ndarray]:
    lines = [ln for ln in resources.files("dessin").joinpath("data/font5x7.txt").read_text().splitlines() if not ln.startswith("#") or set(ln) <= {"#", "."}]
    glyphs, k = {}, 0
    while k + 7 < len(lines):
        ch = lines[k]
        glyphs[ch] = np.array([[c == "#" for c in row] for row in lines[k + 1 : k + 8]])
        k += 8
    return glyphs


def draw_text(img: np.ndarray, text: str, x: int, y: int, scale: int) -> None:
    """``text`` in the 5x7 font into ``img`` (in place), top left at pixel (x, y)."""
    font = _font()
    for ch in text:
        g = font.get(ch)
        if g is not None:
            big = np.kron(g, np.ones((scale, scale), dtype=bool))
            h, w = big.shape
            region = img[y : y + h, x : x + w]
            region[big[: region.shape[0], : region.shape[1]]] = INK
        x += 6 * scale


def draw_legend(image: np.ndarray, *, effort: bool = True, target_rgb=None) -> np.ndarray:
    """A copy of ``image`` ((H, W, 3) uint8) with the legend in its lower left corner: the effort
    bar when ``effort``, the target entry in ``target_rgb`` (0-1) when given."""
    img = image.copy()
    h, w = img.shape[:2]
    s = max(1, round(h / 360))  # glyph pixel size
    bar_w, bar_h = 60 * s, 6 * s
    x0, y0 = 10 * s, h - 30 * s
    if x0 + bar_w + 20 * s > w or y0 < 40 * s:
        return img  # too small a picture for a legend
    if effort:
        _effort_bar(img, x0, y0, bar_w, bar_h, s)
    if target_rgb is not None:
        _target_entry(img, x0, y0 - 24 * s if effort else y0, s, np.asarray(np.asarray(target_rgb)[:3] * 255, dtype=np.uint8))
    return img


def _effort_bar(img, x0: int, y0: int, bar_w: int, bar_h: int, s: int) -> None:
    w = img.shape[1]
    draw_text(img, "effort", x0, y0 - 10 * s, s)
    ramp = (effort_color(np.linspace(0.0, 1.0, bar_w)) * 255).astype(np.uint8)
    img[y0 : y0 + bar_h, x0 : x0 + bar_w] = ramp[None]
    img[y0 - 1, x0 - 1 : x0 + bar_w + 1] = INK
    img[y0 + bar_h, x0 - 1 : x0 + bar_w + 1] = INK
    img[y0 - 1 : y0 + bar_h + 1, x0 - 1] = INK
    img[y0 - 1 : y0 + bar_h + 1, x0 + bar_w] = INK
    for frac, label in ((0.0, "0"), (0.5, "50%"), (1.0, "100%")):
        tx = x0 + int(frac * (bar_w - 1))
        img[y0 + bar_h : y0 + bar_h + 2 * s, tx] = INK
        width = len(label) * 6 * s - s
        draw_text(img, label, min(max(tx - width // 2, 0), w - width), y0 + bar_h + 3 * s, s)


def _target_entry(img, x0: int, y0: int, s: int, rgb: np.ndarray) -> None:
    """The target's mark (a diamond on a vertical line, 9 glyph pixels tall) and the word "target"."""
    r = 3 * s  # the diamond's half size
    cx, cy = x0 + 2 * r, y0 + r
    for k in range(-r, r + 1):
        dx = r - abs(k)
        img[cy + k, [cx - dx, cx + dx]] = rgb
    img[cy - 2 * r : cy + 2 * r + 1, cx] = rgb
    draw_text(img, "target", cx + 2 * r + 2 * s, cy - 3 * s, s)
