// Internal: the lab's experiments render their plants on the renderer's
// defaults, which take their corrections from the file's calibration table
// (docs/calibration.md): each writes its plant calibrated.
#pragma once

#include <string>

#include "sprune/elements.h"
#include "sprune/file.h"
#include "sprune/render/calibrate.h"

namespace sprune::lab_detail {

// Writes set to path with its calibration table, measured with `sprune
// calibrate`'s defaults, atomically: path is either the old file or the
// calibrated one. Returns the calibration's report (its seconds: the
// measurement alone).
calibrate_report write_calibrated_sprune(const std::string& path, const element_set& set, const write_params& params);

}  // namespace sprune::lab_detail
