// tests/server_process.hpp: a real mps-server process on a free port, for the tests that
// kill it (SIGKILL, SIGTERM) and start it again on the same data folder (test_server.cpp,
// test_slurm.cpp). The port is read from its first line, "mps-server listening on
// http://127.0.0.1:PORT".
#pragma once

#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "server/http_client.hpp"
#include "tests/json_probe.hpp"

namespace mps::test {

struct ServerProcess {
    pid_t pid = -1;
    int port = -1;
    int stop_signal = SIGKILL;  // what the destructor sends
    // mps-server --port 0 --data DATA, then args; SLURM_CONF set when slurm_conf is given.
    explicit ServerProcess(const std::filesystem::path& data,
                           const std::vector<std::string>& args = {"--workers", "1"},
                           const char* slurm_conf = nullptr) {
        const std::string bin = std::string(MPS_BIN_DIR) + "/mps-server";
        std::vector<std::string> argv = {"mps-server", "--port", "0", "--data", data.string()};
        argv.insert(argv.end(), args.begin(), args.end());
        std::vector<char*> c_argv;
        for (std::string& a : argv) c_argv.push_back(a.data());
        c_argv.push_back(nullptr);
        int out[2];
        REQUIRE(pipe(out) == 0);
        pid = fork();
        REQUIRE(pid >= 0);
        if (pid == 0) {
            dup2(out[1], STDOUT_FILENO);
            close(out[0]);
            close(out[1]);
            if (slurm_conf) setenv("SLURM_CONF", slurm_conf, 1);
            execv(bin.c_str(), c_argv.data());
            _exit(127);
        }
        close(out[1]);
        FILE* f = fdopen(out[0], "r");
        char line[256] = {0};
        if (f && std::fgets(line, sizeof line, f)) {
            const char* colon = std::strrchr(line, ':');
            if (colon) port = std::atoi(colon + 1);
        }
        if (f) std::fclose(f);
    }
    int stop(int sig) {
        int status = 0;
        if (pid > 0) {
            kill(pid, sig);
            waitpid(pid, &status, 0);
            pid = -1;
        }
        return status;
    }
    ~ServerProcess() { stop(stop_signal); }
    ServerProcess(const ServerProcess&) = delete;
    ServerProcess& operator=(const ServerProcess&) = delete;

    server::HttpResponse get(const std::string& path) {
        return server::HttpClient("127.0.0.1", port).request("GET", path);
    }
    std::string body(const std::string& path) { return get(path).body; }
    server::HttpResponse post(const std::string& path, const std::string& body_text) {
        return server::HttpClient("127.0.0.1", port)
            .request("POST", path, body_text, "application/json");
    }
    // The job once its status is one of wanted ("succeeded|failed"), or as it is when
    // seconds have passed.
    std::string wait_for_status(const std::string& id, const std::string& wanted,
                                double seconds = 240) {
        std::string job;
        const auto end = std::chrono::steady_clock::now() +
                         std::chrono::milliseconds(static_cast<long>(seconds * 1000));
        while (std::chrono::steady_clock::now() < end) {
            job = body("/api/jobs/" + id);
            const std::string status = json_value(job, "status");
            if (!status.empty() && wanted.find(status) != std::string::npos) return job;
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        return job;
    }
};

}  // namespace mps::test
