// The receding plant as a movie: the distances, bad
// input, the files a small run writes, the checks set for it at a small
// resolution (the flicker and the per-frame error), and the plant at a
// fixed camera with its pruning swept: the step change and its thresholds.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "sprune/render/image.h"
#include "sprune/lab/movie.h"
#include "test_util.h"

namespace sprune {
namespace {

namespace fs = std::filesystem;
using testing::error_message;
using testing::test_dir;

TEST(Movie, DistancesAreLogEvenAndExactAtTheEnds) {
    for (int frames : {2, 3, 24, 120}) {
        SCOPED_TRACE(frames);
        std::vector<double> z = movie_distances(frames, 1, 50);
        ASSERT_EQ(z.size(), size_t(frames));
        EXPECT_EQ(z.front(), 1.0);
        EXPECT_EQ(z.back(), 50.0);
        // A constant ratio between neighbours: each frame prunes the same fraction of what is kept.
        double step = std::pow(50.0, 1.0 / (frames - 1));
        for (size_t i = 1; i < z.size(); ++i) EXPECT_NEAR(z[i] / z[i - 1], step, 1e-12);
    }
    EXPECT_NE(error_message([] { movie_distances(1, 1, 50); }).find("frames"), std::string::npos);
}

TEST(Movie, RejectsBadParameters) {
    auto message = [](auto change) {
        movie_params p;
        p.dir = test_dir();
        change(p);
        return error_message([&] { validate(p); });
    };
    EXPECT_NE(message([](movie_params& p) { p.frames = 1; }).find("frames"), std::string::npos);
    EXPECT_NE(message([](movie_params& p) { p.z_near = 0.5; }).find("z_near"), std::string::npos);
    EXPECT_NE(message([](movie_params& p) { p.z_far = 1; }).find("z_near"), std::string::npos);
    EXPECT_NE(message([](movie_params& p) { p.spp = 0; }).find("spp"), std::string::npos);
    EXPECT_NE(message([](movie_params& p) { p.strip_frames = 1000; }).find("strip"), std::string::npos);
    EXPECT_NE(message([](movie_params& p) { p.variants = {{"abrupt", true, 0, fade_mode::area}}; }).find("unpruned"),
              std::string::npos);
    EXPECT_NE(message([](movie_params& p) {
                  p.variants = default_movie_variants();
                  p.variants[1].name = "../x";
              }).find("folder name"),
              std::string::npos);
    EXPECT_NE(message([](movie_params& p) { p.shutter = 1.5; }).find("shutter"), std::string::npos);
    EXPECT_NE(message([](movie_params& p) { p.shutter = -0.1; }).find("shutter"), std::string::npos);
    EXPECT_NE(message([](movie_params& p) {
                  p.shutter = 0.5;
                  p.camera_z = 5;
              }).find("fixed camera"),
              std::string::npos);
}

// Motion blur over half a frame: the plans (u per frame) are the frames'
// own, as without it, while the camera's recession over the shutter changes
// what the unpruned plant covers (its frames are blurred toward the next).
TEST(Movie, ShutterBlursTheRecedingCameraAndKeepsThePlans) {
    movie_params p;
    p.dir = test_dir();
    p.leaves = 2000;
    p.frames = 4;
    p.z_far = 8;
    p.width = 32, p.height = 24, p.spp = 2;
    p.strip_frames = 0;
    p.write_frames = false;
    p.video = false;
    const movie_result still = make_recede_movie(p);
    p.shutter = 0.5;
    const movie_result blurred = make_recede_movie(p);
    ASSERT_EQ(still.variants.size(), blurred.variants.size());
    for (size_t i = 0; i < still.variants.size(); ++i) EXPECT_EQ(still.variants[i].u, blurred.variants[i].u);
    ASSERT_EQ(still.reference_pixels.size(), 4u);
    for (size_t f = 0; f < 4; ++f) {
        SCOPED_TRACE(f);
        // Receding over the shutter the plant shrinks: it covers less than at the shutter's opening.
        EXPECT_LT(blurred.reference_pixels[f], still.reference_pixels[f]);
        EXPECT_GT(blurred.reference_pixels[f], 0.5 * still.reference_pixels[f]);
    }
    EXPECT_NE(blurred.markdown.find("--shutter 0.5"), std::string::npos);
    EXPECT_NE(blurred.markdown.find("motion blur"), std::string::npos);
}

// A small movie: 8 frames, tiny images, every file where it should be.
TEST(Movie, WritesFramesTablesAndStrip) {
    movie_params p;
    p.dir = test_dir();
    p.leaves = 5000;
    p.frames = 8;
    p.width = 32, p.height = 24, p.spp = 2;
    p.strip_frames = 4;
    p.video = false;
    movie_result r = make_recede_movie(p);
    ASSERT_EQ(r.z.size(), 8u);
    ASSERT_EQ(r.variants.size(), 4u);
    EXPECT_EQ(r.variants[0].variant.name, "unpruned");
    for (const auto& v : r.variants) {
        for (int f = 1; f <= 8; ++f) {
            char name[32];
            std::snprintf(name, sizeof name, "frame.%04d.png", f);
            EXPECT_TRUE(fs::exists(fs::path(p.dir) / v.variant.name / name)) << v.variant.name << " " << f;
        }
        ASSERT_EQ(v.u.size(), 8u);
        EXPECT_EQ(v.u.front(), 1.0);  // z = 1: nothing pruned
        if (v.variant.prune) {
            EXPECT_EQ(v.flicker.frames, 8);
            EXPECT_TRUE(std::isfinite(v.flicker.flicker));
            EXPECT_EQ(v.flicker.mean_rel_error.front(), 0.0);  // z = 1 is the reference itself
            EXPECT_LT(v.u.back(), 0.1);  // u(50) = 50^(-log_3 2) = 0.085
        } else {
            EXPECT_EQ(v.u.back(), 1.0);
        }
    }
    for (const char* name : {"plant.sprune", "flicker.csv", "movie.md", "strip.png"})
        EXPECT_TRUE(fs::exists(fs::path(p.dir) / name)) << name;
    image strip = read_image((fs::path(p.dir) / "strip.png").string());
    EXPECT_EQ(strip.width, 4 * 32);
    EXPECT_EQ(strip.height, 24);
    EXPECT_NE(r.markdown.find("| area |"), std::string::npos);
    ASSERT_EQ(r.reference_pixels.size(), 8u);
    EXPECT_GT(r.reference_pixels.front(), r.reference_pixels.back());  // the plant recedes
    EXPECT_EQ(r.csv.rfind("frame,z,unpruned_pixels,abrupt_u,", 0), 0u) << r.csv;
}

// The per-frame goal counts only the frames where the unpruned plant covers
// enough pixels, and names the worst of them.
TEST(Movie, CoveredErrorCountsOnlyTheCoveredFrames) {
    movie_result r;
    r.reference_pixels = {500, 150, 99.5, 20};
    movie_variant_result v;
    v.flicker.mean_rel_error = {0.01, 0.05, 0.2, 0.3};
    covered_frames_error c = movie_covered_error(r, v, 100, 0.03);
    EXPECT_EQ(c.frames, 2u);
    EXPECT_EQ(c.over, 1u);
    EXPECT_EQ(c.worst_frame, 1u);
    EXPECT_EQ(c.max, 0.05);
    covered_frames_error none = movie_covered_error(r, v, 1000, 0.03);
    EXPECT_EQ(none.frames, 0u);
    EXPECT_EQ(none.over, 0u);
    EXPECT_EQ(none.max, 0.0);
}

// A movie measured only: no frames, strip or videos written.
movie_params measured_only(uint64_t leaves, int frames, int size, int spp) {
    movie_params p;
    p.dir = test_dir();
    p.leaves = leaves;
    p.frames = frames;
    p.width = size, p.height = size, p.spp = spp;
    p.strip_frames = 0;
    p.write_frames = false;
    p.video = false;
    return p;
}

// The two checks, at a small resolution: the plant of 40,000 leaves (53
// pixels tall at z = 1, 1 at z = 50) over 40 frames, 64x64, 16x16 samples.
// The sample seed is the same in every frame (movie.h says why).
movie_result small_movie() { return make_recede_movie(measured_only(40000, 40, 64, 16)); }

// The bias over several sample seeds: each seed's pruned frame against the
// unpruned frame of the same seed (a second unpruned variant's bias is 0 in
// every frame, which it is not against another seed's reference), averaged
// over the seeds (its magnitude is not the first seed's error, as it would
// be to the last digit were the other seeds' renders the first's); z = 1 is
// the reference itself. The per-frame goal on it holds at this size
// wherever the plant covers 100 pixels.
TEST(Movie, BiasOverSeedsIsAgainstTheSameSeedsReference) {
    movie_params p = measured_only(40000, 12, 64, 4);
    p.seeds = 3;
    p.variants = default_movie_variants();
    p.variants.insert(p.variants.begin() + 1, movie_variant{"unpruned-again", false, 0, fade_mode::area});
    const movie_result r = make_recede_movie(p);
    ASSERT_EQ(r.variants.size(), 5u);
    ASSERT_EQ(r.variants[1].bias.size(), r.z.size());
    for (double b : r.variants[1].bias) EXPECT_EQ(b, 0.0);
    bool differs = false;
    for (size_t i = 2; i < r.variants.size(); ++i) {
        const movie_variant_result& v = r.variants[i];
        SCOPED_TRACE(v.variant.name);
        ASSERT_EQ(v.bias.size(), r.z.size());
        EXPECT_EQ(v.bias.front(), 0.0);
        for (size_t f = 1; f < v.bias.size(); ++f) differs |= std::fabs(std::fabs(v.bias[f]) - v.flicker.mean_rel_error[f]) > 1e-6;
        const covered_frames_error b = movie_covered_bias(r, v);
        EXPECT_GT(b.frames, 0u);
        EXPECT_EQ(b.over, 0u) << "worst: frame " << b.worst_frame + 1 << ", " << b.max;
    }
    EXPECT_TRUE(differs);
    EXPECT_NE(r.csv.find("area_bias"), std::string::npos);
    EXPECT_NE(r.table.find("bias over the seeds"), std::string::npos);
    movie_params bad = p;
    bad.seeds = 0;
    EXPECT_NE(error_message([&] { validate(bad); }).find("seeds"), std::string::npos);
    bad.seeds = 2;
    bad.camera_z = 3;
    EXPECT_NE(error_message([&] { validate(bad); }).find("seeds"), std::string::npos);
}

// What holds at this size: fading makes less flicker than popping, and the
// error stays small while the plant covers many pixels.
TEST(Movie, FadingFlickersLessThanPopping) {
    movie_result r = small_movie();
    const movie_variant_result &abrupt = r.variants[1], &area = r.variants[2], &opacity = r.variants[3];
    ASSERT_EQ(abrupt.variant.transition, 0.0);
    EXPECT_LT(area.flicker.flicker, abrupt.flicker.flicker);
    EXPECT_LT(opacity.flicker.flicker, abrupt.flicker.flicker);
    for (const auto* v : {&abrupt, &area, &opacity}) {
        SCOPED_TRACE(v->variant.name);
        EXPECT_LT(v->median_error, 0.03);
        // While the plant is at least 10 pixels tall (z <= 5), every frame.
        for (size_t f = 0; f < r.z.size(); ++f)
            if (r.z[f] <= 5) {
                EXPECT_LE(v->flicker.mean_rel_error[f], 0.03) << "z = " << r.z[f];
            }
        // The per-frame goal as stated: wherever the unpruned plant covers at
        // least 100 pixels (here z <= 4.1, a subset of the frames above).
        covered_frames_error covered = movie_covered_error(r, *v, 100, 0.03);
        EXPECT_GT(covered.frames, 0u);
        EXPECT_EQ(covered.over, 0u) << "worst: frame " << covered.worst_frame + 1 << ", " << covered.max;
    }
    std::printf("%s", r.table.c_str());
}

// The flicker split in two: the camera's motion with the plan held, and the
// plan's step at a fixed camera. The split is exact per pixel, so the
// flicker is at most the sum (Minkowski) and at least the difference; fading
// lowers the step; the floor is there for every variant.
TEST(Movie, DecomposesFlicker) {
    movie_params p = measured_only(20000, 24, 48, 8);
    p.decompose = true;
    movie_result r = make_recede_movie(p);
    EXPECT_TRUE(std::isnan(r.variants[0].motion_floor));  // the reference has none
    for (size_t i = 1; i < r.variants.size(); ++i) {
        const movie_variant_result& v = r.variants[i];
        SCOPED_TRACE(v.variant.name);
        ASSERT_TRUE(std::isfinite(v.motion_floor) && std::isfinite(v.step.rms));
        EXPECT_GT(v.motion_floor, 0);
        EXPECT_GT(v.step.rms, 0);
        EXPECT_LE(v.flicker.flicker, (v.motion_floor + v.step.rms) * (1 + 1e-9));
        EXPECT_GE(v.flicker.flicker, std::fabs(v.motion_floor - v.step.rms) * (1 - 1e-9));
        EXPECT_EQ(v.step.values, 23u * 48 * 48);  // every pixel of every pair
        EXPECT_LE(v.step.p999, v.step.max);
        EXPECT_GE(v.step.max, v.step.rms);
    }
    EXPECT_LT(r.variants[2].step.rms, r.variants[1].step.rms);  // area fade against abrupt
    EXPECT_LT(r.variants[3].step.rms, r.variants[1].step.rms);  // opacity fade against abrupt
    EXPECT_NE(r.table.find("motion floor"), std::string::npos);
    EXPECT_NE(r.table.find("step 99.9th percentile"), std::string::npos);
}

// The plant at a fixed camera, its pruning swept: nothing moves but the
// plan, so the flicker is the step change alone, the reference renders once
// and every frame's u is the sweep's.
TEST(Movie, FixedCameraSweepMeasuresTheStepAlone) {
    sweep_params s;
    s.movie = measured_only(5000, 6, 32, 4);
    s.movie.write_frames = true;
    s.u_first = 0.5, s.u_last = 0.1, s.camera_z = 2;
    movie_result r = make_sweep_movie(s);
    ASSERT_EQ(r.variants.size(), 4u);
    for (double covered : r.reference_pixels) EXPECT_EQ(covered, r.reference_pixels.front());
    image first = read_image((fs::path(s.movie.dir) / "unpruned" / "frame.0001.png").string());
    image last = read_image((fs::path(s.movie.dir) / "unpruned" / "frame.0006.png").string());
    EXPECT_EQ(first.rgba, last.rgba);
    for (const auto& v : r.variants) {
        SCOPED_TRACE(v.variant.name);
        if (!v.variant.prune) {
            EXPECT_EQ(v.step.values, 0u);
            continue;
        }
        EXPECT_NEAR(v.u.front(), 0.5, 1e-12);
        EXPECT_NEAR(v.u.back(), 0.1, 1e-12);
        EXPECT_EQ(v.step.values, 5u * 32 * 32);
        EXPECT_NEAR(v.step.rms, v.flicker.flicker, 1e-9 * v.flicker.flicker);
        EXPECT_LE(v.step.p999, v.step.max);
        EXPECT_GT(v.step.max, 0);
        EXPECT_TRUE(std::isnan(v.motion_floor));
    }
    EXPECT_NE(r.table.find("step 99.9th percentile"), std::string::npos);
    EXPECT_NE(r.markdown.find("`sprune movie sweep -o "), std::string::npos);
    EXPECT_NE(r.csv.find(",area_step_rms,area_step_max"), std::string::npos);

    sweep_params bad = s;
    bad.u_last = 0.6;
    EXPECT_NE(error_message([&] { validate(bad); }).find("u_last"), std::string::npos);
    bad = s;
    bad.camera_z = 0;
    EXPECT_NE(error_message([&] { validate(bad); }).find("camera"), std::string::npos);
    bad = s;
    bad.movie.decompose = true;
    EXPECT_NE(error_message([&] { validate(bad); }).find("decompose"), std::string::npos);
}

// The thresholds set for the fades: popping is the change pruning adds at a
// fixed camera (the step change, over the reference's mean Y), and t =
// 0.1's, by area and by opacity, is at most 0.6 of abrupt's in RMS and at
// most 0.3 of it at its largest pixel. Stated on the 320,000-leaf plant
// seen from z = 3, 128 x 128, 8 x 8 samples, 40 frames from u = 0.5 to 0.05
// (`sprune movie sweep`: area 0.497 and 0.182, opacity 0.401 and 0.116;
// OpacityFadeStepRmsAtTheStatedSize checks the opacity fade there), checked
// here on 40,000 leaves at 64 x 64 with the same camera z, samples and
// frames, which keeps each leaf's size in pixels and samples and so the
// sampling that decides how smoothly a leaf can fade.
TEST(Movie, StatedThresholds) {
    sweep_params s;
    s.movie = measured_only(40000, 40, 64, 8);
    movie_result r = make_sweep_movie(s);
    const movie_variant_result &abrupt = r.variants[1], &area = r.variants[2], &opacity = r.variants[3];
    ASSERT_EQ(abrupt.variant.transition, 0.0);
    ASSERT_EQ(area.variant.fade, fade_mode::area);
    ASSERT_EQ(opacity.variant.fade, fade_mode::opacity);
    EXPECT_LE(area.step.rms, 0.6 * abrupt.step.rms);
    EXPECT_LE(area.step.max, 0.3 * abrupt.step.max);
    EXPECT_LE(opacity.step.rms, 0.6 * abrupt.step.rms);
    EXPECT_LE(opacity.step.max, 0.3 * abrupt.step.max);
    std::printf("%s", r.table.c_str());
}

// The opacity fade at the stated size (320,000 leaves, 128 x 128, 8 x 8
// samples). Each sample blends a fading leaf by its opacity, so the leaf
// fades smoothly in every sample: drawn per sample (stochastic
// transparency), a sample lost the leaf whole on the frame its draw was
// crossed, and the step RMS was 0.654 of abrupt's, over the 0.6 set.
TEST(Movie, OpacityFadeStepRmsAtTheStatedSize) {
    sweep_params s;
    s.movie = measured_only(320000, 40, 128, 8);
    movie_result r = make_sweep_movie(s);
    const movie_variant_result &abrupt = r.variants[1], &opacity = r.variants[3];
    ASSERT_EQ(opacity.variant.fade, fade_mode::opacity);
    EXPECT_LE(opacity.step.rms, 0.6 * abrupt.step.rms);
    EXPECT_LE(opacity.step.max, 0.3 * abrupt.step.max);
    std::printf("%s", r.table.c_str());
}

}  // namespace
}  // namespace sprune
