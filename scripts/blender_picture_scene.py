"""Run by real Blender (the bpy wheel) for scripts/blender-picture: the add-on connected to
`dessin serve --sim` (argv: add-on zip, address, output PNG), the doll's pose on the armature
`dessin` and a suggestion on `dessin suggestion` beside it, rendered by Workbench."""

import math
import sys

import bpy
from mathutils import Vector

zip_path, address, out = sys.argv[1:4]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_install(filepath=zip_path)
bpy.ops.preferences.addon_enable(module="dessin_blender")
bpy.ops.dessin.connect(address=address)
bpy.ops.dessin.suggest()
scene = bpy.context.scene
scene.frame_set(1)
bpy.ops.dessin.keyframe()
suggestion = bpy.data.objects["dessin suggestion"]
suggestion.location = (0.0, -1.0, 0.0)  # beside the doll's figure, to its right


def label(text, at, size=0.09):
    curve = bpy.data.curves.new(text, "FONT")
    curve.body, curve.size, curve.align_x = text, size, "CENTER"
    obj = bpy.data.objects.new(text, curve)
    obj.location = at
    obj.rotation_euler = (math.radians(90), 0.0, math.radians(90))  # upright, facing +X (the camera)
    obj.data.materials.append(bpy.data.materials.get("dessin label") or bpy.data.materials.new("dessin label"))
    obj.data.materials[0].diffuse_color = (0.15, 0.15, 0.18, 1.0)
    scene.collection.objects.link(obj)


label("armature 'dessin': the doll, live", (0.3, 0.0, 1.78))
label("'dessin suggestion'", (0.3, -1.0, 1.78))
floor = bpy.data.meshes.new("floor")
floor.from_pydata([(-2, -3, 0), (2, -3, 0), (2, 2, 0), (-2, 2, 0)], [], [(0, 1, 2, 3)])
floor_obj = bpy.data.objects.new("floor", floor)
floor.materials.append(bpy.data.materials.new("floor"))
floor.materials[0].diffuse_color = (1.0, 1.0, 1.0, 1.0)
scene.collection.objects.link(floor_obj)

cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(cam)
cam.location = (4.2, 1.6, 1.7)
target = Vector((0.0, -0.5, 0.95))
cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
cam.data.lens = 42
scene.camera = cam

scene.render.engine = "BLENDER_WORKBENCH"
scene.display.shading.light = "STUDIO"
scene.display.shading.color_type = "MATERIAL"
scene.display.shading.show_shadows = True
scene.display.shading.show_cavity = True
scene.display.shading.show_object_outline = True
scene.world = bpy.data.worlds.new("world")
scene.world.color = (0.95, 0.95, 0.96)
scene.render.resolution_x, scene.render.resolution_y = 1280, 720
scene.render.film_transparent = False
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
bpy.ops.dessin.disconnect()
print("wrote", out)
