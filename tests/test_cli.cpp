// The command line end to end, and every bad input of the command line: a clear
// one-line error on standard error, a non-zero exit, and no crash or hang.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sprune/file.h"
#include "sprune/mesh.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// The error contract: exit 1 or 2, one line on stderr starting "sprune: error:"
// (or CLI11's usage message for bad flags, exit 2), nothing that looks like a crash.
void expect_clean_error(const run_result& r, const std::string& needle) {
    EXPECT_NE(r.code, 0) << r.err;
    EXPECT_LT(r.code, 128) << "killed by a signal: " << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << "stderr: " << r.err;
    if (r.code == 1) {
        EXPECT_EQ(r.err.rfind("sprune: error: ", 0), 0u) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    }
}

struct prepared {
    temp_dir dir;
    std::string ply, file;
    explicit prepared(const std::string& name) : dir(name), ply(dir / "plant.ply"), file(dir / "plant.sprune") {
        EXPECT_EQ(run_sprune("generate plant --leaves 2000 --seed 3 -o " + ply, dir).code, 0);
        run_result r = run_sprune("prepare " + ply + " -o " + file, dir);
        EXPECT_EQ(r.code, 0) << r.err;
    }
};

}  // namespace

TEST(Cli, GeneratePrepareInfoPrune) {
    prepared p("e2e");
    EXPECT_EQ(read_ply(p.ply).face_count(), 2000u);
    run_result info = run_sprune("info --json --verify " + p.file, p.dir);
    ASSERT_EQ(info.code, 0) << info.err;
    auto j = nlohmann::json::parse(info.out);
    EXPECT_EQ(j["elements"], 2000);
    EXPECT_EQ(j["chunks_verified"], j["chunks"]);
    EXPECT_EQ(j["checksums_ok"], true);
    EXPECT_EQ(j["types"][0]["name"], "leaf");
    EXPECT_GT(j["file_bytes"].get<uint64_t>(), 2000u * (48 + 16 + 96));

    std::string out = p.dir / "pruned.ply";
    run_result prune = run_sprune("prune " + p.file + " --u 0.1 --json -o " + out, p.dir);
    ASSERT_EQ(prune.code, 0) << prune.err;
    auto plan = nlohmann::json::parse(prune.out);
    EXPECT_DOUBLE_EQ(plan["u"].get<double>(), 0.1);
    EXPECT_EQ(plan["kept"], 400);  // ceil((0.1 + 0.1) * 2000)
    EXPECT_EQ(plan["total"], 2000);
    for (const char* key : {"alpha", "k"}) EXPECT_TRUE(plan.contains(key)) << key;
    mesh m = read_ply(out);
    EXPECT_EQ(m.face_count(), 400u);
    EXPECT_EQ(m.colors.size(), m.positions.size());

    // --z and --distance give the same kind of plan; z <= 1 keeps everything.
    run_result near = run_sprune("prune " + p.file + " --z 0.5 --json -o " + out, p.dir);
    ASSERT_EQ(near.code, 0) << near.err;
    EXPECT_EQ(nlohmann::json::parse(near.out)["kept"], 2000);
    EXPECT_EQ(nlohmann::json::parse(near.out)["alpha"], 1.0);
    run_result far = run_sprune("prune " + p.file + " --distance 400 --fov 30 --height 720 --json -o " + out, p.dir);
    ASSERT_EQ(far.code, 0) << far.err;
    EXPECT_LT(nlohmann::json::parse(far.out)["kept"].get<int>(), 2000);
}

TEST(Cli, InputIsNeverModified) {
    prepared p("unmodified");
    std::string before_ply = slurp(p.ply), before_file = slurp(p.file);
    run_sprune("prepare " + p.ply + " -o " + p.dir / "again.sprune", p.dir);
    run_sprune("prune " + p.file + " --u 0.3 -o " + p.dir / "x.ply", p.dir);
    expect_clean_error(run_sprune("prune " + p.file + " --u 0.3 -o " + p.file, p.dir), "is the input");
    expect_clean_error(run_sprune("prepare " + p.ply + " -o " + p.ply, p.dir), "is the input");
    EXPECT_EQ(slurp(p.ply), before_ply);
    EXPECT_EQ(slurp(p.file), before_file);
}

TEST(Cli, BadMeshInputs) {
    prepared p("badmesh");
    const temp_dir& d = p.dir;
    expect_clean_error(run_sprune("prepare " + d / "missing.ply" + " -o " + d / "o.sprune", d), "missing.ply");
    expect_clean_error(run_sprune("prepare " + d.path.string() + " -o " + d / "o.sprune", d), d.path.string());
    {
        std::ofstream(d / "text.ply") << "this is not a mesh\n";
        expect_clean_error(run_sprune("prepare " + d / "text.ply" + " -o " + d / "o.sprune", d), "text.ply");
    }
    {
        std::string bytes = slurp(p.ply);
        for (size_t cut : {size_t(10), bytes.size() / 3, bytes.size() - 7}) {
            std::ofstream(d / "cut.ply", std::ios::binary) << bytes.substr(0, cut);
            expect_clean_error(run_sprune("prepare " + d / "cut.ply" + " -o " + d / "o.sprune", d), "cut.ply");
        }
    }
    {
        std::ofstream(d / "nan.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                        "property float y\nproperty float z\nelement face 1\n"
                                        "property list uchar int vertex_indices\nend_header\n"
                                        "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n";
        expect_clean_error(run_sprune("prepare " + d / "nan.ply" + " -o " + d / "o.sprune", d), "nan.ply");
        std::ofstream(d / "inf.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                        "property float y\nproperty float z\nelement face 1\n"
                                        "property list uchar int vertex_indices\nend_header\n"
                                        "0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n";
        expect_clean_error(run_sprune("prepare " + d / "inf.ply" + " -o " + d / "o.sprune", d), "inf.ply");
    }
    {
        std::ofstream(d / "empty.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                          "property float y\nproperty float z\nelement face 0\n"
                                          "property list uchar int vertex_indices\nend_header\n"
                                          "0 0 0\n1 0 0\n0 1 0\n";
        expect_clean_error(run_sprune("prepare " + d / "empty.ply" + " -o " + d / "o.sprune", d), "no elements");
    }
    EXPECT_FALSE(std::filesystem::exists(d / "o.sprune"));
}

TEST(Cli, BadSpruneFiles) {
    prepared p("badfile");
    const temp_dir& d = p.dir;
    std::string bytes = slurp(p.file);
    std::string out = " -o " + d / "o.ply";
    for (size_t cut : {size_t(0), size_t(100), size_t(4096), bytes.size() / 2, bytes.size() - 1}) {
        std::ofstream(d / "cut.sprune", std::ios::binary) << bytes.substr(0, cut);
        expect_clean_error(run_sprune("prune " + d / "cut.sprune" + " --u 1" + out, d), "cut.sprune");
        expect_clean_error(run_sprune("info " + d / "cut.sprune", d), "cut.sprune");
    }
    // One flipped byte deep in the data (near the body's end, before the
    // calibration section): the checksum of its chunk catches it, for info
    // --verify (which verifies everything) and for a prune that reads it. One
    // in the calibration section, or in the zeros after it: caught at open,
    // by plain info too.
    const uint64_t body_end = sprune::uncalibrated_bytes(sprune::sprune_reader(p.file).info());
    ASSERT_LT(body_end, bytes.size()) << "prepare calibrates by default";
    for (const auto& [at, message] : {std::pair{body_end - 100, "checksum mismatch"},
                                      std::pair{body_end + 100, "calibration section checksum"},
                                      std::pair{bytes.size() - 100, "bytes other than zeros after the calibration"}}) {
        SCOPED_TRACE(at);
        std::string flipped = bytes;
        flipped[at] ^= 0x40;
        std::ofstream(d / "flip.sprune", std::ios::binary) << flipped;
        expect_clean_error(run_sprune("info --verify " + d / "flip.sprune", d), message);
        expect_clean_error(run_sprune("prune " + d / "flip.sprune" + " --u 1" + out, d), message);
        if (at > body_end) expect_clean_error(run_sprune("info " + d / "flip.sprune", d), message);
    }
    // Plain info reads the front and the calibration section only: the flipped
    // chunk byte is not its to find, and it says the chunks were not read.
    {
        std::string flipped = bytes;
        flipped[body_end - 100] ^= 0x40;
        std::ofstream(d / "flip.sprune", std::ios::binary) << flipped;
        const run_result plain = run_sprune("info " + d / "flip.sprune", d);
        EXPECT_EQ(plain.code, 0) << plain.err;
        EXPECT_NE(plain.out.find("chunks not read (--verify checks them)"), std::string::npos) << plain.out;
        const run_result json = run_sprune("info --json " + d / "flip.sprune", d);
        ASSERT_EQ(json.code, 0) << json.err;
        const auto j = nlohmann::json::parse(json.out);
        EXPECT_EQ(j["chunks_verified"], 0);
        EXPECT_FALSE(j.contains("checksums_ok"));
        const run_result verified = run_sprune("info --verify --json " + d / "flip.sprune", d);
        EXPECT_EQ(verified.code, 1);
        EXPECT_EQ(nlohmann::json::parse(verified.out)["checksums_ok"], false);
    }
    // A mesh given where a .sprune is expected.
    expect_clean_error(run_sprune("info " + p.ply, d), "plant.ply");
}

TEST(Cli, BadParameters) {
    prepared p("badparams");
    const temp_dir& d = p.dir;
    std::string base = "prune " + p.file + " -o " + d / "o.ply" + " ";
    expect_clean_error(run_sprune(base + "--u 0.5 --h 1", d), "h must be");
    expect_clean_error(run_sprune(base + "--u 0.5 --h 0.5", d), "h must be");
    expect_clean_error(run_sprune(base + "--u 0.5 --transition 0.6", d), "transition");
    expect_clean_error(run_sprune(base + "--u 0.5 --transition -0.1", d), "transition");
    expect_clean_error(run_sprune(base + "--u 0.5 --kmax 0.5", d), "kmax");
    expect_clean_error(run_sprune(base + "--distance -3", d), "distance");
    expect_clean_error(run_sprune(base + "--u 0", d), "u must be");
    expect_clean_error(run_sprune(base + "--u 1.5", d), "u must be");
    expect_clean_error(run_sprune(base + "--u -0.2", d), "u must be");
    expect_clean_error(run_sprune(base, d), "--u");
    expect_clean_error(run_sprune(base + "--u 0.5 --z 3", d), "excludes");
    expect_clean_error(run_sprune(base + "--u abc", d), "u");
    expect_clean_error(run_sprune("prepare " + p.ply + " -o " + d / "x.sprune --order sorted", d), "sorted");
    expect_clean_error(run_sprune("prepare " + p.ply + " -o " + d / "x.sprune --scale-mode long", d), "long");
    expect_clean_error(run_sprune("prepare " + p.ply + " -o " + d / "x.sprune --weld -1", d), "weld");
    expect_clean_error(run_sprune("generate plant --leaves 0 -o " + d / "x.ply", d), "leaf");
    expect_clean_error(run_sprune("prune " + p.file + " --u 0.5 -o " + d / "no/such/folder/o.ply", d), "o.ply");
    EXPECT_FALSE(std::filesystem::exists(d / "o.ply"));
}

// Coordinates near 1e24 are legal (their squares overflow a float): render,
// given no distance, places the camera by the object's size; a scene may
// scale a plant by 1e30.
TEST(Cli, HugeCoordinatesRender) {
    temp_dir d("range-ends");
    // Two triangles 1e18 across, 2e24 apart: areas and positions fit a float.
    std::ofstream(d / "huge.ply") << "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\n"
                                     "property float y\nproperty float z\nelement face 2\n"
                                     "property list uchar int vertex_indices\nend_header\n"
                                     "-1e24 0 0\n-1e24 1e18 0\n-1e24 0 1e18\n"
                                     "1e24 0 0\n1e24 1e18 0\n1e24 0 1e18\n3 0 1 2\n3 3 4 5\n";
    run_result r = run_sprune("prepare " + d / "huge.ply" + " -o " + d / "huge.sprune", d);
    ASSERT_EQ(r.code, 0) << r.err;
    r = run_sprune("render " + d / "huge.sprune" + " --u 1 --height 8 --spp 1 -o " + d / "huge.png", d);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    EXPECT_TRUE(std::filesystem::is_regular_file(d / "huge.png"));
    // A plant scaled by 1e30 in a scene, likewise.
    r = run_sprune("generate plant --leaves 50 -o " + d / "plant.ply", d);
    ASSERT_EQ(r.code, 0) << r.err;
    r = run_sprune("prepare " + d / "plant.ply" + " -o " + d / "plant.sprune", d);
    ASSERT_EQ(r.code, 0) << r.err;
    std::ofstream(d / "scaled.json") << "{\"objects\": [{\"file\": \"plant.sprune\", \"transform\": "
                                        "[1e30, 0, 0, 0, 0, 1e30, 0, 0, 0, 0, 1e30, 0]}],"
                                        " \"image\": {\"width\": 8, \"height\": 8, \"spp\": 1}}\n";
    r = run_sprune("render " + d / "scaled.json" + " -o " + d / "scaled.png", d);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    EXPECT_FLOAT_EQ(length(vec3f{1e24f, 1e24f, 0}), 1.41421356e24f);
    EXPECT_FLOAT_EQ(length(vec3f{3e-30f, 4e-30f, 0}), 5e-30f);
    // A length that is not zero normalizes to a unit vector, however small
    // (1 / 5e-40 is past a float: a sun direction of that size was lost).
    for (const vec3f tiny : {vec3f{3e-40f, 4e-40f, 0}, vec3f{1e-44f, 0, 0}, vec3f{3e-30f, 4e-30f, 0}}) {
        const vec3f unit = normalize(tiny);
        EXPECT_TRUE(is_finite(unit)) << tiny.x;
        EXPECT_NEAR(length(unit), 1.0f, 1e-3f) << tiny.x;
    }
}

// Flags given explicitly override a scene's values, so a value a flag
// replaces is not refused; one it does not replace still is, naming the key.
TEST(Cli, FlagsOverrideTheSceneValuesTheyReplace) {
    temp_dir d("scene-overrides");
    ASSERT_EQ(run_sprune("generate plant --leaves 50 -o " + d / "plant.ply", d).code, 0);
    ASSERT_EQ(run_sprune("prepare " + d / "plant.ply" + " -o " + d / "plant.sprune", d).code, 0);
    std::ofstream(d / "scene.json") << "{\"objects\": [{\"file\": \"plant.sprune\"}], \"camera\": {\"fov\": 200},"
                                       " \"sun\": {\"direction\": [0, 0, 0]},"
                                       " \"image\": {\"width\": 0, \"height\": 0, \"spp\": 100, \"u_levels\": 0,"
                                       " \"prepass_divisor\": 0, \"memory_budget\": -1}}\n";
    const std::string flags =
        " --spp 1 --width 8 --height 8 --fov 40 --sun-dir 0,0,1 --u-levels 4 --prepass-divisor 1 --memory-budget 8G";
    run_result r = run_sprune("render " + d / "scene.json" + flags + " -o " + d / "scene.png", d);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(std::filesystem::is_regular_file(d / "scene.png"));
    // Each key is still the scene's to break where its flag is left out.
    const std::pair<const char*, const char*> cases[] = {
        {"--spp 1", "image.spp: must be in [1, 64] (got 100)"}, {"--width 8", "image.width"},
        {"--height 8", "image.height"},  {"--fov 40", "camera.fov"},
        {"--sun-dir 0,0,1", "sun.direction: must not be zero"}, {"--u-levels 4", "image.u_levels"},
        {"--prepass-divisor 1", "image.prepass_divisor"},
        {"--memory-budget 8G", "image.memory_budget: expected a number of bytes >= 0"}};
    for (auto [flag, message] : cases) {
        std::string without = flags;
        without.erase(without.find(std::string(" ") + flag), std::string(flag).size() + 1);
        r = run_sprune("render " + d / "scene.json" + without + " -o " + d / "refused.png", d);
        expect_clean_error(r, message);
        EXPECT_NE(r.err.find("scene.json: "), std::string::npos) << r.err;
    }
    EXPECT_FALSE(std::filesystem::exists(d / "refused.png"));
    // A sequence's frames likewise: --frames replaces a range the scene has wrong.
    std::ofstream(d / "frames.json") << "{\"objects\": [{\"file\": \"plant.sprune\"}], \"frames\": [5, 2],"
                                        " \"image\": {\"width\": 8, \"height\": 8, \"spp\": 1}}\n";
    r = run_sprune("render " + d / "frames.json" + " --frames 0-0 -o " + d / "frame.%04d.png", d);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(std::filesystem::is_regular_file(d / "frame.0000.png"));
    expect_clean_error(run_sprune("render " + d / "frames.json" + " -o " + d / "frame.%04d.png", d), "frames: expected [A, B]");
}
