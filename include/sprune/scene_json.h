// sprune: JSON scenes (docs/scene.md), read and written: the one module that
// owns the format. The keys and their defaults are listed at the top of
// scene_json.cpp.
#pragma once

#include <set>
#include <string>

#include "sprune/scene.h"

namespace sprune {

// Reads a JSON scene. Object file names are relative to the scene file's
// folder. Errors name the file, and the line for syntax errors:
// "scene.json:14: ..."; other errors name the key's path
// ("scene.json: objects[0].transform: ..."). overridden: keys
// ("image.spp", "camera.fov", "sun.direction", ...) whose values the caller
// replaces, as the command line's flags do: their type is checked, their
// range is not (a scene's "spp": 100 rendered with --spp 8).
render_scene read_scene_json(const std::string& path, const std::set<std::string>& overridden = {});
// The same, with the camera's keyframes, frame range and seed per frame
// (a reader of one image, read_scene_json, gets the first frame's camera).
render_sequence read_sequence_json(const std::string& path, const std::set<std::string>& overridden = {});

// Writes scene to path as a JSON scene, atomically (write_text_file), so
// that read_scene_json(path) gives it back: every value the format has a key
// for, floats as the shortest decimal that reads back to the same float. The
// camera, the image's size, spp and seed, the sun and the sky are always
// written; the other settings and each object's keys only where they differ
// from the defaults (render_object{}, render_settings{}); an object's kmax
// only where kmax_given. An object's file is written relative to path's
// folder where it lies in it (read back, the same name), else absolute.
// Not written, having no key: render_object's area_factor, alpha and
// table_in_use, params.contrast and params.use_table (render() reads the
// object's own contrast and use_table), and render_settings'
// compact_threshold, threads, count_elements and progress. Throws error
// naming the path for a scene without objects or a number that is not
// finite.
void write_scene_json(const std::string& path, const render_scene& scene);

}  // namespace sprune
