// sprune calibrate: measure a file's calibration table once, store it in the file.
#include <cstdio>

#include "commands.h"
#include "sprune/file.h"
#include "sprune/render/calibrate.h"
#include "sprune/text_file.h"

namespace sprune::cli {

calibrated_file calibrate_into(const std::string& measured, const std::string& name, const element_set& set,
                               write_params wp, output_file& output, const std::string& output_path,
                               const calibrate_params& params, bool quiet) {
    calibrate_report report;
    calibration_table table;
    try {
        table = calibrate(measured, params, &report);
    } catch (const error& e) {
        // A staged file's errors name the file being made, not its temporary.
        std::string message = e.what();
        if (measured != name)
            for (size_t at; (at = message.find(measured)) != std::string::npos;) message.replace(at, measured.size(), name);
        throw error(message);
    }
    wp.calibration = &table;
    write_sprune(output, output_path, set, wp);
    output.commit();
    if (report.clamped_factors > 0)
        std::fprintf(stderr,
                     "sprune: warning: %s: the area factor that matches the unpruned coverage is outside "
                     "[1/64, 64] for %llu of %llu levels and directions (u <= %.4g); stored clamped, so "
                     "renders at those u do not match its coverage\n",
                     name.c_str(), (unsigned long long)report.clamped_factors,
                     (unsigned long long)report.solved_factors, report.clamped_largest_u);
    calibrated_file written;
    written.seconds = report.seconds;
    written.levels = table.level_count();
    written.directions = table.direction_count();
    {
        sprune_reader reader(output_path);
        written.calibration_bytes = reader.info().calibration_bytes;
        written.file_bytes = reader.info().file_bytes;
    }
    if (!quiet)
        std::printf("%s: calibrated in %.1f s (%zu levels down to u = %.4g, %zu directions, %llu builds, %.3g M rays); "
                    "wrote %s (calibration %llu bytes, %.2f%% of the file)\n",
                    name.c_str(), report.seconds, table.level_count(), double(table.levels.back()),
                    table.direction_count(), (unsigned long long)report.builds, double(report.rays) * 1e-6,
                    output_path.c_str(), (unsigned long long)written.calibration_bytes,
                    100.0 * double(written.calibration_bytes) / double(written.file_bytes));
    return written;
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
    c->callback([=] {
        write_params wp;
        {
            sprune_reader reader(*input);
            wp.order = reader.info().order;
            wp.seed = reader.info().seed;
            wp.chunk_bytes = reader.info().chunk_bytes;
        }
        const element_set set = read_sprune(*input);
        const std::string& path = output->empty() ? *input : *output;
        output_file file(path);
        calibrate_into(*input, *input, set, wp, file, path, *p, false);
    });
}

}  // namespace sprune::cli
