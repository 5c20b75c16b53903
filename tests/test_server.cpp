// tests/test_server.cpp: mps-server over real HTTP on 127.0.0.1 (OS-chosen port) with a
// real SQLite file in a temporary folder: the whole job lifecycle, every kind of bad
// input, bearer tokens, restart recovery (in process, and a real mps-server killed with
// SIGKILL), concurrent pollers and studies.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <set>

#include "jobs/files.hpp"
#include "jobs/mpsf.hpp"
#include "jobs/params.hpp"
#include "jobs/run_folder.hpp"
#include "jobs/runner.hpp"
#include "jobs/stats_csv.hpp"
#include "jobs/vtk.hpp"
#include "tests/server_process.hpp"
#include "tests/service_fixture.hpp"
#include "tests/temp_dir.hpp"

using namespace mps;
using namespace mps::test;
using server::HttpResponse;

namespace {

// The names and sizes of a ustar archive's members.
std::map<std::string, std::size_t> tar_members(const std::string& tar) {
    std::map<std::string, std::size_t> out;
    for (std::size_t at = 0; at + 512 <= tar.size();) {
        const std::string h = tar.substr(at, 512);
        if (h == std::string(512, '\0')) break;
        std::string name(h.c_str());
        const std::string prefix(h.c_str() + 345);
        if (!prefix.empty()) name = prefix + "/" + name;
        const std::size_t size = std::strtoull(h.substr(124, 12).c_str(), nullptr, 8);
        out[name] = size;
        at += 512 + (size + 511) / 512 * 512;
    }
    return out;
}

}  // namespace

TEST_CASE("server: health, presets and the OpenAPI document", "[server]") {
    Service s;
    HttpResponse r = s.get("/api/health");
    REQUIRE(r.status == 200);
    CHECK(r.header("content-type") == "application/json");
    CHECK(json_value(r.body, "status") == "ok");
    CHECK(json_value(r.body, "workers") == "1");
    CHECK(json_value(r.body, "version") == "test");
    r = s.get("/api/presets");
    REQUIRE(r.status == 200);
    CHECK(json_at(r.body, "2.name") == "dam-break-paper");
    r = s.get("/api/openapi.json");
    REQUIRE(r.status == 200);
    CHECK(json_at(r.body, "openapi") == "3.0.3");  // tests/browser/openapi.test.mjs validates it
    CHECK(json_at(r.body, "info.version") == "test");
    CHECK(!json_at(r.body, "paths./api/jobs/{id}/frames/{k}").empty());
    CHECK(json_at(r.body, "components.schemas.Params.properties.turbulence.type") == "object");
}

TEST_CASE("server: the whole lifecycle of a job", "[server]") {
    Service s;
    const std::string id = create(s);
    const std::string job = wait_for_status(s, id, "succeeded|failed");
    INFO(job);
    REQUIRE(json_value(job, "status") == "succeeded");
    CHECK(json_number(job, "progress") == Approx(1.0));
    CHECK(json_value(job, "error") == "null");
    CHECK(json_keys(job, "result").at(0) == "stable");
    CHECK(json_at(job, "params.particle_spacing") == "0.02");
    CHECK(!json_value(job, "started_at").empty());
    CHECK(!json_value(job, "finished_at").empty());
    CHECK(json_value(job, "self") == "/api/jobs/" + id);

    // The list has it, newest first.
    HttpResponse r = s.get("/api/jobs");
    REQUIRE(r.status == 200);
    CHECK(json_value(r.body, "id") == id);
    CHECK(json_value(r.body, "next") == "null");

    // Statistics as JSON columns and as CSV, the same as the run's stats.csv.
    r = s.get("/api/jobs/" + id + "/stats");
    REQUIRE(r.status == 200);
    CHECK(json_at(r.body, "columns.t.0") == "0");
    const std::vector<std::string> columns = json_keys(r.body, "columns");
    CHECK(columns == jobs::stats_column_names(PointColumns{{0.08, 0.20, 0.32, 0.44}, {}}));
    CHECK(json_number(r.body, "count") > 10);
    r = s.get("/api/jobs/" + id + "/stats?format=csv");
    REQUIRE(r.status == 200);
    CHECK(r.header("content-type").rfind("text/csv", 0) == 0);
    CHECK(r.body.rfind("t,step,dt,free_surface_count,front_x,column_height,", 0) == 0);
    std::ifstream csv(s.data / "jobs" / id / "stats.csv");
    const std::string file((std::istreambuf_iterator<char>(csv)), std::istreambuf_iterator<char>());
    CHECK(r.body == file);

    // Frames: the list, a binary frame, a .vtp, 404 past the last.
    r = s.get("/api/jobs/" + id + "/frames");
    REQUIRE(r.status == 200);
    const long count = static_cast<long>(json_number(r.body, "count"));
    CHECK(count == 6);  // t = 0, 0.02, ..., 0.1
    CHECK(json_at(r.body, "times.0") == "0.0");
    CHECK(json_keys(r.body, "bounds") == std::vector<std::string>{"xmin", "xmax", "zmin", "zmax"});
    CHECK(json_at(r.body, "fields.4") == R"({"name":"pressure","type":"f32"})");
    CHECK(json_at(r.body, "fields.5") == R"({"name":"eddy_viscosity","type":"f32"})");
    CHECK(json_at(r.body, "version") == "2");
    r = s.get("/api/jobs/" + id + "/frames/" + std::to_string(count - 1));
    REQUIRE(r.status == 200);
    CHECK(r.header("content-type") == "application/octet-stream");
    REQUIRE(r.body.size() > 24);
    CHECK(r.body.substr(0, 4) == "MPSF");
    std::uint32_t version = 0, n = 0;
    std::memcpy(&version, r.body.data() + 4, 4);
    std::memcpy(&n, r.body.data() + 8, 4);
    CHECK(version == 2);
    CHECK(r.body.size() == jobs::mpsf_byte_size(n));
    jobs::Frame frame;
    CHECK(jobs::decode_mpsf(r.body, &frame, nullptr));
    CHECK(frame.t == Approx(0.1));
    CHECK(s.get("/api/jobs/" + id + "/frames/" + std::to_string(count)).status == 404);
    r = s.get("/api/jobs/" + id + "/frames/0.vtp");
    REQUIRE(r.status == 200);
    CHECK(r.header("content-type") == "application/xml");
    CHECK(r.body.rfind("<?xml", 0) == 0);
    CHECK(has(r.body, "<VTKFile type=\"PolyData\""));

    // The archive: a tar of params, result, stats, the .pvd and every .vtp.
    r = s.get("/api/jobs/" + id + "/archive");
    REQUIRE(r.status == 200);
    CHECK(r.header("content-type") == "application/x-tar");
    const auto members = tar_members(r.body);
    for (const char* name : {"params.json", "result.json", "stats.csv", "frames.pvd",
                             "frames/00000.vtp", "frames/00005.vtp"})
        CHECK(members.count(id + "/" + name) == 1);
    CHECK(members.size() == 4 + static_cast<std::size_t>(count));
    CHECK(members.at(id + "/stats.csv") == file.size());

    // Cancelling a finished job is a conflict; deleting removes it and its files.
    r = s.post("/api/jobs/" + id + "/cancel", "");
    CHECK(r.status == 409);
    CHECK(r.header("content-type") == "application/problem+json");
    r = s.del("/api/jobs/" + id);
    CHECK(r.status == 204);
    CHECK(s.get("/api/jobs/" + id).status == 404);
    CHECK(s.get("/api/jobs/" + id + "/stats").status == 404);
    CHECK(!fs::exists(s.data / "jobs" / id));
    CHECK(s.del("/api/jobs/" + id).status == 404);
}

TEST_CASE("server: progress, stats and frames while running; cancel within a second", "[server]") {
    Service s;
    const std::string id = create(s, kLongJob);
    REQUIRE(json_value(wait_for_status(s, id, "running"), "status") == "running");
    // Wait for a few frames and statistics rows to appear.
    std::string frames;
    for (int i = 0; i < 300; ++i) {
        frames = s.get("/api/jobs/" + id + "/frames").body;
        if (json_number(frames, "count") >= 2) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    CHECK(json_number(frames, "count") >= 2);
    CHECK(s.get("/api/jobs/" + id + "/frames/1").status == 200);
    CHECK(json_number(s.get("/api/jobs/" + id + "/stats").body, "count") > 0);
    std::string running;  // progress is reported about 5 times a second
    for (int i = 0; i < 300; ++i) {
        running = s.get("/api/jobs/" + id).body;
        if (json_number(running, "progress") > 0) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    CHECK(json_number(running, "progress") > 0);
    CHECK(json_number(running, "progress") < 1);
    CHECK(json_number(running, "step") > 0);
    CHECK(json_number(running, "sim_time") > 0);
    CHECK(json_number(running, "eta_s") > 0);
    CHECK(s.get("/api/jobs/" + id + "/archive").status == 200);

    const auto t0 = std::chrono::steady_clock::now();
    HttpResponse r = s.post("/api/jobs/" + id + "/cancel", "");
    REQUIRE(r.status == 200);
    CHECK(json_value(r.body, "status") == "cancelled");
    // The worker has let go of the job within a second.
    bool stopped = false;
    while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(1)) {
        if (json_value(s.get("/api/health").body, "running") == "0") {
            stopped = true;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    CHECK(stopped);
    const std::string job = s.get("/api/jobs/" + id).body;
    CHECK(json_value(job, "status") == "cancelled");
    CHECK(json_at(job, "result.cancelled") == "true");
    CHECK(s.post("/api/jobs/" + id + "/cancel", "").status == 409);

    // Deleting a running job cancels it first.
    const std::string second = create(s, kLongJob);
    REQUIRE(json_value(wait_for_status(s, second, "running"), "status") == "running");
    CHECK(s.del("/api/jobs/" + second).status == 204);
    CHECK(s.get("/api/jobs/" + second).status == 404);
    CHECK(!fs::exists(s.data / "jobs" / second));
    CHECK(json_value(s.get("/api/health").body, "running") == "0");
}

TEST_CASE("server: bad input gets a clear 4xx and changes nothing", "[server][bad-input]") {
    Service s([](server::ServerConfig& c, jobs::QueueConfig&) { c.max_queued = 2; },
              /*start_workers=*/false);
    struct Case {
        const char* what;
        std::string body, type;
        int status;
        std::vector<std::string> fields;  // each must be named in errors
    };
    const std::vector<Case> cases = {
        {"malformed JSON", "{\"time\": {\"end\": 0.1", "application/json", 400, {}},
        {"empty body", "", "application/json", 400, {}},
        {"not JSON content type", kSmallJob, "text/plain", 415, {}},
        {"form content type", "a=1", "application/x-www-form-urlencoded", 415, {}},
        {"no content type", kSmallJob, "", 415, {}},
        {"unknown key", R"({"time": {"ends": 1}})", "application/json", 422, {"time.ends"}},
        {"unknown top key",
         R"({"preset": "dam-break", "param": {}})",
         "application/json",
         422,
         {"param"}},
        {"wrong type",
         R"({"particle_spacing": "fine"})",
         "application/json",
         422,
         {"particle_spacing"}},
        {"bad enum",
         R"({"kernel": "KF9", "phases": "oil"})",
         "application/json",
         422,
         {"kernel", "phases"}},
        {"out of range",
         R"({"time": {"courant": 5}, "particle_spacing": -1})",
         "application/json",
         422,
         {"time.courant", "particle_spacing"}},
        {"unknown preset", R"({"preset": "tsunami"})", "application/json", 422, {"preset"}},
        {"not an object", "[1, 2]", "application/json", 422, {""}},
        {"too many particles",
         R"({"particle_spacing": 0.001})",
         "application/json",
         422,
         {"particle_spacing"}},
        {"too long a run", R"({"time": {"end": 100}})", "application/json", 422, {"time.end"}},
        {"too many frames",
         R"({"time": {"end": 10}, "output": {"frame_interval": 0.001}})",
         "application/json",
         422,
         {"output.frame_interval"}},
        {"duplicate key",
         R"({"kernel": "KF1", "kernel": "KF2"})",
         "application/json",
         422,
         {"kernel"}},
        {"oversized body",
         "{\"x\": \"" + std::string(70 * 1024, 'a') + "\"}",
         "application/json",
         413,
         {}},
    };
    for (const Case& c : cases) {
        INFO(c.what);
        const HttpResponse r = s.post("/api/jobs", c.body, c.type);
        INFO(r.body);
        CHECK(r.status == c.status);
        CHECK(r.header("content-type") == "application/problem+json");
        CHECK(json_number(r.body, "status") == c.status);
        const std::vector<std::string> named = error_fields(r.body);
        for (const std::string& f : c.fields)
            CHECK(std::find(named.begin(), named.end(), f) != named.end());
    }
    CHECK(job_count(s) == 0);
    CHECK(fs::is_empty(s.data / "jobs"));

    // Ids: unknown ones are 404; path tricks never match a route or reach a file.
    for (const char* path :
         {"/api/jobs/0123456789abcdef", "/api/jobs/..%2F..%2Fetc%2Fpasswd",
          "/api/jobs/../../etc/passwd", "/api/jobs/%2e%2e", "/api/jobs/a.b",
          "/api/jobs/"
          "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa",
          "/api/jobs/..%2Fmps.db/archive", "/api/jobs/x/frames/-1", "/../mps.db",
          "/api/studies/..%2F..", "/api/nothing"}) {
        INFO(path);
        const HttpResponse r = s.get(path);
        CHECK((r.status == 404 || r.status == 400));
        CHECK(!has(r.body, "SQLite format"));
        CHECK(!has(r.body, "root:"));
    }
    const std::string id = create(s);
    CHECK(s.get("/api/jobs/" + id + "/frames/0").status == 404);  // queued: no frame yet
    CHECK(s.get("/api/jobs/" + id + "/frames/99999999999999999999").status == 404);
    CHECK(s.get("/api/jobs/" + id + "/stats?format=xml").status == 422);

    // Query parameters.
    CHECK(s.get("/api/jobs?status=done").status == 422);
    CHECK(s.get("/api/jobs?limit=0").status == 422);
    CHECK(s.get("/api/jobs?limit=abc").status == 422);
    CHECK(s.get("/api/jobs?cursor=-3").status == 422);

    // A full queue: 503 with Retry-After, and nothing added.
    create(s);
    const HttpResponse full = s.post("/api/jobs", kSmallJob);
    CHECK(full.status == 503);
    CHECK(full.header("retry-after") == "30");
    CHECK(full.header("content-type") == "application/problem+json");
    CHECK(job_count(s) == 2);
    // A study that does not fit is refused whole.
    const HttpResponse study =
        s.post("/api/studies", R"({"base": {}, "vary": {"kernel": ["KF1", "KF2"]}})");
    CHECK(study.status == 503);
    CHECK(job_count(s) == 2);
}

TEST_CASE("server: a bearer token guards every request that changes state", "[server][auth]") {
    Service s([](server::ServerConfig& c, jobs::QueueConfig&) { c.token = "s3cret-token"; });
    HttpResponse r = s.post("/api/jobs", kSmallJob);
    CHECK(r.status == 401);
    CHECK(r.header("www-authenticate").rfind("Bearer", 0) == 0);
    CHECK(r.header("content-type") == "application/problem+json");
    CHECK(s.post("/api/jobs", kSmallJob, "application/json",
                 {{"Authorization", "Bearer wrong-token!"}})
              .status == 401);
    CHECK(s.post("/api/jobs", kSmallJob, "application/json", {{"Authorization", "s3cret-token"}})
              .status == 401);
    CHECK(job_count(s) == 0);
    r = s.post("/api/jobs", kSmallJob, "application/json",
               {{"Authorization", "Bearer s3cret-token"}});
    REQUIRE(r.status == 201);
    const std::string id = json_value(r.body, "id");
    CHECK(s.get("/api/jobs/" + id).status == 200);  // reading needs no token
    CHECK(s.get("/api/health").status == 200);
    CHECK(s.del("/api/jobs/" + id).status == 401);
    CHECK(s.post("/api/jobs/" + id + "/cancel", "").status == 401);
    CHECK(s.post("/api/studies", "{}").status == 401);
    wait_for_status(s, id, "succeeded|failed");
    CHECK(s.del("/api/jobs/" + id, {{"Authorization", "Bearer s3cret-token"}}).status == 204);
}

TEST_CASE("server: paging through the job list", "[server]") {
    Service s({}, /*start_workers=*/false);
    std::vector<std::string> ids;
    for (int i = 0; i < 3; ++i) ids.push_back(create(s));
    HttpResponse r = s.get("/api/jobs?limit=2");
    REQUIRE(r.status == 200);
    CHECK(json_value(r.body, "id") == ids[2]);
    const std::string next = json_value(r.body, "next");
    REQUIRE(next != "null");
    r = s.get("/api/jobs?limit=2&cursor=" + next);
    REQUIRE(r.status == 200);
    CHECK(json_value(r.body, "id") == ids[0]);
    CHECK(json_value(r.body, "next") == "null");
    CHECK(json_at(s.get("/api/jobs?status=queued").body, "jobs.1.id") == ids[1]);
    CHECK(json_at(s.get("/api/jobs?status=running").body, "jobs") == "[]");
}

TEST_CASE("server: a job's priority is taken, shown and checked", "[server]") {
    Service s({}, false);  // no workers: the jobs stay queued
    HttpResponse r = s.post("/api/jobs", R"({"preset": "dam-break", "params":
        {"particle_spacing": 0.02, "time": {"end": 0.05}}, "priority": 9})");
    REQUIRE(r.status == 201);
    CHECK(json_value(r.body, "priority") == "9");
    CHECK(json_value(s.get("/api/jobs/" + json_value(r.body, "id")).body, "priority") == "9");
    r = s.post("/api/jobs", R"({"preset": "dam-break", "priority": 1000})");
    CHECK(r.status == 422);
    CHECK(json_value(r.body, "field") == "priority");
    r = s.post("/api/jobs", kSmallJob);
    REQUIRE(r.status == 201);
    CHECK(json_value(r.body, "priority") == "0");
}

TEST_CASE("server: restart repairs a job a crash left running", "[server][recovery]") {
    TempDir dir;
    std::string id, waiting;
    {
        // A server that died mid-run leaves its row 'running' and some stats committed.
        std::string error;
        auto store = jobs::Store::open((dir.path / "mps.db").string(), &error);
        REQUIRE(store);
        jobs::ParseResult p = jobs::parse_job(kSmallJob, Limits{});
        std::vector<jobs::JobRecord> created;
        const jobs::NewJob job{jobs::settings_to_json(p.settings, -1),
                               PointColumns::of(p.settings.output), -1};
        REQUIRE(store->create_jobs({job, job}, 10, &created) == jobs::CreateOutcome::Created);
        id = store->claim_next()->id;
        waiting = created[0].id == id ? created[1].id : created[0].id;
        StatsRow row;
        row.gauges.assign(4, 0.1);
        REQUIRE(store->append_stats(id, 0, {row, row, row}));
    }
    Service s({}, true, dir.path);
    CHECK(s.recovered == 1);
    const std::string job = s.get("/api/jobs/" + id).body;
    CHECK(json_value(job, "status") == "failed");
    CHECK(json_value(job, "error") == "interrupted");
    CHECK(json_number(s.get("/api/jobs/" + id + "/stats").body, "count") == 3);
    // The job that was waiting runs after the restart.
    CHECK(json_value(wait_for_status(s, waiting, "succeeded|failed"), "status") == "succeeded");
}

TEST_CASE("server: a job stopped by a shutdown continues from its checkpoint, same result",
          "[server][recovery]") {
    const std::string body =
        R"({"preset": "dam-break", "params": {"particle_spacing": 0.0146, "time": {"end": 3},
        "output": {"frame_interval": 0.1, "checkpoint_interval": 0.05}}})";
    TempDir dir;
    std::string id;
    const fs::path jobs_dir = dir.path / "jobs";
    {
        Service s({}, true, dir.path);
        id = create(s, body);
        for (int i = 0; i < 3000 && !fs::exists(jobs_dir / id / "checkpoint.prev.bin"); ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        REQUIRE(fs::exists(jobs_dir / id / "checkpoint.prev.bin"));
        REQUIRE(json_value(s.get("/api/jobs/" + id).body, "status") == "running");
    }  // the queue stops: the run is cut off mid-way and the job queued again
    Service again({}, true, dir.path);
    const std::string job = wait_for_status(again, id, "succeeded|failed");
    INFO(job);
    REQUIRE(json_value(job, "status") == "succeeded");
    jobs::ParseResult parsed = jobs::parse_job(body, Limits{});
    REQUIRE(parsed.ok());
    TempDir whole;
    REQUIRE(jobs::run_to_folder(parsed.settings, Limits{}, whole.path.string()).ok);
    std::string a, b, error;
    REQUIRE(jobs::read_whole_file((whole.path / "stats.csv").string(), &a, &error));
    REQUIRE(jobs::read_whole_file((jobs_dir / id / "stats.csv").string(), &b, &error));
    CHECK(a == b);
    const long rows = static_cast<long>(std::count(a.begin(), a.end(), '\n')) - 1;
    CHECK(json_number(again.get("/api/jobs/" + id + "/stats").body, "count") == rows);
}

using mps::test::ServerProcess;

TEST_CASE("server: a real mps-server killed with SIGKILL mid-job loses nothing committed",
          "[server][recovery][process]") {
    // The binary is a dependency of this test executable (server_tests.cmake): missing
    // means the build is broken, not that the test may pass.
    REQUIRE(fs::exists(std::string(MPS_BIN_DIR) + "/mps-server"));
    TempDir dir;
    std::string id, done_id;
    double rows_before = 0;
    {
        ServerProcess p(dir.path);
        REQUIRE(p.port > 0);
        server::HttpClient c("127.0.0.1", p.port);
        HttpResponse r = c.request("POST", "/api/jobs", kSmallJob, "application/json");
        REQUIRE(r.status == 201);
        done_id = json_value(r.body, "id");
        r = c.request("POST", "/api/jobs", kLongJob, "application/json");
        REQUIRE(r.status == 201);
        id = json_value(r.body, "id");
        for (int i = 0; i < 1000; ++i) {
            rows_before = json_number(p.get("/api/jobs/" + id + "/stats").body, "count");
            if (rows_before >= 20) break;
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        REQUIRE(rows_before >= 20);
        const int status = p.stop(SIGKILL);
        CHECK(WIFSIGNALED(status));
    }
    ServerProcess again(dir.path);
    REQUIRE(again.port > 0);
    const std::string job = again.get("/api/jobs/" + id).body;
    CHECK(json_value(job, "status") == "failed");
    CHECK(json_value(job, "error") == "interrupted");
    CHECK(json_number(again.get("/api/jobs/" + id + "/stats").body, "count") >= rows_before);
    CHECK(json_value(again.get("/api/jobs/" + done_id).body, "status") == "succeeded");
    // Still serving: a new job runs to the end.
    server::HttpClient c("127.0.0.1", again.port);
    HttpResponse r = c.request("POST", "/api/jobs", kSmallJob, "application/json");
    REQUIRE(r.status == 201);
    const std::string fresh = json_value(r.body, "id");
    std::string status;
    for (int i = 0; i < 1000 && status != "succeeded"; ++i) {
        status = json_value(again.get("/api/jobs/" + fresh).body, "status");
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    CHECK(status == "succeeded");
    // A clean stop (SIGTERM) exits 0 and the database checks out.
    const int exit_status = again.stop(SIGTERM);
    CHECK(WIFEXITED(exit_status));
    CHECK(WEXITSTATUS(exit_status) == 0);
    std::string error;
    auto store = jobs::Store::open((dir.path / "mps.db").string(), &error);
    REQUIRE(store);
    CHECK(store->integrity_check() == "ok");
}

TEST_CASE("server: a job killed with the server mid-run resumes from its checkpoint on restart",
          "[server][recovery][process]") {
    REQUIRE(fs::exists(std::string(MPS_BIN_DIR) + "/mps-server"));
    const std::string body =
        R"({"preset": "dam-break", "params": {"particle_spacing": 0.0146, "time": {"end": 3},
        "output": {"frame_interval": 0.1, "checkpoint_interval": 0.2}}})";
    TempDir dir;
    std::string id;
    fs::path folder;
    {
        ServerProcess p(dir.path);
        REQUIRE(p.port > 0);
        server::HttpClient c("127.0.0.1", p.port);
        HttpResponse r = c.request("POST", "/api/jobs", body, "application/json");
        REQUIRE(r.status == 201);
        id = json_value(r.body, "id");
        folder = dir.path / "jobs" / id;
        // Killed once a checkpoint exists and the run has gone on past it.
        bool checkpointed = false;
        for (int i = 0; i < 3000 && !checkpointed; ++i) {
            checkpointed = fs::exists(folder / "checkpoint.prev.bin");
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        REQUIRE(checkpointed);
        CHECK(json_value(p.get("/api/jobs/" + id).body, "status") == "running");
        CHECK(WIFSIGNALED(p.stop(SIGKILL)));
    }
    CHECK_FALSE(fs::exists(folder / "result.json"));
    ServerProcess again(dir.path);
    REQUIRE(again.port > 0);
    std::string job, status;
    for (int i = 0; i < 6000 && status != "succeeded" && status != "failed"; ++i) {
        job = again.get("/api/jobs/" + id).body;
        status = json_value(job, "status");
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    INFO(job);
    REQUIRE(status == "succeeded");
    // The oracle: the same job run in one go, in this process.
    jobs::ParseResult parsed = jobs::parse_job(body, Limits{});
    REQUIRE(parsed.ok());
    TempDir whole;
    REQUIRE(jobs::run_to_folder(parsed.settings, Limits{}, whole.path.string()).ok);
    auto slurp = [](const fs::path& f) {
        std::ifstream in(f, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    const std::string expected = slurp(whole.path / "stats.csv");
    CHECK(slurp(folder / "stats.csv") == expected);
    CHECK(slurp(folder / "frames" / "00030.mpsf") == slurp(whole.path / "frames" / "00030.mpsf"));
    const long rows = static_cast<long>(std::count(expected.begin(), expected.end(), '\n')) - 1;
    CHECK(json_number(again.get("/api/jobs/" + id + "/stats").body, "count") == rows);
    CHECK(json_number(again.get("/api/jobs/" + id + "/frames").body, "count") == 31);
}

TEST_CASE("server: concurrent clients polling while a job runs", "[server][concurrency]") {
    Service s;
    const std::string id =
        create(s, R"({"preset": "dam-break", "params": {"particle_spacing": 0.0146,
        "time": {"end": 0.6}}})");
    std::atomic<int> failures{0}, requests{0}, regressions{0};
    std::vector<std::thread> clients;
    for (int c = 0; c < 8; ++c) {
        clients.emplace_back([&, c] {
            server::HttpClient client("127.0.0.1", s.port, c % 2 == 0);
            double last_progress = 0, last_rows = 0;
            for (int i = 0; i < 2000; ++i) {
                const bool stats = i % 4 == 3;
                const HttpResponse r =
                    client.request("GET", "/api/jobs/" + id + (stats ? "/stats" : ""));
                ++requests;
                if (r.status != 200) {
                    ++failures;
                    continue;
                }
                if (stats) {
                    const double rows = json_number(r.body, "count");
                    if (rows < last_rows) ++regressions;
                    last_rows = rows;
                    continue;
                }
                const double progress = json_number(r.body, "progress");
                if (progress < last_progress) ++regressions;
                last_progress = progress;
                const std::string status = json_value(r.body, "status");
                if (status == "succeeded" || status == "failed") break;
            }
        });
    }
    for (std::thread& t : clients) t.join();
    CHECK(failures == 0);
    CHECK(regressions == 0);
    CHECK(requests > 50);
    CHECK(json_value(s.get("/api/jobs/" + id).body, "status") == "succeeded");
}

TEST_CASE("server: a study of kernel x closure gives the Table 3 shape", "[server][study]") {
    Service s([](server::ServerConfig&, jobs::QueueConfig& q) { q.workers = 2; });
    const std::string body =
        R"({"base": {"preset": "dam-break", "params": {"particle_spacing": 0.02,
        "time": {"end": 0.05}}}, "vary": {"kernel": ["KF1", "KF2"],
        "turbulence.model": ["none", "constant", "mixing-length"]}})";
    HttpResponse r = s.post("/api/studies", body);
    INFO(r.body);
    REQUIRE(r.status == 201);
    const std::string sid = json_value(r.body, "id");
    CHECK(r.header("location") == "/api/studies/" + sid);
    CHECK(json_value(r.body, "queued") == "6");
    CHECK(job_count(s) == 6);
    std::string study;
    for (int i = 0; i < 1500; ++i) {
        study = s.get("/api/studies/" + sid).body;
        if (json_value(study, "succeeded") == "6") break;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    CHECK(json_value(study, "succeeded") == "6");
    CHECK(json_at(study, "table.rows_key") == "kernel");
    CHECK(json_at(study, "table.columns_key") == "turbulence.model");
    CHECK(json_at(study, "table.rows") == R"(["KF1","KF2"])");
    CHECK(json_at(study, "table.columns") == R"(["none","constant","mixing-length"])");
    CHECK(json_size(study, "table.cells") == 2);
    CHECK(json_size(study, "table.cells.0") == 3);
    CHECK(json_at(study, "runs.5.values") ==
          R"({"kernel":"KF2","turbulence.model":"mixing-length"})");
    CHECK(json_at(study, "runs.5.stable_until") == "0.05");
    CHECK(json_at(study, "table.cells.1.2.stable_until") == "0.05");
    // Each job carries its combination.
    const std::string first_cell = json_at(study, "table.cells.0.0.job_id");
    CHECK(json_at(s.get("/api/jobs/" + first_cell).body, "study") == sid);

    r = s.post("/api/studies",
               R"({"base": {"time": {"end": -1}}, "vary": {"kernel": ["KF9"], "nope": [1]}})");
    CHECK(r.status == 422);
    CHECK(error_fields(r.body) == std::vector<std::string>{"base.time.end", "vary.nope"});
    r = s.post("/api/studies", R"({"vary": {"kernel": ["KF1", "KF9"]}})");
    CHECK(r.status == 422);
    CHECK(error_fields(r.body) == std::vector<std::string>{"vary.kernel[1]"});
    CHECK(s.post("/api/studies", R"({"vary": {}})").status == 422);
    CHECK(s.post("/api/studies", "{oops").status == 400);
    CHECK(s.get("/api/studies/ffffffffffffffff").status == 404);
    CHECK(job_count(s) == 6);

    // The list: a second study comes first, each with its jobs' counts.
    r = s.post("/api/studies", R"({"base": {"preset": "dam-break", "params": {
        "particle_spacing": 0.02, "time": {"end": 0.01}}}, "vary": {"kernel": ["KF5"]}})");
    REQUIRE(r.status == 201);
    const std::string second = json_value(r.body, "id");
    const std::string list = s.get("/api/studies").body;
    INFO(list);
    REQUIRE(json_size(list, "studies") == 2);
    CHECK(json_at(list, "studies.0.id") == second);  // newest first
    CHECK(json_at(list, "studies.1.id") == sid);
    CHECK(json_at(list, "studies.1.counts.succeeded") == "6");
    CHECK(json_at(list, "studies.1.links.self") == "/api/studies/" + sid);
    const std::string one = s.get("/api/studies?limit=1").body;
    CHECK(json_size(one, "studies") == 1);
    CHECK(json_at(one, "studies.0.id") == second);
    r = s.get("/api/studies?limit=0");
    CHECK(r.status == 422);
    CHECK(error_fields(r.body) == std::vector<std::string>{"limit"});
}

TEST_CASE("server: serves the web folder at /", "[server]") {
    TempDir web;
    {
        std::ofstream(web.path / "index.html") << "<!doctype html><title>mps</title>";
        std::ofstream(web.path / "app.js") << "console.log(1);";
    }
    Service s([&](server::ServerConfig& c, jobs::QueueConfig&) { c.web_dir = web.path.string(); });
    HttpResponse r = s.get("/");
    CHECK(r.status == 200);
    CHECK(r.header("content-type") == "text/html; charset=utf-8");
    CHECK(has(r.body, "<title>mps</title>"));
    r = s.get("/app.js");
    CHECK(r.status == 200);
    CHECK(r.header("content-type") == "text/javascript; charset=utf-8");
    CHECK(s.get("/../mps.db").status >= 400);
    CHECK(s.get("/api/health").status == 200);  // the API still wins over files
}
