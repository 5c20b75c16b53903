// jobs/runner.hpp: runs one simulation into a folder and writes its outputs (jobs
// layer: files only; callers add the terminal, the queue or the database through hooks).
//
// The folder receives (its layout: jobs/run_folder.hpp): params.json, stats.csv (a row every
// output.stats_interval, the first at t = 0), frames/NNNNN.mpsf and frames/NNNNN.vtp (a
// frame every output.frame_interval), frames.pvd (rewritten after every frame, so a run
// that is still going can be opened in ParaView) and, at the end, result.json. Stats
// and frames are taken at the first step at or past each interval's time and carry that
// step's exact time; the final state is always recorded. With output.checkpoint_interval
// > 0, checkpoint.bin (jobs/checkpoint.hpp) every that many wall seconds and at the end.
#pragma once

#include <functional>
#include <string>

#include "engine/simulation.hpp"
#include "jobs/run_result.hpp"

namespace mps::jobs {

struct RunProgress {
    double sim_time = 0, end_time = 0;
    double fraction = 0;  // sim_time / end_time
    long step = 0;
    long frames = 0;
    double wall_s = 0;
    double eta_s = 0;  // wall seconds left, from the pace so far
};

// What a run has used so far, for limits set from outside (the server's budgets).
struct RunUsage {
    long steps = 0;
    double particle_steps = 0;    // particles (all kinds) x steps
    long long bytes_written = 0;  // bytes of the run's files as they are now
    double wall_s = 0;
};

struct RunHooks {
    std::function<void(const RunProgress&)> on_progress;  // about 5 times a wall second
    std::function<void(const StatsRow&)> on_stats;        // every stats row, as written
    std::function<void(long k, double t)> on_frame;       // after frame k's files exist
    std::function<bool()> should_stop;                    // polled every step: cancel
    // Polled every step: a non-empty reason stops the run there, as a finished run whose
    // result.stopped says why (a wall-time, work or disk limit).
    std::function<std::string(const RunUsage&)> check_limits;
    // A resumed run, before it continues: the checkpoint's time and step (the rows and
    // frames after it are about to be replaced).
    std::function<void(double t, long step)> on_resume;
};

struct RunOutcome {
    bool ok = false;         // false: bad settings or an I/O error (error says which)
    bool bad_input = false;  // the settings were rejected (errors names the fields)
    std::vector<FieldError> errors;
    std::string error;
    RunResult result;
};

RunOutcome run_to_folder(const Settings& settings, const Limits& limits, const std::string& dir,
                         const RunHooks& hooks = {});

struct ResumeInfo {
    Settings settings;       // from the folder's params.json
    std::string checkpoint;  // the file resumed from (checkpoint.bin or checkpoint.prev.bin)
    double t = 0;            // its simulated time and step
    long step = 0;
};

// Continues the run in dir from its newest usable checkpoint (jobs/checkpoint.hpp), with
// the folder's params.json: the statistics and frames after the checkpoint are replaced,
// and the run ends as it would have without the interruption, bit for bit at the same
// thread count. Fails (error says why) without a usable checkpoint.
// A resumed run passes the rows and frames it keeps to on_stats and on_frame again, first,
// so that a store cleared for the run holds the same as before the interruption.
RunOutcome resume_in_folder(const std::string& dir, const Limits& limits,
                            const RunHooks& hooks = {}, ResumeInfo* info = nullptr);

// Whether dir holds a run that resume_in_folder can continue: a params.json (the same text
// as params_text, when that is given) and a usable checkpoint for it. *why says why not.
bool can_resume(const std::string& dir, const std::string& params_text = {},
                std::string* why = nullptr);

// A crash recovery of the run in dir, counted in its file "recoveries": false (and nothing
// written) once it has been recovered kMaxRecoveries times, so that a run that crashes
// its process is not resumed on every start.
inline constexpr int kMaxRecoveries = 3;
bool count_recovery(const std::string& dir);

}  // namespace mps::jobs
