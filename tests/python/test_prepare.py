"""sprune.prepare: from numpy arrays, the same file `sprune prepare
--no-calibrate` writes from the same mesh in a PLY (the module does not
calibrate), and what was given comes back from sprune.open."""

import numpy as np
import pytest

import sprune
from conftest import leaves, run_cli, write_ply

# (command-line flags, the same as keyword arguments)
CASES = [
    ([], {}),
    (["--order", "random", "--seed", "7", "--type", "grass", "--scale-mode", "uniform"],
     dict(order="random", seed=7, type="grass", scale_mode="uniform")),
    (["--order", "stratified", "--seed", "3", "--scale-mode", "width", "--weld", "0.5"],
     dict(order="stratified", seed=3, scale_mode="width", weld=0.5)),
]


@pytest.mark.parametrize("flags,keywords", CASES, ids=[" ".join(c[0]) or "defaults" for c in CASES])
@pytest.mark.parametrize("with_normals", [False, True])
def test_prepare_equals_the_command_line(tmp_path, flags, keywords, with_normals):
    mesh = leaves(300, seed=5, normals=with_normals)
    write_ply(tmp_path / "in.ply", **mesh)
    run_cli("prepare", tmp_path / "in.ply", "-o", tmp_path / "cli.sprune", "--no-calibrate", *flags)
    f = sprune.prepare(**mesh, path=tmp_path / "module.sprune", **keywords)
    assert isinstance(f, sprune.File) and f.path == str(tmp_path / "module.sprune")
    assert (tmp_path / "module.sprune").read_bytes() == (tmp_path / "cli.sprune").read_bytes()


def test_what_goes_in_comes_out(tmp_path):
    mesh = leaves(500, seed=9, normals=True)
    f = sprune.prepare(**mesh, path=tmp_path / "x.sprune", order="random", seed=2, type="leaf")
    assert f.element_count == 500 and f.face_count == 500 and f.has_normals
    assert (f.order, f.seed, f.types[0]["name"]) == ("random", 2, "leaf")
    assert f.vertex_count == len(mesh["positions"])
    # The same vertices (position, colour, normal), reordered with their elements.
    given = np.hstack([mesh["positions"], mesh["colors"], mesh["normals"]])
    stored = np.hstack([f.positions, f.colors, f.normals])
    sort = lambda rows: rows[np.lexsort(rows.T[::-1])]
    np.testing.assert_array_equal(sort(stored), sort(given))
    # The same faces, as sets of corner positions.
    corner_sets = lambda positions, faces: sorted(
        tuple(sorted(map(tuple, positions[list(dict.fromkeys(face))]))) for face in faces)
    assert corner_sets(f.positions, f.faces) == corner_sets(mesh["positions"], mesh["faces"])
    # Triangles stay triangles (every third leaf), stored with the third index repeated.
    assert int(np.sum(f.faces[:, 3] == f.faces[:, 2])) == 167


def test_input_forms(tmp_path):
    # A (F, k) integer array, float64 positions, 8-bit sRGB colours, per-face colours.
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                          [5, 0, 0], [6, 0, 0], [6, 1, 0], [5, 1, 0]], dtype=np.float64)
    quads = np.array([[0, 1, 2, 3], [4, 5, 6, 7]], dtype=np.int32)
    codes = np.full((8, 3), 188, dtype=np.uint8)
    f = sprune.prepare(positions, quads, codes, path=tmp_path / "a.sprune")
    assert f.element_count == 2 and f.faces.shape == (2, 4)
    np.testing.assert_array_equal(f.colors, sprune.srgb8_to_linear(codes).astype(np.float32))
    face_colors = np.array([[0.25, 0.5, 1.0], [2.0, -1.0, 0.5]])  # clamped to [0, 1]
    f = sprune.prepare(positions, quads, face_colors=face_colors, path=tmp_path / "b.sprune")
    assert sorted(map(tuple, np.unique(f.colors, axis=0))) == [(0.25, 0.5, 1.0), (1.0, 0.0, 0.5)]
    # Polygons of any size as lists: a pentagon becomes a quad and a triangle.
    pentagon = [[0, 0, 0], [1, 0, 0], [1.5, 1, 0], [0.5, 1.5, 0], [-0.5, 1, 0]]
    f = sprune.prepare(pentagon + [[9, 9, 9], [10, 9, 9], [9, 10, 9]], [[0, 1, 2, 3, 4], [5, 6, 7]],
                       path=tmp_path / "c.sprune")
    assert f.element_count == 2 and f.face_count == 3
    # Unsigned index arrays, and faces from a generator, as well.
    f = sprune.prepare(positions, quads.astype(np.uint64), path=tmp_path / "d.sprune")
    assert f.element_count == 2 and f.faces.shape == (2, 4)
    f = sprune.prepare(positions, (list(q) for q in quads), path=tmp_path / "e.sprune")
    assert f.element_count == 2 and f.faces.shape == (2, 4)


def test_output_is_replaced_whole(tmp_path):
    mesh = leaves(50, seed=1)
    target = tmp_path / "x.sprune"
    first = sprune.prepare(**mesh, path=target)
    before = target.read_bytes()
    with pytest.raises(sprune.Error):
        sprune.prepare(mesh["positions"], [[0, 1, 10**6]], path=target)
    assert target.read_bytes() == before  # a failure leaves it untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.sprune"]  # no temporary left
    assert first.element_count == 50


def test_calibrated_by_the_command_line(tmp_path):
    # The module's file, calibrated by `sprune calibrate` (docs/python.md),
    # is the file `sprune prepare` writes, which calibrates by default.
    mesh = leaves(300, seed=5)
    write_ply(tmp_path / "in.ply", **mesh)
    run_cli("prepare", tmp_path / "in.ply", "-o", tmp_path / "cli.sprune")
    sprune.prepare(**mesh, path=tmp_path / "module.sprune")
    run_cli("calibrate", tmp_path / "module.sprune")
    assert (tmp_path / "module.sprune").read_bytes() == (tmp_path / "cli.sprune").read_bytes()
