// Slurm's clients, run and read (slurm.h).
#include "slurm.h"

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "external_tool.h"
#include "sprune/common.h"
#include "sprune/text_file.h"

namespace sprune::lab_detail {

namespace {

std::string trimmed(std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\r')) s.pop_back();
    return s;
}

// The first line of text that is not empty.
std::string first_text_line(const std::string& text) {
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line))
        if (!trimmed(line).empty()) return trimmed(line);
    return {};
}

// KEY=VALUE fields of one `scontrol show job -o` record.
std::map<std::string, std::string> fields_of(const std::string& line) {
    std::map<std::string, std::string> f;
    std::istringstream in(line);
    std::string word;
    while (in >> word) {
        const size_t eq = word.find('=');
        if (eq != std::string::npos) f.emplace(word.substr(0, eq), word.substr(eq + 1));
    }
    return f;
}

}  // namespace

bool final_state(const std::string& state) {
    for (const char* s : {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY", "PREEMPTED",
                          "BOOT_FAIL", "DEADLINE", "SPECIAL_EXIT", "REVOKED", "UNKNOWN_END"})
        if (state.rfind(s, 0) == 0) return true;  // "CANCELLED by 0" in sacct
    return false;
}

std::string task_list(const std::vector<uint64_t>& ids) {
    std::string out;
    for (size_t i = 0; i < ids.size();) {
        size_t j = i;
        while (j + 1 < ids.size() && ids[j + 1] == ids[j] + 1) ++j;
        if (!out.empty()) out += ",";
        out += std::to_string(ids[i]);
        if (j > i) out.append(1, '-').append(std::to_string(ids[j]));
        i = j + 1;
    }
    return out;
}

std::vector<uint64_t> parse_task_list(const std::string& text) {
    std::vector<uint64_t> ids;
    std::string list = text.substr(0, text.find('%'));
    if (!list.empty() && list.front() == '[') list = list.substr(1);
    if (!list.empty() && list.back() == ']') list.pop_back();
    std::istringstream in(list);
    std::string part;
    while (std::getline(in, part, ',')) {
        const size_t dash = part.find('-');
        uint64_t a = 0, b = 0;
        if (dash == std::string::npos) {
            if (!parse_whole(part, a)) throw error("not a Slurm task list: '" + text + "'");
            ids.push_back(a);
        } else {
            if (!parse_whole(std::string_view(part).substr(0, dash), a) ||
                !parse_whole(std::string_view(part).substr(dash + 1), b) || b < a)
                throw error("not a Slurm task list: '" + text + "'");
            for (uint64_t t = a; t <= b; ++t) ids.push_back(t);
        }
    }
    return ids;
}

int slurm_client::run(const std::string& name, const std::vector<std::string>& args, std::string& out) const {
    const std::string program = find_in_path(name);
    if (program.empty())
        throw error(name + " not found in PATH: sprune farm drives Slurm through its clients (Debian: apt-get "
                           "install slurm-client, configured for the cluster)");
    std::vector<std::string> argv{program};
    argv.insert(argv.end(), args.begin(), args.end());
    const std::string log = (std::filesystem::path(logs) / ("slurm." + name + ".log")).string();
    const int status = run_program(argv, log);
    try {
        out = read_regular_file(log);
    } catch (const error&) {
        out.clear();
    }
    return status;
}

std::string slurm_client::submit(const std::vector<std::string>& args, const std::string& script,
                                 const std::vector<std::string>& script_args) const {
    std::vector<std::string> all{"--parsable"};
    all.insert(all.end(), args.begin(), args.end());
    all.push_back(script);
    all.insert(all.end(), script_args.begin(), script_args.end());
    std::string out;
    const int status = run("sbatch", all, out);
    // --parsable prints "ID" or "ID;CLUSTER" as its last line (warnings may come first).
    std::istringstream in(out);
    std::string line, id;
    while (std::getline(in, line)) {
        line = trimmed(line);
        const std::string head = line.substr(0, line.find(';'));
        uint64_t value = 0;
        if (parse_whole(head, value)) id = head;
    }
    if (status != 0 || id.empty())
        throw error("sbatch refused " + script + ": " +
                    (first_text_line(out).empty() ? "exit status " + std::to_string(status) : first_text_line(out)));
    return id;
}

std::map<uint64_t, std::string> slurm_client::array_states(const std::string& job, const std::vector<uint64_t>& tasks,
                                                           std::map<uint64_t, std::string>* exit_codes) const {
    std::map<uint64_t, std::string> states, codes;
    auto missing = [&] {
        return std::any_of(tasks.begin(), tasks.end(), [&](uint64_t t) { return !states.count(t); });
    };
    // KEY=VALUE records (scontrol's, the job-completion log's) of this job's
    // tasks; a later record of a task replaces an earlier one (a requeue).
    auto take_records = [&](const std::string& text, bool all) {
        std::istringstream in(text);
        std::string line;
        while (std::getline(in, line)) {
            auto f = fields_of(line);
            if (!f.count("JobState")) continue;
            const bool array = f.count("ArrayJobId") > 0;
            if (!(array ? f["ArrayJobId"] == job : f["JobId"] == job)) continue;
            const std::vector<uint64_t> ids = array ? parse_task_list(f["ArrayTaskId"]) : std::vector<uint64_t>{0};
            for (uint64_t t : ids)
                if (all || !states.count(t)) states[t] = f["JobState"], codes[t] = f["ExitCode"];
        }
    };
    // The controller: every task it still holds (finished ones for MinJobAge).
    std::string out, acct;
    if (run("scontrol", {"show", "job", "-o", job}, out) == 0)
        take_records(out, true);
    else if (out.find("Invalid job id") == std::string::npos)  // not forgotten: the controller did not answer
        throw error("scontrol show job " + job + ": " + first_text_line(out));
    // Tasks it has forgotten: the accounting's records, where the cluster keeps them.
    auto sacct = [&] {
        try {
            return run("sacct", {"-n", "-P", "-X", "-j", job, "--format=JobID,State,ExitCode"}, acct) == 0;
        } catch (const error&) {
            return false;  // no sacct here: the job-completion log may still say
        }
    };
    if (missing() && sacct()) {
        std::istringstream in(acct);
        std::string line;
        while (std::getline(in, line)) {
            std::istringstream fields(line);
            std::string id, state, code;
            std::getline(fields, id, '|'), std::getline(fields, state, '|'), std::getline(fields, code, '|');
            const size_t underscore = id.find('_');
            if (id.substr(0, underscore) != job) continue;
            const std::vector<uint64_t> ids =
                underscore == std::string::npos ? std::vector<uint64_t>{0} : parse_task_list(id.substr(underscore + 1));
            for (uint64_t t : ids)
                if (!states.count(t)) states[t] = state.substr(0, state.find(' ')), codes[t] = code;
        }
    }
    // Else the job-completion log, where it is a text file.
    if (missing()) {
        const std::map<std::string, std::string> c = config();
        const std::string type = c.count("JobCompType") ? c.at("JobCompType") : "",
                          location = c.count("JobCompLoc") ? c.at("JobCompLoc") : "";
        if (type == "jobcomp/filetxt" && !location.empty()) {
            std::map<uint64_t, std::string> known = states;
            states.clear();
            try {
                take_records(read_regular_file(location), true);
            } catch (const error&) {
            }
            for (const auto& [t, state] : known) states[t] = state;  // the controller's word first
        }
    }
    // Known nowhere: gone without a record of how it ended.
    const std::string unknown_end = "UNKNOWN_END", unknown_code = "unknown";
    for (uint64_t t : tasks)
        if (states.emplace(t, unknown_end).second) codes[t] = unknown_code;
    if (exit_codes) *exit_codes = codes;
    return states;
}

std::map<std::string, std::string> slurm_client::config() const {
    std::map<std::string, std::string> c;
    std::string text;
    try {
        if (run("scontrol", {"show", "config"}, text) != 0) return c;
    } catch (const error&) {
        return c;  // no scontrol: Slurm's defaults
    }
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {  // "KEY   = VALUE"
        const size_t equals = line.find("= ");
        if (equals != std::string::npos) c[line.substr(0, line.find(' '))] = trimmed(line.substr(equals + 2));
    }
    return c;
}

uint64_t slurm_client::max_array_size() const {
    const auto c = config();
    uint64_t size = 0;
    if (c.count("MaxArraySize") && parse_whole(c.at("MaxArraySize"), size) && size >= 1) return size;
    return 1001;
}

void slurm_client::set_dependency(const std::string& job, const std::string& dependency) const {
    std::string out;
    if (run("scontrol", {"update", "JobId=" + job, "Dependency=" + dependency}, out) != 0)
        throw error("scontrol could not make job " + job + " depend on " + dependency + ": " + first_text_line(out));
}

void slurm_client::cancel(const std::string& job) const {
    std::string out;
    run("scancel", {job}, out);
}

}  // namespace sprune::lab_detail
