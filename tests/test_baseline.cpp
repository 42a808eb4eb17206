// The baseline (sprune baseline): a small landscape unpruned flattened,
// unpruned instanced and pruned, through the command line (run_baseline
// forks, and this process may have rendered in other tests already).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <memory>

#include "cli_util.h"
#include "sprune/lab/baseline.h"
#include "sprune/landscape.h"
#include "test_util.h"

namespace sprune {
namespace {

using testing::error_message;
using testing::run_sprune;
using testing::slurp;
using testing::split;
using testing::temp_dir;

const char* csv_header =
    "variant,status,estimated_bytes,build_seconds,prepass_seconds,render_seconds,embree_bytes,peak_rss_bytes,"
    "elements_total,elements_loaded,elements_stored,prototypes,instances,noise,mean_rel_error,detail_contrast_ratio";

// baseline.csv: per variant, its fields by the header's names.
using csv_rows = std::map<std::string, std::map<std::string, std::string>>;
csv_rows read_csv(const std::string& path) {
    std::vector<std::string> lines = split(slurp(path), '\n');
    EXPECT_EQ(lines.size(), 4u) << path;
    if (lines.empty()) return {};
    EXPECT_EQ(lines[0], csv_header);
    std::vector<std::string> names = split(lines[0], ',');
    csv_rows rows;
    for (size_t i = 1; i < lines.size(); ++i) {
        std::vector<std::string> fields = split(lines[i], ',');
        EXPECT_LE(fields.size(), names.size()) << lines[i];  // trailing empty fields are not split off
        for (size_t f = 0; f < names.size(); ++f) rows[fields[0]][names[f]] = f < fields.size() ? fields[f] : "";
    }
    return rows;
}

uint64_t count(const csv_rows& rows, const char* variant, const char* field) {
    return std::stoull(rows.at(variant).at(field));
}
double number(const csv_rows& rows, const char* variant, const char* field) {
    const std::string& text = rows.at(variant).at(field);
    return text.empty() ? NAN : std::stod(text);
}

// A landscape of 200,000 leaves: 10 instances of 2 species, 96x54, 2x2 spp.
std::string write_small_landscape(const temp_dir& dir, const std::string& name, double variation) {
    landscape_params p;
    p.leaves = 200000;
    p.species = 2;
    p.leaves_per_shape = 20000;
    p.width = 96, p.height = 54, p.spp = 2;
    p.variation = variation;
    std::string scene = dir / (name + ".json");
    write_landscape(scene, p);
    return scene;
}

// One landscape and one run of it, shared by the tests that read it.
class Baseline : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir = std::make_unique<temp_dir>("baseline");
        scene = write_small_landscape(*dir, "land", 0);
        out = *dir / "run";
        run = run_sprune("baseline " + scene + " -o " + out + " --threads 2", *dir);
    }
    static void TearDownTestSuite() { dir.reset(); }
    static std::unique_ptr<temp_dir> dir;
    static std::string scene, out;
    static testing::run_result run;
};
std::unique_ptr<temp_dir> Baseline::dir;
std::string Baseline::scene, Baseline::out;
testing::run_result Baseline::run;

TEST_F(Baseline, ThreeVariantsRenderedAndMeasured) {
    ASSERT_EQ(run.code, 0) << run.err;
    EXPECT_NE(run.out.find("| variant | status |"), std::string::npos) << run.out;
    csv_rows rows = read_csv(out + "/baseline.csv");
    ASSERT_EQ(rows.size(), 3u);
    for (const char* v : {"unpruned-flattened", "unpruned-instanced", "pruned"}) {
        SCOPED_TRACE(v);
        ASSERT_EQ(rows.count(v), 1u);
        EXPECT_EQ(rows[v]["status"], "rendered");
        EXPECT_EQ(count(rows, v, "elements_total"), 200000u + 1u);  // the leaves and the ground quad
        EXPECT_GT(count(rows, v, "estimated_bytes"), 0u);
        EXPECT_GT(count(rows, v, "embree_bytes"), 0u);
        EXPECT_GT(count(rows, v, "peak_rss_bytes"), 0u);
        EXPECT_GT(number(rows, v, "render_seconds"), 0);
        double noise = number(rows, v, "noise");
        EXPECT_TRUE(std::isfinite(noise) && noise > 0) << noise;
        std::string png = slurp(out + "/" + v + ".png");
        ASSERT_GT(png.size(), 8u);
        EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
    }
    // Flattened holds every element; instanced each species' plant once.
    EXPECT_EQ(count(rows, "unpruned-flattened", "elements_stored"), 200000u + 1u);
    EXPECT_EQ(count(rows, "unpruned-instanced", "elements_stored"), 2 * 20000u + 1u);
    EXPECT_EQ(count(rows, "unpruned-instanced", "prototypes"), 3u);   // the species and the ground
    EXPECT_EQ(count(rows, "unpruned-instanced", "instances"), 11u);   // ten plants and the ground
    EXPECT_EQ(count(rows, "unpruned-flattened", "instances"), 0u);
    EXPECT_LT(count(rows, "unpruned-instanced", "estimated_bytes"), count(rows, "unpruned-flattened", "estimated_bytes"));
    // Both unpruned draw everything; pruned draws fewer.
    EXPECT_EQ(count(rows, "unpruned-instanced", "elements_loaded"), 200000u + 1u);
    EXPECT_EQ(count(rows, "unpruned-flattened", "elements_loaded"), 200000u + 1u);
    EXPECT_LT(count(rows, "pruned", "elements_loaded"), count(rows, "unpruned-flattened", "elements_loaded"));
    // The reference is the instanced image: the flattened one is the same
    // geometry (to float rounding of the transforms), the pruned one close.
    EXPECT_TRUE(std::isnan(number(rows, "unpruned-instanced", "mean_rel_error")));
    EXPECT_LT(number(rows, "unpruned-flattened", "mean_rel_error"), 1e-3);
    EXPECT_NEAR(number(rows, "unpruned-flattened", "detail_contrast_ratio"), 1, 0.01);
    // The pruned image against the reference: the renders are deterministic
    // (fixed seeds), and measured 0.00030 and a detail contrast of 1.042 here;
    // the bounds are twice that error and contrast within [0.95, 1.10]. With
    // alpha forced to 0.5 (contrast over-corrected) they were 0.00083 and 0.866.
    double pruned_error = number(rows, "pruned", "mean_rel_error");
    EXPECT_TRUE(std::isfinite(pruned_error) && pruned_error < 0.0006) << pruned_error;
    double pruned_contrast = number(rows, "pruned", "detail_contrast_ratio");
    EXPECT_TRUE(pruned_contrast >= 0.95 && pruned_contrast <= 1.10) << pruned_contrast;

    std::string md = slurp(out + "/baseline.md");
    EXPECT_NE(md.find("| unpruned, flattened | rendered |"), std::string::npos) << md;
    EXPECT_NE(md.find("- Pruned / unpruned, instanced: estimated memory "), std::string::npos) << md;
    EXPECT_NE(md.find("- Pruned / unpruned, flattened: estimated memory "), std::string::npos) << md;
    EXPECT_NE(md.find("- Against unpruned, instanced: pruning "), std::string::npos) << md;
    // No temporary images are left behind.
    for (const auto& entry : std::filesystem::directory_iterator(out))
        EXPECT_NE(entry.path().filename().string()[0], '.') << entry.path();
}

TEST_F(Baseline, FlattenedOverBudgetIsReportedNotFailed) {
    ASSERT_EQ(run.code, 0) << run.err;
    csv_rows first = read_csv(out + "/baseline.csv");
    ASSERT_EQ(first.size(), 3u);
    uint64_t instanced = count(first, "unpruned-instanced", "estimated_bytes");
    uint64_t flattened = count(first, "unpruned-flattened", "estimated_bytes");
    uint64_t pruned = count(first, "pruned", "estimated_bytes");
    uint64_t budget = std::max(instanced, pruned) / 2 + flattened / 2;
    ASSERT_LT(std::max(instanced, pruned), budget);
    ASSERT_LT(budget, flattened);
    std::string tight = *dir / "tight";
    testing::run_result r = run_sprune(
        "baseline " + scene + " -o " + tight + " --threads 2 --memory-budget " + std::to_string(budget), *dir);
    ASSERT_EQ(r.code, 0) << r.err;
    csv_rows rows = read_csv(tight + "/baseline.csv");
    ASSERT_EQ(rows.size(), 3u);
    EXPECT_EQ(rows["unpruned-flattened"]["status"], "over budget");
    EXPECT_EQ(count(rows, "unpruned-flattened", "estimated_bytes"), flattened);
    EXPECT_EQ(rows["unpruned-flattened"]["render_seconds"], "");
    EXPECT_TRUE(std::isnan(number(rows, "unpruned-flattened", "noise")));
    EXPECT_FALSE(std::filesystem::exists(tight + "/unpruned-flattened.png"));
    EXPECT_EQ(rows["unpruned-instanced"]["status"], "rendered");
    EXPECT_EQ(rows["pruned"]["status"], "rendered");
    std::string md = slurp(tight + "/baseline.md");
    EXPECT_NE(md.find("| unpruned, flattened | over budget |"), std::string::npos) << md;
    EXPECT_NE(md.find("the flattened forest does not fit the budget"), std::string::npos) << md;
}

TEST(BaselineVariation, InstancedIsNotApplicable) {
    temp_dir dir("baseline-varied");
    std::string scene = write_small_landscape(dir, "varied", 1);
    std::string out = dir / "run";
    testing::run_result r = run_sprune("baseline " + scene + " -o " + out + " --threads 2", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    csv_rows rows = read_csv(out + "/baseline.csv");
    ASSERT_EQ(rows.size(), 3u);
    EXPECT_EQ(rows["unpruned-instanced"]["status"], "not applicable");
    EXPECT_FALSE(std::filesystem::exists(out + "/unpruned-instanced.png"));
    EXPECT_EQ(rows["unpruned-flattened"]["status"], "rendered");
    EXPECT_EQ(rows["pruned"]["status"], "rendered");
    EXPECT_EQ(count(rows, "unpruned-flattened", "elements_stored"), 200000u + 1u);
    EXPECT_LT(count(rows, "pruned", "elements_loaded"), count(rows, "unpruned-flattened", "elements_loaded"));
    // The reference falls back to the flattened image.
    EXPECT_TRUE(std::isnan(number(rows, "unpruned-flattened", "mean_rel_error")));
    EXPECT_TRUE(std::isfinite(number(rows, "pruned", "mean_rel_error")));
    std::string md = slurp(out + "/baseline.md");
    EXPECT_NE(md.find("| unpruned, instanced | not applicable: varied instances are unique |"), std::string::npos)
        << md;
    EXPECT_EQ(md.find("- Pruned / unpruned, instanced"), std::string::npos) << md;
    EXPECT_NE(md.find("- Against unpruned, flattened: pruning "), std::string::npos) << md;
}

TEST(BaselineInput, RejectsBadInput) {
    baseline_params p;
    p.scene = "scene.json";
    p.seeds = 1;
    EXPECT_EQ(error_message([&] { validate(p); }), "baseline: seeds must be in [2, 100] (got 1)");
    p.seeds = 2, p.spp = 65;
    EXPECT_EQ(error_message([&] { validate(p); }), "baseline: spp must be in [1, 64] (got 65; 0 keeps the scene's)");
    p.spp = 0, p.threads = -1;
    EXPECT_EQ(error_message([&] { validate(p); }), "baseline: threads must be >= 0 (got -1)");

    temp_dir dir("baseline-bad");
    std::string scene = write_small_landscape(dir, "land", 0);
    struct bad_case {
        std::string args, error;
    };
    for (const bad_case& c : std::vector<bad_case>{
             {"baseline " + (dir / "missing.json") + " -o " + (dir / "out"), dir / "missing.json" + ": no such file"},
             {"baseline " + scene + " -o " + (dir / "no/such/out"), dir / "no/such/out" + ": folder '" +
                                                                          (dir / "no/such") + "' does not exist"},
             {"baseline " + scene + " -o " + (dir / "out") + " --seeds 1", "baseline: seeds must be in [2, 100]"},
             {"baseline " + scene + " -o " + (dir / "out") + " --width -3", "baseline: the image must be"},
             {"baseline " + scene + " -o " + (dir / "out") + " --memory-budget lots", "memory size must be"},
         }) {
        SCOPED_TRACE(c.args);
        testing::run_result r = run_sprune(c.args, dir);
        EXPECT_EQ(r.code, 1);
        EXPECT_EQ(r.err.rfind("sprune: error: " + c.error, 0), 0u) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    }
    EXPECT_FALSE(std::filesystem::exists(dir / "out/baseline.csv"));
}

}  // namespace
}  // namespace sprune
