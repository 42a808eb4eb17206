// sprune prepare: mesh -> elements -> reverse pruning order -> .sprune, and
// its calibration table measured (unless --no-calibrate).
#include <chrono>
#include <cmath>
#include <cstdio>

#include "commands.h"
#include "programs.h"
#include "sprune/pipeline.h"

namespace sprune::cli {

void add_prepare(CLI::App& command) {
    CLI::App* c = &command;
    auto p = std::make_shared<prepare_params>();
    auto input = std::make_shared<std::string>();
    auto output = std::make_shared<std::string>();
    auto order = std::make_shared<std::string>(to_string(p->order));
    auto mode = std::make_shared<std::string>(to_string(p->mode));
    auto json = std::make_shared<bool>(false);
    auto calibrate = std::make_shared<bool>(true);
    auto cp = std::make_shared<calibrate_params>();
    c->add_option("input", *input, "mesh (.ply, .obj, .gltf or .glb)")->required();
    c->add_option("-o,--output", *output, "output .sprune file")->required();
    c->add_option("--order", *order, name_list(order_method_names))->capture_default_str();
    c->add_option("--seed", p->seed, "random seed of the order")->capture_default_str();
    c->add_option("--type", p->type, "type name of the elements (leaf, grass, ...)")->capture_default_str();
    c->add_option("--scale-mode", *mode, name_list(scale_mode_names))->capture_default_str();
    c->add_option("--weld", p->weld, "merge vertices closer than this before finding elements")
        ->capture_default_str();
    auto curve = std::make_shared<std::string>("auto");
    CLI::Option* width = c->add_option("--width", p->width, "strands (a mesh's lines): the width of every point, where the file has none");
    c->add_option("--curve", *curve,
                  "strands: linear (polylines), bspline (cubic B-splines of the points) or auto (the file's: "
                  "sprune's exports mark B-splines; else linear)")
        ->capture_default_str();
    c->add_option("--strand-type", p->strand_type, "strands: their type name (hair, fur, grass, ...)")
        ->capture_default_str();
    c->add_flag("--json", *json, "print statistics as JSON");
    CLI::Option* no_calibrate =
        c->add_flag("--no-calibrate{false}", *calibrate,
                    "do not measure the calibration table (sprune calibrate): renders then run the "
                    "unpruned pre-passes or the formula");
    add_calibrate_flags(*c, *cp);
    for (const char* tuning : {"--directions", "--resolution", "--calibrate-threads"})
        no_calibrate->excludes(c->get_option(tuning));
    c->callback([=] {
        // Calibrating is the renderer's (Embree): this program hands the
        // whole command to sprune-calibrate before it does anything.
        if (*calibrate) run_in(program::calibrate, "prepare (without --no-calibrate)");
        p->order = parse_order_method(*order);
        p->mode = parse_scale_mode(*mode);
        if (!(p->weld >= 0)) throw error("--weld must be >= 0");
        if (p->type.empty() || p->type.size() > 31) throw error("--type must be 1 to 31 characters");
        if (p->strand_type.empty() || p->strand_type.size() > 31)
            throw error("--strand-type must be 1 to 31 characters");
        if (width->count() > 0 && !(std::isfinite(p->width) && p->width > 0))
            throw error("--width must be finite and > 0 (got " + short_number(p->width) + ")");
        if (*curve == "linear" || *curve == "bspline")
            p->curve = parse_element_kind(*curve);
        else if (*curve != "auto")
            throw error("--curve must be auto, linear or bspline (got '" + *curve + "')");
        prepare_stats s;
        calibrated_file calibrated;
        if (*calibrate) {
            // The file without its table is written to the output's
            // temporary, measured there, and rewritten in it with the table
            // before the rename: a failure or an interrupt leaves the old
            // output as it was, and the disk holds one copy at a time.
            refuse_overwrite(*input, *output);
            const element_set set = prepare_mesh_file(*input, *p, &s);
            const write_params wp{p->order, p->seed};
            output_file staged(*output);
            const auto start = std::chrono::steady_clock::now();
            write_sprune(staged, *output, set, wp);
            s.write_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            calibrated = calibrate_into(staged.temp_path(), *output, set, wp, staged, *output, *cp, true);
        } else {
            s = prepare_file(*input, *output, *p);
        }
        if (s.zero_area_skipped > 0)
            std::fprintf(stderr,
                         "sprune: warning: %s: skipped %llu elements of zero or overflowing area "
                         "(they draw nothing)\n",
                         input->c_str(), (unsigned long long)s.zero_area_skipped);
        if (*json) {
            nlohmann::json j = {{"faces", s.faces_read},
                                {"lines", s.lines_read},
                                {"elements", s.elements},
                                {"zero_area_skipped", s.zero_area_skipped},
                                {"import_seconds", s.import_seconds},
                                {"elements_seconds", s.elements_seconds},
                                {"order_seconds", s.order_seconds},
                                {"write_seconds", s.write_seconds},
                                {"calibrate_seconds", calibrated.seconds},
                                {"calibration_bytes", calibrated.calibration_bytes}};
            std::printf("%s\n", j.dump(2).c_str());
        } else {
            if (s.lines_read > 0)
                std::printf("%s: %llu lines, %llu strands found; wrote %s (%s order", input->c_str(),
                            (unsigned long long)s.lines_read, (unsigned long long)s.elements, output->c_str(),
                            order->c_str());
            else
                std::printf("%s: %llu faces, %llu elements found; wrote %s (%s order", input->c_str(),
                            (unsigned long long)s.faces_read, (unsigned long long)s.elements, output->c_str(),
                            order->c_str());
            if (*calibrate)
                std::printf("; calibrated in %.1f s, %zu levels and %zu directions: %llu bytes, %.2f%% of the file",
                            calibrated.seconds, calibrated.levels, calibrated.directions,
                            (unsigned long long)calibrated.calibration_bytes,
                            100.0 * double(calibrated.calibration_bytes) / double(calibrated.file_bytes));
            std::printf(")\n");
        }
    });
}

}  // namespace sprune::cli
