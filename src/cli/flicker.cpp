// sprune flicker: the popping a pruned sequence adds, against the unpruned one.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "sprune/render/flicker.h"
#include "sprune/lab/plots.h"
#include "sprune/text_file.h"

namespace sprune::cli {

namespace {

namespace fs = std::filesystem;

// A folder's images, sorted by file name; hidden files (a writer's
// temporaries among them) are not frames.
std::vector<fs::path> frames_in(const std::string& dir) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) throw error(dir + ": no such folder");
    std::vector<fs::path> files;
    for (const fs::directory_entry& entry : fs::directory_iterator(dir, ec)) {
        std::string name = entry.path().filename().string();
        std::string ext = entry.path().extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
        bool image_file = ext == ".exr" || ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".hdr" ||
                          ext == ".jpg" || ext == ".jpeg";
        if (image_file && name[0] != '.' && entry.is_regular_file(ec)) files.push_back(entry.path());
    }
    if (ec) throw error(dir + ": cannot list: " + ec.message());
    if (files.empty()) throw error(dir + ": no images (.exr, .png, .tif, .hdr, .jpg)");
    std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
        return a.filename().string() < b.filename().string();
    });
    return files;
}

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

void check_parent(const std::string& file, const char* flag) {
    std::string parent = fs::path(file).parent_path().string();
    if (!parent.empty() && !fs::is_directory(parent))
        throw error(std::string(flag) + " " + file + ": folder '" + parent + "' does not exist");
}

}  // namespace

void add_flicker(CLI::App& command) {
    CLI::App* c = &command;
    struct flags {
        std::string ref_dir, test_dir, csv, plot;
        bool json = false;
    };
    auto f = std::make_shared<flags>();
    c->add_option("refdir", f->ref_dir, "the reference sequence's folder (unpruned)")->required();
    c->add_option("testdir", f->test_dir, "the test sequence's folder (pruned), as many frames of the same size")
        ->required();
    c->add_flag("--json", f->json, "print as JSON, every frame's numbers included");
    c->add_option("--csv", f->csv, "write the per-frame mean_rel_error and change as CSV");
    c->add_option("--plot", f->plot, "draw them with gnuplot to this PNG (its script beside it, .gp)");
    c->callback([f] {
        std::vector<fs::path> ref = frames_in(f->ref_dir), test = frames_in(f->test_dir);
        if (ref.size() != test.size())
            throw error(f->ref_dir + " has " + std::to_string(ref.size()) + " frames, " + f->test_dir + " " +
                        std::to_string(test.size()) + ": they are matched by sorted file name");
        if (!f->csv.empty()) check_parent(f->csv, "--csv");
        if (!f->plot.empty()) {
            check_parent(f->plot, "--plot");
            if (fs::path(f->plot).extension() != ".png") throw error("--plot " + f->plot + ": expected a .png file");
        }
        flicker_accumulator acc;
        std::vector<std::string> ref_names, test_names;
        for (size_t i = 0; i < ref.size(); ++i) {
            try {
                acc.add(read_image_one_line(ref[i].string()), read_image_one_line(test[i].string()));
            } catch (const error& e) {
                throw error(ref[i].string() + " and " + test[i].string() + ": " + e.what());
            }
            ref_names.push_back(ref[i].filename().string());
            test_names.push_back(test[i].filename().string());
        }
        flicker_result r = acc.result();
        if (!f->csv.empty()) write_text_file(f->csv, flicker_csv(r, ref_names, test_names));
        if (!f->plot.empty()) plot_flicker(r, f->plot, f->test_dir + " against " + f->ref_dir);
        if (f->json) {
            nlohmann::json errors = nlohmann::json::array(), change = nlohmann::json::array();
            for (double v : r.mean_rel_error) errors.push_back(number(v));
            for (double v : r.change) change.push_back(number(v));
            nlohmann::json j = {{"reference", f->ref_dir}, {"test", f->test_dir},
                                {"frames", r.frames},      {"width", r.width},
                                {"height", r.height},      {"flicker", number(r.flicker)},
                                {"rms_change", number(r.rms_change)}, {"ref_mean_y", number(r.ref_mean_y)},
                                {"mean_rel_error", errors}, {"change", change}};
            std::printf("%s\n", j.dump(2).c_str());
            return;
        }
        size_t worst = 0;
        for (size_t i = 1; i < r.mean_rel_error.size(); ++i)
            if (!(r.mean_rel_error[i] <= r.mean_rel_error[worst])) worst = i;
        std::printf("%-20s %d (%dx%d)\n", "frames", r.frames, r.width, r.height);
        std::printf("%-20s %.6g\n", "flicker", r.flicker);
        std::printf("%-20s %.6g\n", "rms_change", r.rms_change);
        std::printf("%-20s %.6g\n", "ref_mean_y", r.ref_mean_y);
        std::printf("%-20s %.6g (frame %zu, %s)\n", "max mean_rel_error", r.mean_rel_error[worst], worst + 1,
                    test_names[worst].c_str());
    });
}

}  // namespace sprune::cli
