#!/usr/bin/env python3
"""Blender round trips of sprune's mesh files, both ways (CTest: blender_roundtrip).

sprune -> Blender: a generated plant is prepared and pruned to PLY, OBJ and
GLB; Blender imports each (import_dump.py). Checked against what sprune
wrote (the OBJ file, parsed here: positions to 9 digits, sRGB colours to 6
decimals): the face count (PLY and OBJ keep quads, so polygons; glTF holds
triangles, so triangles), every corner's position found among sprune's
vertices, its colour equal within 8-bit quantisation (compared sRGB-encoded,
in 8-bit steps: PLY stores 8-bit codes, Blender's importers may store bytes),
for glTF one Blender object per element type, named after it, and for OBJ
one vertex group per type holding that type's faces.

Blender -> sprune: make_tree.py grows a Sapling tree with leaves, painted
one colour, and exports PLY, OBJ and GLB; sprune prepares each. Checked:
elements found == Blender's leaves + branch islands, and the type's mean
colour == the painted colour within 8-bit quantisation.

Exit 0: passed; 1: a check failed; 77: blender is not installed (skipped).
Usage: check_roundtrip.py SPRUNE_EXE [WORK_DIR]
"""
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
# Colours compared sRGB-encoded in units of one 8-bit step. One step: the
# 8-bit codes of PLY and of Blender's byte attributes round (or, in Blender's
# PLY exporter, truncate) to within one code of the float value.
COLOUR_STEPS = 1.0 + 1e-3

failures = []


def check(ok, message):
    print(("ok    " if ok else "FAIL  ") + message)
    if not ok:
        failures.append(message)


def run(command, **kwargs):
    result = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        sys.stdout.write(result.stdout[-4000:] + result.stderr[-4000:])
        raise SystemExit("check_roundtrip: failed (%d): %s" % (result.returncode, " ".join(command)))
    return result.stdout


def blender(script, *args):
    # Blender takes its Python's home from the first python3 on PATH; another
    # one first (pyenv, a virtual environment) hides Debian's numpy from it.
    env = dict(os.environ, PATH="/usr/bin:" + os.environ.get("PATH", ""))
    return run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                os.path.join(HERE, script), "--", *args], env=env)


def srgb_to_linear(c):
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def read_obj(path):
    """What sprune wrote: positions, sRGB colours, faces (0-based) and their groups."""
    positions, colours, faces, groups = [], [], [], []
    group = None
    with open(path) as f:
        for line in f:
            words = line.split()
            if not words:
                continue
            if words[0] == "v":
                positions.append(tuple(float(w) for w in words[1:4]))
                colours.append(tuple(float(w) for w in words[4:7]))
            elif words[0] == "g":
                group = words[1]
            elif words[0] == "f":
                faces.append([int(w.split("/")[0]) - 1 for w in words[1:]])
                groups.append(group)
    return positions, colours, faces, groups


class grid:
    """Nearest-position lookup: points hashed into cells of the given size."""

    def __init__(self, points, cell):
        self.cell = cell
        self.points = points
        self.cells = {}
        for i, p in enumerate(points):
            self.cells.setdefault(self.key(p), []).append(i)

    def key(self, p):
        return tuple(math.floor(c / self.cell) for c in p)

    def near(self, p, radius):
        """Indices of points within radius (<= cell) of p."""
        k = self.key(p)
        found = []
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    for i in self.cells.get((k[0] + dx, k[1] + dy, k[2] + dz), ()):
                        if math.dist(self.points[i], p) <= radius:
                            found.append(i)
        return found


def sprune_to_blender(work):
    plant = os.path.join(work, "plant.ply")
    prepared = os.path.join(work, "plant.sprune")
    run([SPRUNE, "generate", "plant", "--leaves", "400", "--seed", "7", "-o", plant])
    run([SPRUNE, "prepare", plant, "-o", prepared, "--no-calibrate"])  # meshes only: no table needed
    outputs = {}
    for ext in ("ply", "obj", "glb"):
        outputs[ext] = os.path.join(work, "pruned." + ext)
        run([SPRUNE, "prune", prepared, "--u", "0.5", "-o", outputs[ext]])
    info = json.loads(run([SPRUNE, "info", prepared, "--json"]))
    type_names = sorted(t["name"] for t in info["types"])

    positions, colours, faces, groups = read_obj(outputs["obj"])
    polygons = len(faces)
    triangles = sum(len(f) - 2 for f in faces)
    size = max(max(abs(c) for c in p) for p in positions)
    tolerance = 1e-5 * size  # 9 significant digits in the OBJ, float32 in Blender
    lookup = grid(positions, tolerance)
    print("sprune wrote %d faces (%d triangles), %d vertices, types %s"
          % (polygons, triangles, len(positions), type_names))

    dumps = []
    for ext in ("ply", "obj", "glb"):
        dumps += [outputs[ext], os.path.join(work, "blender-" + ext + ".json")]
    blender("import_dump.py", *dumps)

    for ext in ("ply", "obj", "glb"):
        with open(os.path.join(work, "blender-" + ext + ".json")) as f:
            dump = json.load(f)
        blender_faces = [face for obj in dump["objects"] for face in obj["faces"]]
        if ext == "glb":
            check(sum(len(f) - 2 for f in blender_faces) == triangles and
                  all(len(f) == 3 for f in blender_faces),
                  "%s: Blender has %d triangles, sprune wrote %d"
                  % (ext, sum(len(f) - 2 for f in blender_faces), triangles))
        else:
            sizes_blender = sorted(len(f) for f in blender_faces)
            sizes_sprune = sorted(len(f) for f in faces)
            check(len(blender_faces) == polygons and sizes_blender == sizes_sprune,
                  "%s: Blender has %d faces (%d quads), sprune wrote %d (%d quads)"
                  % (ext, len(blender_faces), sizes_blender.count(4), polygons,
                     sizes_sprune.count(4)))
        attributes = [obj["color_attribute"] for obj in dump["objects"]]
        check(all(a is not None for a in attributes),
              "%s: colour attributes %s" % (ext, attributes))
        # Element types: glTF, an object each; OBJ, a vertex group each.
        if ext == "glb":
            names = sorted(obj["name"] for obj in dump["objects"])
            check(names == type_names, "%s: Blender objects %s, sprune's types %s"
                  % (ext, names, type_names))
        if ext == "obj":
            blender_groups = [g for obj in dump["objects"] for g in obj["face_groups"]]
            counts = {name: blender_groups.count(name) for name in set(blender_groups)}
            want = {name: groups.count(name) for name in set(groups)}
            check(counts == want, "%s: faces per vertex group %s, per type sprune wrote %s"
                  % (ext, counts, want))
        worst_steps, unmatched, corners = 0.0, 0, 0
        for face in blender_faces:
            for corner in face:
                corners += 1
                near = lookup.near(corner["p"], tolerance)
                if not near:
                    unmatched += 1
                    continue
                if "srgb" not in corner:
                    continue
                steps = min(max(abs(a - b) for a, b in zip(corner["srgb"], colours[i])) * 255
                            for i in near)
                worst_steps = max(worst_steps, steps)
        check(unmatched == 0, "%s: %d of %d corners at a position sprune wrote (within %.2g)"
              % (ext, corners - unmatched, corners, tolerance))
        check(worst_steps <= COLOUR_STEPS,
              "%s: largest colour difference %.3f 8-bit steps (sRGB), limit %.3f"
              % (ext, worst_steps, COLOUR_STEPS))


def blender_to_sprune(work):
    blender("make_tree.py", work)
    with open(os.path.join(work, "tree.json")) as f:
        made = json.load(f)
    expected = made["leaves"] + made["branch_islands"]
    print("Blender made %d leaves (%d faces, %d islands) and %d branch islands (%d faces)"
          % (made["leaves"], made["leaf_faces"], made["leaf_islands"], made["branch_islands"],
             made["branch_faces"]))
    check(made["leaves"] == made["leaf_islands"], "every leaf is one island")
    painted = [srgb_to_linear(c) for c in made["paint_srgb"]]
    for ext in ("ply", "obj", "glb"):
        path = os.path.join(work, "tree." + ext)
        prepared = os.path.join(work, "tree-" + ext + ".sprune")
        stats = json.loads(run([SPRUNE, "prepare", path, "-o", prepared, "--json", "--no-calibrate"]))
        check(stats["elements"] == expected,
              "%s: sprune found %d elements, Blender made %d leaves + %d branch islands = %d"
              % (ext, stats["elements"], made["leaves"], made["branch_islands"], expected))
        faces = made["triangles"] if ext == "glb" else made["leaf_faces"] + made["branch_faces"]
        check(stats["faces"] == faces, "%s: sprune read %d faces, Blender made %d%s"
              % (ext, stats["faces"], faces, " triangles" if ext == "glb" else ""))
        info = json.loads(run([SPRUNE, "info", prepared, "--json"]))
        mean = info["types"][0]["mean_color"]
        steps = max(abs(linear_to_srgb(a) - linear_to_srgb(b)) * 255
                    for a, b in zip(mean, painted))
        check(steps <= COLOUR_STEPS,
              "%s: mean colour %s, painted %s: %.3f 8-bit steps (sRGB)"
              % (ext, [round(c, 4) for c in mean], [round(c, 4) for c in painted], steps))


def linear_to_srgb(c):
    return c * 12.92 if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055


def main():
    global SPRUNE, BLENDER
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    SPRUNE = os.path.abspath(sys.argv[1])
    BLENDER = shutil.which("blender")
    if BLENDER is None:
        print("blender is not installed: skipped")
        return 77
    work = sys.argv[2] if len(sys.argv) > 2 else tempfile.mkdtemp(prefix="sprune-blender-")
    os.makedirs(work, exist_ok=True)
    try:
        sprune_to_blender(work)
        blender_to_sprune(work)
    finally:
        if len(sys.argv) <= 2:
            shutil.rmtree(work, ignore_errors=True)
    print("%d check(s) failed" % len(failures) if failures else "all checks passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
