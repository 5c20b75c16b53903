// jobs/store.hpp: the SQLite store of the job service (jobs layer: no HTTP, no JSON).
// store.cpp and store_reads.cpp include sqlite3.h (through store_sql.hpp); no other file
// of the program does.
//
// One database file (data/mps.db) in WAL mode, synchronous=NORMAL: a committed
// transaction survives the process being killed at any moment. Every write is one
// short BEGIN IMMEDIATE transaction; a busy timeout covers other connections. Tables
// (schema_version 4): jobs, surface_stats (one row a statistics row), gauges (a job's
// point columns: a gauge's x with z NULL, or a pressure probe's x and z; gauges first),
// gauge_stats (the value of each point column per row: eta or p), frames (k, t of each
// frame written), studies. Methods are thread-safe and never throw: failures return false /
// nothing and set last_error(). Writes go through one connection behind a mutex; reads
// through a small pool of read-only connections (WAL lets them read while a write is in
// progress), so that a large read never holds the writer's lock and a slow write never
// stalls a health check.
#pragma once

#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "jobs/records.hpp"

struct sqlite3;

namespace mps::jobs {

// What a new job is made of.
struct NewJob {
    std::string params_json;  // resolved params (settings_to_json)
    PointColumns points;      // output.gauges and output.pressure_probes: the point columns
    int study_index = -1;
    long long output_bytes = 0;  // estimate_output_bytes: what the run will write
    int priority = 0;            // higher first (claim_next)
};

// Full: the disk (or the data folder's quota) has no room for it: HTTP 507.
enum class CreateOutcome { Created, QueueFull, Full, Error };

// A page of a job's statistics rows: those numbered after `after`, at most a limit.
struct StatsPage {
    long after = -1;           // rows > after ...
    long last = -1;            // ... up to and including last (after: none)
    long count = 0;            // rows in (after, last]
    std::optional<long> next;  // more rows follow: ask with after = next
    PointColumns points;
};

// A page of the study list, newest first.
struct StudyPage {
    std::vector<StudySummary> studies;
    std::optional<std::string> next;
};

class Store {
public:
    static constexpr int kSchemaVersion = 6;

    // Opens (creating if needed) and migrates the database at path.
    static std::unique_ptr<Store> open(const std::string& path, std::string* error);
    ~Store();
    Store(const Store&) = delete;
    Store& operator=(const Store&) = delete;

    int schema_version();
    std::string last_error() const;
    // The last failure was for want of space (SQLITE_FULL): the HTTP layer answers 507.
    bool last_error_was_full() const;
    // A write has failed for want of space and none has succeeded since (health).
    bool writes_failing() const;
    // "ok" when PRAGMA integrity_check finds nothing wrong.
    std::string integrity_check();

    // ---- jobs ----
    // Inserts queued jobs (and the study row when study is given) in one transaction,
    // unless that would leave more than max_queued jobs queued. *out gets the new jobs.
    CreateOutcome create_jobs(const std::vector<NewJob>& jobs, long max_queued,
                              std::vector<JobRecord>* out,
                              const std::optional<StudyRecord>& study = std::nullopt);
    std::optional<JobRecord> get_job(const std::string& id);
    // Newest first, of any status or of one. cursor: the seq after which to continue (0: start).
    JobPage list_jobs(std::optional<JobStatus> status, int limit, long long cursor,
                      const std::optional<std::string>& executor = std::nullopt);
    long count_status(JobStatus status);
    // The output estimates of the queued and running jobs, by id (for the disk quota:
    // what they will still write).
    std::vector<std::pair<std::string, long long>> pending_output();

    // The oldest queued job, now running (started_at set, old stats/frames cleared).
    std::optional<JobRecord> claim_next();
    bool update_progress(const std::string& id, double progress, double sim_time, long step,
                         double eta_s);
    // Appends statistics rows numbered first_row, first_row + 1, ...
    bool append_stats(const std::string& id, long first_row, const std::vector<StatsRow>& rows);
    bool add_frame(const std::string& id, long k, double t);
    // Ends a running (or cancelled-while-running) job. A job already cancelled stays
    // cancelled; its result is still recorded.
    bool finish_job(const std::string& id, JobStatus status,
                    const std::optional<std::string>& result_json,
                    const std::optional<std::string>& error);
    // queued|running -> cancelled. False (and no change) if the job is in another state.
    bool mark_cancelled(const std::string& id);
    // The executor that runs the job and, for slurm, the Slurm job id (set at submission).
    bool set_executor(const std::string& id, const std::string& executor,
                      const std::optional<std::string>& slurm_job_id);
    // Statistics rows first_row, first_row + 1, ... and frames k >= first_frame removed
    // (a run that went back to its checkpoint rewrites them).
    bool truncate_outputs(const std::string& id, long first_row, long first_frame);
    // running -> queued, progress reset (a graceful shutdown stopped it).
    bool requeue(const std::string& id);
    // Jobs left running by a crash: back to queued where resumable(id) says their run can
    // continue (a usable checkpoint), else failed, error "interrupted". Returns how many
    // failed; *resumed (when given) counts the others.
    long recover_interrupted(const std::function<bool(const std::string&)>& resumable = {},
                             long* resumed = nullptr);
    // Removes the job and all its rows.
    bool delete_job(const std::string& id);

    StatsTable stats(const std::string& id);
    std::vector<double> frame_times(const std::string& id);
    // The bounds of a page of statistics; nothing on a database error.
    std::optional<StatsPage> stats_page(const std::string& id, long after, long limit);
    // Up to max values of one column (the index in stats_column_names(points)) for rows
    // in (from, to], in row order; *last_row is the row of the last value read.
    bool stats_column(const std::string& id, std::size_t column, const PointColumns& points,
                      long from, long to, int max, std::vector<double>* values, long* last_row);
    // Up to max whole rows in (from, to].
    bool stats_rows(const std::string& id, const PointColumns& points, long from, long to, int max,
                    std::vector<std::pair<long, StatsRow>>* rows);
    // Finished jobs (succeeded, failed, cancelled) that retention removes: those that
    // finished before `finished_before` (ISO 8601; "" for none), and all but the newest
    // keep_finished (< 0: no count limit). Oldest first.
    std::vector<std::string> expired_jobs(const std::string& finished_before, long keep_finished);

    // ---- studies ----
    std::optional<StudyRecord> get_study(const std::string& id);
    std::vector<JobRecord> study_jobs(const std::string& study_id);
    // The newest `limit` studies after the cursor (0: from the newest), newest first,
    // with their jobs' status counts.
    StudyPage list_studies(int limit, long long cursor = 0);
    // Removes the study row and the rows of all its jobs (none may be running: the
    // queue stops them first).
    bool delete_study(const std::string& id);
    // Removes study rows none of whose jobs is left (after retention). Returns how many.
    long delete_empty_studies();

private:
    class Reader;  // a read-only connection leased from the pool
    explicit Store(sqlite3* db);
    bool exec(const char* sql);
    bool migrate();
    bool open_readers(const std::string& path, int n);
    static std::vector<JobRecord> query_jobs(sqlite3* db, const std::string& where,
                                             const std::vector<std::string>& args, int limit,
                                             bool* ok);
    void set_error(const std::string& what);  // from the writer (mutex held)
    void set_read_error(sqlite3* db, const std::string& what);
    void wrote();                                 // a write succeeded
    bool delete_job_rows(const std::string& id);  // in the caller's transaction
    CreateOutcome insert_jobs(const std::vector<NewJob>& jobs, long max_queued,
                              std::vector<JobRecord>* out, const std::optional<StudyRecord>& study);

    sqlite3* db_;
    mutable std::mutex mutex_;
    std::string error_;
    bool error_full_ = false;
    bool writes_failing_ = false;
    // The read pool.
    std::vector<sqlite3*> readers_;
    std::vector<sqlite3*> idle_readers_;
    std::mutex read_mutex_;
    std::condition_variable read_cv_;
};

// A fresh job or study id: 16 random lowercase hex digits.
std::string new_id();
// The current UTC time as "YYYY-MM-DDTHH:MM:SS.mmmZ".
std::string now_iso8601();
// True for ids the API accepts in paths: 1 to 64 of [A-Za-z0-9_-] (kIdPattern, which
// the OpenAPI document and the router's {id} use too).
bool valid_id(const std::string& id);
inline constexpr const char* kIdPattern = "^[A-Za-z0-9_-]{1,64}$";

}  // namespace mps::jobs
