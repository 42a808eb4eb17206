// Sequences: the camera between its keyframes, frame ranges
// and frame names, sequence scenes, `sprune render --frames` (a frame alone
// is the same image as in its range), and `sprune video` against a stand-in
// ffmpeg (and the real one where it is installed).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "cli_util.h"
#include "sprune/plant.h"
#include "sprune/pipeline.h"
#include "sprune/render/sequence.h"
#include "test_util.h"

namespace sprune {
namespace {

namespace fs = std::filesystem;
using testing::error_message;
using testing::expect_one_line_error;
using testing::run_sprune;
using testing::run_sprune_with_path;
using testing::slurp;
using testing::temp_dir;
using testing::test_dir;
using testing::write_file;

camera_path two_keys() {
    camera_path p;
    p.base.up = {0, 1, 0};
    p.base.width = 33, p.base.height = 17;
    p.keys = {{10, {0, -10, 2}, {0, 0, 1}, 30}, {20, {10, -20, 4}, {2, 0, 3}, 50}};
    return p;
}

TEST(Sequence, CameraIsLinearBetweenKeysAndClampedOutside) {
    camera_path p = two_keys();
    camera mid = camera_at(p, 12.5);  // a quarter of the way
    EXPECT_FLOAT_EQ(mid.position.x, 2.5f);
    EXPECT_FLOAT_EQ(mid.position.y, -12.5f);
    EXPECT_FLOAT_EQ(mid.position.z, 2.5f);
    EXPECT_FLOAT_EQ(mid.look_at.x, 0.5f);
    EXPECT_FLOAT_EQ(mid.look_at.z, 1.5f);
    EXPECT_DOUBLE_EQ(mid.fov_deg, 35);
    // What the path does not animate comes from its base.
    EXPECT_EQ(mid.up.y, 1.0f);
    EXPECT_EQ(mid.width, 33);
    EXPECT_EQ(mid.height, 17);
    for (double before : {-1e9, 0.0, 10.0}) {
        camera c = camera_at(p, before);
        EXPECT_EQ(c.position.x, 0.0f);
        EXPECT_EQ(c.position.y, -10.0f);
        EXPECT_EQ(c.fov_deg, 30);
    }
    for (double after : {20.0, 21.0, 1e9}) {
        camera c = camera_at(p, after);
        EXPECT_EQ(c.position.x, 10.0f);
        EXPECT_EQ(c.look_at.z, 3.0f);
        EXPECT_EQ(c.fov_deg, 50);
    }
}

TEST(Sequence, CameraAtAKeyIsThatKeyExactly) {
    camera_path p = two_keys();
    p.keys.insert(p.keys.begin() + 1, camera_key{15, {0.1f, 0.2f, 0.3f}, {0.7f, 0.8f, 0.9f}, 41});
    camera c = camera_at(p, 15);
    EXPECT_EQ(c.position.x, 0.1f);
    EXPECT_EQ(c.position.z, 0.3f);
    EXPECT_EQ(c.look_at.y, 0.8f);
    EXPECT_EQ(c.fov_deg, 41);
    // Piecewise: between the second and third keys only they count.
    camera between = camera_at(p, 17.5);
    EXPECT_FLOAT_EQ(between.fov_deg, 45.5);
    EXPECT_FLOAT_EQ(between.position.x, 0.5f * (0.1f + 10));
}

TEST(Sequence, CameraPathWithoutKeysIsItsBase) {
    camera_path p;
    p.base.position = {1, 2, 3};
    p.base.fov_deg = 12;
    camera c = camera_at(p, 99);
    EXPECT_EQ(c.position.y, 2.0f);
    EXPECT_EQ(c.fov_deg, 12);
}

TEST(Sequence, CameraPathRejectsUnorderedKeysAndBadFrames) {
    camera_path p = two_keys();
    p.keys[1].frame = 10;
    EXPECT_NE(error_message([&] { camera_at(p, 12); }).find("key frames must increase strictly"), std::string::npos);
    p.keys[1].frame = NAN;
    EXPECT_NE(error_message([&] { camera_at(p, 12); }).find("not a finite number"), std::string::npos);
    EXPECT_NE(error_message([&] { camera_at(two_keys(), NAN); }).find("finite"), std::string::npos);
}

TEST(Sequence, FrameRangesParse) {
    frame_range r = parse_frame_range("17-17");
    EXPECT_EQ(r.first, 17);
    EXPECT_EQ(r.last, 17);
    EXPECT_EQ(r.count(), 1);
    r = parse_frame_range("1-120");
    EXPECT_EQ(r.first, 1);
    EXPECT_EQ(r.count(), 120);
    EXPECT_EQ(parse_frame_range("0").last, 0);
    for (const char* bad : {"", "a", "5-3", "-3", "1-", "1e3", "1-2-3", " 1-2", "1.5", "1000000000"})
        EXPECT_NE(error_message([&] { parse_frame_range(bad); }).find("expected A-B or A"), std::string::npos) << bad;
}

TEST(Sequence, FrameNamesFollowPrintf) {
    EXPECT_EQ(frame_file_name("out/frame.%04d.exr", 17), "out/frame.0017.exr");
    EXPECT_EQ(frame_file_name("out/frame.%04d.exr", 123456), "out/frame.123456.exr");
    EXPECT_EQ(frame_file_name("f%d.png", 7), "f7.png");
    EXPECT_EQ(frame_file_name("100%%_%03d.png", 5), "100%_005.png");
    for (const char* bad : {"frame.exr", "%d_%d.png", "%s.png", "%5d.png", "%04x.png", "50%.png", "%0d.png"}) {
        EXPECT_FALSE(is_frame_pattern(bad)) << bad;
        EXPECT_NE(error_message([&] { frame_file_name(bad, 1); }).find("frame pattern"), std::string::npos) << bad;
    }
    EXPECT_TRUE(is_frame_pattern("a%%b%09d"));
    EXPECT_EQ(frame_of_file_name("frame.%04d.png", "frame.0017.png"), 17);
    EXPECT_EQ(frame_of_file_name("frame.%04d.png", "frame.12345.png"), 12345);
    EXPECT_EQ(frame_of_file_name("frame.%04d.png", "frame.17.png"), -1);
    EXPECT_EQ(frame_of_file_name("frame.%04d.png", "frame.00017.png"), -1);
    EXPECT_EQ(frame_of_file_name("frame.%04d.png", "frame.0017.exr"), -1);
    EXPECT_EQ(frame_of_file_name("frame.%04d.png", "frame..png"), -1);
    EXPECT_EQ(frame_of_file_name("%d.png", "3.png"), 3);
    EXPECT_EQ(frame_of_file_name("%d.png", "03.png"), -1);
}

// A scene file with the given camera, frames and extra top-level keys, its
// object a file that exists (the reader only checks that).
std::string scene_text(const std::string& camera, const std::string& extra = "") {
    return "{\"camera\": " + camera + ", " + extra + (extra.empty() ? "" : ", ") +
           "\"image\": {\"width\": 32, \"height\": 24, \"spp\": 2, \"seed\": 5}, "
           "\"objects\": [{\"file\": \"plant.sprune\"}]}";
}

std::string write_scene(const std::string& dir, const std::string& text) {
    write_file(dir + "/plant.sprune", "stand-in");
    std::string path = dir + "/scene.json";
    write_file(path, text);
    return path;
}

const char* keyed_camera =
    "{\"keyframes\": [{\"frame\": 1, \"position\": [0, -10, 1], \"look_at\": [0, 0, 1]},"
    "                 {\"frame\": 5, \"position\": [0, -2, 1], \"look_at\": [0, 0, 2], \"fov\": 20}],"
    " \"up\": [0, 0, 1], \"fov\": 60}";

TEST(Sequence, SceneWithKeyframesReads) {
    std::string dir = test_dir();
    render_sequence s = read_sequence_json(write_scene(dir, scene_text(keyed_camera, "\"frames\": [2, 4]")));
    ASSERT_EQ(s.keys.size(), 2u);
    EXPECT_EQ(s.keys[0].fov_deg, 60);  // the camera's fov where a key gives none
    EXPECT_EQ(s.keys[1].fov_deg, 20);
    EXPECT_TRUE(s.frames_given);
    EXPECT_TRUE(s.animated());
    EXPECT_EQ(s.frames.first, 2);
    EXPECT_EQ(s.frames.last, 4);
    EXPECT_FALSE(s.seed_per_frame);
    // The scene's camera is the first frame's: a quarter of the way.
    EXPECT_FLOAT_EQ(s.scene.cam.position.y, -8);
    EXPECT_DOUBLE_EQ(s.scene.cam.fov_deg, 50);
    EXPECT_EQ(s.scene.cam.width, 32);
    EXPECT_FLOAT_EQ(read_scene_json(dir + "/scene.json").cam.position.y, -8);
    render_scene frame5 = sequence_frame(s, 5);
    EXPECT_EQ(frame5.cam.position.y, -2.0f);
    EXPECT_EQ(frame5.settings.seed, 5u);  // the same seed every frame by default
}

TEST(Sequence, SceneFramesDefaultToTheKeysSpan) {
    std::string dir = test_dir();
    render_sequence s = read_sequence_json(write_scene(dir, scene_text(keyed_camera, "\"seed_per_frame\": true")));
    EXPECT_FALSE(s.frames_given);
    EXPECT_EQ(s.frames.first, 1);
    EXPECT_EQ(s.frames.last, 5);
    EXPECT_EQ(sequence_frame(s, 3).settings.seed, 8u);  // seed + frame
    // A scene without keys or frames is one frame, not a sequence.
    render_sequence still = read_sequence_json(
        write_scene(dir, scene_text("{\"position\": [0, -3, 0], \"look_at\": [0, 0, 0]}")));
    EXPECT_FALSE(still.animated());
    EXPECT_EQ(still.frames.count(), 1);
    EXPECT_EQ(sequence_frame(still, 1).cam.position.y, -3.0f);
}

TEST(Sequence, BadSequenceScenesAreErrorsNamingTheKey) {
    std::string dir = test_dir();
    auto message = [&](const std::string& camera, const std::string& extra = "") {
        std::string path = write_scene(dir, scene_text(camera, extra));
        return error_message([&] { read_sequence_json(path); });
    };
    const char* key1 = "{\"frame\": 1, \"position\": [0, -1, 0], \"look_at\": [0, 0, 0]}";
    EXPECT_NE(message(std::string("{\"position\": [0, -1, 0], \"keyframes\": [") + key1 + "]}").find("not both"),
              std::string::npos);
    EXPECT_NE(message(std::string("{\"keyframes\": [") + key1 + ", " + key1 + "]}")
                  .find("camera.keyframes[1].frame: key frames must increase strictly"),
              std::string::npos);
    EXPECT_NE(message("{\"keyframes\": [{\"frame\": 1, \"position\": [0, -1, 0]}]}")
                  .find("camera.keyframes[0]: missing key 'look_at'"),
              std::string::npos);
    EXPECT_NE(message("{\"keyframes\": []}").find("non-empty array"), std::string::npos);
    EXPECT_NE(message(std::string("{\"keyframes\": [{\"frame\": 1, \"position\": [0, -1, 0], \"look_at\": [0, 0, "
                                  "0], \"fov\": 180}]}"))
                  .find("keyframes[0].fov"),
              std::string::npos);
    EXPECT_NE(message("{}", "\"frames\": [5, 3]").find("frames: expected [A, B]"), std::string::npos);
    EXPECT_NE(message("{}", "\"frames\": [1.5, 3]").find("frames[0]"), std::string::npos);
    EXPECT_NE(message("{}", "\"frames\": 3").find("frames: expected [A, B]"), std::string::npos);
    EXPECT_NE(message("{}", "\"seed_per_frame\": 1").find("seed_per_frame: expected true or false"),
              std::string::npos);
    EXPECT_NE(message(std::string("{\"keyframes\": [{\"frame\": 1.2, \"position\": [0, -1, 0], \"look_at\": [0, 0, "
                                  "0]}, {\"frame\": 1.8, \"position\": [0, -1, 0], \"look_at\": [0, 0, 0]}]}"))
                  .find("give \"frames\""),
              std::string::npos);
}

// A small plant and a scene flying toward it over frames 1 to 3.
struct flyby {
    temp_dir dir;
    std::string scene;
    explicit flyby(const std::string& name) : dir(name), scene(dir / "scene.json") {
        plant_params plant;
        plant.leaves = 1500;
        write_sprune(dir / "plant.sprune", prepare_elements(generate_plant(plant), {}), {});
        testing::write_file(scene,
                            "{\"camera\": {\"keyframes\": ["
                            "  {\"frame\": 1, \"position\": [0, -6, 0.5], \"look_at\": [0, 0, 0.5], \"fov\": 40},"
                            "  {\"frame\": 3, \"position\": [0.5, -3, 0.6], \"look_at\": [0, 0, 0.4], \"fov\": 30}]},"
                            " \"image\": {\"width\": 24, \"height\": 18, \"spp\": 2},"
                            " \"objects\": [{\"file\": \"plant.sprune\", \"contrast\": \"albedo\","
                            "                \"visible_area\": false}]}");
    }
};

TEST(SequenceCli, FramesRenderEachAndOneFrameAloneIsTheSameImage) {
    flyby f("seq-frames");
    fs::create_directories(f.dir.path / "all");
    fs::create_directories(f.dir.path / "one");
    testing::run_result all = run_sprune("render " + f.scene + " --quiet --frames 1-3 -o " + (f.dir / "all") +
                                             "/frame.%04d.exr --stats " + (f.dir / "all") + "/stats.%04d.json",
                                         f.dir);
    ASSERT_EQ(all.code, 0) << all.err;
    EXPECT_NE(all.out.find("frame 2: "), std::string::npos) << all.out;
    for (int frame = 1; frame <= 3; ++frame) {
        EXPECT_TRUE(fs::exists(frame_file_name(f.dir / "all/frame.%04d.exr", frame))) << frame;
        EXPECT_TRUE(fs::exists(frame_file_name(f.dir / "all/stats.%04d.json", frame))) << frame;
    }
    // The camera moves: the frames differ.
    EXPECT_NE(slurp(f.dir / "all/frame.0001.exr"), slurp(f.dir / "all/frame.0003.exr"));
    // A farm's job of one frame renders what the whole run rendered for it.
    testing::run_result one =
        run_sprune("render " + f.scene + " --quiet --frames 2-2 -o " + (f.dir / "one") + "/frame.%04d.exr", f.dir);
    ASSERT_EQ(one.code, 0) << one.err;
    EXPECT_FALSE(fs::exists(f.dir / "one/frame.0001.exr"));
    image a = read_image(f.dir / "all/frame.0002.exr"), b = read_image(f.dir / "one/frame.0002.exr");
    EXPECT_EQ(a.rgba, b.rgba);
    // Without --frames an animated scene renders its own frames (the keys' span).
    fs::create_directories(f.dir.path / "own");
    ASSERT_EQ(run_sprune("render " + f.scene + " --quiet -o " + (f.dir / "own") + "/f%d.png", f.dir).code, 0);
    for (int frame = 1; frame <= 3; ++frame) EXPECT_TRUE(fs::exists(f.dir / ("own/f" + std::to_string(frame) + ".png")));
}

TEST(SequenceCli, BadFramesInputIsOneLineErrors) {
    flyby f("seq-errors");
    expect_one_line_error(run_sprune("render " + f.scene + " --frames 1-3 -o " + (f.dir / "x.exr"), f.dir),
                       "-o needs a frame number pattern");
    expect_one_line_error(run_sprune("render " + f.scene + " -o " + (f.dir / "x.exr"), f.dir),
                       "is a sequence of frames 1-3");
    expect_one_line_error(run_sprune("render " + f.scene + " --frames 3-1 -o " + (f.dir / "f%d.exr"), f.dir),
                       "frame range '3-1'");
    expect_one_line_error(run_sprune("render " + (f.dir / "plant.sprune") + " --frames 1-2 -o " + (f.dir / "f%d.exr"), f.dir),
                       "--frames needs a JSON scene");
    expect_one_line_error(run_sprune("render " + f.scene + " --frames 1-2 -o " + (f.dir / "f%d.exr") + " --stats " +
                                      (f.dir / "s.json"),
                                  f.dir),
                       "--stats: rendering frames");
    expect_one_line_error(run_sprune("render " + f.scene + " --frames 1-2 --fov 30 -o " + (f.dir / "f%d.exr"), f.dir),
                       "their fov decides");
    expect_one_line_error(run_sprune("render " + f.scene + " --frames 1-2 -o " + (f.dir / "none/f%d.exr"), f.dir),
                       "does not exist");
}

// Frames f.0001.png .. of a tiny gradient, in dir.
void write_frames(const fs::path& dir, const std::string& pattern, int first, int last, int width = 5, int height = 3) {
    fs::create_directories(dir);
    for (int frame = first; frame <= last; ++frame) {
        image img(width, height);
        for (size_t i = 0; i < img.rgba.size(); i += 4) {
            img.rgba[i] = float(frame) / float(last + 1);
            img.rgba[i + 1] = 0.5f;
            img.rgba[i + 3] = 0.5f;  // coverage: dropped in the movie
        }
        write_image((dir / frame_file_name(pattern, frame)).string(), img);
    }
}

// A stand-in ffmpeg: records its arguments beside its output and writes the output.
std::string fake_ffmpeg(const temp_dir& dir) {
    fs::create_directories(dir.path / "bin");
    std::string path = dir / "bin/ffmpeg";
    testing::write_file(path,
                        "#!/bin/sh\nPATH=/usr/bin:/bin\n"
                        "for a in \"$@\"; do last=\"$a\"; done\n"
                        "echo \"$@\" > \"$(dirname \"$last\")/ffmpeg.args\"\n"
                        "ls \"$(dirname \"$8\")\" | grep png > \"$(dirname \"$last\")/ffmpeg.inputs\" 2>/dev/null\n"
                        "printf movie > \"$last\"\n");
    fs::permissions(path, fs::perms::owner_all);
    return (dir.path / "bin").string();
}

TEST(VideoCli, AssemblesConsecutiveFramesThroughFfmpeg) {
    temp_dir dir("video-fake");
    std::string bin = fake_ffmpeg(dir);
    write_frames(dir.path / "frames", "frame.%04d.exr", 7, 10);
    testing::run_result r =
        run_sprune_with_path("video " + (dir / "frames") + " -o " + (dir / "movie.mp4") + " --fps 30 --pattern frame.%04d.exr",
                      dir, bin);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(slurp(dir / "movie.mp4"), "movie");
    EXPECT_NE(r.out.find("frames 7 to 10 (4), 5x3, 30 fps"), std::string::npos) << r.out;
    std::string args = slurp(dir / "ffmpeg.args");
    EXPECT_NE(args.find("-framerate 30 "), std::string::npos) << args;
    EXPECT_NE(args.find("-pix_fmt yuv420p"), std::string::npos) << args;
    EXPECT_NE(args.find("f%06d.png"), std::string::npos) << args;
    // The frames handed over are PNGs numbered from 0, in a temporary folder
    // removed afterwards.
    EXPECT_EQ(slurp(dir / "ffmpeg.inputs"), "f000000.png\nf000001.png\nf000002.png\nf000003.png\n");
    size_t input = args.find("-i ") + 3;
    fs::path scratch = fs::path(args.substr(input, args.find(' ', input) - input)).parent_path();
    EXPECT_EQ(scratch.filename().string().rfind("sprune-video.", 0), 0u) << args;  // mkdtemp's
    EXPECT_FALSE(fs::exists(scratch)) << scratch;
}

TEST(VideoCli, BadInputIsOneLineErrors) {
    temp_dir dir("video-errors");
    std::string bin = fake_ffmpeg(dir);
    write_frames(dir.path / "gap", "frame.%04d.png", 1, 2);
    write_frames(dir.path / "gap", "frame.%04d.png", 4, 4);
    expect_one_line_error(run_sprune_with_path("video " + (dir / "gap") + " -o " + (dir / "m.mp4"), dir, bin),
                       "frame 3 (frame.0003.png) is missing");
    write_frames(dir.path / "sizes", "frame.%04d.png", 1, 1);
    write_frames(dir.path / "sizes", "frame.%04d.png", 2, 2, 6, 3);
    expect_one_line_error(run_sprune_with_path("video " + (dir / "sizes") + " -o " + (dir / "m.mp4"), dir, bin),
                       "6x3, but the first frame is 5x3");
    expect_one_line_error(run_sprune_with_path("video " + (dir / "gap") + " -o " + (dir / "m.mp4") + " --pattern x%d.png", dir, bin),
                       "no frames named x%d.png");
    expect_one_line_error(run_sprune_with_path("video " + (dir / "gap") + " -o " + (dir / "m.mp4") + " --pattern x.png", dir, bin),
                       "no frame number");
    expect_one_line_error(run_sprune_with_path("video " + (dir / "gap") + " -o " + (dir / "m.mp4") + " --pattern x%d.jpg", dir, bin),
                       "must name .png or .exr");
    expect_one_line_error(run_sprune_with_path("video " + (dir / "nowhere") + " -o " + (dir / "m.mp4"), dir, bin),
                       "no such folder");
    expect_one_line_error(run_sprune_with_path("video " + (dir / "gap") + " -o " + (dir / "m.mp4") + " --fps 0", dir, bin),
                       "fps must be in (0, 1000]");
    fs::create_directories(dir.path / "empty");
    expect_one_line_error(run_sprune_with_path("video " + (dir / "gap") + " -o " + (dir / "m.mp4"), dir, dir / "empty"),
                       "ffmpeg not found in PATH");
    EXPECT_FALSE(fs::exists(dir / "m.mp4"));
}

// An ffmpeg that succeeds without writing its output: the (empty) temporary
// must not replace the movie already there.
TEST(VideoCli, AnFfmpegThatWritesNothingFails) {
    temp_dir dir("video-silent");
    fs::create_directories(dir.path / "bin");
    const std::string tool = dir / "bin/ffmpeg";
    testing::write_file(tool, "#!/bin/sh\nexit 0\n");
    fs::permissions(tool, fs::perms::owner_all);
    write_frames(dir.path / "frames", "frame.%04d.png", 1, 2);
    testing::write_file(dir / "m.mp4", "the old movie");
    expect_one_line_error(
        run_sprune_with_path("video " + (dir / "frames") + " -o " + (dir / "m.mp4"), dir, (dir.path / "bin").string()),
        "ffmpeg failed making " + (dir / "m.mp4") + " (status 0): it wrote nothing");
    EXPECT_EQ(slurp(dir / "m.mp4"), "the old movie");
    for (const auto& entry : fs::directory_iterator(dir.path))  // no temporary left
        EXPECT_EQ(entry.path().filename().string().find(".tmp."), std::string::npos) << entry.path();
}

TEST(VideoCli, RealFfmpegMakesAMovie) {
    if (!testing::have_program("ffmpeg")) GTEST_SKIP() << "ffmpeg is not installed";
    temp_dir dir("video-real");
    write_frames(dir.path / "frames", "frame.%04d.png", 1, 6, 17, 9);  // odd sizes: padded
    testing::run_result r = run_sprune("video " + (dir / "frames") + " -o " + (dir / "movie.mp4"), dir);
    ASSERT_EQ(r.code, 0) << r.err;
    std::string movie = slurp(dir / "movie.mp4");
    ASSERT_GT(movie.size(), 12u);
    EXPECT_EQ(movie.substr(4, 4), "ftyp");  // an MP4 box
}

}  // namespace
}  // namespace sprune
