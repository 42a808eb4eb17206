// The command line's three programs (src/cli/programs.h): `sprune` loads
// neither Embree nor OpenImageIO for the core's commands (prepare
// --no-calibrate among them), calibrating (calibrate, and prepare, which
// calibrates by default) loads Embree but not OpenImageIO, the other commands
// reach sprune-full through `sprune` (help included), and a missing helper is
// a one-line error.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "cli_util.h"

using namespace sprune::testing;

namespace {

// The libraries the dynamic loader started for `sprune ARGS`: the lines
// "calling init: /lib/x86_64-linux-gnu/libembree3.so.3" of its LD_DEBUG=libs
// report.
std::string libraries_loaded(const std::string& args, const temp_dir& dir) {
    const run_result r = run_sprune_command("LD_DEBUG=libs ", args, dir);
    EXPECT_EQ(r.code, 0) << args << ": " << r.err;
    std::string files;
    for (const std::string& line : split(r.err, '\n'))
        if (line.find("calling init: ") != std::string::npos) files += line + "\n";
    EXPECT_NE(files.find("libc.so"), std::string::npos) << "no LD_DEBUG report: " << r.err;
    return files;
}

bool loads(const std::string& files, const std::string& library) {
    return files.find("/" + library) != std::string::npos;
}

struct plant_file {
    temp_dir dir;
    std::string ply, file;
    explicit plant_file(const std::string& name)
        : dir(name), ply(dir / "plant.ply"), file(dir / "plant.sprune") {
        EXPECT_EQ(run_sprune("generate plant --leaves 300 --seed 3 -o " + ply, dir).code, 0);
        const run_result r = run_sprune("prepare " + ply + " -o " + file, dir);
        EXPECT_EQ(r.code, 0) << r.err;
    }
};

TEST(CliPrograms, TheCoreCommandsLoadNeitherEmbreeNorImages) {
    plant_file p("programs-core");
    for (const std::string& args :
         {"info " + p.file, "info --json " + p.file, "info --verify " + p.file,
          "prune " + p.file + " --u 0.5 -o " + (p.dir / "pruned.ply"),
          "generate plant --leaves 10 -o " + (p.dir / "small.ply"),
          "prepare " + p.ply + " -o " + (p.dir / "again.sprune") + " --no-calibrate",
          std::string("--help")}) {
        const std::string files = libraries_loaded(args, p.dir);
        for (const char* library : {"libembree", "libtbb", "libOpenImageIO"})
            EXPECT_FALSE(loads(files, library))
                << "sprune " << args << " loads " << library << ":\n"
                << files;
    }
}

TEST(CliPrograms, CalibratingLoadsEmbreeButNotImages) {
    plant_file p("programs-calibrate");
    for (const std::string& args : {"calibrate " + p.file + " --directions 4 --resolution 16 -o " +
                                        (p.dir / "calibrated.sprune"),
                                    "prepare " + p.ply + " -o " + (p.dir / "prepared.sprune") +
                                        " --directions 4 --resolution 16"}) {
        const std::string files = libraries_loaded(args, p.dir);
        EXPECT_TRUE(loads(files, "libembree")) << args << ":\n" << files;
        EXPECT_FALSE(loads(files, "libOpenImageIO")) << "sprune " << args << " loads OpenImageIO:\n"
                                                     << files;
    }
    const run_result info = run_sprune("info --json " + (p.dir / "prepared.sprune"), p.dir);
    EXPECT_EQ(info.code, 0) << info.err;
    EXPECT_NE(info.out.find("\"version\": 2"), std::string::npos)
        << info.out;  // with a calibration section
    const run_result skipped = run_sprune("prepare " + p.ply + " -o " + (p.dir / "uncalibrated.sprune") +
                                              " --no-calibrate",
                                          p.dir);
    EXPECT_EQ(skipped.code, 0) << skipped.err;
    const run_result plain = run_sprune("info --json " + (p.dir / "uncalibrated.sprune"), p.dir);
    EXPECT_EQ(plain.code, 0) << plain.err;
    EXPECT_NE(plain.out.find("\"version\": 1"), std::string::npos) << plain.out;  // none
}

TEST(CliPrograms, RenderCommandsRunInTheFullProgram) {
    plant_file p("programs-render");
    const std::string files = libraries_loaded(
        "render " + p.file + " --u 0.5 --width 16 --spp 1 --quiet -o " + (p.dir / "r.png"), p.dir);
    EXPECT_TRUE(loads(files, "libOpenImageIO")) << files;
    EXPECT_TRUE(std::filesystem::is_regular_file(p.dir / "r.png"));
    // The help is the full program's, under the name it was called by.
    const run_result help = run_sprune("render --help", p.dir);
    EXPECT_EQ(help.code, 0) << help.err;
    EXPECT_NE(help.out.find(std::string("Usage: ") + SPRUNE_CLI_PATH + " render [OPTIONS] input"),
              std::string::npos)
        << help.out;
    EXPECT_NE(help.out.find("--spp"), std::string::npos) << help.out;
    // A bad flag is still bad usage (exit 2), from the program that has the command.
    const run_result bad = run_sprune("render " + p.file + " --no-such-flag", p.dir);
    EXPECT_EQ(bad.code, 2) << bad.err;
}

TEST(CliPrograms, AMissingHelperIsAOneLineError) {
    plant_file p("programs-missing");
    // `sprune` alone in a folder: neither sprune-calibrate nor sprune-full
    // beside it, nor in ../libexec/sprune.
    const std::filesystem::path lone = p.dir.path / "bin" / "sprune";
    std::filesystem::create_directories(lone.parent_path());
    std::filesystem::copy_file(SPRUNE_CLI_PATH, lone);
    const auto run_lone = [&](const std::string& args) {
        return run_program("", lone.string(), args, p.dir);
    };
    expect_one_line_error(run_lone("render " + p.file + " -o " + (p.dir / "r.png")), "sprune-full");
    expect_one_line_error(run_lone("render --help"), "sprune-full");
    expect_one_line_error(run_lone("calibrate " + p.file), "sprune-calibrate");
    const std::string output = p.dir / "calibrated.sprune";
    expect_one_line_error(run_lone("prepare " + p.ply + " -o " + output), "sprune-calibrate");
    EXPECT_FALSE(std::filesystem::exists(output));  // it refused before it began
    // The core's commands need no helper: prepare --no-calibrate among them.
    const run_result info = run_lone("info " + p.file);
    EXPECT_EQ(info.code, 0) << info.err;
    const run_result uncalibrated = run_lone("prepare " + p.ply + " -o " + output + " --no-calibrate");
    EXPECT_EQ(uncalibrated.code, 0) << uncalibrated.err;
    EXPECT_TRUE(std::filesystem::is_regular_file(output));
    const run_result help = run_lone("--help");
    EXPECT_EQ(help.code, 0) << help.err;
    EXPECT_NE(help.out.find("render "), std::string::npos) << help.out;
}

}  // namespace
