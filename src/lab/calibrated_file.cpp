#include "calibrated_file.h"

namespace sprune::lab_detail {

calibrate_report write_calibrated_sprune(const std::string& path, const element_set& set, const write_params& params) {
    write_sprune(path, set, params);
    calibrate_report report;
    calibration_table table = calibrate(path, calibrate_params{}, &report);
    write_params with_table = params;
    with_table.calibration = &table;
    write_sprune(path, set, with_table);
    return report;
}

}  // namespace sprune::lab_detail
