#!/usr/bin/env python3
"""The sprune Blender add-on (src/blender/sprune_blender) in Debian's Blender.

--cycles (CTest: blender_addon_cycles): check_cycles.py's Sapling tree,
view, light and Cycles settings, but the tree is Blender's own mesh (the
PLY sapling_tree.py writes, imported) marked for pruning, and the add-on
prunes it at render time for the camera, through the file it prepares and
calibrates in its cache: h is set so that the camera's z prunes to u = 0.1
(z from `sprune prune --distance` on the same leaves). Checked: the add-on's
u within 0.001 of 0.1, and against the same mesh unmarked, mean_rel_error
<= 0.03 and detail_contrast_ratio in [0.8, 1.25]. Reported: Cycles' own
peak memory and render time (its stats lines; each rendered twice,
alternating), pruned against unpruned.

--behaviour (CTest: blender_addon): addon_checks.py on a 2,000-leaf plant:
a save during the render and after it keeps the original mesh and none of
the stand-ins; bad input (a curve marked, a mesh with no faces, a missing
cache folder, a read-only .blend folder) gives one message each and the
render goes on unpruned; an animation (--frames, 24 in CTest) prunes each
frame for its own camera; --instances collection instances (200 in CTest),
10 particles and 4 geometry-nodes instances, each at its own distance's u
level, one mesh a level, and none of the plant's own leaves drawn. Also:
the opacity fade (the stand-in is the module's fade='opacity' prune, its
material a copy that reads the leaves' opacity, the plant's own material
untouched); the preparation's progress, step by step (background mode's
lines; the status bar's timer given a fake window manager); the panel
drawn into a fake layout, and Prepare now's poll().

--install BUILD_DIR (CTest: blender_addon_install): `cmake --install
BUILD_DIR --prefix` a temporary folder, then Blender, told of that prefix's
scripts folder only (BLENDER_USER_SCRIPTS, as Preferences > File Paths >
Scripts would), enables the add-on by its name: checked that it finds the
installed module and the installed program, without SPRUNE_CLI or a path.

Exit 0: passed; 1: a check failed; 77: blender is not installed (skipped).
Usage: check_addon.py SPRUNE_EXE MODULE_DIR (--cycles | --behaviour | --install BUILD_DIR)
         [--frames N] [--instances N] [--work DIR]
"""
import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

import check_cycles as cc
from check_cycles import check, compare, failures, run

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.path.join(HERE, "..", "..", "src", "blender")
U_LEVELS = 4


def blender(script, *args):
    """Blender's stdout, for Cycles' stats lines and the add-on's reports."""
    return cc.blender(script, *args)


def cycles_stats(stdout):
    """Per render (in order), from Cycles' stats lines: its own peak memory
    (MB), the render's time (s) and the part of it before the first sample
    (the scene's sync and BVH build)."""
    stats, peak, synced, total = [], None, None, None
    for line in stdout.splitlines():
        m = re.search(r"Time:(\d+):(\d+\.\d+) .*\| Mem:[\d.]+M, Peak:([\d.]+)M \|.*\| (.*)$", line)
        if m:
            total, peak = 60 * int(m.group(1)) + float(m.group(2)), float(m.group(3))
            if m.group(4).startswith("Sample 0/"):
                synced = total
        if line.startswith("render_cycles: wrote") and total is not None:
            stats.append({"peak": peak, "time": total, "sync": synced})
            peak = synced = total = None
    return stats


def check_cycles_goal(a, path):
    blender(cc.SAPLING, "fine-broadleaf", path("tree.ply"))
    run([cc.SPRUNE, "prepare", path("tree.ply"), "-o", path("probe.sprune"), "--no-calibrate"])
    info = json.loads(run([cc.SPRUNE, "info", path("probe.sprune"), "--json"]))
    lo, hi = info["bounds"]
    centre = [(l + h) / 2 for l, h in zip(lo, hi)]
    distance = (hi[2] - lo[2]) / (cc.FILL * 2 * math.tan(math.radians(cc.FOV / 2)))
    z = cc.prune(path("probe.sprune"), path("probe.ply"), "--distance", repr(distance), "--fov", repr(cc.FOV),
                 "--height", str(cc.SIZE))["z"]
    check(z > 1, "z = %.3f at distance %.3f: a leaf is smaller than a pixel" % (z, distance))
    h = z ** (math.log(2) / math.log(1 / cc.U)) if z > 1 else 3.0
    elev, azim, *sun = [float(x) for x in cc.TEST_VIEW.split(",")]
    e, az = math.radians(elev), math.radians(azim)
    camera = [centre[0] + distance * math.cos(e) * math.sin(az),
              centre[1] - distance * math.cos(e) * math.cos(az), centre[2] + distance * math.sin(e)]
    base = {"mesh": "tree", "camera": camera, "look_at": centre, "sun": sun, "seed": 1}
    os.makedirs(path("cache"), exist_ok=True)
    job = {"meshes": {"tree": path("tree.ply")}, "size": cc.SIZE, "samples": cc.SAMPLES, "fov": cc.FOV,
           "sky": cc.SKY, "renders": [dict(base, prune=False, output=path("unpruned.exr")),
                                      dict(base, prune=True, output=path("pruned.exr")),
                                      # again, for the times (a loaded machine's are noisy)
                                      dict(base, prune=False, output=path("unpruned-2.exr")),
                                      dict(base, prune=True, output=path("pruned-2.exr"))],
           "addon": {"path": ADDON, "module": a.module, "cache": path("cache"), "settings": {"h": h}}}
    with open(path("job.json"), "w") as f:
        json.dump(job, f)
    stdout = blender(os.path.join(HERE, "render_cycles.py"), path("job.json"))
    with open(path("job.out.json")) as f:
        out = {r["output"]: r for r in json.load(f)["renders"]}
    pruned = out[path("pruned.exr")]["sprune"]["objects"]["tree"]["direct"][0]
    print("the add-on pruned: u %.4f, kept %d of %d, z %.3f at distance %.3f (h %.4f)"
          % (pruned["u"], pruned["kept"], pruned["total"], pruned["z"], pruned["distance"], h))
    check(abs(pruned["u"] - cc.U) <= 1e-3, "the add-on's u = %.5f (want %g)" % (pruned["u"], cc.U))
    m = compare(path("unpruned.exr"), path("pruned.exr"))
    check(m["mask_pixels"] >= 2000, "the tree covers %d pixels (>= 2000)" % m["mask_pixels"])
    check(m["mean_rel_error"] <= 0.03 and 0.8 <= m["detail_contrast_ratio"] <= 1.25,
          "view %s: mean_rel_error %.4f (<= 0.03), detail_contrast_ratio %.3f ([0.8, 1.25])"
          % (cc.TEST_VIEW, m["mean_rel_error"], m["detail_contrast_ratio"]))
    stats = cycles_stats(stdout)
    check(len(stats) == 4 and all(r["sync"] is not None for r in stats),
          "Cycles' stats read for the four renders (%d)" % len(stats))
    if len(stats) == 4:
        mean = lambda key, first: sum(r[key] for r in stats[first::2]) / 2
        # Cycles drew the stand-in, not the tree: a fifth of the leaves, less device memory.
        check(mean("peak", 1) < mean("peak", 0), "Cycles' peak memory, pruned %.2f MB < unpruned %.2f MB"
              % (mean("peak", 1), mean("peak", 0)))
        print("Cycles, pruned against unpruned (two renders each, alternating, the mean): peak memory %.2f MB"
              " against %.2f MB (%.3f); render time %.2f s against %.2f s (%.3f), of which before the first"
              " sample (sync, BVH) %.2f s against %.2f s, sampling %.2f s against %.2f s (%.3f); renders: %s"
              % (mean("peak", 1), mean("peak", 0), mean("peak", 1) / mean("peak", 0),
                 mean("time", 1), mean("time", 0), mean("time", 1) / mean("time", 0),
                 mean("sync", 1), mean("sync", 0), mean("time", 1) - mean("sync", 1),
                 mean("time", 0) - mean("sync", 0),
                 (mean("time", 1) - mean("sync", 1)) / (mean("time", 0) - mean("sync", 0)),
                 ", ".join("%.2f s" % r["time"] for r in stats)))
        print("the add-on's own work before the pruned renders (render_pre: preparing and calibrating the"
              " first time, then pruning and building the mesh): %.1f s, then %.1f s"
              % (out[path("pruned.exr")]["seconds"] - stats[1]["time"],
                 out[path("pruned-2.exr")]["seconds"] - stats[3]["time"]))


def messages(stdout):
    return [line for line in stdout.splitlines() if line.startswith("Warning: sprune: ")]


def check_behaviour(a, path):
    run([cc.SPRUNE, "generate", "plant", "--leaves", "2000", "-o", path("plant.ply")])
    results = {}
    os.chmod(path(""), 0o755)
    for case in ("save", "bad", "readonly", "animation", "instances"):
        work = path(case)
        os.makedirs(work)
        as_user = []
        if case == "readonly" and os.geteuid() == 0:
            # root writes into a read-only folder anyway: run as nobody, in
            # a folder of its own.
            as_user = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "env", "HOME=" + work]
            os.chown(work, 65534, 65534)
        job = {"addon": ADDON, "module": a.module, "plant": path("plant.ply"), "work": work,
               "images": path("images"), "frames": a.frames, "instances": a.instances, "case": case}
        os.makedirs(job["images"], mode=0o777, exist_ok=True)
        os.chmod(job["images"], 0o777)
        job_path = os.path.join(work, "job.json")  # its results beside it, where it may write
        with open(job_path, "w") as f:
            json.dump(job, f)
        stdout = run([*as_user, cc.BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                      os.path.join(HERE, "addon_checks.py"), "--", job_path])
        with open(os.path.join(work, "job.%s.json" % case)) as f:
            results[case] = (json.load(f), stdout)

    r, stdout = results["save"]
    during = r["during"][0]
    check(during["stand_ins"] == 1 and during["data"] != r["before"][0] and during["data_after_save"] == during["data"],
          "during the render the plant draws a stand-in (%d), its data moved aside (%s), and still after a save"
          % (during["stand_ins"], during["data"]))
    for name in ("during.blend", "after.blend"):
        saved = r[name]
        check(saved["mesh"] == r["before"] and saved["objects"] == ["camera", "plant"]
              and saved["collections"] == ["Collection"],
              "%s holds the original mesh %s and no stand-in (objects %s, collections %s)"
              % (name, saved["mesh"], saved["objects"], saved["collections"]))
    check(r["after_render"] == r["before"], "after the render the plant's mesh is its own: %s" % r["after_render"])
    check(r["pruned"]["objects"]["plant"]["direct"][0]["u"] < 1, "the plant was pruned (u %.3f)"
          % r["pruned"]["objects"]["plant"]["direct"][0]["u"])

    first, again, edited = r["cache"]
    prepared = [line for line in stdout.splitlines() if line.startswith("sprune: prepared and calibrated")]
    check(first == [] and len(again) == 1 and set(again) < set(edited) and len(edited) == 2 and len(prepared) == 3,
          "the cache: %s after a render, the same after another (nothing prepared), one more file after an "
          "edit; prepared 3 times (the first .blend, after.blend, the edit): %d" % (again, len(prepared)))

    # The preparation's progress, as background mode shows it (a line per
    # step; in the interface, the status bar: status.py): each of the three
    # preparations its two steps, then done.
    steps = [line for line in stdout.splitlines() if re.match(r"sprune: (preparing|calibrating) 'plant'", line)
             or line.startswith("sprune: prepared and calibrated")]
    want = ["sprune: preparing 'plant' (step 1 of 2)", "sprune: calibrating 'plant' (step 2 of 2)", "done"] * 3
    check([("done" if l.startswith("sprune: prepared") else l) for l in steps] == want,
          "the progress of each preparation at render time, step by step: %s" % steps)

    fade = r["fade"]
    check(fade["positions_equal"] and fade["opacity_equal"],
          "the opacity fade: the stand-in's vertices and its faces' opacity are the module's fade='opacity' "
          "prune (u %.3f, kept %d)" % (fade["u"], fade["kept"]))
    check(0 < fade["opacity_range"][0] < 1 and fade["opacity_range"][1] == 1 and fade["fading_faces"] > 0,
          "the opacity fade: opacity in %s, %d faces fading" % (fade["opacity_range"], fade["fading_faces"]))
    check(fade["scale_range"][0] == fade["scale_range"][1] and fade["area_fade_opacity"]
          and fade["area_scale_range"][0] < fade["area_scale_range"][1],
          "the opacity fade: every kept leaf at one scale (%s), where the area fade's shrink (%s) and have no "
          "opacity" % (fade["scale_range"], fade["area_scale_range"]))
    check(fade["material"] == "leaf (sprune opacity fade)"
          and fade["mix_from"] == [["ShaderNodeAttribute", "sprune_opacity"]]
          and fade["mix_to"] == ["ShaderNodeOutputMaterial"],
          "the opacity fade: the stand-in's material %s mixes by %s into %s"
          % (fade["material"], fade["mix_from"], fade["mix_to"]))
    check(fade["after"] == {"materials": ["leaf"], "leaf_nodes": True, "copies_left": []},
          "after the opacity fade's render the plant has its own material, unchanged, and no copy is left: %s"
          % fade["after"])

    r, stdout = results["bad"]
    said = messages(stdout)
    wanted = [("a curve", "is a curve, not a mesh"), ("no faces", "has no faces"),
              ("missing", "does not exist")]
    for name, text in wanted:
        found = [m for m in said if text in m]
        # Once a render job: three for the curve and the faceless mesh, the
        # last with a cache folder that exists.
        want = 2 if name == "missing" else 3
        check(len(found) == want, "'%s': %d message(s) (want %d, one a render): %s" % (name, len(found), want, found))
    check(r["results"]["missing folder"]["objects"] == {}, "a missing cache folder: the plant rendered unpruned")
    shared = r["results"]["shared"]["objects"]
    check(sorted(shared) == ["plant", "plant copy"], "both objects sharing a mesh pruned: %s" % sorted(shared))
    check(r["shared"] == ["plant", False, 2], "a mesh shared by two marked objects: theirs again, no fake user, "
          "2 users: %s" % r["shared"])
    check(r["mesh"][1:] == [8000, 2000, r["mesh"][3]] and r["mesh"][0] == "plant" and not r["stand_ins_left"],
          "after the bad renders the plant's mesh is its own and no stand-in is left (%s)" % r["stand_ins_left"])
    check(r["bad_objects"] == [["a curve", "a curve", None], ["no faces", "points", 3]],
          "the curve and the mesh with no faces keep their own data: %s" % r["bad_objects"])

    r, stdout = results["readonly"]
    said = messages(stdout)
    check(len(said) == 1 and "cannot make the cache folder" in said[0] and r["pruned"]["objects"] == {},
          "a read-only .blend folder: one message (%s), the plant rendered unpruned" % said)
    check(r["mesh"][:3] == ["plant", 8000, 2000], "the plant's mesh is its own after it: %s" % r["mesh"])

    r, stdout = results["animation"]
    ui = r["ui"]
    check(ui["lock_interface"], "marking an object turns the render's Lock Interface on")
    settings = ["enabled", "h", "transition", "fade", "kmax", "area", "contrast", "table", "bake",
                "sprune_cache_dir"]
    check(ui["panel mesh"] == [["prop", name, True] for name in settings] + [["operator", "sprune.prepare", True]],
          "the panel of a mesh: its header's tick, every setting (each a property), Prepare now: %s"
          % ui["panel mesh"])
    check(ui["panel camera"] == [["prop", "enabled", True],
                                 ["label", "Only meshes are pruned: this renders unpruned"]],
          "the panel of a camera: its tick and why it is not pruned: %s" % ui["panel camera"])
    check(ui["poll"] == {"mesh": True, "camera": False, "none": False}, "Prepare now's poll(): %s" % ui["poll"])
    interval, idle = ui["intervals"]
    shown, again, queued, cleared, idle_again = ui["status"]
    text = shown[1][0][0] if shown[1][0] else ""
    check(not ui["timer registered"] and shown[0] == interval and shown[1] == [[text], [text]]
          and re.fullmatch(r"sprune: calibrating 'x' \(\d+ s\)", text) and shown[2] == [["begin", 0, 2], ["update", 1]],
          "the status bar's timer (not registered in background): the text in each window's status bar, the "
          "cursor's progress begun at step 2 of 2: %s" % shown)
    check(again == [interval, 2, shown[2] + [["update", 1]]], "its next run updates them: %s" % again)
    check(queued == ["reported from a thread"] and cleared == [idle, [None, None], again[2] + [["end"]], []]
          and idle_again == [idle, 3, cleared[2]],
          "a report from another thread waits for the timer; when the preparation ends the timer clears the "
          "status bars and ends the progress, once: %s, %s, %s" % (queued, cleared, idle_again))
    check(messages(stdout) == ["Warning: sprune: reported from a thread"],
          "the timer puts the thread's message in Blender's report: %s" % messages(stdout))
    steps = [line for line in stdout.splitlines() if re.match(r"sprune: (preparing|calibrating) 'plant'", line)]
    check(steps == ["sprune: preparing 'plant' (step 1 of 2)", "sprune: calibrating 'plant' (step 2 of 2)"],
          "Prepare now's progress, step by step: %s" % steps)
    prepared = [line for line in stdout.splitlines() if line.startswith("sprune: prepared and calibrated")]
    check(r["prepare_operator"] == ["FINISHED"] and len(prepared) == 1,
          "Prepare now: %s, and the animation's frames prepared nothing more (%d in all)"
          % (r["prepare_operator"], len(prepared)))
    frames = r["frames"]
    check([f["frame"] for f in frames] == list(range(1, a.frames + 1)),
          "%d frames rendered, each pruned (%s)" % (len(frames), [f["frame"] for f in frames]))
    us = []
    for f in frames:
        d = f["objects"]["plant"]["direct"][0]
        eye = r["camera_path"]["first"] + r["camera_path"]["step"] * (f["frame"] - 1)
        # the camera at (0, -eye, 1) looks at the plant's base; the distance
        # is to the bounds' centre, so about the eye distance (within the
        # plant's half-height, 1)
        us.append(d["u"])
        check(abs(d["distance"] - eye) < 0.1, "frame %d: pruned at distance %.3f for the camera at %.1f (u %.4f)"
              % (f["frame"], d["distance"], eye, d["u"]))
    check(all(b < a_ for a_, b in zip(us, us[1:])), "u falls as the camera recedes: %s"
          % ", ".join("%.4f" % u for u in us))

    r, _ = results["instances"]
    inst = r["pruned"]["objects"]["plant"]["instances"]
    extra = 10 + 4  # the particles and the geometry-nodes instances
    check(len(inst) == a.instances + extra, "%d instances pruned (want %d collection instances, 10 particles,"
          " 4 geometry-nodes instances)" % (len(inst), a.instances))
    levels = sorted({i["level"] for i in inst})
    ok = True
    for i in inst:
        level = 0 if i["u"] >= 1 else math.floor(-U_LEVELS * math.log2(i["u"]) + 1e-9)
        ok &= i["level"] == level and 2 ** (-i["level"] / U_LEVELS) >= i["u"]
    check(ok, "each instance at the level of its own u (rounded up to 2^(-i/4))")
    distances = sorted({round(i["distance"], 3) for i in inst})
    check(len(levels) >= 3 and len(distances) >= a.instances // 2,
          "%d levels for %d distances (%.1f to %.1f)" % (len(levels), len(distances), distances[0], distances[-1]))
    during = r["during"]
    check(len(during["meshes"]) == len(levels), "one pruned mesh a level: %d meshes, %d levels"
          % (len(during["meshes"]), len(levels)))
    check(during["stand_ins"] == len(inst) and during["unpruned"] == 0,
          "the render draws %d stand-ins and %d unpruned plants" % (during["stand_ins"], during["unpruned"]))
    check(r["plant_mesh_after"][:3] == ["plant", 8000, 2000], "the plant's mesh is its own after the render")


def check_install(a, path):
    prefix = path("prefix")
    run(["cmake", "--install", a.install, "--prefix", prefix])
    probe = ("import addon_utils, bpy, json, sys\n"
             "module = addon_utils.enable('sprune_blender', default_set=True, handle_error=None)\n"
             "import sprune\n"
             "from sprune_blender import cache\n"
             "print('INSTALLED ' + json.dumps({'enabled': module is not None, 'module': sprune.__file__,"
             " 'program': cache.sprune_program(), 'property': hasattr(bpy.types.Object, 'sprune'),"
             " 'handlers': [h.__name__ for h in bpy.app.handlers.render_pre]}))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("SPRUNE_CLI", "PYTHONPATH")}
    env.update(PATH="/usr/bin:/bin", BLENDER_USER_SCRIPTS=os.path.join(prefix, "share", "blender", "scripts"))
    result = subprocess.run([cc.BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python-expr",
                             probe], capture_output=True, text=True, env=env)
    lines = [l for l in result.stdout.splitlines() if l.startswith("INSTALLED ")]
    check(result.returncode == 0 and len(lines) == 1, "Blender enabled the installed add-on (exit %d)%s"
          % (result.returncode, "" if lines else ": " + result.stdout[-2000:] + result.stderr[-2000:]))
    if lines:
        found = json.loads(lines[0][len("INSTALLED "):])
        print("the installed add-on: %s" % found)
        check(found["enabled"] and found["property"] and "on_render_pre" in found["handlers"],
              "enabled, its object property and render handlers registered")
        check(found["module"].startswith(prefix + os.sep) and found["program"] == os.path.join(prefix, "bin", "sprune"),
              "it uses the installed module (%s) and program (%s)" % (found["module"], found["program"]))


def main():
    ap = argparse.ArgumentParser(usage=__doc__)
    ap.add_argument("sprune")
    ap.add_argument("module")
    ap.add_argument("--cycles", action="store_true")
    ap.add_argument("--behaviour", action="store_true")
    ap.add_argument("--install")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--instances", type=int, default=200)
    ap.add_argument("--work")
    a = ap.parse_args()
    cc.SPRUNE = os.path.abspath(a.sprune)
    a.module = os.path.abspath(a.module)
    os.environ["SPRUNE_CLI"] = cc.SPRUNE  # the add-on's `sprune calibrate`
    cc.BLENDER = shutil.which("blender")
    if cc.BLENDER is None:
        print("blender is not installed: skipped")
        return 77
    work = a.work or tempfile.mkdtemp(prefix="sprune-addon-")
    os.makedirs(work, exist_ok=True)
    path = lambda name: os.path.join(work, name)
    try:
        if a.cycles:
            check_cycles_goal(a, path)
        if a.behaviour:
            check_behaviour(a, path)
        if a.install:
            check_install(a, path)
    finally:
        if not a.work:
            shutil.rmtree(work, ignore_errors=True)
    print("%d check(s) failed" % len(failures) if failures else "all checks passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
