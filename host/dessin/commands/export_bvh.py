"""``dessin export bvh POSE -o FILE.bvh``: a pose as BVH (layout: dessin.formats.bvh)."""

from __future__ import annotations

from dessin.commands.export import register_pose_format


def register(formats) -> None:
    register_pose_format(
        formats, "bvh", "a pose as BVH (one node per body, ZXY channels; Blender: Up Z, Forward Y)", "dessin.formats.bvh"
    )
