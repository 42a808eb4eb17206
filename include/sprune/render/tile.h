// sprune: a frame split into tiles, each rendered on its own (a farm's
// task), and the tiles put back together.
//
// A frame of W x H pixels in N tiles is a grid of C columns and R rows,
// C R = N, the factorisation whose tiles are nearest to square (the
// smallest |log((W / C) / (H / R))|; N prime: N x 1 or 1 x N). Tile I of N
// (1-based) is column (I - 1) % C, row (I - 1) / C, in reading order; its
// columns are [floor(c W / C), floor((c + 1) W / C)), its rows likewise.
// A tile's pixels are the same bits as the whole frame's (render.h's
// render_settings::tile): each pixel's samples come from (seed, pixel
// index in the frame), and pruning is planned for the whole frame.
//
// A rendered tile is an image holding its own pixels (EXR: linear float,
// bit for bit) and a JSON sidecar beside it (tile_record) that says where
// it goes; assemble_tiles checks a set of them and merges them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sprune/render/image.h"
#include "sprune/scene.h"  // pixel_rect

namespace sprune {

// Tile `index` (1-based) of `count`.
struct tile_spec {
    int index = 1, count = 1;
};

// "I/N" with 1 <= I <= N, N >= 1 (at most 65536). Throws error "--tile: ..."
// for anything else ("0/4", "5/4", "x/y", "3").
tile_spec parse_tile(const std::string& text);

// The grid's columns and rows for count tiles of a width x height frame.
struct tile_grid {
    int columns = 1, rows = 1;
};
tile_grid grid_for(int width, int height, int count);

// Tile t's rectangle of a width x height frame. Throws error where the
// frame has fewer columns or rows than the grid (a tile would be empty).
pixel_rect tile_rect(int width, int height, tile_spec t);

// What a tile's sidecar says: which tile of which frame, rendered from
// what. scene_hash is scene_file_hash of the scene it was rendered from.
struct tile_record {
    tile_spec tile;
    pixel_rect rect;
    int frame_width = 0, frame_height = 0;
    int64_t frame = 0;  // the frame number (a still scene: 0)
    uint64_t seed = 0;
    int spp = 0;
    std::string scene_hash;
    std::string image;  // the tile's image, as a path relative to the sidecar's folder
};

// 16 hex digits of the XXH3-64 hash of the file's bytes (the hash the .sprune
// file's checksums use). Throws error naming the file where it cannot be read.
std::string scene_file_hash(const std::string& path);

// The sidecar's name for a tile image: IMAGE with its extension replaced by ".json".
std::string tile_sidecar_path(const std::string& image_path);
// Writes record's JSON to path (atomically). Throws error.
void write_tile_record(const std::string& path, const tile_record& record);
// Reads a sidecar; throws error "PATH: ..." for a missing or malformed one.
tile_record read_tile_record(const std::string& path);

// The frame made of the tiles of one frame: every sidecar must name the
// same frame (size, frame number, seed, spp, scene hash, tile count), the
// tiles must be each index 1..N once, their rectangles the grid's, and each
// image of its rectangle's size. Throws error in one line otherwise: which
// tile is missing, given twice, or does not match the first, and how.
// sidecars are paths of sidecar files (their images are read beside them).
image assemble_tiles(const std::vector<std::string>& sidecars);

}  // namespace sprune
