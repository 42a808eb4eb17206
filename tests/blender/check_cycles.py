#!/usr/bin/env python3
"""A Sapling tree's pruned export rendered in Blender's Cycles beside the
unpruned tree (CTest: blender_cycles_export, which passes --goal).

Blender grows scripts/lab/sapling_tree.py's fine-broadleaf (about 237,000
leaves, each its own shade); `sprune prepare` calibrates it. The camera
stands DISTANCE from the bounds' centre, so that the crown fills 80% of a
128-pixel frame's height (40-degree field of view); there a leaf is smaller
than a pixel (z = pixel size over element size, sprune prune's own z, > 1),
and h is chosen so that this z prunes to u = 0.1: `sprune prune --distance
DISTANCE --h H` writes the pruned tree with the table's corrections (area
factor and alpha averaged over all directions, and the colours times the
table's ratio of unpruned to pruned mean shading for no particular view and
sun; --kmax the render's samples),
`sprune prune --u 1` the unpruned one (through the same writer and
importer, so that only pruning differs). Cycles (render_cycles.py) renders
both with one camera, sun, constant grey sky and sample count (256, a
1-pixel box filter, direct light only, no denoising), to linear transparent
EXR, and `sprune compare` measures them.

Checked, the setup: u = 0.1 within 0.001 at z > 1; the unpruned tree covers
at least 2,000 pixels and 64 rows; the unpruned export renders as the
original leaves do (mean error <= 1e-4, detail contrast within 1%, same
seed); Cycles' noise (two seeds of the unpruned tree: their mean error <=
0.005, detail contrast in [0.97, 1.03], and the variance of their
difference's high-pass, halved, at most 5% of the reference's) does not
dominate the detail measure. With --goal, the goal too: mean_rel_error <=
0.03 and detail_contrast_ratio in [0.8, 1.25] for every view.

More views (the first is the test's): --view ELEV,AZIM,SX,SY,SZ (degrees;
the camera at azimuth AZIM from -y toward +x, sprune's heldout convention;
the sun's direction). --decompose adds, for each view, the export without
the shading bake (--no-bake), the export baked for the view's own sun and
sky (--sun-dir, --sky), the export without the table (area 1/u, equation
17's alpha), the table's area without contrast correction or bake, the sky
alone, the sun alone and one albedo (the type's mean)
for every leaf of both trees, and prints the mean luminance and coverage of
each, pruned over unpruned, and its detail contrast; and the same views in
sprune's own renderer (`sprune render`, 16 x 16 samples): the tree pruned
there with the table's corrections, and the export drawn whole.

Exit 0: passed; 1: a check failed; 77: blender is not installed (skipped).
Usage: check_cycles.py SPRUNE_EXE [--goal] [--decompose] [--view ...]... [--work DIR]
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
SAPLING = os.path.join(HERE, "..", "..", "scripts", "lab", "sapling_tree.py")
SIZE, FOV, SAMPLES, SKY = 128, 40.0, 256, 0.3
FILL = 0.8  # of the frame's height, the crown's
U = 0.1
TEST_VIEW = "10,30,0.3,-0.5,0.8"  # sprune's default sun

failures = []


def check(ok, message):
    print(("ok    " if ok else "FAIL  ") + message)
    if not ok:
        failures.append(message)


def run(command):
    # Blender takes its Python's home from the first python3 on PATH; another
    # one first (pyenv, a virtual environment) hides Debian's numpy from it.
    env = dict(os.environ, PATH="/usr/bin:" + os.environ.get("PATH", ""))
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        sys.stdout.write(result.stdout[-4000:] + result.stderr[-4000:])
        raise SystemExit("check_cycles: failed (%d): %s" % (result.returncode, " ".join(command)))
    return result.stdout


def blender(script, *args):
    return run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script,
                "--", *args])


def compare(reference, test):
    return json.loads(run([SPRUNE, "compare", reference, test, "--json"]))


def prune(prepared, out, *flags):
    return json.loads(run([SPRUNE, "prune", prepared, "-o", out, "--json", *flags]))


def main():
    ap = argparse.ArgumentParser(usage=__doc__)
    ap.add_argument("sprune")
    ap.add_argument("--goal", action="store_true")
    ap.add_argument("--decompose", action="store_true")
    ap.add_argument("--view", action="append", default=[])
    ap.add_argument("--work")
    a = ap.parse_args()
    return run_checks(a, TEST_VIEW, measure, "cycles")


def run_checks(a, test_view, measure, name):
    """The Blender checks' main: sprune (a.sprune) and blender found (77
    without blender), the views test_view and a.view parsed, measure(views,
    a, path) run in a.work or a temporary folder (removed after), and the
    exit code the checks give."""
    global SPRUNE, BLENDER
    SPRUNE = os.path.abspath(a.sprune)
    BLENDER = shutil.which("blender")
    if BLENDER is None:
        print("blender is not installed: skipped")
        return 77
    views = [[float(x) for x in v.split(",")] for v in [test_view] + a.view]
    if any(len(v) != 5 for v in views):
        raise SystemExit("check_%s: --view takes ELEV,AZIM,SX,SY,SZ" % name)
    work = a.work or tempfile.mkdtemp(prefix="sprune-%s-" % name)
    os.makedirs(work, exist_ok=True)
    path = lambda file: os.path.join(work, file)
    try:
        measure(views, a, path)
    finally:
        if not a.work:
            shutil.rmtree(work, ignore_errors=True)
    print("%d check(s) failed" % len(failures) if failures else "all checks passed")
    return 1 if failures else 0


def measure(views, a, path):
    blender(SAPLING, "fine-broadleaf", path("tree.ply"))
    print(run([SPRUNE, "prepare", path("tree.ply"), "-o", path("tree.sprune")]).strip())
    info = json.loads(run([SPRUNE, "info", path("tree.sprune"), "--json"]))
    lo, hi = info["bounds"]
    centre = [(l + h) / 2 for l, h in zip(lo, hi)]
    distance = (hi[2] - lo[2]) / (FILL * 2 * math.tan(math.radians(FOV / 2)))
    at = ["--distance", repr(distance), "--fov", repr(FOV), "--height", str(SIZE),
          "--kmax", str(SAMPLES)]
    # prune's own z for this view, then the h at which it prunes to U:
    # u = z^(-log_h 2) = U.
    z = prune(path("tree.sprune"), path("probe.ply"), *at)["z"]
    check(z > 1, "z = %.3f at distance %.3f: a leaf is smaller than a pixel" % (z, distance))
    h = z ** (math.log(2) / math.log(1 / U)) if z > 1 else 3.0
    plan = prune(path("tree.sprune"), path("pruned.ply"), *at, "--h", repr(h))
    print("pruned: u %.4f, kept %d of %d, area factor %.4f, alpha %.4f, k %.2f, h %.4f, shading %s"
          % (plan["u"], plan["kept"], plan["total"], plan["area_factor"], plan["alpha"], plan["k"], h,
             " ".join("%.4f" % c for r in plan["shading"] for c in r)))
    check(abs(plan["u"] - U) <= 1e-3, "u = %.5f at z = %.3f with h = %.4f (want %g)" % (plan["u"], z, h, U))
    prune(path("tree.sprune"), path("unpruned.ply"), "--u", "1")
    meshes = {"unpruned": path("unpruned.ply"), "pruned": path("pruned.ply"), "original": path("tree.ply")}
    if a.decompose:
        prune(path("tree.sprune"), path("formula.ply"), *at, "--h", repr(h), "--no-table")
        prune(path("tree.sprune"), path("area.ply"), *at, "--h", repr(h), "--no-contrast", "--no-bake")
        prune(path("tree.sprune"), path("no-bake.ply"), *at, "--h", repr(h), "--no-bake")
        meshes.update(formula=path("formula.ply"), **{"area only": path("area.ply"), "no bake": path("no-bake.ply")})
        for v, (elev, azim, *sun) in enumerate(views):  # the export baked for the view's own sun and sky
            lit = prune(path("tree.sprune"), path("lit-v%d.ply" % v), *at, "--h", repr(h), "--sun-dir",
                        ",".join(map(repr, sun)), "--sky", ",".join([repr(SKY)] * 3))
            print("view %d's light: shading %s" % (v, " ".join("%.4f" % c for r in lit["shading"] for c in r)))
            meshes["lit-v%d" % v] = path("lit-v%d.ply" % v)

    renders, differences, cases = [], [], []
    for v, (elev, azim, *sun) in enumerate(views):
        e, az = math.radians(elev), math.radians(azim)
        camera = [centre[0] + distance * math.cos(e) * math.sin(az),
                  centre[1] - distance * math.cos(e) * math.cos(az), centre[2] + distance * math.sin(e)]
        base = {"camera": camera, "look_at": centre, "sun": sun}
        name = lambda what, v=v: path("v%d-%s.exr" % (v, what.replace(" ", "-")))
        renders.append(dict(base, mesh="unpruned", seed=1, output=name("unpruned")))
        renders.append(dict(base, mesh="unpruned", seed=2, output=name("unpruned-seed2")))
        differences.append([name("unpruned"), name("unpruned-seed2"), name("noise")])
        for mesh in meshes:
            if mesh.startswith("lit-v") and mesh != "lit-v%d" % v:
                continue
            if mesh not in ("unpruned", "original") or (mesh == "original" and v == 0):
                renders.append(dict(base, mesh=mesh, seed=1, output=name(mesh)))
        cases.append((elev, azim, sun, name))
    job = {"meshes": meshes, "size": SIZE, "samples": SAMPLES, "fov": FOV, "sky": SKY,
           "renders": renders, "differences": differences}
    jobs = [("", job)]
    if a.decompose:  # the sky alone, the sun alone, and one albedo (the type's mean) for every leaf
        for light, change in (("sky", {"sun_strength": 0.0}), ("sun", {"sky": 0.0}),
                              ("flat", {"albedo": info["types"][0]["mean_color"]})):
            only = [dict(r, output=r["output"][:-4] + "-" + light + ".exr") for r in renders
                    if r["mesh"] in ("unpruned", "pruned") and r["seed"] == 1]
            jobs.append(("-" + light, dict(job, renders=only, differences=[], **change)))
    if a.decompose:  # the same views in sprune's own renderer (its sky unshadowed ambient)
        run([SPRUNE, "prepare", path("pruned.ply"), "-o", path("export.sprune"), "--no-calibrate"])
        for elev, azim, sun, name in cases:
            r = next(r for r in renders if r["output"] == name("unpruned"))
            for what, obj in (("unpruned", {"file": path("tree.sprune"), "prune": False}),
                              ("table", {"file": path("tree.sprune"), "h": h}),
                              ("export", {"file": path("export.sprune"), "prune": False})):
                scene = {"camera": {"position": r["camera"], "look_at": r["look_at"], "fov": FOV},
                         "sun": {"direction": sun}, "sky": {"color": [SKY] * 3},
                         "image": {"width": SIZE, "height": SIZE, "spp": round(math.sqrt(SAMPLES))},
                         "objects": [obj]}
                with open(name("sprune-" + what)[:-4] + ".json", "w") as f:
                    json.dump(scene, f)
                run([SPRUNE, "render", name("sprune-" + what)[:-4] + ".json", "-o", name("sprune-" + what),
                     "--quiet"])
    out = {}
    for suffix, j in jobs:
        with open(path("job%s.json" % suffix), "w") as f:
            json.dump(j, f)
        blender(os.path.join(HERE, "render_cycles.py"), path("job%s.json" % suffix))
        with open(path("job%s.out.json" % suffix)) as f:
            out.update({r["output"]: r for r in json.load(f)["renders"]})

    print("| view (elev, azim) | sun | mean_rel_error | detail_contrast | contrast | noise: error | noise: detail"
          " | noise share of detail variance |")
    print("|---|---|---|---|---|---|---|---|")
    rows = []
    for v, (elev, azim, sun, name) in enumerate(cases):
        ref = name("unpruned")
        m = compare(ref, name("pruned"))
        noise = compare(ref, name("unpruned-seed2"))
        share = compare(ref, name("noise"))["test_detail_std"] ** 2 / 2 / m["ref_detail_std"] ** 2
        rows.append((elev, azim, sun, m, noise, share))
        print("| %g°, %g° | %s | %.4f | %.3f | %.3f | %.4f | %.3f | %.3f |"
              % (elev, azim, ",".join("%g" % s for s in sun), m["mean_rel_error"],
                 m["detail_contrast_ratio"], m["contrast_ratio"], noise["mean_rel_error"],
                 noise["detail_contrast_ratio"], share))
        if v == 0:
            box = out[ref]["box"]
            print("the unpruned tree: %d pixels of alpha > 0.5 (%d in the eroded mask), %d x %d pixels"
                  " (columns %d-%d, rows %d-%d) of %d x %d"
                  % (m["mask_pixels"], m["detail_mask_pixels"], box[2] - box[0] + 1, box[3] - box[1] + 1,
                     box[0], box[2], box[1], box[3], SIZE, SIZE))
            check(m["mask_pixels"] >= 2000 and box[3] - box[1] + 1 >= 64,
                  "the tree covers %d pixels (>= 2000) and %d rows (>= 64)"
                  % (m["mask_pixels"], box[3] - box[1] + 1))
            same = compare(name("original"), ref)
            check(same["mean_rel_error"] <= 1e-4 and abs(same["detail_contrast_ratio"] - 1) <= 0.01,
                  "the unpruned export renders as the original leaves: mean error %.2g, detail contrast %.4f"
                  % (same["mean_rel_error"], same["detail_contrast_ratio"]))
            check(noise["mean_rel_error"] <= 0.005 and 0.97 <= noise["detail_contrast_ratio"] <= 1.03
                  and share <= 0.05,
                  "Cycles' noise (seed 1 against 2): mean error %.4f (<= 0.005), detail contrast %.3f"
                  " ([0.97, 1.03]), %.1f%% of the detail variance (<= 5%%)"
                  % (noise["mean_rel_error"], noise["detail_contrast_ratio"], 100 * share))
    if a.decompose:
        # Signed: the pruned render's mean luminance over the unpruned's.
        light = lambda name, what, suffix="": compare(name("unpruned")[:-4] + suffix + ".exr",
                                                       name(what)[:-4] + suffix + ".exr")
        ratio = lambda m: "%.3f" % (m["test_mean_y"] / m["ref_mean_y"])
        columns = [("export", lambda v, n: light(n, "pruned")), ("no bake", lambda v, n: light(n, "no bake")),
                   ("view's light", lambda v, n: light(n, "lit-v%d" % v)),
                   ("formula", lambda v, n: light(n, "formula")),
                   ("area only", lambda v, n: light(n, "area only")),
                   ("sky alone", lambda v, n: light(n, "pruned", "-sky")),
                   ("sun alone", lambda v, n: light(n, "pruned", "-sun")),
                   ("one albedo", lambda v, n: light(n, "pruned", "-flat")),
                   ("sprune render: table", lambda v, n: compare(n("sprune-unpruned"), n("sprune-table"))),
                   ("sprune render: export", lambda v, n: compare(n("sprune-unpruned"), n("sprune-export")))]
        table = [(elev, azim, sun, name, [f(v, name) for _, f in columns])
                 for v, (elev, azim, sun, name) in enumerate(cases)]
        print("\nMean luminance, pruned over unpruned, and coverage (mean alpha), pruned over unpruned:")
        print("| view | sun | coverage | " + " | ".join(c for c, _ in columns) + " |")
        print("|---|---|---|" + "---|" * len(columns))
        for elev, azim, sun, name, ms in table:
            cover = out[name("pruned")]["coverage"] / out[name("unpruned")]["coverage"]
            print("| %g°, %g° | %s | %.3f | %s |" % (elev, azim, ",".join("%g" % x for x in sun), cover,
                                                   " | ".join(ratio(m) for m in ms)))
        print("\nDetail contrast:")
        print("| view | sun | " + " | ".join(c for c, _ in columns) + " |")
        print("|---|---|" + "---|" * len(columns))
        for elev, azim, sun, name, ms in table:
            print("| %g°, %g° | %s | %s |" % (elev, azim, ",".join("%g" % x for x in sun),
                                           " | ".join("%.3f" % m["detail_contrast_ratio"] for m in ms)))
    if a.goal:
        for elev, azim, sun, m, noise, share in rows:
            check(m["mean_rel_error"] <= 0.03 and 0.8 <= m["detail_contrast_ratio"] <= 1.25,
                  "view %g°, %g°, sun %s: mean_rel_error %.4f (<= 0.03), detail_contrast_ratio %.3f"
                  " ([0.8, 1.25])" % (elev, azim, sun, m["mean_rel_error"], m["detail_contrast_ratio"]))


if __name__ == "__main__":
    sys.exit(main())
