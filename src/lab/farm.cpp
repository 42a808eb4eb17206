// sprune farm: frames or tiles as a Slurm job array, then assembled
// (sprune/lab/farm.h). The jobs are plain bash scripts of sprune commands,
// submitted by sbatch and followed through scontrol (slurm.h).
#include "sprune/lab/farm.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <thread>

#include "slurm.h"
#include "sprune/render/render.h"
#include "sprune/render/sequence.h"
#include "sprune/render/tile.h"
#include "sprune/scene_json.h"
#include "sprune/text_file.h"

namespace sprune {

namespace fs = std::filesystem;
using lab_detail::slurm_client;

namespace {

constexpr uint64_t mib = 1ull << 20;
constexpr uint64_t program_bytes = 256 * mib;  // the program itself: code, TBB, OpenImageIO, the page tables

// A word for bash, single-quoted.
std::string shell_word(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

std::string absolute(const std::string& path) { return fs::absolute(path).lexically_normal().string(); }

// What the largest task is estimated to need (render.h's estimate_render_memory).
uint64_t largest_task_estimate(const farm_params& p) {
    const render_sequence sequence = read_sequence_json(p.scene);
    uint64_t most = 0;
    for (int64_t frame = p.first; frame <= p.last; ++frame) {
        render_scene scene = sequence_frame(sequence, frame);
        for (int t = 1; t <= p.tiles; ++t) {
            if (p.tiles > 1) scene.settings.tile = tile_rect(scene.cam.width, scene.cam.height, {t, p.tiles});
            most = std::max(most, estimate_render_bytes(scene, false));
        }
    }
    return most;
}

std::string mem_flag(uint64_t bytes) { return "--mem=" + std::to_string((bytes + mib - 1) / mib) + "M"; }

// The arguments every job shares: partition, account, time, the user's own.
std::vector<std::string> common_args(const farm_params& p) {
    std::vector<std::string> a;
    if (!p.partition.empty()) a.push_back("--partition=" + p.partition);
    if (!p.account.empty()) a.push_back("--account=" + p.account);
    if (!p.time_limit.empty()) a.push_back("--time=" + p.time_limit);
    a.insert(a.end(), p.sbatch_args.begin(), p.sbatch_args.end());
    return a;
}

std::string task_text(const farm_params& p, uint64_t task) {
    const int64_t frame = p.first + int64_t(task) / p.tiles;
    if (p.tiles == 1) return "task " + std::to_string(task) + " (frame " + std::to_string(frame) + ")";
    return "task " + std::to_string(task) + " (frame " + std::to_string(frame) + ", tile " +
           std::to_string(task % uint64_t(p.tiles) + 1) + "/" + std::to_string(p.tiles) + ")";
}

// Counts of each state, "2 PENDING, 1 RUNNING, 5 COMPLETED".
std::string state_counts(const std::map<uint64_t, std::string>& states) {
    std::map<std::string, int> count;
    for (const auto& [task, state] : states) ++count[state];
    std::string out;
    for (const auto& [state, n] : count) out += (out.empty() ? "" : ", ") + std::to_string(n) + " " + state;
    return out;
}

}  // namespace

farm_result run_farm(const farm_params& input, FILE* out) {
    farm_params p = input;
    if (!(p.first >= 0 && p.first <= p.last)) throw error("--frames: expected A-B with 0 <= A <= B");
    if (p.tiles < 1) throw error("--tiles must be >= 1");
    if (p.cpus_per_task < 1) throw error("--cpus-per-task must be >= 1");
    if (p.retries < 0) throw error("--retries must be >= 0");
    if (!(p.poll_seconds > 0 && std::isfinite(p.poll_seconds))) throw error("--poll must be a number of seconds > 0");
    if (p.format != "png" && p.format != "exr") throw error("--format: expected png or exr, got '" + p.format + "'");
    if (p.output_dir.empty()) throw error("-o: the farm needs an output folder");
    std::error_code ec;
    if (!fs::is_regular_file(p.scene, ec)) throw error(p.scene + ": no such file");
    // Every node reads and writes these: absolute paths on the shared filesystem.
    p.scene = absolute(p.scene);
    p.output_dir = absolute(p.output_dir);
    if (p.sprune.empty()) {
        p.sprune = fs::read_symlink("/proc/self/exe", ec).string();
        if (ec) throw error("cannot find this program (/proc/self/exe): " + ec.message() + "; give --sprune");
    }
    p.sprune = absolute(p.sprune);
    if (::access(p.sprune.c_str(), X_OK) != 0) throw error(p.sprune + ": not an executable program (--sprune)");

    farm_result result;
    result.tasks = uint64_t(p.last - p.first + 1) * uint64_t(p.tiles);
    // The scene is read here first: a bad scene or tile count fails before anything is submitted.
    result.estimated_bytes = largest_task_estimate(p);
    result.mem_per_task = p.mem_per_task > 0 ? p.mem_per_task : result.estimated_bytes + result.estimated_bytes / 4 + program_bytes;

    const std::string jobs = p.output_dir + "/jobs", logs = p.output_dir + "/logs", tiles = p.output_dir + "/tiles",
                      stats = p.output_dir + "/stats";
    for (const std::string& dir : {p.output_dir, jobs, logs, tiles, stats}) create_output_folder(dir);
    const std::string frame_name = "frame.%04d." + p.format;

    // The array's task: its frame and tile from SLURM_ARRAY_TASK_ID.
    std::string render = "#!/bin/bash\n"
                         "# sprune farm: one task per frame" + std::string(p.tiles > 1 ? " and tile" : "") + " of " +
                         shell_word(p.scene) + "\n"
                         "set -euo pipefail\n"
                         "task=${SLURM_ARRAY_TASK_ID:?run as a Slurm array task}\n"
                         "tiles=" + std::to_string(p.tiles) + "\n"
                         "frame=$(( " + std::to_string(p.first) + " + task / tiles ))\n"
                         "tile=$(( task % tiles + 1 ))\n"
                         "threads=${SLURM_CPUS_PER_TASK:-" + std::to_string(p.cpus_per_task) + "}\n";
    if (p.tiles > 1)
        render += "exec " + shell_word(p.sprune) + " render " + shell_word(p.scene) +
                  " --frames \"$frame\" --tile \"$tile/$tiles\" --threads \"$threads\" --quiet"
                  " -o " + shell_word(tiles + "/frame.%04d.tile-") + "\"$tile\"" + shell_word(".exr") +
                  " --stats " + shell_word(stats + "/frame.%04d.tile-") + "\"$tile\"" + shell_word(".json") + "\n";
    else
        render += "exec " + shell_word(p.sprune) + " render " + shell_word(p.scene) +
                  " --frames \"$frame\" --threads \"$threads\" --quiet -o " + shell_word(p.output_dir + "/" + frame_name) +
                  " --stats " + shell_word(stats + "/frame.%04d.json") + "\n";
    const std::string render_script = jobs + "/render.sh";
    write_text_file(render_script, render);
    const std::string assemble_script = jobs + "/assemble.sh";
    if (p.tiles > 1)
        write_text_file(assemble_script, "#!/bin/bash\n"
                                         "# sprune farm: the tiles of every frame merged into the frame\n"
                                         "set -euo pipefail\n"
                                         "exec " + shell_word(p.sprune) + " assemble " + shell_word(tiles) + " -o " +
                                             shell_word(p.output_dir + "/" + frame_name) + "\n");

    slurm_client slurm{logs};
    std::vector<std::string> render_args = common_args(p);
    render_args.push_back("--job-name=sprune-render");
    render_args.push_back(mem_flag(result.mem_per_task));
    render_args.push_back("--cpus-per-task=" + std::to_string(p.cpus_per_task));
    render_args.push_back("--output=" + logs + "/render.%A_%a.out");
    auto submit_array = [&](const std::string& tasks) {
        std::vector<std::string> a = render_args;
        a.push_back("--array=" + tasks);
        return slurm.submit(a, render_script);
    };
    result.render_job = submit_array("0-" + std::to_string(result.tasks - 1));
    std::fprintf(out, "submitted %llu render tasks as job array %s (%s per task, estimated %.1f MiB)\n",
                 (unsigned long long)result.tasks, result.render_job.c_str(), mem_flag(result.mem_per_task).c_str() + 6,
                 double(result.estimated_bytes) / double(mib));
    if (p.tiles > 1) {
        std::vector<std::string> a = common_args(p);
        a.push_back("--job-name=sprune-assemble");
        a.push_back("--dependency=afterok:" + result.render_job);
        a.push_back("--kill-on-invalid-dep=no");  // a failed task is resubmitted: the dependency moves to the retry
        a.push_back("--output=" + logs + "/assemble.%j.out");
        a.push_back(mem_flag(program_bytes + 64 * mib));
        result.assemble_job = slurm.submit(a, assemble_script);
        std::fprintf(out, "submitted the assembly as job %s, after job %s\n", result.assemble_job.c_str(),
                     result.render_job.c_str());
    }
    std::fflush(out);
    if (!p.wait) return result;

    const auto pause = std::chrono::duration<double>(p.poll_seconds);
    // Follows an array to its end; the tasks that did not complete.
    auto follow = [&](const std::string& job, const std::string& name, const std::vector<uint64_t>& tasks) {
        std::string last;
        std::map<uint64_t, std::string> states, codes;
        for (;;) {
            states = slurm.array_states(job, tasks, &codes);
            const std::string now = state_counts(states);
            if (now != last) std::fprintf(out, "%s %s: %s\n", name.c_str(), job.c_str(), now.c_str()), std::fflush(out);
            last = now;
            if (std::all_of(states.begin(), states.end(), [](const auto& s) { return lab_detail::final_state(s.second); }))
                break;
            std::this_thread::sleep_for(pause);
        }
        std::vector<uint64_t> failed;
        for (const auto& [task, state] : states)
            if (state != "COMPLETED") {
                failed.push_back(task);
                std::fprintf(out, "%s of job %s: %s (exit %s; log %s/render.%s_%llu.out)\n", task_text(p, task).c_str(),
                             job.c_str(), state.c_str(), codes[task].c_str(), logs.c_str(), job.c_str(),
                             (unsigned long long)task);
            }
        std::fflush(out);
        return failed;
    };
    std::vector<uint64_t> all_tasks(result.tasks);
    for (uint64_t t = 0; t < result.tasks; ++t) all_tasks[t] = t;
    std::vector<uint64_t> failed = follow(result.render_job, "render", all_tasks);
    for (int attempt = 0; attempt < p.retries && !failed.empty(); ++attempt) {
        const std::string list = lab_detail::task_list(failed);
        const std::string retry = submit_array(list);
        result.retry_jobs.push_back(retry);
        result.resubmitted.insert(result.resubmitted.end(), failed.begin(), failed.end());
        std::fprintf(out, "resubmitted %zu failed task%s (%s) as job array %s\n", failed.size(),
                     failed.size() == 1 ? "" : "s", list.c_str(), retry.c_str());
        if (!result.assemble_job.empty()) slurm.set_dependency(result.assemble_job, "afterok:" + retry);
        std::fflush(out);
        failed = follow(retry, "retry", std::vector<uint64_t>(failed));
    }
    if (!failed.empty()) {
        if (!result.assemble_job.empty()) slurm.cancel(result.assemble_job);
        throw error(task_text(p, failed.front()) + " failed " + std::to_string(p.retries + 1) + " time" +
                    (p.retries == 0 ? "" : "s") + " (" + std::to_string(failed.size()) + " task" +
                    (failed.size() == 1 ? "" : "s") + " in all); logs in " + logs);
    }
    if (!result.assemble_job.empty()) {
        std::string state;
        for (;;) {
            state = slurm.job_state(result.assemble_job);
            if (lab_detail::final_state(state)) break;
            std::this_thread::sleep_for(pause);
        }
        if (state != "COMPLETED")
            throw error("the assembly (job " + result.assemble_job + ") ended " + state + ": see " + logs + "/assemble." +
                        result.assemble_job + ".out");
    }
    result.succeeded = true;
    std::fprintf(out, "frames %lld-%lld written to %s/%s\n", (long long)p.first, (long long)p.last,
                 p.output_dir.c_str(), frame_name.c_str());
    return result;
}

}  // namespace sprune
