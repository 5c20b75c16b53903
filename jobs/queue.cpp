// jobs/queue.cpp: see queue.hpp (jobs layer).
#include "jobs/queue.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <limits>

#include "jobs/params.hpp"
#include "jobs/runner.hpp"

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
    l.max_work = std::numeric_limits<double>::infinity();
    return l;
}

std::string describe(const std::vector<FieldError>& errors) {
    std::string s;
    for (const FieldError& e : errors)
        s += (s.empty() ? "" : "; ") + e.field + (e.field.empty() ? "" : ": ") + e.message;
    return s;
}

// Messages name files relative to the run's folder: no server path reaches a client.
std::string relative(std::string message, const std::string& dir) {
    if (dir.empty()) return message;
    for (const std::string& prefix : {dir + "/", dir}) {
        for (std::size_t at; (at = message.find(prefix)) != std::string::npos;)
            message.erase(at, prefix.size());
    }
    return message;
}

// ISO 8601 UTC of `seconds` ago, in the store's format (sortable as text).
std::string iso8601_ago(double seconds) {
    const std::time_t then = std::time(nullptr) - static_cast<std::time_t>(seconds);
    std::tm tm{};
    gmtime_r(&then, &tm);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.000Z", tm.tm_year + 1900,
                  tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec);
    return buf;
}

// Hands a run's statistics rows, frames and progress to the store, for both executors:
// rows in batches of 64, flushed before every progress update and frame. error() is the
// first store failure ("" while none).
class StoreSink {
public:
    StoreSink(Store& store, std::string id) : store_(store), id_(std::move(id)) {}
    void attach(RunHooks& hooks) {
        hooks.on_stats = [this](const StatsRow& row) {
            pending_.push_back(row);
            if (pending_.size() >= 64) flush();
        };
        hooks.on_progress = [this](const RunProgress& p) {
            flush();
            store_.update_progress(id_, p.fraction, p.sim_time, p.step, p.eta_s);
        };
        hooks.on_frame = [this](long k, double t) {
            flush();
            if (!store_.add_frame(id_, k, t) && error_.empty())
                error_ = "cannot store frame: " + store_.last_error();
        };
    }
    void flush() {
        if (pending_.empty()) return;
        if (store_.append_stats(id_, next_row_, pending_)) {
            next_row_ += static_cast<long>(pending_.size());
            pending_.clear();
        } else if (error_.empty()) {
            error_ = "cannot store statistics: " + store_.last_error();
        }
    }
    // The run went back to its checkpoint: what was stored is read again from the start.
    void rewind() {
        pending_.clear();
        next_row_ = 0;
        store_.truncate_outputs(id_, 0, 0);
    }
    const std::string& error() const { return error_; }

private:
    Store& store_;
    std::string id_;
    std::vector<StatsRow> pending_;  // rows not yet in the store
    long next_row_ = 0;
    std::string error_;
};

}  // namespace

JobQueue::JobQueue(Store& store, QueueConfig config) : store_(store), config_(std::move(config)) {
    if (config_.workers < 1) config_.workers = 1;
    if (config_.threads_per_job < 1) config_.threads_per_job = 1;
}

JobQueue::~JobQueue() {
    stop();
}

void JobQueue::start() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!threads_.empty()) return;
    stopping_ = false;
    for (int w = 0; w < config_.workers; ++w) threads_.emplace_back([this] { worker_loop(); });
    if (config_.keep_days > 0 || config_.keep_finished >= 0)
        janitor_ = std::thread([this] { janitor_loop(); });
}

void JobQueue::begin_stop() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
    done_.notify_all();
    janitor_wake_.notify_all();
}

void JobQueue::stop() {
    begin_stop();
    for (std::thread& t : threads_) t.join();
    threads_.clear();
    if (janitor_.joinable()) janitor_.join();
}

CreateOutcome JobQueue::submit(const std::vector<Settings>& runs, long max_queued,
                               std::vector<JobRecord>* created,
                               const std::optional<StudyRecord>& study,
                               const std::vector<int>& study_indices, std::string* why,
                               int priority) {
    std::vector<NewJob> jobs;
    long long bytes = 0;
    for (std::size_t i = 0; i < runs.size(); ++i) {
        Settings s = runs[i];  // threads as asked (0: automatic), capped when run
        const long long estimate = estimate_output_bytes(s);
        bytes += estimate;
        jobs.push_back({settings_to_json(s, -1), PointColumns::of(s.output),
                        i < study_indices.size() ? study_indices[i] : -1, estimate, priority});
    }
    if (config_.storage) {
        const std::string refused = config_.storage->refuse_new(bytes, pending_output());
        if (!refused.empty()) {
            if (why) *why = refused;
            return CreateOutcome::Full;
        }
    }
    const CreateOutcome outcome = store_.create_jobs(jobs, max_queued, created, study);
    if (outcome == CreateOutcome::Full && why) *why = "the disk is full: the job cannot be stored";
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
    if (!is_live(job->status)) return CancelOutcome::AlreadyFinished;
    const auto it = running_.find(id);
    if (it != running_.end()) it->second->store(true);  // stops even if the row cannot be written
    if (!store_.mark_cancelled(id)) {
        if (store_.last_error_was_full()) return CancelOutcome::Full;
        *out = store_.get_job(id);  // it finished in between, or the store failed
        return *out && !is_live((*out)->status) ? CancelOutcome::AlreadyFinished
                                                : CancelOutcome::Error;
    }
    done_.wait_for(lock, std::chrono::seconds(2),
                   [&] { return running_.count(id) == 0 || stopping_; });
    *out = store_.get_job(id);
    return CancelOutcome::Cancelled;
}

bool JobQueue::stop_running_locked(std::unique_lock<std::mutex>& lock, const std::string& id) {
    const auto it = running_.find(id);
    if (it == running_.end()) return true;
    it->second->store(true);
    store_.mark_cancelled(id);  // may fail on a full disk: the flag alone stops the run
    return done_.wait_for(lock, std::chrono::seconds(10), [&] { return running_.count(id) == 0; });
}

bool JobQueue::remove_files(const std::string& id, std::string* error) {
    const std::string dir = job_dir(id);
    if (dir.empty()) return true;
    const long long bytes = folder_bytes(dir);
    std::error_code ec;
    fs::remove_all(dir, ec);
    if (config_.storage) config_.storage->add(-(bytes - (ec ? folder_bytes(dir) : 0)));
    if (ec) {
        *error = "the job's files could not be removed: " + ec.message();
        return false;
    }
    return true;
}

DeleteOutcome JobQueue::remove(const std::string& id, std::string* error) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!store_.get_job(id)) return DeleteOutcome::NotFound;
    if (!stop_running_locked(lock, id)) {
        *error = "the running job did not stop within 10 s";
        return DeleteOutcome::Error;
    }
    // Holding the lock: no worker can claim the job between here and the delete. Files
    // first: on a full disk they give SQLite the room it needs to delete the rows.
    if (!remove_files(id, error)) return DeleteOutcome::Error;
    return rows_deleted(store_.delete_job(id), "the job's record", error);
}

DeleteOutcome JobQueue::rows_deleted(bool ok, const std::string& what, std::string* error) {
    if (ok) return DeleteOutcome::Deleted;
    const bool full = store_.last_error_was_full();
    *error = full ? "the files were removed, but the disk is too full to delete " + what +
                        "; retry once there is room"
                  : "cannot delete " + what + ": " + store_.last_error();
    return full ? DeleteOutcome::Full : DeleteOutcome::Error;
}

DeleteOutcome JobQueue::remove_study(const std::string& id, std::string* error) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!store_.get_study(id)) return DeleteOutcome::NotFound;
    const std::vector<JobRecord> jobs = store_.study_jobs(id);
    for (const JobRecord& j : jobs) {
        if (!stop_running_locked(lock, j.id)) {
            *error = "a running job of the study did not stop within 10 s";
            return DeleteOutcome::Error;
        }
    }
    for (const JobRecord& j : jobs)
        if (!remove_files(j.id, error)) return DeleteOutcome::Error;
    return rows_deleted(store_.delete_study(id), "the study's records", error);
}

long JobQueue::apply_retention() {
    if (config_.keep_days <= 0 && config_.keep_finished < 0) return 0;
    const std::string cutoff =
        config_.keep_days > 0 ? iso8601_ago(config_.keep_days * 86400.0) : "";
    long removed = 0;
    for (const std::string& id : store_.expired_jobs(cutoff, config_.keep_finished)) {
        if (stopping_) break;
        std::string error;
        if (remove(id, &error) == DeleteOutcome::Deleted) ++removed;
    }
    if (removed > 0) store_.delete_empty_studies();
    return removed;
}

void JobQueue::janitor_loop() {
    unsigned long seen = 0;
    for (;;) {
        apply_retention();
        std::unique_lock<std::mutex> lock(mutex_);
        seen = finished_;
        janitor_wake_.wait_for(lock, std::chrono::duration<double>(config_.retention_interval_s),
                               [&] { return stopping_ || finished_ != seen; });
        if (stopping_) return;
    }
}

long long JobQueue::pending_output() {
    const auto jobs = store_.pending_output();
    std::lock_guard<std::mutex> lock(mutex_);
    long long total = 0;
    for (const auto& [id, estimate] : jobs) {
        const auto it = written_.find(id);
        total += std::max(0LL, estimate - (it == written_.end() ? 0LL : it->second));
    }
    return total;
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
            written_.erase(job->id);
            ++finished_;
        }
        done_.notify_all();
        janitor_wake_.notify_all();
    }
}

template <class Write>
bool JobQueue::persist(Write&& write, const std::atomic<bool>* give_up) {
    for (;;) {
        if (write()) return true;
        // Not for want of space, a shutdown, or a DELETE of this job: stop trying.
        if (!store_.last_error_was_full() || stopping_ || (give_up && give_up->load()))
            return false;
        // The disk is full: wait for room (a DELETE, retention) and write again.
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait_for(lock, std::chrono::seconds(1), [&] { return stopping_.load(); });
    }
}

void JobQueue::run_job(const JobRecord& job, const std::shared_ptr<std::atomic<bool>>& cancel) {
    const std::string& id = job.id;
    const std::string dir = job_dir(id);
    ParseResult parsed = parse_job(job.params_json, no_limits());
    if (!parsed.ok()) {
        persist(
            [&] {
                return store_.finish_job(
                    id, JobStatus::Failed, std::nullopt,
                    "stored parameters are invalid: " + describe(parsed.errors));
            },
            cancel.get());
        return;
    }
    Settings settings = parsed.settings;
    if (config_.executor == "slurm") {
        run_job_on_slurm(job, settings, cancel);
        return;
    }
    Storage* storage = config_.storage;
    if (storage) {
        const std::string refused = storage->refuse_new(estimate_output_bytes(settings));
        if (!refused.empty()) {
            persist(
                [&] {
                    return store_.finish_job(id, JobStatus::Failed, std::nullopt,
                                             "not started: " + refused);
                },
                cancel.get());
            return;
        }
    }

    StoreSink sink(store_, id);
    RunHooks hooks;
    sink.attach(hooks);
    hooks.should_stop = [&] { return cancel->load() || stopping_.load(); };
    long long reported = 0;  // bytes of this run already counted in storage
    auto report_written = [&](long long bytes) {
        std::lock_guard<std::mutex> lock(mutex_);
        written_[id] = bytes;
    };
    double last_disk_check = -1;
    hooks.check_limits = [&](const RunUsage& u) -> std::string {
        char buf[200];
        if (config_.max_job_seconds > 0 && u.wall_s > config_.max_job_seconds) {
            std::snprintf(buf, sizeof buf,
                          "stopped: the run passed the server's wall-time limit "
                          "of %g s",
                          config_.max_job_seconds);
            return buf;
        }
        if (config_.max_work_at_run > 0 && u.particle_steps > config_.max_work_at_run) {
            std::snprintf(buf, sizeof buf,
                          "stopped: the run passed the server's work limit of "
                          "%.3g particle-steps (at step %ld)",
                          config_.max_work_at_run, u.steps);
            return buf;
        }
        if (storage) {
            storage->add(u.bytes_written - reported);
            reported = u.bytes_written;
            report_written(reported);
            if (u.wall_s - last_disk_check >= 0.25) {  // statvfs a few times a second
                last_disk_check = u.wall_s;
                return storage->stop_running(u.bytes_written);
            }
        }
        return {};
    };

    // The job's threads: its own value, or the engine's automatic choice, never more than
    // the worker's share of the cores (threads_per_job).
    Limits run_limits = no_limits();
    run_limits.max_threads = config_.threads_per_job;
    // A job whose run a crash or a shutdown interrupted continues from its checkpoint
    // (jobs/checkpoint.hpp); the rows and frames up to it are stored again first.
    const bool resume = can_resume(dir, settings_to_json(settings));
    const RunOutcome outcome = resume ? resume_in_folder(dir, run_limits, hooks)
                                      : run_to_folder(settings, run_limits, dir, hooks);
    sink.flush();
    if (storage) storage->add(folder_bytes(dir) - reported);  // what is really there now
    if (stopping_ && !cancel->load()) {  // shut down, not cancelled: run it again later
        store_.requeue(id);
        return;
    }
    if (!outcome.ok) {
        std::string error = relative(outcome.error, dir);
        if (outcome.bad_input) error += ": " + describe(outcome.errors);
        persist([&] { return store_.finish_job(id, JobStatus::Failed, std::nullopt, error); },
                cancel.get());
    } else if (!outcome.result.stopped.empty()) {
        const std::string result = result_to_json(outcome.result, -1);
        persist(
            [&] {
                return store_.finish_job(id, JobStatus::Failed, result, outcome.result.stopped);
            },
            cancel.get());
    } else if (!sink.error().empty()) {
        const std::string result = result_to_json(outcome.result, -1);
        persist([&] { return store_.finish_job(id, JobStatus::Failed, result, sink.error()); },
                cancel.get());
    } else {
        const std::string result = result_to_json(outcome.result, -1);
        persist(
            [&] {
                return store_.finish_job(
                    id, outcome.result.cancelled ? JobStatus::Cancelled : JobStatus::Succeeded,
                    result, std::nullopt);
            },
            cancel.get());
    }
}

bool JobQueue::slurm_answers(std::string* why) {
    auto cached = [&](bool* fresh) {
        std::lock_guard<std::mutex> lock(slurm_cache_);
        *fresh = slurm_checked_once_ &&
                 std::chrono::steady_clock::now() - slurm_checked_ < std::chrono::seconds(10);
        if (why) *why = slurm_checked_once_ ? slurm_why_ : "not asked yet";
        return slurm_ok_;
    };
    bool fresh = false;
    const bool ok = cached(&fresh);
    if (fresh) return ok;
    // One sinfo at a time: a request that finds another asking gets the last answer.
    std::unique_lock<std::mutex> probe(slurm_probe_, std::try_to_lock);
    if (!probe.owns_lock()) return ok;
    std::string message;
    const bool answers = jobs::slurm_answers(&message);
    {
        std::lock_guard<std::mutex> lock(slurm_cache_);
        slurm_ok_ = answers;
        slurm_why_ = message;
        slurm_checked_ = std::chrono::steady_clock::now();
        slurm_checked_once_ = true;
    }
    if (why) *why = message;
    return answers;
}

// The slurm executor: the job is a Slurm batch job; this worker only follows its folder.
// A shutdown leaves the Slurm job running and the row queued: the next start attaches to
// it (the Slurm job id is in the row), so nothing is submitted twice.
void JobQueue::run_job_on_slurm(const JobRecord& job, const Settings& settings,
                                const std::shared_ptr<std::atomic<bool>>& cancel) {
    const std::string& id = job.id;
    const std::string dir = job_dir(id);
    store_.set_executor(id, "slurm", job.slurm_job_id);
    const long long bytes_before = folder_bytes(dir);  // counted already (a re-attach)
    StoreSink sink(store_, id);
    SlurmHooks hooks;
    sink.attach(hooks.run);
    hooks.run.should_stop = [&] { return cancel->load(); };
    hooks.should_detach = [&] { return stopping_.load(); };
    hooks.on_submitted = [&](const std::string& sid) { store_.set_executor(id, "slurm", sid); };
    hooks.on_rewind = [&] { sink.rewind(); };
    const SlurmOutcome out =
        run_on_slurm(config_.slurm, id, settings, dir, job.slurm_job_id, hooks, job.priority);
    sink.flush();
    // What the run wrote counts against the data folder's quota once it is there (the
    // server's per-run budgets do not apply: Slurm's --time bounds the run).
    if (config_.storage) config_.storage->add(folder_bytes(dir) - bytes_before);
    if (out.detached) {
        store_.requeue(id);
        return;
    }
    if (out.ok) {
        persist(
            [&] {
                return store_.finish_job(
                    id, JobStatus::Succeeded, out.result_json,
                    sink.error().empty() ? std::nullopt : std::optional(sink.error()));
            },
            cancel.get());
    } else if (out.cancelled) {
        persist(
            [&] { return store_.finish_job(id, JobStatus::Cancelled, std::nullopt, std::nullopt); },
            cancel.get());
    } else {
        persist([&] { return store_.finish_job(id, JobStatus::Failed, std::nullopt, out.error); },
                cancel.get());
    }
}

}  // namespace mps::jobs
