# Run inside Blender: renders PLY meshes in Cycles for check_cycles.py and
# check_strands.py (a PLY of sprune's strand element becomes curves of
# radius width / 2, drawn as Cycles' round hair curves, its colours the
# albedo), each
# mesh alone with the same camera, sun, sky and samples, to linear RGBA
# OpenEXR (transparent film: alpha is the coverage, the colour the hits over
# black, as `sprune compare` reads them).
#
#   blender -b --factory-startup --python render_cycles.py -- JOB.json
#
# JOB.json: {"meshes": {NAME: PLY, ...}, "size": PIXELS, "samples": N,
#   "fov": DEGREES, "sky": GREY, "sun_strength": 1 (optional),
#   "albedo": [r, g, b] (optional: one linear colour for every face),
#   "renders": [{"mesh": NAME, "seed": S, "camera": [x, y, z],
#                "look_at": [x, y, z], "sun": [x, y, z], "output": EXR}, ...],
#   "differences": [[EXR_A, EXR_B, OUT_EXR], ...] (optional),
#   "addon": {"path": FOLDER, "module": FOLDER, "cache": FOLDER,
#             "settings": {PROPERTY: VALUE, ...}} (optional)}
#
# With "addon", the sprune add-on (sprune_blender in FOLDER, the sprune
# module from "module") is registered, its cache folder set, and a render
# whose "prune" is true draws its mesh marked for pruning with those
# settings (the add-on prunes it at render time for the render's camera);
# its entry in JOB.out.json then has "sprune", what the add-on pruned.
#
# The material is diffuse only (no emission), the PLY's vertex colour its
# albedo; the sky a constant grey world (radiance GREY, shadowed by the
# leaves); the sun a hard one (angle 0) whose strength makes a white surface
# facing it reflect sun_strength, as sprune's renderer's sun of colour 1 does.
# Direct light only (no bounces), a 1-pixel box filter (each pixel the mean
# of its own samples), no denoising and no adaptive sampling, so that every
# pixel averages exactly N samples.
#
# Writes JOB.out.json: per render its output, the seconds it took, its
# coverage (the mean alpha) and the bounding box [x0, y0, x1, y1] (pixels,
# rows from the top) of its pixels of alpha > 0.5. A difference is A - B in
# colour with alpha 1, for `sprune compare A OUT`, whose test_detail_std is
# then the high-pass spread of the difference over A's eroded mask.
import json
import math
import sys
import time

import bpy
import numpy
from mathutils import Vector

job_path = sys.argv[sys.argv.index("--") + 1]
job = json.load(open(job_path))

for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
scene = bpy.context.scene

material = bpy.data.materials.new("albedo")
material.use_nodes = True
nodes = material.node_tree.nodes
nodes.clear()
colour = nodes.new("ShaderNodeVertexColor")
diffuse = nodes.new("ShaderNodeBsdfDiffuse")
output = nodes.new("ShaderNodeOutputMaterial")
if "albedo" in job:  # one colour for every face instead of the vertex colours
    diffuse.inputs["Color"].default_value = (*job["albedo"], 1)
else:
    material.node_tree.links.new(colour.outputs["Color"], diffuse.inputs["Color"])
material.node_tree.links.new(diffuse.outputs["BSDF"], output.inputs["Surface"])

addon = None
if "addon" in job:
    sys.path[:0] = [job["addon"]["path"], job["addon"]["module"]]
    import sprune_blender
    sprune_blender.register()
    from sprune_blender import render as addon
    scene.sprune_cache_dir = job["addon"]["cache"]

def read_strand_ply(path):
    """sprune's strand PLY (binary little-endian, as `sprune prune` writes it:
    docs/meshes.md): the points, their linear colours and widths, and each
    strand's point count."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise SystemExit("render_cycles.py: %s: not binary little-endian" % path)
    types = {"float": "<f4", "uchar": "u1", "uint": "<u4", "int": "<i4"}
    fields, counts, element = [], {}, None
    for line in header:
        words = line.split()
        if words[0] == "element":
            element = words[1]
            counts[element] = int(words[2])
        elif words[0] == "property" and element == "vertex":
            fields.append((words[2], types[words[1]]))
    vertices = numpy.frombuffer(data, dtype=numpy.dtype(fields), count=counts["vertex"], offset=end)
    at = end + vertices.nbytes
    sizes = []
    for _ in range(counts.get("strand", 0)):  # uchar count, then that many uint indices
        n = data[at]
        sizes.append(n)
        at += 1 + 4 * n
    if not sizes or any(w not in vertices.dtype.names for w in ("width", "red")):
        raise SystemExit("render_cycles.py: %s has no strands with widths and colours" % path)
    points = numpy.stack([vertices[c] for c in ("x", "y", "z")], axis=1)
    colours = numpy.stack([vertices[c] for c in ("red", "green", "blue")], axis=1)
    return points, colours, numpy.asarray(vertices["width"]), sizes


strand_material = bpy.data.materials.new("strand albedo")
strand_material.use_nodes = True
strand_nodes = strand_material.node_tree.nodes
strand_nodes.clear()
strand_colour = strand_nodes.new("ShaderNodeAttribute")
strand_colour.attribute_name = "Col"
strand_diffuse = strand_nodes.new("ShaderNodeBsdfDiffuse")
strand_output = strand_nodes.new("ShaderNodeOutputMaterial")
if "albedo" in job:
    strand_diffuse.inputs["Color"].default_value = (*job["albedo"], 1)
else:
    strand_material.node_tree.links.new(strand_colour.outputs["Color"], strand_diffuse.inputs["Color"])
strand_material.node_tree.links.new(strand_diffuse.outputs["BSDF"], strand_output.inputs["Surface"])


def strands_to_curves(source):
    """A geometry-nodes tree for a hair curves object: the mesh object
    source's loose edges (one chain a strand) as curves whose radius is its
    points' `radius` attribute, in the strand material. Cycles draws a
    curves object as its hair curves (a mesh object's curves it would not
    draw)."""
    tree = bpy.data.node_groups.new("strands", "GeometryNodeTree")
    tree.inputs.new("NodeSocketGeometry", "Geometry")
    tree.outputs.new("NodeSocketGeometry", "Geometry")
    nodes, links = tree.nodes, tree.links
    nodes.new("NodeGroupInput")
    sink = nodes.new("NodeGroupOutput")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = source
    info.transform_space = "ORIGINAL"
    to_curve = nodes.new("GeometryNodeMeshToCurve")
    radius = nodes.new("GeometryNodeSetCurveRadius")
    named = nodes.new("GeometryNodeInputNamedAttribute")
    named.data_type = "FLOAT"
    named.inputs["Name"].default_value = "strand_radius"
    material = nodes.new("GeometryNodeSetMaterial")
    material.inputs["Material"].default_value = strand_material
    links.new(info.outputs["Geometry"], to_curve.inputs["Mesh"])
    links.new(to_curve.outputs["Curve"], radius.inputs["Curve"])
    # The node's outputs are one per data type, all named "Attribute": the
    # float one is the one enabled (outputs["Attribute"], the first, is not,
    # and a link from it left every radius at the default).
    (attribute,) = [o for o in named.outputs if o.enabled]
    links.new(attribute, radius.inputs["Radius"])
    links.new(radius.outputs["Curve"], material.inputs["Geometry"])
    links.new(material.outputs["Geometry"], sink.inputs[0])
    return tree


def load_strands(name, path):
    """A strand PLY as Blender curves: each strand a poly curve through its
    points, radius width / 2 at each, its colour the point attribute Col.
    Returns the curves object (the mesh of edges it is made from is hidden)."""
    points, colours, widths, sizes = read_strand_ply(path)
    edges = []
    at = 0
    for n in sizes:  # the writer gives each strand its own run of vertices
        edges.extend((at + k, at + k + 1) for k in range(n - 1))
        at += n
    data = bpy.data.meshes.new(name + " edges")
    data.vertices.add(len(points))
    data.vertices.foreach_set("co", points.astype(numpy.float32).ravel())
    data.edges.add(len(edges))
    data.edges.foreach_set("vertices", numpy.asarray(edges, dtype=numpy.int32).ravel())
    data.attributes.new("strand_radius", "FLOAT", "POINT").data.foreach_set("value", (widths / 2).astype(numpy.float32))
    rgba = numpy.concatenate([colours, numpy.ones((len(colours), 1))], axis=1).astype(numpy.float32)
    data.attributes.new("Col", "FLOAT_COLOR", "POINT").data.foreach_set("color", rgba.ravel())
    data.update()
    source = bpy.data.objects.new(name + " edges", data)
    scene.collection.objects.link(source)
    source.hide_render = True
    curves = bpy.data.hair_curves.new(name)
    curves.materials.append(strand_material)
    obj = bpy.data.objects.new(name, curves)
    scene.collection.objects.link(obj)
    obj.modifiers.new("strands", "NODES").node_group = strands_to_curves(source)
    # The curves Cycles will draw must have the file's radii, point for point
    # (a node tree that silently keeps Blender's default radius draws every
    # strand alike, widened or not).
    drawn = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    radii = numpy.zeros(len(drawn.attributes["radius"].data), dtype=numpy.float32)
    drawn.attributes["radius"].data.foreach_get("value", radii)
    if len(radii) != len(widths) or not numpy.allclose(radii, widths / 2, rtol=1e-5, atol=0):
        raise SystemExit("render_cycles.py: %s: the curves' radii are not the file's widths / 2" % path)
    return obj


meshes = {}
for name, path in job["meshes"].items():
    with open(path, "rb") as f:
        if b"\nelement strand " in f.read(4096):
            meshes[name] = load_strands(name, path)
            continue
    before = set(bpy.data.objects)
    bpy.ops.import_mesh.ply(filepath=path)
    (obj,) = set(bpy.data.objects) - before
    attributes = obj.data.color_attributes
    if not len(attributes):
        raise SystemExit("render_cycles.py: %s has no vertex colours" % path)
    colour.layer_name = attributes[0].name
    obj.data.materials.clear()
    obj.data.materials.append(material)
    meshes[name] = obj

world = bpy.data.worlds.new("sky")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs["Color"].default_value = (*[job["sky"]] * 3, 1)
world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
scene.world = world

sun_data = bpy.data.lights.new("sun", "SUN")
sun_data.angle = 0.0
sun_data.energy = math.pi * job.get("sun_strength", 1.0)  # irradiance: white Lambertian reflects energy / pi
sun = bpy.data.objects.new("sun", sun_data)
scene.collection.objects.link(sun)

camera_data = bpy.data.cameras.new("camera")
camera_data.sensor_fit = "VERTICAL"
camera_data.angle = math.radians(job["fov"])
camera_data.clip_start = 0.01
camera_data.clip_end = 1e4
camera = bpy.data.objects.new("camera", camera_data)
scene.collection.objects.link(camera)
scene.camera = camera

scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = job["samples"]
scene.cycles.use_adaptive_sampling = False
scene.cycles.use_denoising = False
scene.cycles.max_bounces = 0
scene.cycles.pixel_filter_type = "BOX"
scene.cycles.filter_width = 1.0
scene.cycles.use_animated_seed = False
scene.cycles_curves.shape = "THICK"  # strands as round 3D curves
scene.render.film_transparent = True
scene.render.resolution_x = scene.render.resolution_y = job["size"]
scene.render.resolution_percentage = 100
scene.view_settings.view_transform = "Standard"
scene.view_settings.look = "None"
scene.view_settings.exposure = 0.0
scene.view_settings.gamma = 1.0
settings = scene.render.image_settings
settings.file_format = "OPEN_EXR"
settings.color_mode = "RGBA"
settings.color_depth = "32"
settings.exr_codec = "ZIP"

def pixels(path):
    """An EXR's RGBA as floats, rows bottom up, as Blender holds them."""
    image = bpy.data.images.load(path)
    image.colorspace_settings.is_data = True  # as stored: no conversion
    values = numpy.empty(image.size[0] * image.size[1] * 4, dtype=numpy.float32)
    image.pixels.foreach_get(values)
    shape = (image.size[1], image.size[0], 4)
    bpy.data.images.remove(image)
    return values.reshape(shape)


report = {"renders": []}
for r in job["renders"]:
    for name, obj in meshes.items():
        obj.hide_render = name != r["mesh"]
        if addon:
            obj.sprune.enabled = name == r["mesh"] and r.get("prune", False)
            for key, value in job["addon"].get("settings", {}).items():
                setattr(obj.sprune, key, value)
    eye = Vector(r["camera"])
    camera.location = eye
    camera.rotation_euler = (Vector(r["look_at"]) - eye).to_track_quat("-Z", "Y").to_euler()
    sun.rotation_euler = Vector(r["sun"]).normalized().to_track_quat("Z", "Y").to_euler()
    scene.cycles.seed = r["seed"]
    scene.render.filepath = r["output"]
    start = time.monotonic()
    bpy.ops.render.render(write_still=True)
    seconds = time.monotonic() - start
    alpha = pixels(r["output"])[::-1, :, 3]  # rows top down
    covered = alpha > 0.5
    rows, columns = numpy.nonzero(covered.any(axis=1))[0], numpy.nonzero(covered.any(axis=0))[0]
    box = [int(columns[0]), int(rows[0]), int(columns[-1]), int(rows[-1])] if len(rows) else None
    entry = {"output": r["output"], "seconds": seconds, "box": box, "coverage": float(alpha.mean())}
    if addon and r.get("prune", False):
        entry["sprune"] = addon.log[-1] if addon.log else None
    report["renders"].append(entry)
    print("render_cycles: wrote %s (%.1f s)" % (r["output"], seconds))

for a, b, out in job.get("differences", []):
    difference = pixels(a) - pixels(b)
    difference[:, :, 3] = 1.0
    image = bpy.data.images.new("difference", difference.shape[1], difference.shape[0], alpha=True,
                                float_buffer=True, is_data=True)
    image.pixels.foreach_set(difference.ravel())
    image.filepath_raw = out
    image.file_format = "OPEN_EXR"
    image.save()
    bpy.data.images.remove(image)

with open(job_path.removesuffix(".json") + ".out.json", "w") as f:
    json.dump(report, f)
