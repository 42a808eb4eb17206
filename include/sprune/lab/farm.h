// sprune: a scene's frames, or their tiles, rendered as a Slurm job array
// (`sprune farm`), then assembled.
//
// The farm only shells out to Slurm's own clients (sbatch, scontrol,
// scancel, sacct), so it runs against whatever cluster they are configured
// for (SLURM_CONF, or the host's /etc/slurm/slurm.conf). The scene, its
// .sprune files, the output folder and the sprune program must be on a
// filesystem every node sees at the same paths: the job scripts name them
// by absolute path.
//
// In output_dir:
//   jobs/render.sh, jobs/assemble.sh  the job scripts, as submitted
//   tiles/frame.NNNN.tile-I.exr       a tile and its sidecar (.json), for assemble
//   stats/                            each task's render statistics (JSON)
//   logs/                             each job's standard output and error
//   frame.NNNN.png                    the frames
// One array task per frame (tiles = 1: it writes the frame itself) or per
// frame and tile (task t: frame first + t / tiles, tile t % tiles + 1), in
// arrays of at most the cluster's MaxArraySize tasks, then, for tiles, one
// assemble job that depends on them (--dependency=afterok).
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace sprune {

struct farm_params {
    std::string scene;         // a JSON scene (sprune/scene_json.h)
    int64_t first = 1, last = 1;  // the frames, first <= last
    int tiles = 1;             // tiles a frame, >= 1 (sprune/render/tile.h)
    std::string output_dir;
    std::string partition, account;  // empty: the cluster's defaults
    // Memory a task asks for (sbatch --mem): 0 for the render's own estimate
    // (estimate_render_memory of the largest task, plus a quarter and 256 MiB
    // for the program itself).
    uint64_t mem_per_task = 0;
    int cpus_per_task = 1;     // sbatch --cpus-per-task; the render uses as many threads
    std::string time_limit;    // sbatch --time; empty: the partition's
    std::vector<std::string> sbatch_args;  // further sbatch arguments, for every job
    std::string sprune;        // the program the tasks run; empty: this one
    std::string format = "png";  // the frames' images: png or exr
    // Wait for the jobs, report progress, resubmit each failed task once
    // (retries times) and report the outcome; false: submit and return.
    bool wait = true;
    int retries = 1;
    double poll_seconds = 10;
};

struct farm_result {
    // Slurm job ids: the render arrays (several, comma-separated, where the
    // tasks are more than the cluster's MaxArraySize) and the assembly (none
    // without tiles).
    std::string render_job, assemble_job;
    std::vector<std::string> retry_jobs;   // the arrays that resubmitted failed tasks
    uint64_t tasks = 0, mem_per_task = 0;  // mem_per_task: what was asked for, in bytes
    uint64_t estimated_bytes = 0;          // the largest task's estimate
    std::vector<uint64_t> resubmitted;     // task ids resubmitted
    bool succeeded = false;                // wait: every frame written
};

// Writes the job scripts and submits them; with params.wait, follows them
// to the end, printing progress and failures to out (one line each; the
// states come from scontrol, or sacct once scontrol has forgotten a job).
// Throws error for invalid parameters, an unreadable scene, a missing
// Slurm client or a refused submission (sbatch's message), and when a task
// fails after its retries (naming the task, its state and its log).
farm_result run_farm(const farm_params& params, FILE* out);

}  // namespace sprune
