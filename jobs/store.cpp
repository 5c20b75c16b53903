// jobs/store.cpp: see store.hpp (jobs layer; the only translation unit that includes
// sqlite3.h).
#include "store.hpp"

#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <random>

namespace mps::jobs {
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
};
static_assert(sizeof kMigrations / sizeof kMigrations[0] == Store::kSchemaVersion);

const char* const kJobColumns =
    "seq, id, status, created_at, started_at, finished_at, progress, sim_time, step, eta_s, "
    "params, result, error, study_id, study_index";

const char* const kStatsColumns =
    "t, step, dt, free_surface_count, front_x, column_height, kinetic_energy, "
    "potential_energy, max_pressure, max_speed, escaped, solver_iterations, solver_residual";

// A prepared statement, finalized on scope exit. bind() numbers from 1 in call order.
class Stmt {
public:
    Stmt(sqlite3* db, const char* sql) : db_(db) {
        if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK) stmt_ = nullptr;
    }
    ~Stmt() { sqlite3_finalize(stmt_); }
    Stmt(const Stmt&) = delete;
    Stmt& operator=(const Stmt&) = delete;
    bool ok() const { return stmt_ != nullptr; }

    Stmt& bind(const std::string& s) {
        sqlite3_bind_text(stmt_, ++n_, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT);
        return *this;
    }
    Stmt& bind(const char* s) { return bind(std::string(s)); }
    Stmt& bind(const std::optional<std::string>& s) {
        if (s) return bind(*s);
        sqlite3_bind_null(stmt_, ++n_);
        return *this;
    }
    Stmt& bind(double x) {  // non-finite values are stored as NULL
        if (std::isfinite(x)) sqlite3_bind_double(stmt_, ++n_, x);
        else sqlite3_bind_null(stmt_, ++n_);
        return *this;
    }
    Stmt& bind(long long x) {
        sqlite3_bind_int64(stmt_, ++n_, x);
        return *this;
    }
    Stmt& bind(long x) { return bind(static_cast<long long>(x)); }
    Stmt& bind(int x) { return bind(static_cast<long long>(x)); }

    // SQLITE_ROW: a row is ready; SQLITE_DONE: finished; anything else: an error.
    int step() { return stmt_ ? sqlite3_step(stmt_) : SQLITE_MISUSE; }
    bool run() { return step() == SQLITE_DONE; }
    void reset() {
        sqlite3_reset(stmt_);
        sqlite3_clear_bindings(stmt_);
        n_ = 0;
    }

    bool is_null(int c) const { return sqlite3_column_type(stmt_, c) == SQLITE_NULL; }
    std::string text(int c) const {
        const unsigned char* p = sqlite3_column_text(stmt_, c);
        return p ? std::string(reinterpret_cast<const char*>(p),
                               static_cast<std::size_t>(sqlite3_column_bytes(stmt_, c)))
                 : std::string();
    }
    std::optional<std::string> opt_text(int c) const {
        if (is_null(c)) return std::nullopt;
        return text(c);
    }
    double real(int c) const {  // NULL reads back as NaN
        return is_null(c) ? std::numeric_limits<double>::quiet_NaN() : sqlite3_column_double(stmt_, c);
    }
    long long integer(int c) const { return sqlite3_column_int64(stmt_, c); }

private:
    sqlite3* db_;
    sqlite3_stmt* stmt_ = nullptr;
    int n_ = 0;
};

JobRecord read_job(const Stmt& s) {
    JobRecord j;
    j.seq = s.integer(0);
    j.id = s.text(1);
    j.status = s.text(2);
    j.created_at = s.text(3);
    j.started_at = s.opt_text(4);
    j.finished_at = s.opt_text(5);
    j.progress = s.real(6);
    j.sim_time = s.real(7);
    j.step = static_cast<long>(s.integer(8));
    if (!s.is_null(9)) j.eta_s = s.real(9);
    j.params_json = s.text(10);
    j.result_json = s.opt_text(11);
    j.error = s.opt_text(12);
    j.study_id = s.opt_text(13);
    j.study_index = static_cast<int>(s.integer(14));
    return j;
}

}  // namespace

// ---- ids and times -------------------------------------------------------------------

std::string new_id() {
    static std::mutex m;
    static std::mt19937_64 rng{std::random_device{}() ^
                               static_cast<std::uint64_t>(
                                   std::chrono::steady_clock::now().time_since_epoch().count())};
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
        std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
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
    const int rc = sqlite3_open_v2(path.c_str(), &db,
                                   SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                                   nullptr);
    if (rc != SQLITE_OK) {
        if (error) *error = "cannot open " + path + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
        sqlite3_close(db);
        return nullptr;
    }
    sqlite3_busy_timeout(db, 5000);
    std::unique_ptr<Store> store(new Store(db));
    if (!store->exec("PRAGMA journal_mode = WAL") || !store->exec("PRAGMA synchronous = NORMAL") ||
        !store->migrate()) {
        if (error) *error = path + ": " + store->error_;
        return nullptr;
    }
    return store;
}

Store::Store(sqlite3* db) : db_(db) {}
Store::~Store() { sqlite3_close(db_); }

void Store::set_error(const std::string& what) { error_ = what + ": " + sqlite3_errmsg(db_); }

std::string Store::last_error() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return error_;
}

bool Store::exec(const char* sql) {
    char* message = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &message) == SQLITE_OK) return true;
    error_ = message ? message : "sqlite error";
    sqlite3_free(message);
    return false;
}

namespace {
// BEGIN IMMEDIATE ... COMMIT; rolled back unless commit() succeeds.
class Transaction {
public:
    explicit Transaction(sqlite3* db) : db_(db) {
        began_ = sqlite3_exec(db_, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) == SQLITE_OK;
    }
    ~Transaction() {
        if (began_ && !done_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    }
    bool began() const { return began_; }
    bool commit() {
        done_ = sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr) == SQLITE_OK;
        return done_;
    }

private:
    sqlite3* db_;
    bool began_ = false, done_ = false;
};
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

std::vector<JobRecord> Store::query_jobs(const std::string& where,
                                         const std::vector<std::string>& args, int limit) {
    const std::string sql = std::string("SELECT ") + kJobColumns + " FROM jobs " + where +
                            (limit > 0 ? " LIMIT " + std::to_string(limit) : "");
    Stmt q(db_, sql.c_str());
    for (const std::string& a : args) q.bind(a);
    std::vector<JobRecord> out;
    int rc;
    while ((rc = q.step()) == SQLITE_ROW) out.push_back(read_job(q));
    if (rc != SQLITE_DONE) set_error("query jobs");
    return out;
}

CreateOutcome Store::create_jobs(const std::vector<NewJob>& jobs, long max_queued,
                                 std::vector<JobRecord>* out,
                                 const std::optional<StudyRecord>& study) {
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), CreateOutcome::Error;
    Stmt count(db_, "SELECT count(*) FROM jobs WHERE status = 'queued'");
    if (count.step() != SQLITE_ROW) return set_error("count"), CreateOutcome::Error;
    if (count.integer(0) + static_cast<long long>(jobs.size()) > max_queued)
        return CreateOutcome::QueueFull;
    if (study) {
        Stmt s(db_, "INSERT INTO studies (id, created_at, base, vary) VALUES (?, ?, ?, ?)");
        if (!s.bind(study->id).bind(study->created_at).bind(study->base_json).bind(study->vary_json).run())
            return set_error("insert study"), CreateOutcome::Error;
    }
    Stmt ins(db_, "INSERT INTO jobs (id, status, created_at, params, study_id, study_index) "
                  "VALUES (?, 'queued', ?, ?, ?, ?)");
    Stmt gauge(db_, "INSERT INTO gauges (job_id, k, x) VALUES (?, ?, ?)");
    std::vector<std::string> ids;
    const std::string now = now_iso8601();
    for (const NewJob& job : jobs) {
        const std::string id = new_id();
        ins.reset();
        ins.bind(id).bind(now).bind(job.params_json)
            .bind(study ? std::optional<std::string>(study->id) : std::nullopt)
            .bind(job.study_index);
        if (!ins.run()) return set_error("insert job"), CreateOutcome::Error;
        for (std::size_t k = 0; k < job.gauges.size(); ++k) {
            gauge.reset();
            if (!gauge.bind(id).bind(static_cast<long>(k)).bind(job.gauges[k]).run())
                return set_error("insert gauge"), CreateOutcome::Error;
        }
        ids.push_back(id);
    }
    if (!tx.commit()) return set_error("commit"), CreateOutcome::Error;
    if (out) {
        out->clear();
        for (const std::string& id : ids) {
            auto found = query_jobs("WHERE id = ?", {id}, 1);
            if (!found.empty()) out->push_back(found.front());
        }
    }
    return CreateOutcome::Created;
}

std::optional<JobRecord> Store::get_job(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto found = query_jobs("WHERE id = ?", {id}, 1);
    if (found.empty()) return std::nullopt;
    return found.front();
}

JobPage Store::list_jobs(const std::string& status, int limit, long long cursor) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::string where = "WHERE 1";
    std::vector<std::string> args;
    if (!status.empty()) {
        where += " AND status = ?";
        args.push_back(status);
    }
    if (cursor > 0) where += " AND seq < " + std::to_string(cursor);
    JobPage page;
    page.jobs = query_jobs(where + " ORDER BY seq DESC", args, limit + 1);
    if (static_cast<int>(page.jobs.size()) > limit) {
        page.jobs.resize(limit);
        page.next = std::to_string(page.jobs.back().seq);
    }
    return page;
}

long Store::count_status(const std::string& status) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt q(db_, "SELECT count(*) FROM jobs WHERE status = ?");
    q.bind(status);
    return q.step() == SQLITE_ROW ? static_cast<long>(q.integer(0)) : 0;
}

std::optional<JobRecord> Store::claim_next() {
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), std::nullopt;
    Stmt q(db_, "SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1");
    if (q.step() != SQLITE_ROW) return std::nullopt;
    const std::string id = q.text(0);
    Stmt up(db_, "UPDATE jobs SET status = 'running', started_at = ?, finished_at = NULL, "
                 "progress = 0, sim_time = 0, step = 0, eta_s = NULL, result = NULL, "
                 "error = NULL WHERE id = ?");
    if (!up.bind(now_iso8601()).bind(id).run()) return set_error("claim"), std::nullopt;
    for (const char* sql : {"DELETE FROM surface_stats WHERE job_id = ?",
                            "DELETE FROM gauge_stats WHERE job_id = ?",
                            "DELETE FROM frames WHERE job_id = ?"}) {
        Stmt del(db_, sql);
        if (!del.bind(id).run()) return set_error("claim"), std::nullopt;
    }
    if (!tx.commit()) return set_error("commit"), std::nullopt;
    auto found = query_jobs("WHERE id = ?", {id}, 1);
    if (found.empty()) return std::nullopt;
    return found.front();
}

bool Store::update_progress(const std::string& id, double progress, double sim_time, long step,
                            double eta_s) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_, "UPDATE jobs SET progress = ?, sim_time = ?, step = ?, eta_s = ? WHERE id = ?");
    if (!up.bind(progress).bind(sim_time).bind(step).bind(eta_s).bind(id).run())
        return set_error("progress"), false;
    return true;
}

bool Store::append_stats(const std::string& id, long first_row, const std::vector<StatsRow>& rows) {
    if (rows.empty()) return true;
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), false;
    Stmt ins(db_, (std::string("INSERT OR REPLACE INTO surface_stats (job_id, row, ") + kStatsColumns +
                   ") VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)").c_str());
    Stmt eta(db_, "INSERT OR REPLACE INTO gauge_stats (job_id, row, k, eta) VALUES (?, ?, ?, ?)");
    long n = first_row;
    for (const StatsRow& r : rows) {
        ins.reset();
        ins.bind(id).bind(n).bind(r.t).bind(r.step).bind(r.dt).bind(r.free_surface_count)
            .bind(r.front_x).bind(r.column_height).bind(r.kinetic_energy).bind(r.potential_energy)
            .bind(r.max_pressure).bind(r.max_speed).bind(r.escaped).bind(r.solver_iterations)
            .bind(r.solver_residual);
        if (!ins.run()) return set_error("insert stats"), false;
        for (std::size_t k = 0; k < r.gauges.size(); ++k) {
            eta.reset();
            if (!eta.bind(id).bind(n).bind(static_cast<long>(k)).bind(r.gauges[k]).run())
                return set_error("insert gauge stats"), false;
        }
        ++n;
    }
    if (!tx.commit()) return set_error("commit"), false;
    return true;
}

bool Store::add_frame(const std::string& id, long k, double t) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt ins(db_, "INSERT OR REPLACE INTO frames (job_id, k, t) VALUES (?, ?, ?)");
    if (!ins.bind(id).bind(k).bind(t).run()) return set_error("insert frame"), false;
    return true;
}

bool Store::finish_job(const std::string& id, const std::string& status,
                       const std::optional<std::string>& result_json,
                       const std::optional<std::string>& error) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_, "UPDATE jobs SET "
                 "status = CASE WHEN status = 'cancelled' THEN 'cancelled' ELSE ? END, "
                 "result = ?, error = coalesce(error, ?), eta_s = 0, "
                 "finished_at = coalesce(finished_at, ?) "
                 "WHERE id = ? AND status IN ('running', 'cancelled')");
    if (!up.bind(status).bind(result_json).bind(error).bind(now_iso8601()).bind(id).run())
        return set_error("finish"), false;
    return true;
}

bool Store::mark_cancelled(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_, "UPDATE jobs SET status = 'cancelled', finished_at = ?, eta_s = NULL "
                 "WHERE id = ? AND status IN ('queued', 'running')");
    if (!up.bind(now_iso8601()).bind(id).run()) return set_error("cancel"), false;
    return sqlite3_changes(db_) == 1;
}

bool Store::requeue(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_, "UPDATE jobs SET status = 'queued', started_at = NULL, progress = 0, "
                 "sim_time = 0, step = 0, eta_s = NULL WHERE id = ? AND status = 'running'");
    if (!up.bind(id).run()) return set_error("requeue"), false;
    return true;
}

long Store::recover_interrupted() {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt up(db_, "UPDATE jobs SET status = 'failed', error = 'interrupted', eta_s = NULL, "
                 "finished_at = ? WHERE status = 'running'");
    if (!up.bind(now_iso8601()).run()) return set_error("recover"), 0;
    return sqlite3_changes(db_);
}

bool Store::delete_job(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_);
    if (!tx.began()) return set_error("begin"), false;
    for (const char* sql : {"DELETE FROM surface_stats WHERE job_id = ?",
                            "DELETE FROM gauge_stats WHERE job_id = ?",
                            "DELETE FROM gauges WHERE job_id = ?",
                            "DELETE FROM frames WHERE job_id = ?",
                            "DELETE FROM jobs WHERE id = ?"}) {
        Stmt del(db_, sql);
        if (!del.bind(id).run()) return set_error("delete"), false;
    }
    if (!tx.commit()) return set_error("commit"), false;
    return true;
}

StatsTable Store::stats(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    StatsTable table;
    Stmt g(db_, "SELECT x FROM gauges WHERE job_id = ? ORDER BY k");
    g.bind(id);
    while (g.step() == SQLITE_ROW) table.gauges.push_back(g.real(0));
    // A read transaction, so that rows and gauge values come from the same commit.
    exec("BEGIN");
    Stmt q(db_, (std::string("SELECT row, ") + kStatsColumns +
                 " FROM surface_stats WHERE job_id = ? ORDER BY row").c_str());
    q.bind(id);
    std::vector<long> row_numbers;
    while (q.step() == SQLITE_ROW) {
        StatsRow r;
        row_numbers.push_back(static_cast<long>(q.integer(0)));
        r.t = q.real(1);
        r.step = static_cast<long>(q.integer(2));
        r.dt = q.real(3);
        r.free_surface_count = static_cast<long>(q.integer(4));
        r.front_x = q.real(5);
        r.column_height = q.real(6);
        r.kinetic_energy = q.real(7);
        r.potential_energy = q.real(8);
        r.max_pressure = q.real(9);
        r.max_speed = q.real(10);
        r.escaped = static_cast<long>(q.integer(11));
        r.solver_iterations = static_cast<int>(q.integer(12));
        r.solver_residual = q.real(13);
        r.gauges.assign(table.gauges.size(), std::numeric_limits<double>::quiet_NaN());
        table.rows.push_back(std::move(r));
    }
    if (!table.gauges.empty() && !table.rows.empty()) {
        Stmt e(db_, "SELECT row, k, eta FROM gauge_stats WHERE job_id = ? ORDER BY row, k");
        e.bind(id);
        std::size_t i = 0;  // rows are numbered 0, 1, ... but do not assume it
        while (e.step() == SQLITE_ROW) {
            const long row = static_cast<long>(e.integer(0));
            const auto k = static_cast<std::size_t>(e.integer(1));
            while (i < row_numbers.size() && row_numbers[i] < row) ++i;
            if (i < row_numbers.size() && row_numbers[i] == row && k < table.gauges.size())
                table.rows[i].gauges[k] = e.real(2);
        }
    }
    exec("COMMIT");
    return table;
}

std::vector<double> Store::frame_times(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt q(db_, "SELECT k, t FROM frames WHERE job_id = ? ORDER BY k");
    q.bind(id);
    std::vector<double> times;
    // Frames are written in order; stop at a gap so that count means 0..count-1 exist.
    while (q.step() == SQLITE_ROW && q.integer(0) == static_cast<long long>(times.size()))
        times.push_back(q.real(1));
    return times;
}

// ---- studies -------------------------------------------------------------------------

std::optional<StudyRecord> Store::get_study(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Stmt q(db_, "SELECT id, created_at, base, vary FROM studies WHERE id = ?");
    q.bind(id);
    if (q.step() != SQLITE_ROW) return std::nullopt;
    return StudyRecord{q.text(0), q.text(1), q.text(2), q.text(3)};
}

std::vector<StudySummary> Store::list_studies(int limit) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<StudySummary> out;
    Stmt q(db_, "SELECT id, created_at, base, vary FROM studies ORDER BY rowid DESC LIMIT ?");
    q.bind(limit);
    while (q.step() == SQLITE_ROW)
        out.push_back({StudyRecord{q.text(0), q.text(1), q.text(2), q.text(3)}, {}});
    Stmt c(db_, "SELECT status, count(*) FROM jobs WHERE study_id = ? GROUP BY status");
    for (StudySummary& s : out) {
        c.reset();
        c.bind(s.study.id);
        while (c.step() == SQLITE_ROW)
            s.status_counts.emplace_back(c.text(0), static_cast<int>(c.integer(1)));
    }
    return out;
}

std::vector<JobRecord> Store::study_jobs(const std::string& study_id) {
    std::lock_guard<std::mutex> lock(mutex_);
    return query_jobs("WHERE study_id = ? ORDER BY study_index", {study_id}, 0);
}

}  // namespace mps::jobs
