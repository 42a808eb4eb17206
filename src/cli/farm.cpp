// sprune farm: a JSON scene's frames (or their tiles) rendered as a Slurm
// job array and assembled (sprune/lab/farm.h).
#include <algorithm>
#include <cstdio>

#include "commands.h"
#include "sprune/lab/farm.h"
#include "sprune/render/sequence.h"

namespace sprune::cli {

void add_farm(CLI::App& command) {
    CLI::App* c = &command;
    auto p = std::make_shared<farm_params>();
    auto frames = std::make_shared<std::string>();
    auto mem = std::make_shared<std::string>("auto");
    auto detach = std::make_shared<bool>(false);
    c->add_option("scene", p->scene, "JSON scene, on a filesystem every node sees")->required();
    c->add_option("--frames", *frames, "frames A-B (or A) of the scene's camera path")->required();
    c->add_option("--tiles", p->tiles,
                  "tiles a frame (one task each, merged by an assemble job; 1: a task renders a whole frame)")
        ->capture_default_str();
    c->add_option("-o,--output", p->output_dir,
                  "output folder, shared by every node: frames, tiles, job scripts, logs and stats")
        ->required();
    c->add_option("--partition", p->partition, "Slurm partition (default: the cluster's)");
    c->add_option("--account", p->account, "Slurm account (default: yours)");
    c->add_option("--mem-per-task", *mem,
                  "memory a task asks for: auto (the render's estimate for the largest task, plus a quarter and "
                  "256 MiB) or a size such as 8G, 512M")
        ->capture_default_str();
    c->add_option("--cpus-per-task", p->cpus_per_task, "CPUs a task asks for; its render uses as many threads")
        ->capture_default_str();
    c->add_option("--time", p->time_limit, "a task's time limit, as sbatch --time takes it (default: the partition's)");
    c->add_option("--sbatch-arg", p->sbatch_args,
                  "a further sbatch argument for every job, one a flag (repeat it for more), e.g. --sbatch-arg=--qos=low")
        ->expected(1)
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
    c->add_option("--sprune", p->sprune, "the sprune program the tasks run, as the nodes see it (default: this one)");
    c->add_option("--format", p->format, "the frames' format: png or exr")->capture_default_str();
    c->add_option("--retries", p->retries, "times a failed task is resubmitted")->capture_default_str();
    c->add_option("--poll", p->poll_seconds, "seconds between looks at the jobs' states")->capture_default_str();
    c->add_flag("--detach", *detach,
                "submit and return, printing the job ids (no progress, no resubmission: watch with squeue)");
    c->callback([p, frames, mem, detach] {
        const frame_range range = parse_frame_range(*frames);
        p->first = range.first, p->last = range.last;
        p->mem_per_task = *mem == "auto" ? 0 : parse_byte_size(*mem);
        p->wait = !*detach;
        farm_result r = run_farm(*p, stdout);
        if (*detach) {
            const std::string jobs = r.render_job + (r.assemble_job.empty() ? "" : "," + r.assemble_job);
            std::string spaced = jobs;
            std::replace(spaced.begin(), spaced.end(), ',', ' ');
            std::printf("watch: squeue -j %s; cancel: scancel %s\n", jobs.c_str(), spaced.c_str());
        }
    });
}

}  // namespace sprune::cli
