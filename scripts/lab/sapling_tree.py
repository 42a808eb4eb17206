# Run inside Blender: grows a tree with the bundled Sapling Tree Gen add-on
# (a broadleaf or a conifer, leaves on), gives every leaf its own shade of
# green (a seeded draw, so that contrast correction has something to do)
# and writes the leaves as PLY for `sprune prepare`.
#
#   blender -b --factory-startup --python sapling_tree.py -- KIND OUT.ply
#   KIND: broadleaf, conifer or fine-broadleaf (the broadleaf's crown with a
#   fourth level of twigs and 400 small leaves a twig: about 237,000 leaves of
#   about the broadleaf's total leaf area, smaller than a pixel where the crown
#   fills most of a 128-pixel image)
import random
import sys

import addon_utils
import bpy

kind, out = sys.argv[sys.argv.index("--") + 1:][:2]
addon_utils.enable("add_curve_sapling")
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
if kind == "broadleaf":
    bpy.ops.curve.tree_add(do_update=True, showLeaves=True, leaves=60, levels=3, bevel=True, seed=7,
                           leafShape="rect", leafScale=0.25, leafScaleX=0.6, branches=(0, 40, 18, 10))
elif kind == "fine-broadleaf":
    bpy.ops.curve.tree_add(do_update=True, showLeaves=True, leaves=400, levels=4, bevel=True, seed=7,
                           leafShape="rect", leafScale=0.0432, leafScaleX=0.6, branches=(0, 40, 18, 10))
elif kind == "conifer":
    bpy.ops.curve.tree_add(do_update=True, showLeaves=True, leaves=80, levels=3, bevel=True, seed=11,
                           leafShape="rect", leafScale=0.1, leafScaleX=0.25, shape="2",
                           branches=(0, 70, 14, 8), length=(1, 0.35, 0.5, 0.3), curve=(0, -20, -20, 0))
else:
    raise SystemExit("kind must be broadleaf, conifer or fine-broadleaf")
leaves = bpy.data.objects["leaves"]
mesh = leaves.data
rng = random.Random(5)
attribute = mesh.color_attributes.new("Col", "BYTE_COLOR", "CORNER")
for poly in mesh.polygons:
    shade = rng.uniform(0.35, 1.0)
    colour = (0.12 * shade, 0.45 * shade, 0.08 * shade, 1.0)
    for loop in poly.loop_indices:
        attribute.data[loop].color_srgb = colour
mesh.color_attributes.active_color = attribute
bpy.ops.object.select_all(action="DESELECT")
leaves.select_set(True)
bpy.context.view_layer.objects.active = leaves
bpy.ops.export_mesh.ply(filepath=out, use_selection=True, use_normals=False, use_uv_coords=False,
                        use_colors=True)
print("sapling_tree: %s leaves" % len(mesh.polygons))
