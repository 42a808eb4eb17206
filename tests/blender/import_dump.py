# Run inside Blender: imports mesh files with Blender's own importers, each
# into an empty scene, and writes what Blender made of each as JSON, for
# check_roundtrip.py to compare with what sprune wrote.
#
#   blender -b --factory-startup --python import_dump.py -- MESH OUT.json [MESH OUT.json ...]
#
# MESH is .ply (io_mesh_ply), .obj (the C++ wm.obj_import: "g" groups become
# vertex groups) or .glb/.gltf (io_scene_gltf2: a mesh an object). Positions are given back in the
# file's own axes: the glTF importer turns +Y up into +Z up, which is undone
# here; PLY is read as is, and the OBJ importer is asked for no conversion.
# Colours are per corner, as Blender stores them and as it shows them:
# "srgb" is the attribute's color_srgb (the display-encoded value), "linear"
# its color (scene-linear), whatever the storage (byte or float).
import json
import os
import sys

import bpy


def import_mesh(path, extension):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    if extension == ".ply":
        bpy.ops.import_mesh.ply(filepath=path)
    elif extension == ".obj":
        # Blender 3.4 makes an object per "o" and a vertex group per "g".
        bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z",
                              import_vertex_groups=True)
    elif extension in (".glb", ".gltf"):
        import numpy
        numpy.bool = bool  # Blender 3.4's glTF add-on uses numpy.bool, gone from Debian's numpy
        bpy.ops.import_scene.gltf(filepath=path)
    else:
        raise SystemExit("import_dump.py: unknown extension " + extension)


def to_file_axes(p, extension):
    if extension in (".glb", ".gltf"):
        return [p[0], p[2], -p[1]]  # Blender (x, y, z) = glTF (x, -z, y)
    return [p[0], p[1], p[2]]


def dump(path, out_path, extension):
    objects = []
    for obj in bpy.context.scene.objects:
        if obj.type != "MESH":
            continue
        mesh = obj.data
        world = obj.matrix_world
        attribute = mesh.color_attributes.active_color
        if attribute is None and len(mesh.color_attributes):
            attribute = mesh.color_attributes[0]
        group_names = [group.name for group in obj.vertex_groups]
        corners, face_groups = [], []
        for polygon in mesh.polygons:
            # The vertex group every vertex of the face is in (None if none).
            shared = None
            for n, vertex_index in enumerate(polygon.vertices):
                groups = {group_names[g.group] for g in mesh.vertices[vertex_index].groups}
                shared = groups if n == 0 else shared & groups
            face_groups.append(sorted(shared)[0] if len(shared) == 1 else None)
            face = []
            for loop_index in polygon.loop_indices:
                vertex_index = mesh.loops[loop_index].vertex_index
                corner = {"p": to_file_axes(world @ mesh.vertices[vertex_index].co, extension)}
                if attribute is not None:
                    value = attribute.data[loop_index if attribute.domain == "CORNER" else vertex_index]
                    corner["srgb"] = list(value.color_srgb)[:3]
                    corner["linear"] = list(value.color)[:3]
                face.append(corner)
            corners.append(face)
        objects.append({
            "name": obj.name,
            "faces": corners,
            "face_groups": face_groups,
            "color_attribute": None if attribute is None else
            {"name": attribute.name, "data_type": attribute.data_type, "domain": attribute.domain},
        })

    with open(out_path, "w") as out:
        json.dump({"file": path, "objects": objects}, out)


args = sys.argv[sys.argv.index("--") + 1:]
for path, out_path in zip(args[0::2], args[1::2]):
    extension = os.path.splitext(path)[1].lower()
    import_mesh(path, extension)
    dump(path, out_path, extension)
