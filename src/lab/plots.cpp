// The paper's curves and a sequence's flicker, as CSV, gnuplot scripts and PNGs.
#include "sprune/lab/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>

#include "external_tool.h"
#include "sprune/prune.h"
#include "sprune/text_file.h"

namespace sprune {

namespace fs = std::filesystem;
using lab_detail::gnuplot_png_terminal;
using lab_detail::gnuplot_quote;

namespace {

// 17 significant digits: every double reads back as itself.
std::string exact(double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

// One curve of a figure: its CSV column, its key title and its line style.
struct curve {
    std::string column, title, style;
    std::function<double(double)> value;
};

std::string csv_text(const std::string& abscissa, const std::vector<double>& xs, const std::vector<curve>& curves) {
    // Appended piece by piece: GCC 12 warns (-Wrestrict, wrongly) about "," + a temporary.
    std::string out = abscissa;
    for (const curve& c : curves) out.append(",").append(c.column);
    out += "\n";
    for (double x : xs) {
        out += exact(x);
        for (const curve& c : curves) out.append(",").append(exact(c.value(x)));
        out += "\n";
    }
    return out;
}

// A plot command drawing columns first_column.. of the CSV, one per curve.
std::string plot_command(const std::vector<curve>& curves, size_t first_column) {
    std::string out = "plot ";
    for (size_t i = 0; i < curves.size(); ++i) {
        if (i > 0) out += ", \\\n     ";
        out += "csv skip 1 using 1:" + std::to_string(first_column + i) + " with lines " + curves[i].style +
               " title " + gnuplot_quote(curves[i].title);
    }
    return out + "\n";
}

// The script's head: the files as variables (so `gnuplot NAME.gp` in the
// folder redraws), the terminal and the CSV's separator.
std::string script_head(const std::string& name, int width, int height) {
    return "# sprune plot curves: " + name + " (regenerate with: gnuplot " + name + ".gp, in this folder)\n" +
           "if (!exists(\"csv\")) csv = '" + name + ".csv'\n" + "if (!exists(\"png\")) png = '" + name + ".png'\n" +
           gnuplot_png_terminal(width, height) + "set datafile separator ','\nset grid\n";
}

// Line colours: the paper's orange and yellow first (Figure 4b's u = 0.3
// and u = 0.5), then distinct others.
std::string colour(size_t i) {
    static const char* palette[] = {"#ff7f0e", "#e6b400", "#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#8c564b"};
    return std::string("lw 2 lc rgb '") + palette[i % (sizeof palette / sizeof *palette)] + "'";
}

void check_dir(const std::string& dir) {
    create_output_folder(dir);
}

}  // namespace

void validate(const curves_params& p) {
    if (p.dir.empty()) throw error("curves: the output folder is empty");
    if (p.h.empty()) throw error("curves: give at least one h");
    for (double h : p.h)
        if (!(h > 1 && std::isfinite(h))) throw error("curves: h must be a finite number > 1 (got " + short_number(h) + ")");
    if (p.u.empty()) throw error("curves: give at least one u");
    for (double u : p.u)
        if (!(u > 0 && u <= 1)) throw error("curves: u must be in (0, 1] (got " + short_number(u) + ")");
    if (!(p.transition > 0 && p.transition <= 0.5))
        throw error("curves: transition must be in (0, 0.5] (got " + short_number(p.transition) + ")");
    if (!(p.k1 > 0 && std::isfinite(p.k1))) throw error("curves: k1 must be a finite number > 0 (got " + short_number(p.k1) + ")");
    if (!(p.kmax >= 1 && std::isfinite(p.kmax)))
        throw error("curves: kmax must be a finite number >= 1 (got " + short_number(p.kmax) + ")");
    if (p.samples < 2 || p.samples > 100000)
        throw error("curves: samples must be in [2, 100000] (got " + std::to_string(p.samples) + ")");
}

std::vector<double> curve_distances(int samples) {
    if (samples < 2) throw error("curves: samples must be at least 2 (got " + std::to_string(samples) + ")");
    std::vector<double> z;
    for (int i = 0; i < samples; ++i)
        z.push_back(i == 0 ? 1 : i == samples - 1 ? 100 : 2 * i == samples - 1 ? 10 : std::pow(100.0, double(i) / (samples - 1)));
    return z;
}

std::vector<double> curve_positions(const std::vector<double>& u) {
    std::vector<double> x;
    for (int i = 0; i <= 1000; ++i) x.push_back(i / 1000.0);
    for (double v : u) x.push_back(std::nextafter(v, 0.0));
    std::sort(x.begin(), x.end());
    x.erase(std::unique(x.begin(), x.end()), x.end());
    return x;
}

std::vector<std::string> write_curves(const curves_params& p) {
    validate(p);
    check_dir(p.dir);
    fs::path dir = p.dir;
    std::vector<std::string> written;
    auto figure = [&](const std::string& name, const std::string& abscissa, const std::vector<double>& xs,
                      const std::vector<curve>& curves, const std::string& body, int width) {
        std::string csv = (dir / (name + ".csv")).string(), gp = (dir / (name + ".gp")).string();
        write_text_file(csv, csv_text(abscissa, xs, curves));
        write_text_file(gp, script_head(name, width, 600) + body);
        written.push_back(csv);
        written.push_back(gp);
        if (p.plot) {
            std::string png = (dir / (name + ".png")).string();
            lab_detail::run_gnuplot(gp, png, "csv = " + gnuplot_quote(csv), "; or --no-plot; the data files are written");
            written.push_back(png);
        }
    };

    std::vector<double> z = curve_distances(p.samples);
    std::vector<curve> u_curves, alpha_curves;
    for (size_t i = 0; i < p.h.size(); ++i) {
        double h = p.h[i];
        u_curves.push_back({"u_h" + short_number(h), "h = " + short_number(h), colour(i + 2),
                            [h](double zz) { return unpruned_fraction(zz, h); }});
        double k1 = p.k1, kmax = p.kmax;
        alpha_curves.push_back({"alpha_h" + short_number(h), "h = " + short_number(h), colour(i + 2),
                                [h, k1, kmax](double zz) { return contrast_alpha(unpruned_fraction(zz, h), zz, k1, kmax); }});
    }
    figure("figure3", "z", z, u_curves,
           "set logscale x\nset xrange [1:100]\nset yrange [0:1.05]\nset key top right box opaque\n"
           "set xlabel 'z (distance, 1 where an element is a pixel across)'\n"
           "set ylabel 'u (fraction of elements unpruned)'\n"
           "set title 'Figure 3: u(z) = z^{-log_h 2} at different pruning rates h'\n" +
               plot_command(u_curves, 2),
           900);

    std::vector<curve> s_curves;
    for (double t : {0.0, p.transition})
        for (size_t i = 0; i < p.u.size(); ++i) {
            transition_region region = make_transition(p.u[i], t);
            s_curves.push_back({"s_t" + short_number(t) + "_u" + short_number(p.u[i]), "u = " + short_number(p.u[i]),
                                colour(i), [region](double x) { return area_scale(region, x); }});
        }
    size_t n = p.u.size();
    std::vector<curve> abrupt(s_curves.begin(), s_curves.begin() + std::ptrdiff_t(n));
    std::vector<curve> gradual(s_curves.begin() + std::ptrdiff_t(n), s_curves.end());
    std::string panel = "set xrange [0:1]\nset yrange [0:*]\nset key top right box opaque\n"
                        "set xlabel 'x (position in the reverse pruning order)'\nset ylabel 's (area scale)'\n";
    figure("figure4", "x", curve_positions(p.u), s_curves,
           "set multiplot layout 1,2 title 'Figure 4: the area scale s(x); its integral is 1 for every u'\n" + panel +
               "set title '(a) abrupt pruning, t = 0'\n" + plot_command(abrupt, 2) +
               "set title " + gnuplot_quote("(b) gradual pruning, t = " + short_number(p.transition)) + "\n" +
               plot_command(gradual, 2 + n) + "unset multiplot\n",
           1200);

    figure("figure6", "z", z, alpha_curves,
           "set logscale x\nset xrange [1:100]\nset yrange [0:1.05]\nset key bottom right box opaque\n"
           "set xlabel 'z (distance, 1 where an element is a pixel across)'\n"
           "set ylabel 'alpha (contrast factor)'\n"
           "set title " +
               gnuplot_quote("Figure 6: alpha = sqrt(min(u k1 z^2, kmax) / min(k1 z^2, kmax)), k1 = " +
                             short_number(p.k1) + ", kmax = " + short_number(p.kmax)) +
               "\n" + plot_command(alpha_curves, 2),
           900);
    return written;
}

void plot_flicker(const flicker_result& r, const std::string& png, const std::string& title) {
    fs::path gp = png;
    gp.replace_extension(".gp");
    std::string data;
    auto number = [](double v) {
        if (!std::isfinite(v)) return std::string("?");
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.9g", v);
        return std::string(buf);
    };
    for (int f = 0; f < r.frames; ++f)
        data += std::to_string(f + 1) + " " + number(r.mean_rel_error[size_t(f)]) + " " + number(r.change[size_t(f)]) + "\n";
    char summary[128];
    std::snprintf(summary, sizeof summary, "flicker %.4g over %d frames (%dx%d)", r.flicker, r.frames, r.width,
                  r.height);
    std::string script = "# sprune flicker (regenerate with: gnuplot " + gp.filename().string() + ")\n" +
                         "if (!exists(\"png\")) png = " + gnuplot_quote(fs::path(png).filename().string()) + "\n" +
                         gnuplot_png_terminal(960, 540) + "set datafile missing '?'\n" + "$data << EOD\n" + data +
                         "EOD\n" + "set grid\nset key top left box opaque\n" + "set xlabel 'frame'\n" +
                         "set ylabel 'mean_rel_error (per frame)' noenhanced\n" +
                         "set y2label 'change from the previous frame / mean Y(REF)'\n" +
                         "set ytics nomirror\nset y2tics\nset yrange [0:*]\nset y2range [0:*]\n" +
                         "set title " + gnuplot_quote((title.empty() ? "" : title + ": ") + summary) + " noenhanced\n" +
                         "plot $data using 1:2 axes x1y1 with linespoints lw 2 pt 7 lc rgb '#1f77b4' title "
                         "'mean_rel_error' noenhanced, \\\n"
                         "     $data using 1:3 axes x1y2 with linespoints lw 2 pt 5 lc rgb '#d62728' title "
                         "'change (flicker^2 = mean of its squares)'\n";
    write_text_file(gp.string(), script);
    lab_detail::run_gnuplot(gp.string(), png, "");
}

}  // namespace sprune
