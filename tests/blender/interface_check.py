# Run inside Blender's interface (not background mode): the add-on as a user
# meets it, for a person to look at, since CTest runs Blender in background
# mode only. Needs a display; on a machine without one, Debian's xvfb:
#
#   SPRUNE_CLI=build/sprune xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup BLANK.blend \
#       --python tests/blender/interface_check.py -- src/blender build/python PLANT.ply OUT
#
# (BLANK.blend: any saved .blend, so that no splash screen covers the window;
# PLANT.ply: e.g. `sprune generate plant --leaves 20000`, large enough that
# its calibration takes some seconds.) It marks the plant and a curve,
# renders (F12, in the render job's thread, as a user's render) and writes
# OUT/interface.json and screenshots: panel.png (the Object properties'
# sprune panel), preparing-1.png and preparing-2.png (the status bar while
# the plant is prepared at render time), then, after "Prepare now" on an
# edited copy of the plant, prepare-now.png (the status bar meanwhile) and
# info.png (the Info editor: the curve's message, Prepare now's report).
# interface.json: whether the status bar's timer ran with the preparation's
# text during the render and during Prepare now, and what the render pruned.
import json
import os
import sys

import bpy
from mathutils import Vector

ADDON, MODULE, PLANT, OUT = sys.argv[sys.argv.index("--") + 1:]
sys.path[:0] = [ADDON, MODULE]
import sprune_blender  # noqa: E402

sprune_blender.register()
from sprune_blender import render as addon, status  # noqa: E402

scene = bpy.context.scene
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
bpy.context.preferences.view.render_display_type = "NONE"  # the render in no new window
scene.render.engine = "CYCLES"
scene.cycles.samples = 4
scene.cycles.use_denoising = False
scene.render.resolution_x = scene.render.resolution_y = 64
scene.render.resolution_percentage = 100
camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(camera)
scene.camera = camera
camera.location = (0, -20, 1)
camera.rotation_euler = (Vector((0, 0, 1)) - camera.location).to_track_quat("-Z", "Y").to_euler()
bpy.ops.import_mesh.ply(filepath=PLANT)
plant = bpy.context.selected_objects[0]
plant.name = "plant"
bpy.context.view_layer.objects.active = plant
plant.sprune.enabled = True
curve = bpy.data.objects.new("a curve", bpy.data.curves.new("a curve", "CURVE"))
scene.collection.objects.link(curve)
curve.sprune.enabled = True
scene.sprune_cache_dir = OUT
seen = {"lock_interface": scene.render.use_lock_interface, "timer": bpy.app.timers.is_registered(status.timer),
        "status_during_render": [], "status_during_prepare_now": [], "rendered": False}
bpy.app.handlers.render_post.append(lambda *a: seen.update(rendered=True))


def window():
    return bpy.context.window_manager.windows[0]


def shoot(name):
    win = window()
    with bpy.context.temp_override(window=win, screen=win.screen, area=win.screen.areas[0]):
        bpy.ops.screen.screenshot(filepath=os.path.join(OUT, name + ".png"))


def to_properties():
    area = next(a for a in window().screen.areas if a.type == "VIEW_3D")
    area.type = "PROPERTIES"
    bpy.app.timers.register(to_object_tab, first_interval=0.5)


def to_object_tab():
    area = max((a for a in window().screen.areas if a.type == "PROPERTIES"), key=lambda a: a.width)
    area.spaces[0].context = "OBJECT"
    bpy.app.timers.register(render, first_interval=0.5)


def render():
    shoot("panel")
    area = max((a for a in window().screen.areas if a.type == "PROPERTIES"), key=lambda a: a.width)
    area.type = "VIEW_3D"
    win = window()
    with bpy.context.temp_override(window=win, screen=win.screen, area=win.screen.areas[0]):
        bpy.ops.render.render("INVOKE_DEFAULT")
    bpy.app.timers.register(watch, first_interval=0.2)


def watch():
    if status.state["shown"]:
        seen["status_during_render"].append(status.status_text())
        if len(seen["status_during_render"]) <= 2:
            shoot("preparing-%d" % len(seen["status_during_render"]))
        return 1.0
    if seen["rendered"]:
        bpy.app.timers.register(prepare_now, first_interval=1.0)
        return None
    return 0.2


def prepare_now():
    copy = plant.copy()
    copy.data = plant.data.copy()
    copy.data.vertices[0].co.x += 0.01  # another mesh content: not prepared yet
    copy.name = "plant 2"
    scene.collection.objects.link(copy)
    bpy.context.view_layer.objects.active = copy
    win = window()
    area = next(a for a in win.screen.areas if a.type == "VIEW_3D")
    with bpy.context.temp_override(window=win, screen=win.screen, area=area):
        seen["prepare_now"] = sorted(bpy.ops.sprune.prepare("INVOKE_DEFAULT"))
    bpy.app.timers.register(watch_prepare_now, first_interval=0.5)


def watch_prepare_now():
    if status.state["shown"]:
        seen["status_during_prepare_now"].append(status.status_text())
        if len(seen["status_during_prepare_now"]) == 1:
            shoot("prepare-now")
        return 1.0
    if seen["status_during_prepare_now"] and status.state["text"] is None:
        area = next(a for a in window().screen.areas if a.type == "VIEW_3D")
        area.type = "INFO"
        bpy.app.timers.register(finish, first_interval=1.5)
        return None
    return 0.2


def finish():
    shoot("info")
    seen["pruned"] = addon.log
    with open(os.path.join(OUT, "interface.json"), "w") as f:
        json.dump(seen, f, indent=1)
    print("interface_check: %s" % json.dumps(seen))
    bpy.ops.wm.quit_blender()


bpy.app.timers.register(to_properties, first_interval=2.0)
