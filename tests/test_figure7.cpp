// Figure 7 (sprune recede): the distances, the scene at a scaled distance,
// bad input, and a small run through the command line checked against the
// pruning math and against a render of the same scene in this process.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "cli_util.h"
#include "sprune/lab/figure7.h"
#include "sprune/plant.h"
#include "sprune/pipeline.h"
#include "test_util.h"

namespace sprune {
namespace {

using testing::error_message;
using testing::run_sprune;
using testing::slurp;
using testing::split;
using testing::temp_dir;
using testing::test_dir;

const char* csv_header =
    "z,u,kept,total,time_unpruned,time_pruned,time_ratio,embree_unpruned,embree_pruned,embree_ratio,"
    "rss_unpruned,rss_pruned,rss_ratio,pruned_corrections";

TEST(Figure7, DistancesAreLogEvenFromOneToHundredWithTen) {
    for (int frames = 2; frames <= 20; ++frames) {
        SCOPED_TRACE(frames);
        std::vector<double> z = figure7_distances(frames);
        bool ten_on_grid = (frames - 1) % 2 == 0;
        ASSERT_EQ(z.size(), size_t(frames) + (ten_on_grid ? 0 : 1));
        EXPECT_EQ(z.front(), 1.0);
        EXPECT_EQ(z.back(), 100.0);
        EXPECT_EQ(std::count(z.begin(), z.end(), 10.0), 1);
        for (size_t i = 1; i < z.size(); ++i) EXPECT_GT(z[i], z[i - 1]);
        // Without the added 10, consecutive ratios are all 100^(1 / (frames - 1)).
        std::vector<double> grid = z;
        if (!ten_on_grid) grid.erase(std::find(grid.begin(), grid.end(), 10.0));
        double step = std::pow(100.0, 1.0 / (frames - 1));
        for (size_t i = 1; i < grid.size(); ++i) EXPECT_NEAR(grid[i] / grid[i - 1], step, 1e-12 * step);
    }
    EXPECT_NE(error_message([] { figure7_distances(1); }).find("frames must be at least 2"), std::string::npos);
}

TEST(Figure7, RejectsBadInput) {
    figure7_params p;
    p.dir = test_dir();
    p.frames = 1;
    EXPECT_EQ(error_message([&] { make_figure7(p); }), "figure7: frames must be at least 2 (got 1)");
    p.frames = 4;
    p.leaves = 0;
    EXPECT_EQ(error_message([&] { make_figure7(p); }), "figure7: leaves must be at least 1 (got 0)");
    p.leaves = 100;
    std::string file = p.dir + "/a_file";
    testing::write_file(file, "x");
    p.dir = file + "/sub";
    EXPECT_NE(error_message([&] { make_figure7(p); }).find(p.dir + ": cannot create folder"), std::string::npos);

    temp_dir dir("figure7-bad");
    for (const char* args : {"--frames 1", "--leaves 0", "--spp 0", "--repeats 0"}) {
        SCOPED_TRACE(args);
        testing::run_result r = run_sprune("recede -o " + (dir / "out") + " " + args, dir);
        EXPECT_EQ(r.code, 1);
        EXPECT_EQ(r.err.rfind("sprune: error: figure7: ", 0), 0u) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    }
}

TEST(Figure7, SceneIsAtItsScaledDistance) {
    std::string file = test_dir() + "/plant.sprune";
    plant_params plant;
    plant.leaves = 3000;
    write_sprune(file, prepare_elements(generate_plant(plant), {}), {});
    figure7_params p;
    p.width = 64, p.height = 48, p.spp = 3;
    figure7_view view = make_figure7_view(file, p);
    for (double z : {1.0, 4.5, 100.0}) {
        for (bool pruned : {false, true}) {
            render_scene scene = figure7_scene(view, z, pruned);
            double distance = length(scene.cam.position - scene.cam.look_at);
            // Positions are floats: the camera's z is the asked one to float precision.
            EXPECT_NEAR(z_from_distance(distance, scene.cam.fov_deg, scene.cam.height, view.element_size), z, 1e-5 * z);
            EXPECT_EQ(scene.cam.width, 64);
            EXPECT_EQ(scene.settings.spp, 3);
            ASSERT_EQ(scene.objects.size(), 1u);
            const render_object& o = scene.objects.front();
            EXPECT_EQ(o.prune, pruned);
            // Pruned: the renderer's defaults, corrected by the file's table.
            EXPECT_EQ(o.visible_area, pruned);
            EXPECT_TRUE(o.use_table);
            EXPECT_FALSE(o.kmax_given);  // kmax = spp^2
            EXPECT_EQ(o.params.h, 3.0);
            EXPECT_EQ(o.contrast, pruned ? contrast_mode::shaded : contrast_mode::off);
        }
    }
}

TEST(Figure7, SmallRunFollowsUAndShrinksMemory) {
    temp_dir dir("figure7-run");
    const std::string out = dir / "fig";
    bool plot = testing::have_program("gnuplot");
    testing::run_result r = run_sprune("recede -o " + out + " --leaves 20000 --frames 5 --width 64 --height 48 --spp 4 --repeats 2" +
                                           (plot ? "" : " --no-plot"),
                                       dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("| z | u(z) |"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("here, z = 10 | here, z = 100"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("0.0083"), std::string::npos) << r.out;  // the paper's memory ratio beside ours
    EXPECT_NE(slurp(out + "/figure7.md").find("| z | u(z) |"), std::string::npos);

    std::vector<std::string> lines = split(slurp(out + "/figure7.csv"), '\n');
    ASSERT_EQ(lines.size(), 1u + 5u);  // frames 5: z = 1, 3.16, 10, 31.6, 100
    EXPECT_EQ(lines[0], csv_header);
    struct row {
        double z, u;
        uint64_t kept, total;
        double time_unpruned, time_pruned, embree_ratio, rss_ratio;
        uint64_t embree_unpruned, embree_pruned, rss_unpruned, rss_pruned;
        std::string corrections;
    };
    std::vector<row> rows;
    for (size_t i = 1; i < lines.size(); ++i) {
        std::vector<std::string> f = split(lines[i], ',');
        ASSERT_EQ(f.size(), 14u) << lines[i];
        rows.push_back({std::stod(f[0]), std::stod(f[1]), std::stoull(f[2]), std::stoull(f[3]), std::stod(f[4]),
                        std::stod(f[5]), std::stod(f[9]), std::stod(f[12]), std::stoull(f[7]), std::stoull(f[8]),
                        std::stoull(f[10]), std::stoull(f[11]), f[13]});
    }
    EXPECT_EQ(rows.front().z, 1.0);
    EXPECT_EQ(rows[2].z, 10.0);
    EXPECT_EQ(rows.back().z, 100.0);
    for (size_t i = 0; i < rows.size(); ++i) {
        const row& x = rows[i];
        SCOPED_TRACE(x.z);
        // The CSV prints u with 9 significant digits.
        EXPECT_NEAR(x.u, unpruned_fraction(x.z, 3), 1e-8);
        EXPECT_EQ(x.total, 20000u);
        EXPECT_EQ(x.kept, kept_count(make_transition(unpruned_fraction(x.z, 3), 0.1), x.total));
        if (i > 0) {
            EXPECT_LE(x.kept, rows[i - 1].kept);
        }
        EXPECT_GT(x.time_unpruned, 0);
        EXPECT_GT(x.time_pruned, 0);
        EXPECT_GT(x.embree_unpruned, 0u);
        EXPECT_GT(x.embree_pruned, 0u);
        EXPECT_GT(x.rss_unpruned, 0u);
        EXPECT_GT(x.rss_pruned, 0u);
        // The plant is written calibrated: every pruned render takes the
        // table's corrections (none at z = 1, where nothing is pruned).
        EXPECT_EQ(x.corrections, i == 0 ? "none" : "table");
        if (x.z > 3) {
            EXPECT_LT(x.embree_ratio, 1);
        }
        // Embree holds memory in proportion to the quads it is given: the
        // pruned object's share of the unpruned one's is the kept share, to
        // within 0.1 (measured: within 0.03 at every z).
        EXPECT_NEAR(x.embree_ratio, double(x.kept) / double(x.total), 0.1);
    }
    // Time is not asserted here (a unit test on a shared machine is no timer):
    // scripts/lab and figure7's own CSV report it; memory and triangles are.
    EXPECT_EQ(rows.front().kept, rows.front().total);  // z = 1: nothing pruned
    EXPECT_LT(rows.back().embree_ratio, rows.front().embree_ratio);
    EXPECT_LT(rows.back().embree_ratio, 0.5);  // 2u(100) = 0.11 of the leaves, plus fixed costs
    EXPECT_LT(rows.back().rss_ratio, 1);

    // The same pruned scene rendered here loads what the CSV says was kept.
    figure7_params p;
    p.width = 64, p.height = 48, p.spp = 4;
    figure7_view view = make_figure7_view(out + "/plant.sprune", p);
    for (size_t i : {size_t(1), rows.size() - 1}) {
        render_result here = render(figure7_scene(view, rows[i].z, true));
        EXPECT_EQ(here.stats.objects.front().elements_loaded, rows[i].kept) << rows[i].z;
        // And it is cheaper than the unpruned scene at the same distance: fewer
        // triangles (every leaf is a quad, two triangles) and less Embree memory.
        render_result whole = render(figure7_scene(view, rows[i].z, false));
        EXPECT_EQ(whole.stats.objects.front().elements_loaded, rows[i].total);
        EXPECT_EQ(here.stats.triangles, 2 * rows[i].kept) << rows[i].z;
        EXPECT_EQ(whole.stats.triangles, 2 * rows[i].total) << rows[i].z;
        EXPECT_LT(here.stats.embree_bytes, whole.stats.embree_bytes) << rows[i].z;
    }

    if (!plot) GTEST_SKIP() << "gnuplot is not installed: figure7.png not checked";
    std::string png = slurp(out + "/figure7.png");
    ASSERT_GT(png.size(), 8u);
    EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
}

TEST(Figure7, MissingGnuplotIsOneLineAndTheTablesAreWritten) {
    temp_dir dir("figure7-nognuplot");
    std::filesystem::create_directories(dir.path / "empty");
    testing::run_result r = testing::run_sprune_with_path(
        "recede -o " + (dir / "fig") + " --leaves 2000 --frames 2 --width 16 --height 12", dir, dir / "empty");
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.err.rfind("sprune: error: gnuplot not found in PATH", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(split(slurp(dir / "fig/figure7.csv"), '\n').size(), 1u + 3u);  // z = 1, 10, 100
    EXPECT_FALSE(std::filesystem::exists(dir / "fig/figure7.png"));
}

}  // namespace
}  // namespace sprune
