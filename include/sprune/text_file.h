// sprune: whole-file outputs (tables, scenes, plots' scripts, PLY, OBJ and
// glTF meshes), written atomically.
#pragma once

#include <string>

namespace sprune {

// Writes the bytes of text (any bytes: text or binary) to path through a
// temporary file beside it (PATH.tmp.XXXXXX, made by mkstemp: a name no one
// can plant a symlink at), fsync, rename, fsync of the folder: path is
// either the old file or the complete new one. Throws error naming the
// path, and leaves no temporary file, on failure.
void write_text_file(const std::string& path, const std::string& text);

// Creates the folder dir and its parents where missing. Throws error
// "DIR: cannot create folder: WHY" when that fails or dir is not a folder.
void create_output_folder(const std::string& dir);

}  // namespace sprune
