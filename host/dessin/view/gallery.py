"""The README's gallery: every shipped scenario before and after its suggestion, in both styles.

``dessin render --gallery DIR`` writes ``DIR/<scenario>-before-<style>.png``
(the scenario as the paper poses it) and ``DIR/<scenario>-after-<style>.png``
(the suggestion over the ghosted input) for the shaded and outline styles, at
a size that keeps the files small. The suggestions come from the default
optimizer, so after the optimizer changes one command remakes the pictures.
"""

from __future__ import annotations

from pathlib import Path

from dessin.model.pose import load_pose, scenario_names
from dessin.optimize.methods import Optimizer
from dessin import atomic
from dessin.view import png
from dessin.view.picture import picture
from dessin.view.render import STYLES

SIZE = (640, 360)
PNG_LEVEL = 9  # the pictures are written once and downloaded often: the smallest zlib output


def gallery(folder, names=None, size=SIZE, log=None) -> list[Path]:
    """Write the gallery into ``folder`` (made if missing, in a folder that exists: dessin.atomic's
    rule); the files written, in order."""
    folder = atomic.make_folder(folder)
    written = []
    optimizer = Optimizer()
    for name in names or scenario_names():
        before = load_pose(name)
        after = optimizer.suggest(before).pose
        for style in STYLES:
            for stage, suggested in (("before", None), ("after", after)):
                path = folder / f"{name}-{stage}-{style}.png"
                png.write(path, picture(before, suggested, size=size, style=style), level=PNG_LEVEL)
                written.append(path)
        if log is not None:
            log(f"{name}: {before.name}")
    return written
