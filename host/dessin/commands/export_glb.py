"""``dessin export glb POSE -o FILE.glb``: the posed mannequin as glTF 2.0 binary (dessin.formats.gltf)."""

from __future__ import annotations

from dessin.commands.export import register_pose_format


def register(formats) -> None:
    register_pose_format(formats, "glb", "the posed mannequin as glTF 2.0 binary (one node per body)", "dessin.formats.gltf")
