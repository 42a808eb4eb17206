// Every writer of every output on a full filesystem, and on one whose
// rename fails: the command fails with one line and a non-zero exit, the
// destination keeps its old bytes (or, for a command that writes several
// files, each is the old file or the complete new one), and none of the
// writer's temporaries is left. Run through the CLI, as a user would.
//
// The full filesystem is a small tmpfs mounted in a mount namespace of the
// test's own (as root; else in a user namespace, where the kernel allows
// one), filled but for `room` bytes, for several rooms: each write can fail
// at the first byte, in the middle or near the end. The rename failure is
// an LD_PRELOAD shim (tests/shim/fail_rename.cpp).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.h"
#include "sprune/plant.h"
#include "sprune/render/image.h"
#include "sprune/mesh.h"
#include "test_util.h"

using namespace sprune;
using namespace sprune::testing;
namespace fs = std::filesystem;

namespace {

bool write_proc(const std::string& path, const std::string& text) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) return false;
    const bool ok = ::write(fd, text.data(), text.size()) == ssize_t(text.size());
    ::close(fd);
    return ok;
}

// Enters a mount namespace of this process's own (so that no mount outlives
// the test), as root or in a user namespace. Empty when it did, else why not.
std::string enter_mount_namespace() {
    static std::string why = "not tried";
    static bool tried = false;
    if (tried) return why;
    tried = true;
    const uid_t uid = ::getuid();
    const gid_t gid = ::getgid();
    if (::unshare(CLONE_NEWNS) != 0) {
        if (::unshare(CLONE_NEWUSER | CLONE_NEWNS) != 0)
            return why = std::string("cannot make a mount namespace: ") + std::strerror(errno);
        if (!write_proc("/proc/self/setgroups", "deny") ||
            !write_proc("/proc/self/uid_map", "0 " + std::to_string(uid) + " 1\n") ||
            !write_proc("/proc/self/gid_map", "0 " + std::to_string(gid) + " 1\n"))
            return why = std::string("cannot map the user namespace's ids: ") + std::strerror(errno);
    }
    if (::mount("none", "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0)
        return why = std::string("cannot make the mounts private: ") + std::strerror(errno);
    return why = "";
}

std::string tree_listing(const std::string& dir) {
    std::string list;
    std::error_code ec;
    for (const auto& e : fs::recursive_directory_iterator(dir, ec)) list += e.path().string() + "\n";
    return list;
}

// Every regular file under dir, by path relative to it.
std::map<std::string, std::string> files_under(const std::string& dir) {
    std::map<std::string, std::string> files;
    for (const auto& e : fs::recursive_directory_iterator(dir))
        if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = slurp(e.path().string());
    return files;
}

// The inputs the writers read, made once per test process in a folder of its own.
struct inputs {
    std::string dir;
    explicit inputs(const std::string& folder) : dir(folder) {
        plant_params params;
        params.leaves = 300;
        write_mesh(dir + "/plant.ply", generate_plant(params));
        temp_dir scratch("full-disk-inputs");
        // Uncalibrated: the writers' cases read it, and what a full disk does
        // to prepare's calibrated output is the prepare case's.
        run_result r = run_sprune("prepare " + dir + "/plant.ply -o " + dir + "/plant.sprune --no-calibrate", scratch);
        EXPECT_EQ(r.code, 0) << r.err;
        for (const char* sub : {"ref", "test", "frames"}) fs::create_directories(dir + "/" + sub);
        for (int f = 1; f <= 3; ++f) {
            image a(24, 16), b(24, 16);
            for (size_t i = 0; i < a.rgba.size(); ++i) {
                a.rgba[i] = float((i * 7 + size_t(f) * 13) % 97) / 97.0f;
                b.rgba[i] = float((i * 11 + size_t(f) * 5) % 89) / 89.0f;
            }
            char name[32];
            std::snprintf(name, sizeof name, "frame.%04d.png", f);
            write_image(dir + "/ref/" + name, a);
            write_image(dir + "/test/" + name, b);
            write_image(dir + "/frames/" + name, a);
        }
        write_file(dir + "/scene.json",
                   "{\"camera\": {\"keyframes\": [{\"frame\": 1, \"position\": [0, -4, 1], \"look_at\": [0, 0, 1]},"
                   " {\"frame\": 3, \"position\": [0, -6, 1], \"look_at\": [0, 0, 1]}]},"
                   " \"image\": {\"width\": 32, \"height\": 24, \"spp\": 2},"
                   " \"objects\": [{\"file\": \"plant.sprune\"}]}\n");
    }
};

struct writer_case {
    std::string name;
    std::string args;                // {in}: the inputs' folder, {out}: the folder written
    std::vector<std::string> dests;  // files in {out} that exist before the run
    std::string tool;                // a program the writer needs, else empty
};

std::string substitute(std::string text, const std::string& in, const std::string& out) {
    for (size_t at; (at = text.find("{in}")) != std::string::npos;) text.replace(at, 4, in);
    for (size_t at; (at = text.find("{out}")) != std::string::npos;) text.replace(at, 5, out);
    return text;
}

// Whether the file at path is the complete new output the reference run
// wrote (at ref): byte for byte, except where a run's own numbers differ
// from run to run (timings in a JSON file, the time an EXR was written), so
// a JSON file must parse and an image hold the same pixels.
bool is_complete_new(const std::string& path, const std::string& ref) {
    const std::string bytes = slurp(path), expected = slurp(ref);
    if (bytes == expected) return true;
    const std::string ext = fs::path(path).extension().string();
    try {
        if (ext == ".json") {
            const nlohmann::json a = nlohmann::json::parse(bytes), b = nlohmann::json::parse(expected);
            return a.size() == b.size();
        }
        if (ext == ".exr" || ext == ".png") {
            const image a = read_image(path), b = read_image(ref);
            return a.width == b.width && a.height == b.height && a.rgba == b.rgba;
        }
    } catch (const std::exception&) {
    }
    return false;
}

const std::string old_bytes = "the old file, which a failed write must keep\n";

// Puts the old destinations in out (its folders made).
void plant_old_files(const std::string& out, const writer_case& w) {
    for (const std::string& d : w.dests) {
        fs::create_directories(fs::path(out + "/" + d).parent_path());
        write_file(out + "/" + d, old_bytes);
    }
}

// Fills the filesystem of dir but for about room bytes (whole pages).
void fill_but(const std::string& dir, size_t room) {
    const std::string reserve = dir + "/.reserve", filler = dir + "/.filler";
    write_file(reserve, std::string(room, 'r'));
    const int fd = ::open(filler.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    ASSERT_GE(fd, 0);
    const std::string block(1 << 16, 'f');
    for (;;) {
        const ssize_t n = ::write(fd, block.data(), block.size());
        if (n > 0) continue;
        ASSERT_EQ(errno, ENOSPC) << std::strerror(errno);
        break;
    }
    // Pages at the end of a partly written block.
    for (char c = 'g'; ::write(fd, &c, 1) == 1;) {
    }
    ::close(fd);
    ASSERT_EQ(::unlink(reserve.c_str()), 0);
}

// The writer's own temporaries under dir (the hidden `.NAME.tmp.` files).
std::vector<std::string> temporaries_under(const std::string& dir) {
    std::vector<std::string> found;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
        const std::string name = e.path().filename().string();
        if (name.size() > 1 && name[0] == '.' && name.find(".tmp.") != std::string::npos) found.push_back(name);
    }
    return found;
}

// The contract of a failed write, after a run into out that failed.
void expect_failed_cleanly(const run_result& r, const std::string& out, const writer_case& w,
                           const std::string& reference, const std::string& what) {
    EXPECT_EQ(r.code, 1) << what << ": " << r.err;
    EXPECT_EQ(r.err.rfind("sprune: error: ", 0), 0u) << what << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << what << ": " << r.err;
    for (const std::string& d : w.dests) {
        const std::string now = slurp(out + "/" + d);
        EXPECT_TRUE(now == old_bytes || is_complete_new(out + "/" + d, reference + "/" + d))
            << what << ": " << d << " is neither the old file nor the complete new one (" << now.size()
            << " bytes)";
    }
    EXPECT_EQ(temporaries_under(out), std::vector<std::string>{}) << what;
}

void PrintTo(const writer_case& w, std::ostream* os) { *os << w.name; }

class FullDisk : public ::testing::TestWithParam<writer_case> {};

// The reference: the command's files written on a roomy filesystem.
std::string reference_run(const writer_case& w, const inputs& in, const temp_dir& dir, size_t& pages) {
    const std::string out = dir / "reference";
    fs::create_directories(out);
    plant_old_files(out, w);
    run_result r = run_sprune(substitute(w.args, in.dir, out), dir);
    EXPECT_EQ(r.code, 0) << r.err;
    std::map<std::string, std::string> files = files_under(out);
    pages = 0;
    for (const auto& [name, bytes] : files) pages += (bytes.size() + 4095) / 4096;
    for (const std::string& d : w.dests)
        EXPECT_NE(files[d], old_bytes) << w.name << ": the reference run did not write " << d;
    return out;
}

TEST_P(FullDisk, FailsAndKeepsTheOldFile) {
    const writer_case& w = GetParam();
    if (!w.tool.empty() && !have_program(w.tool)) GTEST_SKIP() << w.tool << " is not installed";
    const std::string why = enter_mount_namespace();
    if (!why.empty()) GTEST_SKIP() << "no tmpfs to fill: " << why;
    temp_dir dir("full-disk-" + w.name);
    fs::create_directories(dir / "in");
    const inputs in(dir / "in");
    size_t pages = 0;
    const std::string reference = reference_run(w, in, dir, pages);
    ASSERT_GT(pages, 0u);
    // Room for nothing, for a few pages, for about half and for all but the
    // last page of what the command writes; then enough room for it all.
    std::vector<size_t> rooms = {0, 1, 2, 4, pages / 2, pages - 1, pages + 16};
    const std::string mount_point = dir / "full";
    for (const size_t room : rooms) {
        const std::string what = w.name + " with " + std::to_string(room) + " pages free";
        fs::create_directories(mount_point);
        ASSERT_EQ(::mount("tmpfs", mount_point.c_str(), "tmpfs", 0,
                          ("size=" + std::to_string(4 * pages + 256) + "k,mode=0755").c_str()),
                  0)
            << std::strerror(errno);
        const std::string out = mount_point + "/out";
        fs::create_directories(out);
        plant_old_files(out, w);
        fill_but(mount_point, room * 4096);
        run_result r = run_sprune(substitute(w.args, in.dir, out), dir);
        if (r.code == 0) {
            // Success is honest only when every file is the complete new one.
            for (const std::string& d : w.dests)
                EXPECT_TRUE(is_complete_new(out + "/" + d, reference + "/" + d))
                    << what << ": exit 0, but " << d << " is not the file written with room to spare ("
                    << slurp(out + "/" + d).size() << " bytes, not " << slurp(reference + "/" + d).size()
                    << "); " << r.out;
            EXPECT_EQ(temporaries_under(out), std::vector<std::string>{}) << what;
        } else {
            expect_failed_cleanly(r, out, w, reference, what);
        }
        if (room == 0) {
            EXPECT_NE(r.code, 0) << what << ": succeeded with no room at all\n" << tree_listing(out);
        }
        if (room == pages + 16) {
            EXPECT_EQ(r.code, 0) << what << ": " << r.err;
        }
        ASSERT_EQ(::umount2(mount_point.c_str(), MNT_DETACH), 0) << std::strerror(errno);
    }
}

TEST_P(FullDisk, FailsWhenTheRenameFails) {
    const writer_case& w = GetParam();
    if (!w.tool.empty() && !have_program(w.tool)) GTEST_SKIP() << w.tool << " is not installed";
    temp_dir dir("rename-fails-" + w.name);
    fs::create_directories(dir / "in");
    const inputs in(dir / "in");
    size_t pages = 0;
    const std::string reference = reference_run(w, in, dir, pages);
    const std::string out = dir / "out";
    fs::create_directories(out);
    plant_old_files(out, w);
    run_result r = run_sprune_command(std::string("LD_PRELOAD=") + SPRUNE_FAIL_RENAME_LIB + " ",
                                      substitute(w.args, in.dir, out), dir);
    expect_failed_cleanly(r, out, w, reference, w.name + " with rename failing");
    EXPECT_NE(r.err.find("cannot replace"), std::string::npos) << r.err;
    for (const std::string& d : w.dests) EXPECT_EQ(slurp(out + "/" + d), old_bytes) << d;
}

// Every command's every kind of output.
const writer_case writer_cases[] = {
    {"generate_plant", "generate plant -o {out}/p.ply --leaves 2000", {"p.ply"}, ""},
    {"generate_field", "generate field -o {out}/f.sprune --blades 3000", {"f.sprune"}, ""},
    {"generate_landscape",
     "generate landscape -o {out}/s.json --leaves 2000 --species 1 --leaves-per-shape 1000",
     {"s.json"}, ""},
    {"prepare", "prepare {in}/plant.ply -o {out}/p.sprune", {"p.sprune"}, ""},
    {"prune_ply", "prune {in}/plant.sprune --u 0.5 -o {out}/p.ply", {"p.ply"}, ""},
    {"prune_obj", "prune {in}/plant.sprune --u 0.5 -o {out}/p.obj", {"p.obj"}, ""},
    {"prune_glb", "prune {in}/plant.sprune --u 0.5 -o {out}/p.glb", {"p.glb"}, ""},
    {"prune_gltf", "prune {in}/plant.sprune --u 0.5 -o {out}/p.gltf", {"p.gltf"}, ""},
    {"render_png", "render {in}/plant.sprune --u 0.5 --height 64 --spp 2 -o {out}/r.png", {"r.png"}, ""},
    {"render_exr", "render {in}/plant.sprune --u 0.5 --height 64 --spp 2 -o {out}/r.exr", {"r.exr"}, ""},
    {"render_stats",
     "render {in}/plant.sprune --u 0.5 --height 16 --spp 1 -o {out}/r.png --stats {out}/r.json",
     {"r.json", "r.png"}, ""},
    {"render_sequence", "render {in}/scene.json -o {out}/frame.%04d.png --stats {out}/stats.%04d.json",
     {"frame.0001.png", "frame.0003.png", "stats.0002.json"}, ""},
    {"flicker_csv", "flicker {in}/ref {in}/test --csv {out}/f.csv", {"f.csv"}, ""},
    {"flicker_plot", "flicker {in}/ref {in}/test --plot {out}/f.png", {"f.png"}, "gnuplot"},
    {"plot_curves_data", "plot curves -o {out}/c --no-plot", {"c/figure3.csv", "c/figure6.gp"}, ""},
    {"plot_curves", "plot curves -o {out}/c --samples 20", {"c/figure3.png", "c/figure6.png"}, "gnuplot"},
    {"video", "video {in}/frames -o {out}/m.mp4", {"m.mp4"}, "ffmpeg"},
    {"demo", "demo -o {out}/d --leaves 2000", {"d/plant.ply", "d/plant.sprune", "d/pruned_z10.ply"}, ""},
};

INSTANTIATE_TEST_SUITE_P(Writers, FullDisk, ::testing::ValuesIn(writer_cases),
                         [](const ::testing::TestParamInfo<writer_case>& param) { return param.param.name; });

// Standard output is an output too: redirected to a full device, a command
// that prints its result fails.
TEST(FullDisk, StandardOutputOnAFullDevice) {
    if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
    temp_dir dir("full-stdout");
    const inputs in(dir.path.string());
    const std::string err = dir / "err";
    for (const std::string& args : {"info " + in.dir + "/plant.sprune --json",
                                    "compare " + in.dir + "/ref/frame.0001.png " + in.dir + "/test/frame.0001.png",
                                    "plot curves -o " + in.dir + "/curves --no-plot"}) {
        const int status =
            std::system((std::string(SPRUNE_CLI_PATH) + " " + args + " >/dev/full 2>" + err + " </dev/null").c_str());
        ASSERT_TRUE(WIFEXITED(status)) << args;
        const std::string message = slurp(err);
        EXPECT_EQ(WEXITSTATUS(status), 1) << args << ": " << message;
        EXPECT_EQ(message.rfind("sprune: error: standard output: write failed", 0), 0u) << args << ": " << message;
        EXPECT_EQ(std::count(message.begin(), message.end(), '\n'), 1) << args << ": " << message;
    }
}

}  // namespace
