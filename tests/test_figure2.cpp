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
}  // namespace

class Figure2 : public ::testing::TestWithParam<uint64_t> {};

TEST_P(Figure2, ThePapersClaimsHold) {
    sprune::testing::temp_dir dir("figure2-" + std::to_string(GetParam()));
    figure2_params p;
    p.dir = dir.path.string();
    p.seed = GetParam();
    p.write_files = false;
    figure2_result r = make_figure2(p);
    const image_metrics &b = row(r, "b").metrics, &c = row(r, "c").metrics, &d = row(r, "d").metrics;
    std::printf("  seed %llu: (b) mean %.4f; (c) mean %.4f detail %.3f; (d) mean %.4f detail %.3f\n",
                (unsigned long long)p.seed, b.mean_rel_error, c.mean_rel_error, c.detail_contrast_ratio,
                d.mean_rel_error, d.detail_contrast_ratio);
    EXPECT_NEAR(row(r, "b").u, 0.1, 1e-3);
    EXPECT_GE(b.mask_pixels, 300u) << "the plant should cover a few hundred pixels";
    // (b) loses density.
    EXPECT_GT(b.mean_rel_error, 0.2);
    // (c) mostly keeps it, while its contrast rises.
    EXPECT_LE(c.mean_rel_error, 0.05);
    EXPECT_GE(c.detail_contrast_ratio, 1.3);
    // (d), sprune's default, keeps both.
    EXPECT_LE(d.mean_rel_error, 0.02);
    EXPECT_GE(d.detail_contrast_ratio, 0.85);
    EXPECT_LE(d.detail_contrast_ratio, 1.15);
    // The pruned variants read only the kept prefix: ceil((u + t) n).
    EXPECT_EQ(row(r, "d").kept, 64000u);
}

INSTANTIATE_TEST_SUITE_P(Seeds, Figure2, ::testing::Values(1, 2));
