"""Run by real Blender (the bpy wheel) for ``python -m dessin.benchmarks.live``: installs the add-on
zip (argv 1), connects to dessin serve (argv 2), then calls the add-on's timer function and updates
the scene as Blender's event loop would (bpy has none) and prints ``MOVED <monotonic seconds>`` each time the armature's
left hand moved, until stdin closes. CLOCK_MONOTONIC is the machine's, so the benchmark compares it
with its own clock."""

import sys
import threading
import time

import bpy

bpy.ops.preferences.addon_install(filepath=sys.argv[1])
bpy.ops.preferences.addon_enable(module="dessin_blender")
addon = sys.modules["dessin_blender"]
bpy.ops.dessin.connect(address=sys.argv[2])
arm = bpy.data.objects["dessin"]
stop = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()


def hand():
    return (arm.matrix_world @ arm.pose.bones["hand_l"].head).copy()


last = hand()
print("READY", flush=True)
while not stop.is_set():
    interval = addon.tick()
    bpy.context.view_layer.update()  # what Blender's event loop does before it draws
    now = hand()
    if (now - last).length > 0.01:
        print(f"MOVED {time.monotonic():.6f}", flush=True)
        last = now
    time.sleep(interval)
