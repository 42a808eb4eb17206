// The renderer: objects pruned for the view, put into Embree, and shot with
// m x m stratified jittered samples per pixel under a sun and a sky. Here:
// render() (the memory budget, the calibration pre-passes and the image
// pass), the scene's validation and the modes' names. A pass is planned in
// pass_layout.cpp, built in build_pass.cpp and shot in render_pass.cpp; the
// calibration's math is in calibration.cpp.
#include <sys/resource.h>
#include <unistd.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "calibration.h"
#include "curves.h"
#include "render_detail.h"
#include "render_pass.h"
#include "sprune/file.h"
#include "sprune/render/progress.h"
#include "sprune/render/render.h"

namespace sprune {

uint64_t peak_rss_bytes() {
    rusage usage{};
    if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
    return uint64_t(usage.ru_maxrss) * 1024;  // Linux reports kilobytes
}

namespace {

using namespace render_detail;
using render_detail::embree_device;
using clock_type = std::chrono::steady_clock;

}  // namespace

namespace render_detail {

// Shaded contrast for a lone object, about the image's own local mean hit
// colour. A pixel of coverage a (hits h of N samples) holds (sum of hit
// colours + (N - h) background) / N. Pruning adds noise that is independent
// from pixel to pixel (each pixel averages its own, fewer, elements), while
// the object's shading (lit and shadowed sides) is smooth over pixels: so
// each hit colour c is pulled toward m, the mean hit colour of the pixels
// within contrast_radius (coverage-weighted), as m + alpha (c - m), which
// turns the pixel into
//   alpha P + (1 - alpha) (a m + (1 - a) background),
// exactly what the per-hit correction gives with that mean, and needs no
// estimate of it. The window's mean of 25 pixels carries 1/25 of a pixel's
// noise; structure wider than it is kept (contrast_radius, render_detail.h).

pixel_rect tile_shot(const pixel_rect& tile, int width, int height, int halo) {
    pixel_rect shot{0, 0, width, height};
    if (tile.empty()) return shot;
    shot.x = std::max(0, tile.x - halo), shot.y = std::max(0, tile.y - halo);
    shot.width = std::min(width, tile.x + tile.width + halo) - shot.x;
    shot.height = std::min(height, tile.y + tile.height + halo) - shot.y;
    return shot;
}

void crop_to_tile(image& img, const pixel_rect& shot, const pixel_rect& tile) {
    if (tile.empty() || shot == tile) return;
    image out(tile.width, tile.height);
    out.opaque = img.opaque;
    for (int y = 0; y < out.height; ++y)
        std::copy(img.pixel(tile.x - shot.x, tile.y - shot.y + y),
                  img.pixel(tile.x - shot.x, tile.y - shot.y + y) + 4 * size_t(out.width), out.pixel(0, y));
    img = std::move(out);
}

void contrast_about_local_mean(image& img, double alpha, vec3f background) {
    contrast_about_local_mean(img, std::span<const float>{}, background, alpha);
}

void contrast_about_local_mean(image& img, std::span<const float> alpha_of_pixel, vec3f background, double alpha) {
    // Only the pixels the object covers change, and their windows reach
    // contrast_radius further: the work is over that rectangle, not the frame
    // (a far object covers a few pixels of it).
    int x0 = img.width, y0 = img.height, x1 = -1, y1 = -1;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x)
            if (img.pixel(x, y)[3] > 0) x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    if (x1 < 0) return;
    x0 = std::max(0, x0 - contrast_radius), y0 = std::max(0, y0 - contrast_radius);
    x1 = std::min(img.width - 1, x1 + contrast_radius), y1 = std::min(img.height - 1, y1 + contrast_radius);
    const int w = x1 - x0 + 1, h = y1 - y0 + 1;
    const size_t n = size_t(w) * size_t(h);
    auto rgba = [&](size_t p) { return img.pixel(x0 + int(p % size_t(w)), y0 + int(p / size_t(w))); };
    // Per pixel: hit colour sums (r, g, b) and coverage; then box sums of them.
    std::vector<double> hit(4 * n), row(4 * n), box(4 * n);
    const double bg[3] = {background.x, background.y, background.z};
    for (size_t p = 0; p < n; ++p) {
        const float* v = rgba(p);
        const double a = v[3];
        for (int c = 0; c < 3; ++c) hit[4 * p + size_t(c)] = v[c] - (1 - a) * bg[c];
        hit[4 * p + 3] = a;
    }
    // Box sums of radius contrast_radius, along x (step 1) then along y (step
    // w). Clipped to the rectangle, which holds every pixel a covered pixel's
    // box reaches inside the frame: the same sums as over the whole frame.
    auto box_pass = [&](const std::vector<double>& from, std::vector<double>& to, bool along_x) {
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const int at = along_x ? x : y, size = along_x ? w : h;
                const ptrdiff_t step = along_x ? 1 : w, here = ptrdiff_t(y) * w + x;
                for (int c = 0; c < 4; ++c) {
                    double sum = 0;
                    for (int d = std::max(0, at - contrast_radius); d <= std::min(size - 1, at + contrast_radius); ++d)
                        sum += from[size_t(4 * (here + (d - at) * step) + c)];
                    to[size_t(4 * here + c)] = sum;
                }
            }
    };
    box_pass(hit, row, true);
    box_pass(row, box, false);
    for (size_t p = 0; p < n; ++p) {
        float* v = rgba(p);
        const double a = v[3], covered = box[4 * p + 3];
        if (!(a > 0 && covered > 0)) continue;
        if (!alpha_of_pixel.empty())
            alpha = alpha_of_pixel[size_t(y0 + int(p / size_t(w))) * size_t(img.width) + size_t(x0 + int(p % size_t(w)))];
        for (int c = 0; c < 3; ++c) {
            const double mean = box[4 * p + size_t(c)] / covered;
            v[c] = float(alpha * v[c] + (1 - alpha) * (a * mean + (1 - a) * bg[c]));
        }
    }
}

}  // namespace render_detail

namespace {

using namespace render_detail;

constexpr int min_prepass_spp = 4;

// The fewest covered pixels the sparse pre-passes may see before every
// pre-pass is shot whole (a 2,000-leaf plant at 96 x 96 left them about
// 140, and its measured corrections several percent off).
constexpr double min_sparse_covered = 4096;

double seconds_since(clock_type::time_point start) {
    return std::chrono::duration<double>(clock_type::now() - start).count();
}

// Throws "NAME PROBLEM" where there is a problem.
void check(const std::string& name, const std::string& problem) {
    if (!problem.empty()) throw error(name + " " + problem);
}

void validate(const render_scene& scene) {
    const camera& c = scene.cam;
    const render_settings& s = scene.settings;
    check("spp", spp_problem(s.spp));
    check("width", image_side_problem(c.width));
    check("height", image_side_problem(c.height));
    check("fov", fov_problem(c.fov_deg));
    check("camera", camera_problem(c));
    check("camera", lens_problem(c));
    if (scene.motion.any()) {
        const camera_path path{c, scene.motion.camera};
        for (double t : {0.0, 0.5, 1.0}) {
            const camera at = camera_at(path, t);  // throws for keys out of order
            check("camera over the shutter", camera_problem(at));
            check("camera over the shutter: fov", fov_problem(at.fov_deg));
        }
    }
    if (!is_finite(scene.sun.direction) || !(length(scene.sun.direction) > 0))
        throw error("sun direction must be finite and not zero");
    if (!is_finite(scene.sun.color) || !is_finite(scene.sky) ||
        (s.background && !is_finite(*s.background)))
        throw error("sun, sky and background colours must be finite");
    check("prepass divisor", prepass_divisor_problem(s.prepass_divisor));
    if (s.threads < 0) throw error("threads must be >= 0");
    check("u levels", u_levels_problem(s.u_levels));
    const pixel_rect& t = s.tile;
    if (!t.empty() && (t.x < 0 || t.y < 0 || t.x + int64_t(t.width) > c.width || t.y + int64_t(t.height) > c.height))
        throw error("tile " + std::to_string(t.width) + "x" + std::to_string(t.height) + " at " + std::to_string(t.x) +
                    "," + std::to_string(t.y) + " is not inside the " + std::to_string(c.width) + "x" +
                    std::to_string(c.height) + " frame");
    for (const render_object& o : scene.objects) {
        const view_spec& v = o.view;
        if (v.u != 0 && !(v.u > 0 && v.u <= 1)) throw error(o.file + ": u must be in (0, 1]");
        if (v.z != 0 && !(v.z > 0 && std::isfinite(v.z))) throw error(o.file + ": z must be > 0");
        if (v.u != 0 && v.z != 0) throw error(o.file + ": give at most one of u and z");
        if ((v.u != 0 || v.z != 0) && v.distance != 0)
            throw error(o.file + ": a forced u or z takes no distance (the camera gives the distance)");
        if (!(o.alpha >= 0 && o.alpha <= 1)) throw error(o.file + ": alpha must be in (0, 1], or 0 for the formula");
        if (!(o.area_factor > 0 && std::isfinite(o.area_factor)))
            throw error(o.file + ": area factor must be a finite number > 0");
        check(o.file + ": transform", transform_problem(o.transform));
        if (!(o.variation.bend >= 0 && o.variation.bend <= 10 && o.variation.jitter >= 0 && o.variation.jitter <= 10))
            throw error(o.file + ": variation bend and jitter must be in [0, 10]");
        if (o.chunks && o.variation.any()) throw error(o.file + ": a chunked object cannot be varied");
        if (o.chunks && o.fade == fade_mode::opacity) throw error(o.file + ": a chunked object fades by area only");
        if (o.motion.size() == 1) throw error(o.file + ": motion needs two or more transforms over the shutter");
        if (o.chunks && !o.motion.empty()) throw error(o.file + ": a chunked object cannot move over the shutter");
        for (const auto& m : o.motion) check(o.file + ": motion transform", transform_problem(m));
    }
}

// The objects that take the table's corrections and fade by opacity in
// this view: render() carries the corrections over from the area fade.
// Not instances (a prototype is shared by u level: they keep the table's
// corrections as they are), and not in a scene whose other objects the
// `measured` pre-passes correct (their passes would be rebuilt under them).
std::vector<size_t> fading_under_table(const render_scene& scene) {
    std::vector<size_t> out;
    if (std::any_of(scene.objects.begin(), scene.objects.end(), needs_calibration)) return out;
    header_cache headers;
    const std::vector<bool> instanced = instanced_objects(scene);
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const render_object& o = scene.objects[i];
        if (o.table_in_use && o.fade == fade_mode::opacity && !instanced[i] &&
            fades_by_opacity(plan_object(o, scene, headers.get(o.file), pass_kind::image).plan, o.fade))
            out.push_back(i);
    }
    return out;
}

}  // namespace

render_result render(const render_scene& input) {
    validate(input);
    // Objects whose file has a calibration table take their corrections from it.
    if (scene_has_strands(input)) return render_strands(resolve_tables(input));
    const render_scene scene = resolve_tables(input);
    render_result result;
    render_stats& st = result.stats;
    const render_settings& s = scene.settings;

    // The memory budget, checked for every pass before anything is built:
    // the pre-pass's unpruned geometry is usually the largest.
    const bool calibrated = std::any_of(scene.objects.begin(), scene.objects.end(), needs_calibration);
    if (calibrated && !s.tile.empty()) {
        // The pre-passes measure the whole frame: a tile alone cannot.
        const auto o = std::find_if(scene.objects.begin(), scene.objects.end(), needs_calibration);
        throw error(o->file + ": a tile cannot measure the calibration pre-passes over the whole frame: give the "
                    "file a calibration table (sprune calibrate), or render the frame whole");
    }
    // The objects whose corrections the opacity fade takes from the area fade (below).
    const std::vector<size_t> matched = fading_under_table(scene);
    if (!matched.empty() && !s.tile.empty() && scene.objects.size() > 1) {
        // A tile's pass holds only what it can see: the other objects' share
        // of the frame, and their shadows, would differ from tile to tile.
        throw error(scene.objects[matched[0]].file + ": a tile of a scene of several objects cannot measure the opacity "
                    "fade's corrections over the whole frame: render the frame whole, or fade by area");
    }
    const uint64_t budget = s.memory_budget > 0 ? s.memory_budget : default_memory_budget();
    {
        header_cache headers;
        memory_estimate image_estimate = estimate_pass(scene, pass_kind::image, headers);
        if (calibrated) {
            memory_estimate prepass_estimate = estimate_pass(scene, pass_kind::prepass, headers);
            check_budget(prepass_estimate, budget, true);
            st.estimated_prepass_bytes = prepass_estimate.total();
        }
        check_budget(image_estimate, budget, false);
        st.estimated_bytes = std::max(image_estimate.total(), st.estimated_prepass_bytes);
        st.memory_budget = budget;
    }
    FILE* progress_out = progress_stream(s.progress);
    const bool visible = std::any_of(scene.objects.begin(), scene.objects.end(), [](const render_object& o) {
        return needs_calibration(o) && o.visible_area && o.params.area;
    });
    int prepass_count = calibrated ? (visible ? 3 : 2) : 0;  // one more where the area factor takes a second step
    if (!matched.empty()) prepass_count += 2;  // the opacity fade against the area fade (below)
    int prepasses_done = 0;
    auto record_memory = [&st](const built_pass& pass) {
        st.vertex_bytes = std::max(st.vertex_bytes, pass.vertex_bytes);
        st.mapped_bytes = std::max(st.mapped_bytes, pass.mapped_bytes);
    };

    embree_device device;
    tbb::task_arena arena(s.threads > 0 ? s.threads : tbb::task_arena::automatic);

    // Calibration (visible area, shaded contrast) by sparse pre-passes over
    // pairs of adjacent pixels, one every prepass_divisor pixels of the full
    // frame (all pixels when it is 1), so that each pixel's
    // footprint, and with it the number of elements it sees, is the image's:
    //  1. the calibrated objects unpruned: coverage C_u and Y per pixel, and
    //     per type the mean shaded colour of hits m_u (the target);
    //  2. pruned with 1/u area scaling: coverage C_p per pixel. Visible area:
    //     if pruned elements overlapped like independent ones, a pixel's
    //     coverage with a further area factor f would be 1 - (1 - C_p)^f
    //     (Poisson); f solves sum(1 - (1 - C_p)^f) = sum(C_u), and the pruned
    //     geometry is rebuilt with it;
    //  3. pruned again (with f), uncorrected: per type the mean shaded colour
    //     m_p, and the pixel noise V_p of the hit colour's luminance over the
    //     pixels the unpruned object covers (V_u likewise from pass 1; see
    //     pixel_noise below); where its coverage misses sum(C_u) by more than
    //     1%, f takes one secant step (log coverage against log f through
    //     passes 2 and 3) and this pass is built and shot again with it.
    // Shaded contrast then maps each hit's colour c to
    //     c' = m_u + alpha (c - m_p),  alpha^2 = V_u / V_p (capped at 1):
    // the pruned object gets the unpruned mean and pixel contrast, measured
    // rather than modelled (equation 16 with measured variances).
    // The pre-passes see the whole frame: with several calibrated objects, they
    // share one factor and one alpha (a per-object split is not done).
    struct calibration {
        image img;                       // the sparse pass
        std::vector<std::vector<vec3f>> mean;  // [object][type]
        std::vector<std::vector<uint8_t>> known;
    };
    // The pre-passes shoot at least 4 x 4 samples a pixel, whatever the image's:
    // the visible-area solve needs fractional coverage per pixel (at one sample
    // a pixel is covered or not, and no factor moves it).
    render_scene prepass_scene = scene;
    prepass_scene.settings.spp = std::max(scene.settings.spp, min_prepass_spp);
    // Sparse pairs need room: a frame under two strides is shot whole; so is
    // one where the objects cover too few of the sparse pixels (see below).
    int prepass_stride = s.prepass_divisor;
    if (scene.cam.width < 2 * prepass_stride || scene.cam.height < 2 * prepass_stride) prepass_stride = 1;
    auto calibrate = [&](built_pass& pass, bool blend = false, const render_scene* shot = nullptr) {
        const render_scene& of = shot ? *shot : prepass_scene;
        const int stride = shot ? 1 : prepass_stride;
        int w = stride == 1 ? scene.cam.width : 2 * std::max(1, scene.cam.width / stride);
        int h = stride == 1 ? scene.cam.height : std::max(1, scene.cam.height / stride);
        pass_sums sums;
        sums.resize(pass.objects);
        pass_input in{&of, pass.rtc->get(), &pass.objects, w, h, true, false, pass.shadow_epsilon, stride};
        in.blend = blend;
        ++prepasses_done;
        progress_bar bar(progress_out,
                         "calibrating (pre-pass " + std::to_string(prepasses_done) + " of " +
                             std::to_string(prepass_count) + ")",
                         uint64_t(h));
        if (progress_out) in.progress = &bar;
        calibration c;
        arena.execute([&] { c.img = render_pass(in, sums); });
        bar.finish();
        device.check("rendering a pre-pass");
        c.mean.resize(pass.objects.size());
        c.known.resize(pass.objects.size());
        for (size_t o = 0; o < pass.objects.size(); ++o) {
            size_t types = sums.shaded[o].size() / 4;
            c.mean[o].assign(types, vec3f{});
            c.known[o].assign(types, 0);
            for (size_t t = 0; t < types; ++t) {
                const double* acc = &sums.shaded[o][4 * t];
                if (acc[3] <= 0) continue;
                c.mean[o][t] = {float(acc[0] / acc[3]), float(acc[1] / acc[3]), float(acc[2] / acc[3])};
                c.known[o][t] = 1;
            }
        }
        return c;
    };
    // Full pre-pass images: every neighbour pair (calibration.h's pixel_noise).
    const vec3f miss = s.background.value_or(vec3f{0, 0, 0});
    const double background_y = luminance(miss);
    auto dense = [&] { return prepass_stride == 1; };
    // The image pass of a scene built into pass, its time and memory counted.
    auto build = [&](const render_scene& of, built_pass& pass) {
        const auto started = clock_type::now();
        arena.execute([&] { pass = build_pass(of, device, pass_kind::image); });
        st.build_seconds += seconds_since(started);
        record_memory(pass);
    };
    // The same, and a pre-pass shot over it.
    auto build_and_measure = [&](const render_scene& of, built_pass& pass) {
        build(of, pass);
        auto started = clock_type::now();
        calibration c = calibrate(pass);
        st.prepass_seconds += seconds_since(started);
        return c;
    };
    render_scene adjusted = scene;
    calibration reference, first;
    double area_factor = 1;
    std::vector<bool> scaled(scene.objects.size(), false);  // the objects the area factor enlarges
    std::array<double, 2> first_guess{0, 0};                 // the model's factor and its coverage, if stepped
    if (calibrated) {
        auto start = clock_type::now();
        {
            built_pass pre;
            arena.execute([&] { pre = build_pass(scene, device, pass_kind::prepass); });
            st.build_seconds += seconds_since(start);
            record_memory(pre);
            start = clock_type::now();
            reference = calibrate(pre);
            // A small object (a far plant, a small frame) leaves the sparse
            // pairs a few hundred covered pixels: its coverage and mean colour
            // are then a few percent off, and so are the corrections made
            // from them. Under min_sparse_covered, every pre-pass is shot
            // whole: a pass traces only the pixels its scene's bounds project
            // to, so for a small object that costs little.
            const double covered_pixels = coverage_of(reference.img) * double(reference.img.width) * reference.img.height;
            if (!dense() && covered_pixels < min_sparse_covered) {
                prepass_stride = 1;
                ++prepass_count;
                reference = calibrate(pre);
            }
            st.prepass_stride = prepass_stride;
            st.prepass_seconds += seconds_since(start);
        }  // the unpruned geometry is released before the pruned is loaded
        if (visible) {
            built_pass trial;
            first = build_and_measure(scene, trial);
            area_factor = solve_area_factor(reference.img, first.img, prepass_scene.settings.spp * prepass_scene.settings.spp);
            for (size_t o = 0; o < adjusted.objects.size(); ++o) {
                render_object& spec = adjusted.objects[o];
                // An object the view does not prune (u = 1) keeps its geometry.
                if (needs_calibration(spec) && spec.visible_area && spec.params.area &&
                    trial.objects[o].plan.region.u < 1) {
                    spec.area_factor *= area_factor;
                    scaled[o] = true;
                }
            }
        }
    }

    // The opacity fade under a calibration table. The table measured the
    // area fade, whose fading elements shrink about their pivots; the
    // opacity fade keeps them whole and blends them, and they overlap and
    // shadow their neighbours otherwise: at u = 0.1 on the built-in plant the
    // same area factor covers about a tenth more, and the pruned hits are
    // darker rather than brighter. The difference between the two fades is
    // measured here on pruned geometry alone, no unpruned object built, by
    // pre-passes (colours as the image pass has them before the table's
    // shift and its image-space alpha): the objects faded by area
    // with the table's area factor (pre-pass A: the coverage, per type the
    // mean shaded colour m_A, the pixel noise), then faded by opacity and
    // blended as in the image (pre-pass O). The opacity-faded objects take a
    // further area factor that gives them A's coverage (the coverage model's
    // step, then a secant step where that is still more than 1% off), the
    // mean m_A + (m_u - m_p) (A's, moved by the table's shift) as the target
    // of their hits, and, alone in the scene, in place of the table's alpha
    // the one that brings their pixel noise to A's at the table's alpha
    // (blended, they are less noisy than faded by area). Only one
    // pass is built at a time, so the Embree peak is one pass's. These
    // pre-passes shoot every pixel, at the pre-passes' fewest samples (4 x 4):
    // a sparse pass's pixel pairs (one pair in 8 pixels), though the same both
    // ways, put the 20,000-leaf plant's opacity-faded image 1-2% off the
    // area-faded one at 320 x 320 (the two fades differ unevenly over the
    // object), where every pixel at 4 x 4 samples puts it within 0.1%.
    render_scene fade_scene = prepass_scene;
    fade_scene.settings.spp = min_prepass_spp;
    calibration by_area;
    auto measure = [&](built_pass& pass, bool blend) {
        const auto started = clock_type::now();
        calibration c = calibrate(pass, blend, &fade_scene);
        st.prepass_seconds += seconds_since(started);
        return c;
    };
    if (!matched.empty()) {
        render_scene area_scene = adjusted;
        for (size_t o : matched) area_scene.objects[o].fade = fade_mode::area;
        built_pass pass;
        build(area_scene, pass);
        by_area = measure(pass, false);
        if (st.prepass_stride == 0) st.prepass_stride = 1;
    }

    built_pass main_pass;
    build(adjusted, main_pass);
    auto start = clock_type::now();
    if (calibrated) {
        start = clock_type::now();
        calibration pruned = calibrate(main_pass);
        st.prepass_seconds += seconds_since(start);
        // The overlap model's factor is a first guess, and small objects (few
        // pixels, a few large survivors each) miss by several percent: where
        // the pruned coverage with it is more than 1% off the unpruned one, a
        // secant step in log-log through the two pruned pre-passes (f = 1 and
        // the guess), one more build and pre-pass.
        const double target = coverage_of(reference.img), at_one = coverage_of(first.img),
                     at_guess = coverage_of(pruned.img);
        const bool any_scaled = std::find(scaled.begin(), scaled.end(), true) != scaled.end();
        if (any_scaled && area_factor != 1 && target > 0 && at_one > 0 && at_guess > 0 &&
            std::fabs(at_guess / target - 1) > 0.01) {
            const double step = secant_step(target, at_one, at_guess, area_factor, 4);
            if (step != 1) {
                first_guess = {area_factor, at_guess};
                area_factor *= step;
                for (size_t o = 0; o < adjusted.objects.size(); ++o)
                    if (scaled[o]) adjusted.objects[o].area_factor *= step;
                ++prepass_count;
                main_pass = built_pass{};  // the first guess's geometry released before the next is built
                pruned = build_and_measure(adjusted, main_pass);
            }
        }
        // alpha in [0, 1] that brings the pruned image's pixel noise to the
        // unpruned one's (the closest, where coverage noise alone exceeds it).
        noise_curve ref_noise = pixel_noise(reference.img, reference.img, background_y, dense());
        noise_curve now = pixel_noise(reference.img, pruned.img, background_y, dense());
        double v_ref = ref_noise.at(1), v_now = now.at(1);
        bool measured = ref_noise.pairs > 0 && now.pairs > 0;
        double alpha = measured ? solve_alpha(now, v_ref) : 1;
        for (size_t o = 0; o < main_pass.objects.size(); ++o) {
            loaded_object& obj = main_pass.objects[o];
            if (!needs_calibration(scene.objects[o]) || obj.plan.region.u >= 1) {
                if (obj.contrast == contrast_mode::shaded) obj.contrast = contrast_mode::off;  // unpruned
                continue;
            }
            obj.stats.calibration = "measured";
            obj.stats.area_factor = obj.plan.area ? adjusted.objects[o].area_factor : 1;
            double by_inverse_u = first.img.rgba.empty() ? coverage_of(pruned.img) : coverage_of(first.img);
            obj.stats.prepass_coverage = {coverage_of(reference.img), by_inverse_u, coverage_of(pruned.img)};
            obj.stats.prepass_variance = {v_ref, v_now};
            if (scaled[o]) obj.stats.area_first_guess = first_guess;
            if (obj.contrast != contrast_mode::shaded) continue;
            obj.mean_shaded = reference.mean[o];
            obj.mean_pruned = pruned.mean[o];
            obj.mean_known.assign(obj.mean_shaded.size(), 0);
            for (size_t t = 0; t < obj.mean_known.size() && t < pruned.known[o].size(); ++t)
                obj.mean_known[t] = reference.known[o][t] && pruned.known[o][t];
            obj.stats.mean_shaded = obj.mean_shaded;
            obj.stats.mean_pruned = obj.mean_pruned;
            // Too small on screen to measure (no fully covered neighbours): equation 17's alpha.
            double a = measured ? alpha : obj.stats.alpha;
            obj.shade_alpha = float(a);
            obj.stats.alpha = a;
        }
    }

    if (!matched.empty()) {
        calibration blended = measure(main_pass, true);
        const double target = coverage_of(by_area.img), before = coverage_of(blended.img);
        const bool any_area = std::any_of(matched.begin(), matched.end(), [&](size_t o) {
            return adjusted.objects[o].visible_area && adjusted.objects[o].params.area;
        });
        // Coverage against the further factor: the model's step, then, where
        // that is still more than 1% off, a secant step in log-log.
        double factor = 1, covered = before;
        auto rebuild = [&](double step) {
            factor *= step;
            for (size_t o : matched)
                if (adjusted.objects[o].visible_area && adjusted.objects[o].params.area) adjusted.objects[o].area_factor *= step;
            ++prepass_count;
            main_pass = built_pass{};  // released before the next is built
            build(adjusted, main_pass);
            blended = measure(main_pass, true);
            covered = coverage_of(blended.img);
        };
        auto off = [&] { return std::fabs(covered / target - 1) > 0.01; };
        if (any_area && target > 0 && before > 0 && off()) {
            const double step = solve_area_factor(by_area.img, blended.img, min_prepass_spp * min_prepass_spp);
            if (step != 1) rebuild(step);
            const double secant = off() ? secant_step(target, before, covered, factor, 2) : 1;
            if (secant != 1) rebuild(secant);
        }
        const noise_curve area_noise = pixel_noise(by_area.img, by_area.img, background_y, true);
        const noise_curve now = pixel_noise(by_area.img, blended.img, background_y, true);
        for (size_t o : matched) {
            loaded_object& obj = main_pass.objects[o];
            const render_object& spec = adjusted.objects[o];
            object_render_stats& os = obj.stats;
            os.fade_coverage = {target, before, covered};
            if (obj.plan.area && spec.visible_area) os.area_factor *= factor;
            // A type either pre-pass missed keeps the table's shift.
            if (obj.contrast == contrast_mode::shaded)
                for (size_t t = 0; t < obj.mean_shaded.size(); ++t) {
                    if (!(obj.mean_known[t] && t < by_area.known[o].size() && by_area.known[o][t] &&
                          t < blended.known[o].size() && blended.known[o][t]))
                        continue;
                    obj.mean_shaded[t] = by_area.mean[o][t] + (obj.mean_shaded[t] - obj.mean_pruned[t]);
                    obj.mean_pruned[t] = blended.mean[o][t];
                }
            os.mean_shaded = obj.mean_shaded;
            os.mean_pruned = obj.mean_pruned;
            // Alone, the object's alpha is applied to the image afterwards
            // (its pre-passes' colours are raw): the one that gives it the
            // area-faded object's pixel noise at the table's alpha. In a scene
            // the albedo is pulled by the table's alpha in both pre-passes and
            // in the image alike, and so it stays.
            // A forced alpha stays. The noise is the pre-passes' at 4 x 4
            // samples, the alpha applied at the image's: the two fades'
            // ratio, not each one's noise, is what it rests on.
            if (adjusted.objects.size() != 1 || spec.contrast != contrast_mode::shaded || spec.alpha > 0) continue;
            const double table_alpha = os.alpha;
            const double a = area_noise.pairs > 0 && now.pairs > 0 ? solve_alpha(now, area_noise.at(table_alpha)) : table_alpha;
            obj.image_alpha = a;
            os.alpha = a;
        }
    }

    start = clock_type::now();
    pass_sums sums;
    sums.resize(main_pass.objects);
    // A tile: its pixels, and around them the contrast window's reach (its
    // local means need the neighbours the whole frame would give them).
    const bool local_mean = main_pass.objects.size() == 1 && main_pass.objects[0].image_alpha < 1;
    const pixel_rect shot = tile_shot(s.tile, scene.cam.width, scene.cam.height, local_mean ? contrast_radius : 0);
    pass_input in{&scene,         main_pass.rtc->get(), &main_pass.objects, shot.width, shot.height,
                  false,          s.count_elements,     main_pass.shadow_epsilon};
    in.x0 = shot.x, in.y0 = shot.y;
    progress_bar bar(progress_out, "rendering", uint64_t(shot.height));
    if (progress_out) in.progress = &bar;
    arena.execute([&] { result.img = render_pass(in, sums); });
    bar.finish();
    device.check("rendering");
    if (local_mean) contrast_about_local_mean(result.img, main_pass.objects[0].image_alpha, miss);
    crop_to_tile(result.img, shot, s.tile);
    st.render_seconds = seconds_since(start);
    st.tile = s.tile;
    st.objects_skipped = main_pass.culled;

    for (size_t o = 0; o < main_pass.objects.size(); ++o) {
        object_render_stats os = main_pass.objects[o].stats;
        if (s.count_elements) {
            os.counted_pixels = sums.counted_pixels[o];
            os.counted_k = os.counted_pixels > 0 ? sums.counted[o] / double(os.counted_pixels) : 0;
            os.effective_k = os.counted_pixels > 0 ? sums.effective[o] / double(os.counted_pixels) : 0;
            os.pooled_k = sums.share_squared[o] > 0 ? double(os.counted_pixels) / sums.share_squared[o] : 0;
        }
        st.elements_total += os.elements_total;
        st.elements_loaded += os.elements_loaded;
        st.triangles += os.triangles;
        st.objects.push_back(std::move(os));
    }
    st.rays = sums.rays;
    st.rays_per_second = st.render_seconds > 0 ? double(sums.rays) / st.render_seconds : 0;
    st.embree_bytes = uint64_t(std::max<int64_t>(0, device.bytes_peak()));
    st.embree_bytes_current = uint64_t(std::max<int64_t>(0, device.bytes_current()));
    st.peak_rss_bytes = peak_rss_bytes();
    st.compact = main_pass.compact;
    st.packed_faces_8bit = main_pass.packed_faces_8bit;
    st.packed_faces_16bit = main_pass.packed_faces_16bit;
    st.prototypes = main_pass.prototypes;
    st.instances = main_pass.instances;
    st.elements_stored = main_pass.elements_stored;
    st.counted = s.count_elements;
    st.spp = s.spp;
    st.width = scene.cam.width;
    st.height = scene.cam.height;
    return result;
}

}  // namespace sprune
