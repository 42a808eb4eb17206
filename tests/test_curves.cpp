// The paper's curves: every value in the data files is FORMULAS.md's
// formula at that point, written out here (not the library's functions that
// wrote them), the area scale integrates to 1, the PNGs are drawn where
// gnuplot is installed, and bad input is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "cli_util.h"
#include "sprune/lab/plots.h"
#include "test_util.h"

namespace sprune {
namespace {

namespace fs = std::filesystem;
using testing::error_message;
using testing::run_sprune;
using testing::slurp;
using testing::split;
using testing::temp_dir;
using testing::test_dir;

struct table {
    std::vector<std::string> header;
    std::vector<std::vector<double>> rows;
};

table read_csv(const std::string& path) {
    table t;
    std::vector<std::string> lines = split(slurp(path), '\n');
    if (lines.empty()) return t;
    t.header = split(lines[0], ',');
    for (size_t i = 1; i < lines.size(); ++i) {
        std::vector<double> row;
        for (const std::string& cell : split(lines[i], ',')) row.push_back(std::stod(cell));
        t.rows.push_back(row);
    }
    return t;
}

// FORMULAS.md 2: u = 1 for z <= 1, else z^(-ln 2 / ln h).
double u_formula(double z, double h) { return z <= 1 ? 1 : std::pow(z, -std::log(2.0) / std::log(h)); }

// FORMULAS.md 5, for the four curves of Figure 4 (u + trans < 1 in each, so
// t = min(u, trans), s_max = 1/u, s_min = 0): 1/u below u - t, the ramp
// (u + t - x) / (2t) / u to u + t, 0 beyond; trans = 0 is a step at u.
double s_formula(double u, double trans, double x) {
    double t = std::min(u, trans);
    if (t == 0) return x < u ? 1 / u : 0;
    if (x < u - t) return 1 / u;
    if (x < u + t) return (u + t - x) / (2 * t) / u;
    return 0;
}

// FORMULAS.md 4 with k1 = 1: alpha^2 = min(u z^2, kmax) / min(z^2, kmax).
double alpha_formula(double z, double h, double kmax) {
    double u = u_formula(z, h);
    return std::sqrt(std::min(u * z * z, kmax) / std::min(z * z, kmax));
}

// The CSVs print 17 significant digits: a value and the formula here agree
// to a few units in the last place of a double (the library's arithmetic
// may round differently from this file's).
void expect_close(double value, double formula, const char* what, double at) {
    EXPECT_NEAR(value, formula, 1e-13 * std::max(1.0, std::fabs(formula))) << what << " at " << at;
}

TEST(Curves, DataFilesHoldTheFormulasValues) {
    curves_params p;
    p.dir = test_dir();
    p.plot = false;
    std::vector<std::string> written = write_curves(p);
    EXPECT_EQ(written.size(), 6u);  // three CSVs, three scripts

    table f3 = read_csv(p.dir + "/figure3.csv");
    EXPECT_EQ(f3.header, (std::vector<std::string>{"z", "u_h2", "u_h3", "u_h5", "u_h10"}));
    ASSERT_EQ(f3.rows.size(), 201u);
    EXPECT_EQ(f3.rows.front()[0], 1);
    EXPECT_EQ(f3.rows.back()[0], 100);
    for (const auto& row : f3.rows)
        for (size_t i = 0; i < p.h.size(); ++i) expect_close(row[1 + i], u_formula(row[0], p.h[i]), "u", row[0]);
    ASSERT_EQ(p.h, (std::vector<double>{2, 3, 5, 10}));
    // Two points by hand: u(100) with h = 10 is 100^(-log_10 2) = 1/4, with h = 2 it is 1/100.
    EXPECT_NEAR(f3.rows.back()[4], 0.25, 1e-15);
    EXPECT_NEAR(f3.rows.back()[1], 0.01, 1e-15);
    // h is where half are pruned: the z = h rows hold 1/2 (z = 10 is on the grid).
    bool found_ten = false;
    for (const auto& row : f3.rows) {
        if (row[0] != 10) continue;
        found_ten = true;
        EXPECT_DOUBLE_EQ(row[4], 0.5);
    }
    EXPECT_TRUE(found_ten);

    table f4 = read_csv(p.dir + "/figure4.csv");
    EXPECT_EQ(f4.header, (std::vector<std::string>{"x", "s_t0_u0.3", "s_t0_u0.5", "s_t0.1_u0.3", "s_t0.1_u0.5"}));
    const double curve_u[4] = {0.3, 0.5, 0.3, 0.5}, curve_t[4] = {0, 0, 0.1, 0.1};
    std::vector<double> integral(4, 0.0);
    for (size_t r = 0; r < f4.rows.size(); ++r) {
        for (size_t i = 0; i < 4; ++i) {
            expect_close(f4.rows[r][1 + i], s_formula(curve_u[i], curve_t[i], f4.rows[r][0]), "s", f4.rows[r][0]);
            if (r > 0) {
                double dx = f4.rows[r][0] - f4.rows[r - 1][0];
                integral[i] += 0.5 * dx * (f4.rows[r][1 + i] + f4.rows[r - 1][1 + i]);
            }
        }
    }
    // Area is preserved: each curve's integral is 1 (trapezoids over steps
    // of 0.001, the steps drawn upright, so the error is rounding only).
    for (double v : integral) EXPECT_NEAR(v, 1, 1e-9);
    // The paper's orange line: 1/u = 10/3 up to x = u - t = 0.2, 0 beyond 0.4.
    for (const auto& row : f4.rows) {
        if (row[0] < 0.2) {
            EXPECT_DOUBLE_EQ(row[3], 10.0 / 3);
        }
        if (row[0] > 0.4) {
            EXPECT_EQ(row[3], 0);
        }
    }

    table f6 = read_csv(p.dir + "/figure6.csv");
    EXPECT_EQ(f6.header, (std::vector<std::string>{"z", "alpha_h2", "alpha_h3", "alpha_h5", "alpha_h10"}));
    ASSERT_EQ(f6.rows.size(), 201u);
    for (const auto& row : f6.rows)
        for (size_t i = 0; i < p.h.size(); ++i)
            expect_close(row[1 + i], alpha_formula(row[0], p.h[i], 121), "alpha", row[0]);
    // z = 10 with h = 10 (u = 1/2, k = 100 < 121): alpha = sqrt(1/2).
    EXPECT_NEAR(f6.rows[100][4], 0.70710678118654752, 1e-12);
    // Contrast holds near (no pruning) and far (kmax elements either way).
    EXPECT_EQ(f6.rows.front()[2], 1);
    EXPECT_LT(f6.rows[100][1], 0.5);  // z = 10, h = 2: the middle distance
}

TEST(Curves, PngsAreDrawnWhereGnuplotIs) {
    if (!testing::have_program("gnuplot")) GTEST_SKIP() << "gnuplot is not installed";
    temp_dir dir("curves-cli");
    testing::run_result r = run_sprune("plot curves -o " + (dir / "curves"), dir);
    ASSERT_EQ(r.code, 0) << r.err;
    for (const char* name : {"figure3", "figure4", "figure6"}) {
        std::string png = slurp(dir / ("curves/" + std::string(name) + ".png"));
        ASSERT_GT(png.size(), 1000u) << name;
        EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << name;
        EXPECT_FALSE(fs::exists(dir / ("curves/" + std::string(name) + ".gnuplot.log"))) << name;
    }
}

TEST(Curves, MissingGnuplotIsOneLineAndTheDataIsWritten) {
    temp_dir dir("curves-nognuplot");
    fs::create_directories(dir.path / "empty");
    testing::run_result r = testing::run_sprune_with_path("plot curves -o " + (dir / "c"), dir, dir / "empty");
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.err.rfind("sprune: error: gnuplot not found in PATH", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_TRUE(fs::exists(dir / "c/figure3.csv"));
}

TEST(Curves, BadParametersAreRefused) {
    curves_params p;
    p.dir = test_dir();
    p.plot = false;
    p.h = {3, 1};
    EXPECT_EQ(error_message([&] { write_curves(p); }), "curves: h must be a finite number > 1 (got 1)");
    p.h = {3};
    p.u = {0};
    EXPECT_EQ(error_message([&] { write_curves(p); }), "curves: u must be in (0, 1] (got 0)");
    p.u = {0.5};
    p.transition = 0;
    EXPECT_EQ(error_message([&] { write_curves(p); }), "curves: transition must be in (0, 0.5] (got 0)");
    p.transition = 0.1;
    p.samples = 1;
    EXPECT_EQ(error_message([&] { write_curves(p); }), "curves: samples must be in [2, 100000] (got 1)");
    temp_dir dir("curves-bad-cli");
    testing::run_result r = run_sprune("plot curves -o " + (dir / "c") + " --no-plot --kmax 0.5", dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("kmax must be a finite number >= 1"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace sprune
