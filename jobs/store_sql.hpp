// jobs/store_sql.hpp: what the store's translation units share (jobs layer; internal to
// store.cpp and store_reads.cpp, the only files that include sqlite3.h): a prepared
// statement, transactions, the read pool's lease, and the row readers.
#pragma once

#include <sqlite3.h>

#include <cmath>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <optional>
#include <string>

#include "jobs/store.hpp"

namespace mps::jobs::sql {

const char* const kJobColumns =
    "seq, id, status, created_at, started_at, finished_at, progress, sim_time, step, eta_s, "
    "params, result, error, study_id, study_index, executor, slurm_job_id, priority";

// "t, step, dt, ...": the statistics columns of engine/stats_row.hpp, as in SQL.
inline const std::string& stats_sql_columns() {
    static const std::string list = [] {
        std::string s;
        for (const StatsColumn& c : stats_columns())
            s += (s.empty() ? "" : ", ") + std::string(c.name);
        return s;
    }();
    return list;
}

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
        if (std::isfinite(x))
            sqlite3_bind_double(stmt_, ++n_, x);
        else
            sqlite3_bind_null(stmt_, ++n_);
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
        return is_null(c) ? std::numeric_limits<double>::quiet_NaN()
                          : sqlite3_column_double(stmt_, c);
    }
    long long integer(int c) const { return sqlite3_column_int64(stmt_, c); }

private:
    sqlite3* db_;
    sqlite3_stmt* stmt_ = nullptr;
    int n_ = 0;
};

inline JobRecord read_job(const Stmt& s) {
    JobRecord j;
    j.seq = s.integer(0);
    j.id = s.text(1);
    j.status = parse_job_status(s.text(2)).value_or(JobStatus::Failed);  // CHECKed by the schema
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
    j.executor = s.text(15);
    j.slurm_job_id = s.opt_text(16);
    j.priority = static_cast<int>(s.integer(17));
    return j;
}

// The statistics columns of stats_sql_columns(), read from column `first` on (NULL
// reads back as NaN, counts as integers).
inline StatsRow read_stats_row(const Stmt& q, int first) {
    StatsRow r;
    int c = first;
    for (const StatsColumn& col : stats_columns()) {
        col.set(r, col.count ? static_cast<double>(q.integer(c)) : q.real(c));
        ++c;
    }
    return r;
}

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

// A read transaction on a reader, so that several queries see one commit.
class ReadSnapshot {
public:
    explicit ReadSnapshot(sqlite3* db) : db_(db) {
        sqlite3_exec(db_, "BEGIN", nullptr, nullptr, nullptr);
    }
    ~ReadSnapshot() { sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr); }
    ReadSnapshot(const ReadSnapshot&) = delete;
    ReadSnapshot& operator=(const ReadSnapshot&) = delete;

private:
    sqlite3* db_;
};

}  // namespace mps::jobs::sql

namespace mps::jobs {

// A read-only connection leased from the pool for the scope of one read; waits while
// every one is in use (the pool has one per HTTP handler thread and a few more).
class Store::Reader {
public:
    explicit Reader(Store& s) : store_(s) {
        std::unique_lock<std::mutex> lock(s.read_mutex_);
        s.read_cv_.wait(lock, [&] { return !s.idle_readers_.empty(); });
        db_ = s.idle_readers_.back();
        s.idle_readers_.pop_back();
    }
    ~Reader() {
        {
            std::lock_guard<std::mutex> lock(store_.read_mutex_);
            store_.idle_readers_.push_back(db_);
        }
        store_.read_cv_.notify_one();
    }
    Reader(const Reader&) = delete;
    Reader& operator=(const Reader&) = delete;
    sqlite3* db() const { return db_; }

private:
    Store& store_;
    sqlite3* db_ = nullptr;
};

}  // namespace mps::jobs
