#include "calibrated_file.h"

#include "sprune/text_file.h"

namespace sprune::lab_detail {

calibrate_report write_calibrated_sprune(const std::string& path, const element_set& set, const write_params& params) {
    // As prepare stages it: written into the destination's temporary,
    // measured there and rewritten in it with the table (always larger),
    // then committed once, so a failed calibration leaves no plant without
    // its table behind.
    output_file staged(path);
    write_sprune(staged, path, set, params);
    calibrate_report report;
    calibration_table table = calibrate(staged.temp_path(), calibrate_params{}, &report);
    write_params with_table = params;
    with_table.calibration = &table;
    write_sprune(staged, path, set, with_table);
    staged.commit();
    return report;
}

}  // namespace sprune::lab_detail
