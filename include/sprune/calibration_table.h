// sprune: an object's calibration table, measured once per file (sprune
// calibrate, or sprune prepare) and stored in the .sprune file's calibration
// section (docs/format.md), so that a render needs no unpruned pre-pass.
//
// Why these quantities (docs/calibration.md has the argument in full):
//  - coverage: pruning to u and scaling the survivors' area by 1/u keeps the
//    total area, not the area of the union that the viewer sees. Survivors
//    grow about their pivots, past the object's silhouette and over each
//    other, so the pruned object covers a different fraction of the view than
//    the unpruned one. The table holds, per u level and view direction, the
//    further area factor f that makes the projected coverage equal again;
//  - shading: a survivor's shadows come from fewer, larger neighbours, and
//    the visible survivors are a different subset of the elements (those
//    near the silhouette weigh more), so the mean shaded colour moves. The
//    table holds, per type, the mean albedo of visible hits and the mean
//    sunlit fraction (albedo luminance times the sun's cosine times its
//    visibility, over the albedo luminance) per view and sun direction, for
//    the unpruned object and each level: with any sky and sun colour, the
//    mean shaded colour is albedo * (sky + sun * sunlit);
//  - k: the distinct elements a fully covered pixel sees, counted, and the
//    effective number 1 / sum(w_i^2) (w_i: element i's share of the
//    pixel), as functions of the pixel's footprint (pixel size over element
//    size, the z of the pruning math), unpruned and at each level. A pixel
//    mean of N samples over elements of colour variance s^2 has variance
//    s^2 ((1 - 1/N) / k_eff + 1/N): equation 17's min(k, kmax) made exact,
//    and alpha^2 the ratio of the unpruned to the pruned variance;
//  - detail: what equation 17 models, measured instead. A pixel's colour
//    varies from its neighbours' by more than its elements' colours
//    averaged independently: the colour of an object varies over it, and
//    neighbouring leaves share it. And a pixel's coverage varies too: fewer,
//    larger survivors leave larger gaps between them, so the pruned pixels'
//    coverage differs more from pixel to pixel, structure that pulling
//    colours toward their mean cannot take away. The table holds, per
//    footprint, unpruned and at each level, from adjacent pixel pairs of the
//    shaded luminance: the whole pixel detail (coverage times colour), its
//    flat part (each pair's colours replaced by their mean: coverage alone)
//    and its colour part (the colours' deviations from that mean). alpha
//    scales the deviations alone, so it is the alpha whose detail,
//    flat + (whole - flat - colour) alpha + colour alpha^2, is the
//    unpruned whole (alpha_for_detail).
// Everything is in the object's own space: a renderer turns its view and sun
// directions into the object's frame before looking them up.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sprune/elements.h"

namespace sprune {

struct calibration_table {
    // The grid. levels[0] is 1 (the unpruned object); then decreasing u.
    std::vector<float> levels;
    std::vector<vec3f> directions;  // unit vectors toward the viewer (and toward the sun)
    std::vector<float> footprints;  // pixel size / element size, increasing
    uint32_t type_count = 0;
    float transition = 0.1f;  // the transition half-size the levels were pruned with

    // Per level l and direction d (row-major in that order of indices).
    std::vector<float> coverage;     // [L][D] projected coverage of the view's square (at f)
    std::vector<float> area_factor;  // [L][D] f (1 at level 0)
    std::vector<float> k;            // [L][F][D] distinct elements per fully covered pixel
    std::vector<float> k_effective;  // [L][F][D] mean of 1 / sum(w_i^2), w_i element i's share of the pixel
    std::vector<float> albedo;       // [L][T][D][3] mean albedo of the type's visible hits
    std::vector<float> hit_share;    // [L][T][D] fraction of the visible hits of that type
    std::vector<float> sunlit;       // [L][T][D view][D sun]
    // [L][F][D] half the mean squared difference of two adjacent pixels'
    // shaded luminance times coverage (both at least a quarter covered),
    // averaged over four suns; 0 where too few pairs were measured; empty in
    // a table written before it was measured (format version 1), whose alpha
    // comes from k.
    std::vector<float> detail;
    // [L][F][D] the same with each pair's colours replaced by their
    // coverage-weighted mean (what coverage alone varies), and the same of
    // the colours' deviations from that mean, each times its coverage (what
    // alpha scales). Empty where detail is.
    std::vector<float> detail_flat, detail_colour;

    size_t level_count() const { return levels.size(); }
    size_t direction_count() const { return directions.size(); }
    size_t footprint_count() const { return footprints.size(); }
    // Resizes every array for the grid's counts (zeros).
    void allocate();
    // Throws error(what + ": ...") unless every size, value and range is valid.
    void validate(const std::string& what) const;
};

// The table's bytes in the file (docs/format.md, "Calibration section"):
// deterministic, the same table gives the same bytes. Table version 3 (1
// for a table without detail) stores k, k_effective and the detail arrays
// in 16 bits, rounded to nearest; the version argument writes a table with
// detail as version 2 instead (all 32 bits, what earlier sprune wrote), for
// tests of the reader. Throws error for any other version.
std::vector<uint8_t> serialize(const calibration_table& table);
std::vector<uint8_t> serialize(const calibration_table& table, uint32_t version);
// Rounds the arrays version 3 stores in 16 bits as serialize does, so that
// a measured table is the one its file gives back (calibrate calls it).
void round_to_stored_precision(calibration_table& table);
// The size serialize gives a table of this grid (its counts alone).
size_t serialized_bytes(const calibration_table& table);
// Parses and validates; throws error(what + ": ...") on any malformed byte.
calibration_table parse_calibration(std::span<const uint8_t> bytes, const std::string& what);

// A lookup of the table for one view: what a renderer (or prune) applies to
// an object seen from view_dir, lit from sun_dir (both unit, object space,
// pointing away from the object), at fraction u and footprint z. A zero
// direction: every direction weighs the same (no particular view or sun).
struct calibration_lookup {
    double area_factor = 1;  // further area factor of the kept elements
    // The contrast to apply: from the measured detail where the table has it
    // (alpha_for_detail of the unpruned detail and the pruned one's parts),
    // else alpha_k.
    double alpha = 1;
    double alpha_k = 1;  // equation 17's alpha from the counted k
    bool alpha_from_detail = false;
    double detail_unpruned = 0, detail_pruned = 0;
    double detail_pruned_flat = 0, detail_pruned_colour = 0;  // the pruned detail's parts
    double k_unpruned = 0, k_pruned = 0;                    // distinct elements per pixel
    double k_effective_unpruned = 0, k_effective_pruned = 0;  // 1 / sum(w_i^2)
    // Per type: mean albedo of visible hits and sunlit fraction, unpruned and pruned.
    std::vector<vec3f> albedo_unpruned, albedo_pruned;
    std::vector<double> sunlit_unpruned, sunlit_pruned;
    bool clamped_u = false;  // u below the table's smallest level: its values used
};
calibration_lookup look_up(const calibration_table& table, double u, double z, double kmax, vec3f view_dir,
                           vec3f sun_dir);

// The contrast alpha that gives a pruned object the detail target (the
// unpruned one's), where its own detail is whole, of which flat stays
// whatever alpha is and colour scales as alpha^2 (the rest, coverage and
// colour varying together, as alpha): in [0, 1], 1 where whole <= target;
// where flat alone is at least the target, the alpha of the least detail.
double alpha_for_detail(double target, double whole, double flat, double colour);

// The shading another renderer will draw less of on a pruned object: per
// type, the table's unpruned over pruned mean shading, for no particular
// view (every view direction alike, each view's hits weighted by their
// share) at fraction u (linear in log u between levels, like the rest).
// A Lambertian hit of albedo a under a uniform sky of radiance sky and a
// sun of colour sun (what a white surface facing it reflects) toward s
// shades a (sky AO + sun cos+ V(s)): AO = (1/pi) integral of cos+ V over
// the sphere, the cosine-weighted sky visibility, is 4 times the mean of
// the table's sunlit fractions over its suns (a Fibonacci sphere: 4 times
// the mean of cos+ is 1 within 2% at 42 directions, and the same
// quadrature in both terms of the ratio). So the ratio is, per channel,
//   (sky AO_u + sun S_u(s)) / (sky AO_p + sun S_p(s)),
// S the sunlit fraction toward s; with no sun direction (light.sun_dir
// zero: every sun alike, whose mean is AO / 4) it is AO_u / AO_p, the same
// for any colours. A channel whose terms are not both > 0 (a type the
// table's views never saw) gets 1. Everything in the table's frame.
struct export_light;
std::vector<vec3f> shading_ratio(const calibration_table& table, double u, const export_light& light);

// A plan for no particular view (sprune prune, the Python module: geometry
// for another renderer) corrected by the table: its area factor and its
// alpha (from the counted k at plan.z) averaged over every direction,
// plan.k the table's k, and, with params.light.bake, plan.type_shading the
// shading_ratio for params.light. Nothing where plan's u is 1.
struct prune_plan;
struct prune_params;
void apply_calibration(prune_plan& plan, const calibration_table& table, const prune_params& params);

// The area factor at u averaged (geometrically) over every direction: what
// instances that share one pruned prototype take.
double mean_area_factor(const calibration_table& table, double u);

// The direction weights look_up uses: a smooth kernel over the table's
// directions (each weight >= 0, summing to 1), exposed for tests.
std::vector<double> direction_weights(std::span<const vec3f> directions, vec3f dir);

// The directions sprune calibrate measures: count points of a Fibonacci
// sphere (deterministic, nearly uniform).
std::vector<vec3f> sphere_directions(int count);

}  // namespace sprune
