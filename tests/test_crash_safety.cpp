// Crash safety of the .sprune writer: `sprune prepare` (with its
// calibration and without) killed with SIGKILL at random moments while it
// writes over an existing file leaves the destination either the complete
// old file or the complete new one, checksums valid; the next successful
// write removes the temporaries the killed writers left.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "cli_util.h"
#include "sprune/file.h"
#include "sprune/plant.h"
#include "sprune/render/image.h"
#include "sprune/mesh.h"
#include "sprune/text_file.h"
#include "test_util.h"

extern char** environ;

using namespace sprune;
using namespace sprune::testing;

namespace {

using clock_type = std::chrono::steady_clock;

// Starts `sprune ARGS...` with its output discarded; returns its pid.
pid_t spawn_sprune(const std::vector<std::string>& args) {
    std::vector<std::string> words = {SPRUNE_CLI_PATH};
    words.insert(words.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    EXPECT_EQ(rc, 0) << "cannot start " << argv[0];
    return rc == 0 ? pid : -1;
}

// The pid of a process that has ended (a `sprune --version` run and
// reaped), for temporaries of a dead writer; -1 if it could not be run.
pid_t dead_pid() {
    const pid_t pid = spawn_sprune({"--version"});
    if (pid <= 0 || ::waitpid(pid, nullptr, 0) != pid) return -1;
    return pid;
}

// The temporaries of destination `name` in folder, by the writer's naming.
std::vector<std::string> temporaries(const std::string& folder, const std::string& name) {
    std::vector<std::string> found;
    for (const auto& entry : std::filesystem::directory_iterator(folder)) {
        const std::string file = entry.path().filename().string();
        if (file.rfind("." + name + ".tmp.", 0) == 0) found.push_back(file);
    }
    return found;
}

bool verifies(const std::string& path) {
    try {
        sprune_reader reader(path);
        return reader.verify_all();
    } catch (const error& e) {
        ADD_FAILURE() << e.what();
        return false;
    }
}

// How one lane of kills went.
struct lane_result {
    int landed_old = 0, landed_new = 0, finished = 0, during_write = 0;
    std::string failure;  // the first check that failed, or ""
};

// Whether a temporary of destination `name` written by pid exists.
bool has_temporary(const std::string& folder, const std::string& name, pid_t pid) {
    const std::string prefix = "." + name + ".tmp." + std::to_string(pid) + ".";
    for (const std::string& file : temporaries(folder, name))
        if (file.rfind(prefix, 0) == 0) return true;
    return false;
}

// `rounds` kills of prepare (with flags) writing over dest, which holds
// versions[0] first. Each round writes the version dest does not hold and kills the
// writer: even rounds after a delay spread over a whole run (start-up,
// reading, finding elements, ordering, writing, and a little past),
// odd rounds once its temporary has appeared, after a delay spread over the
// write's measured duration and a fifth as much again (so some land after
// the rename). Then dest must be one version or the other, byte for byte,
// and verify.
lane_result kill_lane(const std::string& ply, const std::vector<std::string>& flags, const std::string& dest,
                      const std::string (&versions)[2], const std::string (&seeds)[2], int rounds,
                      double run_seconds, double write_seconds, uint64_t seed) {
    const std::filesystem::path dest_path(dest);
    const std::string folder = dest_path.parent_path().string(),
                      name = dest_path.filename().string();
    std::mt19937_64 random(seed);
    lane_result r;
    int current = 0;  // the version dest holds
    for (int round = 0; round < rounds && r.failure.empty(); ++round) {
        const int target = 1 - current;
        const bool in_write = round % 2 == 1;
        const double delay = std::uniform_real_distribution<double>(
            0.0, in_write ? 1.2 * write_seconds : 1.1 * run_seconds)(random);
        std::vector<std::string> args = {"prepare", ply, "-o", dest, "--seed", seeds[target]};
        args.insert(args.end(), flags.begin(), flags.end());
        const pid_t pid = spawn_sprune(args);
        if (pid <= 0) return r;
        int status = 0;
        bool reaped = false;
        if (in_write) {  // wait for the write to begin, or the run to end
            const auto give_up =
                clock_type::now() + std::chrono::duration<double>(10 * run_seconds + 10);
            while (!has_temporary(folder, name, pid) && clock_type::now() < give_up) {
                if (::waitpid(pid, &status, WNOHANG) == pid) {
                    reaped = true;
                    break;
                }
                std::this_thread::sleep_for(std::chrono::microseconds(200));
            }
        }
        if (!reaped) {
            std::this_thread::sleep_for(std::chrono::duration<double>(delay));
            const bool writing = has_temporary(folder, name, pid);
            ::kill(pid, SIGKILL);
            if (::waitpid(pid, &status, 0) != pid) r.failure = "waitpid failed";
            // The temporary is there after the kill only if the writer had it open.
            if (writing && has_temporary(folder, name, pid)) ++r.during_write;
        }
        if (WIFEXITED(status)) {
            if (WEXITSTATUS(status) != 0)
                r.failure = "prepare failed with " + std::to_string(WEXITSTATUS(status));
            ++r.finished;
        }

        const std::string now = slurp(dest);
        const bool is_old = now == versions[current], is_new = now == versions[target];
        if (!is_old && !is_new)
            r.failure = "round " + std::to_string(round) + ": the destination is neither file (" +
                        std::to_string(now.size()) + " bytes)";
        else if (!verifies(dest))
            r.failure = "round " + std::to_string(round) + ": the destination does not verify";
        if (is_new) {
            ++r.landed_new;
            current = target;
        } else {
            ++r.landed_old;
        }
    }
    return r;
}

// A plant of `leaves` leaves is prepared (with flags) with two seeds: two
// complete files, A and B, byte-different. `lanes` lanes (one a core, on as
// many destinations) of `rounds` rounds each: each round starts `sprune
// prepare` of the version its destination does not hold and SIGKILLs it at
// a seeded random moment (kill_lane), then checks the destination is
// byte-identical to the old or the new complete file and passes checksum
// verification.
void kill_prepare(const std::string& name, uint64_t leaves, const std::vector<std::string>& flags, int lanes,
                  int rounds) {
    temp_dir dir(name);
    const std::string ply = dir / "plant.ply";
    plant_params plant;
    plant.leaves = leaves;
    write_ply(ply, generate_plant(plant));
    std::string flag_words;
    for (const std::string& flag : flags) flag_words += " " + flag;

    // The two complete files, and one run's timings: the write, and for a
    // calibrating prepare the calibration and the second write that follow
    // it (the staged temporary lives through them).
    ASSERT_EQ(run_sprune("prepare " + ply + " -o " + dir / "a.sprune --seed 1" + flag_words, dir).code, 0);
    const auto started = clock_type::now();
    run_result timed = run_sprune("prepare " + ply + " -o " + dir / "b.sprune --seed 2 --json" + flag_words, dir);
    const double run_seconds = std::chrono::duration<double>(clock_type::now() - started).count();
    ASSERT_EQ(timed.code, 0) << timed.err;
    const nlohmann::json stats = nlohmann::json::parse(timed.out);
    const double calibrate_seconds = stats["calibrate_seconds"].get<double>();
    const double write_seconds = stats["write_seconds"].get<double>() *
                                 (calibrate_seconds > 0 ? 2 : 1) + calibrate_seconds;
    const std::string versions[2] = {slurp(dir / "a.sprune"), slurp(dir / "b.sprune")};
    const std::string seeds[2] = {"1", "2"};
    ASSERT_NE(versions[0], versions[1]);

    // Every destination exists before any lane starts: a lane holds a
    // reference to its name, which a push_back while it runs would move
    // (a use after free: sanitized runs reported it, now and then, and
    // Release runs read an empty name).
    std::vector<std::string> dests;
    for (int lane = 0; lane < lanes; ++lane) {
        dests.push_back(dir / ("dest" + std::to_string(lane)) + ".sprune");
        std::filesystem::copy_file(dir / "a.sprune", dests.back());
    }
    std::vector<lane_result> results(lanes);
    std::vector<std::thread> threads;
    const auto loop_start = clock_type::now();
    for (int lane = 0; lane < lanes; ++lane) {
        threads.emplace_back([&, lane] {
            results[lane] = kill_lane(ply, flags, dests[lane], versions, seeds, rounds, run_seconds, write_seconds,
                                      20261215 + lane);
        });
    }
    for (std::thread& t : threads) t.join();
    const double loop_seconds =
        std::chrono::duration<double>(clock_type::now() - loop_start).count();

    lane_result total;
    for (const lane_result& r : results) {
        EXPECT_EQ(r.failure, "");
        total.landed_old += r.landed_old;
        total.landed_new += r.landed_new;
        total.finished += r.finished;
        total.during_write += r.during_write;
    }
    EXPECT_EQ(total.landed_old + total.landed_new, lanes * rounds);
    std::printf(
        "[ crash    ] prepare%s: %d kills: %d left the old file, %d the new one (%d of these runs had "
        "finished), %d killed while writing (temporary left); one run %.2f s, its write %.3f s; "
        "kills %.1f s\n",
        flag_words.c_str(), lanes * rounds, total.landed_old, total.landed_new, total.finished,
        total.during_write, run_seconds, write_seconds, loop_seconds);
    // The kills must reach the write itself, or the test shows nothing.
    EXPECT_GT(total.during_write, 0);

    // The next successful write replaces the file and removes what the
    // killed writers left (their processes are gone).
    for (const std::string& dest : dests) {
        const bool holds_a = slurp(dest) == versions[0];
        run_result last = run_sprune(
            "prepare " + ply + " -o " + dest + " --seed " + seeds[holds_a ? 1 : 0] + flag_words, dir);
        ASSERT_EQ(last.code, 0) << last.err;
        EXPECT_EQ(slurp(dest), versions[holds_a ? 1 : 0]);
        EXPECT_TRUE(verifies(dest));
        const std::string dest_name = std::filesystem::path(dest).filename().string();
        EXPECT_EQ(temporaries(dir.path.string(), dest_name), std::vector<std::string>{}) << dest_name;
    }
}

}  // namespace

// The writer alone: 20,000 leaves (a 3 MB file), two lanes of 25 kills.
TEST(CrashSafety, KilledPrepareLeavesTheOldOrTheNewFile) { kill_prepare("crash", 20000, {"--no-calibrate"}, 2, 25); }

// Calibrating (the default): the uncalibrated file staged in a temporary of
// the output, measured, then the output written; a kill at any of these
// leaves the old file. 600 leaves at a coarse resolution (a run of under a
// second), one lane of 10 kills.
TEST(CrashSafety, KilledCalibratingPrepareLeavesTheOldOrTheNewFile) {
    kill_prepare("crash-calibrating", 600, {"--directions", "6", "--resolution", "32"}, 1, 10);
}

// What a successful write removes: temporaries of its own destination whose
// writer is dead. A live writer's (here the test's parent, alive), another
// destination's, and names that only look alike are left.
TEST(CrashSafety, OnlyDeadWritersTemporariesAreRemoved) {
    const std::string dir = test_dir();
    const pid_t dead = dead_pid();
    ASSERT_GT(dead, 0);
    const auto tmp = [](const std::string& dest, long pid, const std::string& hex) {
        return "." + dest + ".tmp." + std::to_string(pid) + "." + hex;
    };
    const std::string stale = tmp("o.sprune", dead, "0badf00d");
    const std::vector<std::string> kept = {
        tmp("o.sprune", ::getppid(), "00000001"),  // a live writer
        tmp("other.sprune", dead, "00000002"),     // another destination
        tmp("o.sprune", dead, "nothex!!"),         // not the writer's name
        tmp("o.sprune", dead, "123"),
        ".o.sprune.tmp.0.00000003",  // pid 0 would mean "my process group" to kill()
    };
    for (const std::string& file : kept) write_file(dir + "/" + file, "x");
    write_file(dir + "/" + stale, "x");

    element_set set;  // an empty set is a valid file
    write_sprune(dir + "/o.sprune", set, {});
    EXPECT_FALSE(std::filesystem::exists(dir + "/" + stale));
    for (const std::string& file : kept)
        EXPECT_TRUE(std::filesystem::exists(dir + "/" + file)) << file;
    // Failed writes remove nothing but their own temporary.
    write_file(dir + "/" + stale, "x");
    set.elements.resize(1);  // owns no faces: refused before anything is written
    EXPECT_THROW(write_sprune(dir + "/o.sprune", set, {}), error);
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + stale));
}

// Every other writer (tables, scenes, meshes, images) goes through the same
// output_file, with the suffix a program choosing the format by extension
// needs: each removes its own destination's dead writers' temporaries, and
// leaves the rest, as write_sprune does.
TEST(CrashSafety, EveryWriterRemovesDeadWritersTemporaries) {
    const std::string dir = test_dir();
    const pid_t dead = dead_pid();
    ASSERT_GT(dead, 0);
    const auto tmp = [](const std::string& dest, long pid, const std::string& suffix) {
        return "." + dest + ".tmp." + std::to_string(pid) + ".0badf00d" + suffix;
    };
    plant_params params;
    params.leaves = 20;
    const mesh plant = generate_plant(params);
    image img(4, 3);
    struct writer {
        std::string destination, suffix;
        std::function<void(const std::string&)> write;
    };
    const std::vector<writer> writers = {
        {"t.txt", "", [](const std::string& p) { write_text_file(p, "text\n"); }},
        {"m.ply", "", [&](const std::string& p) { write_mesh(p, plant); }},
        {"m.obj", "", [&](const std::string& p) { write_mesh(p, plant); }},
        {"m.glb", "", [&](const std::string& p) { write_mesh(p, plant); }},
        {"i.png", ".png", [&](const std::string& p) { write_image(p, img); }},
        {"i.exr", ".exr", [&](const std::string& p) { write_image(p, img); }},
    };
    for (const writer& w : writers) {
        const std::string stale = tmp(w.destination, dead, w.suffix);
        const std::vector<std::string> kept = {
            tmp(w.destination, ::getppid(), w.suffix),      // a live writer
            tmp("other" + w.destination, dead, w.suffix),  // another destination
            tmp(w.destination, dead, w.suffix + "~"),      // not the writer's name
            // Other destinations whose names begin like this one's temporaries
            // (with a dead pid: parsed as this one's, they would be removed).
            tmp(w.destination + ".tmp." + std::to_string(dead), dead, w.suffix),
            tmp(w.destination + ".tmp." + std::to_string(dead) + ".00000000" + w.suffix, dead, w.suffix),
        };
        for (const std::string& file : kept) write_file(dir + "/" + file, "x");
        write_file(dir + "/" + stale, "x");
        EXPECT_EQ(temporary_owner(stale, w.destination, w.suffix), long(dead)) << stale;
        w.write(dir + "/" + w.destination);
        EXPECT_TRUE(std::filesystem::is_regular_file(dir + "/" + w.destination)) << w.destination;
        EXPECT_FALSE(std::filesystem::exists(dir + "/" + stale)) << stale;
        for (const std::string& file : kept) EXPECT_TRUE(std::filesystem::exists(dir + "/" + file)) << file;
        // Nothing of the writer's own is left: only the planted files remain.
        std::vector<std::string> left = temporaries(dir, w.destination);
        std::sort(left.begin(), left.end());
        std::vector<std::string> expected = {kept[0], kept[2], kept[3], kept[4]};
        std::sort(expected.begin(), expected.end());
        EXPECT_EQ(left, expected) << w.destination;
    }
}

// A destination name of up to 255 bytes is legal; its temporary, 25 bytes
// and a suffix longer, takes a shortened name that still tells this
// destination's temporaries (and their writers) from another long name's.
TEST(CrashSafety, LongNamesGetTemporariesThatFit) {
    const std::string dir = test_dir();
    const pid_t dead = dead_pid();
    ASSERT_GT(dead, 0);
    const std::string start(240, 'n');
    for (const auto& [name, suffix] : std::vector<std::pair<std::string, std::string>>{
             {start + "-first.txt", ""}, {start + "-first.png", ".png"}, {std::string(255, 'x'), ""}}) {
        const std::string stem = name_within_limit(name, 25 + suffix.size());
        EXPECT_LE(1 + stem.size() + 5 + 10 + 9 + suffix.size(), 255u) << name;
        const std::string stale = "." + stem + ".tmp." + std::to_string(dead) + ".0badf00d" + suffix;
        // Another long name that begins alike: its dead writer's temporary stays.
        const std::string other =
            "." + name_within_limit(start + "-other.txt", 25 + suffix.size()) + ".tmp." + std::to_string(dead) +
            ".0badf00d" + suffix;
        EXPECT_EQ(temporary_owner(stale, name, suffix), long(dead)) << stale;
        EXPECT_EQ(temporary_owner(other, name, suffix), 0) << other;
        write_file(dir + "/" + stale, "x");
        write_file(dir + "/" + other, "x");
        if (suffix.empty())
            write_text_file(dir + "/" + name, "text\n");
        else
            write_image(dir + "/" + name, image(2, 2));
        EXPECT_TRUE(std::filesystem::is_regular_file(dir + "/" + name)) << name;
        EXPECT_FALSE(std::filesystem::exists(dir + "/" + stale)) << stale;
        EXPECT_TRUE(std::filesystem::exists(dir + "/" + other)) << other;
        std::filesystem::remove(dir + "/" + other);
    }
    // Through the command line: prepare to a 250-byte name.
    const std::string plant = dir + "/plant.ply", out = dir + "/" + std::string(243, 'p') + ".sprune";
    plant_params params;
    params.leaves = 20;
    write_ply(plant, generate_plant(params));
    temp_dir run("long-name");
    const run_result r = run_sprune("prepare " + plant + " -o " + out, run);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(std::filesystem::is_regular_file(out));
}

// Ctrl-C (SIGINT) or a kill (SIGTERM, SIGHUP) during a write: the process
// removes its temporary and ends by that signal; the old file stays.
TEST(CrashSafety, InterruptedPrepareRemovesItsTemporary) {
    const std::string dir = test_dir();
    plant_params params;
    params.leaves = 200000;
    write_mesh(dir + "/plant.ply", generate_plant(params));
    const std::string dest = dir + "/plant.sprune";
    write_file(dest, "the old file\n");
    for (const int signal_number : {SIGINT, SIGTERM, SIGHUP}) {
        SCOPED_TRACE(strsignal(signal_number));
        const pid_t pid = spawn_sprune({"prepare", dir + "/plant.ply", "-o", dest});
        ASSERT_GT(pid, 0);
        int status = 0;
        bool reaped = false;
        const auto give_up = clock_type::now() + std::chrono::seconds(60);
        while (!has_temporary(dir, "plant.sprune", pid) && clock_type::now() < give_up) {
            if (::waitpid(pid, &status, WNOHANG) == pid) {
                reaped = true;
                break;
            }
            std::this_thread::sleep_for(std::chrono::microseconds(200));
        }
        ASSERT_FALSE(reaped) << "prepare ended before its temporary was seen";
        ASSERT_TRUE(has_temporary(dir, "plant.sprune", pid)) << "no temporary within 60 s";
        ::kill(pid, signal_number);
        ASSERT_EQ(::waitpid(pid, &status, 0), pid);
        if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
            // The signal came after the rename: the new file is complete.
            EXPECT_TRUE(verifies(dest));
            write_file(dest, "the old file\n");
        } else {
            EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == signal_number) << status;
            EXPECT_EQ(slurp(dest), "the old file\n");
        }
        EXPECT_EQ(temporaries(dir, "plant.sprune"), std::vector<std::string>{});
    }
}

// A signal that another thread takes while a thread holds interrupts (a
// temporary made but not yet covered, a child started but not yet covered)
// waits for the holder: handled at once, the cleanup would miss what the
// holder is about to cover. Here a forked process covers a file, holds
// interrupts in a second thread and sends itself SIGTERM, which the main
// thread (not holding) receives; the holder then writes a mark. The process
// must end by SIGTERM after the mark, with the covered file removed.
TEST(CrashSafety, AnInterruptOnAnotherThreadWaitsForTheHolder) {
    const std::string dir = test_dir();
    const std::string covered = dir + "/covered", mark = dir + "/held-to-the-end";
    for (const int signal_number : {SIGINT, SIGTERM, SIGHUP}) {
        SCOPED_TRACE(strsignal(signal_number));
        write_file(covered, "a temporary\n");
        std::filesystem::remove(mark);
        const pid_t pid = ::fork();
        ASSERT_GE(pid, 0);
        if (pid == 0) {
            remove_temporaries_on_signals();
            interrupt_cleanup cleanup(covered, false);
            std::thread holder([&] {
                interrupts_held held;
                ::kill(::getpid(), signal_number);
                std::this_thread::sleep_for(std::chrono::milliseconds(300));
                const int fd = ::open(mark.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0666);
                if (fd >= 0) ::close(fd);
            });
            holder.join();
            ::_exit(3);  // not reached: the holder's end raises the signal
        }
        int status = 0;
        ASSERT_EQ(::waitpid(pid, &status, 0), pid);
        EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == signal_number) << status;
        EXPECT_TRUE(std::filesystem::exists(mark)) << "the handler ran while the other thread held interrupts";
        EXPECT_FALSE(std::filesystem::exists(covered)) << "the covered file was left";
    }
}

// The same for a run that writes through an external program: `sprune
// video` killed while "ffmpeg" (a stand-in that waits) runs removes the
// movie's temporary and its scratch folder of frames, and stops that ffmpeg
// (a kill of sprune alone would have left it running its 30 s).
TEST(CrashSafety, InterruptedVideoRemovesItsTemporaries) {
    const std::string dir = test_dir();
    std::filesystem::create_directories(dir + "/frames");
    std::filesystem::create_directories(dir + "/bin");
    std::filesystem::create_directories(dir + "/tmp");
    for (int f = 1; f <= 2; ++f) write_image(dir + "/frames/frame.000" + std::to_string(f) + ".png", image(8, 8));
    write_file(dir + "/bin/ffmpeg", "#!/bin/sh\necho $$ > " + dir + "/ffmpeg.pid\nexec sleep 30\n");
    std::filesystem::permissions(dir + "/bin/ffmpeg", std::filesystem::perms::owner_all);
    write_file(dir + "/m.mp4", "the old movie\n");
    const std::string old_path = std::getenv("PATH") ? std::getenv("PATH") : "";
    const char* old_tmp = std::getenv("TMPDIR");
    const std::string saved_tmp = old_tmp ? old_tmp : "";
    ::setenv("PATH", (dir + "/bin:" + old_path).c_str(), 1);
    ::setenv("TMPDIR", (dir + "/tmp").c_str(), 1);
    const pid_t pid = spawn_sprune({"video", dir + "/frames", "-o", dir + "/m.mp4"});
    ::setenv("PATH", old_path.c_str(), 1);
    if (old_tmp)
        ::setenv("TMPDIR", saved_tmp.c_str(), 1);
    else
        ::unsetenv("TMPDIR");
    ASSERT_GT(pid, 0);
    const auto give_up = clock_type::now() + std::chrono::seconds(30);
    while (!has_temporary(dir, "m.mp4", pid) && clock_type::now() < give_up)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ASSERT_TRUE(has_temporary(dir, "m.mp4", pid));
    EXPECT_FALSE(std::filesystem::is_empty(dir + "/tmp")) << "no scratch folder";
    // ffmpeg starts after the movie's temporary is made: kill once it runs.
    while (slurp(dir + "/ffmpeg.pid").empty() && clock_type::now() < give_up)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const long ffmpeg = std::atol(slurp(dir + "/ffmpeg.pid").c_str());
    ASSERT_GT(ffmpeg, 0) << "the stand-in ffmpeg never ran";
    ::kill(pid, SIGTERM);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGTERM) << status;
    EXPECT_EQ(slurp(dir + "/m.mp4"), "the old movie\n");
    EXPECT_EQ(temporaries(dir, "m.mp4"), std::vector<std::string>{});
    EXPECT_TRUE(std::filesystem::is_empty(dir + "/tmp")) << "the scratch folder is left";
    // Gone, or a zombie waiting for a reaper that is not sprune: stopped.
    auto running = [ffmpeg] {
        const std::string stat = slurp("/proc/" + std::to_string(ffmpeg) + "/stat");
        const size_t paren = stat.rfind(')');
        return paren != std::string::npos && paren + 2 < stat.size() && stat[paren + 2] != 'Z';
    };
    const auto stop_by = clock_type::now() + std::chrono::seconds(5);
    while (running() && clock_type::now() < stop_by) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    EXPECT_FALSE(running()) << "ffmpeg (pid " << ffmpeg << ") still runs after sprune was killed";
    if (running()) ::kill(static_cast<pid_t>(ffmpeg), SIGKILL);
}
