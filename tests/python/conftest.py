"""Shared fixtures for the Python module's tests: the sprune program, a
prepared plant, and binary PLY reading and writing for comparing with it.

CTest runs these with PYTHONPATH at the built module and SPRUNE_CLI at the
built program (CMakeLists.txt, test "python")."""

import os
import subprocess

import numpy as np
import pytest

import sprune

CLI = os.environ.get("SPRUNE_CLI", "sprune")


def run_cli(*args, check=True):
    """Runs `sprune ARGS`; returns the CompletedProcess (text output)."""
    result = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True,
                            stdin=subprocess.DEVNULL, timeout=300)
    if check:
        assert result.returncode == 0, result.stderr
    return result


def read_ply(path):
    """Reads the binary PLY `sprune prune` writes (float x y z, optional float
    nx ny nz, uchar red green blue, uchar-counted uint face lists)."""
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[1] == "format binary_little_endian 1.0", header
    counts, props, current = {}, {"vertex": [], "face": []}, None
    for line in header:
        words = line.split()
        if words[0] == "element":
            current = words[1]
            counts[current] = int(words[2])
        elif words[0] == "property":
            props[current].append((words[-1], words[1]))
    fields = [(name, {"float": "<f4", "uchar": "u1"}[kind]) for name, kind in props["vertex"]]
    vertices = np.frombuffer(data, dtype=np.dtype(fields), count=counts["vertex"], offset=end)
    offset = end + vertices.nbytes
    faces = []
    for _ in range(counts["face"]):
        corners = data[offset]
        faces.append(tuple(np.frombuffer(data, "<u4", corners, offset + 1)))
        offset += 1 + 4 * corners
    assert offset == len(data), "bytes after the last face"
    names = vertices.dtype.names
    stack = lambda *keys: np.stack([vertices[k] for k in keys], axis=1)
    return {
        "positions": stack("x", "y", "z"),
        "normals": stack("nx", "ny", "nz") if "nx" in names else None,
        "colors": stack("red", "green", "blue") if "red" in names else None,
        "faces": faces,
    }


def write_ply(path, positions, faces, colors=None, normals=None):
    """Writes a binary PLY with float positions, normals and (linear) colours,
    which sprune's reader takes exactly as given."""
    positions = np.asarray(positions, "<f4")
    columns = [("x", positions[:, 0]), ("y", positions[:, 1]), ("z", positions[:, 2])]
    for names, values in ((("nx", "ny", "nz"), normals), (("red", "green", "blue"), colors)):
        if values is not None:
            values = np.asarray(values, "<f4")
            columns += [(name, values[:, i]) for i, name in enumerate(names)]
    vertices = np.empty(len(positions), [(name, "<f4") for name, _ in columns])
    for name, values in columns:
        vertices[name] = values
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(positions)}"]
    header += [f"property float {name}" for name, _ in columns]
    header += [f"element face {len(faces)}", "property list uchar uint vertex_indices",
               "end_header", ""]
    with open(path, "wb") as out:
        out.write("\n".join(header).encode("ascii"))
        out.write(vertices.tobytes())
        for face in faces:
            out.write(bytes([len(face)]) + np.asarray(face, "<u4").tobytes())


def leaves(count, seed, normals=False):
    """count separate random quads and triangles (every third a triangle),
    with random linear colours: arrays for sprune.prepare."""
    rng = np.random.default_rng(seed)
    positions, faces, colors = [], [], []
    for i in range(count):
        corners = 3 if i % 3 == 0 else 4
        centre = rng.uniform(-5, 5, 3)
        first = sum(len(f) for f in faces)
        positions.append(centre + rng.uniform(-0.2, 0.2, (corners, 3)))
        colors.append(np.repeat(rng.uniform(0, 1, (1, 3)), corners, axis=0))
        faces.append(list(range(first, first + corners)))
    result = {"positions": np.concatenate(positions).astype(np.float32), "faces": faces,
              "colors": np.concatenate(colors).astype(np.float32)}
    if normals:
        n = rng.normal(size=(len(result["positions"]), 3))
        result["normals"] = (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)
    return result


@pytest.fixture(scope="session")
def plant(tmp_path_factory):
    """A generated plant of 1500 leaves, prepared by the command line."""
    folder = tmp_path_factory.mktemp("plant")
    run_cli("generate", "plant", "--leaves", 1500, "--seed", 4, "-o", folder / "plant.ply")
    run_cli("prepare", folder / "plant.ply", "-o", folder / "plant.sprune")
    return folder / "plant.sprune"


@pytest.fixture(scope="session")
def leafy(tmp_path_factory):
    """600 random leaves with normals, prepared by the command line (stratified)."""
    folder = tmp_path_factory.mktemp("leafy")
    mesh = leaves(600, seed=11, normals=True)
    write_ply(folder / "leafy.ply", **mesh)
    run_cli("prepare", folder / "leafy.ply", "-o", folder / "leafy.sprune")
    return folder / "leafy.sprune"


@pytest.fixture
def opened(plant):
    return sprune.open(str(plant))
