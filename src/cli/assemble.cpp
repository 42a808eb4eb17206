// sprune assemble: the tiles of `sprune render --tile` merged into frames.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>

#include "commands.h"
#include "sprune/render/sequence.h"
#include "sprune/render/tile.h"

namespace sprune::cli {

void add_assemble(CLI::App& command) {
    CLI::App* c = &command;
    auto inputs = std::make_shared<std::vector<std::string>>();
    auto output = std::make_shared<std::string>();
    c->add_option("tiles", *inputs,
                  "a folder of tiles (every .json sidecar in it), or the tiles' sidecars (IMAGE.json, written "
                  "beside each tile by sprune render --tile)")
        ->required();
    c->add_option("-o,--output", *output,
                  "the frame (.exr, .png); tiles of several frames need a frame number pattern such as "
                  "out/frame.%04d.png")
        ->required();
    c->callback([inputs, output] {
        namespace fs = std::filesystem;
        std::vector<std::string> sidecars;
        for (const std::string& in : *inputs) {
            std::error_code ec;
            if (fs::is_directory(in, ec)) {
                std::vector<std::string> found;
                for (const fs::directory_entry& e : fs::directory_iterator(in, ec))
                    if (e.path().extension() == ".json") found.push_back(e.path().string());
                if (ec) throw error(in + ": cannot list the folder: " + ec.message());
                if (found.empty()) throw error(in + ": no tile sidecars (.json) in the folder");
                std::sort(found.begin(), found.end());
                sidecars.insert(sidecars.end(), found.begin(), found.end());
            } else {
                sidecars.push_back(in);
            }
        }
        // Grouped by frame: each frame is assembled on its own.
        std::map<int64_t, std::vector<std::string>> frames;
        for (const std::string& s : sidecars) frames[read_tile_record(s).frame].push_back(s);
        const bool pattern = is_frame_pattern(*output);
        if (frames.size() > 1 && !pattern)
            throw error("the tiles are of " + std::to_string(frames.size()) + " frames (" +
                        std::to_string(frames.begin()->first) + " to " + std::to_string(frames.rbegin()->first) +
                        "): -o needs a frame number pattern such as out/frame.%04d.png (got '" + *output + "')");
        for (const auto& [frame, of_frame] : frames) {
            const std::string path = pattern ? frame_file_name(*output, frame) : *output;
            const std::string parent = fs::path(path).parent_path().string();
            if (!parent.empty() && !fs::is_directory(parent)) throw error(path + ": folder '" + parent + "' does not exist");
            write_image(path, assemble_tiles(of_frame));
            std::printf("frame %lld: %zu tiles; wrote %s\n", (long long)frame, of_frame.size(), path.c_str());
        }
    });
}

}  // namespace sprune::cli
