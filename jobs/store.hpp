// jobs/store.hpp: the SQLite store of the job service (jobs layer: no HTTP, no JSON).
// store.cpp is the only translation unit that includes sqlite3.h.
//
// One database file (data/mps.db) in WAL mode, synchronous=NORMAL: a committed
// transaction survives the process being killed at any moment. Every write is one
// short BEGIN IMMEDIATE transaction; a busy timeout covers other connections. Tables
// (schema_version 2): jobs, surface_stats (one row a statistics row), gauges (a job's
// gauge positions), gauge_stats (eta per row and gauge), frames (k, t of each frame
// written), studies. Methods are thread-safe (one connection behind a mutex) and never
// throw: failures return false / nothing and set last_error().
#pragma once

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "records.hpp"

struct sqlite3;

namespace mps::jobs {

// What a new job is made of.
struct NewJob {
    std::string params_json;     // resolved params (settings_to_json)
    std::vector<double> gauges;  // output.gauges, for the eta@X columns
    int study_index = -1;
};

enum class CreateOutcome { Created, QueueFull, Error };

class Store {
public:
    static constexpr int kSchemaVersion = 2;

    // Opens (creating if needed) and migrates the database at path.
    static std::unique_ptr<Store> open(const std::string& path, std::string* error);
    ~Store();
    Store(const Store&) = delete;
    Store& operator=(const Store&) = delete;

    int schema_version();
    std::string last_error() const;
    // "ok" when PRAGMA integrity_check finds nothing wrong.
    std::string integrity_check();

    // ---- jobs ----
    // Inserts queued jobs (and the study row when study is given) in one transaction,
    // unless that would leave more than max_queued jobs queued. *out gets the new jobs.
    CreateOutcome create_jobs(const std::vector<NewJob>& jobs, long max_queued,
                              std::vector<JobRecord>* out,
                              const std::optional<StudyRecord>& study = std::nullopt);
    std::optional<JobRecord> get_job(const std::string& id);
    // Newest first. status empty: any. cursor: the seq after which to continue (0: start).
    JobPage list_jobs(const std::string& status, int limit, long long cursor);
    long count_status(const std::string& status);

    // The oldest queued job, now running (started_at set, old stats/frames cleared).
    std::optional<JobRecord> claim_next();
    bool update_progress(const std::string& id, double progress, double sim_time, long step,
                         double eta_s);
    // Appends statistics rows numbered first_row, first_row + 1, ...
    bool append_stats(const std::string& id, long first_row, const std::vector<StatsRow>& rows);
    bool add_frame(const std::string& id, long k, double t);
    // Ends a running (or cancelled-while-running) job. A job already cancelled stays
    // cancelled; its result is still recorded.
    bool finish_job(const std::string& id, const std::string& status,
                    const std::optional<std::string>& result_json,
                    const std::optional<std::string>& error);
    // queued|running -> cancelled. False (and no change) if the job is in another state.
    bool mark_cancelled(const std::string& id);
    // running -> queued, progress reset (a graceful shutdown stopped it).
    bool requeue(const std::string& id);
    // Jobs left running by a crash -> failed, error "interrupted". Returns how many.
    long recover_interrupted();
    // Removes the job and all its rows.
    bool delete_job(const std::string& id);

    StatsTable stats(const std::string& id);
    std::vector<double> frame_times(const std::string& id);

    // ---- studies ----
    std::optional<StudyRecord> get_study(const std::string& id);
    std::vector<JobRecord> study_jobs(const std::string& study_id);
    // The newest `limit` studies, newest first, with their jobs' status counts.
    std::vector<StudySummary> list_studies(int limit);

private:
    explicit Store(sqlite3* db);
    bool exec(const char* sql);
    bool migrate();
    std::vector<JobRecord> query_jobs(const std::string& where, const std::vector<std::string>& args,
                                      int limit);
    void set_error(const std::string& what);

    sqlite3* db_;
    mutable std::mutex mutex_;
    std::string error_;
};

// A fresh job or study id: 16 random lowercase hex digits.
std::string new_id();
// The current UTC time as "YYYY-MM-DDTHH:MM:SS.mmmZ".
std::string now_iso8601();
// True for ids the API accepts in paths: 1 to 64 of [A-Za-z0-9_-].
bool valid_id(const std::string& id);

}  // namespace mps::jobs
