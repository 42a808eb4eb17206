"""sprune.open: the header as `sprune info` gives it, and the sections as
read-only numpy views into the file's memory map."""

import gc
import json

import numpy as np
import pytest

import sprune
from conftest import run_cli


def test_header_matches_info(plant, opened):
    info = json.loads(run_cli("info", "--json", plant).stdout)
    f = opened
    assert f.path == str(plant)
    assert (f.element_count, f.face_count, f.vertex_count) == (
        info["elements"], info["faces"], info["vertices"])
    assert len(f) == info["elements"] == 1500
    assert f.has_normals == info["has_normals"]
    assert (f.order, f.seed, f.version) == (info["order"], info["seed"], info["version"])
    assert (f.chunk_bytes, f.file_bytes) == (info["chunk_bytes"], info["file_bytes"])
    assert f.chunk_total == info["chunks"]
    np.testing.assert_array_equal(f.bounds, np.array(info["bounds"], np.float32))
    assert len(f.types) == len(info["types"]) == 1
    for mine, theirs in zip(f.types, info["types"]):
        for key in ("name", "scale_mode", "count", "mean_area", "total_area"):
            assert mine[key] == theirs[key], key
        np.testing.assert_array_equal(mine["mean_color"], theirs["mean_color"])


def test_arrays_shapes_and_layout(opened):
    f = opened
    assert f.positions.shape == f.colors.shape == (f.vertex_count, 3)
    assert f.positions.dtype == f.colors.dtype == np.float32
    assert f.faces.shape == (f.face_count, 4) and f.faces.dtype == np.uint32
    assert f.elements.shape == (f.element_count,) and f.elements.dtype.itemsize == 48
    assert f.normals is None  # the plant has none
    e = f.elements
    # Each element's vertices and faces follow the previous element's.
    np.testing.assert_array_equal(e["first_vertex"][1:], np.cumsum(e["vertex_count"])[:-1])
    np.testing.assert_array_equal(e["first_face"][1:], np.cumsum(e["face_count"])[:-1])
    assert e["first_vertex"][0] == 0 and e["first_face"][0] == 0
    np.testing.assert_array_equal(f.face_element,
                                  np.repeat(np.arange(len(e)), e["face_count"]))
    # Every face uses its own element's vertices.
    owner = e[f.face_element]
    assert np.all(f.faces >= owner["first_vertex"][:, None])
    assert np.all(f.faces < (owner["first_vertex"] + owner["vertex_count"])[:, None])
    assert np.all(f.bounds[0] <= f.positions.min(axis=0))
    assert np.all(f.positions.max(axis=0) <= f.bounds[1])


def test_views_are_zero_copy_and_read_only(opened):
    f = opened
    raw = f.raw  # the whole mapping
    assert raw.size == f.file_bytes and bytes(raw[1:4]) == b"SPR"
    for name in ("positions", "colors", "faces", "elements", "vertices"):
        array = getattr(f, name)
        assert not array.flags.owndata, name
        assert not array.flags.writeable, name
        assert array.base is f, name
        assert np.shares_memory(array, raw), name  # it lies in the mapping
        with pytest.raises(ValueError):
            array[0] = 0
    # Two views of the same bytes: the positions are the vertices' first field.
    assert np.shares_memory(f.positions, f.vertices)
    assert np.shares_memory(f.positions, f.vertices["position"])
    assert not np.shares_memory(f.positions, f.colors)  # interleaved, disjoint
    assert f.positions.strides == (24, 4)
    # Copies are said to be copies.
    assert f.face_element.flags.owndata and not np.shares_memory(f.face_element, raw)


def test_views_keep_the_file_alive(plant):
    f = sprune.open(plant)
    expected = np.array(f.positions)
    positions = f.positions
    del f
    gc.collect()
    np.testing.assert_array_equal(positions, expected)
    assert isinstance(positions.base, sprune.File)


def test_prefix_is_a_prefix_of_the_views(opened):
    f = opened
    p = f.prefix(100)
    assert len(p) == 100 and p.file is f
    count_v = int(p.elements["vertex_count"].sum())
    count_f = int(p.elements["face_count"].sum())
    np.testing.assert_array_equal(p.elements, f.elements[:100])
    np.testing.assert_array_equal(p.positions, f.positions[:count_v])
    np.testing.assert_array_equal(p.faces, f.faces[:count_f])
    assert np.shares_memory(p.positions, f.positions)
    assert p.positions.__array_interface__["data"][0] == f.positions.__array_interface__["data"][0]
    assert len(f.prefix(10**9)) == f.element_count  # clamped
    assert len(f.prefix(0)) == 0 and f.prefix(0).positions.shape == (0, 3)


def test_prefix_reads_only_its_chunks(tmp_path):
    # A file of several chunks: a small prefix verifies only the first.
    run_cli("generate", "plant", "--leaves", 4000, "--seed", 2, "-o", tmp_path / "p.ply")
    run_cli("prepare", tmp_path / "p.ply", "-o", tmp_path / "p.sprune", "--no-calibrate")  # chunks alone
    f = sprune.open(tmp_path / "p.sprune")
    assert f.chunk_total > 2
    f.prefix(1)
    assert 0 < f.chunks_verified < f.chunk_total
    assert f.verify() and f.chunks_verified == f.chunk_total


def test_normals_view(leafy):
    f = sprune.open(leafy)
    assert f.has_normals
    assert f.normals.shape == (f.vertex_count, 3) and not f.normals.flags.writeable
    assert np.shares_memory(f.normals, f.raw)
    np.testing.assert_allclose(np.linalg.norm(f.normals, axis=1), 1, rtol=1e-5)
