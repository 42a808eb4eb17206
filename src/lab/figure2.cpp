// Figure 2 of the paper, reproduced and measured: the built-in plant far
// away, unpruned and pruned with each correction, with close-ups.
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "calibrated_file.h"
#include "sprune/lab/figure2.h"
#include "sprune/plant.h"
#include "sprune/pipeline.h"
#include "sprune/text_file.h"

namespace sprune {

namespace {

struct variant {
    const char* id;
    const char* label;
    const char* area;  // off, on (1/u), visible; "-" for the unpruned reference
    contrast_mode contrast;
    bool measured = false;  // visible area and shaded contrast from the unpruned pre-passes, not the table
};

// The figure's four, then the measured reference for (d) and the steps
// between them. visible and shaded take the file's calibration table (the
// renderer's defaults) unless measured.
constexpr variant variants[] = {
    {"a", "(a) unpruned", "-", contrast_mode::off},
    {"b", "(b) pruned, no correction", "off", contrast_mode::off},
    {"c", "(c) area correction", "visible", contrast_mode::off},
    {"d", "(d) area and contrast correction", "visible", contrast_mode::shaded},
    {"dm", "(d) measured (pre-passes)", "visible", contrast_mode::shaded, true},
    {"c1", "step: area 1/u only (the paper's)", "on", contrast_mode::off},
    {"d1", "step: area 1/u, albedo contrast (the paper's)", "on", contrast_mode::albedo},
    {"d2", "step: visible area, albedo contrast", "visible", contrast_mode::albedo},
};

render_object make_object(const std::string& file, double h, const variant& v) {
    render_object o;
    o.file = file;
    o.params.h = h;
    std::string id = v.id;
    if (id == "a") {
        o.prune = false;
        o.contrast = contrast_mode::off;
        return o;
    }
    std::string area = v.area;
    o.params.area = area != "off";
    o.visible_area = area == "visible";
    o.contrast = v.contrast;
    o.use_table = !v.measured;
    return o;
}

std::string fmt(double v, const char* spec = "%.4f") {
    if (!std::isfinite(v)) return "n/a";
    char buf[64];
    std::snprintf(buf, sizeof buf, spec, v);
    return buf;
}

nlohmann::json finite(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

struct square {
    int x = 0, y = 0, size = 0;
};

// The smallest square around img's covered pixels (alpha > 0), with a margin.
square covered_square(const image& img) {
    int x0 = img.width, y0 = img.height, x1 = -1, y1 = -1;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x)
            if (img.pixel(x, y)[3] > 0) x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
    if (x1 < 0) return {0, 0, std::min(img.width, img.height)};
    int size = std::min(std::min(img.width, img.height), std::max(x1 - x0, y1 - y0) + 1 + 8);
    int cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    return {std::clamp(cx - size / 2, 0, img.width - size), std::clamp(cy - size / 2, 0, img.height - size), size};
}

// Draws the square crop of img into canvas at (x0, y0), scaled to size x size
// by nearest pixel.
void paste(image& canvas, const image& img, square crop, int x0, int y0, int size) {
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x) {
            const float* src = img.pixel(crop.x + std::min(crop.size - 1, x * crop.size / size),
                                         crop.y + std::min(crop.size - 1, y * crop.size / size));
            float* dst = canvas.pixel(x0 + x, y0 + y);
            for (int c = 0; c < 3; ++c) dst[c] = src[c];
            dst[3] = 1;
        }
}

}  // namespace

figure2_result make_figure2(const figure2_params& p) {
    namespace fs = std::filesystem;
    if (!(p.u > 0 && p.u < 1)) throw error("figure2: u must be in (0, 1)");
    if (!(p.z > 1)) throw error("figure2: z must be greater than 1");
    if (p.height < 8 || p.closeup < 8) throw error("figure2: images must be at least 8 pixels");
    std::error_code ec;
    fs::create_directories(p.dir, ec);
    if (ec) throw error(p.dir + ": cannot create folder: " + ec.message());

    figure2_result result;
    // u(z) = z^(-log_h 2) = u  =>  ln h = -ln 2 ln z / ln u.
    result.h = std::exp(-std::numbers::ln2 * std::log(p.z) / std::log(p.u));
    std::string file = (fs::path(p.dir) / "plant.sprune").string();
    {
        plant_params plant;
        plant.leaves = p.leaves;
        plant.seed = p.seed;
        result.calibration = lab_detail::write_calibrated_sprune(file, prepare_elements(generate_plant(plant), {}), {});
    }
    sprune_reader reader(file);
    const file_info& info = reader.info();
    double element = element_size(info.types, info.element_count);
    const double fov = 40, tan_half = std::tan(fov * std::numbers::pi / 360);
    vec3f centre = info.bounds.center();
    // z = distance * (2 tan(fov / 2) / height) / element size, solved for the distance.
    result.distance = p.z * p.height * element / (2 * tan_half);

    render_scene base;
    base.cam.look_at = centre;
    base.cam.fov_deg = fov;
    base.settings.spp = p.spp;
    base.settings.seed = p.seed;
    base.settings.prepass_divisor = p.prepass_divisor;

    std::vector<image> distant, near;
    for (const variant& v : variants) {
        render_scene scene = base;
        scene.cam.width = scene.cam.height = p.height;
        scene.cam.position = centre - vec3f{0, float(result.distance), 0};
        scene.objects.push_back(make_object(file, result.h, v));
        render_result r = render(scene);
        figure2_row row;
        row.id = v.id;
        row.label = v.label;
        row.area = v.area;
        row.contrast = std::string(v.id) == "a" ? "-" : to_string(v.contrast);
        const object_render_stats& o = r.stats.objects.front();
        row.calibration = o.calibration;
        row.kept = o.elements_loaded;
        row.total = o.elements_total;
        row.alpha = o.alpha;
        row.area_factor = o.area_factor;
        row.u = o.u;
        row.seconds = r.stats.build_seconds + r.stats.prepass_seconds + r.stats.render_seconds;
        row.embree_bytes = r.stats.embree_bytes;
        row.peak_rss_bytes = r.stats.peak_rss_bytes;
        if (!distant.empty()) row.metrics = compare_images(distant.front(), r.img);
        result.rows.push_back(row);
        distant.push_back(std::move(r.img));
    }

    if (p.write_files) {
        // Close-ups of the same pruned geometry: u, the area factor and alpha
        // of the distant view, from near enough to see single leaves.
        double near_distance = p.closeup_z * p.closeup * element / (2 * tan_half);
        for (size_t i = 0; i < 4; ++i) {
            const figure2_row& row = result.rows[i];
            render_scene scene = base;
            scene.cam.width = scene.cam.height = p.closeup;
            scene.cam.position = centre - vec3f{0, float(near_distance), 0};
            render_object o = make_object(file, result.h, variants[i]);
            if (row.id != "a") {
                o.view.u = row.u;
                o.visible_area = false;
                o.area_factor = row.area_factor;
                if (o.contrast == contrast_mode::shaded) o.contrast = contrast_mode::albedo;
                o.alpha = o.contrast == contrast_mode::off ? 0 : row.alpha;
            }
            scene.objects.push_back(o);
            near.push_back(render(scene).img);
        }
        for (size_t i = 0; i < distant.size(); ++i)
            write_image((fs::path(p.dir) / ("figure2" + result.rows[i].id + ".exr")).string(), distant[i]);
        for (size_t i = 0; i < near.size(); ++i)
            write_image((fs::path(p.dir) / ("figure2" + result.rows[i].id + "_closeup.exr")).string(), near[i]);

        // The side-by-side picture: distant views above (enlarged), close-ups below.
        const int size = p.closeup, gap = 8, label = 24;
        // Opaque, black: the transparent renders' colours (associated) are over black.
        image canvas(4 * size + 5 * gap, 2 * (size + label) + 3 * gap);
        canvas.opaque = true;
        for (size_t i = 3; i < canvas.rgba.size(); i += 4) canvas.rgba[i] = 1;
        OIIO::ImageSpec spec(canvas.width, canvas.height, 4, OIIO::TypeDesc::FLOAT);
        OIIO::ImageBuf buf(spec, canvas.rgba.data());
        const float white[4] = {1, 1, 1, 1};
        char pruned_title[64];
        std::snprintf(pruned_title, sizeof pruned_title, "(b) %.0f%% pruned", 100 * (1 - p.u));
        const char* titles[4] = {"(a) unpruned", pruned_title, "(c) + area", "(d) + contrast"};
        // The distant views are cropped to the unpruned plant's square and
        // enlarged by whole pixels, so their pixels stay visible.
        square crop = covered_square(distant.front()), whole{0, 0, p.closeup};
        for (int i = 0; i < 4; ++i) {
            int x = gap + i * (size + gap);
            paste(canvas, distant[size_t(i)], crop, x, gap + label, size);
            paste(canvas, near[size_t(i)], whole, x, 2 * gap + 2 * label + size, size);
            OIIO::ImageBufAlgo::render_text(buf, x, gap + label - 6, titles[i], 18, "DejaVuSans", white);
            OIIO::ImageBufAlgo::render_text(buf, x, 2 * gap + 2 * label + size - 6, "close-up", 16,
                                            "DejaVuSans", white);
        }
        write_image((fs::path(p.dir) / "figure2.png").string(), canvas);
    }

    // The table.
    std::string md = "| variant | area | contrast | corrections | kept | mean_rel_error | contrast_ratio | "
                     "detail_contrast_ratio | rmse | psnr | ssim | alpha | area factor | seconds | "
                     "embree MiB | peak RSS MiB |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    nlohmann::json rows = nlohmann::json::array();
    for (const figure2_row& r : result.rows) {
        bool ref = r.id == "a";
        const image_metrics& m = r.metrics;
        md += "| " + r.label + " | " + r.area + " | " + r.contrast + " | " + r.calibration + " | " +
              std::to_string(r.kept) + " | " +
              (ref ? "" : fmt(m.mean_rel_error)) + " | " + (ref ? "" : fmt(m.contrast_ratio, "%.3f")) + " | " +
              (ref ? "" : fmt(m.detail_contrast_ratio, "%.3f")) + " | " + (ref ? "" : fmt(m.rmse, "%.2e")) + " | " +
              (ref ? "" : fmt(m.psnr, "%.1f")) + " | " + (ref ? "" : fmt(m.ssim)) + " | " + fmt(r.alpha, "%.3f") +
              " | " + fmt(r.area_factor, "%.3f") + " | " + fmt(r.seconds, "%.2f") + " | " +
              fmt(double(r.embree_bytes) / (1 << 20), "%.1f") + " | " +
              fmt(double(r.peak_rss_bytes) / (1 << 20), "%.0f") + " |\n";
        nlohmann::json j = {{"id", r.id},           {"label", r.label},
                            {"area", r.area},       {"contrast", r.contrast},
                            {"calibration", r.calibration},
                            {"kept", r.kept},       {"total", r.total},
                            {"u", r.u},             {"alpha", r.alpha},
                            {"area_factor", r.area_factor}, {"seconds", r.seconds},
                            {"embree_bytes", r.embree_bytes}, {"peak_rss_bytes", r.peak_rss_bytes}};
        if (!ref)
            j["metrics"] = {{"mean_rel_error", finite(m.mean_rel_error)},
                            {"contrast_ratio", finite(m.contrast_ratio)},
                            {"detail_contrast_ratio", finite(m.detail_contrast_ratio)},
                            {"rmse", finite(m.rmse)},
                            {"psnr", finite(m.psnr)},
                            {"ssim", finite(m.ssim)},
                            {"mask_pixels", m.mask_pixels}};
        rows.push_back(j);
    }
    result.markdown = md;
    if (p.write_files) {
        nlohmann::json doc = {{"leaves", p.leaves}, {"u", p.u},           {"z", p.z},
                              {"h", result.h},      {"distance", result.distance},
                              {"height", p.height}, {"spp", p.spp},       {"kmax", p.spp * p.spp},
                              {"calibration_seconds", result.calibration.seconds},
                              {"rows", rows}};
        write_text_file((fs::path(p.dir) / "figure2.json").string(), doc.dump(2) + "\n");
        write_text_file((fs::path(p.dir) / "figure2.md").string(), md);
    }
    return result;
}

}  // namespace sprune
