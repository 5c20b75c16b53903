// tests/test_store.cpp: the job service's jobs layer without HTTP: the SQLite store
// (schema, lifecycle, paging, crash recovery), the queue (cancel, graceful stop) and
// the tar writer.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>

#include "params.hpp"
#include "service_fixture.hpp"
#include "tar.hpp"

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

NewJob small_job() {
    ParseResult p = parse_job(mps::test::kSmallJob, Limits{});
    REQUIRE(p.ok());
    return {settings_to_json(p.settings, -1), p.settings.output.gauges, -1};
}

StatsRow row(double t, std::size_t gauges) {
    StatsRow r;
    r.t = t;
    r.step = static_cast<long>(t * 1000);
    r.dt = 1e-3;
    r.free_surface_count = 7;
    r.front_x = 0.146 + t;
    r.max_pressure = std::numeric_limits<double>::quiet_NaN();  // stored as NULL
    r.gauges.assign(gauges, 0.25);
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
    CHECK(again->list_jobs("", 10, 0).jobs.size() == 1);
}

TEST_CASE("store: a job's lifecycle, statistics and frames", "[store]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<JobRecord> created;
    REQUIRE(store->create_jobs({small_job()}, 10, &created) == CreateOutcome::Created);
    REQUIRE(created.size() == 1);
    const std::string id = created[0].id;
    CHECK(valid_id(id));
    CHECK(created[0].status == "queued");
    CHECK(!created[0].started_at);

    auto running = store->claim_next();
    REQUIRE(running);
    CHECK(running->id == id);
    CHECK(running->status == "running");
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
    CHECK(stats.gauges == std::vector<double>{0.08, 0.20, 0.32, 0.44});
    REQUIRE(stats.rows.size() == 3);
    CHECK(stats.rows[2].t == Approx(0.01));
    CHECK(stats.rows[1].free_surface_count == 7);
    CHECK(std::isnan(stats.rows[0].max_pressure));
    CHECK(stats.rows[0].gauges == std::vector<double>(4, 0.25));
    CHECK(store->frame_times(id) == std::vector<double>{0.0, 0.02});

    CHECK(store->finish_job(id, "succeeded", std::string("{\"stable\":true}"), std::nullopt));
    job = store->get_job(id);
    CHECK(job->status == "succeeded");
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
    const JobPage first = store->list_jobs("", 2, 0);
    REQUIRE(first.jobs.size() == 2);
    CHECK(first.jobs[0].id == ids[4]);
    CHECK(first.jobs[1].id == ids[3]);
    REQUIRE(first.next);
    const JobPage second = store->list_jobs("", 2, std::stoll(*first.next));
    REQUIRE(second.jobs.size() == 2);
    CHECK(second.jobs[0].id == ids[2]);
    const JobPage last = store->list_jobs("", 2, std::stoll(*second.next));
    REQUIRE(last.jobs.size() == 1);
    CHECK(last.jobs[0].id == ids[0]);
    CHECK(!last.next);
    CHECK(store->list_jobs("running", 10, 0).jobs.size() == 1);
    CHECK(store->list_jobs("queued", 10, 0).jobs.size() == 4);
    CHECK(store->count_status("queued") == 4);
}

TEST_CASE("store: the queue limit is checked in the same transaction", "[store]") {
    TempDir dir;
    auto store = open_store(dir);
    std::vector<JobRecord> created;
    CHECK(store->create_jobs({small_job(), small_job()}, 2, &created) == CreateOutcome::Created);
    CHECK(store->create_jobs({small_job()}, 2, &created) == CreateOutcome::QueueFull);
    CHECK(store->count_status("queued") == 2);
}

TEST_CASE("store: a crash mid-run leaves a running row that recovery marks failed", "[store]") {
    TempDir dir;
    std::string id;
    {
        auto store = open_store(dir);
        std::vector<JobRecord> created;
        REQUIRE(store->create_jobs({small_job(), small_job()}, 10, &created) == CreateOutcome::Created);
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
    CHECK(job->status == "failed");
    CHECK(job->error == std::optional<std::string>("interrupted"));
    CHECK(store->stats(id).rows.size() == 2);         // committed rows survive
    CHECK(store->count_status("queued") == 1);        // the other job still waits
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
    for (int i = 0; i < 1500 && store->get_job(long_id)->status != "running"; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    REQUIRE(store->get_job(long_id)->status == "running");
    auto done = store->get_job(a.at(0).id);
    CHECK(done->status == "succeeded");
    CHECK(fs::exists(fs::path(queue.job_dir(done->id)) / "result.json"));
    CHECK(store->stats(done->id).rows.size() > 10);

    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    std::optional<JobRecord> cancelled;
    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE(queue.cancel(long_id, &cancelled) == CancelOutcome::Cancelled);
    const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(took < 1.0);
    CHECK(queue.running() == 0);
    REQUIRE(cancelled);
    CHECK(cancelled->status == "cancelled");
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
        for (int i = 0; i < 500 && store->get_job(id)->status != "running"; ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        REQUIRE(store->get_job(id)->status == "running");
        queue.stop();
    }
    auto job = store->get_job(id);
    CHECK(job->status == "queued");
    CHECK(job->progress == 0);
}

TEST_CASE("tar: ustar headers are well formed", "[tar]") {
    const std::string h = tar_header("abc/params.json", 1234, 1700000000);
    REQUIRE(h.size() == 512);
    CHECK(h.substr(0, 15) == "abc/params.json");
    CHECK(h.substr(257, 6) == std::string("ustar\0", 6));
    CHECK(std::strtoull(h.substr(124, 12).c_str(), nullptr, 8) == 1234);
    unsigned sum = 0;
    for (std::size_t i = 0; i < 512; ++i) sum += (i >= 148 && i < 156) ? ' ' : static_cast<unsigned char>(h[i]);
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
    out << tar_header("x/hello.txt", text.size(), 0) << text << tar_padding(text.size()) << tar_end();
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
