"""File.prune: the same elements, scales, colours and plan as `sprune prune`
with the same flags, read back from the PLY it writes."""

import json

import numpy as np
import pytest

import sprune
from conftest import read_ply, run_cli

# (command-line flags, the same as keyword arguments)
CASES = [
    (["--u", "0.3"], dict(u=0.3)),
    (["--z", "4", "--h", "2.5", "--transition", "0.2", "--kmax", "16", "--k1", "3"],
     dict(z=4, h=2.5, transition=0.2, kmax=16, k1=3)),
    (["--distance", "60", "--fov", "30", "--height", "720", "--no-area"],
     dict(distance=60, fov=30, height=720, area=False)),
    (["--u", "0.2", "-t", "0", "--exact-area", "--no-contrast"],
     dict(u=0.2, t=0, exact_area=True, contrast=False)),
    (["--z", "12", "--exact-area"], dict(z=12, exact_area=True)),
    (["--z", "0.5"], dict(z=0.5)),
    (["--u", "0.3", "--no-bake"], dict(u=0.3, bake=False)),
    (["--u", "0.3", "--sun-dir", "0.3,-0.5,0.8", "--sun-color", "1,0.9,0.8", "--sky", "0.2,0.3,0.4"],
     dict(u=0.3, sun_dir=(0.3, -0.5, 0.8), sun_color=(1, 0.9, 0.8), sky=(0.2, 0.3, 0.4))),
]


@pytest.mark.parametrize("flags,keywords", CASES, ids=[" ".join(c[0]) for c in CASES])
@pytest.mark.parametrize("which", ["plant", "leafy"])
def test_prune_equals_the_command_line(request, tmp_path, which, flags, keywords):
    path = request.getfixturevalue(which)
    out = tmp_path / "cli.ply"
    plan = json.loads(run_cli("prune", path, *flags, "--json", "-o", out).stdout)
    del plan["output"]
    f = sprune.open(path)
    r = f.prune(**keywords)
    assert r.plan == plan
    assert (r.u, r.z, r.kept, r.total, r.alpha, r.k, r.k1, r.t) == tuple(
        plan[key] for key in ("u", "z", "kept", "total", "alpha", "k", "k1", "t"))
    cli = read_ply(out)
    # Positions and normals bit for bit; colours through the PLY's 8-bit sRGB.
    np.testing.assert_array_equal(r.positions, cli["positions"])
    if f.has_normals:
        np.testing.assert_array_equal(r.normals, cli["normals"])
    else:
        assert r.normals is None and cli["normals"] is None
    np.testing.assert_array_equal(sprune.linear_to_srgb8(r.colors), cli["colors"])
    corners = [tuple(face[:3]) if face[3] == face[2] else tuple(face) for face in r.faces]
    assert corners == cli["faces"]
    # And the module writes the same file, byte for byte.
    r.write_ply(tmp_path / "module.ply")
    assert (tmp_path / "module.ply").read_bytes() == out.read_bytes()


def test_result_arrays(opened):
    f = opened
    r = f.prune(u=0.25, table=False)  # s(x) itself, not the file's calibrated area factor
    kept = r.kept
    assert len(r) == kept == len(r.elements) == len(r.scale)
    e = f.elements[:kept]
    np.testing.assert_array_equal(r.elements, e)
    vertex_count = int(e["vertex_count"].sum())
    assert r.positions.shape == r.colors.shape == (vertex_count, 3)
    np.testing.assert_array_equal(r.face_element, np.repeat(np.arange(kept), e["face_count"]))
    # Faces and records are the file's own bytes; the new vertices are the result's.
    assert np.shares_memory(r.faces, f.faces) and np.shares_memory(r.elements, f.raw)
    assert not np.shares_memory(r.positions, f.raw)
    assert np.shares_memory(r.positions, r.vertices) and r.positions.base is r
    for array in (r.positions, r.colors, r.faces, r.elements, r.scale, r.face_element):
        assert not array.flags.writeable
    # The scales follow s(x): s_max first, never increasing, none above s_max.
    assert r.scale[0] == pytest.approx(r.plan["s_max"])
    assert np.all(np.diff(r.scale) <= 1e-12)
    # s(x) from FORMULAS.md 5, written out (u = 0.25, trans = 0.1: t = 0.1,
    # s_max = 1/u = 4, s_min = 0): 4 below u - t = 0.15, the ramp
    # 4 (0.35 - x) / 0.2 to u + t = 0.35, nothing read beyond.
    assert (r.u, r.t) == (0.25, pytest.approx(0.1))
    assert kept == int(np.ceil(0.35 * r.total - 1e-9))
    x = (np.arange(kept) + 0.5) / r.total
    expected = np.where(x < 0.15, 4.0, 4.0 * (0.35 - x) / 0.2)
    np.testing.assert_allclose(r.scale, expected, rtol=1e-12, atol=1e-12)


def test_opacity_fade(opened):
    # fade="opacity" (sprune render's --fade): the same plan and colours, every
    # kept element at the full scale s_max = 4, and its opacity s(x_i) / s_max,
    # so that scale times opacity is the area fade's scale.
    f = opened
    area = f.prune(u=0.25, table=False)
    faded = f.prune(u=0.25, table=False, fade="opacity")
    assert area.opacity is None
    assert faded.plan == area.plan
    np.testing.assert_array_equal(faded.colors, area.colors)
    np.testing.assert_array_equal(faded.scale, np.full(faded.kept, 4.0))
    assert faded.opacity.dtype == np.float32 and faded.opacity.shape == (faded.kept,)
    assert not faded.opacity.flags.writeable
    np.testing.assert_allclose(faded.scale * faded.opacity, area.scale, rtol=1e-6, atol=1e-6)
    # Before the transition region (x < u - t) nothing fades: those elements
    # are where the area fade puts them, bit for bit; in it they are larger.
    full = faded.opacity == 1
    assert 0 < full.sum() < faded.kept and np.all(faded.opacity > 0)
    vertex_element = np.repeat(np.arange(faded.kept), faded.elements["vertex_count"])
    np.testing.assert_array_equal(faded.positions[full[vertex_element]], area.positions[full[vertex_element]])
    assert not np.array_equal(faded.positions, area.positions)
    # With no transition region every opacity is 1; at u = 1 there is none.
    # Either way the elements are where the area fade puts them.
    for keywords in (dict(u=0.25, t=0), dict(u=1)):
        sharp = f.prune(table=False, fade="opacity", **keywords)
        if keywords["u"] == 1:
            assert sharp.opacity is None
        else:
            np.testing.assert_array_equal(sharp.opacity, np.ones(sharp.kept, np.float32))
        np.testing.assert_array_equal(sharp.positions, f.prune(table=False, **keywords).positions)
    with pytest.raises(sprune.Error, match="fade"):
        f.prune(u=0.25, fade="blur")


def test_near_keeps_everything_bit_for_bit(opened):
    # z <= 1 (and u = 1): u = 1, alpha = 1, the output is the input.
    for r in (opened.prune(z=1), opened.prune(u=1)):
        assert r.kept == r.total == opened.element_count and r.alpha == 1
        np.testing.assert_array_equal(r.positions, opened.positions)
        np.testing.assert_array_equal(r.colors, opened.colors)


def test_the_result_keeps_the_file_alive(plant):
    r = sprune.open(plant).prune(u=0.5)
    faces = r.faces
    del r
    assert isinstance(faces.base.file, sprune.File)
    assert faces.max() < faces.base.positions.shape[0]


def test_math():
    assert sprune.u_of_z(1) == 1 and sprune.u_of_z(0.5) == 1
    assert sprune.u_of_z(3, h=3) == pytest.approx(0.5)
    assert sprune.u_of_z(9, h=3) == pytest.approx(0.25)
    np.testing.assert_allclose(sprune.u_of_z(np.array([1, 3, 9])), [1, 0.5, 0.25])
    region = sprune.transition(0.5, 0.1)
    assert region == {"u": 0.5, "t": 0.1, "s_min": 0.0, "s_max": 2.0}
    # s integrates to 1 over [0, 1] (midpoint rule on a fine grid).
    x = (np.arange(200000) + 0.5) / 200000
    for u, t in ((0.5, 0.1), (0.05, 0.3), (0.9, 0.5), (0.3, 0)):
        assert sprune.area_scale(x, u, t).mean() == pytest.approx(1, abs=1e-4)
    assert sprune.kept_count(0.1, 2000, 0.1) == 400  # ceil((0.1 + 0.1) * 2000)
    # Equation 1 and 17 against numbers worked by hand, not the module's own
    # functions: u(z) = z^(-ln 2 / ln h); alpha^2 = min(u k1 z^2, kmax) / min(k1 z^2, kmax).
    assert sprune.u_of_z(27, h=3) == pytest.approx(0.125, rel=1e-14)
    assert sprune.u_of_z(100, h=10) == pytest.approx(0.25, rel=1e-14)
    assert sprune.contrast_alpha(0.5, 3, 1, 121) == pytest.approx(0.5 ** 0.5, rel=1e-14)
    assert sprune.contrast_alpha(0.125, 27, 1, 121) == pytest.approx((91.125 / 121) ** 0.5, rel=1e-14)
    assert sprune.contrast_alpha(1, 5, 2) == 1
    assert sprune.contrast_alpha(0.25, 100, 1, 64) == pytest.approx(1.0)  # both clamped at kmax
    assert sprune.contrast_alpha(0.25, 1, 1, 64) == pytest.approx(0.5)
    np.testing.assert_array_equal(sprune.linear_to_srgb8(np.array([0.0, 1.0, -1, 2])),
                                  [0, 255, 0, 255])
    codes = np.arange(256, dtype=np.uint8)
    np.testing.assert_array_equal(sprune.linear_to_srgb8(sprune.srgb8_to_linear(codes)), codes)
    for bad in (256, -1, [3, 300]):  # refused, not wrapped to a valid code
        with pytest.raises(sprune.Error, match="outside"):
            sprune.srgb8_to_linear(bad)


def test_write_ply_writes_strands_as_the_command_line_does(tmp_path):
    fur = tmp_path / "fur.sprune"
    run_cli("generate", "fur", "--strands", "300", "-o", fur)
    run_cli("prune", fur, "--u", "0.4", "-o", tmp_path / "cli.ply")
    sprune.open(fur).prune(u=0.4).write_ply(tmp_path / "module.ply")
    written = (tmp_path / "module.ply").read_bytes()
    assert b"element strand " in written and b"property float width" in written
    assert written == (tmp_path / "cli.ply").read_bytes()
