// sprune farm without a cluster: what it hands sbatch (through a stand-in
// sbatch that records its arguments), the job scripts it writes, and its
// refusals. The real Slurm run is tests/slurm/run_farm_test.sh.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "test_util.h"

using namespace sprune::testing;

namespace {

// A small landscape scene in dir/scene, and its path.
std::string small_scene(const temp_dir& dir) {
    std::filesystem::create_directories(dir / "scene");
    const run_result r = run_sprune("generate landscape --leaves 3000 --leaves-per-shape 500 --species 2 --width 64 "
                                    "--height 48 --spp 2 -o " + (dir / "scene/l.json"), dir);
    EXPECT_EQ(r.code, 0) << r.err;
    return dir / "scene/l.json";
}

// A stand-in sbatch in dir/bin that appends its arguments to dir/sbatch.args
// (one call a line) and prints the next job id, as sbatch --parsable does.
void fake_sbatch(const temp_dir& dir) {
    std::filesystem::create_directories(dir / "bin");
    const std::string script = dir / "bin/sbatch";
    write_file(script, "#!/bin/sh\n"
                       "echo \"$*\" >> '" + (dir / "sbatch.args") + "'\n"
                       "n=$(wc -l < '" + (dir / "sbatch.args") + "')\n"
                       "echo $((100 + n))\n");
    ::chmod(script.c_str(), 0755);
    // And a scontrol that says the cluster takes arrays of at most 5 tasks.
    write_file(dir / "bin/scontrol", "#!/bin/sh\necho 'MaxArraySize            = 5'\n");
    ::chmod((dir / "bin/scontrol").c_str(), 0755);
}

}  // namespace

TEST(Farm, SubmitsAnArrayAndADependentAssembly) {
    temp_dir dir("farm-submit");
    const std::string scene = small_scene(dir);
    fake_sbatch(dir);
    const run_result r = run_sprune_with_path(
        "farm " + scene + " --frames 3-4 --tiles 4 -o " + (dir / "out") +
            " --partition render --account shot12 --time 1:00:00 --sbatch-arg=--qos=low --sbatch-arg=--nice=5 "
            "--mem-per-task 2G --cpus-per-task 3 --detach",
        dir, (dir / "bin") + ":/usr/bin:/bin");
    ASSERT_EQ(r.code, 0) << r.err;
    // 8 tasks in arrays of at most 5 (MaxArraySize): tasks 0-4 and 5-7, the
    // second's indices 0-2 offset by 5 (the script's argument).
    EXPECT_NE(r.out.find("submitted 8 render tasks as job arrays 101, 102"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("submitted the assembly as job 103, after jobs 101, 102"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("scancel 101 102 103"), std::string::npos) << r.out;
    const std::vector<std::string> calls = split(slurp(dir / "sbatch.args"), '\n');
    ASSERT_GE(calls.size(), 3u);
    for (const char* arg : {"--parsable", "--partition=render", "--account=shot12", "--time=1:00:00", "--qos=low",
                            "--nice=5", "--mem=2048M", "--cpus-per-task=3", "--array=0-4", "jobs/render.sh 0"})
        EXPECT_NE(calls[0].find(arg), std::string::npos) << arg << " not in: " << calls[0];
    for (const char* arg : {"--array=0-2", "jobs/render.sh 5"})
        EXPECT_NE(calls[1].find(arg), std::string::npos) << arg << " not in: " << calls[1];
    const std::string& assemble = calls[2];
    for (const char* arg : {"--dependency=afterok:101:102", "--partition=render", "--account=shot12", "jobs/assemble.sh"})
        EXPECT_NE(assemble.find(arg), std::string::npos) << arg << " not in: " << assemble;
    // Task t is frame 3 + t / 4, tile t % 4 + 1, by absolute paths on the shared filesystem.
    const std::string job = slurp(dir / "out/jobs/render.sh");
    EXPECT_NE(job.find("frame=$(( 3 + task / tiles ))"), std::string::npos) << job;
    EXPECT_NE(job.find("task=$(( ${SLURM_ARRAY_TASK_ID:?run as a Slurm array task} + ${1:-0} ))"), std::string::npos)
        << job;
    EXPECT_NE(job.find("--tile \"$tile/$tiles\""), std::string::npos) << job;
    EXPECT_NE(job.find("'" + scene + "'"), std::string::npos) << job;
    EXPECT_NE(slurp(dir / "out/jobs/assemble.sh").find(" assemble '" + (dir / "out/tiles") + "'"), std::string::npos);
}

// auto: the render's own estimate (its --stats estimated_bytes) plus a
// quarter and 256 MiB, in MiB rounded up; a tile's estimate is at most the frame's.
TEST(Farm, MemoryPerTaskFollowsTheEstimate) {
    temp_dir dir("farm-mem");
    std::filesystem::create_directories(dir / "scene");
    ASSERT_EQ(run_sprune("generate landscape --leaves 400000 --leaves-per-shape 20000 --species 2 --width 160 "
                         "--height 120 --spp 2 -o " + (dir / "scene/l.json"), dir).code, 0);
    const std::string scene = dir / "scene/l.json";
    fake_sbatch(dir);
    auto mem_asked = [&](const std::string& tiles) {
        std::filesystem::remove(dir / "sbatch.args");
        const run_result r = run_sprune_with_path("farm " + scene + " --frames 1 --tiles " + tiles + " -o " +
                                                      (dir / "out") + " --detach",
                                                  dir, (dir / "bin") + ":/usr/bin:/bin");
        EXPECT_EQ(r.code, 0) << r.err;
        const std::string args = slurp(dir / "sbatch.args");
        const size_t at = args.find("--mem=");
        return at == std::string::npos ? uint64_t(0) : uint64_t(std::stoull(args.substr(at + 6)));
    };
    const run_result local = run_sprune("render " + scene + " --frames 1 --quiet -o " + (dir / "f.%d.exr") +
                                            " --stats " + (dir / "s.%d.json"), dir);
    ASSERT_EQ(local.code, 0) << local.err;
    const uint64_t estimate = nlohmann::json::parse(slurp(dir / "s.1.json"))["estimated_bytes"].get<uint64_t>();
    ASSERT_GT(estimate, 8u << 20);  // a scene big enough for the MiB to show it
    const uint64_t mib = 1 << 20, expected = (estimate + estimate / 4 + 256 * mib + mib - 1) / mib;
    EXPECT_EQ(mem_asked("1"), expected);
    const uint64_t tiled = mem_asked("4");
    EXPECT_GT(tiled, 256u);
    EXPECT_LE(tiled, expected);
}

TEST(Farm, RefusesWithOneLine) {
    temp_dir dir("farm-refuse");
    const std::string scene = small_scene(dir);
    expect_one_line_error(run_sprune("farm " + (dir / "none.json") + " --frames 1 -o " + (dir / "o"), dir),
                          "no such file");
    expect_one_line_error(run_sprune("farm " + scene + " --frames 1 --tiles 0 -o " + (dir / "o"), dir), "--tiles");
    expect_one_line_error(run_sprune("farm " + scene + " --frames 2-1 -o " + (dir / "o"), dir), "2-1");
    expect_one_line_error(run_sprune("farm " + scene + " --frames 1 --format tif -o " + (dir / "o"), dir),
                          "--format");
    // Slurm's clients missing: said before anything is submitted.
    expect_one_line_error(run_sprune_with_path("farm " + scene + " --frames 1 -o " + (dir / "o"), dir, "/nonexistent"),
                          "sbatch not found in PATH");
    // sbatch refusing: its message.
    std::filesystem::create_directories(dir / "bin");
    write_file(dir / "bin/sbatch", "#!/bin/sh\necho 'sbatch: error: invalid partition specified: nope' >&2\nexit 1\n");
    ::chmod((dir / "bin/sbatch").c_str(), 0755);
    expect_one_line_error(run_sprune_with_path("farm " + scene + " --frames 1 --partition nope -o " + (dir / "o"), dir,
                                               (dir / "bin") + ":/usr/bin:/bin"),
                          "invalid partition specified: nope");
}

// Following the tasks with the controller's memory gone: scontrol first does
// not answer (asked again), then knows no job; there is no sacct, and the
// states come from the job-completion log
// (jobcomp/filetxt), where task 1 failed; it is resubmitted once, and the
// retry's record says it completed.
TEST(Farm, StatesFromTheJobCompletionLogAndOneRetry) {
    temp_dir dir("farm-jobcomp");
    const std::string scene = small_scene(dir);
    fake_sbatch(dir);
    write_file(dir / "jobcomp.log",
               "JobId=7 UserId=u(1) Name=sprune-render JobState=COMPLETED ArrayJobId=101 ArrayTaskId=0 ExitCode=0:0\n"
               "JobId=8 UserId=u(1) Name=sprune-render JobState=FAILED ArrayJobId=101 ArrayTaskId=1 ExitCode=3:0\n"
               "JobId=9 UserId=u(1) Name=sprune-render JobState=COMPLETED ArrayJobId=102 ArrayTaskId=1 ExitCode=0:0\n");
    write_file(dir / "bin/scontrol", "#!/bin/sh\n"
                                     "if [ \"$1\" = show ] && [ \"$2\" = config ]; then\n"
                                     "  echo 'JobCompType             = jobcomp/filetxt'\n"
                                     "  echo 'JobCompLoc              = " + (dir / "jobcomp.log") + "'\n"
                                     "  exit 0\n"
                                     "fi\n"
                                     // The first look finds the controller away.
                                     "if [ ! -e '" + (dir / "asked") + "' ]; then\n"
                                     "  touch '" + (dir / "asked") + "'\n"
                                     "  echo 'slurm_load_jobs error: Unable to contact slurm controller' >&2\n"
                                     "  exit 1\n"
                                     "fi\n"
                                     "echo 'slurm_load_jobs error: Invalid job id specified' >&2\n"
                                     "exit 1\n");
    ::chmod((dir / "bin/scontrol").c_str(), 0755);
    const run_result r = run_sprune_with_path("farm " + scene + " --frames 1-2 -o " + (dir / "out") + " --poll 0.05",
                                              dir, (dir / "bin") + ":/usr/bin:/bin");
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    EXPECT_NE(r.out.find("Unable to contact slurm controller; asking again"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("render 101: 1 COMPLETED, 1 FAILED"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("task 1 (frame 2) of job 101: FAILED (exit 3:0;"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("resubmitted 1 failed task (1) as job array 102"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("retry 102: 1 COMPLETED"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("frames 1-2 written"), std::string::npos) << r.out;
    // The retry ran task 1 alone: index 1 of an array whose first task is 0.
    const std::vector<std::string> calls = split(slurp(dir / "sbatch.args"), '\n');
    ASSERT_GE(calls.size(), 2u);
    EXPECT_NE(calls[1].find("--array=1 "), std::string::npos) << calls[1];
}

