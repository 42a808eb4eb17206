// sprune: a meadow of grass strands, written as a JSON scene for
// `sprune render`: one square patch of grass strands (the field's blades,
// generate_field_strands) prepared once, and a grid of instances of it.
//
// Layout: the camera stands at (0, 0, camera_height) and looks along +y,
// 3 degrees down (as the landscape's). The patches, `patch` metres a side,
// are the cells of a square grid on the ground (centres at (i patch,
// (j + 1/2) patch), j >= 0) that the wedge within wedge_half_angle_deg of +y
// reaches into, the nearest first, ceil(blades / patch_blades) of them: a wedge of
// grass a little wider than the image from the camera out to about
// sqrt(patches patch^2 / wedge half-angle). Each patch is turned about its
// centre by a random multiple of 90 degrees so that the tiling does not
// repeat one way. No ground: the grass covers it from the camera.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sprune/scene.h"

namespace sprune {

struct meadow_params {
    uint64_t blades = 100000000;     // TOTAL: blades over all instances (at least this many)
    uint64_t patch_blades = 250000;  // blades of the patch file, >= 1
    double patch = 4;                // metres a side of a patch, > 0
    double wedge_half_angle_deg = 40;  // the wedge of ground covered, (0, 90)
    uint64_t seed = 1;
    double camera_height = 1.7;      // metres above the ground, > 0
    int width = 1280, height = 720, spp = 8;  // the scene's image
};

struct meadow_patch {
    double x = 0, y = 0;  // its centre, metres
    int quarter_turns = 0;
};

// The placement alone, no files: the patches, nearest first.
// Deterministic for a seed. Throws error for invalid parameters.
std::vector<meadow_patch> layout_meadow(const meadow_params& params);

// The scene write_meadow writes: the camera, the image of params, a sun and
// sky, and one object per patch, its file "<stem>.patch.sprune" beside
// scene_path, albedo contrast without visible area (so that the patches are
// instances of one prototype per u level).
render_scene meadow_scene(const std::string& scene_path, const meadow_params& params,
                          const std::vector<meadow_patch>& patches);

struct meadow_stats {
    std::vector<meadow_patch> patches;
    std::string patch_file;
    uint64_t blades = 0;  // over all instances
    double seconds = 0;
};

// Writes the patch file and scene_path (atomically, as write_scene_json).
// Throws error naming the path if the folder does not exist or a write fails.
meadow_stats write_meadow(const std::string& scene_path, const meadow_params& params);

}  // namespace sprune
