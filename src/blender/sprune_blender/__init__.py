"""sprune for Blender: stochastic pruning of marked mesh objects, for the
active camera, at render time (docs/blender.md)."""
bl_info = {
    "name": "sprune: stochastic pruning",
    "description": "Renders far foliage as a pruned, area- and contrast-corrected subset of its leaves",
    "author": "sprune",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Object > sprune",
    "category": "Render",
}

import os
import sys

import bpy

try:
    import sprune  # noqa: F401  (where Debian's python3 finds it)
except ImportError:  # installed under another prefix: the path cmake --install recorded
    try:
        from . import install_paths
        sys.path.append(install_paths.PYTHONDIR)
        import sprune  # noqa: F401
    except ImportError:
        sprune = None

# The command line's defaults (sprune prune's --h and -t).
DEFAULT_H, DEFAULT_TRANSITION = 3.0, 0.1


def lock_interface(settings, context):
    # The add-on changes the scene's data in render_pre, which an interactive
    # render runs beside the interface: Cycles' "Lock Interface" keeps the two
    # apart.
    if settings.enabled and context.scene is not None:
        context.scene.render.use_lock_interface = True


class SpruneObjectSettings(bpy.types.PropertyGroup):
    enabled: bpy.props.BoolProperty(
        name="Prune", default=False, update=lock_interface,
        description="Render this mesh, and its instances, pruned for the active camera "
        "(turns the render's Lock Interface on)")
    h: bpy.props.FloatProperty(
        name="h", default=DEFAULT_H, min=1.0001, soft_max=16,
        description="The footprint z (pixel size over leaf size) at which half the leaves are pruned")
    transition: bpy.props.FloatProperty(
        name="Transition", default=DEFAULT_TRANSITION, min=0.0, max=0.5,
        description="Half-size of the region over which leaves fade out, as a fraction of u")
    fade: bpy.props.EnumProperty(
        name="Fade", default="AREA",
        items=[("AREA", "Area", "The leaves of the transition region shrink as they fade out"),
               ("OPACITY", "Opacity", "Every kept leaf at its full size, the transition region's made "
                "transparent: the render's materials are copies that mix in a Transparent BSDF")],
        description="How the leaves of the transition region fade out (sprune render's --fade)")
    kmax: bpy.props.IntProperty(
        name="kmax", default=0, min=0,
        description="The most leaves a pixel sees; 0: Cycles' samples per pixel")
    area: bpy.props.BoolProperty(name="Area", default=True,
                                 description="Enlarge the survivors so that the object keeps its area")
    contrast: bpy.props.BoolProperty(name="Contrast", default=True,
                                     description="Pull the survivors' colours toward the mean (equation 17)")
    table: bpy.props.BoolProperty(name="Calibration", default=True,
                                  description="Use the file's calibration table for the corrections")
    bake: bpy.props.BoolProperty(name="Shading", default=True,
                                 description="Bake the table's ratio of unpruned to pruned shading into the colours")


class SPRUNE_OT_report(bpy.types.Operator):
    """Puts a message in Blender's report"""
    bl_idname = "sprune.report"
    bl_label = "sprune report"
    bl_options = {"INTERNAL"}
    message: bpy.props.StringProperty()

    def execute(self, context):
        # Called from Python, an operator's reports are its caller's: printed
        # (the console, in background mode), not put in the window's report.
        self.report({"WARNING"}, "sprune: " + self.message)
        return {"FINISHED"}

    def invoke(self, context, event):
        # A modal operator's reports go to the window manager's (the status
        # bar, the Info editor): report from modal(), at once.
        self.timer = context.window_manager.event_timer_add(0.01, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        context.window_manager.event_timer_remove(self.timer)
        return self.execute(context)


class SPRUNE_OT_prepare(bpy.types.Operator):
    """Prepares and calibrates the active object's .sprune file now, with its progress in the status bar"""
    bl_idname = "sprune.prepare"
    bl_label = "Prepare now"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "MESH"

    def modal(self, context, event):
        # The status bar shows the progress (status.py's timer); this waits for the thread.
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        work = self.work
        if work["thread"].is_alive():
            return {"RUNNING_MODAL"}
        context.window_manager.event_timer_remove(work["timer"])
        return self.finish(work)

    def finish(self, work):
        if work["error"]:
            self.report({"WARNING"}, "sprune: " + work["error"])
            return {"CANCELLED"}
        self.report({"INFO"}, "sprune: '%s' prepared: %s" % (work["name"], work["path"]))
        return {"FINISHED"}

    def execute(self, context):
        import threading
        from . import cache, status
        obj = context.object
        depsgraph = context.evaluated_depsgraph_get()
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        try:
            if len(mesh.polygons) == 0:
                self.report({"WARNING"}, "sprune: '%s' has no faces" % obj.name)
                return {"CANCELLED"}
            arrays = cache.mesh_arrays(mesh)
        finally:
            evaluated.to_mesh_clear()
        try:
            folder = cache.cache_folder(context.scene)
        except cache.Refused as e:
            self.report({"WARNING"}, "sprune: %s" % e)
            return {"CANCELLED"}
        key = cache.content_key(arrays)
        # What the preparing thread shares with the modal operator: plain
        # Python, never the operator (which Blender may free first).
        work = {"name": obj.name, "path": cache.prepared_path(folder, key), "error": None}
        if os.path.exists(work["path"]):
            self.report({"INFO"}, "sprune: '%s' is prepared: %s" % (obj.name, work["path"]))
            return {"FINISHED"}

        def prepare():
            name = "'%s'" % work["name"]
            try:
                cache.prepare(arrays, folder, key, name, status.preparing(name))
            except cache.Refused as e:
                work["error"] = str(e)
            except Exception as e:  # reported, never raised into Blender's event loop
                work["error"] = "%s: %s" % (type(e).__name__, e)
            finally:
                status.show(None)

        if bpy.app.background or context.window is None:  # no status bar to show it in
            prepare()
            return self.finish(work)
        work["thread"] = threading.Thread(target=prepare)
        work["thread"].start()
        self.work = work
        work["timer"] = context.window_manager.event_timer_add(0.25, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}


class SPRUNE_PT_object(bpy.types.Panel):
    bl_label = "sprune"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    def draw_header(self, context):
        self.layout.prop(context.object.sprune, "enabled", text="")

    def draw(self, context):
        layout = self.layout
        obj = context.object
        if sprune is None:
            layout.label(text="The sprune Python module is not installed", icon="ERROR")
            return
        if obj.type != "MESH":
            layout.label(text="Only meshes are pruned: this renders unpruned", icon="INFO")
            return
        settings = obj.sprune
        layout.active = settings.enabled
        column = layout.column()
        column.use_property_split = True
        column.prop(settings, "h")
        column.prop(settings, "transition")
        column.prop(settings, "fade", expand=True)
        column.prop(settings, "kmax")
        corrections = column.column(heading="Corrections")
        corrections.prop(settings, "area")
        corrections.prop(settings, "contrast")
        corrections.prop(settings, "table")
        corrections.prop(settings, "bake")
        layout.prop(context.scene, "sprune_cache_dir")
        layout.operator("sprune.prepare")


CLASSES = (SpruneObjectSettings, SPRUNE_OT_report, SPRUNE_OT_prepare, SPRUNE_PT_object)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.sprune = bpy.props.PointerProperty(type=SpruneObjectSettings)
    bpy.types.Scene.sprune_cache_dir = bpy.props.StringProperty(
        name="Cache folder", subtype="DIR_PATH", default="",
        description="Where the .sprune files go; empty: a folder beside the .blend")
    if sprune is not None:
        from . import render, status
        render.register()
        status.register()


def unregister():
    if sprune is not None:
        from . import render, status
        status.unregister()
        render.unregister()
    del bpy.types.Scene.sprune_cache_dir
    del bpy.types.Object.sprune
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
