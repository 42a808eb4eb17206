// sprune calibrate: measure a file's calibration table once, store it in the file.
#include <cstdio>

#include "commands.h"
#include "sprune/render/calibrate.h"
#include "sprune/file.h"

namespace sprune::cli {

void calibrate_into(const std::string& input, const std::string& output, const calibrate_params& params,
                    bool quiet) {
    calibrate_report report;
    calibration_table table = calibrate(input, params, &report);
    element_set set;
    write_params wp;
    {
        sprune_reader reader(input);
        wp.order = reader.info().order;
        wp.seed = reader.info().seed;
        wp.chunk_bytes = reader.info().chunk_bytes;
    }
    set = read_sprune(input);
    wp.calibration = &table;
    write_sprune(output, set, wp);
    if (report.clamped_factors > 0)
        std::fprintf(stderr,
                     "sprune: warning: %s: the area factor that matches the unpruned coverage is outside "
                     "[1/64, 64] for %llu of %llu levels and directions (u <= %.4g); stored clamped, so "
                     "renders at those u do not match its coverage\n",
                     input.c_str(), (unsigned long long)report.clamped_factors,
                     (unsigned long long)report.solved_factors, report.clamped_largest_u);
    if (!quiet) {
        sprune_reader written(output);
        std::printf("%s: calibrated in %.1f s (%zu levels down to u = %.4g, %zu directions, %llu builds, %.3g M rays); "
                    "wrote %s (calibration %llu bytes, %.2f%% of the file)\n",
                    input.c_str(), report.seconds, table.level_count(), double(table.levels.back()),
                    table.direction_count(), (unsigned long long)report.builds, double(report.rays) * 1e-6,
                    output.c_str(), (unsigned long long)written.info().calibration_bytes,
                    100.0 * double(written.info().calibration_bytes) / double(written.info().file_bytes));
    }
}

void add_calibrate(CLI::App& command) {
    CLI::App* c = &command;
    auto p = std::make_shared<calibrate_params>();
    auto input = std::make_shared<std::string>();
    auto output = std::make_shared<std::string>();
    c->add_option("input", *input, ".sprune file")->required();
    c->add_option("-o,--output", *output,
                  "output .sprune file (default: the input, replaced atomically by the calibrated file)");
    add_calibrate_flags(*c, *p);
    c->callback([=] { calibrate_into(*input, output->empty() ? *input : *output, *p, false); });
}

}  // namespace sprune::cli
