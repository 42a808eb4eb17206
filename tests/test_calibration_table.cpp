// The calibration table: its lookup and bytes (calibration_table.h), and
// sprune calibrate end to end: a calibrated file renders without pre-passes,
// faithful from views the calibration did not use.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <tuple>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "test_util.h"
#include "sprune/calibration_table.h"
#include "sprune/file.h"
#include "sprune/render/image.h"

namespace {

using sprune::calibration_table;
using sprune::vec3f;
using namespace sprune::testing;

// A table whose values are a function of the level alone.
calibration_table level_table() {
    calibration_table t;
    t.levels = {1, 0.5f, 0.25f};
    t.directions = sprune::sphere_directions(12);
    t.footprints = {1, 4};
    t.type_count = 1;
    t.allocate();
    const size_t D = 12;
    for (size_t l = 0; l < 3; ++l)
        for (size_t d = 0; d < D; ++d) {
            t.area_factor[l * D + d] = l == 0 ? 1.0f : l == 1 ? 0.8f : 0.5f;
            t.coverage[l * D + d] = 0.3f;
            t.hit_share[l * D + d] = 1;
            for (int c = 0; c < 3; ++c) t.albedo[(l * D + d) * 3 + size_t(c)] = 0.1f * float(l + 1);
            for (size_t j = 0; j < D; ++j) t.sunlit[(l * D + d) * D + j] = 0.2f + 0.1f * float(l);
            // k: 10 at footprint 1, 160 at footprint 4 (a pixel's area), halved each level.
            t.k[(l * 2 + 0) * D + d] = 10.0f / float(1 << l);
            t.k[(l * 2 + 1) * D + d] = 160.0f / float(1 << l);
            t.k_effective[(l * 2 + 0) * D + d] = 5.0f / float(1 << l);
            t.k_effective[(l * 2 + 1) * D + d] = 80.0f / float(1 << l);
        }
    return t;
}

TEST(CalibrationTable, DirectionWeightsAreAPartitionOfUnity) {
    const auto dirs = sprune::sphere_directions(26);
    for (vec3f d : dirs) EXPECT_NEAR(sprune::length(d), 1.0f, 1e-5f);
    for (int i = 0; i < 50; ++i) {
        const double a = 0.7 * i, b = std::acos(1 - 2 * (i + 0.5) / 50);
        vec3f v{float(std::sin(b) * std::cos(a)), float(std::sin(b) * std::sin(a)), float(std::cos(b))};
        const auto w = sprune::direction_weights(dirs, v);
        double sum = 0;
        int used = 0;
        for (double x : w) {
            EXPECT_GE(x, 0);
            sum += x;
            used += x > 0;
        }
        EXPECT_NEAR(sum, 1.0, 1e-12);
        EXPECT_GE(used, 2) << "the kernel reaches past the nearest direction";
    }
}

TEST(CalibrationTable, LookupInterpolatesLevelsInLogUAndKInLogLog) {
    const calibration_table t = level_table();
    const vec3f view{0, 0, 1}, sun{0, 0.6f, 0.8f};
    auto at = [&](double u, double z) { return sprune::look_up(t, u, z, 64, view, sun); };
    EXPECT_NEAR(at(0.5, 1).area_factor, 0.8, 1e-6);
    EXPECT_NEAR(at(0.25, 1).area_factor, 0.5, 1e-6);
    // Midway in log u between 0.5 and 0.25: the geometric mean of the factors.
    EXPECT_NEAR(at(std::sqrt(0.125), 1).area_factor, std::sqrt(0.8 * 0.5), 1e-6);
    EXPECT_TRUE(at(0.1, 1).clamped_u);
    EXPECT_NEAR(at(0.1, 1).area_factor, 0.5, 1e-6);
    EXPECT_EQ(at(1, 1).area_factor, 1);
    // k at footprint 2: log-log between 10 and 160 gives 40; beyond 4, k grows as z^2.
    EXPECT_NEAR(at(0.5, 2).k_unpruned, 40, 1e-4);
    EXPECT_NEAR(at(0.5, 8).k_unpruned, 640, 1e-3);
    // alpha^2: the pixel variances (1 - 1/64) / k_eff + 1/64 of 64 samples,
    // unpruned over pruned: at z = 1 k_eff is 5 and 2.5, at z = 4 80 and 40.
    EXPECT_NEAR(at(0.5, 1).alpha_k, std::sqrt((63.0 / 64 / 5 + 1.0 / 64) / (63.0 / 64 / 2.5 + 1.0 / 64)), 1e-6);
    EXPECT_NEAR(at(0.5, 4).alpha_k, std::sqrt((63.0 / 64 / 80 + 1.0 / 64) / (63.0 / 64 / 40 + 1.0 / 64)), 1e-6);
    // No detail measured (all zeros): alpha is alpha_k.
    EXPECT_FALSE(at(0.5, 4).alpha_from_detail);
    EXPECT_EQ(at(0.5, 4).alpha, at(0.5, 4).alpha_k);
    EXPECT_NEAR(at(0.5, 4).k_effective_unpruned, 80, 1e-4);
    EXPECT_NEAR(at(0.5, 1).sunlit_unpruned[0], 0.2, 1e-6);
    EXPECT_NEAR(at(0.5, 1).sunlit_pruned[0], 0.3, 1e-6);
    EXPECT_NEAR(at(0.5, 1).albedo_pruned[0].y, 0.2, 1e-6);
}

// Measured detail: alpha^2 is the unpruned over the pruned detail at the
// footprint, log-log between footprints, linear in log u between levels;
// directions that measured nothing are left out of the kernel's mean, and
// where most of it measured nothing alpha falls back to alpha_k.
TEST(CalibrationTable, AlphaFromTheMeasuredDetail) {
    calibration_table t = level_table();
    const size_t D = t.direction_count();
    // Detail 4e-4 at footprint 1 and 1e-4 at 4 unpruned; the levels: 2x and 3x that.
    for (size_t l = 0; l < 3; ++l)
        for (size_t d = 0; d < D; ++d) {
            const float scale = l == 0 ? 1.0f : l == 1 ? 2.0f : 3.0f;
            // All of it colour (no coverage part): alpha^2 is the ratio.
            t.detail[(l * 2 + 0) * D + d] = t.detail_colour[(l * 2 + 0) * D + d] = 4e-4f * scale;
            t.detail[(l * 2 + 1) * D + d] = t.detail_colour[(l * 2 + 1) * D + d] = 1e-4f * scale;
        }
    const vec3f view{0, 0, 1}, sun{0, 0.6f, 0.8f};
    auto at = [&](const calibration_table& table, double u, double z) { return sprune::look_up(table, u, z, 64, view, sun); };
    EXPECT_TRUE(at(t, 0.5, 1).alpha_from_detail);
    EXPECT_NEAR(at(t, 0.5, 1).alpha, std::sqrt(1 / 2.0), 1e-6);
    EXPECT_NEAR(at(t, 0.25, 4).alpha, std::sqrt(1 / 3.0), 1e-6);
    EXPECT_NEAR(at(t, 0.5, 2).detail_unpruned, 2e-4, 1e-9);  // log-log between 4e-4 and 1e-4
    EXPECT_NEAR(at(t, 0.5, 8).detail_unpruned, 1e-4 / 4, 1e-9);  // past the largest footprint: 1 / z^2
    // Midway in log u between the levels: the geometric mean of their details.
    EXPECT_NEAR(at(t, std::sqrt(0.125), 1).detail_pruned, 4e-4 * std::sqrt(6.0), 1e-9);
    EXPECT_EQ(at(t, 1, 1).alpha, 1);
    // A pruned detail below the unpruned one: no correction (alpha at most 1).
    calibration_table smoother = t;
    for (size_t i = 2 * D; i < smoother.detail.size(); ++i) smoother.detail[i] = 1e-5f;
    EXPECT_EQ(at(smoother, 0.5, 1).alpha, 1);
    // Half the directions unmeasured at level 1 (0): left out of the mean, the rest's alpha.
    calibration_table holes = t;
    // (The odd ones: from the view (0, 0, 1), directions 0, 2 and 4 hold
    // most of the kernel's weight.)
    for (size_t d = 1; d < D; d += 2) holes.detail[(1 * 2 + 0) * D + d] = 0;
    for (size_t d = 0; d < D; d += 2) holes.detail[(1 * 2 + 0) * D + d] = 8e-4f;
    EXPECT_NEAR(at(holes, 0.5, 1).detail_pruned, 8e-4, 1e-9);
    // None measured at level 1: alpha_k.
    calibration_table none = t;
    for (size_t d = 0; d < D; ++d) none.detail[(1 * 2 + 0) * D + d] = none.detail[(1 * 2 + 1) * D + d] = 0;
    EXPECT_FALSE(at(none, 0.5, 1).alpha_from_detail);
    EXPECT_EQ(at(none, 0.5, 1).alpha, at(none, 0.5, 1).alpha_k);
    // Half the pruned detail from coverage (flat), the rest colour: alpha
    // must take twice the colour away, alpha^2 = (4e-4 - 4e-4) / 4e-4 at
    // level 1's 8e-4 (flat 4e-4, colour 4e-4, no cross term): 0.
    calibration_table gaps = t;
    for (size_t f = 0; f < 2; ++f)
        for (size_t d = 0; d < D; ++d) {
            const size_t i = (1 * 2 + f) * D + d;
            gaps.detail_flat[i] = gaps.detail_colour[i] = gaps.detail[i] / 2;
        }
    EXPECT_NEAR(at(gaps, 0.5, 1).detail_pruned_flat, 4e-4, 1e-9);
    EXPECT_NEAR(at(gaps, 0.5, 1).alpha, 0, 1e-6);
    // A quarter flat: alpha^2 = (4e-4 - 2e-4) / 6e-4.
    for (size_t f = 0; f < 2; ++f)
        for (size_t d = 0; d < D; ++d) {
            const size_t i = (1 * 2 + f) * D + d;
            gaps.detail_flat[i] = gaps.detail[i] / 4, gaps.detail_colour[i] = 3 * gaps.detail[i] / 4;
        }
    EXPECT_NEAR(at(gaps, 0.5, 1).alpha, std::sqrt(2.0 / 6.0), 1e-5);
}

// alpha_for_detail: the alpha whose detail flat + cross alpha + colour
// alpha^2 is the target, over a range of parts; 1 where pruning added no
// detail, and the least detail's alpha where coverage alone (flat) has the
// target's.
TEST(CalibrationTable, AlphaForDetailReachesTheTarget) {
    using sprune::alpha_for_detail;
    EXPECT_EQ(alpha_for_detail(2, 1, 0, 1), 1);
    EXPECT_EQ(alpha_for_detail(2, 2, 0, 2), 1);
    EXPECT_NEAR(alpha_for_detail(1, 4, 0, 4), 0.5, 1e-12);  // all colour: alpha^2 the ratio
    int reached = 0, unreachable = 0;
    for (int i = 0; i < 20; ++i)
        for (int j = 0; j < 20; ++j)
            for (int c = -4; c <= 4; ++c) {
                const double flat = 0.05 * i, colour = 0.05 * j + 0.01, cross = 0.05 * c;
                const double whole = flat + cross + colour, target = 0.5;
                if (!(whole > target) || 2 * std::sqrt(flat * colour) < std::fabs(cross)) continue;  // not a variance
                const double alpha = alpha_for_detail(target, whole, flat, colour);
                ASSERT_GE(alpha, 0);
                ASSERT_LE(alpha, 1);
                auto detail = [&](double a) { return flat + cross * a + colour * a * a; };
                double least = detail(1);
                for (int k = 0; k <= 100; ++k) least = std::min(least, detail(k / 100.0));
                if (flat < target) {
                    EXPECT_NEAR(detail(alpha), target, 1e-9) << flat << " " << cross << " " << colour;
                    // The root nearest 1: no alpha above it reaches the target.
                    for (int k = 0; k <= 100; ++k) {
                        if (k / 100.0 > alpha + 1e-9) {
                            EXPECT_GT(detail(k / 100.0), target - 1e-9);
                        }
                    }
                    ++reached;
                } else {
                    EXPECT_NEAR(detail(alpha), least, 1e-3) << flat << " " << cross << " " << colour;
                    ++unreachable;
                }
            }
    EXPECT_GT(reached, 100);
    EXPECT_GT(unreachable, 10);
}

// A table without the detail arrays is written and read as table version 1,
// byte for byte the earlier format; with them, version 3, whose five
// per-footprint arrays are 16-bit (bfloat16, rounded to nearest); version 2
// (those arrays in 32 bits) is read as before.
TEST(CalibrationTable, TableVersionsOneTwoAndThree) {
    calibration_table t = level_table();
    // Detail values bfloat16 cannot hold exactly, each array its own.
    for (size_t i = 0; i < t.detail.size(); ++i) {
        t.detail[i] = 0.001f * (1 + 0.37f * float(i));
        t.detail_flat[i] = 0.0003f * (1 + 0.53f * float(i));
        t.detail_colour[i] = 0.0007f * (1 + 0.29f * float(i));
    }
    const calibration_table measured = t;
    sprune::round_to_stored_precision(t);
    EXPECT_NE(t.detail, measured.detail) << "the test's values are not all bfloat16 values";
    const std::vector<uint8_t> v3 = sprune::serialize(t);
    auto version_of = [](const std::vector<uint8_t>& bytes) {
        uint32_t version = 0;
        std::memcpy(&version, bytes.data() + 8, 4);
        return version;
    };
    EXPECT_EQ(version_of(v3), 3u);
    EXPECT_EQ(v3.size(), sprune::serialized_bytes(t));
    calibration_table old = t;
    old.detail.clear(), old.detail_flat.clear(), old.detail_colour.clear();
    const std::vector<uint8_t> v1 = sprune::serialize(old);
    EXPECT_EQ(version_of(v1), 1u);
    // k and k_effective shrink to 2 bytes a value and the detail arrays add
    // 2 bytes each.
    EXPECT_EQ(v3.size() + 2 * 2 * t.k.size(), v1.size() + 3 * 2 * t.detail.size());
    EXPECT_EQ(v1.size(), sprune::serialized_bytes(old));
    const calibration_table read1 = sprune::parse_calibration(v1, "x");
    EXPECT_TRUE(read1.detail.empty());
    EXPECT_EQ(sprune::serialize(read1), v1);
    // Version 2: the same values (already rounded) in 32 bits, read back
    // equal; written again, version 3.
    const std::vector<uint8_t> v2 = sprune::serialize(t, 2);
    EXPECT_EQ(version_of(v2), 2u);
    EXPECT_EQ(v2.size(), v1.size() + 3 * 4 * t.detail.size());
    const calibration_table read2 = sprune::parse_calibration(v2, "x");
    EXPECT_EQ(read2.k, t.k);
    EXPECT_EQ(read2.detail, t.detail);
    EXPECT_EQ(read2.detail_flat, t.detail_flat);
    EXPECT_EQ(read2.detail_colour, t.detail_colour);
    // Version 3 gives back the rounded values, each array in its place.
    const calibration_table read3 = sprune::parse_calibration(v3, "x");
    EXPECT_EQ(read3.detail, t.detail);
    EXPECT_EQ(read3.detail_flat, t.detail_flat);
    EXPECT_EQ(read3.detail_colour, t.detail_colour);
    EXPECT_EQ(sprune::serialize(sprune::parse_calibration(sprune::serialize(measured), "x")), v3);
    EXPECT_EQ(sprune::serialize(read2), v3);
    EXPECT_THROW(sprune::serialize(old, 3), sprune::error);
    EXPECT_THROW(sprune::serialize(t, 4), sprune::error);
    // A version 1 table with a detail array's bytes after it is damaged.
    std::vector<uint8_t> padded = v1;
    padded.resize(v2.size(), 0);
    EXPECT_THROW(sprune::parse_calibration(padded, "x"), sprune::error);
    std::vector<uint8_t> future = v3;
    future[8] = 4;
    EXPECT_THROW(sprune::parse_calibration(future, "x"), sprune::error);
}

// The 16-bit values are the nearest bfloat16 (8 significant bits), ties to
// even: rounding moves a value by at most 2^-8 of it, and a rounded value
// stays as it is.
TEST(CalibrationTable, SixteenBitValuesRoundToNearest) {
    calibration_table t = level_table();
    const std::vector<float> exact = {1.0f,    1.0f + 0x1.0p-8f, 1.0f + 3 * 0x1.0p-8f, 1.0f + 0x1.8p-8f, 1.0f + 0x1.0p-9f,
                                      3.0e-7f, 255.7f,           0.0f,                 3.4e38f};
    // Ties to even: 1 + 2^-8 (between 1 and 1 + 2^-7) to 1, 1 + 3 * 2^-8
    // (between 1 + 2^-7 and 1 + 2^-6) to 1 + 2^-6; 1 + 1.5 * 2^-8 is nearer
    // 1 + 2^-7. A value past bfloat16's largest finite one becomes it.
    const std::vector<float> want = {1.0f, 1.0f, 1.0f + 0x1.0p-6f, 1.0f + 0x1.0p-7f, 1.0f, -1, -1, 0.0f, 0x1.fep127f};
    for (size_t i = 0; i < exact.size(); ++i) t.k[i] = exact[i];
    calibration_table rounded = t;
    sprune::round_to_stored_precision(rounded);
    for (size_t i = 0; i < exact.size(); ++i) {
        if (want[i] >= 0) {
            EXPECT_EQ(rounded.k[i], want[i]) << exact[i];
        }
        if (exact[i] < 0x1.fep127f) {
            EXPECT_LE(std::fabs(rounded.k[i] - exact[i]), 0x1.0p-8f * exact[i]) << exact[i];
        }
    }
    EXPECT_EQ(rounded.coverage, t.coverage) << "32-bit arrays are not rounded";
    calibration_table twice = rounded;
    sprune::round_to_stored_precision(twice);
    EXPECT_EQ(twice.k, rounded.k);
    EXPECT_EQ(sprune::parse_calibration(sprune::serialize(t), "x").k, rounded.k);
}

TEST(CalibrationTable, BytesRoundTripAndDamageIsRefused) {
    const calibration_table t = level_table();
    const std::vector<uint8_t> bytes = sprune::serialize(t);
    EXPECT_EQ(bytes.size(), sprune::serialized_bytes(t));
    EXPECT_EQ(sprune::serialize(sprune::parse_calibration(bytes, "x")), bytes);
    std::vector<uint8_t> cut(bytes.begin(), bytes.end() - 4);
    EXPECT_THROW(sprune::parse_calibration(cut, "x"), sprune::error);
    std::vector<uint8_t> longer = bytes;
    longer.push_back(0);
    EXPECT_THROW(sprune::parse_calibration(longer, "x"), sprune::error);
    std::vector<uint8_t> magic = bytes;
    magic[0] ^= 1;
    EXPECT_THROW(sprune::parse_calibration(magic, "x"), sprune::error);
    // The largest grid the reader takes, its arrays' bytes missing (about
    // 17 GB of them): refused as truncated, before anything is allocated.
    std::vector<uint8_t> huge(bytes.begin(), bytes.begin() + 8);
    for (uint32_t v : {3u, 64u, 256u, 32u, 1024u, 0u}) huge.insert(huge.end(), (uint8_t*)&v, (uint8_t*)&v + 4);
    huge.resize(huge.size() + 4 * (64 + 3 * 256 + 32), 0);
    EXPECT_THROW(sprune::parse_calibration(huge, "x"), sprune::error);
    calibration_table negative = t;
    negative.area_factor[3] = -1;
    EXPECT_THROW(sprune::serialize(negative), sprune::error);
}

nlohmann::json metrics(const temp_dir& dir, const std::string& ref, const std::string& test) {
    run_result r = run_sprune("compare " + dir / ref + " " + dir / test + " --json", dir);
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(r.out);
}

// The built-in plant (320,000 leaves) calibrated once, rendered at 320 x 320
// from views and suns the calibration's direction set does not contain, at
// u = 0.1: the table's render against the unpruned one (the goals: mean
// error at most 0.02, detail contrast within 15%), the formula's beside it.
// scripts/lab/heldout measures the whole held-out table.
TEST(CalibrationTable, CalibratedPlantRendersFaithfullyWithoutPrepass) {
    temp_dir dir("calibration-table");
    ASSERT_EQ(run_sprune("generate plant -o " + dir / "p.ply", dir).code, 0);
    run_result prep = run_sprune("prepare " + dir / "p.ply" + " -o " + dir / "p.sprune --no-calibrate", dir);
    ASSERT_EQ(prep.code, 0) << prep.err;
    {
        sprune::sprune_reader plain(dir / "p.sprune");
        EXPECT_EQ(plain.info().version, 1u);
        EXPECT_EQ(plain.calibration(), nullptr);
    }
    run_result cal = run_sprune("calibrate " + dir / "p.sprune" + " -o " + dir / "c.sprune", dir);
    ASSERT_EQ(cal.code, 0) << cal.err;
    {
        sprune::sprune_reader calibrated(dir / "c.sprune");
        EXPECT_EQ(calibrated.info().version, 2u);
        ASSERT_NE(calibrated.calibration(), nullptr);
        EXPECT_LE(double(calibrated.info().calibration_bytes), 0.05 * double(calibrated.info().file_bytes));
        EXPECT_TRUE(calibrated.verify_all());
        // The body is the uncalibrated file's, byte for byte.
        const std::string plain = slurp(dir / "p.sprune"), with = slurp(dir / "c.sprune");
        EXPECT_EQ(with.compare(4096, plain.size() - 4096, plain, 4096, plain.size() - 4096), 0);
    }
    struct view {
        double elevation, azimuth;
        vec3f sun;
    };
    // Elevations and azimuths between the calibration's directions' and Figure 2's.
    const view views[] = {{-25, 200, {-0.6f, 0.2f, 0.5f}}, {50, 65, {0.8f, 0.5f, 0.3f}}};
    int i = 0;
    for (const view& v : views) {
        const double e = v.elevation * M_PI / 180, a = v.azimuth * M_PI / 180, d = 4;
        const double cx = 0, cy = -0.04, cz = 1.18;
        nlohmann::json camera = {{"position", {cx + d * std::cos(e) * std::sin(a), cy - d * std::cos(e) * std::cos(a),
                                               cz + d * std::sin(e)}},
                                 {"look_at", {cx, cy, cz}}};
        auto scene = [&](const std::string& name, nlohmann::json object) {
            object["file"] = dir / "c.sprune";
            nlohmann::json s = {{"camera", camera},
                                {"image", {{"width", 320}, {"height", 320}, {"spp", 8}}},
                                {"sun", {{"direction", {v.sun.x, v.sun.y, v.sun.z}}}},
                                {"objects", {object}}};
            write_file(dir / (name + ".json"), s.dump());
            run_result r = run_sprune("render " + dir / (name + ".json") + " -o " + dir / (name + ".exr") +
                                          " --quiet --stats " + dir / (name + ".stats.json"),
                                      dir);
            EXPECT_EQ(r.code, 0) << r.err;
            return nlohmann::json::parse(slurp(dir / (name + ".stats.json")));
        };
        const std::string tag = "v" + std::to_string(i++);
        scene(tag + "ref", {{"prune", false}});
        nlohmann::json table = scene(tag + "table", {{"u", 0.1}});
        nlohmann::json cheap = scene(tag + "cheap", {{"u", 0.1}, {"visible_area", false}, {"contrast", "albedo"}});
        EXPECT_EQ(table["objects"][0]["calibration"], "table");
        EXPECT_EQ(table["prepass_seconds"].get<double>(), 0.0) << "no pre-pass";
        EXPECT_LE(table["embree_bytes"].get<double>(), 1.1 * cheap["embree_bytes"].get<double>());
        nlohmann::json m = metrics(dir, tag + "ref.exr", tag + "table.exr");
        nlohmann::json c = metrics(dir, tag + "ref.exr", tag + "cheap.exr");
        EXPECT_LE(m["mean_rel_error"].get<double>(), 0.02) << tag << " (formula's: " << c["mean_rel_error"] << ")";
        EXPECT_GE(m["detail_contrast_ratio"].get<double>(), 0.85) << tag << " (formula's: " << c["detail_contrast_ratio"] << ")";
        EXPECT_LE(m["detail_contrast_ratio"].get<double>(), 1.15) << tag << " (formula's: " << c["detail_contrast_ratio"] << ")";
        // Faded by opacity (every kept leaf fades at u = 0.1): the table's
        // corrections, measured with the area fade, carried over by pre-passes
        // of the pruned plant faded both ways; no unpruned geometry. As
        // faithful as the area fade: its mean within 0.5% of the area-faded
        // image's, and its detail contrast in the goal's range. (With the area
        // fade's table unchanged these views' detail contrast is 0.71-0.74,
        // and their means 1.6% and 2% from the area fade's. The second view's
        // error against the unpruned image is the area fade's and a little
        // more, 0.022, docs/results.md.)
        nlohmann::json blended = scene(tag + "opacity", {{"u", 0.1}, {"fade", "opacity"}});
        nlohmann::json blended_cheap =
            scene(tag + "opacitycheap", {{"u", 0.1}, {"fade", "opacity"}, {"visible_area", false}, {"contrast", "albedo"}});
        const nlohmann::json& o = blended["objects"][0];
        EXPECT_EQ(o["calibration"], "table");
        ASSERT_TRUE(o.contains("fade_coverage")) << tag;
        EXPECT_NEAR(o["fade_coverage"][2].get<double>() / o["fade_coverage"][0].get<double>(), 1.0, 0.02) << tag;
        EXPECT_LE(blended["embree_bytes"].get<double>(), 1.1 * blended_cheap["embree_bytes"].get<double>());
        nlohmann::json b = metrics(dir, tag + "ref.exr", tag + "opacity.exr");
        EXPECT_LE(metrics(dir, tag + "table.exr", tag + "opacity.exr")["mean_rel_error"].get<double>(), 0.005)
            << tag << " (against the unpruned: " << b["mean_rel_error"] << ", the area fade's " << m["mean_rel_error"] << ")";
        EXPECT_GE(b["detail_contrast_ratio"].get<double>(), 0.85) << tag;
        EXPECT_LE(b["detail_contrast_ratio"].get<double>(), 1.15) << tag;
    }
}

// Instances of a calibrated file share a pruned prototype per u level, built
// with the table's area factor for that level (averaged over directions):
// four plants at four distances, against the unpruned scene.
TEST(CalibrationTable, InstancesTakeTheTablesAreaFactor) {
    temp_dir dir("calibration-instances");
    ASSERT_EQ(run_sprune("generate plant --leaves 20000 -o " + dir / "p.ply", dir).code, 0);
    ASSERT_EQ(run_sprune("prepare " + dir / "p.ply" + " -o " + dir / "p.sprune --no-calibrate", dir).code, 0);
    ASSERT_EQ(run_sprune("calibrate " + dir / "p.sprune", dir).code, 0);
    auto scene = [&](const std::string& name, nlohmann::json extra) {
        nlohmann::json objects = nlohmann::json::array();
        const double xs[] = {-2.5, 0, 2.5, 5};
        for (int i = 0; i < 4; ++i) {
            nlohmann::json o = extra;
            o["file"] = dir / "p.sprune";
            o["transform"] = {1, 0, 0, xs[i], 0, 1, 0, 2.0 * i, 0, 0, 1, 0};
            objects.push_back(o);
        }
        nlohmann::json s = {{"camera", {{"position", {1, -14, 3}}, {"look_at", {1.2, 2, 1}}}},
                            {"image", {{"width", 200}, {"height", 120}, {"spp", 6}}},
                            {"sun", {{"direction", {0.6, -0.3, 0.7}}}},
                            {"objects", objects}};
        write_file(dir / (name + ".json"), s.dump());
        run_result r = run_sprune("render " + dir / (name + ".json") + " -o " + dir / (name + ".exr") + " --quiet --stats " +
                                      dir / (name + ".stats.json"),
                                  dir);
        EXPECT_EQ(r.code, 0) << r.err;
        return nlohmann::json::parse(slurp(dir / (name + ".stats.json")));
    };
    scene("ref", {{"prune", false}});
    nlohmann::json table = scene("table", {{"h", 1.5}});
    EXPECT_EQ(table["instances"], 4);
    for (const auto& o : table["objects"]) {
        EXPECT_EQ(o["calibration"], "table");
        EXPECT_LT(o["u"].get<double>(), 1.0);
        EXPECT_LT(o["area_factor"].get<double>(), 1.0) << "this plant's survivors over-cover at 1/u";
    }
    nlohmann::json m = metrics(dir, "ref.exr", "table.exr");
    EXPECT_LE(m["mean_rel_error"].get<double>(), 0.02);
}

// The table's k against the renderer's counter (--count-elements), from the
// default view (not one the table was measured from), at footprints 2 and 4,
// unpruned and pruned: its effective k, counted among 16 x 16 samples, within
// 15% of what a render of 16 x 16 samples counts (the spread of 20-150
// counted pixels; measured 0.97-1.09, docs/results.md); and equation 17's
// alpha from it (alpha_k; the render applies the table's measured detail's
// alpha where it has one), at the default 8 x 8 samples, within 0.05 (a third of
// the detail-contrast goal's 15%; measured within 0.03) of the alpha of the
// shares the render counts: alpha^2 is the ratio of the pixel variances, whose
// factor is the pixels' mean sum(w_i^2) = 1 / pooled_k.
TEST(CalibrationTable, EffectiveKMatchesTheCounter) {
    temp_dir dir("calibration-k");
    ASSERT_EQ(run_sprune("generate plant --leaves 20000 -o " + dir / "p.ply", dir).code, 0);
    ASSERT_EQ(run_sprune("prepare " + dir / "p.ply" + " -o " + dir / "p.sprune --no-calibrate", dir).code, 0);
    ASSERT_EQ(run_sprune("calibrate " + dir / "p.sprune --directions 12", dir).code, 0);
    auto render = [&](double distance, int spp, bool prune) {
        const std::string stats = dir / "k.json";
        run_result r = run_sprune("render " + dir / "p.sprune" + " --distance " + std::to_string(distance) +
                                      " --height 96 --quiet --count-elements --spp " + std::to_string(spp) +
                                      (prune ? "" : " --prune off") + " -o " + dir / "k.exr --stats " + stats,
                                  dir);
        EXPECT_EQ(r.code, 0) << r.err;
        return nlohmann::json::parse(slurp(stats))["objects"][0];
    };
    const double z_at_5 = render(5, 2, true)["z"].get<double>();
    for (double z : {2.0, 4.0}) {
        const double distance = 5 * z / z_at_5;
        const nlohmann::json pruned = render(distance, 16, true), unpruned = render(distance, 16, false);
        ASSERT_EQ(pruned["calibration"], "table");
        EXPECT_EQ(unpruned["calibration"], "none") << "drawn whole, nothing corrected";
        const nlohmann::json& table = pruned["table_k_effective"];
        for (const auto& [name, table_k, o] :
             {std::tuple{"unpruned", table[0].get<double>(), unpruned}, std::tuple{"pruned", table[1].get<double>(), pruned}}) {
            ASSERT_GE(o["counted_pixels"].get<int>(), 10) << name << " z " << z;
            EXPECT_NEAR(table_k / o["effective_k"].get<double>(), 1.0, 0.15)
                << name << " at z " << z << ": table " << table_k << ", counted " << o["effective_k"];
        }
        const nlohmann::json pruned8 = render(distance, 8, true), unpruned8 = render(distance, 8, false);
        ASSERT_GE(std::min(pruned8["counted_pixels"].get<int>(), unpruned8["counted_pixels"].get<int>()), 10);
        const double shares_alpha =
            std::min(1.0, std::sqrt(pruned8["pooled_k"].get<double>() / unpruned8["pooled_k"].get<double>()));
        EXPECT_LT(shares_alpha, 0.95) << "at z " << z << " pruning must leave something for alpha to correct";
        EXPECT_NEAR(pruned8["table_alpha_k"].get<double>(), shares_alpha, 0.05) << "at z " << z;
    }
}

// 4,096 coincident unit quads: pruned to u, the survivors still cover one
// quad, each grown by 1/u, so the factor that keeps the unpruned coverage is
// u itself, below the stored range's 1/64 for the table's last levels (down
// to 16 kept: u = 1/256). calibrate says so, naming the file, and stores the
// range's end; it does not fail (the other levels are right).
TEST(CalibrationTable, AFactorOutsideTheRangeIsSaid) {
    temp_dir dir("calibration-clamp");
    std::string ply = "ply\nformat ascii 1.0\nelement vertex 16384\nproperty float x\nproperty float y\nproperty float z\n"
                      "element face 4096\nproperty list uchar int vertex_indices\nend_header\n";
    for (int i = 0; i < 4096; ++i) ply += "0 0 0\n1 0 0\n1 1 0\n0 1 0\n";
    for (int i = 0; i < 4096; ++i)
        ply += "4 " + std::to_string(4 * i) + " " + std::to_string(4 * i + 1) + " " + std::to_string(4 * i + 2) + " " +
               std::to_string(4 * i + 3) + "\n";
    write_file(dir / "q.ply", ply);
    ASSERT_EQ(run_sprune("prepare " + dir / "q.ply" + " -o " + dir / "q.sprune --no-calibrate", dir).code, 0);
    run_result r = run_sprune("calibrate " + dir / "q.sprune --directions 6", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("sprune: warning: " + dir / "q.sprune" + ": the area factor that matches the unpruned "
                         "coverage is outside [1/64, 64]"),
              std::string::npos)
        << r.err;
    sprune::sprune_reader reader(dir / "q.sprune");
    const calibration_table* t = reader.calibration();
    ASSERT_NE(t, nullptr);
    ASSERT_LT(t->levels.back(), 1.0 / 64);
    float smallest = 64;
    for (size_t d = 0; d < t->direction_count(); ++d)
        smallest = std::min(smallest, t->area_factor[(t->level_count() - 1) * t->direction_count() + d]);
    EXPECT_EQ(smallest, 1.0f / 64) << "the range's end, stored";
    // prepare, which calibrates by default, says the same of the file it
    // makes (not of the temporary it measures), and makes the same bytes as
    // prepare --no-calibrate and calibrate.
    const run_result prepared = run_sprune("prepare " + dir / "q.ply" + " -o " + dir / "p.sprune --directions 6", dir);
    ASSERT_EQ(prepared.code, 0) << prepared.err;
    EXPECT_NE(prepared.err.find("sprune: warning: " + dir / "p.sprune" + ": the area factor that matches"),
              std::string::npos)
        << prepared.err;
    EXPECT_EQ(prepared.err.find(".tmp."), std::string::npos) << prepared.err;
    EXPECT_EQ(slurp(dir / "p.sprune"), slurp(dir / "q.sprune"));
}

size_t covered_pixels(const std::string& path) {
    const sprune::image img = sprune::read_image(path);
    size_t n = 0;
    for (size_t p = 3; p < img.rgba.size(); p += 4) n += img.rgba[p] > 0;
    return n;
}

// No correction may leave its range silently at few samples: at every
// sample count the pruned plant covers as many pixels as the unpruned one
// (within 10%), with the pre-passes (an uncalibrated file) and with a table.
TEST(CalibrationTable, CoverageHoldsAtEverySampleCount) {
    temp_dir dir("calibration-spp");
    ASSERT_EQ(run_sprune("generate plant --leaves 20000 -o " + dir / "p.ply", dir).code, 0);
    ASSERT_EQ(run_sprune("prepare " + dir / "p.ply" + " -o " + dir / "p.sprune --no-calibrate", dir).code, 0);
    ASSERT_EQ(run_sprune("calibrate " + dir / "p.sprune" + " -o " + dir / "c.sprune --directions 12", dir).code, 0);
    ASSERT_EQ(run_sprune("calibrate " + dir / "p.sprune" + " -o " + dir / "c2.sprune --directions 12 --calibrate-threads 1", dir).code, 0);
    EXPECT_EQ(slurp(dir / "c.sprune"), slurp(dir / "c2.sprune")) << "calibration is deterministic, whatever the threads";
    for (int spp : {1, 2, 3, 4, 6, 8, 12, 16}) {
        const std::string flags = " --u 0.5 --width 64 --height 64 --quiet --spp " + std::to_string(spp);
        ASSERT_EQ(run_sprune("render " + dir / "p.sprune" + flags + " --prune off -o " + dir / "ref.exr", dir).code, 0);
        const double reference = double(covered_pixels(dir / "ref.exr"));
        ASSERT_GT(reference, 100);
        for (const char* file : {"p.sprune", "c.sprune"}) {
            run_result r = run_sprune("render " + dir / file + flags + " -o " + dir / "test.exr", dir);
            ASSERT_EQ(r.code, 0) << r.err;
            const double covered = double(covered_pixels(dir / "test.exr"));
            EXPECT_NEAR(covered / reference, 1.0, 0.1) << file << " at spp " << spp << ": " << covered << " pixels, "
                                                       << reference << " unpruned";
        }
    }
}

}  // namespace
