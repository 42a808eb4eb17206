// Figure 2's claims, made exact, checked on the figure's own
// configuration: the 320,000-leaf plant at u = 0.1, 8 x 8 samples (kmax 64),
// a 96-pixel distant view. Two seeds (plant and samples): the numbers move
// with them by a few hundredths, and every claim must hold for each.
#include <gtest/gtest.h>

#include <filesystem>

#include "cli_util.h"
#include "sprune/lab/figure2.h"

using namespace sprune;

namespace {
const figure2_row& row(const figure2_result& r, const std::string& id) {
    for (const auto& x : r.rows)
        if (x.id == id) return x;
    throw std::runtime_error("no row " + id);
}

// The figure at its defaults but for the seed, measured only (no files but the plant's).
figure2_result measure(uint64_t seed) {
    sprune::testing::temp_dir dir("figure2-" + std::to_string(seed));
    figure2_params p;
    p.dir = dir.path.string();
    p.seed = seed;
    p.write_files = false;
    return make_figure2(p);
}
}  // namespace

class Figure2 : public ::testing::TestWithParam<uint64_t> {};

TEST_P(Figure2, ThePapersClaimsHold) {
    figure2_result r = measure(GetParam());
    const image_metrics &b = row(r, "b").metrics, &c = row(r, "c").metrics, &d = row(r, "d").metrics,
                        &measured = row(r, "dm").metrics;
    std::printf("  seed %llu: (b) mean %.4f; (c) mean %.4f detail %.3f; (d) mean %.4f detail %.3f; "
                "(d) measured: mean %.4f detail %.3f; calibrated in %.1f s\n",
                (unsigned long long)GetParam(), b.mean_rel_error, c.mean_rel_error, c.detail_contrast_ratio,
                d.mean_rel_error, d.detail_contrast_ratio, measured.mean_rel_error, measured.detail_contrast_ratio,
                r.calibration.seconds);
    // (c) and (d) are the renderer's defaults on the calibrated plant: the
    // table's corrections; (d) measured is the pre-passes' reference.
    EXPECT_EQ(row(r, "a").calibration, "none");
    EXPECT_EQ(row(r, "c").calibration, "table");
    EXPECT_EQ(row(r, "d").calibration, "table");
    EXPECT_EQ(row(r, "dm").calibration, "measured");
    EXPECT_EQ(row(r, "c1").calibration, "formula");
    EXPECT_NEAR(row(r, "b").u, 0.1, 1e-3);
    EXPECT_GE(b.mask_pixels, 300u) << "the plant should cover a few hundred pixels";
    // (b) loses density.
    EXPECT_GT(b.mean_rel_error, 0.2);
    // (c) mostly keeps it, while its contrast rises.
    EXPECT_LE(c.mean_rel_error, 0.05);
    EXPECT_GE(c.detail_contrast_ratio, 1.3);
    // (d) with the corrections measured by the pre-passes keeps both.
    EXPECT_LE(measured.mean_rel_error, 0.02);
    EXPECT_GE(measured.detail_contrast_ratio, 0.85);
    EXPECT_LE(measured.detail_contrast_ratio, 1.15);
    // (d), sprune's default, from the table: the same goals with no pre-pass.
    EXPECT_LE(d.mean_rel_error, 0.02);
    EXPECT_GE(d.detail_contrast_ratio, 0.85);
    EXPECT_LE(d.detail_contrast_ratio, 1.15);
    // The pruned variants read only the kept prefix: ceil((u + t) n).
    EXPECT_EQ(row(r, "d").kept, 64000u);
    // The table's (d) builds no unpruned geometry: Embree's peak is the pruned
    // object's, below the measured reference's (whose pre-pass holds all of it).
    EXPECT_LT(row(r, "d").embree_bytes, row(r, "dm").embree_bytes);
}

INSTANTIATE_TEST_SUITE_P(Seeds, Figure2, ::testing::Values(1, 2));
