// jobs/queue.hpp: the persistent job queue and its workers (jobs layer: no HTTP, no JSON
// beyond params.hpp's texts).
//
// The queue is the store's `jobs` table: submit() inserts queued rows, each worker
// thread claims the oldest one (Store::claim_next) and runs it with run_to_folder in
// <jobs_dir>/<id>/, recording progress, every statistics row (batched, a small
// transaction at a time) and every frame in the store while it runs. Cancelling sets
// the run's should_stop flag (polled every step); stop() stops the workers and puts the
// jobs they were running back in the queue. Worker threads run at a lower CPU priority
// (nice +10, inherited by their OpenMP threads) so that the HTTP threads stay
// responsive while simulations use every core.
//
// Bounds (QueueConfig; 0 switches one off): a job is stopped, as failed with the reason,
// when it runs longer than max_job_seconds of wall time, when its particle-steps pass
// max_work_at_run, or when Storage says its output or the data folder is over budget.
// Retention (keep_days, keep_finished) removes the oldest finished jobs, their rows and
// files, at start, after each job and every retention_interval_s.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "jobs/slurm.hpp"
#include "jobs/storage.hpp"
#include "jobs/store.hpp"

namespace mps::jobs {

struct QueueConfig {
    std::string jobs_dir;  // each job runs in jobs_dir/<id>/
    int workers = 1;       // simultaneous jobs
    int threads_per_job =
        1;  // the most threads a run may use (Limits::max_threads; workers * threads <= cores)
    int nice = 10;               // added to the worker threads' nice value (0: unchanged)
    Storage* storage = nullptr;  // disk budgets (none when null)
    double max_job_seconds = 0;  // wall time a run may take (0: no limit)
    double max_work_at_run = 0;  // particle-steps a run may take (0: no limit)
    double keep_days = 0;        // finished jobs older than this are removed (0: kept)
    long keep_finished = -1;     // at most this many finished jobs kept (< 0: all)
    double retention_interval_s = 60;
    // "local": the workers run the jobs; "slurm": each worker submits its job to Slurm
    // and follows its run folder (jobs/slurm.hpp, docs/cluster.md).
    std::string executor = "local";
    SlurmConfig slurm;
};

// Full: the store or the disk had no room (HTTP 507).
enum class CancelOutcome { Cancelled, NotFound, AlreadyFinished, Full, Error };
enum class DeleteOutcome { Deleted, NotFound, Full, Error };

class JobQueue {
public:
    JobQueue(Store& store, QueueConfig config);
    ~JobQueue();  // stop()
    JobQueue(const JobQueue&) = delete;
    JobQueue& operator=(const JobQueue&) = delete;

    void start();
    const std::string& executor() const { return config_.executor; }
    // slurm: whether sinfo answers, run at most every 10 s (the health check's answer is
    // cached: a client polling /api/health starts no more processes than that).
    bool slurm_answers(std::string* why);
    // Makes every wait of cancel/remove return and every run stop at its next step; the
    // workers are joined by stop(). Idempotent; safe from any thread.
    void begin_stop();
    // Stops every worker; jobs they were running go back to `queued`. Idempotent.
    void stop();

    // Queues one job per settings (threads as asked, capped at threads_per_job when run),
    // with the study row when given, all or nothing; QueueFull when more than max_queued
    // would be queued; Full (with *why) when the storage budget cannot take their
    // estimated output.
    CreateOutcome submit(const std::vector<Settings>& runs, long max_queued,
                         std::vector<JobRecord>* created,
                         const std::optional<StudyRecord>& study = std::nullopt,
                         const std::vector<int>& study_indices = {}, std::string* why = nullptr,
                         int priority = 0);
    // Cancels a queued or running job; waits up to 2 s for a running one to stop, so that
    // *job (the job after the call) usually carries its partial result.
    CancelOutcome cancel(const std::string& id, std::optional<JobRecord>* job);
    // Cancels the job if running (waiting for it to stop), removes its files (first, so
    // that a full disk gets its space back) and then its rows.
    DeleteOutcome remove(const std::string& id, std::string* error);
    // The same for a study and every job of it. NotFound if there is no such study.
    DeleteOutcome remove_study(const std::string& id, std::string* error);
    // Applies retention now; returns how many jobs it removed.
    long apply_retention();

    long running() const;
    // What the queued and running jobs will still write (their estimates, less what the
    // running ones have written): counted against the data folder's quota at submit.
    long long pending_output();
    int workers() const { return config_.workers; }
    int threads_per_job() const { return config_.threads_per_job; }
    // jobs_dir/<id>, or "" for an id that valid_id rejects (never a path outside jobs_dir).
    std::string job_dir(const std::string& id) const;

private:
    void worker_loop();
    void janitor_loop();
    void run_job(const JobRecord& job, const std::shared_ptr<std::atomic<bool>>& cancel);
    void run_job_on_slurm(const JobRecord& job, const Settings& settings,
                          const std::shared_ptr<std::atomic<bool>>& cancel);
    // Stops job `id` if it runs (lock held) and waits for it; false on timeout.
    bool stop_running_locked(std::unique_lock<std::mutex>& lock, const std::string& id);
    // Removes the job's folder, counting the bytes freed.
    bool remove_files(const std::string& id, std::string* error);
    // The outcome of deleting rows after their files: Full (507) when the disk had no room.
    DeleteOutcome rows_deleted(bool ok, const std::string& what, std::string* error);
    // Retries a store write that failed for want of space until it succeeds, the queue
    // stops or *give_up is set (the job is being deleted).
    template <class Write>
    bool persist(Write&& write, const std::atomic<bool>* give_up);

    Store& store_;
    QueueConfig config_;
    std::vector<std::thread> threads_;
    std::thread janitor_;
    mutable std::mutex mutex_;
    std::mutex slurm_probe_;  // one sinfo at a time
    std::mutex slurm_cache_;  // its last answer, below
    std::chrono::steady_clock::time_point slurm_checked_{};
    bool slurm_ok_ = false, slurm_checked_once_ = false;
    std::string slurm_why_;
    std::condition_variable wake_;  // a job was queued, or stop()
    std::condition_variable done_;  // a running job ended
    std::condition_variable janitor_wake_;
    std::atomic<bool> stopping_{false};
    unsigned long submitted_ = 0;  // generation counter for wake_
    unsigned long finished_ = 0;   // jobs ended (wakes the janitor)
    std::map<std::string, std::shared_ptr<std::atomic<bool>>> running_;  // id -> cancel flag
    std::map<std::string, long long> written_;  // running id -> bytes its run has written
};

}  // namespace mps::jobs
