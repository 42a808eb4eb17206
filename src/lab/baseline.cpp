// The honest baseline: a scene unpruned and flattened, unpruned and
// instanced, and pruned, each render in a child process of its own.
#include "sprune/lab/baseline.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "child_process.h"
#include "report_format.h"
#include "sprune/text_file.h"

namespace sprune {

namespace fs = std::filesystem;
using lab_detail::fmt;
using lab_detail::in_child;
using lab_detail::ratio;
using lab_detail::seconds_since;

namespace {

constexpr baseline_kind all_kinds[] = {baseline_kind::flattened, baseline_kind::instanced, baseline_kind::pruned};
constexpr struct {
    const char *name, *stem;
} kind_names[] = {{"unpruned, flattened", "unpruned-flattened"},  // by baseline_kind
                  {"unpruned, instanced", "unpruned-instanced"},
                  {"pruned", "pruned"}};

std::string mib(uint64_t bytes) { return fmt("%.1f", double(bytes) / (1 << 20)); }
std::string gib(uint64_t bytes) { return fmt("%.2f", double(bytes) / double(uint64_t(1) << 30)); }

// The scene a variant renders: the unpruned ones with every object whole.
render_scene variant_scene(const render_scene& scene, baseline_kind kind) {
    render_scene s = scene;
    if (kind == baseline_kind::pruned) return s;
    for (render_object& o : s.objects) o.prune = false;
    s.settings.instancing = kind == baseline_kind::flattened ? instancing_mode::off : instancing_mode::on;
    return s;
}

std::string temp_image(const fs::path& dir, baseline_kind kind, int seed_index) {
    return (dir / ("." + std::string(file_stem(kind)) + ".seed" + std::to_string(seed_index) + ".exr")).string();
}

baseline_measure measure_of(const render_stats& st) {
    baseline_measure m;
    m.build_seconds = st.build_seconds;
    m.prepass_seconds = st.prepass_seconds;
    m.render_seconds = st.render_seconds;
    m.embree_bytes = st.embree_bytes;
    m.elements_total = st.elements_total;
    m.elements_loaded = st.elements_loaded;
    m.elements_stored = st.elements_stored;
    m.triangles = st.triangles;
    m.prototypes = st.prototypes;
    m.instances = st.instances;
    return m;
}

// Renders a variant once a seed, each in its own child, into temporary
// images; keeps the fastest seed's times and the largest memory of any. A
// failed render marks the variant failed and ends its seeds.
void render_seeds(baseline_variant& v, const render_scene& vscene, const baseline_params& p, const fs::path& dir) {
    for (int i = 0; i < p.seeds; ++i) {
        const uint64_t seed = p.seed + uint64_t(i);
        const std::string file = temp_image(dir, v.kind, i);
        uint64_t rss = 0;
        baseline_measure m;
        try {
            m = in_child<baseline_measure>(std::string(to_string(v.kind)) + ", seed " + std::to_string(seed), [&] {
                render_scene s = vscene;
                s.settings.seed = seed;
                render_result rendered = render(s);
                write_image(file, rendered.img);
                return measure_of(rendered.stats);
            }, &rss);
        } catch (const error& e) {
            v.status = baseline_status::failed;
            v.reason = std::string("failed: ") + e.what();
            return;
        }
        m.peak_rss_bytes = rss;
        baseline_measure& best = v.measure;
        uint64_t embree = std::max(best.embree_bytes, m.embree_bytes);
        uint64_t peak = std::max(best.peak_rss_bytes, m.peak_rss_bytes);
        if (i == 0 || m.seconds() < best.seconds()) best = m;
        best.embree_bytes = embree, best.peak_rss_bytes = peak;
    }
}

// The noise of one variant's renders: per pixel and RGB channel the sample
// variance across the seeds (Welford), then the root of its mean.
struct noise_accumulator {
    std::vector<double> mean, m2;
    int count = 0;
    void add(const image& img) {
        const size_t pixels = size_t(img.width) * size_t(img.height);
        if (count == 0) mean.assign(3 * pixels, 0), m2.assign(3 * pixels, 0);
        if (mean.size() != 3 * pixels) throw error("baseline: the seeds' images differ in size");
        ++count;
        for (size_t i = 0; i < pixels; ++i)
            for (size_t c = 0; c < 3; ++c) {
                double x = img.rgba[4 * i + c], delta = x - mean[3 * i + c];
                mean[3 * i + c] += delta / count;
                m2[3 * i + c] += delta * (x - mean[3 * i + c]);
            }
    }
    double noise() const {
        if (count < 2 || m2.empty()) return NAN;
        double sum = 0;
        for (double v : m2) sum += v / (count - 1);
        return std::sqrt(sum / double(m2.size()));
    }
};

std::string csv_text(const baseline_result& r) {
    std::string out = "variant,status,estimated_bytes,build_seconds,prepass_seconds,render_seconds,embree_bytes,"
                      "peak_rss_bytes,elements_total,elements_loaded,elements_stored,prototypes,instances,noise,"
                      "mean_rel_error,detail_contrast_ratio\n";
    for (const baseline_variant& v : r.variants) {
        const baseline_measure& m = v.measure;
        auto number = [](double x) { return std::isfinite(x) ? fmt("%.6g", x) : std::string(); };
        char line[512];
        std::snprintf(line, sizeof line, "%s,%s,%llu,%s,%s,%s,%llu,%llu,%llu,%llu,%llu,%llu,%llu,%s,%s,%s\n",
                      file_stem(v.kind), to_string(v.status), (unsigned long long)v.estimate.total(),
                      v.rendered() ? fmt("%.6f", m.build_seconds).c_str() : "",
                      v.rendered() ? fmt("%.6f", m.prepass_seconds).c_str() : "",
                      v.rendered() ? fmt("%.6f", m.render_seconds).c_str() : "", (unsigned long long)m.embree_bytes,
                      (unsigned long long)m.peak_rss_bytes, (unsigned long long)m.elements_total,
                      (unsigned long long)m.elements_loaded, (unsigned long long)m.elements_stored,
                      (unsigned long long)m.prototypes, (unsigned long long)m.instances, number(v.noise).c_str(),
                      v.compared ? number(v.vs_reference.mean_rel_error).c_str() : "",
                      v.compared ? number(v.vs_reference.detail_contrast_ratio).c_str() : "");
        out += line;
    }
    return out;
}

std::string table_text(const baseline_result& r) {
    std::string md = "| variant | status | estimate MiB | build s | render s | Embree MiB | peak RSS MiB | elements "
                     "drawn | elements held | prototypes / instances | noise | mean rel. error | detail contrast |\n"
                     "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const baseline_variant& v : r.variants) {
        const baseline_measure& m = v.measure;
        md += "| " + std::string(to_string(v.kind)) + " | " + (v.rendered() ? "rendered" : v.reason) + " | " +
              mib(v.estimate.total()) + " | ";
        if (v.rendered())
            md += fmt("%.2f", m.build_seconds + m.prepass_seconds) + " | " + fmt("%.2f", m.render_seconds) + " | " +
                  mib(m.embree_bytes) + " | " + mib(m.peak_rss_bytes) + " | " + std::to_string(m.elements_loaded) +
                  " | " + std::to_string(m.elements_stored) + " | " + std::to_string(m.prototypes) + " / " +
                  std::to_string(m.instances) + " | " + fmt("%.5f", v.noise) + " | ";
        else
            md += "- | - | - | - | - | - | - | - | ";
        md += v.compared ? fmt("%.3g", v.vs_reference.mean_rel_error) + " | " +
                               fmt("%.4f", v.vs_reference.detail_contrast_ratio) + " |\n"
                         : std::string("- | - |\n");
    }
    return md;
}

// Within this of 1, a ratio counts as even: timings on a shared machine,
// and noise estimated from a few seeds, vary by a few percent.
constexpr double even_margin = 0.05;

// "0.25 (4 times less)", "3.1 (3.1 times more)" or "0.99 (about the same)".
std::string ratio_words(double r, const char* less, const char* more) {
    if (!std::isfinite(r)) return "n/a";
    if (std::abs(r - 1) <= even_margin) return fmt("%.3g", r) + " (about the same)";
    if (r < 1) return fmt("%.3g", r) + " (" + fmt("%.3g", 1 / r) + " times " + less + ")";
    return fmt("%.3g", r) + " (" + fmt("%.3g", r) + " times " + more + ")";
}

// Pruned / other for a verdict: "wins", "loses" or "is even" (within even_margin).
const char* verdict(double r) {
    if (!std::isfinite(r)) return "cannot be compared";
    return r < 1 - even_margin ? "wins" : r > 1 + even_margin ? "loses" : "is even";
}

// The pruned variant against one unpruned one, in sentences.
std::string against(const baseline_variant& pruned, const baseline_variant& other) {
    std::string name = to_string(other.kind);
    std::string s = "- Pruned / " + name + ": estimated memory " +
                    ratio_words(ratio(double(pruned.estimate.total()), double(other.estimate.total())), "less",
                                "more");
    if (!other.rendered()) return s + "; the " + name + " variant was not rendered (" + other.reason + ").\n";
    const baseline_measure &p = pruned.measure, &o = other.measure;
    s += "; peak RSS " + ratio_words(ratio(double(p.peak_rss_bytes), double(o.peak_rss_bytes)), "less", "more") +
         "; Embree " + ratio_words(ratio(double(p.embree_bytes), double(o.embree_bytes)), "less", "more") +
         "; time (build and render) " + ratio_words(ratio(p.seconds(), o.seconds()), "faster", "slower") +
         " (build " + fmt("%.3g", ratio(p.build_seconds + p.prepass_seconds, o.build_seconds + o.prepass_seconds)) +
         ", render " + fmt("%.3g", ratio(p.render_seconds, o.render_seconds)) + "); noise " +
         ratio_words(ratio(pruned.noise, other.noise), "less", "more") + ".\n";
    return s;
}

std::string summary_text(const baseline_result& r) {
    std::string s;
    const baseline_variant *smallest = nullptr, *fastest = nullptr;
    for (const baseline_variant& v : r.variants) {
        if (!v.rendered()) continue;
        if (!smallest || v.measure.peak_rss_bytes < smallest->measure.peak_rss_bytes) smallest = &v;
        if (!fastest || v.measure.seconds() < fastest->measure.seconds()) fastest = &v;
    }
    if (smallest)
        s += "- Smallest: " + std::string(to_string(smallest->kind)) + " (peak RSS " +
             mib(smallest->measure.peak_rss_bytes) + " MiB). Fastest: " + to_string(fastest->kind) + " (" +
             fmt("%.2f", fastest->measure.seconds()) + " s build and render).\n";
    for (const baseline_variant& v : r.variants)
        if (!v.rendered())
            s += "- " + std::string(to_string(v.kind)) + ": " + v.reason + ", not rendered (estimate " +
                 gib(v.estimate.total()) + " GiB, budget " + gib(r.memory_budget) + " GiB).\n";
    const baseline_variant& pruned = r.variants[2];
    if (!pruned.rendered()) return s;
    for (int i : {1, 0})
        if (r.variants[size_t(i)].status != baseline_status::not_applicable) s += against(pruned, r.variants[size_t(i)]);
    if (pruned.compared)
        s += "- Pruned against the unpruned reference (" + std::string(to_string(r.variants[size_t(r.reference)].kind)) +
             ", the first seed of each): mean relative error " + fmt("%.3g", pruned.vs_reference.mean_rel_error) +
             ", detail contrast ratio " + fmt("%.4f", pruned.vs_reference.detail_contrast_ratio) + ".\n";

    // The verdict, against the best unpruned renderer that ran.
    const baseline_variant* best = nullptr;
    for (int i : {1, 0})
        if (!best && r.variants[size_t(i)].rendered()) best = &r.variants[size_t(i)];
    const baseline_variant& flat = r.variants[0];
    if (flat.status == baseline_status::over_budget)
        s += "- Pruning wins outright against the paper's renderer here: the flattened forest does not fit the "
             "budget, the pruned one does.\n";
    if (best) {
        const baseline_measure &p = pruned.measure, &b = best->measure;
        std::string name = to_string(best->kind);
        s += "- Against " + name + ": pruning " +
             verdict(ratio(double(p.peak_rss_bytes), double(b.peak_rss_bytes))) + " on memory (peak RSS), " +
             verdict(ratio(p.seconds(), b.seconds())) + " on time (build and render), and " +
             verdict(ratio(pruned.noise, best->noise)) + " on noise at equal samples.\n";
    }
    return s;
}

std::string markdown_text(const baseline_params& p, const baseline_result& r) {
    std::string md = "# Baseline: unpruned flattened, unpruned instanced, pruned\n\n";
    md += "Scene " + p.scene + " (" + std::to_string(r.objects) + " objects" +
          (r.varied ? ", with per-instance variation" : "") + "), " + std::to_string(r.width) + "x" +
          std::to_string(r.height) + " pixels, " + std::to_string(r.spp) + "x" + std::to_string(r.spp) +
          " samples per pixel, seeds " + std::to_string(p.seed) + " to " + std::to_string(p.seed + p.seeds - 1) +
          ", memory budget " + gib(r.memory_budget) + " GiB.\n\n";
    md += "- Unpruned, flattened: every object whole and its own world-space copy (the paper's renderer). "
          "Unpruned, instanced: every object whole, each file's geometry held once and drawn through Embree "
          "instances. Pruned: the scene as given.\n";
    md += "- Each render runs in a forked child process of its own (peak RSS from wait4 is its alone); times "
          "are the fastest seed's, memory the largest. Estimate: estimate_render_memory, checked against the "
          "budget before rendering.\n";
    md += "- Noise: the root mean square over pixels and RGB of the per-pixel standard deviation across the "
          "seeds (two seeds: |a - b| / sqrt(2)). Mean relative error and detail contrast: compare_images "
          "against the unpruned reference's first seed, the same seed.\n\n";
    md += r.table + "\n" + r.summary + "\nWhole run " + fmt("%.1f", r.wall_seconds) + " s.\n";
    return md;
}

}  // namespace

const char* to_string(baseline_kind kind) { return kind_names[size_t(kind)].name; }
const char* file_stem(baseline_kind kind) { return kind_names[size_t(kind)].stem; }

const char* to_string(baseline_status status) {
    constexpr enum_name<baseline_status> names[] = {{baseline_status::rendered, "rendered"},
                                                    {baseline_status::over_budget, "over budget"},
                                                    {baseline_status::not_applicable, "not applicable"},
                                                    {baseline_status::failed, "failed"}};
    return name_of(names, status);
}

void validate(const baseline_params& p) {
    if (p.scene.empty()) throw error("baseline: no scene given");
    if (p.dir.empty()) throw error("baseline: the output folder is empty");
    if (p.seeds < 2 || p.seeds > 100)
        throw error("baseline: seeds must be in [2, 100] (got " + std::to_string(p.seeds) + ")");
    if (p.threads < 0) throw error("baseline: threads must be >= 0 (got " + std::to_string(p.threads) + ")");
    if (p.width < 0 || p.height < 0 || p.width > 16384 || p.height > 16384)
        throw error("baseline: the image must be 1 to 16384 pixels each way (got " + std::to_string(p.width) + "x" +
                    std::to_string(p.height) + "; 0 keeps the scene's)");
    if (p.spp < 0 || p.spp > 64)
        throw error("baseline: spp must be in [1, 64] (got " + std::to_string(p.spp) + "; 0 keeps the scene's)");
}

baseline_result run_baseline(const baseline_params& p) {
    auto start = std::chrono::steady_clock::now();
    validate(p);
    if (!fs::is_regular_file(p.scene)) throw error(p.scene + ": no such file");
    render_scene scene = read_scene_json(p.scene);
    if (p.width > 0) scene.cam.width = p.width;
    if (p.height > 0) scene.cam.height = p.height;
    if (p.spp > 0) scene.settings.spp = p.spp;
    scene.settings.threads = p.threads;
    scene.settings.memory_budget = p.memory_budget > 0 ? p.memory_budget : default_memory_budget();

    fs::path dir = p.dir;
    fs::path parent = dir.parent_path();
    if (!parent.empty() && !fs::is_directory(parent))
        throw error(p.dir + ": folder '" + parent.string() + "' does not exist");
    std::error_code ec;
    fs::create_directory(dir, ec);
    if (!fs::is_directory(dir))
        throw error(p.dir + ": cannot create folder" + (ec ? ": " + ec.message() : std::string(": not a folder")));

    baseline_result result;
    result.memory_budget = scene.settings.memory_budget;
    result.width = scene.cam.width, result.height = scene.cam.height, result.spp = scene.settings.spp;
    result.objects = scene.objects.size();
    result.varied = std::any_of(scene.objects.begin(), scene.objects.end(),
                                [](const render_object& o) { return o.variation.any(); });

    // Every render first, each in its child: the parent reads images (and may
    // start threads doing so) only once nothing is forked any more.
    for (baseline_kind kind : all_kinds) {
        baseline_variant& v = result.variants.emplace_back();
        v.kind = kind;
        const render_scene vscene = variant_scene(scene, kind);
        v.estimate = estimate_render_memory(vscene, kind != baseline_kind::pruned);
        if (kind == baseline_kind::instanced && v.estimate.instances <= v.estimate.prototypes) {
            // Nothing shared: every prototype would have one instance.
            v.status = baseline_status::not_applicable;
            v.reason = result.varied ? "not applicable: varied instances are unique"
                                     : "not applicable: no two objects share a file";
        } else if (v.estimate.total() > result.memory_budget) {
            v.status = baseline_status::over_budget;
            v.reason = "over budget";
        } else {
            render_seeds(v, vscene, p, dir);
        }
        if (p.progress) p.progress(v, result.variants.size() - 1);
    }

    // The images: noise across the seeds, the first seed's PNG, and the
    // comparison with the reference (instanced, else flattened).
    std::vector<image> first(result.variants.size());
    for (size_t k = 0; k < result.variants.size(); ++k) {
        baseline_variant& v = result.variants[k];
        noise_accumulator noise;
        for (int i = 0; i < p.seeds; ++i) {
            std::string file = temp_image(dir, v.kind, i);
            if (v.rendered()) {
                image img = read_image(file);
                noise.add(img);
                if (i == 0) first[k] = std::move(img);
            }
            fs::remove(file, ec);
        }
        if (!v.rendered()) continue;
        v.noise = noise.noise();
        v.image = (dir / (std::string(file_stem(v.kind)) + ".png")).string();
        write_image(v.image, first[k]);
    }
    for (int k : {1, 0})
        if (result.reference < 0 && result.variants[size_t(k)].rendered()) result.reference = k;
    if (result.reference >= 0)
        for (size_t k = 0; k < result.variants.size(); ++k) {
            baseline_variant& v = result.variants[k];
            if (!v.rendered() || int(k) == result.reference) continue;
            v.vs_reference = compare_images(first[size_t(result.reference)], first[k]);
            v.compared = true;
        }

    result.wall_seconds = seconds_since(start);
    result.csv = csv_text(result);
    result.table = table_text(result);
    result.summary = summary_text(result);
    result.markdown = markdown_text(p, result);
    write_text_file((dir / "baseline.csv").string(), result.csv);
    write_text_file((dir / "baseline.md").string(), result.markdown);
    return result;
}

}  // namespace sprune
