// sprune: images. Linear, float RGBA (alpha = coverage), row-major, top row first.
#pragma once

#include <string>
#include <vector>

#include "sprune/common.h"

namespace sprune {

struct image {
    int width = 0, height = 0;
    // 4 * width * height. Colour is associated (premultiplied) with alpha: the
    // renderer's RGB is the mean of all samples, misses included, over a black
    // background. PNG files store unassociated colour; OpenImageIO converts.
    std::vector<float> rgba;

    image() = default;
    image(int w, int h) : width(w), height(h), rgba(size_t(4) * size_t(w) * size_t(h), 0.0f) {}
    float* pixel(int x, int y) { return &rgba[4 * (size_t(y) * size_t(width) + size_t(x))]; }
    const float* pixel(int x, int y) const { return &rgba[4 * (size_t(y) * size_t(width) + size_t(x))]; }
};

// By the file's extension: .exr writes linear 32-bit float RGBA;
// .png writes 8-bit sRGB RGBA. Atomic (temporary file, then rename).
// Throws error naming the file.
void write_image(const std::string& path, const image& img);
// Reads any format OpenImageIO reads; 8-bit formats are taken as sRGB and
// decoded to linear. Images with 3 channels get alpha 1. Throws error.
image read_image(const std::string& path);
// Whether the bytes are a whole PNG stream: the signature, then chunks whose
// lengths fit, ending with IEND and nothing after it. A program that ignores
// its write errors (gnuplot on a full disk) leaves a truncated one.
bool is_complete_png(const std::string& bytes);

}  // namespace sprune
