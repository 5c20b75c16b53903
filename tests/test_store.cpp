// tests/test_store.cpp: the job service's jobs layer without HTTP: the SQLite store
// (schema, lifecycle, paging, crash recovery), the queue (cancel, graceful stop) and
// the tar writer.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>

#include <sqlite3.h>

#include <functional>
#include <thread>

#include "jobs/files.hpp"
#include "jobs/mpsf.hpp"
#include "jobs/params.hpp"
#include "jobs/run_folder.hpp"
#include "jobs/stats_csv.hpp"
#include "jobs/stats_stream.hpp"
#include "jobs/storage.hpp"
#include "jobs/tar.hpp"
#include "jobs/vtk.hpp"
#include "tests/service_fixture.hpp"

using namespace mps;
using namespace mps::jobs;
using mps::test::TempDir;
namespace fs = std::filesystem;

namespace {

std::unique_ptr<Store> open_store(const TempDir& dir) {
    std::string error;
    auto store = Store::open((dir.path / "mps.db").string(), &error);
    INFO(error);
    REQUIRE(store);
    return store;
}

// The small job with two pressure probes (after its four gauges).
NewJob small_job() {
    ParseResult p = parse_job(mps::test::kSmallJob, Limits{});
    REQUIRE(p.ok());
    p.settings.output.pressure_probes = {{0.584, 0.016}, {0.3, 0.1}};
    return {settings_to_json(p.settings, -1), PointColumns::of(p.settings.output), -1};
}

StatsRow row(double t, std::size_t gauges, std::size_t probes = 2) {
    StatsRow r;
    r.t = t;
    r.step = static_cast<long>(t * 1000);
    r.dt = 1e-3;
    r.free_surface_count = 7;
    r.front_x = 0.146 + t;
    r.max_pressure = std::numeric_limits<double>::quiet_NaN();  // stored as NULL
    r.gauges.assign(gauges, 0.25);
    for (std::size_t k = 0; k < probes; ++k) r.probes.push_back(1000 * t + k);
    return r;
}

}  // namespace

TEST_CASE("store: schema is created at the current version and reopens", "[store]") {
    TempDir dir;
    {
        auto store = open_store(dir);
        CHECK(store->schema_version() == Store::kSchemaVersion);
        CHECK(store->integrity_check() == "ok");
        std::vector<JobRecord> created;
        REQUIRE(store->create_jobs({small_job()}, 10, &created) == CreateOutcome::Created);
    }
    auto again = open_store(dir);
    CHECK(again->schema_version() == Store::kSchemaVersion);
    CHECK(again->list_jobs(std::nullopt, 10, 0).jobs.size() == 1);
}

TEST_CASE("store: a job's lifecycle, statistics and frames", "[store]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<JobRecord> created;
    REQUIRE(store->create_jobs({small_job()}, 10, &created) == CreateOutcome::Created);
    REQUIRE(created.size() == 1);
    const std::string id = created[0].id;
    CHECK(valid_id(id));
    CHECK(created[0].status == JobStatus::Queued);
    CHECK(!created[0].started_at);

    auto running = store->claim_next();
    REQUIRE(running);
    CHECK(running->id == id);
    CHECK(running->status == JobStatus::Running);
    CHECK(running->started_at);
    CHECK(!store->claim_next());  // nothing else queued

    CHECK(store->update_progress(id, 0.5, 0.05, 40, 1.5));
    CHECK(store->append_stats(id, 0, {row(0, 4), row(0.005, 4)}));
    CHECK(store->append_stats(id, 2, {row(0.01, 4)}));
    CHECK(store->add_frame(id, 0, 0.0));
    CHECK(store->add_frame(id, 1, 0.02));

    auto job = store->get_job(id);
    REQUIRE(job);
    CHECK(job->progress == Approx(0.5));
    CHECK(job->step == 40);
    REQUIRE(job->eta_s);
    CHECK(*job->eta_s == Approx(1.5));

    const StatsTable stats = store->stats(id);
    CHECK(stats.points.gauges == std::vector<double>{0.08, 0.20, 0.32, 0.44});
    REQUIRE(stats.points.probes.size() == 2);
    CHECK(stats.points.probes[0].x == 0.584);
    CHECK(stats.points.probes[0].z == 0.016);
    CHECK(stats.points.probes[1].x == 0.3);
    CHECK(stats.points.probes[1].z == 0.1);
    REQUIRE(stats.rows.size() == 3);
    CHECK(stats.rows[2].gauges == std::vector<double>(4, 0.25));
    CHECK(stats.rows[2].probes == std::vector<double>{10.0, 11.0});
    CHECK(stats.rows[2].t == Approx(0.01));
    CHECK(stats.rows[1].free_surface_count == 7);
    CHECK(std::isnan(stats.rows[0].max_pressure));
    CHECK(stats.rows[0].gauges == std::vector<double>(4, 0.25));
    CHECK(store->frame_times(id) == std::vector<double>{0.0, 0.02});

    CHECK(store->finish_job(id, JobStatus::Succeeded, std::string("{\"stable\":true}"),
                            std::nullopt));
    job = store->get_job(id);
    CHECK(job->status == JobStatus::Succeeded);
    CHECK(job->finished_at);
    CHECK(job->result_json == std::optional<std::string>("{\"stable\":true}"));
    CHECK(!store->mark_cancelled(id));  // finished jobs stay finished

    CHECK(store->delete_job(id));
    CHECK(!store->get_job(id));
    CHECK(store->stats(id).rows.empty());
    CHECK(store->frame_times(id).empty());
}

TEST_CASE("store: newest first, paged with a cursor, filtered by status", "[store]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<std::string> ids;
    for (int i = 0; i < 5; ++i) {
        std::vector<JobRecord> created;
        REQUIRE(store->create_jobs({small_job()}, 10, &created) == CreateOutcome::Created);
        ids.push_back(created.at(0).id);
    }
    store->claim_next();  // the oldest is running
    const JobPage first = store->list_jobs(std::nullopt, 2, 0);
    REQUIRE(first.jobs.size() == 2);
    CHECK(first.jobs[0].id == ids[4]);
    CHECK(first.jobs[1].id == ids[3]);
    REQUIRE(first.next);
    const JobPage second = store->list_jobs(std::nullopt, 2, std::stoll(*first.next));
    REQUIRE(second.jobs.size() == 2);
    CHECK(second.jobs[0].id == ids[2]);
    const JobPage last = store->list_jobs(std::nullopt, 2, std::stoll(*second.next));
    REQUIRE(last.jobs.size() == 1);
    CHECK(last.jobs[0].id == ids[0]);
    CHECK(!last.next);
    CHECK(store->list_jobs(JobStatus::Running, 10, 0).jobs.size() == 1);
    CHECK(store->list_jobs(JobStatus::Queued, 10, 0).jobs.size() == 4);
    CHECK(store->count_status(JobStatus::Queued) == 4);
}

TEST_CASE("store: the queue limit is checked in the same transaction", "[store]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<JobRecord> created;
    CHECK(store->create_jobs({small_job(), small_job()}, 2, &created) == CreateOutcome::Created);
    CHECK(store->create_jobs({small_job()}, 2, &created) == CreateOutcome::QueueFull);
    CHECK(store->count_status(JobStatus::Queued) == 2);
}

TEST_CASE("store: a crash mid-run leaves a running row that recovery marks failed", "[store]") {
    TempDir dir;
    std::string id;
    {
        auto store = open_store(dir);
        std::vector<JobRecord> created;
        REQUIRE(store->create_jobs({small_job(), small_job()}, 10, &created) ==
                CreateOutcome::Created);
        auto job = store->claim_next();
        REQUIRE(job);
        id = job->id;
        REQUIRE(store->append_stats(id, 0, {row(0, 4), row(0.005, 4)}));
        // The store is dropped with the job still running, as a killed server leaves it.
    }
    auto store = open_store(dir);
    CHECK(store->recover_interrupted() == 1);
    auto job = store->get_job(id);
    REQUIRE(job);
    CHECK(job->status == JobStatus::Failed);
    CHECK(job->error == std::optional<std::string>("interrupted"));
    CHECK(store->stats(id).rows.size() == 2);            // committed rows survive
    CHECK(store->count_status(JobStatus::Queued) == 1);  // the other job still waits
    CHECK(store->recover_interrupted() == 0);
}

TEST_CASE("queue: runs a job into its folder; cancel stops a running job within a second",
          "[queue]") {
    TempDir dir;
    auto store = open_store(dir);
    QueueConfig qc;
    qc.jobs_dir = (dir.path / "jobs").string();
    qc.nice = 0;
    JobQueue queue(*store, qc);
    queue.start();

    ParseResult small = parse_job(mps::test::kSmallJob, Limits{});
    ParseResult big = parse_job(mps::test::kLongJob, Limits{});
    REQUIRE(small.ok());
    REQUIRE(big.ok());
    std::vector<JobRecord> a, b;
    REQUIRE(queue.submit({small.settings}, 10, &a) == CreateOutcome::Created);
    REQUIRE(queue.submit({big.settings}, 10, &b) == CreateOutcome::Created);

    // The long job starts once the small one is done.
    const std::string long_id = b.at(0).id;
    for (int i = 0; i < 1500 && store->get_job(long_id)->status != JobStatus::Running; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    REQUIRE(store->get_job(long_id)->status == JobStatus::Running);
    auto done = store->get_job(a.at(0).id);
    CHECK(done->status == JobStatus::Succeeded);
    CHECK(fs::exists(fs::path(queue.job_dir(done->id)) / "result.json"));
    CHECK(store->stats(done->id).rows.size() > 10);

    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    std::optional<JobRecord> cancelled;
    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE(queue.cancel(long_id, &cancelled) == CancelOutcome::Cancelled);
    const double took =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(took < 1.0);
    CHECK(queue.running() == 0);
    REQUIRE(cancelled);
    CHECK(cancelled->status == JobStatus::Cancelled);
    REQUIRE(cancelled->result_json);
    CHECK(cancelled->result_json->find("\"cancelled\":true") != std::string::npos);
    CHECK(queue.cancel(long_id, &cancelled) == CancelOutcome::AlreadyFinished);
    CHECK(queue.cancel("0000000000000000", &cancelled) == CancelOutcome::NotFound);

    std::string error;
    CHECK(queue.remove(long_id, &error) == DeleteOutcome::Deleted);
    CHECK(!fs::exists(queue.job_dir(long_id)));
    CHECK(queue.job_dir("../etc").empty());
}

TEST_CASE("queue: a graceful stop puts the running job back in the queue", "[queue]") {
    TempDir dir;
    auto store = open_store(dir);
    QueueConfig qc;
    qc.jobs_dir = (dir.path / "jobs").string();
    qc.nice = 0;
    std::string id;
    {
        JobQueue queue(*store, qc);
        queue.start();
        ParseResult big = parse_job(mps::test::kLongJob, Limits{});
        std::vector<JobRecord> b;
        REQUIRE(queue.submit({big.settings}, 10, &b) == CreateOutcome::Created);
        id = b.at(0).id;
        for (int i = 0; i < 500 && store->get_job(id)->status != JobStatus::Running; ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        REQUIRE(store->get_job(id)->status == JobStatus::Running);
        queue.stop();
    }
    auto job = store->get_job(id);
    CHECK(job->status == JobStatus::Queued);
    CHECK(job->progress == 0);
}

TEST_CASE("tar: ustar headers are well formed", "[tar]") {
    const std::string h = tar_header("abc/params.json", 1234, 1700000000);
    REQUIRE(h.size() == 512);
    CHECK(h.substr(0, 15) == "abc/params.json");
    CHECK(h.substr(257, 6) == std::string("ustar\0", 6));
    CHECK(std::strtoull(h.substr(124, 12).c_str(), nullptr, 8) == 1234);
    unsigned sum = 0;
    for (std::size_t i = 0; i < 512; ++i)
        sum += (i >= 148 && i < 156) ? ' ' : static_cast<unsigned char>(h[i]);
    CHECK(std::strtoul(h.substr(148, 7).c_str(), nullptr, 8) == sum);
    CHECK(tar_padding(1234).size() == 512 * 3 - 1234);
    CHECK(tar_padding(512).empty());
    CHECK(tar_end() == std::string(1024, '\0'));
    // A long name is split into prefix and name at a '/'.
    const std::string long_name = std::string(120, 'd') + "/" + std::string(20, 'f');
    const std::string lh = tar_header(long_name, 1, 0);
    REQUIRE(lh.size() == 512);
    CHECK(lh.substr(345, 120) == std::string(120, 'd'));
    CHECK(tar_header(std::string(300, 'x'), 1, 0).empty());

    // GNU tar reads what we write.
    TempDir dir;
    const std::string text = "hello\n";
    std::ofstream out(dir.path / "t.tar", std::ios::binary);
    out << tar_header("x/hello.txt", text.size(), 0) << text << tar_padding(text.size())
        << tar_end();
    out.close();
    const std::string cmd = "tar -tf '" + (dir.path / "t.tar").string() + "' > '" +
                            (dir.path / "list.txt").string() + "' 2>&1";
    if (std::system(cmd.c_str()) == 0) {
        std::ifstream list(dir.path / "list.txt");
        std::string line;
        std::getline(list, line);
        CHECK(line == "x/hello.txt");
    }
}

// ---- reads beside the writer, pages and streams -----------------------------------

namespace {

// The whole text of a stream.
std::string drain(StatsStream& s, std::size_t piece = 333) {
    std::string out(piece, '\0'), all;
    for (long n; (n = s.read(out.data(), piece)) > 0;)
        all.append(out.data(), static_cast<std::size_t>(n));
    return all;
}

std::string wait_status(Store& store, const std::string& id, const std::string& wanted,
                        double s = 60) {
    for (int i = 0; i < s * 100; ++i) {
        auto j = store.get_job(id);
        if (j && ("|" + wanted + "|").find("|" + std::string(to_string(j->status)) + "|") !=
                     std::string::npos)
            return to_string(j->status);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    auto j = store.get_job(id);
    return j ? to_string(j->status) : "gone";
}

}  // namespace

TEST_CASE("store: statistics pages streamed as JSON and CSV equal the whole table",
          "[store][stats]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<JobRecord> created;
    REQUIRE(store->create_jobs({small_job()}, 10, &created) == CreateOutcome::Created);
    const std::string id = created[0].id;
    REQUIRE(store->claim_next());
    std::vector<StatsRow> rows;
    for (int i = 0; i < 1500; ++i) {
        StatsRow r = row(i * 0.001, 4);
        r.gauges = {0.1 * i, 0.2, std::numeric_limits<double>::quiet_NaN(), 1e-300};
        r.probes = {-12.5 * i, std::numeric_limits<double>::quiet_NaN()};
        r.kinetic_energy = 1.0 / (i + 3);
        rows.push_back(r);
    }
    REQUIRE(store->append_stats(id, 0, rows));
    const StatsTable table = store->stats(id);
    REQUIRE(table.rows.size() == 1500);

    // CSV: pages of 600 after the header, each line as stats.csv writes it.
    std::string expected_rows;
    for (const StatsRow& r : table.rows) expected_rows += format_stats_row(r);
    std::string got_rows;
    long after = -1;
    int pages = 0;
    for (;; ++pages) {
        auto page = store->stats_page(id, after, 600);
        REQUIRE(page);
        StatsStream csv(*store, id, *page, StatsStream::Format::Csv);
        const std::string text = drain(csv);
        const std::size_t nl = text.find('\n');
        std::string header;
        for (const std::string& c : stats_column_names(table.points))
            header += (header.empty() ? "" : ",") + c;
        CHECK(text.substr(0, nl) == header);
        got_rows += text.substr(nl + 1);
        if (!page->next) break;
        after = *page->next;
    }
    CHECK(pages == 2);
    CHECK(got_rows == expected_rows);

    // JSON: one page of everything; each column's values in row order, NaN as null.
    auto page = store->stats_page(id, -1, 5000);
    REQUIRE(page);
    CHECK(page->count == 1500);
    CHECK(!page->next);
    StatsStream js(*store, id, *page, StatsStream::Format::Json);
    const std::string text = drain(js, 100);
    CHECK(text.rfind(
              "{\"count\":1500,\"after\":-1,\"next\":null,\"columns\":{\"t\":[0,0.001,0.002,", 0) ==
          0);
    std::string ke = "\"kinetic_energy\":[";
    for (int i = 0; i < 1500; ++i) ke += (i ? "," : "") + json_number(1.0 / (i + 3));
    CHECK(text.find(ke + "]") != std::string::npos);
    CHECK(text.find("\"eta@0.32\":[null,null,") != std::string::npos);
    CHECK(text.find("\"eta@0.44\":[1e-300,") != std::string::npos);
    CHECK(text.substr(text.size() - 3) == "]}}");
    // A page after the last row: empty columns.
    page = store->stats_page(id, 1499, 10);
    REQUIRE(page);
    CHECK(page->count == 0);
    StatsStream empty(*store, id, *page, StatsStream::Format::Json);
    CHECK(drain(empty).find("\"t\":[],") != std::string::npos);
}

TEST_CASE("store: reads never wait for the writer", "[store][readers]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<JobRecord> created;
    REQUIRE(store->create_jobs({small_job()}, 10, &created) == CreateOutcome::Created);
    const std::string id = created[0].id;
    // Another process holds the write lock: the store's writer waits (busy timeout) with
    // its mutex held, as it would behind a long write.
    sqlite3* other = nullptr;
    REQUIRE(sqlite3_open((dir.path / "mps.db").c_str(), &other) == SQLITE_OK);
    REQUIRE(sqlite3_exec(other, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) == SQLITE_OK);
    std::thread writer([&] { store->update_progress(id, 0.5, 0.1, 10, 1.0); });
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const auto t0 = std::chrono::steady_clock::now();
    CHECK(store->get_job(id));
    CHECK(store->list_jobs(std::nullopt, 10, 0).jobs.size() == 1);
    CHECK(store->count_status(JobStatus::Queued) == 1);
    CHECK(store->stats_page(id, -1, 10));
    CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 1.0);
    sqlite3_exec(other, "COMMIT", nullptr, nullptr, nullptr);
    sqlite3_close(other);
    writer.join();
    CHECK(store->get_job(id)->progress == Approx(0.5));
}

TEST_CASE("store: studies paged and deleted with their jobs; retention's choice",
          "[store][studies]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<std::string> studies;
    for (int i = 0; i < 5; ++i) {
        const StudyRecord s{new_id(), now_iso8601(), "{}", "{\"kernel\":[\"KF1\",\"KF2\"]}"};
        std::vector<JobRecord> created;
        REQUIRE(store->create_jobs({small_job(), small_job()}, 100, &created, s) ==
                CreateOutcome::Created);
        studies.push_back(s.id);
    }
    StudyPage page = store->list_studies(2);
    REQUIRE(page.studies.size() == 2);
    CHECK(page.studies[0].study.id == studies[4]);
    REQUIRE(page.next);
    std::vector<std::string> seen;
    for (long long cursor = 0;;) {
        page = store->list_studies(2, cursor);
        for (const auto& s : page.studies) seen.push_back(s.study.id);
        if (!page.next) break;
        cursor = std::stoll(*page.next);
    }
    CHECK(seen == std::vector<std::string>(studies.rbegin(), studies.rend()));

    const auto jobs = store->study_jobs(studies[1]);
    REQUIRE(jobs.size() == 2);
    CHECK(store->delete_study(studies[1]));
    CHECK(!store->get_study(studies[1]));
    CHECK(!store->get_job(jobs[0].id));
    CHECK(store->list_jobs(std::nullopt, 100, 0).jobs.size() == 8);

    // Retention: finished jobs only, oldest first, beyond a count or before a date.
    std::vector<std::string> finished;
    while (auto j = store->claim_next()) {
        store->finish_job(j->id, JobStatus::Succeeded, std::nullopt, std::nullopt);
        finished.push_back(j->id);
    }
    REQUIRE(finished.size() == 8);
    CHECK(store->expired_jobs("", 8).empty());
    CHECK(store->expired_jobs("", 6) == std::vector<std::string>{finished[0], finished[1]});
    CHECK(store->expired_jobs("2000-01-01T00:00:00.000Z", -1).empty());
    CHECK(store->expired_jobs("2999-01-01T00:00:00.000Z", -1).size() == 8);
    for (const std::string& id : finished) store->delete_job(id);
    CHECK(store->delete_empty_studies() == 4);
}

TEST_CASE("queue: wall-time, work and output limits stop a run with the reason",
          "[queue][limits]") {
    ParseResult big = parse_job(mps::test::kLongJob, Limits{});
    REQUIRE(big.ok());
    struct Case {
        const char* what;
        std::function<void(QueueConfig&, StorageConfig&)> set;
        const char* reason;
    };
    const std::vector<Case> cases = {
        {"wall time", [](QueueConfig& q, StorageConfig&) { q.max_job_seconds = 0.5; },
         "wall-time limit of 0.5 s"},
        {"work", [](QueueConfig& q, StorageConfig&) { q.max_work_at_run = 2e5; },
         "work limit of 2e+05"},
        {"output", [](QueueConfig&, StorageConfig& s) { s.max_job_bytes = 300000; },
         "per-job budget of 300 kB"},
    };
    for (const Case& c : cases) {
        INFO(c.what);
        TempDir dir;
        auto store = open_store(dir);
        QueueConfig qc;
        qc.jobs_dir = (dir.path / "jobs").string();
        qc.nice = 0;
        StorageConfig sc;
        sc.data_dir = dir.path.string();
        sc.min_free_bytes = 0;
        c.set(qc, sc);
        Storage storage(sc);
        qc.storage = &storage;
        JobQueue queue(*store, qc);
        queue.start();
        std::vector<JobRecord> b;
        REQUIRE(queue.submit({big.settings}, 10, &b) == CreateOutcome::Created);
        const auto t0 = std::chrono::steady_clock::now();
        CHECK(wait_status(*store, b[0].id, "failed|succeeded", 30) == "failed");
        CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 10);
        auto job = store->get_job(b[0].id);
        REQUIRE(job->error);
        CHECK(job->error->find(c.reason) != std::string::npos);
        REQUIRE(job->result_json);  // what ran is kept: result, stats, frames
        CHECK(job->result_json->find("\"stopped\":\"stopped: ") != std::string::npos);
        CHECK(!store->stats(b[0].id).rows.empty());
        // The storage counts what the run left on disk.
        CHECK(storage.used() - folder_bytes((dir.path / "jobs").string()) >= 0);
    }
}

TEST_CASE("queue: retention removes the oldest finished jobs, rows and files",
          "[queue][retention]") {
    TempDir dir;
    auto store = open_store(dir);
    QueueConfig qc;
    qc.jobs_dir = (dir.path / "jobs").string();
    qc.nice = 0;
    qc.keep_finished = 2;
    JobQueue queue(*store, qc);
    queue.start();
    ParseResult small = parse_job(mps::test::kSmallJob, Limits{});
    std::vector<std::string> ids;
    for (int i = 0; i < 4; ++i) {
        std::vector<JobRecord> created;
        REQUIRE(queue.submit({small.settings}, 10, &created) == CreateOutcome::Created);
        ids.push_back(created[0].id);
        CHECK(wait_status(*store, ids.back(), "succeeded") == "succeeded");
    }
    // The janitor runs after each job: within a moment only the newest two are left.
    for (int i = 0; i < 300 && store->get_job(ids[1]); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    CHECK(!store->get_job(ids[0]));
    CHECK(!store->get_job(ids[1]));
    CHECK(!fs::exists(queue.job_dir(ids[0])));
    CHECK(!fs::exists(queue.job_dir(ids[1])));
    CHECK(store->get_job(ids[2]));
    CHECK(store->get_job(ids[3]));
    CHECK(fs::exists(fs::path(queue.job_dir(ids[3])) / "result.json"));
}

TEST_CASE("storage: the quota, the budget and the reserve", "[storage]") {
    TempDir dir;
    StorageConfig sc;
    sc.data_dir = dir.path.string();
    sc.max_data_bytes = 1000000;
    sc.max_job_bytes = 200000;
    sc.min_free_bytes = 0;
    Storage storage(sc);
    CHECK(storage.used() < 100);
    CHECK(storage.refuse_new(900000).empty());
    CHECK(storage.refuse_new(1000001).find("quota would be exceeded") != std::string::npos);
    CHECK(storage.degraded_reasons().empty());
    storage.add(950000);
    CHECK(storage.refuse_new(100000).find("quota") != std::string::npos);
    CHECK(storage.stop_running(100000).empty());
    CHECK(storage.stop_running(200001).find("per-job budget") != std::string::npos);
    storage.add(100000);
    CHECK(storage.stop_running(1000).find("reached its quota") != std::string::npos);
    REQUIRE(storage.degraded_reasons().size() == 1);
    CHECK(storage.degraded_reasons()[0].find("at its quota") != std::string::npos);
    storage.add(-1050000);
    CHECK(storage.degraded_reasons().empty());
    // The reserve is the filesystem's: asking for more free space than there is.
    StorageConfig tight = sc;
    tight.max_data_bytes = 0;
    tight.min_free_bytes = 1LL << 62;
    Storage full(tight);
    CHECK(full.refuse_new(0).find("nearly full") != std::string::npos);
    CHECK(full.degraded_reasons().at(0).find("nearly full") != std::string::npos);
    CHECK(human_bytes(1500000000) == "1.5 GB");
    CHECK(human_bytes(640000) == "640 kB");
}

TEST_CASE("store: surface_stats holds the column table's columns, in its order", "[store][stats]") {
    TempDir dir;
    auto store = open_store(dir);
    sqlite3* db = nullptr;
    REQUIRE(sqlite3_open((dir.path / "mps.db").c_str(), &db) == SQLITE_OK);
    sqlite3_stmt* q = nullptr;
    REQUIRE(sqlite3_prepare_v2(db, "PRAGMA table_info(surface_stats)", -1, &q, nullptr) ==
            SQLITE_OK);
    std::vector<std::string> names;
    while (sqlite3_step(q) == SQLITE_ROW)
        names.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(q, 1)));
    sqlite3_finalize(q);
    sqlite3_close(db);
    std::vector<std::string> expected = {"job_id", "row"};
    for (const StatsColumn& c : stats_columns()) expected.emplace_back(c.name);
    CHECK(names == expected);
}

TEST_CASE("queue: the quota counts what queued jobs will write", "[queue][storage]") {
    TempDir dir;
    auto store = open_store(dir);
    ParseResult small = parse_job(mps::test::kSmallJob, Limits{});
    REQUIRE(small.ok());
    const long long each = estimate_output_bytes(small.settings);
    StorageConfig sc;
    sc.data_dir = dir.path.string();
    sc.min_free_bytes = 0;
    // Room for three jobs' output beside the database, not four.
    Storage probe(sc);
    sc.max_data_bytes = probe.used() + 3 * each + each / 2;
    Storage storage(sc);
    QueueConfig qc;
    qc.jobs_dir = (dir.path / "jobs").string();
    qc.storage = &storage;
    JobQueue queue(*store, qc);  // not started: every job stays queued
    std::vector<JobRecord> created;
    for (int i = 0; i < 3; ++i)
        CHECK(queue.submit({small.settings}, 10, &created) == CreateOutcome::Created);
    CHECK(queue.pending_output() == 3 * each);
    std::string why;
    CHECK(queue.submit({small.settings}, 10, &created, std::nullopt, {}, &why) ==
          CreateOutcome::Full);
    CHECK(why.find("still to come from the jobs queued and running") != std::string::npos);
    CHECK(store->count_status(JobStatus::Queued) == 3);
    std::optional<JobRecord> cancelled;
    REQUIRE(queue.cancel(created.at(0).id, &cancelled) == CancelOutcome::Cancelled);
    CHECK(queue.pending_output() == 2 * each);
    CHECK(queue.submit({small.settings}, 10, &created) == CreateOutcome::Created);
}

TEST_CASE("store: queued jobs are claimed by priority, then in the order they came", "[store]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<NewJob> jobs;
    for (int p : {0, 5, -5, 5, 0}) {
        NewJob j = small_job();
        j.priority = p;
        jobs.push_back(j);
    }
    std::vector<JobRecord> created;
    REQUIRE(store->create_jobs(jobs, 10, &created) == CreateOutcome::Created);
    REQUIRE(created.size() == 5);
    std::vector<std::string> order;
    std::vector<int> priorities;
    while (auto job = store->claim_next()) {
        order.push_back(job->id);
        priorities.push_back(job->priority);
    }
    CHECK(priorities == std::vector<int>{5, 5, 0, 0, -5});
    // 5 (second), 5 (fourth), 0 (first), 0 (fifth), -5 (third).
    const std::vector<std::string> expected = {created[1].id, created[3].id, created[0].id,
                                               created[4].id, created[2].id};
    CHECK(order == expected);
}
