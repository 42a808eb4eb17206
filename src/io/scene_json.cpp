// JSON scenes (sprune/scene_json.h): read, and written.
//
// A scene (every key optional except objects[].file; defaults as in scene.h):
//   {
//     "camera": {"position": [x, y, z], "look_at": [x, y, z], "up": [0, 0, 1], "fov": 40},
//               or, for a sequence (sequence.h), keyframes instead of position and look_at:
//               {"keyframes": [{"frame": 1, "position": [...], "look_at": [...], "fov": 40}, ...],
//                "up": [0, 0, 1], "fov": 40 (a key's fov where it gives none)},
//               keys in strictly increasing frame, the camera linear between them;
//               with a thin lens (depth of field; scene.h's camera): "lens_radius": R (world
//               units), or "f_number": N with "focal_length": F (R = F / (2 N)), and
//               "focus_distance": D (along the view; default: the distance to look_at);
//     "shutter": [open, close]   motion blur: frame f's shutter is open from f + open to
//                        f + close, -1 <= open <= close <= 1 (default [0, 0]: none); the
//                        camera moves along its keyframes over it;
//     "frames": [A, B]   the sequence's frames, integers 0 <= A <= B (default: the integer
//                        frames within the keys' span; a scene without keys is frame 1);
//     "seed_per_frame": false   (true: frame f samples with seed + f; default: the same seed
//                                every frame, so that only the camera changes between frames);
//     "image":  {"width": 256, "height": 256, "spp": 8, "seed": 1, "background": [r, g, b]
//                (absent: none, a transparent image),
//                "compact": "auto", "packing": "auto", "prepass_divisor": 4,
//                "instancing": "auto" | "on" | "off",
//                "u_levels": 4 (instancing: u rounded up to 2^(-i / u_levels)),
//                "memory_budget": 0 (bytes, or a string such as "8G"; 0: 80% of physical memory)},
//     "sun":    {"direction": [x, y, z] (toward the sun), "color": [1, 1, 1]},
//     "sky":    {"color": [0.3, 0.3, 0.3]},
//     "objects": [{
//       "file": "plant.sprune",            relative to the scene file's folder
//       "transform": 12 or 16 numbers, or 3 or 4 rows of 4, row-major, object to world
//       "prune": true, "u": 0, "z": 0,     u or z > 0 force the fraction or the distance
//       "h": 3, "transition": 0.1, "kmax": spp * spp, "k1": 0 (estimate),
//       "area": true, "visible_area": true, "exact_area": false,
//       "contrast": "off" | "albedo" | "shaded" (default shaded),
//       "variation": {"bend": 0, "jitter": 0, "seed": 0}   (render.h's element_variation),
//       "chunks": false   (true: z per chunk of elements, for an object spanning distances),
//       "fade": "area" | "opacity"   (how the transition region fades, prune.h's fade_mode)
//       "keyframes": [{"frame": F, "transform": [...]}, ...]   instead of "transform": a
//                    path, linear between keys; over a "shutter" the object moves (motion blur)
//     }]
//   }
// Syntax errors name the line ("scene.json:14: ..."); other errors name the
// key's path ("scene.json: objects[0].transform: ...").
#include <algorithm>
#include <cfloat>
#include <charconv>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>

#include "sprune/file.h"
#include "sprune/scene_json.h"
#include "sprune/text_file.h"

namespace sprune {

namespace {

using json = nlohmann::json;

struct scene_reader {
    std::string path;
    mutable std::map<std::string, bounds3f> bounds;  // each object file's, read once
    // Keys whose value the caller replaces (read_sequence_json's overridden).
    const std::set<std::string>& overridden;

    // The file's bounds moved by the transform must stay within a float's
    // range, where the renderer works (a scale of 1e30 is fine for a plant
    // a few units tall; one that takes a corner past 3.4e38 is not). A file
    // whose header cannot be read is left to the renderer, which reports it
    // when it opens the file.
    void check_world_bounds(const render_object& o, const std::string& where) const {
        auto it = bounds.find(o.file);
        if (it == bounds.end()) {
            bounds3f file_bounds;
            try {
                file_bounds = sprune_reader(o.file).info().bounds;
            } catch (const error&) {
            }
            it = bounds.emplace(o.file, file_bounds).first;
        }
        const bounds3f& b = it->second;
        if (b.empty()) return;
        const std::array<float, 12>& m = o.transform;
        for (int corner = 0; corner < 8; ++corner) {
            const vec3f c = b.corner(corner);
            const double p[3] = {c.x, c.y, c.z};
            for (int row = 0; row < 3; ++row) {
                double v = m[size_t(4 * row + 3)];
                for (int k = 0; k < 3; ++k) v += double(m[size_t(4 * row + k)]) * p[k];
                if (!(std::fabs(v) <= FLT_MAX))
                    fail(where, "takes the object's bounds beyond a float's range (a coordinate of " +
                                    short_number(v) + ")");
            }
        }
    }

    [[noreturn]] void fail(const std::string& where, const std::string& what) const {
        throw error(path + ": " + where + ": " + what);
    }
    void only_keys(const json& j, const std::string& where, std::initializer_list<const char*> keys) const {
        if (!j.is_object()) fail(where, "expected an object");
        for (auto it = j.begin(); it != j.end(); ++it) {
            bool known = false;
            for (const char* k : keys) known = known || it.key() == k;
            if (!known) fail(where, "unknown key '" + it.key() + "'");
        }
    }
    double number(const json& j, const std::string& where) const {
        if (!j.is_number()) fail(where, "expected a number");
        return j.get<double>();
    }
    int integer(const json& j, const std::string& where) const {
        if (!j.is_number_integer() && !j.is_number_unsigned()) fail(where, "expected an integer");
        // get<int>() would wrap 4294967396 to 100.
        if (j.is_number_unsigned() ? j.get<uint64_t>() > uint64_t(INT32_MAX)
                                   : j.get<int64_t>() < INT32_MIN || j.get<int64_t>() > INT32_MAX)
            fail(where, "integer out of range");
        return j.get<int>();
    }
    uint64_t unsigned_integer(const json& j, const std::string& where) const {
        if (!j.is_number_unsigned() && !(j.is_number_integer() && j.get<int64_t>() >= 0))
            fail(where, "expected a non-negative integer");
        return j.get<uint64_t>();
    }
    // A named choice ("auto", "on", ...) read by parse, its error given the key's path.
    template <class Parse>
    auto choice(const json& j, const std::string& where, Parse parse) const {
        std::string value = text(j, where);
        try {
            return parse(value);
        } catch (const error& e) {
            fail(where, e.what());
        }
    }
    bool boolean(const json& j, const std::string& where) const {
        if (!j.is_boolean()) fail(where, "expected true or false");
        return j.get<bool>();
    }
    std::string text(const json& j, const std::string& where) const {
        if (!j.is_string()) fail(where, "expected a string");
        return j.get<std::string>();
    }
    vec3f vector3(const json& j, const std::string& where) const {
        if (!j.is_array() || j.size() != 3) fail(where, "expected an array of 3 numbers");
        const vec3f v{float(number(j[0], where)), float(number(j[1], where)), float(number(j[2], where))};
        if (!is_finite(v)) fail(where, "numbers must be within a float's range (about 3.4e38)");
        return v;
    }
    // render()'s rule for a value (spp_problem, ...), broken: names the key.
    // A value the caller overrides is never used, so its range is not held
    // against the file (its type still is).
    void check(const std::string& where, const std::string& problem) const {
        if (!problem.empty() && !overridden.contains(where)) fail(where, problem);
    }
    // Numbers flat or in rows; 3x4 or 4x4 (the last row must be 0 0 0 1).
    std::array<float, 12> transform(const json& j, const std::string& where) const {
        std::vector<double> flat;
        if (!j.is_array()) fail(where, "expected an array of 12 or 16 numbers, or of 3 or 4 rows of 4");
        for (const json& item : j) {
            if (item.is_array()) {
                if (item.size() != 4) fail(where, "each row must have 4 numbers");
                for (const json& v : item) flat.push_back(number(v, where));
            } else {
                flat.push_back(number(item, where));
            }
        }
        if (flat.size() != 12 && flat.size() != 16) fail(where, "expected 12 or 16 numbers");
        if (flat.size() == 16 && !(flat[12] == 0 && flat[13] == 0 && flat[14] == 0 && flat[15] == 1))
            fail(where, "the last row of a 4x4 transform must be 0 0 0 1 (affine only)");
        std::array<float, 12> m;
        for (int i = 0; i < 12; ++i) m[size_t(i)] = float(flat[size_t(i)]);
        check(where, transform_problem(m));
        return m;
    }

    // "kmax" is remembered as given or not: the default follows spp.
    // One keyframe; fov defaults to the camera's.
    camera_key key(const json& j, const std::string& where, double fov) const {
        only_keys(j, where, {"frame", "position", "look_at", "fov"});
        for (const char* required : {"frame", "position", "look_at"})
            if (!j.contains(required)) fail(where, std::string("missing key '") + required + "'");
        camera_key k;
        k.frame = number(j["frame"], where + ".frame");
        if (!std::isfinite(k.frame)) fail(where + ".frame", "expected a finite number");
        k.position = vector3(j["position"], where + ".position");
        k.look_at = vector3(j["look_at"], where + ".look_at");
        k.fov_deg = j.contains("fov") ? number(j["fov"], where + ".fov") : fov;
        if (!(k.fov_deg > 0 && k.fov_deg < 180)) fail(where + ".fov", "expected degrees in (0, 180)");
        return k;
    }

    render_object object(const json& j, const std::string& where, const std::filesystem::path& folder) const {
        only_keys(j, where,
                  {"file", "transform", "prune", "u", "z", "h", "transition", "kmax", "k1", "area",
                   "exact_area", "contrast", "visible_area", "use_table", "variation", "chunks", "fade", "keyframes"});
        render_object o;
        if (!j.contains("file")) fail(where, "missing key 'file'");
        std::filesystem::path file(text(j["file"], where + ".file"));
        if (file.is_relative()) file = folder / file;
        o.file = file.string();
        std::error_code ec;
        switch (std::filesystem::status(file, ec).type()) {
        case std::filesystem::file_type::regular: break;
        case std::filesystem::file_type::not_found: fail(where + ".file", "'" + o.file + "' does not exist");
        case std::filesystem::file_type::fifo: fail(where + ".file", "'" + o.file + "' is not a regular file (a FIFO)");
        case std::filesystem::file_type::socket: fail(where + ".file", "'" + o.file + "' is not a regular file (a socket)");
        case std::filesystem::file_type::directory: fail(where + ".file", "'" + o.file + "' is not a regular file (a folder)");
        case std::filesystem::file_type::character:
        case std::filesystem::file_type::block: fail(where + ".file", "'" + o.file + "' is not a regular file (a device)");
        default: fail(where + ".file", "'" + o.file + "' cannot be read (" + (ec ? ec.message() : "not a file") + ")");
        }
        if (j.contains("transform")) {
            o.transform = transform(j["transform"], where + ".transform");
            check_world_bounds(o, where + ".transform");
        }
        if (j.contains("keyframes")) {
            if (j.contains("transform")) fail(where, "give either transform or keyframes, not both");
            const json& keys = j["keyframes"];
            const std::string at = where + ".keyframes";
            if (!keys.is_array() || keys.empty()) fail(at, "expected a non-empty array of {\"frame\", \"transform\"}");
            for (size_t i = 0; i < keys.size(); ++i) {
                const std::string key_at = at + "[" + std::to_string(i) + "]";
                only_keys(keys[i], key_at, {"frame", "transform"});
                if (!keys[i].contains("frame") || !keys[i].contains("transform"))
                    fail(key_at, "expected \"frame\" and \"transform\"");
                transform_key k;
                k.frame = number(keys[i]["frame"], key_at + ".frame");
                if (!std::isfinite(k.frame)) fail(key_at + ".frame", "expected a finite number");
                if (i > 0 && !(k.frame > o.keys.back().frame))
                    fail(key_at + ".frame", "key frames must increase strictly");
                k.transform = transform(keys[i]["transform"], key_at + ".transform");
                o.transform = k.transform;
                check_world_bounds(o, key_at + ".transform");
                o.keys.push_back(k);
            }
        }
        if (j.contains("prune")) o.prune = boolean(j["prune"], where + ".prune");
        view_spec& view = o.view;
        if (j.contains("u")) view.u = number(j["u"], where + ".u");
        if (view.u != 0 && !(view.u > 0 && view.u <= 1))
            fail(where + ".u", "must be in (0, 1] (got " + short_number(view.u) + ")");
        if (j.contains("z")) view.z = number(j["z"], where + ".z");
        if (view.z < 0) fail(where + ".z", "must be > 0 (got " + short_number(view.z) + ")");
        if (j.contains("h")) o.params.h = number(j["h"], where + ".h");
        if (j.contains("transition")) o.params.transition = number(j["transition"], where + ".transition");
        if (j.contains("kmax")) {
            o.params.kmax = number(j["kmax"], where + ".kmax");
            o.kmax_given = true;
        }
        if (j.contains("k1")) o.params.k1 = number(j["k1"], where + ".k1");
        if (j.contains("area")) o.params.area = boolean(j["area"], where + ".area");
        if (j.contains("visible_area")) o.visible_area = boolean(j["visible_area"], where + ".visible_area");
        if (j.contains("use_table")) o.use_table = boolean(j["use_table"], where + ".use_table");
        if (j.contains("chunks")) o.chunks = boolean(j["chunks"], where + ".chunks");
        if (j.contains("fade")) o.fade = choice(j["fade"], where + ".fade", parse_fade_mode);
        if (j.contains("exact_area")) o.params.exact_area = boolean(j["exact_area"], where + ".exact_area");
        if (j.contains("contrast")) o.contrast = choice(j["contrast"], where + ".contrast", parse_contrast_mode);
        if (j.contains("variation")) {
            const json& v = j["variation"];
            const std::string at = where + ".variation";
            only_keys(v, at, {"bend", "jitter", "seed"});
            if (v.contains("bend")) o.variation.bend = number(v["bend"], at + ".bend");
            if (v.contains("jitter")) o.variation.jitter = number(v["jitter"], at + ".jitter");
            if (v.contains("seed")) o.variation.seed = unsigned_integer(v["seed"], at + ".seed");
            if (!(o.variation.bend >= 0 && o.variation.bend <= 10 && o.variation.jitter >= 0 &&
                  o.variation.jitter <= 10))
                fail(at, "bend and jitter must be numbers in [0, 10]");
        }
        if (view.u != 0 && view.z != 0) fail(where, "give at most one of u and z");
        try {
            validate(o.params);
        } catch (const error& e) {
            fail(where, e.what());
        }
        return o;
    }
};

// "scene.json:LINE: <nlohmann's message without its prefix>".
[[noreturn]] void syntax_error(const std::string& path, const std::string& text, const json::parse_error& e) {
    size_t end = std::min<size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    size_t line = 1 + size_t(std::count(text.begin(), text.begin() + std::ptrdiff_t(end), '\n'));
    std::string message = e.what();
    // "[json.exception.parse_error.101] parse error at line 3, column 5: syntax error ..."
    size_t colon = message.find(": ", message.find("column"));
    if (colon != std::string::npos) message = message.substr(colon + 2);
    throw error(path + ":" + std::to_string(line) + ": " + message);
}

}  // namespace

render_sequence read_sequence_json(const std::string& path, const std::set<std::string>& overridden) {
    std::string text = read_regular_file(path);
    json root;
    try {
        root = json::parse(text);
    } catch (const json::parse_error& e) {
        syntax_error(path, text, e);
    } catch (const json::exception& e) {
        // out_of_range 406, "number overflow parsing '1e999'": no position given.
        std::string message = e.what();
        size_t bracket = message.find("] ");
        throw error(path + ": " + (bracket == std::string::npos ? message : message.substr(bracket + 2)));
    }

    scene_reader r{path, {}, overridden};
    render_sequence sequence;
    render_scene& scene = sequence.scene;
    r.only_keys(root, "scene", {"camera", "image", "sun", "sky", "objects", "frames", "seed_per_frame", "shutter"});
    if (root.contains("camera")) {
        const json& c = root["camera"];
        r.only_keys(c, "camera",
                    {"position", "look_at", "up", "fov", "keyframes", "lens_radius", "f_number", "focal_length",
                     "focus_distance"});
        // The lens: a radius, or an f-number with a focal length (not both).
        if (c.contains("lens_radius") && (c.contains("f_number") || c.contains("focal_length")))
            r.fail("camera", "give either lens_radius, or f_number with focal_length, not both");
        if (c.contains("f_number") != c.contains("focal_length"))
            r.fail(c.contains("f_number") ? "camera.f_number" : "camera.focal_length",
                   "f_number and focal_length go together (the lens radius is focal_length / (2 f_number))");
        if (c.contains("lens_radius")) scene.cam.lens_radius = r.number(c["lens_radius"], "camera.lens_radius");
        if (c.contains("f_number")) {
            const double f_number = r.number(c["f_number"], "camera.f_number");
            const double focal = r.number(c["focal_length"], "camera.focal_length");
            if (!(f_number > 0 && std::isfinite(f_number))) r.fail("camera.f_number", "expected a finite number > 0");
            if (!(focal > 0 && std::isfinite(focal))) r.fail("camera.focal_length", "expected a finite number > 0");
            scene.cam.lens_radius = lens_radius_from_f_number(focal, f_number);
        }
        if (c.contains("focus_distance")) {
            scene.cam.focus_distance = r.number(c["focus_distance"], "camera.focus_distance");
            if (!(scene.cam.focus_distance > 0 && std::isfinite(scene.cam.focus_distance)))
                r.fail("camera.focus_distance", "expected a finite number > 0");
        }
        r.check("camera", lens_problem(scene.cam));
        if (c.contains("position")) scene.cam.position = r.vector3(c["position"], "camera.position");
        if (c.contains("look_at")) scene.cam.look_at = r.vector3(c["look_at"], "camera.look_at");
        if (c.contains("up")) scene.cam.up = r.vector3(c["up"], "camera.up");
        if (c.contains("fov")) scene.cam.fov_deg = r.number(c["fov"], "camera.fov");
        r.check("camera.fov", fov_problem(scene.cam.fov_deg));
        if (c.contains("keyframes")) {
            if (c.contains("position") || c.contains("look_at"))
                r.fail("camera", "give either position and look_at, or keyframes, not both");
            const json& keys = c["keyframes"];
            if (!keys.is_array() || keys.empty()) r.fail("camera.keyframes", "expected a non-empty array of keys");
            for (size_t i = 0; i < keys.size(); ++i) {
                std::string where = "camera.keyframes[" + std::to_string(i) + "]";
                sequence.keys.push_back(r.key(keys[i], where, scene.cam.fov_deg));
                if (i > 0 && !(sequence.keys[i].frame > sequence.keys[i - 1].frame))
                    r.fail(where + ".frame", "key frames must increase strictly (frame " +
                                                 short_number(sequence.keys[i].frame) + " follows frame " +
                                                 short_number(sequence.keys[i - 1].frame) + ")");
            }
        } else {
            r.check("camera", camera_problem(scene.cam));
        }
    }
    if (root.contains("frames")) {
        const json& f = root["frames"];
        const char* rule = "expected [A, B], integers with 0 <= A <= B < 1000000000";
        if (!f.is_array() || f.size() != 2) r.fail("frames", rule);
        uint64_t first = r.unsigned_integer(f[0], "frames[0]"), last = r.unsigned_integer(f[1], "frames[1]");
        r.check("frames", first > last || last >= 1000000000 ? rule : "");
        if (first <= last && last < 1000000000) sequence.frames = {int64_t(first), int64_t(last)};
        sequence.frames_given = true;
    } else if (!sequence.keys.empty()) {
        double first = std::max(0.0, std::ceil(sequence.keys.front().frame));
        double last = std::floor(sequence.keys.back().frame);
        const bool none = first > last || last >= 1e9;
        if (none && !r.overridden.contains("frames"))
            r.fail("camera.keyframes", "no frame from 0 to 999999999 within the keys' span: give \"frames\"");
        if (!none) sequence.frames = {int64_t(first), int64_t(last)};
    }
    if (root.contains("seed_per_frame")) sequence.seed_per_frame = r.boolean(root["seed_per_frame"], "seed_per_frame");
    if (root.contains("shutter")) {
        const json& sh = root["shutter"];
        const char* rule = "expected [open, close], frames from the frame with -1 <= open <= close <= 1";
        if (!sh.is_array() || sh.size() != 2) r.fail("shutter", rule);
        const double open = r.number(sh[0], "shutter[0]"), close = r.number(sh[1], "shutter[1]");
        if (!(open >= -1 && open <= close && close <= 1)) r.fail("shutter", rule);
        sequence.shutter_open = open, sequence.shutter_close = close;
    }
    if (root.contains("image")) {
        const json& im = root["image"];
        r.only_keys(im, "image",
                    {"width", "height", "spp", "seed", "background", "compact", "packing", "prepass_divisor", "memory_budget",
                     "instancing", "u_levels"});
        if (im.contains("width")) scene.cam.width = r.integer(im["width"], "image.width");
        r.check("image.width", image_side_problem(scene.cam.width));
        if (im.contains("height")) scene.cam.height = r.integer(im["height"], "image.height");
        r.check("image.height", image_side_problem(scene.cam.height));
        if (im.contains("spp")) scene.settings.spp = r.integer(im["spp"], "image.spp");
        r.check("image.spp", spp_problem(scene.settings.spp));
        if (im.contains("seed")) scene.settings.seed = r.unsigned_integer(im["seed"], "image.seed");
        if (im.contains("instancing"))
            scene.settings.instancing = r.choice(im["instancing"], "image.instancing", parse_instancing_mode);
        if (im.contains("u_levels")) scene.settings.u_levels = r.integer(im["u_levels"], "image.u_levels");
        r.check("image.u_levels", u_levels_problem(scene.settings.u_levels));
        if (im.contains("background")) scene.settings.background = r.vector3(im["background"], "image.background");
        if (im.contains("compact")) scene.settings.compact = r.choice(im["compact"], "image.compact", parse_compact_mode);
        if (im.contains("packing"))
            scene.settings.packing = r.choice(im["packing"], "image.packing", parse_packing_mode);
        if (im.contains("memory_budget")) {
            const json& budget = im["memory_budget"];
            if (budget.is_number_unsigned()) {
                scene.settings.memory_budget = budget.get<uint64_t>();
            } else if (budget.is_number()) {
                double bytes = budget.get<double>();
                const bool valid = bytes >= 0 && bytes < 9e18;
                r.check("image.memory_budget", valid ? "" : "expected a number of bytes >= 0");
                if (valid) scene.settings.memory_budget = uint64_t(bytes);
            } else if (budget.is_string()) {
                try {
                    scene.settings.memory_budget = parse_byte_size(budget.get<std::string>());
                } catch (const error& e) {
                    r.check("image.memory_budget", e.what());
                }
            } else {
                r.fail("image.memory_budget", "expected a number of bytes or a size such as \"8G\"");
            }
        }
        if (im.contains("prepass_divisor"))
            scene.settings.prepass_divisor = r.integer(im["prepass_divisor"], "image.prepass_divisor");
        r.check("image.prepass_divisor", prepass_divisor_problem(scene.settings.prepass_divisor));
    }
    if (root.contains("sun")) {
        const json& s = root["sun"];
        r.only_keys(s, "sun", {"direction", "color"});
        if (s.contains("direction")) scene.sun.direction = r.vector3(s["direction"], "sun.direction");
        if (!(length(scene.sun.direction) > 0)) r.check("sun.direction", "must not be zero");
        if (s.contains("color")) scene.sun.color = r.vector3(s["color"], "sun.color");
    }
    if (root.contains("sky")) {
        const json& s = root["sky"];
        r.only_keys(s, "sky", {"color"});
        if (s.contains("color")) scene.sky = r.vector3(s["color"], "sky.color");
    }
    if (!root.contains("objects") || !root["objects"].is_array() || root["objects"].empty())
        r.fail("objects", "expected a non-empty array of objects");
    std::filesystem::path folder = std::filesystem::path(path).parent_path();
    const json& objects = root["objects"];
    for (size_t i = 0; i < objects.size(); ++i)
        scene.objects.push_back(r.object(objects[i], "objects[" + std::to_string(i) + "]", folder));
    // Without camera keys or "frames", the objects' keys span the frames.
    if (!root.contains("frames") && sequence.keys.empty()) {
        double first = INFINITY, last = -INFINITY;
        for (const render_object& o : scene.objects)
            if (!o.keys.empty()) first = std::min(first, o.keys.front().frame), last = std::max(last, o.keys.back().frame);
        if (first <= last) {
            first = std::max(0.0, std::ceil(first)), last = std::floor(last);
            if (first > last || last >= 1e9)
                r.fail("objects", "no frame from 0 to 999999999 within the objects' keys' span: give \"frames\"");
            sequence.frames = {int64_t(first), int64_t(last)};
        }
    }
    // A reader of one image (read_scene_json) gets the sequence's first frame.
    scene.cam = camera_at(camera_path{scene.cam, sequence.keys}, double(sequence.frames.first));
    for (render_object& o : scene.objects) o.transform = transform_at(o.keys, double(sequence.frames.first), o.transform);
    return sequence;
}

render_scene read_scene_json(const std::string& path, const std::set<std::string>& overridden) {
    return read_sequence_json(path, overridden).scene;
}

namespace {

// Numbers that read back as they were: a float as the shortest decimal
// that gives it back ("0.55", not 0.550000011920929), held as the double
// nearest that decimal, which the JSON writer prints as briefly.
struct scene_writer {
    const std::string& path;

    json number(double v, const char* key) const {
        if (!std::isfinite(v))
            throw error(path + ": cannot write " + key + " = " + short_number(v) + " (JSON numbers are finite)");
        return json(v);
    }
    json number(float v, const char* key) const {
        number(double(v), key);
        char text[32];
        const char* end = std::to_chars(text, text + sizeof text, v).ptr;
        double shortest = 0;
        std::from_chars(text, end, shortest);
        return json(float(shortest) == v ? shortest : double(v));
    }
    json vector3(vec3f v, const char* key) const {
        return json::array({number(v.x, key), number(v.y, key), number(v.z, key)});
    }
    // As read_scene_json reads it back: relative to the scene's folder where
    // it lies in it, else absolute.
    std::string file_name(const std::string& file) const {
        const std::filesystem::path folder = std::filesystem::path(path).parent_path(), name(file);
        if (folder.empty()) return file;
        const std::filesystem::path inside = name.lexically_relative(folder);
        if (!inside.empty() && *inside.begin() != ".." && inside != ".") return inside.string();
        return name.is_absolute() ? file : std::filesystem::absolute(name).lexically_normal().string();
    }

    json object(const render_object& o) const {
        const render_object d;  // a key is written where o differs from these
        json j;
        j["file"] = file_name(o.file);
        if (o.transform != d.transform) {
            json m = json::array();
            for (float v : o.transform) m.push_back(number(v, "transform"));
            j["transform"] = std::move(m);
        }
        if (o.prune != d.prune) j["prune"] = o.prune;
        if (o.view.u != d.view.u) j["u"] = number(o.view.u, "u");
        if (o.view.z != d.view.z) j["z"] = number(o.view.z, "z");
        if (o.params.h != d.params.h) j["h"] = number(o.params.h, "h");
        if (o.params.transition != d.params.transition) j["transition"] = number(o.params.transition, "transition");
        if (o.kmax_given) j["kmax"] = number(o.params.kmax, "kmax");
        if (o.params.k1 != d.params.k1) j["k1"] = number(o.params.k1, "k1");
        if (o.params.area != d.params.area) j["area"] = o.params.area;
        if (o.params.exact_area != d.params.exact_area) j["exact_area"] = o.params.exact_area;
        if (o.contrast != d.contrast) j["contrast"] = to_string(o.contrast);
        if (o.visible_area != d.visible_area) j["visible_area"] = o.visible_area;
        if (o.use_table != d.use_table) j["use_table"] = o.use_table;
        if (o.chunks != d.chunks) j["chunks"] = o.chunks;
        if (o.fade != d.fade) j["fade"] = to_string(o.fade);
        const element_variation& v = o.variation;
        if (v.bend != d.variation.bend || v.jitter != d.variation.jitter || v.seed != d.variation.seed)
            j["variation"] = {{"bend", number(v.bend, "variation.bend")},
                              {"jitter", number(v.jitter, "variation.jitter")},
                              {"seed", v.seed}};
        return j;
    }
};

}  // namespace

void write_scene_json(const std::string& path, const render_scene& scene) {
    if (scene.objects.empty()) throw error(path + ": a scene needs at least one object");
    const scene_writer w{path};
    const camera& c = scene.cam;
    const render_settings& s = scene.settings;
    const render_settings d;
    json root;
    root["camera"] = {{"position", w.vector3(c.position, "camera.position")},
                      {"look_at", w.vector3(c.look_at, "camera.look_at")},
                      {"up", w.vector3(c.up, "camera.up")},
                      {"fov", w.number(c.fov_deg, "camera.fov")}};
    if (c.lens_radius != 0) root["camera"]["lens_radius"] = w.number(c.lens_radius, "camera.lens_radius");
    if (c.focus_distance != 0) root["camera"]["focus_distance"] = w.number(c.focus_distance, "camera.focus_distance");
    json image = {{"width", c.width}, {"height", c.height}, {"spp", s.spp}, {"seed", s.seed}};
    if (s.background) image["background"] = w.vector3(*s.background, "image.background");
    if (s.compact != d.compact) image["compact"] = to_string(s.compact);
    if (s.packing != d.packing) image["packing"] = to_string(s.packing);
    if (s.prepass_divisor != d.prepass_divisor) image["prepass_divisor"] = s.prepass_divisor;
    if (s.memory_budget != d.memory_budget) image["memory_budget"] = s.memory_budget;
    if (s.instancing != d.instancing) image["instancing"] = to_string(s.instancing);
    if (s.u_levels != d.u_levels) image["u_levels"] = s.u_levels;
    root["image"] = std::move(image);
    root["sun"] = {{"direction", w.vector3(scene.sun.direction, "sun.direction")},
                   {"color", w.vector3(scene.sun.color, "sun.color")}};
    root["sky"] = {{"color", w.vector3(scene.sky, "sky.color")}};
    json objects = json::array();
    for (const render_object& o : scene.objects) objects.push_back(w.object(o));
    root["objects"] = std::move(objects);
    write_text_file(path, root.dump(1) + "\n");
}

}  // namespace sprune
