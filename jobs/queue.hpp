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
#pragma once

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "store.hpp"

namespace mps::jobs {

struct QueueConfig {
    std::string jobs_dir;     // each job runs in jobs_dir/<id>/
    int workers = 1;          // simultaneous jobs
    int threads_per_job = 1;  // Settings::threads of each run (workers * threads <= cores)
    int nice = 10;            // added to the worker threads' nice value (0: unchanged)
};

enum class CancelOutcome { Cancelled, NotFound, AlreadyFinished, Error };
enum class DeleteOutcome { Deleted, NotFound, Error };

class JobQueue {
public:
    JobQueue(Store& store, QueueConfig config);
    ~JobQueue();  // stop()
    JobQueue(const JobQueue&) = delete;
    JobQueue& operator=(const JobQueue&) = delete;

    void start();
    // Stops every worker; jobs they were running go back to `queued`. Idempotent.
    void stop();

    // Queues one job per settings (threads set to threads_per_job), with the study row
    // when given, all or nothing; QueueFull when more than max_queued would be queued.
    CreateOutcome submit(const std::vector<Settings>& runs, long max_queued,
                         std::vector<JobRecord>* created,
                         const std::optional<StudyRecord>& study = std::nullopt,
                         const std::vector<int>& study_indices = {});
    // Cancels a queued or running job; waits up to 2 s for a running one to stop, so that
    // *job (the job after the call) usually carries its partial result.
    CancelOutcome cancel(const std::string& id, std::optional<JobRecord>* job);
    // Cancels the job if running (waiting for it to stop), then removes its rows and files.
    DeleteOutcome remove(const std::string& id, std::string* error);

    long running() const;
    int workers() const { return config_.workers; }
    int threads_per_job() const { return config_.threads_per_job; }
    // jobs_dir/<id>, or "" for an id that valid_id rejects (never a path outside jobs_dir).
    std::string job_dir(const std::string& id) const;

private:
    void worker_loop();
    void run_job(const JobRecord& job, const std::shared_ptr<std::atomic<bool>>& cancel);

    Store& store_;
    QueueConfig config_;
    std::vector<std::thread> threads_;
    mutable std::mutex mutex_;
    std::condition_variable wake_;  // a job was queued, or stop()
    std::condition_variable done_;  // a running job ended
    std::atomic<bool> stopping_{false};
    unsigned long submitted_ = 0;   // generation counter for wake_
    std::map<std::string, std::shared_ptr<std::atomic<bool>>> running_;  // id -> cancel flag
};

}  // namespace mps::jobs
