// server/main.cpp: the mps-server program (server layer): reads its flags, opens the
// store, repairs jobs a crash left running, starts the workers and serves HTTP until
// SIGINT or SIGTERM (then running jobs go back to the queue).
//
//   mps-server [--host 127.0.0.1] [--port 8080] [--data DIR] [--workers N] [--web DIR]
//              [--max-particles N] [--max-end-time S] [--max-frames N]
//              [--max-queued N] [--max-body BYTES] [--max-study-jobs N] [--log]
//
// Environment: MPS_API_TOKEN, when set, is the bearer token that POST and DELETE need.
// --port 0 picks a free port. The first line on stdout is
// "mps-server listening on http://HOST:PORT" once requests are accepted.
#include <pthread.h>
#include <signal.h>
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

#include "http_server.hpp"
#include "queue.hpp"
#include "store.hpp"

#ifndef MPS_VERSION
#define MPS_VERSION "0.0.0"
#endif

namespace fs = std::filesystem;

namespace {

void usage(FILE* f) {
    std::fprintf(f,
                 "usage: mps-server [--host 127.0.0.1] [--port 8080] [--data DIR] [--workers N]\n"
                 "                  [--web DIR] [--max-particles N] [--max-end-time S]\n"
                 "                  [--max-frames N] [--max-queued N] [--max-body BYTES]\n"
                 "                  [--max-study-jobs N] [--log]\n"
                 "env MPS_API_TOKEN: bearer token required on POST and DELETE\n");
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

}  // namespace

int main(int argc, char** argv) {
    mps::server::ServerConfig config;
    config.version = MPS_VERSION;
    config.limits.max_particles = 200000;
    config.limits.max_end_time = 20.0;
    config.limits.max_frames = 2000;
    std::string data_dir = "data", web_dir;
    const int cores = std::max(1u, std::thread::hardware_concurrency());
    int workers = std::max(1, cores / 2);

    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const bool has_value = i + 1 < argc;
        double v = 0;
        auto number = [&](double lo, double hi) {
            if (!has_value || !parse_number(argv[++i], &v) || v < lo || v > hi) {
                std::fprintf(stderr, "mps-server: %s needs a number in [%g, %g]\n", a.c_str(), lo, hi);
                std::exit(2);
            }
            return v;
        };
        if (a == "--host" && has_value) config.host = argv[++i];
        else if (a == "--port") config.port = static_cast<int>(number(0, 65535));
        else if (a == "--data" && has_value) data_dir = argv[++i];
        else if (a == "--workers") workers = static_cast<int>(number(1, 256));
        else if (a == "--web" && has_value) web_dir = argv[++i];
        else if (a == "--max-particles") config.limits.max_particles = static_cast<long>(number(1, 1e9));
        else if (a == "--max-end-time") config.limits.max_end_time = number(1e-6, 1e6);
        else if (a == "--max-frames") config.limits.max_frames = static_cast<long>(number(1, 1e7));
        else if (a == "--max-queued") config.max_queued = static_cast<long>(number(0, 1e6));
        else if (a == "--max-body") config.max_body = static_cast<std::size_t>(number(64, 1e9));
        else if (a == "--max-study-jobs") config.max_study_jobs = static_cast<std::size_t>(number(1, 1e4));
        else if (a == "--log") config.access_log = true;
        else if (a == "--help" || a == "-h") { usage(stdout); return 0; }
        else {
            std::fprintf(stderr, "mps-server: unexpected argument '%s'\n", a.c_str());
            usage(stderr);
            return 2;
        }
    }
    if (const char* token = std::getenv("MPS_API_TOKEN")) config.token = token;
    config.web_dir = find_web_dir(web_dir, argv[0]);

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
        std::fprintf(stderr, "mps-server: %s\n", error.c_str());
        return 1;
    }
    if (const long n = store->recover_interrupted())
        std::fprintf(stderr, "mps-server: %ld job(s) left running by a crash marked failed "
                             "(\"interrupted\")\n", n);

    // Signals go to one thread, which stops the server; the others never see them.
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);
    signal(SIGPIPE, SIG_IGN);

    mps::jobs::QueueConfig qc;
    qc.jobs_dir = (fs::path(data_dir) / "jobs").string();
    qc.workers = workers;
    qc.threads_per_job = std::max(1, cores / workers);
    mps::jobs::JobQueue queue(*store, qc);
    mps::server::HttpServer http(config, *store, queue);
    const int port = http.bind();
    if (port < 0) {
        std::fprintf(stderr, "mps-server: cannot listen on %s:%d\n", config.host.c_str(), config.port);
        return 1;
    }
    queue.start();
    std::atomic<bool> serving_done{false};
    std::thread waiter([&] {
        int sig = 0;
        sigwait(&signals, &sig);
        std::fprintf(stderr, "mps-server: signal %d, stopping\n", sig);
        // A signal that comes before listen() has started still stops it.
        while (!serving_done && !http.is_running())
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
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
    serving_done = true;
    queue.stop();
    return ok ? 0 : 1;
}
