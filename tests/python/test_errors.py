"""Bad input raises sprune.Error (a ValueError) with the library's one-line
message; nothing crashes and no input is modified."""

import numpy as np
import pytest

import sprune
from conftest import leaves, run_cli


def raises(message):
    return pytest.raises(sprune.Error, match=message)


def test_error_is_a_value_error():
    assert issubclass(sprune.Error, ValueError)


def test_bad_files(tmp_path, plant):
    with raises("nope.sprune: cannot open"):
        sprune.open(tmp_path / "nope.sprune")
    (tmp_path / "text.sprune").write_text("not a sprune file\n" * 300)
    with raises("text.sprune"):
        sprune.open(tmp_path / "text.sprune")
    data = plant.read_bytes()
    (tmp_path / "short.sprune").write_bytes(data[: len(data) // 2])
    with raises("short.sprune"):
        sprune.open(tmp_path / "short.sprune")
    # A damaged body: opening works (checksums are lazy), the views refuse.
    # (The module's file: no calibration section, so its last bytes are the body's.)
    sprune.prepare(**leaves(300, seed=4), path=tmp_path / "body.sprune")
    damaged = bytearray((tmp_path / "body.sprune").read_bytes())
    damaged[-5000] ^= 0xFF
    (tmp_path / "damaged.sprune").write_bytes(bytes(damaged))
    f = sprune.open(tmp_path / "damaged.sprune")
    with raises("damaged.sprune.*checksum"):
        f.positions
    with raises("damaged.sprune.*checksum"):
        f.prune(u=1)
    assert not f.verify()
    # The CLI refuses it too, in the same words.
    cli = run_cli("prune", tmp_path / "damaged.sprune", "--u", "1", "-o", tmp_path / "o.ply",
                  check=False)
    assert cli.returncode == 1 and "checksum" in cli.stderr


@pytest.mark.parametrize("keywords,message", [
    ({}, r"give one of u, z or distance"),
    (dict(u=0.5, z=2), r"give exactly one of u, z and distance"),
    (dict(u=0), r"u must be in \(0, 1\] \(got 0\)"),
    (dict(u=1.5), r"u must be in \(0, 1\] \(got 1.5\)"),
    (dict(z=0), r"z must be a finite number > 0 \(got 0\)"),
    (dict(z=float("inf")), r"z must be a finite number > 0 \(got inf\)"),
    (dict(distance=-3), r"distance must be a finite number > 0 \(got -3\)"),
    (dict(distance=10, fov=180), r"fov must be in \(0, 180\)"),
    (dict(distance=10, height=0), r"height must be at least 1 pixel"),
    (dict(u=0.5, h=1), r"h must be a finite number greater than 1 \(got 1\)"),
    (dict(u=0.5, transition=0.7), r"transition must be in \[0, 0.5\] \(got 0.7\)"),
    (dict(u=0.5, t=0.1, transition=0.1), r"give transition or t, not both"),
    (dict(u=0.5, kmax=0.5), r"kmax must be a finite number >= 1"),
    (dict(u=0.5, k1=-1), r"k1 must be a finite number > 0"),
])
def test_bad_prune_values(opened, keywords, message):
    with raises(message):
        opened.prune(**keywords)


def test_prune_refuses_unknown_keywords(opened):
    with pytest.raises(TypeError):
        opened.prune(u=0.5, spp=4)
    with pytest.raises(TypeError):
        opened.prune(0.5)  # keywords only: which of u, z, distance?


def test_write_ply_never_over_the_input(tmp_path, plant):
    copy = tmp_path / "copy.sprune"
    copy.write_bytes(plant.read_bytes())
    r = sprune.open(copy).prune(u=0.5)
    with raises("is the input; refusing to overwrite it"):
        r.write_ply(copy)
    assert copy.read_bytes() == plant.read_bytes()
    with raises("cannot"):
        r.write_ply(tmp_path / "no" / "such" / "folder.ply")


def test_bad_prepare_input(tmp_path):
    mesh = leaves(20, seed=3)
    out = tmp_path / "x.sprune"
    positions, faces = mesh["positions"], mesh["faces"]
    cases = [
        (dict(positions=positions[:, :2]), r"positions must have shape \(N, 3\) \(got \(\d+, 2\)\)"),
        (dict(positions="abc"), r"positions must"),
        (dict(positions=np.full((4, 3), np.nan), faces=[[0, 1, 2]]), r"non-finite"),
        (dict(faces=[[0, 1, 10**6]]), r"mesh face index 1000000"),
        (dict(faces=[[0, -1, 2]]), r"face index -1 is out of range"),
        (dict(faces=np.array([[0, 1, 2**63 + 5]], dtype=np.uint64)),
         r"face index 9223372036854775813 is out of range"),  # not wrapped to a negative number
        (dict(faces=np.array([[0, 1, 2.5]])), r"faces must be integer indices"),
        (dict(faces=[[0, 1, "a"]]), r"faces must be"),
        (dict(faces=[0, 1, 2]), r"faces must be an \(F, k\) integer array or a list"),
        (dict(faces=[[0, 1]]), r"mesh face 0 has 2"),
        (dict(faces=[]), r"no faces"),
        (dict(colors=mesh["colors"][:5]), r"mesh has 5 colours"),
        (dict(colors=np.full_like(mesh["colors"], np.inf)), r"colors must be finite"),
        (dict(normals=np.zeros((3, 3))), r"mesh has 3 normals"),
        (dict(normals=np.full_like(positions, np.nan)), r"normals must be finite"),
        (dict(colors=(mesh["colors"] * 255).astype(np.int64)), r"colors must be floats .* or uint8"),
        (dict(colors=(mesh["colors"] * 255).astype(np.uint16)), r"colors must be floats .* or uint8"),
        (dict(order="sorted"), r"sorted"),
        (dict(scale_mode="wide"), r"scale mode must be auto, width or uniform \(got 'wide'\)"),
        (dict(type=""), r"type must be 1 to 31 characters"),
        (dict(type="x" * 32), r"longer than 31 bytes"),
        (dict(weld=-1), r"weld distance must be finite and non-negative"),
        (dict(path=tmp_path / "no" / "folder" / "x.sprune"), r"x.sprune"),
    ]
    for change, message in cases:
        arguments = dict(positions=positions, faces=faces, path=out) | change
        with raises(message):
            sprune.prepare(**arguments)
        assert not out.exists(), change
