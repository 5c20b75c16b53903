// jobs/queue.cpp: see queue.hpp (jobs layer).
#include "queue.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <chrono>
#include <climits>
#include <filesystem>
#include <limits>

#include "params.hpp"
#include "runner.hpp"

namespace mps::jobs {
namespace fs = std::filesystem;

namespace {

// Jobs were checked against the server's limits when submitted; a run is never refused
// later because the limits changed in between.
Limits no_limits() {
    Limits l;
    l.max_particles = LONG_MAX;
    l.max_end_time = std::numeric_limits<double>::infinity();
    l.max_frames = LONG_MAX;
    return l;
}

std::string describe(const std::vector<FieldError>& errors) {
    std::string s;
    for (const FieldError& e : errors)
        s += (s.empty() ? "" : "; ") + e.field + (e.field.empty() ? "" : ": ") + e.message;
    return s;
}

}  // namespace

JobQueue::JobQueue(Store& store, QueueConfig config) : store_(store), config_(std::move(config)) {
    if (config_.workers < 1) config_.workers = 1;
    if (config_.threads_per_job < 1) config_.threads_per_job = 1;
}

JobQueue::~JobQueue() { stop(); }

void JobQueue::start() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!threads_.empty()) return;
    stopping_ = false;
    for (int w = 0; w < config_.workers; ++w) threads_.emplace_back([this] { worker_loop(); });
}

void JobQueue::stop() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : threads_) t.join();
    threads_.clear();
}

CreateOutcome JobQueue::submit(const std::vector<Settings>& runs, long max_queued,
                               std::vector<JobRecord>* created,
                               const std::optional<StudyRecord>& study,
                               const std::vector<int>& study_indices) {
    std::vector<NewJob> jobs;
    for (std::size_t i = 0; i < runs.size(); ++i) {
        Settings s = runs[i];
        s.threads = config_.threads_per_job;
        jobs.push_back({settings_to_json(s, -1), s.output.gauges,
                        i < study_indices.size() ? study_indices[i] : -1});
    }
    const CreateOutcome outcome = store_.create_jobs(jobs, max_queued, created, study);
    if (outcome == CreateOutcome::Created) {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            ++submitted_;
        }
        wake_.notify_all();
    }
    return outcome;
}

CancelOutcome JobQueue::cancel(const std::string& id, std::optional<JobRecord>* out) {
    std::unique_lock<std::mutex> lock(mutex_);
    std::optional<JobRecord> job = store_.get_job(id);
    if (!job) return CancelOutcome::NotFound;
    *out = job;
    if (job->status != "queued" && job->status != "running") return CancelOutcome::AlreadyFinished;
    const auto it = running_.find(id);
    if (it != running_.end()) it->second->store(true);
    if (!store_.mark_cancelled(id)) {
        *out = store_.get_job(id);  // it finished in between, or the store failed
        return *out && (*out)->status != "queued" && (*out)->status != "running"
                   ? CancelOutcome::AlreadyFinished
                   : CancelOutcome::Error;
    }
    done_.wait_for(lock, std::chrono::seconds(2), [&] { return running_.count(id) == 0; });
    *out = store_.get_job(id);
    return CancelOutcome::Cancelled;
}

DeleteOutcome JobQueue::remove(const std::string& id, std::string* error) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!store_.get_job(id)) return DeleteOutcome::NotFound;
    const auto it = running_.find(id);
    if (it != running_.end()) {
        it->second->store(true);
        store_.mark_cancelled(id);
        if (!done_.wait_for(lock, std::chrono::seconds(10), [&] { return running_.count(id) == 0; })) {
            *error = "the running job did not stop within 10 s";
            return DeleteOutcome::Error;
        }
    }
    // Holding the lock: no worker can claim the job between the check and the delete.
    if (!store_.delete_job(id)) {
        *error = store_.last_error();
        return DeleteOutcome::Error;
    }
    lock.unlock();
    const std::string dir = job_dir(id);
    std::error_code ec;
    if (!dir.empty()) fs::remove_all(dir, ec);
    if (ec) {
        *error = "job deleted, but its files could not be removed: " + ec.message();
        return DeleteOutcome::Error;
    }
    return DeleteOutcome::Deleted;
}

long JobQueue::running() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<long>(running_.size());
}

std::string JobQueue::job_dir(const std::string& id) const {
    if (!valid_id(id)) return {};
    return (fs::path(config_.jobs_dir) / id).string();
}

void JobQueue::worker_loop() {
    if (config_.nice != 0) {  // Linux: the nice value is per thread
        const pid_t tid = static_cast<pid_t>(syscall(SYS_gettid));
        setpriority(PRIO_PROCESS, static_cast<id_t>(tid),
                    getpriority(PRIO_PROCESS, static_cast<id_t>(tid)) + config_.nice);
    }
    unsigned long seen = 0;
    for (;;) {
        std::optional<JobRecord> job;
        std::shared_ptr<std::atomic<bool>> cancel;
        {
            std::unique_lock<std::mutex> lock(mutex_);
            if (stopping_) return;
            seen = submitted_;
            job = store_.claim_next();
            if (!job) {
                // Woken by submit() or stop(); the timeout also picks up rows added by
                // another process and retries after a store error.
                wake_.wait_for(lock, std::chrono::seconds(1),
                               [&] { return stopping_ || submitted_ != seen; });
                continue;
            }
            cancel = std::make_shared<std::atomic<bool>>(false);
            running_[job->id] = cancel;
        }
        run_job(*job, cancel);
        {
            std::lock_guard<std::mutex> lock(mutex_);
            running_.erase(job->id);
        }
        done_.notify_all();
    }
}

void JobQueue::run_job(const JobRecord& job, const std::shared_ptr<std::atomic<bool>>& cancel) {
    const std::string& id = job.id;
    ParseResult parsed = parse_job(job.params_json, no_limits());
    if (!parsed.ok()) {
        store_.finish_job(id, "failed", std::nullopt,
                          "stored parameters are invalid: " + describe(parsed.errors));
        return;
    }
    Settings settings = parsed.settings;
    settings.threads = config_.threads_per_job;

    std::vector<StatsRow> pending;  // rows not yet in the store
    long next_row = 0;
    std::string store_error;
    auto flush = [&] {
        if (pending.empty()) return;
        if (store_.append_stats(id, next_row, pending)) {
            next_row += static_cast<long>(pending.size());
            pending.clear();
        } else if (store_error.empty()) {
            store_error = "cannot store statistics: " + store_.last_error();
        }
    };
    RunHooks hooks;
    hooks.on_stats = [&](const StatsRow& row) {
        pending.push_back(row);
        if (pending.size() >= 64) flush();
    };
    hooks.on_progress = [&](const RunProgress& p) {
        flush();
        store_.update_progress(id, p.fraction, p.sim_time, p.step, p.eta_s);
    };
    hooks.on_frame = [&](long k, double t) {
        flush();
        if (!store_.add_frame(id, k, t) && store_error.empty())
            store_error = "cannot store frame: " + store_.last_error();
    };
    hooks.should_stop = [&] { return cancel->load() || stopping_.load(); };

    const RunOutcome outcome = run_to_folder(settings, no_limits(), job_dir(id), hooks);
    flush();
    if (stopping_ && !cancel->load()) {  // shut down, not cancelled: run it again later
        store_.requeue(id);
        return;
    }
    if (!outcome.ok) {
        std::string error = outcome.error;
        if (outcome.bad_input) error += ": " + describe(outcome.errors);
        store_.finish_job(id, "failed", std::nullopt, error);
    } else if (!store_error.empty()) {
        store_.finish_job(id, "failed", result_to_json(outcome.result, -1), store_error);
    } else {
        store_.finish_job(id, outcome.result.cancelled ? "cancelled" : "succeeded",
                          result_to_json(outcome.result, -1), std::nullopt);
    }
}

}  // namespace mps::jobs
