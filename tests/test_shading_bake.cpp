// The shading a pruned export carries for another renderer (shading_ratio,
// apply_calibration): the ratio of the table's unpruned to pruned mean
// shading, baked into the kept elements' colours by prune_file, and nothing
// baked with the bake off or without a table.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sprune/calibration_table.h"
#include "sprune/pipeline.h"

namespace {

using namespace sprune;
using namespace sprune::testing;

constexpr size_t D = 12;

// Two types over 12 directions and levels 1, 0.5, 0.25. Type 0's view d
// holds hit share 0.2 + 0.05 d and sunlit fractions that vary with the
// level, the view and the sun; type 1 no view ever saw.
calibration_table shading_table() {
    calibration_table t;
    t.levels = {1, 0.5f, 0.25f};
    t.directions = sphere_directions(int(D));
    t.footprints = {1};
    t.type_count = 2;
    t.allocate();
    for (size_t l = 0; l < 3; ++l)
        for (size_t d = 0; d < D; ++d) {
            t.area_factor[l * D + d] = 1;
            t.k[l * D + d] = t.k_effective[l * D + d] = 4;
            t.hit_share[(l * 2 + 0) * D + d] = 0.2f + 0.05f * float(d);
            for (int c = 0; c < 3; ++c) t.albedo[((l * 2 + 0) * D + d) * 3 + size_t(c)] = 0.3f;
            for (size_t j = 0; j < D; ++j) {
                // Pruned levels see more sky, more so toward +z.
                const float up = std::max(0.0f, t.directions[j].z);
                t.sunlit[((l * 2 + 0) * D + d) * D + j] =
                    (0.1f + 0.02f * float(d % 3)) * (1 + 0.5f * float(l)) + 0.05f * float(l) * up;
            }
        }
    return t;
}

// The hit-share-weighted mean over views (every view alike) of type 0's
// sunlit fractions at level l, each view's suns weighted by sun_weights.
double mean_sunlit(const calibration_table& t, size_t l, const std::vector<double>& sun_weights) {
    double sum = 0, share = 0;
    for (size_t d = 0; d < D; ++d) {
        const double h = t.hit_share[(l * 2 + 0) * D + d];
        double lit = 0;
        for (size_t j = 0; j < D; ++j) lit += sun_weights[j] * t.sunlit[((l * 2 + 0) * D + d) * D + j];
        sum += h * lit;
        share += h;
    }
    return sum / share;
}

// A uniform sky's shading is its cosine-weighted visibility AO, and the
// mean of the table's sunlit fractions over a sphere of suns is AO / 4; a
// sun toward s adds its sunlit fraction S(s). So per channel the ratio is
// (sky AO_u + sun S_u(s)) / (sky AO_p + sun S_p(s)), the pruned terms
// midway between levels 0.5 and 0.25 at u = sqrt(1/8) (linear in log u);
// with no particular sun, AO_u / AO_p whatever the colours.
TEST(ShadingBake, TheRatioIsTheTablesUnprunedOverPrunedShading) {
    const calibration_table t = shading_table();
    const std::vector<double> every(D, 1.0 / double(D));
    const double u = std::sqrt(0.125);
    const double ao_unpruned = 4 * mean_sunlit(t, 0, every);
    const double ao_pruned = 4 * (mean_sunlit(t, 1, every) + mean_sunlit(t, 2, every)) / 2;

    export_light light;
    const std::vector<vec3f> any_sun = shading_ratio(t, u, light);
    ASSERT_EQ(any_sun.size(), 2u);
    for (float c : {any_sun[0].x, any_sun[0].y, any_sun[0].z}) EXPECT_NEAR(c, ao_unpruned / ao_pruned, 1e-6);
    EXPECT_LT(any_sun[0].x, 0.8f) << "this table's pruned levels are lit more";
    for (float c : {any_sun[1].x, any_sun[1].y, any_sun[1].z}) EXPECT_EQ(c, 1.0f) << "a type never seen";
    light.sky = {0.1f, 0.5f, 2}, light.sun_color = {3, 1, 0.2f};
    const std::vector<vec3f> coloured = shading_ratio(t, u, light);
    EXPECT_EQ(coloured[0].x, any_sun[0].x) << "no particular sun: the colours do not matter";
    EXPECT_EQ(coloured[0].z, any_sun[0].z);

    light.sun_dir = {0.2f, -0.3f, 0.9f};
    const std::vector<double> toward = direction_weights(t.directions, normalize(light.sun_dir));
    const double sun_unpruned = mean_sunlit(t, 0, toward);
    const double sun_pruned = (mean_sunlit(t, 1, toward) + mean_sunlit(t, 2, toward)) / 2;
    const std::vector<vec3f> lit = shading_ratio(t, u, light);
    const float sky[3] = {0.1f, 0.5f, 2}, sun[3] = {3, 1, 0.2f}, got[3] = {lit[0].x, lit[0].y, lit[0].z};
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(got[c], (sky[c] * ao_unpruned + sun[c] * sun_unpruned) / (sky[c] * ao_pruned + sun[c] * sun_pruned),
                    1e-6)
            << "channel " << c;
    EXPECT_NE(lit[0].x, lit[0].z) << "a sun toward +z is occluded differently from the sky";
    EXPECT_EQ(lit[1].x, 1.0f);
    EXPECT_EQ(shading_ratio(t, 1, light)[0].y, 1.0f) << "u = 1: nothing pruned";
}

// A plant (2,000 leaves) prepared with its table, pruned to u = 0.1: with the
// bake every kept colour is its type's ratio times the colour without it,
// the ratio below 1 (the survivors shade each other less); with the bake off
// the colours are equation 8's, c alpha + (1 - alpha) c-bar, to the bit; the
// positions are the same either way; and a file without a table bakes nothing.
TEST(ShadingBake, APrunedExportIsDarkerByTheTablesRatio) {
    temp_dir dir("shading-bake");
    ASSERT_EQ(run_sprune("generate plant --leaves 2000 -o " + dir / "p.ply", dir).code, 0);
    ASSERT_EQ(run_sprune("prepare " + dir / "p.ply" + " -o " + dir / "c.sprune", dir).code, 0);
    ASSERT_EQ(run_sprune("prepare " + dir / "p.ply" + " -o " + dir / "p.sprune --no-calibrate", dir).code, 0);
    sprune_reader file(dir / "c.sprune");
    ASSERT_NE(file.calibration(), nullptr);
    view_spec view;
    view.u = 0.1;
    prune_params off;
    off.light.bake = false;
    const pruned_object plain = prune_file(file, view, off);
    const pruned_object baked = prune_file(file, view, {});
    ASSERT_EQ(plain.vertices.size(), baked.vertices.size());
    EXPECT_TRUE(plain.plan.type_shading.empty());
    const std::vector<vec3f> ratio = shading_ratio(*file.calibration(), 0.1, export_light{});
    ASSERT_EQ(baked.plan.type_shading.size(), ratio.size());
    for (size_t t = 0; t < ratio.size(); ++t) {
        EXPECT_EQ(std::memcmp(&baked.plan.type_shading[t], &ratio[t], sizeof(vec3f)), 0);
        EXPECT_LT(ratio[t].x, 0.98f) << "type " << t;
        EXPECT_GT(ratio[t].x, 0.3f) << "type " << t;
    }
    const float alpha = float(plain.plan.alpha);
    ASSERT_LT(alpha, 1.0f);
    size_t checked = 0;
    for (const element_record& e : plain.prefix.elements) {
        const vec3f mean = plain.plan.type_means[e.type], r = ratio[e.type];
        for (uint32_t v = e.first_vertex; v < e.first_vertex + e.vertex_count; ++v) {
            const vec3f today = plain.prefix.vertices[v].color * alpha + mean * (1 - alpha);
            ASSERT_EQ(std::memcmp(&plain.vertices[v].color, &today, sizeof(vec3f)), 0) << "vertex " << v;
            ASSERT_EQ(std::memcmp(&plain.vertices[v].position, &baked.vertices[v].position, sizeof(vec3f)), 0);
            const vec3f with = baked.vertices[v].color, expected = mul(r, today);
            for (int c = 0; c < 3; ++c)
                ASSERT_NEAR((&with.x)[c], (&expected.x)[c], 1e-6f * (&expected.x)[c] + 1e-9f) << "vertex " << v;
            ++checked;
        }
    }
    EXPECT_GT(checked, 200u);

    sprune_reader bare(dir / "p.sprune");
    const pruned_object without_table = prune_file(bare, view, {});
    EXPECT_TRUE(without_table.plan.type_shading.empty());
    const pruned_object without_table_off = prune_file(bare, view, off);
    ASSERT_EQ(without_table.vertices.size(), without_table_off.vertices.size());
    EXPECT_EQ(std::memcmp(without_table.vertices.data(), without_table_off.vertices.data(),
                          sizeof(vertex) * without_table.vertices.size()),
              0);

    // The command line: the plan's shading, the off flag, and the light's flags.
    auto plan = [&](const std::string& flags) {
        run_result r = run_sprune("prune " + dir / "c.sprune" + " -o " + dir / "o.ply --u 0.1 --json" + flags, dir);
        EXPECT_EQ(r.code, 0) << r.err;
        std::filesystem::remove(dir / "o.ply");
        return nlohmann::json::parse(r.out)["shading"];
    };
    EXPECT_NEAR(plan("")[0][1].get<double>(), ratio[0].y, 1e-6);
    EXPECT_TRUE(plan(" --no-bake").empty());
    const nlohmann::json sun = plan(" --sun-dir 0.3,-0.5,0.8 --sun-color 1,1,0.5 --sky 0.3,0.3,0.3");
    EXPECT_NE(sun[0][0].get<double>(), sun[0][2].get<double>()) << "a yellow sun: the channels differ";
    for (const char* bad : {" --sky 0.3,0.3,0.3", " --sun-dir 0,0,0", " --sun-dir 0,0,1 --no-bake",
                            " --sun-dir 0,0,1 --no-table", " --sun-dir 0,0,1 --sky -1,0,0"}) {
        run_result r = run_sprune("prune " + dir / "c.sprune" + " -o " + dir / "o.ply --u 0.1" + bad, dir);
        EXPECT_NE(r.code, 0) << bad;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << bad << ": " << r.err;
        EXPECT_FALSE(std::filesystem::exists(dir / "o.ply")) << bad;
    }
}

}  // namespace
