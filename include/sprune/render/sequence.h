// sprune: animation sequences. A camera path given by keyframes, a frame
// range and printf-style frame file names (the movie assembled from the
// rendered frames by ffmpeg is the lab's, sprune/lab/video.h).
//
// Each frame is independent: frame f's scene is the scene with the camera
// at camera_at(path, f), so a render farm can run one frame per job
// (`sprune render scene.json --frames 17-17 -o out/frame.%04d.exr`) and get
// the same image as a run of the whole range. The pruning order is fixed
// per file, so an element is pruned at the same distance in every frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sprune/render/render.h"

namespace sprune {

// camera_key, camera_path, camera_at, frame_range and render_sequence are
// the scene's (sprune/scene.h); read_sequence_json reads one (sprune/scene_json.h).

// "A-B" or "A" (A = B), non-negative integers, A <= B, B < 10^9. Throws
// error quoting the text.
frame_range parse_frame_range(const std::string& text);

// A printf-style file name pattern with exactly one %d or %0Nd (N from 1 to
// 9: zero-padded to N digits); %% stands for one %. Throws error quoting the
// pattern when it has no such conversion, two of them, or another one.
std::string frame_file_name(const std::string& pattern, int64_t frame);
// True when pattern has exactly one frame conversion (frame_file_name would
// not throw).
bool is_frame_pattern(const std::string& pattern);
// The frame a file name was made from by pattern, or -1 when name is not
// frame_file_name(pattern, f) for any f >= 0. Throws as frame_file_name.
int64_t frame_of_file_name(const std::string& pattern, const std::string& name);

// Where a frame of range has a camera render() would refuse (camera_problem,
// fov_problem): "frame 3: camera look_at must differ from its position",
// for the first such frame; "" where every frame's camera is good. A
// sequence is checked whole before its first frame is rendered.
std::string camera_path_problem(const render_sequence& sequence, frame_range range);

// A frame's shutter (sequence.shutter_open to shutter_close after the
// frame): the camera at its opening (t = 0), at each key inside it and at
// its closing (t = 1). None where the shutter is closed (open == close) or
// the camera has no keys.
shutter_motion shutter_of(const render_sequence& sequence, int64_t frame);

// The scene of one frame: the camera at that frame (camera_at of
// {scene.cam, keys}), its shutter's motion (shutter_of), and the seed.
render_scene sequence_frame(const render_sequence& sequence, int64_t frame);

}  // namespace sprune
