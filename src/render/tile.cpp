// A frame's tiles (sprune/render/tile.h): the grid, the sidecars, and
// putting the tiles back together.
#include "sprune/render/tile.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <xxhash.h>

#include "sprune/text_file.h"

namespace sprune {

namespace {

constexpr int most_tiles = 65536;

std::string rect_text(const pixel_rect& r) {
    return std::to_string(r.width) + "x" + std::to_string(r.height) + " at " + std::to_string(r.x) + "," +
           std::to_string(r.y);
}

}  // namespace

tile_spec parse_tile(const std::string& text) {
    const size_t slash = text.find('/');
    tile_spec t;
    if (slash == std::string::npos || !parse_whole(std::string_view(text).substr(0, slash), t.index) ||
        !parse_whole(std::string_view(text).substr(slash + 1), t.count))
        throw error("--tile: expected I/N, tile I of N (1-based), got '" + text + "'");
    if (t.count < 1 || t.count > most_tiles)
        throw error("--tile " + text + ": N must be in [1, " + std::to_string(most_tiles) + "]");
    if (t.index < 1 || t.index > t.count)
        throw error("--tile " + text + ": I must be in [1, " + std::to_string(t.count) + "] (tiles count from 1)");
    return t;
}

tile_grid grid_for(int width, int height, int count) {
    tile_grid best{count, 1};
    double best_skew = INFINITY;
    for (int columns = 1; columns <= count; ++columns) {
        if (count % columns != 0) continue;
        const int rows = count / columns;
        const double skew = std::fabs(std::log((double(width) / columns) / (double(height) / rows)));
        if (skew < best_skew) best_skew = skew, best = {columns, rows};
    }
    return best;
}

pixel_rect tile_rect(int width, int height, tile_spec t) {
    const tile_grid g = grid_for(width, height, t.count);
    if (g.columns > width || g.rows > height)
        throw error("--tile " + std::to_string(t.index) + "/" + std::to_string(t.count) + ": a " +
                    std::to_string(width) + "x" + std::to_string(height) + " frame cannot hold a grid of " +
                    std::to_string(g.columns) + "x" + std::to_string(g.rows) + " tiles");
    const int c = (t.index - 1) % g.columns, r = (t.index - 1) / g.columns;
    auto edge = [](int64_t i, int64_t size, int64_t parts) { return int(i * size / parts); };
    pixel_rect rect;
    rect.x = edge(c, width, g.columns);
    rect.y = edge(r, height, g.rows);
    rect.width = edge(c + 1, width, g.columns) - rect.x;
    rect.height = edge(r + 1, height, g.rows) - rect.y;
    return rect;
}

std::string scene_file_hash(const std::string& path) {
    const std::string bytes = read_regular_file(path);
    char text[17];
    std::snprintf(text, sizeof text, "%016llx", (unsigned long long)XXH3_64bits(bytes.data(), bytes.size()));
    return text;
}

std::string tile_sidecar_path(const std::string& image_path) {
    return std::filesystem::path(image_path).replace_extension(".json").string();
}

void write_tile_record(const std::string& path, const tile_record& r) {
    nlohmann::json j = {{"tile", r.tile.index},
                        {"tiles", r.tile.count},
                        {"rect", {r.rect.x, r.rect.y, r.rect.width, r.rect.height}},
                        {"frame_size", {r.frame_width, r.frame_height}},
                        {"frame", r.frame},
                        {"seed", r.seed},
                        {"spp", r.spp},
                        {"scene_hash", r.scene_hash},
                        {"image", r.image}};
    write_text_file(path, j.dump(2) + "\n");
}

tile_record read_tile_record(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw error(path + ": no such file");
    tile_record r;
    try {
        const nlohmann::json j = nlohmann::json::parse(read_regular_file(path));
        r.tile = {j.at("tile").get<int>(), j.at("tiles").get<int>()};
        const auto rect = j.at("rect").get<std::vector<int>>();
        const auto size = j.at("frame_size").get<std::vector<int>>();
        if (rect.size() != 4 || size.size() != 2) throw error("rect needs 4 numbers and frame_size 2");
        r.rect = {rect[0], rect[1], rect[2], rect[3]};
        r.frame_width = size[0], r.frame_height = size[1];
        r.frame = j.at("frame").get<int64_t>();
        r.seed = j.at("seed").get<uint64_t>();
        r.spp = j.at("spp").get<int>();
        r.scene_hash = j.at("scene_hash").get<std::string>();
        r.image = j.at("image").get<std::string>();
    } catch (const nlohmann::json::exception& e) {
        throw error(path + ": not a tile sidecar: " + e.what());
    } catch (const error& e) {
        throw error(path + ": not a tile sidecar: " + e.what());
    }
    if (r.tile.count < 1 || r.tile.index < 1 || r.tile.index > r.tile.count || r.frame_width < 1 ||
        r.frame_height < 1 || r.image.empty())
        throw error(path + ": not a tile sidecar: tile, tiles, frame_size or image out of range");
    return r;
}

image assemble_tiles(const std::vector<std::string>& sidecars) {
    if (sidecars.empty()) throw error("no tiles to assemble");
    std::vector<tile_record> records;
    records.reserve(sidecars.size());
    for (const std::string& s : sidecars) records.push_back(read_tile_record(s));
    const tile_record& first = records.front();
    std::map<int, size_t> by_index;
    for (size_t i = 0; i < records.size(); ++i) {
        const tile_record& r = records[i];
        auto differs = [&](const std::string& what, const std::string& mine, const std::string& theirs) {
            throw error(sidecars[i] + ": " + what + " " + mine + " does not match " + sidecars[0] + "'s " + theirs);
        };
        if (r.frame_width != first.frame_width || r.frame_height != first.frame_height)
            differs("frame size", std::to_string(r.frame_width) + "x" + std::to_string(r.frame_height),
                    std::to_string(first.frame_width) + "x" + std::to_string(first.frame_height));
        if (r.tile.count != first.tile.count)
            differs("tile count", std::to_string(r.tile.count), std::to_string(first.tile.count));
        if (r.frame != first.frame) differs("frame", std::to_string(r.frame), std::to_string(first.frame));
        if (r.seed != first.seed) differs("seed", std::to_string(r.seed), std::to_string(first.seed));
        if (r.spp != first.spp) differs("spp", std::to_string(r.spp), std::to_string(first.spp));
        if (r.scene_hash != first.scene_hash) differs("scene hash", r.scene_hash, first.scene_hash);
        const pixel_rect expected = tile_rect(r.frame_width, r.frame_height, r.tile);
        if (!(r.rect == expected))
            throw error(sidecars[i] + ": tile " + std::to_string(r.tile.index) + "/" + std::to_string(r.tile.count) +
                        " covers " + rect_text(r.rect) + ", not the grid's " + rect_text(expected));
        auto [it, added] = by_index.emplace(r.tile.index, i);
        if (!added)
            throw error(sidecars[i] + ": tile " + std::to_string(r.tile.index) + "/" + std::to_string(r.tile.count) +
                        " is given twice (also " + sidecars[it->second] + ")");
    }
    for (int t = 1; t <= first.tile.count; ++t)
        if (!by_index.count(t))
            throw error("tile " + std::to_string(t) + "/" + std::to_string(first.tile.count) + " of frame " +
                        std::to_string(first.frame) + " is missing (" + std::to_string(records.size()) + " of " +
                        std::to_string(first.tile.count) + " given)");
    image frame(first.frame_width, first.frame_height);
    for (size_t i = 0; i < records.size(); ++i) {
        const tile_record& r = records[i];
        const std::string path = (std::filesystem::path(sidecars[i]).parent_path() / r.image).string();
        std::error_code ec;
        if (!std::filesystem::exists(path, ec)) throw error(path + ": no such file (the image of " + sidecars[i] + ")");
        image tile;
        try {
            tile = read_image(path);
        } catch (const error& e) {
            std::string message = e.what();
            for (char& c : message)
                if (c == '\n') c = ' ';
            throw error(message);
        }
        if (tile.width != r.rect.width || tile.height != r.rect.height)
            throw error(path + ": " + std::to_string(tile.width) + "x" + std::to_string(tile.height) +
                        " pixels, but its sidecar's tile is " + rect_text(r.rect));
        if (i == 0) frame.opaque = tile.opaque;
        if (tile.opaque != frame.opaque)
            throw error(path + ": " + (tile.opaque ? "opaque" : "transparent") + ", unlike " + sidecars[0] + "'s image");
        for (int y = 0; y < tile.height; ++y)
            std::copy(tile.pixel(0, y), tile.pixel(0, y) + 4 * size_t(tile.width), frame.pixel(r.rect.x, r.rect.y + y));
    }
    return frame;
}

}  // namespace sprune
