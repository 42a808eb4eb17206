// Sequences: the camera along its keyframes, frame ranges and frame names.
#include "sprune/render/sequence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace sprune {

namespace {

// A frame pattern cut around its one conversion.
struct frame_pattern {
    std::string prefix, suffix;  // with %% already turned into %
    int width = 0;               // %0Nd: N; %d: 0
};

frame_pattern parse_pattern(const std::string& pattern) {
    auto bad = [&](const std::string& why) -> error {
        return error("frame pattern '" + pattern + "': " + why +
                     " (expected one %d or %0Nd, such as frame.%04d.exr; %% for a literal %)");
    };
    frame_pattern p;
    bool found = false;
    for (size_t i = 0; i < pattern.size(); ++i) {
        char c = pattern[i];
        if (c != '%') {
            (found ? p.suffix : p.prefix) += c;
            continue;
        }
        if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
            (found ? p.suffix : p.prefix) += '%';
            ++i;
            continue;
        }
        // %d or %0Nd, N one digit 1 to 9: wider names are never needed
        // (frames stop below 10^9) and a space-padded %Nd is no file name.
        size_t j = i + 1;
        int width = 0;
        if (j + 1 < pattern.size() && pattern[j] == '0' && pattern[j + 1] >= '1' && pattern[j + 1] <= '9') {
            width = pattern[j + 1] - '0';
            j += 2;
        }
        if (j >= pattern.size() || pattern[j] != 'd') throw bad("unsupported conversion at '" + pattern.substr(i) + "'");
        if (found) throw bad("more than one frame number");
        found = true;
        p.width = width;
        i = j;
    }
    if (!found) throw bad("no frame number");
    return p;
}

std::string digits(const frame_pattern& p, int64_t frame) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%0*lld", p.width, (long long)frame);
    return buf;
}

}  // namespace

frame_range parse_frame_range(const std::string& text) {
    auto bad = [&text]() {
        return error("frame range '" + text + "': expected A-B or A, non-negative integers with A <= B < 1000000000");
    };
    auto number = [&](const std::string& part) {
        if (part.empty() || part.size() > 9 || !std::all_of(part.begin(), part.end(), [](char c) { return c >= '0' && c <= '9'; }))
            throw bad();
        return int64_t(std::stoll(part));
    };
    size_t dash = text.find('-');
    frame_range r;
    r.first = number(text.substr(0, dash));
    r.last = dash == std::string::npos ? r.first : number(text.substr(dash + 1));
    if (r.last < r.first) throw bad();
    return r;
}

std::string frame_file_name(const std::string& pattern, int64_t frame) {
    frame_pattern p = parse_pattern(pattern);
    return p.prefix + digits(p, frame) + p.suffix;
}

bool is_frame_pattern(const std::string& pattern) {
    try {
        parse_pattern(pattern);
        return true;
    } catch (const error&) {
        return false;
    }
}

int64_t frame_of_file_name(const std::string& pattern, const std::string& name) {
    frame_pattern p = parse_pattern(pattern);
    if (name.size() <= p.prefix.size() + p.suffix.size() || name.compare(0, p.prefix.size(), p.prefix) != 0 ||
        name.compare(name.size() - p.suffix.size(), p.suffix.size(), p.suffix) != 0)
        return -1;
    std::string middle = name.substr(p.prefix.size(), name.size() - p.prefix.size() - p.suffix.size());
    if (middle.size() > 18 || !std::all_of(middle.begin(), middle.end(), [](char c) { return c >= '0' && c <= '9'; }))
        return -1;
    int64_t frame = std::stoll(middle);
    // The number must be written exactly as the pattern writes it: with
    // %04d, "17" and "00017" are not frame 17's names, "0017" is.
    return digits(p, frame) == middle ? frame : -1;
}

std::string camera_path_problem(const render_sequence& sequence, frame_range range) {
    const camera_path path{sequence.scene.cam, sequence.keys};
    // Without keys every frame has the one camera.
    if (sequence.keys.empty()) range.last = range.first;
    for (int64_t frame = range.first; frame <= range.last; ++frame) {
        const camera c = camera_at(path, double(frame));
        const std::string at = "frame " + std::to_string(frame) + ": ";
        if (const std::string problem = fov_problem(c.fov_deg); !problem.empty()) return at + "fov " + problem;
        if (const std::string problem = camera_problem(c); !problem.empty()) return at + "camera " + problem;
    }
    return "";
}

// Object motion: equally spaced shutter times (Embree's time steps are),
// two where no key lies inside the shutter (the path is then one line),
// else enough that a key is at most a sixteenth of the shutter from a step.
constexpr int object_motion_steps = 17;

std::vector<std::array<float, 12>> object_motion(const render_object& o, double open, double close) {
    std::vector<std::array<float, 12>> steps;
    if (o.keys.empty() || !(close > open)) return steps;
    bool inside = false;
    for (const transform_key& k : o.keys) inside = inside || (k.frame > open && k.frame < close);
    const int count = inside ? object_motion_steps : 2;
    for (int i = 0; i < count; ++i)
        steps.push_back(transform_at(o.keys, open + (close - open) * double(i) / (count - 1), o.transform));
    if (std::all_of(steps.begin(), steps.end(), [&](const auto& m) { return m == steps.front(); })) steps.clear();
    return steps;
}

shutter_motion shutter_of(const render_sequence& sequence, int64_t frame) {
    shutter_motion motion;
    const double open = double(frame) + sequence.shutter_open, close = double(frame) + sequence.shutter_close;
    if (sequence.keys.empty() || !(close > open)) return motion;
    const camera_path path{sequence.scene.cam, sequence.keys};
    auto key_at = [&](double at, double t) {
        const camera c = camera_at(path, at);
        return camera_key{t, c.position, c.look_at, c.fov_deg};
    };
    // The path is linear between keys: the camera at the shutter's ends and
    // at every key inside it is the whole of it.
    motion.camera.push_back(key_at(open, 0));
    for (const camera_key& k : sequence.keys)
        if (k.frame > open && k.frame < close) {
            const double t = (k.frame - open) / (close - open);
            if (t > motion.camera.back().frame && t < 1) motion.camera.push_back(key_at(k.frame, t));
        }
    motion.camera.push_back(key_at(close, 1));
    return motion;
}

render_scene sequence_frame(const render_sequence& sequence, int64_t frame) {
    render_scene scene = sequence.scene;
    scene.cam = camera_at(camera_path{sequence.scene.cam, sequence.keys}, double(frame));
    scene.motion = shutter_of(sequence, frame);
    const double open = double(frame) + sequence.shutter_open, close = double(frame) + sequence.shutter_close;
    for (render_object& o : scene.objects) {
        o.motion = object_motion(o, open, close);
        o.transform = transform_at(o.keys, double(frame), o.transform);
    }
    if (sequence.seed_per_frame) scene.settings.seed += uint64_t(frame);
    return scene;
}

}  // namespace sprune
