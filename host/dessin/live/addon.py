"""The Blender add-on ``dessin_blender`` (package data, data/blender/) as the zip Blender installs."""

from __future__ import annotations

import io
import zipfile
from importlib import resources

ADDON = "dessin_blender"


def addon_zip() -> bytes:
    """The add-on's folder as a zip whose top folder is the module, as Blender's installer wants."""
    folder = resources.files("dessin").joinpath(f"data/blender/{ADDON}")
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for item in sorted(folder.iterdir(), key=lambda f: f.name):
            if item.name.endswith(".py"):
                z.writestr(f"{ADDON}/{item.name}", item.read_bytes())
    return out.getvalue()
