// sprune: small text outputs (tables, scenes, plots' scripts), written atomically.
#pragma once

#include <string>

namespace sprune {

// Writes text to path through a temporary file beside it, fsync and rename:
// path is either the old file or the complete new one. Throws error naming
// the path, and leaves no temporary file, on failure.
void write_text_file(const std::string& path, const std::string& text);

// Creates the folder dir and its parents where missing. Throws error
// "DIR: cannot create folder: WHY" when that fails or dir is not a folder.
void create_output_folder(const std::string& dir);

}  // namespace sprune
