"""Runs inside real Blender (the bpy wheel): the steps tests/live/test_blender.py asks for, one
JSON command a line on stdin, one ``RESULT {...}`` line each on stdout. It measures Blender's own
evaluation (pose bone matrices, the evaluated mesh, Blender's BVH importer), not the add-on's maths."""

import json
import sys
import traceback

import bpy
from mathutils import Matrix


def heads(name):
    obj = bpy.data.objects[name]
    return {pb.name: list(obj.matrix_world @ pb.head) for pb in obj.pose.bones}


def world_rotations(name):
    """Each body's world rotation as Blender poses it: pose matrix times the rest orientation's inverse."""
    obj = bpy.data.objects[name]
    return {pb.name: [list(r) for r in pb.matrix.to_3x3() @ pb.bone.matrix_local.to_3x3().transposed()]
            for pb in obj.pose.bones}


def addon():
    return sys.modules["dessin_blender"]


def install(zip):
    bpy.ops.preferences.addon_install(filepath=zip)
    bpy.ops.preferences.addon_enable(module="dessin_blender")
    return {"enabled": "dessin_blender" in bpy.context.preferences.addons, "version": bpy.app.version_string,
            "panel": hasattr(bpy.types, "DESSIN_PT_panel")}


def connect(address):
    result = bpy.ops.dessin.connect(address=address)
    interval = addon().tick()  # what Blender's timer loop would call next (bpy has no event loop)
    return {"result": sorted(result), "timer": bpy.app.timers.is_registered(addon().tick), "interval": interval,
            "objects": sorted(o.name for o in bpy.data.objects)}


def sync():
    return {"result": sorted(bpy.ops.dessin.sync()), "heads": heads("dessin")}


def suggest():
    return {"result": sorted(bpy.ops.dessin.suggest()), "heads": heads("dessin suggestion")}


def bvh_heads(path):
    before = set(bpy.data.objects.keys())
    bpy.ops.import_anim.bvh(filepath=path, axis_forward="Y", axis_up="Z", global_scale=1.0, rotate_mode="NATIVE")
    (name,) = set(bpy.data.objects.keys()) - before
    bpy.context.scene.frame_set(1)
    return {"heads": heads(name)}


def skin():
    """The mesh as Blender evaluates it, against each vertex moved rigidly with its group's bone."""
    arm, mesh = bpy.data.objects["dessin"], bpy.data.objects["dessin mesh"]
    groups = {g.index: g.name for g in mesh.vertex_groups}
    evaluated = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    worst, weights = 0.0, set()
    for v, ev in zip(mesh.data.vertices, evaluated.vertices):
        (g,) = v.groups  # exactly one group per vertex
        weights.add(round(g.weight, 6))
        pb = arm.pose.bones[groups[g.group]]
        moved = pb.matrix @ pb.bone.matrix_local.inverted() @ v.co
        worst = max(worst, (moved - ev.co).length)
    return {"groups": sorted(groups.values()), "weights": sorted(weights), "worst_m": worst,
            "modifier": [m.object.name for m in mesh.modifiers if m.type == "ARMATURE"], "parent": mesh.parent.name}


def keyframe():
    frame = bpy.context.scene.frame_current
    return {"result": sorted(bpy.ops.dessin.keyframe()), "frame": frame, "next": bpy.context.scene.frame_current}


def frame(n):
    bpy.context.scene.frame_set(n)
    return {"heads": heads("dessin")}


def edit_send(local):
    """An artist's edit: each named bone turned so its joint's rotation in its parent body is
    ``local`` (3x3, dessin's frame), parents first, then Send to doll."""
    arm = bpy.data.objects["dessin"]
    bpy.context.scene.dessin.follow = False  # the edit must not be overwritten before it is sent
    for pb in arm.pose.bones:  # bones are in the model's order: parents first
        if pb.name not in local:
            continue
        parent = pb.parent.matrix.to_3x3() @ pb.parent.bone.matrix_local.to_3x3().transposed()
        rotation = parent @ Matrix(local[pb.name]) @ pb.bone.matrix_local.to_3x3()
        pb.matrix = Matrix.LocRotScale(pb.matrix.translation, rotation, None)
        bpy.context.view_layer.update()
    result = bpy.ops.dessin.send()
    return {"result": sorted(result), "world": world_rotations("dessin")}


COMMANDS = {"install": install, "connect": connect, "sync": sync, "suggest": suggest, "bvh_heads": bvh_heads,
            "skin": skin, "keyframe": keyframe, "frame": frame, "edit_send": edit_send}

for line in sys.stdin:
    msg = json.loads(line)
    try:
        out = COMMANDS[msg.pop("cmd")](**msg)
    except Exception:
        out = {"exception": traceback.format_exc()}
    print("RESULT " + json.dumps(out), flush=True)
