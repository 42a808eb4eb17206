// Flicker: the frame-to-frame change that pruning adds to a sequence.
#include "sprune/render/flicker.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "sprune/render/metrics.h"

namespace sprune {

namespace {

constexpr double nan_value = std::numeric_limits<double>::quiet_NaN();

std::string size_text(const image& img) { return std::to_string(img.width) + "x" + std::to_string(img.height); }

// A CSV field: quoted where it holds a comma, a quote or a line break.
std::string csv_field(const std::string& text) {
    if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
    std::string out = "\"";
    for (char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
    return out + "\"";
}

}  // namespace

void flicker_accumulator::add(const image& ref, const image& test) {
    int frame = partial.frames + 1;
    std::string where = "frame " + std::to_string(frame);
    image_metrics m;
    try {
        m = compare_images(ref, test);  // checks both images and their sizes
    } catch (const error& e) {
        throw error(where + ": " + e.what());
    }
    if (frame == 1) {
        partial.width = ref.width;
        partial.height = ref.height;
    } else if (ref.width != partial.width || ref.height != partial.height) {
        throw error(where + ": the images are " + size_text(ref) + ", but frame 1's are " +
                    std::to_string(partial.width) + "x" + std::to_string(partial.height));
    }
    plane y_ref = luminance_plane(ref), y_test = luminance_plane(test);
    std::vector<double> d(y_ref.values.size());
    for (size_t i = 0; i < d.size(); ++i) {
        d[i] = y_test.values[i] - y_ref.values[i];
        ref_sum += y_ref.values[i];
    }
    double squares = nan_value;
    if (frame > 1) {
        squares = 0;
        for (size_t i = 0; i < d.size(); ++i) squares += (d[i] - previous[i]) * (d[i] - previous[i]);
        change_squares += squares;
    }
    // change is normalised by the reference's mean once every frame is in:
    // it holds the unnormalised root mean square until then.
    partial.change.push_back(frame > 1 ? std::sqrt(squares / double(d.size())) : nan_value);
    partial.mean_rel_error.push_back(m.mean_rel_error);
    previous = std::move(d);
    partial.frames = frame;
}

flicker_result flicker_accumulator::result() const {
    if (partial.frames < 2)
        throw error("flicker needs at least 2 frames (got " + std::to_string(partial.frames) + ")");
    flicker_result r = partial;
    double pixels = double(r.width) * double(r.height);
    r.ref_mean_y = ref_sum / (pixels * r.frames);
    r.rms_change = std::sqrt(change_squares / (pixels * (r.frames - 1)));
    bool defined = r.ref_mean_y > 0;
    r.flicker = defined ? r.rms_change / r.ref_mean_y : nan_value;
    for (size_t f = 1; f < r.change.size(); ++f) r.change[f] = defined ? r.change[f] / r.ref_mean_y : nan_value;
    return r;
}

void change_accumulator::add(const plane& before, const plane& after) {
    int pair = int(pair_squares.size()) + 1;
    std::string where = "pair " + std::to_string(pair);
    if (before.values.empty() || before.values.size() != size_t(before.width) * size_t(before.height) ||
        after.values.size() != before.values.size() || after.width != before.width)
        throw error(where + ": the planes are empty or differ in size (" + std::to_string(before.width) + "x" +
                    std::to_string(before.height) + " and " + std::to_string(after.width) + "x" +
                    std::to_string(after.height) + ")");
    if (pair == 1) {
        width = before.width, height = before.height;
    } else if (before.width != width || before.height != height) {
        throw error(where + ": the planes are " + std::to_string(before.width) + "x" + std::to_string(before.height) +
                    ", but pair 1's are " + std::to_string(width) + "x" + std::to_string(height));
    }
    double pair_sum = 0, largest = 0;
    magnitudes.reserve(magnitudes.size() + before.values.size());
    for (size_t i = 0; i < before.values.size(); ++i) {
        double c = after.values[i] - before.values[i];
        pair_sum += c * c;
        largest = std::max(largest, std::fabs(c));
        if (std::fabs(c) > max_value) {
            max_value = std::fabs(c);
            max_pair = pair - 1, max_x = int(i % size_t(width)), max_y = int(i / size_t(width));
        }
        magnitudes.push_back(float(std::fabs(c)));
    }
    squares += pair_sum;
    pair_squares.push_back(pair_sum);
    pair_max.push_back(largest);
}

change_statistics change_accumulator::result(double mean_y) const {
    change_statistics r;
    r.values = magnitudes.size();
    if (magnitudes.empty() || !(mean_y > 0)) return r;
    double pixels = double(width) * double(height);
    r.rms = std::sqrt(squares / double(r.values)) / mean_y;
    for (size_t p = 0; p < pair_squares.size(); ++p) {
        r.pair_rms.push_back(std::sqrt(pair_squares[p] / pixels) / mean_y);
        r.pair_max.push_back(pair_max[p] / mean_y);
    }
    r.max = max_value / mean_y;
    r.max_pair = max_pair, r.max_x = max_x, r.max_y = max_y;
    // Nearest rank: the ceil(0.999 N)-th smallest, 1-based.
    size_t rank = size_t(std::ceil(0.999 * double(r.values) * (1 - 1e-12)));
    rank = std::clamp<size_t>(rank, 1, r.values);
    std::vector<float> sorted = magnitudes;
    std::nth_element(sorted.begin(), sorted.begin() + ptrdiff_t(rank - 1), sorted.end());
    // The floats round to nearest: never past the maximum, kept in doubles.
    r.p999 = std::min(double(sorted[rank - 1]) / mean_y, r.max);
    return r;
}

flicker_result measure_flicker(const std::vector<image>& ref, const std::vector<image>& test) {
    if (ref.size() != test.size())
        throw error("flicker: the reference has " + std::to_string(ref.size()) + " frames, the test " +
                    std::to_string(test.size()));
    flicker_accumulator acc;
    for (size_t f = 0; f < ref.size(); ++f) acc.add(ref[f], test[f]);
    return acc.result();
}

std::string flicker_csv(const flicker_result& r, const std::vector<std::string>& ref_names,
                        const std::vector<std::string>& test_names) {
    std::string out = "frame,reference,test,mean_rel_error,change\n";
    auto number = [](double v) {
        if (std::isnan(v)) return std::string();
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.9g", v);
        return std::string(buf);
    };
    for (int f = 0; f < r.frames; ++f) {
        size_t i = size_t(f);
        out += std::to_string(f + 1) + "," + csv_field(i < ref_names.size() ? ref_names[i] : "") + "," +
               csv_field(i < test_names.size() ? test_names[i] : "") + "," + number(r.mean_rel_error[i]) + "," +
               number(r.change[i]) + "\n";
    }
    return out;
}

}  // namespace sprune
