// sprune: a movie from a folder of rendered frames, assembled by ffmpeg
// (`sprune video`).
#pragma once

#include <cstdint>
#include <string>

namespace sprune {

// A movie from a folder of frames (`sprune video`).
struct video_params {
    std::string dir;                         // the frames' folder
    std::string output;                      // the movie; ffmpeg picks the container by its extension
    double fps = 24;                         // frames per second, (0, 1000]
    std::string pattern = "frame.%04d.png";  // the frames' names in dir: .png or .exr
};
struct video_result {
    int64_t first = 0, last = 0;  // the frames found, all of first..last
    int width = 0, height = 0;
    std::string ffmpeg;           // the program that ran
};
// Finds ffmpeg in PATH (throws error "ffmpeg not found in PATH ..." when it
// is not there), collects dir's files named by pattern (they must be
// consecutive frames of one size: a gap throws error naming the missing
// file), converts each to an opaque 8-bit sRGB PNG in a temporary folder
// (the colour as rendered: over the render's background, or over black for
// a transparent frame, and an EXR's linear colour is encoded the way
// `sprune render -o x.png` encodes it), and runs ffmpeg on them with the
// container's default codec (H.264 for .mp4 in Debian's ffmpeg) in
// yuv420p, which players expect, the image padded to even sizes, which
// yuv420p needs. The movie is written through a temporary file
// and renamed. Throws error, with the first line of ffmpeg's log, if it fails.
video_result make_video(const video_params& params);

}  // namespace sprune
