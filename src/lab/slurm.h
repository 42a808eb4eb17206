// Internal: driving Slurm through its own clients (farm.cpp). Each call
// runs one of sbatch, scontrol, scancel or sacct found in PATH
// (external_tool.h's run_program), its output kept in a log under logs.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace sprune::lab_detail {

struct slurm_client {
    std::string logs;  // folder of the clients' output (each call overwrites its own)

    // sbatch --parsable ARGS SCRIPT SCRIPT_ARGS: the job id. Throws error
    // with sbatch's first line where it refuses.
    std::string submit(const std::vector<std::string>& args, const std::string& script,
                       const std::vector<std::string>& script_args = {}) const;
    // The cluster's MaxArraySize (scontrol show config): an array's task
    // indices must be below it; Slurm's default, 1001, where it is not said.
    uint64_t max_array_size() const;
    // The states of tasks (ids) of array job (PENDING, RUNNING, COMPLETED,
    // FAILED, ...): from `scontrol show job -o` while the controller holds
    // them; a task it has forgotten (MinJobAge) from sacct where the cluster
    // keeps accounting, else from the job-completion log where it is a text
    // file (jobcomp/filetxt); a task none of them knows is UNKNOWN_END (a
    // final state: it ended, and how is not known). exit_codes gets Slurm's
    // "code:signal" per task. A plain job is task 0. Throws error where
    // scontrol fails otherwise than for a job it does not know (the
    // controller unreachable, say).
    std::map<uint64_t, std::string> array_states(const std::string& job, const std::vector<uint64_t>& tasks,
                                                 std::map<uint64_t, std::string>* exit_codes = nullptr) const;
    // scontrol update JobId=JOB Dependency=DEPENDENCY.
    void set_dependency(const std::string& job, const std::string& dependency) const;
    // scancel JOB; failures are ignored (the job may be over).
    void cancel(const std::string& job) const;

private:
    // scontrol show config's KEY = VALUE lines; empty where it fails.
    std::map<std::string, std::string> config() const;
    // Runs name with args; its output in `out`; returns its exit status.
    int run(const std::string& name, const std::vector<std::string>& args, std::string& out) const;
};

// Whether a Slurm job state is final (the job will not run again by itself).
bool final_state(const std::string& state);

// "3,5-7" (a task list, as --array takes it) from ids.
std::string task_list(const std::vector<uint64_t>& ids);
// The ids of a task list such as "0-7", "3,5-7" or "1-7%2" (the step after % is ignored).
std::vector<uint64_t> parse_task_list(const std::string& text);

}  // namespace sprune::lab_detail
