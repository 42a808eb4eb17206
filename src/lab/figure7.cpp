// Figure 7 of the paper, measured: the plant receding, unpruned and pruned,
// each render in a child process of its own so that its peak RSS is its own.
#include "sprune/lab/figure7.h"
#include "sprune/text_file.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>

#include "calibrated_file.h"
#include "child_process.h"
#include "external_tool.h"
#include "report_format.h"
#include "sprune/plant.h"
#include "sprune/pipeline.h"

namespace sprune {

namespace fs = std::filesystem;
using lab_detail::fmt;
using lab_detail::gnuplot_quote;
using lab_detail::in_child;
using lab_detail::ratio;
using lab_detail::seconds_since;

namespace {

constexpr double fov_deg = 40;
constexpr double z_far = 100;

// The paper's numbers for its 320,000-leaf plant, unpruned and pruned.
constexpr double paper_mb[2] = {409.3, 3.4}, paper_s[2] = {239.3, 1.7};

std::string mib(uint64_t bytes) { return fmt("%.2f", double(bytes) / (1 << 20)); }

// The plot: u, kept / total and the three ratios against z, log-log. The
// CSV and the PNG are variables so that `gnuplot figure7.gp` in the folder
// redraws it.
std::string gnuplot_script(const figure7_params& p, size_t distances) {
    std::string title = std::to_string(p.leaves) + " leaves receding, " + std::to_string(p.width) + "x" +
                        std::to_string(p.height) + ", " + std::to_string(p.spp) + "x" + std::to_string(p.spp) +
                        " spp, h = " + fmt("%g", p.h) + ", " + std::to_string(distances) + " distances";
    return "# sprune recede: Figure 7 (regenerate with: gnuplot figure7.gp, in this folder)\n"
           "if (!exists(\"csv\")) csv = 'figure7.csv'\n"
           "if (!exists(\"png\")) png = 'figure7.png'\n"
           + lab_detail::gnuplot_png_terminal(960, 640) +
           "set datafile separator ','\n"
           "set logscale xy\n"
           "set xrange [0.9:110]\n"
           "set yrange [*:1.5]\n"
           "set grid xtics ytics mxtics mytics\n"
           "set key bottom left box opaque\n"
           "set xlabel 'scaled distance z'\n"
           "set ylabel 'pruned / unpruned'\n"
           "set title " + gnuplot_quote("Figure 7: " + title) + "\n"
           "plot csv skip 1 using 1:2 with lines lw 3 lc rgb '#000000' title 'u(z)', \\\n"
           "     csv skip 1 using 1:($3/$4) with lines lw 1 dt 2 lc rgb '#000000' title 'kept / total (u + t)', \\\n"
           "     csv skip 1 using 1:7 with linespoints lw 2 pt 7 lc rgb '#d62728' title 'time (build + render)', \\\n"
           "     csv skip 1 using 1:10 with linespoints lw 2 pt 5 lc rgb '#1f77b4' title 'Embree memory (geometry + BVH)', \\\n"
           "     csv skip 1 using 1:13 with linespoints lw 2 pt 9 lc rgb '#2ca02c' title 'process peak RSS'\n";
}

// Runs gnuplot on dir/figure7.gp, writing dir/figure7.png (external_tool.h).
void plot(const fs::path& dir) {
    lab_detail::run_gnuplot((dir / "figure7.gp").string(), (dir / "figure7.png").string(),
                               "csv = " + gnuplot_quote((dir / "figure7.csv").string()),
                               "; or --no-plot; the tables are written");
}

const figure7_row* row_at(const figure7_result& r, double z) {
    for (const figure7_row& row : r.rows)
        if (row.z == z) return &row;
    return nullptr;
}

std::string csv_text(const figure7_result& r) {
    std::string out = "z,u,kept,total,time_unpruned,time_pruned,time_ratio,embree_unpruned,embree_pruned,"
                      "embree_ratio,rss_unpruned,rss_pruned,rss_ratio,pruned_corrections\n";
    for (const figure7_row& row : r.rows) {
        char line[512];
        std::snprintf(line, sizeof line, "%.9g,%.9g,%llu,%llu,%.6f,%.6f,%.6g,%llu,%llu,%.6g,%llu,%llu,%.6g,%s\n", row.z,
                      row.pruned.u, (unsigned long long)row.pruned.kept, (unsigned long long)row.pruned.total,
                      row.unpruned.seconds(), row.pruned.seconds(), row.time_ratio(),
                      (unsigned long long)row.unpruned.embree_bytes, (unsigned long long)row.pruned.embree_bytes,
                      row.embree_ratio(), (unsigned long long)row.unpruned.peak_rss_bytes,
                      (unsigned long long)row.pruned.peak_rss_bytes, row.rss_ratio(), row.pruned.calibration);
        out += line;
    }
    return out;
}

std::string table_text(const figure7_result& r) {
    std::string md = "| z | u(z) | kept | time unpruned s | time pruned s | time ratio | Embree MiB unpruned | "
                     "Embree MiB pruned | Embree ratio | peak RSS MiB unpruned | peak RSS MiB pruned | RSS ratio | "
                     "coverage unpruned / pruned | pruned corrections |\n"
                     "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const figure7_row& row : r.rows)
        md += "| " + fmt("%.3g", row.z) + " | " + fmt("%.4f", row.pruned.u) + " | " +
              std::to_string(row.pruned.kept) + " | " + fmt("%.3f", row.unpruned.seconds()) + " | " +
              fmt("%.3f", row.pruned.seconds()) + " | " + fmt("%.4f", row.time_ratio()) + " | " +
              mib(row.unpruned.embree_bytes) + " | " + mib(row.pruned.embree_bytes) + " | " +
              fmt("%.4f", row.embree_ratio()) + " | " + mib(row.unpruned.peak_rss_bytes) + " | " +
              mib(row.pruned.peak_rss_bytes) + " | " + fmt("%.4f", row.rss_ratio()) + " | " +
              fmt("%.3f", row.unpruned.coverage) + " / " + fmt("%.3f", row.pruned.coverage) + " | " +
              row.pruned.calibration + " |\n";
    return md;
}

std::string comparison_text(const figure7_result& r) {
    std::string md = "| | paper (320,000 leaves) | here, z = 10 | here, z = 100 |\n|---|---|---|---|\n";
    const figure7_row* rows[2] = {row_at(r, 10), row_at(r, z_far)};
    auto cell = [](const figure7_row* row, auto&& text) { return row ? text(*row) : std::string("-"); };
    md += "| memory ratio | " + fmt("%.4f", paper_mb[1] / paper_mb[0]) + " (" + fmt("%.1f", paper_mb[0]) + " MB -> " +
          fmt("%.1f", paper_mb[1]) + " MB) |";
    for (const figure7_row* row : rows)
        md += " " + cell(row, [](const figure7_row& x) {
                  return "Embree " + fmt("%.4f", x.embree_ratio()) + " (" + mib(x.unpruned.embree_bytes) +
                         " MiB -> " + mib(x.pruned.embree_bytes) + " MiB); peak RSS " + fmt("%.4f", x.rss_ratio()) +
                         " (" + mib(x.unpruned.peak_rss_bytes) + " MiB -> " + mib(x.pruned.peak_rss_bytes) +
                         " MiB)";
              }) + " |";
    md += "\n| time ratio | " + fmt("%.4f", paper_s[1] / paper_s[0]) + " (" + fmt("%.1f", paper_s[0]) + " s -> " +
          fmt("%.1f", paper_s[1]) + " s) |";
    for (const figure7_row* row : rows)
        md += " " + cell(row, [](const figure7_row& x) {
                  auto split = [](const figure7_measure& m) {
                      return fmt("%.3f", m.seconds()) + " s (build " + fmt("%.3f", m.build_seconds) + " + render " +
                             fmt("%.3f", m.render_seconds) + ")";
                  };
                  return fmt("%.4f", x.time_ratio()) + ": " + split(x.unpruned) + " -> " + split(x.pruned);
              }) + " |";
    md += "\n| u(z), kept / total | - |";
    for (const figure7_row* row : rows)
        md += " " + cell(row, [](const figure7_row& x) {
                  return fmt("%.4f", x.pruned.u) + ", " + fmt("%.4f", ratio(double(x.pruned.kept), double(x.pruned.total)));
              }) + " |";
    return md + "\n";
}

std::string markdown_text(const figure7_params& p, const figure7_result& r) {
    std::string md = "# Figure 7: the plant receding, measured\n\n";
    md += "The built-in plant (" + std::to_string(p.leaves) + " leaves, seed " + std::to_string(p.seed) +
          ") from z = 1 to z = 100, " + std::to_string(r.rows.size()) + " distances evenly spaced in log z" +
          " (z = 10 among them), " + std::to_string(p.width) + "x" + std::to_string(p.height) + " pixels, " +
          std::to_string(p.spp) + "x" + std::to_string(p.spp) + " samples per pixel (kmax = " +
          std::to_string(p.spp * p.spp) + "), h = " + fmt("%g", p.h) + ", transition 0.1, fov 40 degrees.\n\n";
    md += "- Unpruned: every element, no correction. Pruned: u(z) kept (plus the transition region), on the "
          "renderer's defaults (visible area, shaded contrast), whose corrections come from the plant's "
          "calibration table (measured once, in " + fmt("%.1f", r.calibration.seconds) +
          " s, before any render): no unpruned geometry is built for them. The last column says where each "
          "pruned render's corrections came from (table; none where u = 1).\n";
    md += "- Time: build (reading the kept prefix, pruning, Embree's build) plus render seconds, from the "
          "renderer's own stats (a pre-pass, were one run, would count too); the fastest of " +
          std::to_string(p.repeats) + " renders of each variant at each distance, each in its own process.\n";
    md += "- Memory: Embree's peak bytes (geometry and BVH), and the process's peak resident set. Each render "
          "runs in a forked child process of its own, whose ru_maxrss (from wait4) is that render's alone; "
          "every child starts from the small parent's resident pages, a floor shared by both variants.\n";
    md += "- When u < 0.1 the transition region is t = u wide, so 2u of the elements are read: kept / total, "
          "not u, is the floor of what pruning can save here.\n\n";
    md += r.table + "\n## Against the paper\n\n" + r.comparison + "\n";
    md += "Plant generated, prepared and calibrated in " + fmt("%.1f", r.generate_seconds) + " s (calibration " +
          fmt("%.1f", r.calibration.seconds) + " s); whole run " +
          fmt("%.1f", r.wall_seconds) + " s. Made by `sprune recede -o " + p.dir + " --leaves " +
          std::to_string(p.leaves) + " --frames " + std::to_string(p.frames) + " --width " +
          std::to_string(p.width) + " --height " + std::to_string(p.height) + " --spp " + std::to_string(p.spp) +
          " --h " + fmt("%g", p.h) + " --repeats " + std::to_string(p.repeats) + "`.\n";
    return md;
}

}  // namespace

void figure7_measure::set_calibration(const std::string& source) {
    std::snprintf(calibration, sizeof calibration, "%s", source.c_str());
}

double figure7_row::time_ratio() const { return ratio(pruned.seconds(), unpruned.seconds()); }
double figure7_row::embree_ratio() const { return ratio(double(pruned.embree_bytes), double(unpruned.embree_bytes)); }
double figure7_row::rss_ratio() const { return ratio(double(pruned.peak_rss_bytes), double(unpruned.peak_rss_bytes)); }

void validate(const figure7_params& p) {
    if (p.dir.empty()) throw error("figure7: the output folder is empty");
    if (p.leaves < 1) throw error("figure7: leaves must be at least 1 (got 0)");
    if (p.frames < 2) throw error("figure7: frames must be at least 2 (got " + std::to_string(p.frames) + ")");
    if (p.frames > 1000) throw error("figure7: frames must be at most 1000 (got " + std::to_string(p.frames) + ")");
    if (p.width < 1 || p.height < 1 || p.width > 16384 || p.height > 16384)
        throw error("figure7: the image must be 1 to 16384 pixels each way (got " + std::to_string(p.width) + "x" +
                    std::to_string(p.height) + ")");
    if (p.spp < 1 || p.spp > 64) throw error("figure7: spp must be in [1, 64] (got " + std::to_string(p.spp) + ")");
    if (!(p.h > 1 && std::isfinite(p.h))) throw error("figure7: h must be a finite number > 1 (got " + fmt("%g", p.h) + ")");
    if (p.repeats < 1 || p.repeats > 100)
        throw error("figure7: repeats must be in [1, 100] (got " + std::to_string(p.repeats) + ")");
    if (p.threads < 0) throw error("figure7: threads must be >= 0 (got " + std::to_string(p.threads) + ")");
}

std::vector<double> figure7_distances(int frames) {
    if (frames < 2) throw error("figure7: frames must be at least 2 (got " + std::to_string(frames) + ")");
    std::vector<double> z;
    bool has_ten = false;
    for (int i = 0; i < frames; ++i) {
        // z = 100^(i / (frames - 1)) = 10^(2 i / (frames - 1)), exact at the ends and at 10.
        int twice = 2 * i;
        double value = i == 0 ? 1 : i == frames - 1 ? z_far : twice == frames - 1 ? 10 : std::pow(10.0, double(twice) / (frames - 1));
        has_ten = has_ten || value == 10;
        z.push_back(value);
    }
    if (!has_ten) z.insert(std::upper_bound(z.begin(), z.end(), 10.0), 10.0);
    return z;
}

calibrate_report write_receding_plant(const std::string& file, uint64_t leaves, uint64_t seed) {
    plant_params plant;
    plant.leaves = leaves;
    plant.seed = seed;
    prepare_params prepare;
    prepare.seed = seed;
    return lab_detail::write_calibrated_sprune(file, prepare_elements(generate_plant(plant), prepare), {});
}

figure7_view make_figure7_view(const std::string& file, const figure7_params& p) {
    sprune_reader reader(file);  // the header: bounds and areas
    const file_info& info = reader.info();
    if (info.element_count == 0) throw error(file + ": no elements");
    if (!(total_area(info.types) > 0)) throw error(file + ": the elements have no area");
    figure7_view v;
    v.file = file;
    v.centre = info.bounds.center();
    v.element_size = element_size(info.types, info.element_count);
    v.width = p.width, v.height = p.height, v.spp = p.spp, v.threads = p.threads;
    v.h = p.h;
    v.seed = p.seed;
    return v;
}

render_scene figure7_scene(const figure7_view& v, double z, bool pruned) {
    // The inverse of z_from_distance: an element of element_size spans z^-1 pixels.
    double distance = z * v.height * v.element_size / (2 * std::tan(fov_deg * std::numbers::pi / 360));
    render_scene scene;
    scene.cam.look_at = v.centre;
    scene.cam.position = v.centre - vec3f{0, float(distance), 0};
    scene.cam.fov_deg = fov_deg;
    scene.cam.width = v.width;
    scene.cam.height = v.height;
    scene.settings.spp = v.spp;
    scene.settings.seed = v.seed;
    scene.settings.threads = v.threads;
    render_object o;
    o.file = v.file;
    o.params.h = v.h;
    if (pruned) {
        o.view.z = z;  // what the camera's distance gives, without float rounding
    } else {
        o.prune = false;
        o.contrast = contrast_mode::off;
        o.visible_area = false;
    }
    scene.objects.push_back(o);
    return scene;
}

figure7_result make_figure7(const figure7_params& p) {
    auto start = std::chrono::steady_clock::now();
    validate(p);
    std::vector<double> distances = figure7_distances(p.frames);
    fs::path dir = p.dir;
    create_output_folder(p.dir);

    figure7_result result;
    // The plant, in a child too: generating it is the biggest allocation of
    // the run, and the parent's resident pages are every render's floor.
    std::string file = (dir / "plant.sprune").string();
    auto generate_start = std::chrono::steady_clock::now();
    result.calibration = in_child<calibrate_report>("generating the plant", [&] {
        return write_receding_plant(file, p.leaves, p.seed);
    }, nullptr);
    result.generate_seconds = seconds_since(generate_start);
    result.view = make_figure7_view(file, p);

    // One render of one variant, in its own process.
    auto measure_once = [&](double z, bool pruned) {
        std::string what = "render at z = " + fmt("%.4g", z) + (pruned ? " (pruned)" : " (unpruned)");
        uint64_t measured_rss = 0;
        figure7_measure measured = in_child<figure7_measure>(what, [&] {
            render_result rendered = render(figure7_scene(result.view, z, pruned));
            const render_stats& s = rendered.stats;
            const object_render_stats& o = s.objects.front();
            figure7_measure m;
            m.u = o.u;
            m.kept = o.elements_loaded;
            m.total = o.elements_total;
            m.build_seconds = s.build_seconds;
            m.prepass_seconds = s.prepass_seconds;
            m.render_seconds = s.render_seconds;
            m.embree_bytes = s.embree_bytes;
            m.set_calibration(o.calibration);
            double alpha = 0;
            for (size_t i = 3; i < rendered.img.rgba.size(); i += 4) alpha += rendered.img.rgba[i];
            m.coverage = alpha / (double(rendered.img.width) * rendered.img.height);
            return m;
        }, &measured_rss);
        measured.peak_rss_bytes = measured_rss;
        return measured;
    };
    for (double z : distances) {
        figure7_row row;
        row.z = z;
        for (bool pruned : {false, true}) {
            // The fastest repeat's times (the others were slowed by something
            // else on the machine), and the largest memory of any.
            figure7_measure best;
            uint64_t embree = 0, rss = 0;
            for (int repeat = 0; repeat < p.repeats; ++repeat) {
                figure7_measure m = measure_once(z, pruned);
                embree = std::max(embree, m.embree_bytes);
                rss = std::max(rss, m.peak_rss_bytes);
                if (repeat == 0 || m.seconds() < best.seconds()) best = m;
            }
            best.embree_bytes = embree;
            best.peak_rss_bytes = rss;
            (pruned ? row.pruned : row.unpruned) = best;
        }
        result.rows.push_back(row);
        if (p.progress) p.progress(result.rows.back(), result.rows.size() - 1, distances.size());
    }

    result.wall_seconds = seconds_since(start);
    result.csv = csv_text(result);
    result.table = table_text(result);
    result.comparison = comparison_text(result);
    result.markdown = markdown_text(p, result);
    write_text_file((dir / "figure7.csv").string(), result.csv);
    write_text_file((dir / "figure7.md").string(), result.markdown);
    write_text_file((dir / "figure7.gp").string(), gnuplot_script(p, distances.size()));
    if (p.plot) plot(dir);
    return result;
}

}  // namespace sprune
