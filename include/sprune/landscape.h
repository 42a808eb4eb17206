// sprune: a landscape of plant instances, written as a JSON scene for
// `sprune render`.
//
// A few plant shapes (species: built-in plants of different seed, height and
// leaf size) are each prepared once into a .sprune file; the landscape is
// many instances of them, each rotated about z, scaled and placed on a flat
// ground (z = 0) in front of the camera. Instances of one species share its
// file, so each instance reads only the prefix its own distance keeps.
//
// Layout: the camera stands at (0, 0, camera_height) and looks along +y,
// slightly down. Instances cover a wedge of the ground (apex at the camera,
// half-angle wedge_half_angle_deg, a little wider than the image) from
// near_distance out to a far distance chosen so that the density is uniform
// with one plant per spacing^2 of ground:
//   far = sqrt(2 * instances * spacing^2 / wedge_angle + near^2).
// Positions are uniform over that area, so most instances are far away, as
// in a real field. The ground is one large quad, its own object (type
// "ground", uniform scale mode), never pruned.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sprune/plant.h"
#include "sprune/scene.h"

namespace sprune {

struct landscape_params {
    uint64_t leaves = 10000000;        // TOTAL: leaves over all instances (at least this many)
    uint64_t species = 3;              // K: distinct plant shapes, >= 1
    uint64_t seed = 1;
    uint64_t leaves_per_shape = 50000; // leaves of each species' plant, >= 1
    double spacing = 3;                // metres: one plant per spacing^2 of ground, > 0
    double near_distance = 3;          // metres from the camera to the nearest instances, > 0
    double camera_height = 1.7;        // metres above the ground, > 0
    double wedge_half_angle_deg = 40;  // the wedge of ground covered, (0, 90)
    int width = 1280, height = 720, spp = 8;  // the scene's image
    bool ground = true;                // add the ground quad
    // Per-instance variation (render.h's element_variation), 0: none. V > 0
    // gives each instance a wind bend of V * 0.2 * [0.5, 1.5) of its height
    // and a jitter of V * 0.5, with a seed of its own: every instance unique,
    // so instancing no longer applies.
    double variation = 0;
};

struct landscape_instance {
    uint64_t species = 0;
    double x = 0, y = 0, rotation = 0, scale = 1;  // metres, radians, factor in [0.7, 1.3]
    double bend = 0;  // variation: this instance's wind bend (its jitter is the landscape's)
    uint64_t variation_seed = 0;
};

// The placement alone, no files: the instances (ceil(leaves / leaves_per_shape)
// of them, species i % species for instance i), the far distance, and the
// species actually used (min(species, instances)). Deterministic for a seed.
// Throws error for invalid parameters.
struct landscape_layout {
    std::vector<landscape_instance> instances;
    uint64_t species_used = 0;
    double far_distance = 0;
};
landscape_layout layout_landscape(const landscape_params& params);

// The plant of species i (seed, height and leaf size varied from the
// landscape's seed).
plant_params landscape_species(const landscape_params& params, uint64_t species);

struct landscape_stats {
    landscape_layout layout;
    std::vector<std::string> files;  // the .sprune files written (species, then the ground)
    uint64_t instance_leaves = 0;    // leaves over all instances
    double seconds = 0;
};

// A scene seen from the ground, no objects: the camera at (0, 0,
// camera_height) looking along +y and 3 degrees down, 40 degrees of field of
// view, the image of width x height and spp^2 samples, a sky-blue
// background, the sun and sky of the landscape (and the meadow).
render_scene ground_view(double camera_height, int width, int height, int spp, uint64_t seed);

// The scene write_landscape writes to scene_path for layout: the camera at
// the near edge, the image of params, the ground (unpruned) and one object
// per instance, its file its species' beside scene_path, albedo contrast
// without visible area (no calibration pre-pass), variation where
// params.variation > 0. Object files are named as read_scene_json names them
// (the scene's folder joined to the file name).
render_scene landscape_scene(const std::string& scene_path, const landscape_params& params,
                             const landscape_layout& layout);

// Writes scene_path (landscape_scene, by write_scene_json: atomically, a
// temporary file beside it, fsync, rename) and beside it one .sprune file
// per species used ("<stem>.species<i>.sprune") and the ground
// ("<stem>.ground.sprune").
// Throws error naming the path if the folder does not exist or a write fails.
landscape_stats write_landscape(const std::string& scene_path, const landscape_params& params);

}  // namespace sprune
