// Helpers shared by the tests: per-test folders, files, expected errors.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "sprune/common.h"
#include "sprune/elements.h"
#include "sprune/render/render.h"

namespace sprune::testing {

// The sum of an image's alpha: its covered pixels' worth.
inline double total_alpha(const image& img) {
    double sum = 0;
    for (size_t p = 3; p < img.rgba.size(); p += 4) sum += img.rgba[p];
    return sum;
}

// One object of file seen from position toward look_at, size x size pixels,
// spp x spp samples, 2 threads, no progress (test_util.cpp).
render_scene view_of(const std::string& file, vec3f position, vec3f look_at, int size, int spp);

// The built-in plant of `leaves` leaves (seed 1) written to DIR/plant.sprune
// with a coarse calibration table (6 directions, 64 x 64 coverage samples:
// about 2 s for 20,000 leaves, the default's 26 directions take 8 to 16 s;
// 32 x 32 put a sliding view's area factor at 2.6 against the default
// table's 0.92); returns its path (test_util.cpp).
std::string coarse_calibrated_plant(const std::string& dir, int leaves);

// set written to DIR/NAME with such a coarse table (6 directions, 64 x 64,
// 2 threads; levels down to min_u, 0: the default's), measured on DIR/raw.sprune,
// the same elements without it; returns its path (test_util.cpp).
std::string write_coarse_calibrated(const std::string& dir, const std::string& name, const element_set& set,
                                    double min_u = 0);

// n copies of one plant on a row, each turned and scaled differently, seen
// from the front (distance away); albedo contrast, area 1/u (no calibration: instanceable).
inline render_scene row_scene(const std::string& plant, int n, double spacing, float distance = 9) {
    render_scene s;
    s.cam.position = {float(0.5 * spacing * (n - 1)), -distance, 1.5f};
    s.cam.look_at = {float(0.5 * spacing * (n - 1)), 0, 1.0f};
    s.cam.width = 160;
    s.cam.height = 64;
    s.settings.spp = 3;
    s.settings.threads = 2;
    s.settings.progress = false;
    for (int i = 0; i < n; ++i) {
        render_object o;
        o.file = plant;
        o.contrast = contrast_mode::albedo;
        o.visible_area = false;
        double a = 0.7 * i, k = 0.8 + 0.1 * i;
        float c = float(k * std::cos(a)), sn = float(k * std::sin(a));
        o.transform = {c, -sn, 0, float(spacing * i), sn, c, 0, 0, 0, 0, float(k), 0};
        s.objects.push_back(o);
    }
    return s;
}

// This run's folder, removed when every test has run (test_util.cpp).
inline std::filesystem::path run_dir() {
    return std::filesystem::path(::testing::TempDir()) / ("sprune-tests-" + std::to_string(::getpid()));
}

// A fresh folder for the current test, inside the run's folder.
inline std::string test_dir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::filesystem::path dir = run_dir() / (std::string(info->test_suite_name()) + "." + info->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir.string();
}

inline void write_file(const std::string& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(out.good());
}

// Runs f, expects sprune::error, and returns its message.
template <class F>
std::string error_message(F&& f) {
    try {
        f();
    } catch (const sprune::error& e) {
        return e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << "threw a non-sprune exception: " << e.what();
        return {};
    }
    ADD_FAILURE() << "did not throw";
    return {};
}

}  // namespace sprune::testing
