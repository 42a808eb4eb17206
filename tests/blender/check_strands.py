#!/usr/bin/env python3
"""A pruned fur ball's strand export rendered in Blender's Cycles as curves
beside the unpruned one (CTest: blender_strands_export).

`sprune generate fur --strands N` grows the fur ball; `sprune prune --u U`
writes it pruned (the kept strands widened by 1/u, recoloured by the
formula's contrast: the generated fur has no calibration table) and `--u 1` unpruned, both
as PLY with sprune's strand element (float colours, a width per point).
Cycles (render_cycles.py) turns each into curves of radius width / 2 (a
geometry-nodes Mesh to Curve, drawn as Cycles' round hair curves) and
renders both with one camera, sun, constant grey sky and sample count
(direct light only, a 1-pixel box filter, no denoising), the camera where
the ball fills 80% of the frame's height, to linear transparent EXR, and
`sprune compare` measures them.

Checked, the setup: u within 0.001 of U; the curves Cycles draws have the
files' widths / 2 as radii (render_cycles.py); the unpruned ball covers at
least 2,000 pixels; Cycles' noise (two seeds of the unpruned ball: mean
error <= 0.005, detail contrast in [0.97, 1.03]) does not dominate. With
--goal, the goal too: mean_rel_error <= 0.03 and detail_contrast_ratio in
[0.8, 1.25] on every view: the test's (elevation 10°, azimuth 0°, sprune's
default sun) and those --view adds (scripts/lab/fur's other two,
45,120,-0.6,0.2,0.75 and -20,240,0.7,0.6,0.4). The export misses it on
each, calibrated or not (docs/meshes.md, "Strands in Cycles"), so CTest
runs the setup alone.
Printed per view: the luminance and the coverage (mean alpha), pruned over
unpruned.

Exit 0: passed; 1: a check failed; 77: blender is not installed (skipped).
Usage: check_strands.py SPRUNE_EXE [--goal] [--strands N] [--u U] [--size PX]
       [--samples N] [--view ELEV,AZIM,SX,SY,SZ]... [--work DIR] [--fur FILE.sprune]
(--fur: prune that fur file, a calibrated one say, instead of growing one.)
(--view: degrees, the camera at azimuth AZIM from -y toward +x; the sun's
direction.)
"""
import argparse
import json
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
import check_cycles as cc  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
FOV, SKY, FILL = 40.0, 0.3, 0.8
TEST_VIEW = "10,0,0.3,-0.5,0.8"  # scripts/lab/fur's first view, sprune's default sun


def main():
    ap = argparse.ArgumentParser(usage=__doc__.replace("%", "%%"))
    ap.add_argument("sprune")
    ap.add_argument("--goal", action="store_true")
    ap.add_argument("--strands", type=int, default=20000)
    ap.add_argument("--u", type=float, default=0.1)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--view", action="append", default=[])
    ap.add_argument("--work")
    ap.add_argument("--fur")
    return cc.run_checks(ap.parse_args(), TEST_VIEW, measure, "strands")


def measure(views, a, path):
    fur = os.path.abspath(a.fur) if a.fur else path("fur.sprune")
    if not a.fur:
        cc.run([cc.SPRUNE, "generate", "fur", "--strands", str(a.strands), "-o", fur])
    info = json.loads(cc.run([cc.SPRUNE, "info", fur, "--json"]))
    lo, hi = info["bounds"]
    centre = [(l + h) / 2 for l, h in zip(lo, hi)]
    distance = (hi[2] - lo[2]) / (FILL * 2 * math.tan(math.radians(FOV / 2)))
    plan = cc.prune(fur, path("pruned.ply"), "--u", repr(a.u))
    print("pruned: u %.4f, kept %d of %d, area factor %.4f, alpha %.4f"
          % (plan["u"], plan["kept"], plan["total"], plan["area_factor"], plan["alpha"]))
    cc.check(abs(plan["u"] - a.u) <= 1e-3, "u = %.5f (want %g)" % (plan["u"], a.u))
    cc.prune(fur, path("unpruned.ply"), "--u", "1")

    renders, cases = [], []
    for v, (elev, azim, *sun) in enumerate(views):
        e, az = math.radians(elev), math.radians(azim)
        camera = [centre[0] + distance * math.cos(e) * math.sin(az),
                  centre[1] - distance * math.cos(e) * math.cos(az), centre[2] + distance * math.sin(e)]
        name = lambda what, v=v: path("v%d-%s.exr" % (v, what))
        base = {"camera": camera, "look_at": centre, "sun": sun}
        renders += [dict(base, mesh="unpruned", seed=1, output=name("unpruned")),
                    dict(base, mesh="unpruned", seed=2, output=name("unpruned-seed2")),
                    dict(base, mesh="pruned", seed=1, output=name("pruned"))]
        cases.append((elev, azim, sun, name))
    job = {"meshes": {"unpruned": path("unpruned.ply"), "pruned": path("pruned.ply")}, "size": a.size,
           "samples": a.samples, "fov": FOV, "sky": SKY, "renders": renders}
    with open(path("job.json"), "w") as f:
        json.dump(job, f)
    cc.blender(os.path.join(HERE, "render_cycles.py"), path("job.json"))
    with open(path("job.out.json")) as f:
        out = {r["output"]: r for r in json.load(f)["renders"]}

    print("| view (elev, azim) | mean_rel_error | detail_contrast | contrast | luminance, pruned / unpruned"
          " | coverage, pruned / unpruned | noise: error | noise: detail | Cycles s, unpruned / pruned |")
    print("|---|---|---|---|---|---|---|---|---|")
    for elev, azim, sun, name in cases:
        m = cc.compare(name("unpruned"), name("pruned"))
        noise = cc.compare(name("unpruned"), name("unpruned-seed2"))
        print("| %g°, %g° | %.4f | %.3f | %.3f | %.3f | %.3f | %.4f | %.3f | %.1f / %.1f |"
              % (elev, azim, m["mean_rel_error"], m["detail_contrast_ratio"], m["contrast_ratio"],
                 m["test_mean_y"] / m["ref_mean_y"], out[name("pruned")]["coverage"] / out[name("unpruned")]["coverage"],
                 noise["mean_rel_error"], noise["detail_contrast_ratio"], out[name("unpruned")]["seconds"],
                 out[name("pruned")]["seconds"]))
        cc.check(m["mask_pixels"] >= 2000, "the unpruned ball covers %d pixels (>= 2000)" % m["mask_pixels"])
        cc.check(noise["mean_rel_error"] <= 0.005 and 0.97 <= noise["detail_contrast_ratio"] <= 1.03,
                 "Cycles' noise (seed 1 against 2): mean error %.4f (<= 0.005), detail contrast %.3f"
                 " ([0.97, 1.03])" % (noise["mean_rel_error"], noise["detail_contrast_ratio"]))
        if a.goal:
            cc.check(m["mean_rel_error"] <= 0.03 and 0.8 <= m["detail_contrast_ratio"] <= 1.25,
                     "view %g°, %g°: mean_rel_error %.4f (<= 0.03), detail_contrast_ratio %.3f ([0.8, 1.25])"
                     % (elev, azim, m["mean_rel_error"], m["detail_contrast_ratio"]))


if __name__ == "__main__":
    sys.exit(main())
