// Flicker: the frame-to-frame change that pruning adds to a sequence.
#include "sprune/render/flicker.h"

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
