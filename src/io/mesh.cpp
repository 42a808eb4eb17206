// Mesh reader dispatch by file extension.
#include "sprune/mesh.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <string>

namespace sprune {

mesh read_mesh(const std::string& path) {
    const size_t slash = path.rfind('/');
    const size_t dot = path.rfind('.');
    std::string extension;
    if (dot != std::string::npos && (slash == std::string::npos || dot > slash))
        extension = path.substr(dot);
    std::string lower = extension;
    std::transform(lower.begin(), lower.end(), lower.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) throw error(path + ": not a regular file");
    if (lower == ".ply") return read_ply(path);
    if (lower == ".obj") return read_obj(path);
    throw error(path + ": unsupported mesh format '" + extension + "' (expected .ply or .obj)");
}

}  // namespace sprune
