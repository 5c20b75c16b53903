// jobs/slurm.hpp: the slurm executor (jobs layer; docs/cluster.md). A job becomes a Slurm
// batch job that runs mps-run on a compute node into the job's run folder (on storage the
// nodes share); the server follows the folder (statistics rows, frames, result.json) and
// hands what appears to the same hooks the local runner calls, so the store, the API and
// the viewer see a Slurm run as they see a local one. Only the server's configuration
// reaches sbatch's command line, never a request's text.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "engine/settings.hpp"
#include "jobs/runner.hpp"

namespace mps::jobs {

struct SlurmConfig {
    std::string mps_run;                      // absolute path of mps-run on the nodes
    std::string partition;                    // --slurm-partition ("" : the default)
    std::string account;                      // --slurm-account
    std::vector<std::string> sbatch_options;  // --sbatch-option, each one argument
    double poll_s = 0.5;                      // how often the run folder is read
};

struct CommandResult {
    int status = -1;  // the exit status; -1: could not be run or timed out
    std::string out, err;
};
// Runs argv[0] (searched in PATH) with the arguments, stdin from /dev/null, for at most
// timeout_s seconds; stdout and stderr captured (each up to 1 MB).
CommandResult run_command(const std::vector<std::string>& argv, double timeout_s);

// Whether the cluster answers (sinfo); *why is Slurm's message when it does not.
bool slurm_answers(std::string* why);

// What the resources asked of Slurm are for a job (docs/cluster.md).
struct SlurmRequest {
    int cpus = 1;          // --cpus-per-task: the run's threads
    long memory_mb = 256;  // --mem
    long minutes = 10;     // --time
};
SlurmRequest slurm_request(const Settings& s);

struct SlurmOutcome {
    bool ok = false;          // the run ended and left its result.json
    bool cancelled = false;   // scancel'ed on the user's request
    bool detached = false;    // should_detach: the server stops; the Slurm job runs on
    std::string error;        // why not: sbatch's message, or the state Slurm gave
    std::string result_json;  // result.json's text
};

struct SlurmHooks {
    RunHooks run;  // on_stats, on_frame, on_progress as for a local run; should_stop: cancel
    std::function<void(const std::string& slurm_job_id)> on_submitted;
    std::function<bool()> should_detach;  // polled: stop following, leave the job running
    // The run went back to its checkpoint (a Slurm requeue): the rows and frames stored so
    // far are dropped and read again from the folder.
    std::function<void()> on_rewind;
};

// Submits the run (or, with attach_to, follows the Slurm job already running it) and
// follows it to its end.
// priority: the job's; a negative one is also sbatch's --nice (a positive one only orders
// the server's own queue: raising a job above others' needs Slurm's operator).
SlurmOutcome run_on_slurm(const SlurmConfig& cfg, const std::string& job_id, const Settings& s,
                          const std::string& dir, const std::optional<std::string>& attach_to,
                          const SlurmHooks& hooks, int priority = 0);

}  // namespace mps::jobs
