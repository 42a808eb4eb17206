// sprune: an honest baseline for pruning. A ray tracer with
// instancing holds an unpruned forest of repeated shapes in little memory,
// which the paper's renderer could not; so a scene is rendered three ways:
//   unpruned, flattened: every object whole (prune = false), each its own
//       world-space copy (instancing off): the paper's renderer. Over the
//       memory budget it is not rendered and its estimate is reported.
//   unpruned, instanced: every object whole, each file's geometry held once
//       and shared through Embree instances (instancing on). Not applicable
//       where no geometry would be shared, as when every instance is varied
//       (render_object.variation: each one unique).
//   pruned: the scene as it is (its own instancing mode, default automatic).
// Each variant is rendered with seeds seed .. seed + seeds - 1 at equal
// samples, every render in a forked child of its own (child_process.h) so
// that its peak resident set is its own. Noise is the per-pixel standard
// deviation across the seeds, and each variant is compared with the
// unpruned reference (the instanced variant's first seed, else the
// flattened one's).
//
// The caller must not have rendered before (TBB's worker threads do not
// survive fork); `sprune baseline` calls run_baseline from a fresh process.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sprune/render/metrics.h"
#include "sprune/render/render.h"

namespace sprune {

struct baseline_variant;

struct baseline_params {
    std::string scene;                 // a JSON scene (read_scene_json)
    std::string dir = "out/baseline";  // created if missing (its parent must exist)
    uint64_t seed = 1;                 // the first seed of every variant
    int seeds = 2;                     // renders of each variant, seeds seed, seed + 1, ...; >= 2 (noise needs two)
    int threads = 0;                   // render threads, 0: all
    uint64_t memory_budget = 0;        // bytes a render may need, 0: default_memory_budget()
    int width = 0, height = 0, spp = 0;  // > 0: override the scene's image size and m (m x m samples)
    // Called after each variant (its index in 0 .. 2); may be empty.
    std::function<void(const baseline_variant&, size_t)> progress;
};
// Throws error naming the parameter if one is out of range.
void validate(const baseline_params& params);

enum class baseline_kind { flattened, instanced, pruned };
// "unpruned, flattened", "unpruned, instanced", "pruned".
const char* to_string(baseline_kind kind);
// "unpruned-flattened", "unpruned-instanced", "pruned": file names and CSV keys.
const char* file_stem(baseline_kind kind);

enum class baseline_status {
    rendered,
    over_budget,     // the estimate is over the memory budget: not rendered
    not_applicable,  // instanced, where nothing would be shared
    failed,          // a render failed (reason: its message); the others still run
};
const char* to_string(baseline_status status);  // "rendered", "over budget", "not applicable", "failed"

// One render, measured in its child process (sent back as bytes).
struct baseline_measure {
    double build_seconds = 0, prepass_seconds = 0, render_seconds = 0;  // render_stats
    uint64_t embree_bytes = 0;    // Embree's peak: geometry and BVH
    uint64_t peak_rss_bytes = 0;  // the child's peak resident set (wait4)
    uint64_t elements_total = 0, elements_loaded = 0, elements_stored = 0;  // in the scene, drawn, held
    uint64_t triangles = 0, prototypes = 0, instances = 0;
    double seconds() const { return build_seconds + prepass_seconds + render_seconds; }
};

struct baseline_variant {
    baseline_kind kind = baseline_kind::pruned;
    baseline_status status = baseline_status::rendered;
    std::string reason;          // why not rendered (empty when rendered)
    memory_estimate estimate;    // estimate_render_memory for this variant's scene
    // Rendered: the fastest seed's times (the machine may be shared) and the
    // largest memory of any seed; the counts are the same for every seed.
    baseline_measure measure;
    // Rendered: the root mean square over pixels and RGB channels of the
    // per-pixel sample standard deviation across the seeds (for two seeds,
    // |a - b| / sqrt(2)): the image's noise at equal samples. NaN otherwise.
    double noise = NAN;
    // Against the reference's first seed (REF) with this variant's first
    // seed (TEST); unset (compared = false) for the reference itself.
    bool compared = false;
    image_metrics vs_reference;
    std::string image;  // the first seed's PNG (dir/<file_stem>.png), empty when not rendered
    bool rendered() const { return status == baseline_status::rendered; }
};

struct baseline_result {
    std::vector<baseline_variant> variants;  // flattened, instanced, pruned
    int reference = -1;                      // the variant the others are compared with, -1: none rendered unpruned
    uint64_t memory_budget = 0;              // the budget applied
    int width = 0, height = 0, spp = 0;      // the images
    size_t objects = 0;                      // in the scene
    bool varied = false;                     // some object has variation
    double wall_seconds = 0;
    std::string csv;       // baseline.csv's text
    std::string table;     // the Markdown table alone
    std::string summary;   // plain sentences: who is smallest, fastest, the ratios
    std::string markdown;  // baseline.md's text: settings, the table, the summary
};

// Renders the three variants and writes dir/<file_stem>.png (first seed),
// dir/baseline.csv and dir/baseline.md (atomically). Throws error for bad
// parameters, an unreadable scene or an unusable folder; a variant's render
// that fails is reported in its row (status failed) instead.
baseline_result run_baseline(const baseline_params& params);

}  // namespace sprune
