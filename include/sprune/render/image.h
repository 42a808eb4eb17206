// sprune: images. Linear, float RGBA (alpha = coverage), row-major, top row first.
//
// What a pixel's colour holds depends on whether a background was drawn:
// - transparent (opaque = false, no background): the hits alone, associated
//   (premultiplied) with alpha, as if over black;
// - opaque (a background drawn): the hits and, for the missed samples, the
//   background: the picture is opaque, and alpha is only the coverage, kept
//   for the metrics' mask.
// Files follow each format's definition (write_image): a reader that
// composites a file over its background shows the render, with no fringe.
#pragma once

#include <string>
#include <vector>

#include "sprune/common.h"

namespace sprune {

struct image {
    int width = 0, height = 0;
    // 4 * width * height: the mean of a pixel's samples, a miss counting as
    // the background (black when transparent); alpha the fraction that hit.
    std::vector<float> rgba;
    bool opaque = false;  // the colour is over a drawn background

    image() = default;
    image(int w, int h) : width(w), height(h), rgba(size_t(4) * size_t(w) * size_t(h), 0.0f) {}
    float* pixel(int x, int y) { return &rgba[4 * (size_t(y) * size_t(width) + size_t(x))]; }
    const float* pixel(int x, int y) const { return &rgba[4 * (size_t(y) * size_t(width) + size_t(x))]; }
};

// By the file's extension, linear 32-bit float .exr or 8-bit sRGB .png:
// - transparent: RGBA, the colour associated in EXR (as EXR defines it) and
//   unassociated in PNG (as PNG defines it: the sRGB of colour / alpha);
// - opaque: RGB, no alpha; EXR adds the coverage as a channel named
//   "coverage", which readers do not take for alpha.
// Atomic (temporary file, then rename). Throws error naming the file.
void write_image(const std::string& path, const image& img);
// Reads any format OpenImageIO reads, into the convention above; 8-bit
// formats are taken as sRGB and decoded to linear, an unassociated alpha's
// colour is multiplied by it after decoding. A file with an alpha channel is
// transparent; one without is opaque, its alpha the "coverage" channel if it
// has one, else 1. Throws error.
image read_image(const std::string& path);
// Whether the bytes are a whole PNG stream: the signature, then chunks whose
// lengths fit, ending with IEND and nothing after it. A program that ignores
// its write errors (gnuplot on a full disk) leaves a truncated one.
bool is_complete_png(const std::string& bytes);

}  // namespace sprune
