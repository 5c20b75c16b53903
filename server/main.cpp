// server/main.cpp: the mps-server program (server layer): reads its flags, opens the
// store, repairs jobs a crash left running, starts the workers and serves HTTP until
// SIGINT or SIGTERM (then running jobs go back to the queue). docs/api.md lists every
// flag with its default.
//
// Environment: MPS_API_TOKEN, when set, is the bearer token that POST and DELETE need
// (set but empty is refused: it would silently turn authentication off).
// --port 0 picks a free port. The first line on stdout is
// "mps-server listening on http://HOST:PORT" once requests are accepted.
#include <arpa/inet.h>
#include <pthread.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>

#include "jobs/queue.hpp"
#include "jobs/runner.hpp"
#include "jobs/storage.hpp"
#include "jobs/store.hpp"
#include "jobs/thread_policy.hpp"
#include "server/http_server.hpp"

#ifndef MPS_VERSION
#define MPS_VERSION "0.0.0"
#endif

namespace fs = std::filesystem;

namespace {

void usage(FILE* f) {
    std::fprintf(f,
                 "usage: mps-server [--host 127.0.0.1] [--port 8080] [--data DIR] [--workers N]\n"
                 "                  [--web DIR] [--log] [--allowed-host NAME ...]\n"
                 "  limits of one job:  [--max-particles N] [--max-end-time S] [--max-frames N]\n"
                 "                      [--max-work PARTICLE_STEPS] [--max-job-seconds S]\n"
                 "                      [--max-job-bytes B]\n"
                 "  the service:        [--max-queued N] [--max-body B] [--max-study-jobs N]\n"
                 "                      [--max-connections N] [--max-data-bytes B]\n"
                 "                      [--min-free-bytes B] [--keep-days D] [--max-jobs N]\n"
                 "  executor:           [--executor local|slurm] [--slurm-partition P]\n"
                 "                      [--slurm-account A] [--sbatch-option OPT ...]\n"
                 "env MPS_API_TOKEN: bearer token required on POST and DELETE\n"
                 "docs/api.md describes each flag and its default.\n");
}

// The web/ folder: --web, else ./web, else the source tree's beside build/bin/.
std::string find_web_dir(const std::string& given, const char* argv0) {
    if (!given.empty()) return given;
    if (fs::is_directory("web")) return "web";
    std::error_code ec;
    const fs::path exe = fs::canonical("/proc/self/exe", ec);
    const fs::path beside = (ec ? fs::path(argv0) : exe).parent_path() / ".." / ".." / "web";
    return fs::is_directory(beside) ? beside.lexically_normal().string() : std::string();
}

bool parse_number(const char* text, double* out) {
    char* end = nullptr;
    *out = std::strtod(text, &end);
    return end != text && *end == '\0';
}

bool is_loopback(const std::string& host) {
    if (host == "localhost") return true;
    in_addr v4{};
    if (inet_pton(AF_INET, host.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
    return host == "::1";
}

// Sockets are file descriptors: take the hard limit (the event loop holds one a client).
int raise_file_limit() {
    rlimit rl{};
    if (getrlimit(RLIMIT_NOFILE, &rl) != 0) return 1024;
    rl.rlim_cur = rl.rlim_max;
    setrlimit(RLIMIT_NOFILE, &rl);
    getrlimit(RLIMIT_NOFILE, &rl);
    return rl.rlim_cur > 1 << 20 ? 1 << 20 : static_cast<int>(rl.rlim_cur);
}

}  // namespace

int main(int argc, char** argv) {
    mps::jobs::ensure_passive_openmp_wait(argv);
    mps::server::ServerConfig config;
    config.version = MPS_VERSION;
    config.limits.max_particles = 200000;
    config.limits.max_end_time = 20.0;
    config.limits.max_frames = 2000;
    config.limits.max_work = 2e10;  // about 9 h at 0.6 M particle-steps/s
    config.limits.max_output_bytes = 4000000000LL;
    double max_job_seconds = 12 * 3600.0;
    mps::jobs::StorageConfig storage_config;
    storage_config.min_free_bytes = 256LL << 20;
    double keep_days = 0;
    long keep_jobs = -1;
    std::string data_dir = "data", web_dir;
    mps::jobs::QueueConfig qc;
    const int cores = std::max(1u, std::thread::hardware_concurrency());
    int workers = std::max(1, cores / 2);
    bool workers_given = false;

    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const bool has_value = i + 1 < argc;
        double v = 0;
        auto number = [&](double lo, double hi) {
            if (!has_value || !parse_number(argv[++i], &v) || v < lo || v > hi) {
                std::fprintf(stderr, "mps-server: %s needs a number in [%g, %g]\n", a.c_str(), lo,
                             hi);
                std::exit(2);
            }
            return v;
        };
        if (a == "--host" && has_value)
            config.host = argv[++i];
        else if (a == "--executor" && has_value) {
            qc.executor = argv[++i];
            if (qc.executor != "local" && qc.executor != "slurm") {
                std::fprintf(stderr, "mps-server: --executor is local or slurm\n");
                return 2;
            }
        } else if (a == "--slurm-partition" && has_value)
            qc.slurm.partition = argv[++i];
        else if (a == "--slurm-account" && has_value)
            qc.slurm.account = argv[++i];
        else if (a == "--sbatch-option" && has_value)
            qc.slurm.sbatch_options.push_back(argv[++i]);
        else if (a == "--port")
            config.port = static_cast<int>(number(0, 65535));
        else if (a == "--data" && has_value)
            data_dir = argv[++i];
        else if (a == "--workers") {
            workers = static_cast<int>(number(1, 256));
            workers_given = true;
        } else if (a == "--web" && has_value)
            web_dir = argv[++i];
        else if (a == "--allowed-host" && has_value)
            config.allowed_hosts.push_back(argv[++i]);
        else if (a == "--max-particles")
            config.limits.max_particles = static_cast<long>(number(1, 1e9));
        else if (a == "--max-end-time")
            config.limits.max_end_time = number(1e-6, 1e6);
        else if (a == "--max-frames")
            config.limits.max_frames = static_cast<long>(number(1, 1e7));
        else if (a == "--max-work")
            config.limits.max_work = number(1, 1e18);
        else if (a == "--max-job-seconds")
            max_job_seconds = number(0, 1e9);
        else if (a == "--max-job-bytes")
            config.limits.max_output_bytes = static_cast<long long>(number(0, 1e18));
        else if (a == "--max-queued")
            config.max_queued = static_cast<long>(number(0, 1e6));
        else if (a == "--max-body")
            config.max_body = static_cast<std::size_t>(number(64, 1e9));
        else if (a == "--max-study-jobs")
            config.max_study_jobs = static_cast<std::size_t>(number(1, 1e4));
        else if (a == "--max-connections")
            config.max_connections = static_cast<int>(number(8, 1e6));
        else if (a == "--max-data-bytes")
            storage_config.max_data_bytes = static_cast<long long>(number(0, 1e18));
        else if (a == "--min-free-bytes")
            storage_config.min_free_bytes = static_cast<long long>(number(0, 1e18));
        else if (a == "--keep-days")
            keep_days = number(0, 1e5);
        else if (a == "--max-jobs")
            keep_jobs = static_cast<long>(number(0, 1e9));
        else if (a == "--log")
            config.access_log = true;
        else if (a == "--help" || a == "-h") {
            usage(stdout);
            return 0;
        } else {
            std::fprintf(stderr, "mps-server: unexpected argument '%s'\n", a.c_str());
            usage(stderr);
            return 2;
        }
    }
    if (const char* token = std::getenv("MPS_API_TOKEN")) {
        if (!*token) {
            std::fprintf(stderr,
                         "mps-server: MPS_API_TOKEN is set but empty; set a token, or "
                         "unset the variable to run without one\n");
            return 2;
        }
        config.token = token;
    }
    if (config.token.empty() && !is_loopback(config.host))
        std::fprintf(stderr,
                     "mps-server: WARNING: listening on %s without MPS_API_TOKEN: anyone "
                     "who can reach this address can submit, cancel and delete jobs\n",
                     config.host.c_str());
    config.web_dir = find_web_dir(web_dir, argv[0]);
    config.max_connections = std::min(config.max_connections, raise_file_limit() - 64);

    std::error_code ec;
    fs::create_directories(fs::path(data_dir) / "jobs", ec);
    if (ec) {
        std::fprintf(stderr, "mps-server: cannot create %s/jobs: %s\n", data_dir.c_str(),
                     ec.message().c_str());
        return 1;
    }
    std::string error;
    auto store = mps::jobs::Store::open((fs::path(data_dir) / "mps.db").string(), &error);
    if (!store) {
        std::fprintf(stderr, "mps-server: %s/mps.db: %s\n", data_dir.c_str(), error.c_str());
        return 1;
    }
    // Jobs a crash left running: queued again where their folder has a usable checkpoint
    // (the run continues from it, docs/reliability.md), else failed "interrupted". A job
    // resumed after kMaxRecoveries crashes is not resumed again: it may be what crashes.
    long resumed = 0;
    const fs::path jobs_dir = fs::path(data_dir) / "jobs";
    const long failed = store->recover_interrupted(
        [&](const std::string& id) {
            const std::string dir = (jobs_dir / id).string();
            // A Slurm job runs on without the server: attach to it again (or settle it).
            if (qc.executor == "slurm" && fs::exists(fs::path(dir) / "job.sh")) return true;
            return mps::jobs::can_resume(dir) && mps::jobs::count_recovery(dir);
        },
        &resumed);
    if (resumed)
        std::fprintf(stderr,
                     "mps-server: %ld job(s) left running by a crash resume from their "
                     "checkpoints\n",
                     resumed);
    if (failed)
        std::fprintf(stderr,
                     "mps-server: %ld job(s) left running by a crash marked failed "
                     "(\"interrupted\": no usable checkpoint)\n",
                     failed);
    storage_config.data_dir = data_dir;
    storage_config.max_job_bytes = config.limits.max_output_bytes;
    mps::jobs::Storage storage(storage_config);
    config.storage = &storage;

    // Signals go to one thread, which stops the server; the others never see them.
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);
    signal(SIGPIPE, SIG_IGN);

    // Under Slurm a worker only follows a batch job: many may be in flight at once.
    if (qc.executor == "slurm" && !workers_given) workers = 32;
    qc.jobs_dir = fs::absolute(fs::path(data_dir) / "jobs").string();
    {
        std::error_code self_ec;
        qc.slurm.mps_run =
            (fs::read_symlink("/proc/self/exe", self_ec).parent_path() / "mps-run").string();
    }
    if (qc.executor == "slurm") {
        std::string why;
        if (!mps::jobs::slurm_answers(&why))
            std::fprintf(stderr,
                         "mps-server: warning: Slurm does not answer (%s); jobs will fail "
                         "with sbatch's message until it does\n",
                         why.c_str());
    }
    qc.workers = workers;
    qc.threads_per_job = std::max(1, cores / workers);
    qc.storage = &storage;
    qc.max_job_seconds = max_job_seconds;
    qc.max_work_at_run = 2 * config.limits.max_work;
    qc.keep_days = keep_days;
    qc.keep_finished = keep_jobs;
    mps::jobs::JobQueue queue(*store, qc);
    mps::server::HttpServer http(config, *store, queue);
    const int port = http.bind();
    if (port < 0) {
        std::fprintf(stderr, "mps-server: %s\n", http.error().c_str());
        return 1;
    }
    queue.start();
    std::thread waiter([&] {
        int sig = 0;
        sigwait(&signals, &sig);
        std::fprintf(stderr, "mps-server: signal %d, stopping\n", sig);
        queue.begin_stop();  // running jobs stop at their next step; waits return
        http.stop();
    });
    waiter.detach();
    std::printf("mps-server listening on http://%s:%d\n", config.host.c_str(), port);
    std::fflush(stdout);
    std::fprintf(stderr, "mps-server: data %s, %d worker(s) x %d thread(s), web %s%s\n",
                 data_dir.c_str(), qc.workers, qc.threads_per_job,
                 config.web_dir.empty() ? "(none)" : config.web_dir.c_str(),
                 config.token.empty() ? "" : ", bearer token required");
    const bool ok = http.listen();
    queue.stop();
    return ok ? 0 : 1;
}
