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

// The camera at one frame. Frames are numbers (a key may sit between two
// integer frames).
struct camera_key {
    double frame = 1;
    vec3f position{0, -5, 1};
    vec3f look_at{0, 0, 1};
    double fov_deg = 40;  // vertical field of view, (0, 180)
};

// The camera over time: base's up, width and height, and keys' position,
// look-at and field of view. No keys: base at every frame.
struct camera_path {
    camera base;
    std::vector<camera_key> keys;  // strictly increasing frame
};

// The camera at a frame: position, look_at and fov_deg linear between the
// two keys around frame, in double; the first key's before it and the last
// key's after it (clamped, not extrapolated). At a key's frame, exactly that
// key. Throws error when the keys' frames are not finite and strictly
// increasing, or frame is not finite.
camera camera_at(const camera_path& path, double frame);

// An inclusive range of frames, first <= last, both >= 0.
struct frame_range {
    int64_t first = 1, last = 1;
    int64_t count() const { return last - first + 1; }
};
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

// A JSON scene that may be a sequence (scene_json.cpp documents the keys):
// the camera given by "keyframes", the range by "frames", and the seed by
// "seed_per_frame".
struct render_sequence {
    // scene.cam: the camera at frames.first; its up, width and height are
    // the path's at every frame (camera_path's base).
    render_scene scene;
    std::vector<camera_key> keys;  // empty: scene.cam at every frame
    frame_range frames;  // "frames"; without it the integer frames within the keys' span, else 1-1
    bool frames_given = false;    // the scene has "frames"
    bool seed_per_frame = false;  // frame f renders with seed + f; false: every frame the scene's seed
    bool animated() const { return !keys.empty() || frames_given; }
};
// Throws error as read_scene_json does; errors name the file and the key's
// path ("scene.json: camera.keyframes[2].frame: ...").
// overridden: as read_scene_json's.
render_sequence read_sequence_json(const std::string& path, const std::set<std::string>& overridden = {});

// Where a frame of range has a camera render() would refuse (camera_problem,
// fov_problem): "frame 3: camera look_at must differ from its position",
// for the first such frame; "" where every frame's camera is good. A
// sequence is checked whole before its first frame is rendered.
std::string camera_path_problem(const render_sequence& sequence, frame_range range);

// The scene of one frame: the camera at that frame (camera_at of
// {scene.cam, keys}), and the seed.
render_scene sequence_frame(const render_sequence& sequence, int64_t frame);

}  // namespace sprune
