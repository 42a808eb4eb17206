"""At render time, each marked object and each of its instances is drawn by
a pruned stand-in for the active camera: render_pre builds them, render_post
removes them, and the original meshes are never edited.

How a frame is pruned: every occurrence of a marked mesh object in the
evaluated scene (the object itself, and its collection, particle and
geometry-nodes instances) becomes a temporary object in a temporary
collection, at the occurrence's transform, whose mesh is the object's
.sprune file pruned for the camera's distance to it, the camera's vertical
field of view and the render's height in pixels. The object itself keeps its
mesh datablock untouched: its data pointer is moved to an empty mesh for the
render (so that neither it nor its instances draw the unpruned leaves), and
back afterwards; while moved, the original mesh holds a fake user, so that
nothing saved in between (an autosave) can drop it, and a save during the
render (save_pre) puts everything back first and save_post redoes it.
Instances share one pruned mesh per u level, u rounded up to 2^(-i / 4) as
sprune's renderer does; the object itself is pruned at its own u.

Under the opacity fade every kept leaf is drawn at its full size, and the
stand-ins' materials are per-render copies of the object's that mix in a
Transparent BSDF by each leaf's opacity (a face attribute): Cycles'
transparency then fades the leaves of the transition region."""
import math
import os

import bpy
import numpy as np
from mathutils import Vector

import sprune

from . import cache, status

U_LEVELS = 4  # levels of u per halving, sprune render's default instancing levels
EMPTY_MESH = "sprune: hidden for the render"
COLLECTION = "sprune: pruned for the render"
OPACITY = "sprune_opacity"  # the stand-ins' face attribute under the opacity fade


class Swap:
    """What one frame changed, to be undone: objects whose data was moved,
    and the temporary collection, objects and meshes."""

    def __init__(self):
        self.moved = []  # (object, original mesh, its use_fake_user before)
        self.collection = None
        self.meshes = []
        self.objects = []
        self.materials = []  # the opacity fade's copies
        self.linked = False


current = None
suspended = False  # between save_pre and save_post
busy = False
reported = set()
log = []  # per frame: what was pruned (read by the tests through last_frame())


def report(message):
    """One message per object and problem per render job, in Blender's
    report (and the console)."""
    if message in reported:
        return
    reported.add(message)
    status.report(message)


def camera_view(scene):
    """The active camera's position, vertical field of view (degrees) and the
    render's height in pixels; None where there is no camera, or a panoramic
    one (no one pixel size)."""
    camera = scene.camera
    if camera is None or camera.type != "CAMERA":
        return None
    height = max(1, round(scene.render.resolution_y * scene.render.resolution_percentage / 100))
    data = camera.data
    if data.type == "PANO":
        return None
    frame = data.view_frame(scene=scene)  # the film's corners in the camera's frame
    half_height = max(abs(v.y) for v in frame)
    if data.type == "ORTHO":
        # No perspective: the footprint is the frame's; a 40-degree camera at
        # the distance where its frame is as tall sees the same pixel size.
        fov = 40.0
        return {"position": None, "ortho_distance": half_height / math.tan(math.radians(fov / 2)),
                "fov": fov, "height": height, "matrix": camera.matrix_world.copy()}
    depth = max(abs(v.z) for v in frame)
    fov = math.degrees(2 * math.atan(half_height / depth))
    return {"position": camera.matrix_world.translation.copy(), "fov": fov, "height": height,
            "matrix": camera.matrix_world.copy()}


def local_distance(view, matrix, centre):
    """The camera's distance to the object's bounds centre, in the object's
    own units (the file's): world distance over the transform's scale."""
    scale = abs(matrix.to_3x3().determinant()) ** (1 / 3)
    if view["position"] is None:
        world = view["ortho_distance"]
    else:
        world = (matrix @ centre - view["position"]).length
    return max(world, 1e-6) / max(scale, 1e-12)


def build_mesh(pruned, name, materials, color_name):
    """A Blender mesh of a pruned result: its faces (quads, triangles where
    the file repeats a corner), its corrected colours as a float point colour
    attribute named as the source's colour attribute, under the opacity fade
    each face's leaf's opacity (the face attribute OPACITY), and materials."""
    mesh = bpy.data.meshes.new(name)
    positions = np.ascontiguousarray(pruned.positions, np.float32)
    faces = np.asarray(pruned.faces)
    triangle = faces[:, 3] == faces[:, 2]
    totals = np.where(triangle, 3, 4).astype(np.int32)
    corners = faces[np.arange(4)[None, :] < totals[:, None]].astype(np.int32)
    mesh.vertices.add(len(positions))
    mesh.vertices.foreach_set("co", positions.ravel())
    mesh.loops.add(len(corners))
    mesh.loops.foreach_set("vertex_index", corners)
    mesh.polygons.add(len(totals))
    mesh.polygons.foreach_set("loop_start", (np.cumsum(totals) - totals).astype(np.int32))
    mesh.polygons.foreach_set("loop_total", totals)
    colour = mesh.color_attributes.new(color_name or "Col", "FLOAT_COLOR", "POINT")
    rgba = np.ones((len(positions), 4), np.float32)
    rgba[:, :3] = pruned.colors
    colour.data.foreach_set("color", rgba.ravel())
    mesh.color_attributes.active_color = colour
    if fading(pruned):
        opacity = mesh.attributes.new(OPACITY, "FLOAT", "FACE")
        opacity.data.foreach_set("value", np.asarray(pruned.opacity)[np.asarray(pruned.face_element)])
    mesh.update()
    for material in materials:
        mesh.materials.append(material)
    return mesh


def fading(pruned):
    """Whether some of the pruned leaves fade by opacity (the opacity fade,
    u < 1 and a transition region)."""
    return pruned.opacity is not None and bool((np.asarray(pruned.opacity) < 1).any())


def faded_material(material, swap):
    """A copy of material (None: Cycles' default grey diffuse) whose
    surface is mixed with a Transparent BSDF by the OPACITY attribute, kept
    in swap for the render. A material without nodes becomes a diffuse of
    its colour, as Cycles draws it."""
    name = "%s (sprune opacity fade)" % (material.name if material is not None else "default")
    copy = material.copy() if material is not None else bpy.data.materials.new(name)
    copy.name = name
    swap.materials.append(copy)
    colour = tuple(material.diffuse_color) if material is not None else (0.8, 0.8, 0.8, 1.0)
    fresh = not copy.use_nodes
    copy.use_nodes = True
    nodes, links = copy.node_tree.nodes, copy.node_tree.links
    if fresh:
        nodes.clear()
    output = next((n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.is_active_output), None)
    if output is None:
        output = nodes.new("ShaderNodeOutputMaterial")
        output.is_active_output = True
    surface = output.inputs["Surface"]
    if surface.links:
        shader = surface.links[0].from_socket
    else:
        diffuse = nodes.new("ShaderNodeBsdfDiffuse")
        diffuse.inputs["Color"].default_value = colour
        shader = diffuse.outputs["BSDF"]
    attribute = nodes.new("ShaderNodeAttribute")
    attribute.attribute_type, attribute.attribute_name = "GEOMETRY", OPACITY
    transparent = nodes.new("ShaderNodeBsdfTransparent")
    mix = nodes.new("ShaderNodeMixShader")
    links.new(attribute.outputs["Fac"], mix.inputs["Fac"])  # 0: transparent, 1: the material
    links.new(transparent.outputs["BSDF"], mix.inputs[1])
    links.new(shader, mix.inputs[2])
    links.new(mix.outputs["Shader"], surface)
    copy.blend_method = copy.shadow_method = "HASHED"  # EEVEE's stochastic transparency, as Cycles'
    return copy


def occurrences(scene, depsgraph, marked):
    """Each marked object's occurrences in the evaluated scene: (is an
    instance, world matrix). Collection and particle instances name the
    marked object; a geometry-nodes instance names its host object, and its
    geometry is the marked object's mesh."""
    found = {obj.name: [] for obj in marked}
    # Geometry-nodes instances are matched by mesh only where every object
    # using that mesh is marked: an unmarked one keeps drawing it whole.
    marked_users = {}
    for obj in marked:
        marked_users[obj.data.name] = marked_users.get(obj.data.name, 0) + 1
    by_mesh = {}
    for obj in marked:
        users = obj.data.users - (1 if obj.data.use_fake_user else 0)
        if marked_users[obj.data.name] == users:
            by_mesh.setdefault(obj.data.name, obj)
    for inst in depsgraph.object_instances:
        evaluated = inst.object
        original = evaluated.original
        if original.name in found and original in marked:
            found[original.name].append((inst.is_instance, inst.matrix_world.copy()))
        elif inst.is_instance and evaluated.type == "MESH" and evaluated.data is not None:
            # The instanced geometry is an evaluated copy of the mesh, known by its name.
            mesh = evaluated.data.name
            host = original.data.name if original.type == "MESH" and original.data else None
            if mesh in by_mesh and mesh != host:
                found[by_mesh[mesh].name].append((True, inst.matrix_world.copy()))
    for obj in marked:  # rendered though hidden in the viewport: the view layer's depsgraph skips it
        if not any(not instance for instance, _ in found[obj.name]) and obj.name in scene.objects \
                and not obj.hide_render and obj.hide_viewport:
            found[obj.name].append((False, obj.matrix_world.copy()))
    return found


def prune_params(obj, scene):
    p = obj.sprune
    kmax = p.kmax if p.kmax > 0 else (scene.cycles.samples if hasattr(scene, "cycles") else 64)
    return {"h": p.h, "transition": p.transition, "kmax": float(kmax), "area": p.area,
            "contrast": p.contrast, "table": p.table, "bake": p.bake, "fade": p.fade.lower()}


def object_file(obj, depsgraph, scene):
    """The object's .sprune file (prepared and calibrated on first use, from
    its evaluated mesh), opened, and its colour attribute's name."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        if len(mesh.polygons) == 0:
            raise cache.Refused("'%s' has no faces" % obj.name)
        arrays = cache.mesh_arrays(mesh)
    finally:
        evaluated.to_mesh_clear()
    key = cache.content_key(arrays)
    folder = cache.cache_folder(scene)
    path = cache.prepared_path(folder, key)
    if not os.path.exists(path):
        if not os.access(folder, os.W_OK):
            raise cache.Refused("the cache folder %s is not writable" % folder)
        try:
            cache.prepare(arrays, folder, key, "'%s'" % obj.name, status.preparing("'%s'" % obj.name))
        finally:
            status.show(None)
    try:
        return sprune.open(path), arrays["color_name"]
    except sprune.Error as e:
        raise cache.Refused(str(e))


def level_of(u):
    """u rounded up to its level 2^(-level / U_LEVELS), as sprune render's
    instances are: the level's index."""
    return 0 if u >= 1 else int(min(4096.0, math.floor(-U_LEVELS * math.log2(u) + 1e-9)))


def apply(scene):
    """Builds this frame's stand-ins (the module's `current`)."""
    global current
    restore()
    marked = [obj for obj in bpy.data.objects if obj.sprune.enabled]
    if not marked:
        return
    view = camera_view(scene)
    if view is None:
        report("the scene has no active camera, or a panoramic one: rendered unpruned")
        return
    try:
        depsgraph = bpy.context.evaluated_depsgraph_get()
    except Exception:  # a render job's thread has no view layer in its context
        depsgraph = scene.view_layers[0].depsgraph
    for obj in marked:
        if obj.type != "MESH":
            report("'%s' is a %s, not a mesh: rendered unpruned" % (obj.name, obj.type.lower()))
    marked = [obj for obj in marked if obj.type == "MESH"]
    found = occurrences(scene, depsgraph, marked)
    swap = current = Swap()  # current at once: whatever a failure leaves, restore() removes
    faded = {}  # the opacity fade's copy of each material (by name; None: the default), for the frame

    def faded_of(material):
        key = material.name if material is not None else None
        if key not in faded:
            faded[key] = faded_material(material, swap)
        return faded[key]
    frame = {"frame": scene.frame_current, "objects": {}}
    for obj in marked:
        if not found[obj.name]:
            continue
        try:
            f, color_name = object_file(obj, depsgraph, scene)
        except cache.Refused as e:
            report("%s: rendered unpruned" % e)
            continue
        except Exception as e:  # a disk, a subprocess: reported, never raised into the render
            report("'%s': %s: %s: rendered unpruned" % (obj.name, type(e).__name__, e))
            continue
        params = prune_params(obj, scene)
        lo, hi = f.bounds
        centre = Vector([(a + b) / 2 for a, b in zip(lo, hi)])
        stand_ins = []  # (mesh, matrix)
        record = {"direct": [], "instances": []}
        by_level = {}
        instances = [m for instance, m in found[obj.name] if instance]

        def materials(pruned):
            # The object's own, or under the opacity fade (where leaves fade) their faded copies.
            if not fading(pruned):
                return list(obj.data.materials)
            return [faded_of(m) for m in (list(obj.data.materials) or [None])]
        try:
            for instance, matrix in found[obj.name]:
                if instance:
                    continue
                distance = local_distance(view, matrix, centre)
                pruned = f.prune(distance=distance, fov=view["fov"], height=view["height"], **params)
                stand_ins.append((build_mesh(pruned, obj.name + " pruned", materials(pruned), color_name),
                                  matrix))
                record["direct"].append({"u": pruned.u, "kept": pruned.kept, "total": pruned.total,
                                         "distance": distance, "z": pruned.z})
            if instances:
                distances = [local_distance(view, m, centre) for m in instances]
                # z grows as the distance (z_from_distance): one probe gives z per unit distance.
                probe = f.prune(distance=max(distances), fov=view["fov"], height=view["height"], **params)
                per_unit = probe.z / max(distances)
                for matrix, distance in zip(instances, distances):
                    u = float(sprune.u_of_z(per_unit * distance, params["h"]))
                    level = level_of(u)
                    if level not in by_level:
                        u_level = 2.0 ** (-level / U_LEVELS)
                        pruned = f.prune(u=u_level, **params)
                        by_level[level] = (build_mesh(pruned, "%s pruned, level %d" % (obj.name, level),
                                                      materials(pruned), color_name), pruned)
                    stand_ins.append((by_level[level][0], matrix))
                    record["instances"].append({"u": u, "level": level, "distance": distance,
                                                "kept": by_level[level][1].kept})
        except Exception as e:  # sprune.Error, or Blender's: reported, never raised into the render
            for mesh in {id(m): m for m, _ in stand_ins}.values():
                if mesh.users == 0:
                    bpy.data.meshes.remove(mesh)
            report("'%s': %s: rendered unpruned" % (obj.name, e))
            continue
        if swap.collection is None:
            swap.collection = bpy.data.collections.new(COLLECTION)
            scene.collection.children.link(swap.collection)
            swap.linked = True
        for mesh, matrix in stand_ins:
            stand_in = bpy.data.objects.new(obj.name + " (sprune)", mesh)
            stand_in.matrix_world = matrix
            for attribute in ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission",
                              "visible_volume_scatter", "visible_shadow", "is_holdout", "is_shadow_catcher"):
                setattr(stand_in, attribute, getattr(obj, attribute))
            for index, slot in enumerate(obj.material_slots):
                if slot.link == "OBJECT" and index < len(stand_in.material_slots):
                    stand_in.material_slots[index].link = "OBJECT"
                    stand_in.material_slots[index].material = (
                        faded_of(slot.material) if OPACITY in mesh.attributes else slot.material)
            swap.collection.objects.link(stand_in)
            swap.objects.append(stand_in)
        swap.meshes.extend({id(m): m for m, _ in stand_ins}.values())
        swap.moved.append((obj, obj.data, obj.data.use_fake_user))
        frame["objects"][obj.name] = record
    if swap.moved:
        empty = bpy.data.meshes.get(EMPTY_MESH) or bpy.data.meshes.new(EMPTY_MESH)
        swap.meshes.append(empty)
        for obj, original, _ in swap.moved:
            original.use_fake_user = True
            obj.data = empty
    log.append(frame)


def hide(swap):
    """Puts the originals back and unlinks the stand-ins, keeping them: a
    file saved now holds neither the stand-ins nor their collection."""
    for obj, original, fake in swap.moved:
        obj.data = original
        original.use_fake_user = fake
    if swap.linked:
        for stand_in in swap.objects:
            swap.collection.objects.unlink(stand_in)
        bpy.context.scene.collection.children.unlink(swap.collection)
        swap.linked = False


def show(swap):
    empty = bpy.data.meshes.get(EMPTY_MESH)
    for obj, original, _ in swap.moved:
        original.use_fake_user = True
        obj.data = empty
    if swap.collection is not None and not swap.linked:
        bpy.context.scene.collection.children.link(swap.collection)
        for stand_in in swap.objects:
            swap.collection.objects.link(stand_in)
        swap.linked = True


def restore():
    """Undoes the current frame's changes and frees its stand-ins."""
    global current
    swap, current = current, None
    if swap is None:
        return
    hide(swap)
    for obj in swap.objects:
        bpy.data.objects.remove(obj)
    if swap.collection is not None:
        bpy.data.collections.remove(swap.collection)
    for mesh in swap.meshes:
        if mesh.users == 0:
            bpy.data.meshes.remove(mesh)
    for material in swap.materials:
        if material.users == 0:
            bpy.data.materials.remove(material)


@bpy.app.handlers.persistent
def on_render_init(scene, *args):
    reported.clear()
    log.clear()


@bpy.app.handlers.persistent
def on_render_pre(scene, *args):
    global busy
    if busy:
        return
    busy = True
    try:
        # An animation's render does not evaluate the scene's own data for
        # its frames: evaluate it here, so that the camera and the instances
        # stand where this frame has them.
        scene.frame_set(scene.frame_current, subframe=scene.frame_subframe)
        apply(scene)
    except Exception as e:  # the render goes on, unpruned, and nothing of the frame's is left
        restore()
        report("%s: %s: rendered unpruned" % (type(e).__name__, e))
    finally:
        busy = False


@bpy.app.handlers.persistent
def on_render_post(scene, *args):
    restore()


@bpy.app.handlers.persistent
def on_save_pre(*args):
    global suspended
    if current is not None and not suspended:
        hide(current)
        suspended = True


@bpy.app.handlers.persistent
def on_save_post(*args):
    global suspended
    if current is not None and suspended:
        show(current)
    suspended = False


HANDLERS = (("render_init", on_render_init), ("render_pre", on_render_pre), ("render_post", on_render_post),
            ("render_cancel", on_render_post), ("render_complete", on_render_post),
            ("save_pre", on_save_pre), ("save_post", on_save_post))


def register():
    for name, handler in HANDLERS:
        getattr(bpy.app.handlers, name).append(handler)


def unregister():
    restore()
    for name, handler in HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if handler in handlers:
            handlers.remove(handler)
