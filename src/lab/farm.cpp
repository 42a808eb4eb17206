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
                         "# The task: the array's index plus the array's first task ($1), as arrays\n"
                         "# hold at most the cluster's MaxArraySize tasks.\n"
                         "task=$(( ${SLURM_ARRAY_TASK_ID:?run as a Slurm array task} + ${1:-0} ))\n"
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
    // Arrays of at most MaxArraySize tasks (their indices must be below it):
    // array k runs tasks k * chunk + its index.
    const uint64_t chunk = slurm.max_array_size();
    struct array_job {
        std::string id;
        uint64_t first = 0;           // its index 0 is this task
        std::vector<uint64_t> tasks;  // the tasks it runs
    };
    auto submit_array = [&](uint64_t first, const std::vector<uint64_t>& tasks) {
        std::vector<uint64_t> indices;
        for (uint64_t t : tasks) indices.push_back(t - first);
        std::vector<std::string> a = render_args;
        a.push_back("--array=" + lab_detail::task_list(indices));
        return array_job{slurm.submit(a, render_script, {std::to_string(first)}), first, tasks};
    };
    // The tasks grouped by the array of chunk they fall in, each group submitted.
    auto submit_tasks = [&](const std::vector<uint64_t>& tasks) {
        std::vector<array_job> arrays;
        for (size_t i = 0; i < tasks.size();) {
            const uint64_t first = tasks[i] / chunk * chunk;
            std::vector<uint64_t> group;
            for (; i < tasks.size() && tasks[i] < first + chunk; ++i) group.push_back(tasks[i]);
            arrays.push_back(submit_array(first, group));
        }
        return arrays;
    };
    auto ids_of = [](const std::vector<array_job>& arrays, const char* separator) {
        std::string ids;
        for (const array_job& a : arrays) ids += (ids.empty() ? "" : separator) + a.id;
        return ids;
    };
    std::vector<uint64_t> all_tasks(result.tasks);
    for (uint64_t t = 0; t < result.tasks; ++t) all_tasks[t] = t;
    const std::vector<array_job> arrays = submit_tasks(all_tasks);
    result.render_job = ids_of(arrays, ",");
    std::fprintf(out, "submitted %llu render tasks as job array%s %s (%s per task, estimated %.1f MiB)\n",
                 (unsigned long long)result.tasks, arrays.size() == 1 ? "" : "s", ids_of(arrays, ", ").c_str(),
                 mem_flag(result.mem_per_task).c_str() + 6, double(result.estimated_bytes) / double(mib));
    if (arrays.size() > 1)
        std::fprintf(out, "(at most %llu tasks an array: the cluster's MaxArraySize)\n", (unsigned long long)chunk);
    if (p.tiles > 1) {
        std::vector<std::string> a = common_args(p);
        a.push_back("--job-name=sprune-assemble");
        a.push_back("--dependency=afterok:" + ids_of(arrays, ":"));
        a.push_back("--kill-on-invalid-dep=no");  // a failed task is resubmitted: the dependency moves to the retry
        a.push_back("--output=" + logs + "/assemble.%j.out");
        a.push_back(mem_flag(program_bytes + 64 * mib));
        result.assemble_job = slurm.submit(a, assemble_script);
        std::fprintf(out, "submitted the assembly as job %s, after job%s %s\n", result.assemble_job.c_str(),
                     arrays.size() == 1 ? "" : "s", ids_of(arrays, ", ").c_str());
    }
    std::fflush(out);
    if (!p.wait) return result;

    const auto pause = std::chrono::duration<double>(p.poll_seconds);
    // A controller that does not answer (restarting, overloaded) is asked
    // again at the next look, for up to unanswered_limit looks in a row.
    constexpr int unanswered_limit = 30;
    int unanswered = 0;
    auto states_of = [&](const std::string& job, const std::vector<uint64_t>& indices,
                         std::map<uint64_t, std::string>& codes) {
        for (;;) {
            try {
                auto s = slurm.array_states(job, indices, &codes);
                unanswered = 0;
                return s;
            } catch (const error& e) {
                if (++unanswered >= unanswered_limit) throw;
                if (unanswered == 1) std::fprintf(out, "%s; asking again\n", e.what()), std::fflush(out);
                std::this_thread::sleep_for(pause);
            }
        }
    };
    // Follows arrays to their end; the tasks that did not complete.
    auto follow = [&](const std::vector<array_job>& jobs_of, const std::string& name) {
        std::string last;
        std::vector<std::map<uint64_t, std::string>> states(jobs_of.size()), codes(jobs_of.size());
        for (;;) {
            std::map<uint64_t, std::string> all;
            bool done = true;
            for (size_t j = 0; j < jobs_of.size(); ++j) {
                std::vector<uint64_t> indices;
                for (uint64_t t : jobs_of[j].tasks) indices.push_back(t - jobs_of[j].first);
                states[j] = states_of(jobs_of[j].id, indices, codes[j]);
                for (const auto& [index, state] : states[j]) {
                    all[jobs_of[j].first + index] = state;
                    done = done && lab_detail::final_state(state);
                }
            }
            const std::string now = state_counts(all);
            if (now != last)
                std::fprintf(out, "%s %s: %s\n", name.c_str(), ids_of(jobs_of, ",").c_str(), now.c_str()), std::fflush(out);
            last = now;
            if (done) break;
            std::this_thread::sleep_for(pause);
        }
        std::vector<uint64_t> failed;
        for (size_t j = 0; j < jobs_of.size(); ++j)
            for (const auto& [index, state] : states[j]) {
                if (state == "COMPLETED") continue;
                const uint64_t task = jobs_of[j].first + index;
                failed.push_back(task);
                std::fprintf(out, "%s of job %s: %s (exit %s; log %s/render.%s_%llu.out)\n", task_text(p, task).c_str(),
                             jobs_of[j].id.c_str(), state.c_str(), codes[j][index].c_str(), logs.c_str(),
                             jobs_of[j].id.c_str(), (unsigned long long)index);
            }
        std::fflush(out);
        std::sort(failed.begin(), failed.end());
        return failed;
    };
    std::vector<uint64_t> failed = follow(arrays, "render");
    for (int attempt = 0; attempt < p.retries && !failed.empty(); ++attempt) {
        const std::vector<array_job> retry = submit_tasks(failed);
        for (const array_job& r : retry) result.retry_jobs.push_back(r.id);
        result.resubmitted.insert(result.resubmitted.end(), failed.begin(), failed.end());
        std::fprintf(out, "resubmitted %zu failed task%s (%s) as job array%s %s\n", failed.size(),
                     failed.size() == 1 ? "" : "s", lab_detail::task_list(failed).c_str(), retry.size() == 1 ? "" : "s",
                     ids_of(retry, ", ").c_str());
        // The first arrays are over: the assembly now waits for the retries alone.
        if (!result.assemble_job.empty()) slurm.set_dependency(result.assemble_job, "afterok:" + ids_of(retry, ":"));
        std::fflush(out);
        failed = follow(retry, "retry");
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
            std::map<uint64_t, std::string> codes;
            state = states_of(result.assemble_job, {0}, codes).at(0);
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
