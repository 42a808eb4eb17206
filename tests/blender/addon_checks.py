# Run inside Blender: the sprune add-on's behaviour around a render, on a
# small plant (check_addon.py drives it and checks what it writes).
#
#   blender -b --factory-startup --python addon_checks.py -- JOB.json
#
# JOB.json: {"addon": FOLDER, "module": FOLDER, "plant": PLY, "work": FOLDER,
#   "frames": N, "instances": N, "case": "save" | "bad" | "readonly" | "animation" | "instances"}
# Each case renders tiny Cycles frames (16 x 16, 1 sample: what is checked is
# what the add-on drew, not the picture) and writes JOB.CASE.json.
import json
import math
import os
import sys

import bpy
import numpy
from mathutils import Vector

job_path = sys.argv[sys.argv.index("--") + 1]
job = json.load(open(job_path))
sys.path[:0] = [job["addon"], job["module"]]
import sprune_blender  # noqa: E402
from sprune_blender import render as addon  # noqa: E402

sprune_blender.register()
scene = bpy.context.scene
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 1
scene.cycles.use_denoising = False
scene.render.resolution_x = scene.render.resolution_y = 16
scene.render.resolution_percentage = 100
camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
camera.data.sensor_fit = "VERTICAL"
camera.data.angle = math.radians(40)
scene.collection.objects.link(camera)
scene.camera = camera
work = job["work"]
out = {}


def mesh_digest(mesh):
    co = numpy.empty(3 * len(mesh.vertices), numpy.float32)
    mesh.vertices.foreach_get("co", co)
    return [mesh.name, len(mesh.vertices), len(mesh.polygons), float(co.sum())]


def import_plant(name):
    before = set(bpy.data.objects)
    bpy.ops.import_mesh.ply(filepath=job["plant"])
    (obj,) = set(bpy.data.objects) - before
    obj.name = name
    return obj


def look(eye, at):
    camera.location = eye
    camera.rotation_euler = (Vector(at) - Vector(eye)).to_track_quat("-Z", "Y").to_euler()


def render(name, animation=False):
    scene.render.filepath = os.path.join(job["images"], name)
    bpy.ops.render.render(animation=animation, write_still=not animation)


def save_blend(name):
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(work, name), copy=True)


class FakeLayout:
    """Records what a panel's draw() puts in it, and whether each property
    it names is one of the data's."""

    def __init__(self, log):
        self.log, self.active, self.use_property_split = log, True, False

    def column(self, **kw):
        return FakeLayout(self.log)

    row = column

    def prop(self, data, name, **kw):
        self.log.append(["prop", name, name in data.bl_rna.properties])

    def label(self, text="", **kw):
        self.log.append(["label", text])

    def operator(self, idname, **kw):
        group, name = idname.split(".")
        self.log.append(["operator", idname, hasattr(getattr(bpy.ops, group), name)])


class FakeWorkspace:
    def __init__(self):
        self.texts = []

    def status_text_set(self, text):
        self.texts.append(text)


class FakeWindowManager:
    """What status.deliver() calls: each window's status bar, and the
    cursor's progress."""

    def __init__(self, count):
        self.windows = [type("Window", (), {"workspace": FakeWorkspace()})() for _ in range(count)]
        self.calls = []

    def progress_begin(self, low, high):
        self.calls.append(["begin", low, high])

    def progress_update(self, value):
        self.calls.append(["update", value])

    def progress_end(self):
        self.calls.append(["end"])


def interface_checks(plant):
    """The panel drawn into a fake layout, the operators' poll(), and the
    status bar's timer given a fake window manager (background mode has no
    windows)."""
    import threading
    import types
    from sprune_blender import status
    result = {"lock_interface": scene.render.use_lock_interface}
    panel = sprune_blender.SPRUNE_PT_object
    for name, obj in (("mesh", plant), ("camera", camera)):
        log = []
        fake = types.SimpleNamespace(layout=FakeLayout(log))
        context = types.SimpleNamespace(object=obj, scene=scene)
        panel.draw_header(fake, context)
        panel.draw(fake, context)
        result["panel " + name] = log
    polls = {}
    for name, obj in (("mesh", plant), ("camera", camera), ("none", None)):
        with bpy.context.temp_override(object=obj):
            polls[name] = bpy.ops.sprune.prepare.poll()
    result["poll"] = polls
    result["timer registered"] = bpy.app.timers.is_registered(status.timer)
    wm = FakeWindowManager(2)
    steps = []
    status.show("sprune: calibrating 'x'", 1, 2)
    steps.append([status.deliver(wm), [w.workspace.texts[-1:] for w in wm.windows], list(wm.calls)])
    steps.append([status.deliver(wm), len(wm.windows[0].workspace.texts), list(wm.calls)])
    thread = threading.Thread(target=status.report, args=("reported from a thread",))
    thread.start()
    thread.join()
    steps.append(list(status.state["messages"]))
    status.show(None)
    steps.append([status.deliver(wm), [w.workspace.texts[-1] for w in wm.windows], list(wm.calls),
                  list(status.state["messages"])])
    steps.append([status.deliver(wm), len(wm.windows[0].workspace.texts), list(wm.calls)])
    result["status"] = steps
    result["intervals"] = [status.INTERVAL, status.IDLE_INTERVAL]
    return result


case = job["case"]
if case == "save":
    # Saved during the render (a handler after the add-on's, when the
    # stand-ins are in place) and after it; the original mesh in both.
    plant = import_plant("plant")
    plant.sprune.enabled = True
    look((0, -30, 1), (0, 0, 1))
    save_blend("scene.blend")  # the cache goes beside the .blend it belongs to
    bpy.ops.wm.open_mainfile(filepath=os.path.join(work, "scene.blend"))
    scene = bpy.context.scene
    plant = bpy.data.objects["plant"]
    out["before"] = mesh_digest(plant.data)
    during = []

    def save_during(scene, *args):
        during.append({"data": plant.data.name, "stand_ins": len(addon.current.objects) if addon.current else 0})
        save_blend("during.blend")
        during[-1]["data_after_save"] = plant.data.name
    bpy.app.handlers.render_pre.append(save_during)
    render("save")
    bpy.app.handlers.render_pre.remove(save_during)
    out["during"] = during
    out["pruned"] = addon.log[-1]
    out["after_render"] = mesh_digest(plant.data)
    save_blend("after.blend")
    for name in ("during.blend", "after.blend"):
        bpy.ops.wm.open_mainfile(filepath=os.path.join(work, name))
        p = bpy.data.objects["plant"]
        out[name] = {"mesh": mesh_digest(p.data),
                     "objects": sorted(o.name for o in bpy.data.objects),
                     "collections": sorted(c.name for c in bpy.data.collections)}
    # The cache is keyed on the mesh's content: a second render of the same
    # mesh prepares nothing, an edited one is prepared again.
    scene = bpy.context.scene
    cache = os.path.join(work, "after_sprune")
    out["cache"] = [sorted(os.listdir(cache)) if os.path.isdir(cache) else []]
    render("again")
    out["cache"].append(sorted(os.listdir(cache)))
    bpy.data.objects["plant"].data.vertices[0].co.x += 0.01
    render("edited")
    out["cache"].append(sorted(os.listdir(cache)))
    # The opacity fade: the stand-in is what the module prunes with
    # fade="opacity" (every kept leaf at full size, each face's leaf's
    # opacity an attribute), its material a copy of the plant's that reads
    # it; the plant's material untouched and no copy left afterwards.
    plant = bpy.data.objects["plant"]
    leaf = bpy.data.materials.new("leaf")
    leaf.use_nodes = True
    plant.data.materials.append(leaf)
    leaf_nodes = sorted(n.bl_idname for n in leaf.node_tree.nodes)
    plant.sprune.fade = "OPACITY"
    faded = {}

    def check_fade(scene, *args):
        import sprune
        from sprune_blender import cache as addon_cache
        (stand_in,) = addon.current.objects
        mesh = stand_in.data
        original = addon.current.moved[0][1]
        arrays = addon_cache.mesh_arrays(original)
        f = sprune.open(addon_cache.prepared_path(cache, addon_cache.content_key(arrays)))
        view = addon.camera_view(scene)
        record = addon.log[-1]["objects"]["plant"]["direct"][0]
        pruned = f.prune(distance=record["distance"], fov=view["fov"], height=view["height"],
                         **addon.prune_params(plant, scene))
        by_area = f.prune(distance=record["distance"], fov=view["fov"], height=view["height"],
                          **dict(addon.prune_params(plant, scene), fade="area"))
        co = numpy.empty(3 * len(mesh.vertices), numpy.float32)
        mesh.vertices.foreach_get("co", co)
        opacity = numpy.empty(len(mesh.polygons), numpy.float32)
        mesh.attributes["sprune_opacity"].data.foreach_get("value", opacity)
        material = mesh.materials[0]
        nodes = material.node_tree.nodes
        mix = [n for n in nodes if n.bl_idname == "ShaderNodeMixShader"]
        faded.update({
            "u": pruned.u, "kept": pruned.kept,
            "positions_equal": bool(numpy.array_equal(co, numpy.asarray(pruned.positions).ravel())),
            "opacity_equal": bool(numpy.array_equal(opacity, numpy.asarray(pruned.opacity)[
                numpy.asarray(pruned.face_element)])),
            "opacity_range": [float(opacity.min()), float(opacity.max())],
            "fading_faces": int((opacity < 1).sum()),
            "scale_range": [float(numpy.min(pruned.scale)), float(numpy.max(pruned.scale))],
            "area_scale_range": [float(numpy.min(by_area.scale)), float(numpy.max(by_area.scale))],
            "area_fade_opacity": by_area.opacity is None,
            "material": material.name,
            "mix_from": [[link.from_node.bl_idname, getattr(link.from_node, "attribute_name", "")]
                         for m in mix for link in m.inputs["Fac"].links],
            "mix_to": [link.to_node.bl_idname for m in mix for link in m.outputs["Shader"].links]})
    bpy.app.handlers.render_pre.append(check_fade)
    render("opacity")
    bpy.app.handlers.render_pre.remove(check_fade)
    faded["after"] = {"materials": [m.name if m else None for m in plant.data.materials],
                      "leaf_nodes": sorted(n.bl_idname for n in leaf.node_tree.nodes) == leaf_nodes,
                      "copies_left": [m.name for m in bpy.data.materials if "(sprune" in m.name]}
    out["fade"] = faded
elif case == "bad":
    # Four bad inputs; each one message, the render goes on, nothing lost.
    plant = import_plant("plant")
    plant.sprune.enabled = True
    curve = bpy.data.objects.new("a curve", bpy.data.curves.new("a curve", "CURVE"))
    scene.collection.objects.link(curve)
    curve.sprune.enabled = True
    points = bpy.data.meshes.new("points")
    points.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [])
    no_faces = bpy.data.objects.new("no faces", points)
    scene.collection.objects.link(no_faces)
    no_faces.sprune.enabled = True
    # not bad, but beside them: a linked duplicate, marked too (one mesh, two objects)
    duplicate = bpy.data.objects.new("plant copy", plant.data)
    duplicate.location = (3, 0, 0)
    scene.collection.objects.link(duplicate)
    duplicate.sprune.enabled = True
    look((0, -30, 1), (0, 0, 1))
    results = {}
    scene.sprune_cache_dir = os.path.join(work, "missing")
    render("missing")
    results["missing folder"] = addon.log[-1] if addon.log else None
    render("missing-again")  # a second render job: its own messages
    scene.sprune_cache_dir = work
    render("shared")  # the two sharing a mesh pruned, the bad two again
    results["shared"] = addon.log[-1]
    out["results"] = results
    out["mesh"] = mesh_digest(bpy.data.objects["plant"].data)
    out["shared"] = [bpy.data.objects["plant copy"].data.name, bpy.data.objects["plant"].data.use_fake_user,
                     bpy.data.objects["plant"].data.users]
    out["stand_ins_left"] = [o.name for o in bpy.data.objects if " (sprune)" in o.name]
    out["bad_objects"] = [[o.name, o.data.name, len(o.data.vertices) if o.type == "MESH" else None]
                          for o in (bpy.data.objects["a curve"], bpy.data.objects["no faces"])]
elif case == "readonly":
    # The .blend in a folder this process may not write: its cache folder
    # cannot be made there.
    plant = import_plant("plant")
    plant.sprune.enabled = True
    look((0, -30, 1), (0, 0, 1))
    save_blend("scene.blend")
    bpy.ops.wm.open_mainfile(filepath=os.path.join(work, "scene.blend"))
    scene = bpy.context.scene
    os.chmod(work, 0o555)
    try:
        render("readonly")
    finally:
        os.chmod(work, 0o755)
    out["pruned"] = addon.log[-1] if addon.log else None
    out["mesh"] = mesh_digest(bpy.data.objects["plant"].data)
elif case == "animation":
    # The camera recedes linearly from 8 to 8 + 2 (N - 1) units: each frame
    # pruned for its own distance.
    plant = import_plant("plant")
    scene.render.use_lock_interface = False
    plant.sprune.enabled = True
    out["ui"] = interface_checks(plant)
    scene.sprune_cache_dir = work
    bpy.context.view_layer.objects.active = plant
    out["prepare_operator"] = sorted(bpy.ops.sprune.prepare())  # before the render, which then finds the file
    frames = job["frames"]
    for frame, distance in ((1, 8.0), (frames, 8.0 + 2 * (frames - 1))):
        look((0, -distance, 1), (0, 0, 1))
        camera.keyframe_insert("location", frame=frame)
        camera.keyframe_insert("rotation_euler", frame=frame)
    for curve in camera.animation_data.action.fcurves:
        for key in curve.keyframe_points:
            key.interpolation = "LINEAR"
    scene.frame_start, scene.frame_end = 1, frames
    frames_seen = []
    bpy.app.handlers.render_post.append(lambda s, *a: frames_seen.append(addon.log[-1]))
    render("frame-", animation=True)
    out["frames"] = frames_seen
    out["camera_path"] = {"first": 8.0, "step": 2.0}
elif case == "instances":
    # N collection instances of one plant along a line receding from the
    # camera: each pruned for its own distance, one mesh per u level.
    plant = import_plant("plant")
    plant.sprune.enabled = True
    scene.sprune_cache_dir = work
    source = bpy.data.collections.new("plant")
    for holder in plant.users_collection:
        holder.objects.unlink(plant)
    source.objects.link(plant)
    scene.collection.children.link(source)
    bpy.context.view_layer.layer_collection.children["plant"].exclude = True
    for i in range(job["instances"]):
        empty = bpy.data.objects.new("instance %d" % i, None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = source
        empty.location = ((i % 10 - 4.5) * 3, 6 + 4 * (i // 10), 0)
        scene.collection.objects.link(empty)
    # and the two other kinds: 10 particles (hair, the plant as their
    # object) and 4 geometry-nodes instances (Instance on Points of an
    # Object Info of the plant), behind the collection instances
    bpy.ops.mesh.primitive_plane_add(size=20, location=(0, 6 + 4 * (job["instances"] // 10) + 10, 0))
    emitter = bpy.context.object
    emitter.modifiers.new("particles", "PARTICLE_SYSTEM")
    particles = emitter.particle_systems[0].settings
    particles.type, particles.count, particles.hair_length = "HAIR", 10, 1.0
    particles.render_type, particles.instance_object, particles.particle_size = "OBJECT", plant, 1.0
    emitter.show_instancer_for_render = False
    bpy.ops.mesh.primitive_plane_add(size=10, location=(0, 6 + 4 * (job["instances"] // 10) + 25, 0))
    host = bpy.context.object
    tree = bpy.data.node_groups.new("instances", "GeometryNodeTree")
    tree.inputs.new("NodeSocketGeometry", "Geometry")
    tree.outputs.new("NodeSocketGeometry", "Geometry")
    nodes = tree.nodes
    points, info, instance = (nodes.new("GeometryNodeMeshToPoints"), nodes.new("GeometryNodeObjectInfo"),
                              nodes.new("GeometryNodeInstanceOnPoints"))
    info.inputs["Object"].default_value = plant
    tree.links.new(nodes.new("NodeGroupInput").outputs[0], points.inputs["Mesh"])
    tree.links.new(points.outputs["Points"], instance.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], instance.inputs["Instance"])
    tree.links.new(instance.outputs["Instances"], nodes.new("NodeGroupOutput").inputs[0])
    host.modifiers.new("instances", "NODES").node_group = tree
    look((0, -4, 6), (0, 40, 0))
    during = {}

    def count(scene, *args):
        # What the render will draw: stand-ins, and no occurrence of the
        # plant's own 8,000 vertices.
        depsgraph = bpy.context.evaluated_depsgraph_get()
        depsgraph.update()
        during["meshes"] = sorted({o.data.name for o in addon.current.objects}) if addon.current else []
        during["unpruned"] = sum(1 for i in depsgraph.object_instances
                                 if i.object.type == "MESH" and len(i.object.data.vertices) == 8000)
        during["stand_ins"] = sum(1 for i in depsgraph.object_instances if " (sprune)" in i.object.name)
    bpy.app.handlers.render_pre.append(count)
    render("instances")
    out["pruned"] = addon.log[-1]
    out["during"] = during
    out["plant_mesh_after"] = mesh_digest(plant.data)

with open(job_path.removesuffix(".json") + "." + case + ".json", "w") as f:
    json.dump(out, f)
