// Flicker: identical sequences give 0, a bias that holds
// still gives 0, a pop of c in one frame flickers sqrt(m) times more than the
// same change spread over m frames, sizes and counts are checked, and
// `sprune flicker` agrees with the library; a change's per-pixel
// statistics (RMS, 99.9th percentile, maximum) on a hand-made example.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sprune/render/flicker.h"
#include "sprune/render/metrics.h"
#include "test_util.h"

namespace sprune {
namespace {

namespace fs = std::filesystem;
using testing::error_message;
using testing::run_sprune;
using testing::slurp;
using testing::split;
using testing::temp_dir;

image grey(int width, int height, float value) {
    image img(width, height);
    for (size_t i = 0; i < img.rgba.size(); i += 4) img.rgba[i] = img.rgba[i + 1] = img.rgba[i + 2] = img.rgba[i + 3] = value;
    return img;
}

// Adds v to every channel of a block of pixels (luminance rises by v: the
// Rec. 709 weights sum to 1).
void add_block(image& img, int x0, int y0, int size, float v) {
    for (int y = y0; y < y0 + size; ++y)
        for (int x = x0; x < x0 + size; ++x)
            for (int c = 0; c < 3; ++c) img.pixel(x, y)[c] += v;
}

// A reference sequence: a gradient that drifts, so its frames differ.
std::vector<image> moving_reference(int frames) {
    std::vector<image> ref;
    for (int f = 0; f < frames; ++f) {
        image img(16, 12);
        for (int y = 0; y < 12; ++y)
            for (int x = 0; x < 16; ++x) {
                float v = 0.2f + 0.03f * float((x + f) % 16) + 0.01f * float(y);
                float* p = img.pixel(x, y);
                p[0] = v, p[1] = 0.8f * v, p[2] = 0.5f * v, p[3] = 1;
            }
        ref.push_back(img);
    }
    return ref;
}

TEST(Flicker, IdenticalSequencesGiveZero) {
    std::vector<image> ref = moving_reference(6);
    flicker_result r = measure_flicker(ref, ref);
    EXPECT_EQ(r.flicker, 0);
    EXPECT_EQ(r.rms_change, 0);
    EXPECT_GT(r.ref_mean_y, 0);
    EXPECT_EQ(r.frames, 6);
    EXPECT_EQ(r.width, 16);
    ASSERT_EQ(r.mean_rel_error.size(), 6u);
    ASSERT_EQ(r.change.size(), 6u);
    EXPECT_TRUE(std::isnan(r.change[0]));
    for (int f = 0; f < 6; ++f) EXPECT_EQ(r.mean_rel_error[size_t(f)], 0);
    for (int f = 1; f < 6; ++f) EXPECT_EQ(r.change[size_t(f)], 0);
}

TEST(Flicker, ABiasThatHoldsStillIsNoFlicker) {
    std::vector<image> ref = moving_reference(5), test = ref;
    for (image& img : test) add_block(img, 2, 2, 4, 0.25f);
    flicker_result r = measure_flicker(ref, test);
    // Not exactly 0: the images are float, and adding 0.25 to each pixel
    // rounds differently at each value (about 1e-8 of it).
    EXPECT_NEAR(r.flicker, 0, 1e-6);
    // mean_rel_error sees the bias; it is compare_images's, frame by frame.
    for (size_t f = 0; f < ref.size(); ++f) {
        EXPECT_GT(r.mean_rel_error[f], 0.01);
        EXPECT_EQ(r.mean_rel_error[f], compare_images(ref[f], test[f]).mean_rel_error);
    }
}

// The test sequence: the reference plus a block that rises by c, either in
// one frame (m = 1, a pop) or by c / m in each of m consecutive frames.
std::vector<image> rising_block(const std::vector<image>& ref, float c, int m, int start) {
    std::vector<image> test = ref;
    for (int f = 0; f < int(test.size()); ++f) {
        int steps = std::clamp(f - start + 1, 0, m);
        add_block(test[size_t(f)], 4, 3, 5, c * float(steps) / float(m));
    }
    return test;
}

TEST(Flicker, APopFlickersSqrtMTimesMoreThanAFade) {
    std::vector<image> ref = moving_reference(12);
    const float c = 0.4f;
    flicker_result pop = measure_flicker(ref, rising_block(ref, c, 1, 3));
    double pixels = 16.0 * 12, block = 25;
    // One frame pair changes the block's 25 pixels by c, out of 11 pairs.
    EXPECT_NEAR(pop.rms_change, std::sqrt(block * c * c / (pixels * 11)), 1e-6);
    EXPECT_NEAR(pop.flicker, pop.rms_change / pop.ref_mean_y, 1e-15);
    for (int m : {2, 4, 8}) {
        SCOPED_TRACE(m);
        flicker_result fade = measure_flicker(ref, rising_block(ref, c, m, 3));
        // m pairs change it by c / m: the sum of squares is m (c / m)^2 = c^2 / m.
        EXPECT_NEAR(pop.flicker / fade.flicker, std::sqrt(double(m)), 1e-4 * std::sqrt(double(m)));
        // The same total change: the last frames agree.
        EXPECT_NEAR(fade.mean_rel_error.back(), pop.mean_rel_error.back(), 1e-6);
    }
}

TEST(Flicker, PerFrameChangeSquaresAverageToFlickerSquared) {
    std::vector<image> ref = moving_reference(7);
    std::vector<image> test = rising_block(ref, 0.3f, 3, 2);
    add_block(test[5], 10, 1, 3, -0.1f);  // and a one-frame blink
    flicker_result r = measure_flicker(ref, test);
    double squares = 0;
    for (size_t f = 1; f < r.change.size(); ++f) squares += r.change[f] * r.change[f];
    EXPECT_NEAR(squares / double(r.change.size() - 1), r.flicker * r.flicker, 1e-12);
    EXPECT_GT(r.change[6], 0);  // the blink's way back counts too
}

TEST(Flicker, SizeAndCountMismatchesAreErrors) {
    std::vector<image> ref = moving_reference(3), test = ref;
    test[1] = grey(15, 12, 0.5f);
    EXPECT_NE(error_message([&] { measure_flicker(ref, test); }).find("frame 2: image sizes differ"), std::string::npos);
    std::vector<image> small = {grey(16, 12, 0.5f), grey(8, 8, 0.5f)};
    EXPECT_NE(error_message([&] { measure_flicker(small, small); }).find("frame 2: the images are 8x8, but frame 1's are 16x12"),
              std::string::npos);
    test = ref;
    test.pop_back();
    EXPECT_EQ(error_message([&] { measure_flicker(ref, test); }), "flicker: the reference has 3 frames, the test 2");
    std::vector<image> one = {ref[0]};
    EXPECT_EQ(error_message([&] { measure_flicker(one, one); }), "flicker needs at least 2 frames (got 1)");
    std::vector<image> empty = {image{}, image{}};
    EXPECT_NE(error_message([&] { measure_flicker(empty, empty); }).find("frame 1: reference image is empty"),
              std::string::npos);
}

TEST(Flicker, BlackReferenceIsUndefinedNotAnError) {
    std::vector<image> ref = {grey(4, 4, 0), grey(4, 4, 0)}, test = {grey(4, 4, 0), grey(4, 4, 0.5f)};
    flicker_result r = measure_flicker(ref, test);
    EXPECT_TRUE(std::isnan(r.flicker));
    EXPECT_GT(r.rms_change, 0);
}

// A change's per-pixel statistics on two pairs of 40 x 25 planes (N =
// 2,000 values), zero but at four pixels: the 99.9th percentile by nearest
// rank is the ceil(1,998)-th smallest, the third largest |c|.
TEST(Flicker, ChangeStatisticsRmsPercentileAndMaximum) {
    plane before(40, 25, 0.5), first = before, second = before;
    first.at(1, 2) += 1;   // pair 1: +1
    second.at(3, 4) += 5;  // pair 2: +5, the maximum
    second.at(7, 1) -= 4;  // a fall counts as its magnitude
    second.at(0, 0) += 3;  // the percentile
    second.at(9, 9) += 2;
    change_accumulator acc;
    acc.add(before, first);
    acc.add(before, second);
    change_statistics s = acc.result(0.5);
    EXPECT_EQ(s.values, 2000u);
    EXPECT_NEAR(s.rms, std::sqrt((1.0 + 25 + 16 + 9 + 4) / 2000) / 0.5, 1e-12);
    EXPECT_DOUBLE_EQ(s.p999, 3 / 0.5);
    EXPECT_DOUBLE_EQ(s.max, 5 / 0.5);
    EXPECT_EQ(s.max_pair, 1);
    EXPECT_EQ(s.max_x, 3);
    EXPECT_EQ(s.max_y, 4);
    ASSERT_EQ(s.pair_rms.size(), 2u);
    EXPECT_NEAR(s.pair_rms[0], std::sqrt(1.0 / 1000) / 0.5, 1e-12);
    EXPECT_NEAR(s.pair_rms[1], std::sqrt(54.0 / 1000) / 0.5, 1e-12);
    EXPECT_DOUBLE_EQ(s.pair_max[0], 1 / 0.5);
    EXPECT_DOUBLE_EQ(s.pair_max[1], 5 / 0.5);

    // No change: all zero, the maximum's place the first pixel of the first pair.
    change_accumulator still;
    still.add(before, before);
    change_statistics none = still.result(0.5);
    EXPECT_EQ(none.rms, 0);
    EXPECT_EQ(none.p999, 0);
    EXPECT_EQ(none.max, 0);
    EXPECT_EQ(none.max_pair, 0);
    EXPECT_EQ(none.max_x, 0);
    EXPECT_EQ(none.max_y, 0);

    // Undefined, not an error: nothing added, or a black reference.
    EXPECT_TRUE(std::isnan(change_accumulator{}.result(0.5).rms));
    EXPECT_TRUE(std::isnan(acc.result(0).max));
    EXPECT_TRUE(acc.result(0).pair_rms.empty());

    plane other(25, 40, 0.5);
    EXPECT_NE(error_message([&] { acc.add(other, other); }).find("pair 3: the planes are 25x40, but pair 1's are 40x25"),
              std::string::npos);
    EXPECT_NE(error_message([&] { acc.add(before, other); }).find("pair 3: the planes are empty or differ in size"),
              std::string::npos);
    EXPECT_NE(error_message([&] { acc.add(plane{}, plane{}); }).find("empty"), std::string::npos);
}

TEST(Flicker, CsvHasAFrameALine) {
    std::vector<image> ref = moving_reference(3);
    flicker_result r = measure_flicker(ref, rising_block(ref, 0.2f, 1, 1));
    std::vector<std::string> lines = split(flicker_csv(r, {"a.exr", "b,c.exr", "d.exr"}, {"x.exr", "y.exr", "z.exr"}), '\n');
    ASSERT_EQ(lines.size(), 4u);
    EXPECT_EQ(lines[0], "frame,reference,test,mean_rel_error,change");
    EXPECT_EQ(lines[1], "1,a.exr,x.exr,0,");  // no change before the first frame
    EXPECT_EQ(lines[2].rfind("2,\"b,c.exr\",y.exr,", 0), 0u) << lines[2];
    // Nothing changes after the pop (but float rounding of the added block).
    EXPECT_LT(std::stod(lines[3].substr(lines[3].rfind(',') + 1)), 1e-6) << lines[3];
    EXPECT_GT(std::stod(lines[2].substr(lines[2].rfind(',') + 1)), 0.01) << lines[2];
}

TEST(FlickerCli, MatchesTheLibraryAndWritesCsvAndPlot) {
    temp_dir dir("flicker-cli");
    std::vector<image> ref = moving_reference(5), test = rising_block(ref, 0.3f, 1, 2);
    fs::create_directories(dir.path / "ref");
    fs::create_directories(dir.path / "test");
    for (size_t f = 0; f < ref.size(); ++f) {
        write_image(dir / ("ref/frame." + std::to_string(f + 1) + ".exr"), ref[f]);
        write_image(dir / ("test/t" + std::to_string(f + 1) + ".exr"), test[f]);  // names differ: order matters
    }
    testing::write_file(dir / "ref/notes.txt", "not a frame");
    bool plot = testing::have_program("gnuplot");
    testing::run_result r = run_sprune("flicker " + (dir / "ref") + " " + (dir / "test") + " --json --csv " +
                                           (dir / "f.csv") + (plot ? " --plot " + (dir / "f.png") : std::string()),
                                       dir);
    ASSERT_EQ(r.code, 0) << r.err;
    auto j = nlohmann::json::parse(r.out);
    flicker_result expect = measure_flicker(ref, test);
    EXPECT_EQ(j["frames"], 5);
    EXPECT_DOUBLE_EQ(j["flicker"].get<double>(), expect.flicker);
    EXPECT_TRUE(j["change"][0].is_null());
    EXPECT_DOUBLE_EQ(j["mean_rel_error"][4].get<double>(), expect.mean_rel_error[4]);
    std::vector<std::string> lines = split(slurp(dir / "f.csv"), '\n');
    ASSERT_EQ(lines.size(), 6u);
    EXPECT_EQ(lines[1].rfind("1,frame.1.exr,t1.exr,", 0), 0u) << lines[1];
    if (!plot) GTEST_SKIP() << "gnuplot is not installed: the plot is not checked";
    EXPECT_EQ(slurp(dir / "f.png").substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
    EXPECT_TRUE(fs::exists(dir / "f.gp"));
}

TEST(FlickerCli, BadInputIsOneLineErrors) {
    temp_dir dir("flicker-errors");
    std::vector<image> ref = moving_reference(3);
    for (const char* sub : {"a", "b", "c", "empty"}) fs::create_directories(dir.path / sub);
    for (size_t f = 0; f < 3; ++f) write_image(dir / ("a/" + std::to_string(f) + ".exr"), ref[f]);
    for (size_t f = 0; f < 2; ++f) write_image(dir / ("b/" + std::to_string(f) + ".exr"), ref[f]);
    for (size_t f = 0; f < 3; ++f) write_image(dir / ("c/" + std::to_string(f) + ".exr"), f == 1 ? grey(5, 5, 0.5f) : ref[f]);
    auto expect_error = [&](const std::string& args, const std::string& needle) {
        testing::expect_one_line_error(run_sprune("flicker " + args, dir), needle);
    };
    expect_error((dir / "a") + " " + (dir / "b"), "has 3 frames");
    expect_error((dir / "a") + " " + (dir / "c"), "1.exr: frame 2: image sizes differ");
    expect_error((dir / "a") + " " + (dir / "empty"), "no images");
    expect_error((dir / "a") + " " + (dir / "missing"), "no such folder");
    expect_error((dir / "a") + " " + (dir / "a") + " --plot " + (dir / "p.jpg"), "expected a .png file");
    expect_error((dir / "a") + " " + (dir / "a") + " --csv " + (dir / "none/f.csv"), "does not exist");
}

}  // namespace
}  // namespace sprune
