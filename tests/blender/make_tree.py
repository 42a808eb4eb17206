# Run inside Blender: grows a tree with the bundled Sapling Tree Gen add-on,
# leaves on, converts it to meshes, paints every vertex one colour and
# exports it as PLY, OBJ and glTF (.glb) for sprune to prepare. Writes what
# Blender made as JSON: the leaf count (faces of the leaves mesh, one quad a
# leaf, checked to be one island each), the branch islands (connected
# pieces of the converted tree curve) and the colour painted.
#
#   blender -b --factory-startup --python make_tree.py -- OUT_DIR
import json
import os
import sys

import addon_utils
import bmesh
import bpy

out_dir = sys.argv[sys.argv.index("--") + 1]
# The colour painted, as stored (sRGB-encoded bytes); 8-bit exact codes.
paint_srgb = (51 / 255, 153 / 255, 102 / 255)

addon_utils.enable("add_curve_sapling")
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
bpy.ops.curve.tree_add(do_update=True, showLeaves=True, leaves=10, levels=2, bevel=True,
                       seed=3, leafShape="rect")

tree = bpy.data.objects["tree"]
leaves = bpy.data.objects["leaves"]
# The tree is a curve: make it a mesh (with its bevel) so every exporter sees
# the same faces.
bpy.ops.object.select_all(action="DESELECT")
tree.select_set(True)
bpy.context.view_layer.objects.active = tree
bpy.ops.object.convert(target="MESH")
tree = bpy.context.view_layer.objects.active


def islands(mesh):
    """Connected pieces of faces sharing a vertex, as sprune finds elements."""
    bm = bmesh.new()
    bm.from_mesh(mesh)
    bm.faces.ensure_lookup_table()
    seen = set()
    count = 0
    for start in bm.faces:
        if start.index in seen:
            continue
        count += 1
        stack = [start]
        seen.add(start.index)
        while stack:
            face = stack.pop()
            for vert in face.verts:
                for other in vert.link_faces:
                    if other.index not in seen:
                        seen.add(other.index)
                        stack.append(other)
    bm.free()
    return count


for obj in (tree, leaves):
    attribute = obj.data.color_attributes.new("Col", "BYTE_COLOR", "CORNER")
    for value in attribute.data:
        value.color_srgb = (*paint_srgb, 1.0)
    obj.data.color_attributes.active_color = attribute

made = {
    "leaves": len(leaves.data.polygons),
    "leaf_islands": islands(leaves.data),
    "branch_islands": islands(tree.data),
    "leaf_faces": len(leaves.data.polygons),
    "branch_faces": len(tree.data.polygons),
    "triangles": sum(len(p.vertices) - 2 for obj in (tree, leaves) for p in obj.data.polygons),
    "paint_srgb": paint_srgb,
}

bpy.ops.object.select_all(action="SELECT")
bpy.ops.export_mesh.ply(filepath=os.path.join(out_dir, "tree.ply"), use_normals=False,
                        use_uv_coords=False, use_colors=True)
bpy.ops.wm.obj_export(filepath=os.path.join(out_dir, "tree.obj"), export_normals=False,
                      export_uv=False, export_materials=False, export_colors=True)
import numpy
numpy.bool = bool  # Blender 3.4's glTF add-on uses numpy.bool, gone from Debian's numpy
bpy.ops.export_scene.gltf(filepath=os.path.join(out_dir, "tree.glb"), export_format="GLB",
                          export_normals=False, export_texcoords=False, export_colors=True,
                          export_materials="NONE")

with open(os.path.join(out_dir, "tree.json"), "w") as out:
    json.dump(made, out)
