// jobs/store.cpp: see store.hpp (jobs layer): opening and migrating the database, the
// jobs' lifecycle and every write. The reads of statistics and studies are in
// store_reads.cpp; what the two share (and sqlite3.h) is in store_sql.hpp.
#include "jobs/store.hpp"

#include "jobs/store_sql.hpp"

#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <random>

namespace mps::jobs {
using namespace sql;
namespace {

// The schema, one migration a version: migration k takes the database from version k-1
// to k. Never edit a released migration; append a new one.
const char* const kMigrations[] = {
    // 1: jobs and their statistics and frames.
    R"sql(
    CREATE TABLE jobs (
        seq INTEGER PRIMARY KEY AUTOINCREMENT,
        id TEXT NOT NULL UNIQUE,
        status TEXT NOT NULL
            CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
        created_at TEXT NOT NULL,
        started_at TEXT,
        finished_at TEXT,
        progress REAL NOT NULL DEFAULT 0,
        sim_time REAL NOT NULL DEFAULT 0,
        step INTEGER NOT NULL DEFAULT 0,
        eta_s REAL,
        params TEXT NOT NULL,
        result TEXT,
        error TEXT);
    CREATE INDEX jobs_by_status ON jobs (status, seq);
    CREATE TABLE surface_stats (
        job_id TEXT NOT NULL,
        row INTEGER NOT NULL,
        t REAL, step INTEGER, dt REAL, free_surface_count INTEGER, front_x REAL,
        column_height REAL, kinetic_energy REAL, potential_energy REAL, max_pressure REAL,
        max_speed REAL, escaped INTEGER, solver_iterations INTEGER, solver_residual REAL,
        PRIMARY KEY (job_id, row)) WITHOUT ROWID;
    CREATE TABLE gauges (
        job_id TEXT NOT NULL, k INTEGER NOT NULL, x REAL NOT NULL,
        PRIMARY KEY (job_id, k)) WITHOUT ROWID;
    CREATE TABLE gauge_stats (
        job_id TEXT NOT NULL, row INTEGER NOT NULL, k INTEGER NOT NULL, eta REAL,
        PRIMARY KEY (job_id, row, k)) WITHOUT ROWID;
    CREATE TABLE frames (
        job_id TEXT NOT NULL, k INTEGER NOT NULL, t REAL NOT NULL,
        PRIMARY KEY (job_id, k)) WITHOUT ROWID;
    )sql",
    // 2: studies (parameter sweeps) and the jobs they own.
    R"sql(
    CREATE TABLE studies (
        id TEXT PRIMARY KEY, created_at TEXT NOT NULL, base TEXT NOT NULL, vary TEXT NOT NULL);
    ALTER TABLE jobs ADD COLUMN study_id TEXT;
    ALTER TABLE jobs ADD COLUMN study_index INTEGER NOT NULL DEFAULT -1;
    CREATE INDEX jobs_by_study ON jobs (study_id, study_index);
    )sql",
    // 3: each job's estimated output, so that the disk quota counts queued jobs.
    R"sql(
    ALTER TABLE jobs ADD COLUMN output_bytes INTEGER NOT NULL DEFAULT 0;
    )sql",
    // 4: pressure probes: a point column with a z is a probe (p@X:Z), without one a gauge.
    R"sql(
    ALTER TABLE gauges ADD COLUMN z REAL;
    )sql",
    // 5: the executor that runs a job (docs/cluster.md) and, for slurm, its Slurm job id.
    R"sql(
    ALTER TABLE jobs ADD COLUMN executor TEXT NOT NULL DEFAULT 'local';
    ALTER TABLE jobs ADD COLUMN slurm_job_id TEXT;
    )sql",
    // 6: a job's priority (higher runs first).
    R"sql(
    ALTER TABLE jobs ADD COLUMN priority INTEGER NOT NULL DEFAULT 0;
    )sql",
};
static_assert(sizeof kMigrations / sizeof kMigrations[0] == Store::kSchemaVersion);

}  // namespace

// ---- ids and times -------------------------------------------------------------------

std::string new_id() {
    static std::mutex m;
    static std::mt19937_64 rng{
        std::random_device{}() ^
        static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count())};
    std::uint64_t x;
    {
        std::lock_guard<std::mutex> lock(m);
        x = rng();
    }
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(x));
    return buf;
}

std::string now_iso8601() {
    const auto now = std::chrono::system_clock::now();
    const std::time_t secs = std::chrono::system_clock::to_time_t(now);
    const long ms = static_cast<long>(
        std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() %
        1000);
    std::tm tm{};
    gmtime_r(&secs, &tm);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03ldZ", tm.tm_year + 1900,
                  tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
    return buf;
}

bool valid_id(const std::string& id) {
    if (id.empty() || id.size() > 64) return false;
    for (char c : id)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
    return true;
}

// ---- opening and migrating -----------------------------------------------------------

std::unique_ptr<Store> Store::open(const std::string& path, std::string* error) {
    sqlite3* db = nullptr;
    const int rc =
        sqlite3_open_v2(path.c_str(), &db,
                        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
    if (rc != SQLITE_OK) {
        if (error)
            *error = std::string("cannot open the database: ") +
                     (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
        sqlite3_close(db);
        return nullptr;
    }
    sqlite3_busy_timeout(db, 5000);
    std::unique_ptr<Store> store(new Store(db));
    if (!store->exec("PRAGMA journal_mode = WAL") || !store->exec("PRAGMA synchronous = NORMAL") ||
        !store->migrate()) {
        if (error) *error = "the database: " + store->error_;
        return nullptr;
    }
    if (!store->open_readers(path, 6)) {
        if (error) *error = "the database: " + store->error_;
        return nullptr;
    }
    return store;
}

bool Store::open_readers(const std::string& path, int n) {
    for (int i = 0; i < n; ++i) {
        sqlite3* r = nullptr;
        if (sqlite3_open_v2(path.c_str(), &r, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX,
                            nullptr) != SQLITE_OK) {
            error_ = std::string("cannot open a read connection: ") + (r ? sqlite3_errmsg(r) : "?");
            sqlite3_close(r);
            return false;
        }
        sqlite3_busy_timeout(r, 5000);
        readers_.push_back(r);
        idle_readers_.push_back(r);
    }
    return true;
}

Store::Store(sqlite3* db) : db_(db) {}
Store::~Store() {
    for (sqlite3* r : readers_) sqlite3_close(r);
    sqlite3_close(db_);
}

void Store::set_error(const std::string& what) {
    error_ = what + ": " + sqlite3_errmsg(db_);
    error_full_ = (sqlite3_errcode(db_) & 0xff) == SQLITE_FULL;
    if (error_full_) writes_failing_ = true;
}

void Store::set_read_error(sqlite3* db, const std::string& what) {
    std::lock_guard<std::mutex> lock(mutex_);
    error_ = what + ": " + sqlite3_errmsg(db);
    error_full_ = false;
}

void Store::wrote() {
    writes_failing_ = false;
}

std::string Store::last_error() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return error_;
}

bool Store::last_error_was_full() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return error_full_;
}

bool Store::writes_failing() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return writes_failing_;
}

bool Store::exec(const char* sql) {
    char* message = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &message) == SQLITE_OK) return true;
    error_ = message ? message : "sqlite error";
    error_full_ = (sqlite3_errcode(db_) & 0xff) == SQLITE_FULL;
    sqlite3_free(message);
    return false;
}

namespace {
// BEGIN IMMEDIATE ... COMMIT; rolled back unless commit() succeeds.
}  // namespace

bool Store::migrate() {
    if (!exec("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")) return false;
    for (;;) {
        Transaction tx(db_);
        if (!tx.began()) return set_error("begin"), false;
        Stmt q(db_, "SELECT coalesce(max(version), 0) FROM schema_version");
        if (q.step() != SQLITE_ROW) return set_error("schema_version"), false;
        const int version = static_cast<int>(q.integer(0));
        if (version > kSchemaVersion) {
            error_ = "database schema version " + std::to_string(version) +
                     " is newer than this program's (" + std::to_string(kSchemaVersion) + ")";
            return false;
        }
        if (version == kSchemaVersion) return true;
        if (!exec(kMigrations[version])) return false;
        Stmt ins(db_, "INSERT INTO schema_version (version) VALUES (?)");
        if (!ins.bind(version + 1).run() || !tx.commit())
            return set_error("migration " + std::to_string(version + 1)), false;
    }
}

int Store::schema_version() {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt q(db_, "SELECT coalesce(max(version), 0) FROM schema_version");
    return q.step() == SQLITE_ROW ? static_cast<int>(q.integer(0)) : 0;
}

std::string Store::integrity_check() {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt q(db_, "PRAGMA integrity_check");
    return q.step() == SQLITE_ROW ? q.text(0) : std::string("cannot run integrity_check");
}

// ---- jobs ----------------------------------------------------------------------------

std::vector<JobRecord> Store::query_jobs(sqlite3* db, const std::string& where,
                                         const std::vector<std::string>& args, int limit,
                                         bool* ok) {
    const std::string sql = std::string("SELECT ") + kJobColumns + " FROM jobs " + where +
                            (limit > 0 ? " LIMIT " + std::to_string(limit) : "");
    Stmt q(db, sql.c_str());
    for (const std::string& a : args) q.bind(a);
    std::vector<JobRecord> out;
    int rc;
    while ((rc = q.step()) == SQLITE_ROW) out.push_back(read_job(q));
    if (ok) *ok = rc == SQLITE_DONE;
    return out;
}

CreateOutcome Store::create_jobs(const std::vector<NewJob>& jobs, long max_queued,
                                 std::vector<JobRecord>* out,
                                 const std::optional<StudyRecord>& study) {
    std::lock_guard<std::mutex> lock(mutex_);
    const CreateOutcome outcome = insert_jobs(jobs, max_queued, out, study);
    return outcome == CreateOutcome::Error && error_full_ ? CreateOutcome::Full : outcome;
}

CreateOutcome Store::insert_jobs(const std::vector<NewJob>& jobs, long max_queued,
                                 std::vector<JobRecord>* out,
                                 const std::optional<StudyRecord>& study) {
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), CreateOutcome::Error;
    Stmt count(db_, "SELECT count(*) FROM jobs WHERE status = ?");
    if (count.bind(to_string(JobStatus::Queued)).step() != SQLITE_ROW)
        return set_error("count"), CreateOutcome::Error;
    if (count.integer(0) + static_cast<long long>(jobs.size()) > max_queued)
        return CreateOutcome::QueueFull;
    if (study) {
        Stmt s(db_, "INSERT INTO studies (id, created_at, base, vary) VALUES (?, ?, ?, ?)");
        if (!s.bind(study->id)
                 .bind(study->created_at)
                 .bind(study->base_json)
                 .bind(study->vary_json)
                 .run())
            return set_error("insert study"), CreateOutcome::Error;
    }
    Stmt ins(db_,
             "INSERT INTO jobs (id, status, created_at, params, study_id, study_index, "
             "output_bytes, priority) VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
    Stmt gauge(db_, "INSERT INTO gauges (job_id, k, x, z) VALUES (?, ?, ?, ?)");
    std::vector<std::string> ids;
    const std::string now = now_iso8601();
    for (const NewJob& job : jobs) {
        const std::string id = new_id();
        ins.reset();
        ins.bind(id)
            .bind(to_string(JobStatus::Queued))
            .bind(now)
            .bind(job.params_json)
            .bind(study ? std::optional<std::string>(study->id) : std::nullopt)
            .bind(job.study_index)
            .bind(job.output_bytes)
            .bind(job.priority);
        if (!ins.run()) return set_error("insert job"), CreateOutcome::Error;
        const PointColumns& pc = job.points;
        for (std::size_t k = 0; k < pc.size(); ++k) {
            const bool gauge_k = k < pc.gauges.size();
            const Point2 q = gauge_k ? Point2{pc.gauges[k], 0} : pc.probes[k - pc.gauges.size()];
            gauge.reset();
            gauge.bind(id).bind(static_cast<long>(k)).bind(q.x);
            gauge.bind(gauge_k ? std::numeric_limits<double>::quiet_NaN() : q.z);  // NULL: gauge
            if (!gauge.run()) return set_error("insert gauge"), CreateOutcome::Error;
        }
        ids.push_back(id);
    }
    if (!tx.commit()) return set_error("commit"), CreateOutcome::Error;
    wrote();
    if (out) {
        out->clear();
        for (const std::string& id : ids) {
            auto found = query_jobs(db_, "WHERE id = ?", {id}, 1, nullptr);
            if (!found.empty()) out->push_back(found.front());
        }
    }
    return CreateOutcome::Created;
}

std::optional<JobRecord> Store::get_job(const std::string& id) {
    Reader r(*this);
    bool ok = false;
    auto found = query_jobs(r.db(), "WHERE id = ?", {id}, 1, &ok);
    if (!ok) set_read_error(r.db(), "get job");
    if (found.empty()) return std::nullopt;
    return found.front();
}

JobPage Store::list_jobs(std::optional<JobStatus> status, int limit, long long cursor,
                         const std::optional<std::string>& executor) {
    Reader r(*this);
    std::string where = "WHERE 1";
    std::vector<std::string> args;
    if (status) {
        where += " AND status = ?";
        args.push_back(to_string(*status));
    }
    if (executor) {
        where += " AND executor = ?";
        args.push_back(*executor);
    }
    if (cursor > 0) where += " AND seq < " + std::to_string(cursor);
    JobPage page;
    page.jobs = query_jobs(r.db(), where + " ORDER BY seq DESC", args, limit + 1, nullptr);
    if (static_cast<int>(page.jobs.size()) > limit) {
        page.jobs.resize(limit);
        page.next = std::to_string(page.jobs.back().seq);
    }
    return page;
}

std::vector<std::pair<std::string, long long>> Store::pending_output() {
    Reader r(*this);
    Stmt q(r.db(), "SELECT id, output_bytes FROM jobs WHERE status IN (?, ?)");
    q.bind(to_string(JobStatus::Queued)).bind(to_string(JobStatus::Running));
    std::vector<std::pair<std::string, long long>> out;
    while (q.step() == SQLITE_ROW) out.emplace_back(q.text(0), q.integer(1));
    return out;
}

long Store::count_status(JobStatus status) {
    Reader r(*this);
    Stmt q(r.db(), "SELECT count(*) FROM jobs WHERE status = ?");
    q.bind(to_string(status));
    return q.step() == SQLITE_ROW ? static_cast<long>(q.integer(0)) : 0;
}

std::optional<JobRecord> Store::claim_next() {
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), std::nullopt;
    Stmt q(db_, "SELECT id FROM jobs WHERE status = ? ORDER BY priority DESC, seq LIMIT 1");
    if (q.bind(to_string(JobStatus::Queued)).step() != SQLITE_ROW) return std::nullopt;
    const std::string id = q.text(0);
    Stmt up(db_,
            "UPDATE jobs SET status = ?, started_at = ?, finished_at = NULL, "
            "progress = 0, sim_time = 0, step = 0, eta_s = NULL, result = NULL, "
            "error = NULL WHERE id = ?");
    if (!up.bind(to_string(JobStatus::Running)).bind(now_iso8601()).bind(id).run())
        return set_error("claim"), std::nullopt;
    for (const char* sql :
         {"DELETE FROM surface_stats WHERE job_id = ?", "DELETE FROM gauge_stats WHERE job_id = ?",
          "DELETE FROM frames WHERE job_id = ?"}) {
        Stmt del(db_, sql);
        if (!del.bind(id).run()) return set_error("claim"), std::nullopt;
    }
    if (!tx.commit()) return set_error("commit"), std::nullopt;
    wrote();
    auto found = query_jobs(db_, "WHERE id = ?", {id}, 1, nullptr);
    if (found.empty()) return std::nullopt;
    return found.front();
}

bool Store::update_progress(const std::string& id, double progress, double sim_time, long step,
                            double eta_s) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_, "UPDATE jobs SET progress = ?, sim_time = ?, step = ?, eta_s = ? WHERE id = ?");
    if (!up.bind(progress).bind(sim_time).bind(step).bind(eta_s).bind(id).run())
        return set_error("progress"), false;
    wrote();
    return true;
}

bool Store::append_stats(const std::string& id, long first_row, const std::vector<StatsRow>& rows) {
    if (rows.empty()) return true;
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), false;
    std::string marks = "?, ?";
    for (std::size_t c = 0; c < stats_columns().size(); ++c) marks += ", ?";
    Stmt ins(db_, ("INSERT OR REPLACE INTO surface_stats (job_id, row, " + stats_sql_columns() +
                   ") VALUES (" + marks + ")")
                      .c_str());
    Stmt eta(db_, "INSERT OR REPLACE INTO gauge_stats (job_id, row, k, eta) VALUES (?, ?, ?, ?)");
    long n = first_row;
    for (const StatsRow& r : rows) {
        ins.reset();
        ins.bind(id).bind(n);
        for (const StatsColumn& col : stats_columns()) {
            if (col.count)
                ins.bind(static_cast<long long>(col.get(r)));
            else
                ins.bind(col.get(r));
        }
        if (!ins.run()) return set_error("insert stats"), false;
        for (std::size_t k = 0; k < r.gauges.size() + r.probes.size(); ++k) {
            eta.reset();
            if (!eta.bind(id).bind(n).bind(static_cast<long>(k)).bind(point_value(r, k)).run())
                return set_error("insert gauge stats"), false;
        }
        ++n;
    }
    if (!tx.commit()) return set_error("commit"), false;
    wrote();
    return true;
}

bool Store::add_frame(const std::string& id, long k, double t) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt ins(db_, "INSERT OR REPLACE INTO frames (job_id, k, t) VALUES (?, ?, ?)");
    if (!ins.bind(id).bind(k).bind(t).run()) return set_error("insert frame"), false;
    wrote();
    return true;
}

bool Store::finish_job(const std::string& id, JobStatus status,
                       const std::optional<std::string>& result_json,
                       const std::optional<std::string>& error) {
    std::lock_guard<std::mutex> lock(mutex_);
    // ?1 cancelled, ?2 running, ?3 the new status.
    Stmt up(db_,
            "UPDATE jobs SET "
            "status = CASE WHEN status = ?1 THEN ?1 ELSE ?3 END, "
            "result = ?4, error = coalesce(error, ?5), eta_s = 0, "
            "finished_at = coalesce(finished_at, ?6) "
            "WHERE id = ?7 AND status IN (?2, ?1)");
    if (!up.bind(to_string(JobStatus::Cancelled))
             .bind(to_string(JobStatus::Running))
             .bind(to_string(status))
             .bind(result_json)
             .bind(error)
             .bind(now_iso8601())
             .bind(id)
             .run())
        return set_error("finish"), false;
    wrote();
    return true;
}

bool Store::mark_cancelled(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_,
            "UPDATE jobs SET status = ?, finished_at = ?, eta_s = NULL "
            "WHERE id = ? AND status IN (?, ?)");
    if (!up.bind(to_string(JobStatus::Cancelled))
             .bind(now_iso8601())
             .bind(id)
             .bind(to_string(JobStatus::Queued))
             .bind(to_string(JobStatus::Running))
             .run())
        return set_error("cancel"), false;
    wrote();
    if (sqlite3_changes(db_) != 1) {
        error_ = "the job is no longer queued or running";
        error_full_ = false;
        return false;
    }
    return true;
}

bool Store::requeue(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_,
            "UPDATE jobs SET status = ?, started_at = NULL, progress = 0, "
            "sim_time = 0, step = 0, eta_s = NULL WHERE id = ? AND status = ?");
    if (!up.bind(to_string(JobStatus::Queued)).bind(id).bind(to_string(JobStatus::Running)).run())
        return set_error("requeue"), false;
    wrote();
    return true;
}

bool Store::set_executor(const std::string& id, const std::string& executor,
                         const std::optional<std::string>& slurm_job_id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_, "UPDATE jobs SET executor = ?, slurm_job_id = ? WHERE id = ?");
    if (!up.bind(executor).bind(slurm_job_id).bind(id).run()) return set_error("executor"), false;
    wrote();
    return true;
}

bool Store::truncate_outputs(const std::string& id, long first_row, long first_frame) {
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), false;
    for (const char* sql : {"DELETE FROM surface_stats WHERE job_id = ? AND row >= ?",
                            "DELETE FROM gauge_stats WHERE job_id = ? AND row >= ?",
                            "DELETE FROM frames WHERE job_id = ? AND k >= ?"}) {
        Stmt del(db_, sql);
        const long from =
            std::string(sql).find("frames") != std::string::npos ? first_frame : first_row;
        if (!del.bind(id).bind(static_cast<long long>(from)).run())
            return set_error("truncate"), false;
    }
    if (!tx.commit()) return set_error("commit"), false;
    wrote();
    return true;
}

long Store::recover_interrupted(const std::function<bool(const std::string&)>& resumable,
                                long* resumed) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (resumed) *resumed = 0;
    if (resumable) {
        std::vector<std::string> ids;
        {
            Stmt q(db_, "SELECT id FROM jobs WHERE status = ? ORDER BY seq");
            q.bind(to_string(JobStatus::Running));
            while (q.step() == SQLITE_ROW) ids.push_back(q.text(0));
        }
        for (const std::string& id : ids) {
            if (!resumable(id)) continue;
            Stmt up(db_, "UPDATE jobs SET status = ?, eta_s = NULL WHERE id = ? AND status = ?");
            if (!up.bind(to_string(JobStatus::Queued))
                     .bind(id)
                     .bind(to_string(JobStatus::Running))
                     .run())
                return set_error("recover"), 0;
            if (resumed) ++*resumed;
        }
    }
    Stmt up(db_,
            "UPDATE jobs SET status = ?, error = 'interrupted', eta_s = NULL, "
            "finished_at = ? WHERE status = ?");
    if (!up.bind(to_string(JobStatus::Failed))
             .bind(now_iso8601())
             .bind(to_string(JobStatus::Running))
             .run())
        return set_error("recover"), 0;
    wrote();
    return sqlite3_changes(db_);
}

bool Store::delete_job_rows(const std::string& id) {
    for (const char* sql :
         {"DELETE FROM surface_stats WHERE job_id = ?", "DELETE FROM gauge_stats WHERE job_id = ?",
          "DELETE FROM gauges WHERE job_id = ?", "DELETE FROM frames WHERE job_id = ?",
          "DELETE FROM jobs WHERE id = ?"}) {
        Stmt del(db_, sql);
        if (!del.bind(id).run()) return set_error("delete"), false;
    }
    return true;
}

bool Store::delete_job(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), false;
    if (!delete_job_rows(id)) return false;
    if (!tx.commit()) return set_error("commit"), false;
    wrote();
    return true;
}

}  // namespace mps::jobs
