#include "test_util.h"

#include "sprune/file.h"
#include "sprune/pipeline.h"
#include "sprune/plant.h"
#include "sprune/render/calibrate.h"

namespace {
// Removes the run's folder once every test has run.
struct remove_run_dir : ::testing::Environment {
    void TearDown() override {
        std::error_code ignored;
        std::filesystem::remove_all(sprune::testing::run_dir(), ignored);
    }
};
[[maybe_unused]] ::testing::Environment* const cleanup =
    ::testing::AddGlobalTestEnvironment(new remove_run_dir);
}  // namespace

namespace sprune::testing {

render_scene view_of(const std::string& file, vec3f position, vec3f look_at, int size, int spp) {
    render_scene s;
    s.cam.position = position;
    s.cam.look_at = look_at;
    s.cam.width = s.cam.height = size;
    s.settings.spp = spp;
    s.settings.threads = 2;
    s.settings.progress = false;
    render_object o;
    o.file = file;
    s.objects.push_back(o);
    return s;
}

std::string write_coarse_calibrated(const std::string& dir, const std::string& name, const element_set& set,
                                    double min_u) {
    const std::string raw = dir + "/raw.sprune", path = dir + "/" + name;
    write_sprune(raw, set, {});
    calibrate_params params;
    params.directions = 6;
    params.resolution = 64;
    params.threads = 2;
    if (min_u > 0) params.min_u = min_u;
    const calibration_table table = calibrate(raw, params);
    write_sprune(path, set, {.calibration = &table});
    return path;
}

std::string coarse_calibrated_plant(const std::string& dir, int leaves) {
    return write_coarse_calibrated(dir, "plant.sprune",
                                   prepare_elements(generate_plant({.leaves = uint64_t(leaves), .seed = 1}), {}));
}

}  // namespace sprune::testing
