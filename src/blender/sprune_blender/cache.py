"""The .sprune files behind marked objects: a mesh's arrays, the key of its
content, and the file prepared and calibrated once for that key, in a cache
folder beside the .blend."""
import hashlib
import os
import shutil
import subprocess
import time

import bpy
import numpy as np

import sprune

# Part of every key: a change to how a mesh becomes a file re-prepares.
KEY_VERSION = b"sprune_blender 1"


class Refused(Exception):
    """An object the add-on cannot prune: its message goes to Blender's
    report, and the object renders unpruned."""


def mesh_arrays(mesh):
    """A mesh's vertices, faces and colours (linear) as sprune.prepare takes
    them. Colours from its active colour attribute: per vertex (a point
    attribute), per face (a corner attribute: its corners' mean), or none."""
    positions = np.empty(3 * len(mesh.vertices), np.float32)
    mesh.vertices.foreach_get("co", positions)
    positions = positions.reshape(-1, 3)
    totals = np.empty(len(mesh.polygons), np.int64)
    mesh.polygons.foreach_get("loop_total", totals)
    corners = np.empty(len(mesh.loops), np.int64)
    mesh.loops.foreach_get("vertex_index", corners)
    if len(totals) and (totals == totals[0]).all():
        faces = corners.reshape(len(totals), int(totals[0]))
    else:
        faces = np.split(corners, np.cumsum(totals)[:-1]) if len(totals) else np.empty((0, 3), np.int64)
    colors = face_colors = None
    attribute = mesh.color_attributes.active_color
    if attribute is None and len(mesh.color_attributes):
        attribute = mesh.color_attributes[0]
    if attribute is not None and attribute.domain in ("POINT", "CORNER"):
        rgba = np.empty(4 * len(attribute.data), np.float32)
        attribute.data.foreach_get("color", rgba)  # scene-linear, whatever the storage
        rgb = rgba.reshape(-1, 4)[:, :3]
        if attribute.domain == "POINT":
            colors = np.ascontiguousarray(rgb)
        elif len(totals):
            starts = np.concatenate(([0], np.cumsum(totals)[:-1]))
            face_colors = np.add.reduceat(rgb, starts, axis=0) / totals[:, None]
    return {"positions": positions, "faces": faces, "totals": totals, "corners": corners,
            "colors": colors, "face_colors": face_colors,
            "color_name": attribute.name if attribute is not None else None}


def content_key(arrays):
    """A digest of what prepare reads, so that an edited mesh re-prepares and
    an unchanged one (in any .blend, under any name) finds its file."""
    digest = hashlib.sha256(KEY_VERSION + sprune.__version__.encode())
    for name in ("positions", "totals", "corners", "colors", "face_colors"):
        value = arrays[name]
        digest.update(name.encode())
        if value is not None:
            digest.update(np.ascontiguousarray(value).tobytes())
    return digest.hexdigest()[:32]


def cache_folder(scene):
    """The folder the scene's files go in: the scene's sprune_cache_dir if
    set (it must exist), else BLEND_sprune beside the .blend (made if
    missing)."""
    given = scene.sprune_cache_dir
    if given:
        folder = bpy.path.abspath(given)
        if not os.path.isdir(folder):
            raise Refused("the cache folder %s does not exist" % folder)
        return folder
    if not bpy.data.filepath:
        raise Refused("the .blend is not saved, so it has no folder for the cache: save it, "
                      "or set the scene's sprune cache folder")
    stem = os.path.splitext(bpy.path.basename(bpy.data.filepath))[0]
    folder = os.path.join(os.path.dirname(bpy.data.filepath), stem + "_sprune")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise Refused("cannot make the cache folder %s: %s" % (folder, e.strerror or e))
    return folder


def sprune_program():
    """The sprune command line (for `sprune calibrate`): $SPRUNE_CLI, the one
    installed beside this add-on, or the first on PATH."""
    given = os.environ.get("SPRUNE_CLI")
    if given:
        return given
    try:
        from . import install_paths
        installed = os.path.join(install_paths.BINDIR, "sprune")
        if os.access(installed, os.X_OK):
            return installed
    except ImportError:
        pass
    return shutil.which("sprune")


def prepared_path(folder, key):
    return os.path.join(folder, key + ".sprune")


def prepare(arrays, folder, key, name, progress=None):
    """Prepares and calibrates the file for key in folder; returns its path.
    Written under a temporary name and renamed when calibrated, so that the
    key's name only ever holds a calibrated file. progress(stage, seconds) is
    called as the work goes (stage: 'prepare' or 'calibrate')."""
    path = prepared_path(folder, key)
    program = sprune_program()
    if program is None:
        raise Refused("the sprune program (for `sprune calibrate`) is not found: install sprune, or set "
                      "SPRUNE_CLI")
    staged = os.path.join(folder, ".%s.%d.sprune" % (key, os.getpid()))
    start = time.monotonic()
    try:
        if progress:
            progress("prepare", 0.0)
        try:
            sprune.prepare(arrays["positions"], arrays["faces"], colors=arrays["colors"],
                           face_colors=arrays["face_colors"], path=staged)
        except sprune.Error as e:
            raise Refused(str(e))
        except OSError as e:
            raise Refused("cannot write %s: %s" % (staged, e.strerror or e))
        calibrate = subprocess.Popen([program, "calibrate", staged], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        while calibrate.poll() is None:
            if progress:
                progress("calibrate", time.monotonic() - start)
            time.sleep(0.25)
        out, err = calibrate.communicate()
        if calibrate.returncode != 0:
            raise Refused("sprune calibrate failed for %s: %s" % (name, (err or out).strip()))
        os.replace(staged, path)
    finally:
        if os.path.exists(staged):
            os.remove(staged)
    print("sprune: prepared and calibrated %s in %.1f s: %s" % (name, time.monotonic() - start, path))
    return path
