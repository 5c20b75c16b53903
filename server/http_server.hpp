// server/http_server.hpp: the HTTP layer of mps-server (server layer: routing, status
// codes and headers only; jobs/ does the work, params.hpp writes every JSON body).
// http_server.cpp is the only translation unit that includes httplib.h; this header
// does not, so it also offers the small HTTP client that the tests and the load tool use.
//
//   mps::server::HttpServer http(config, store, queue);
//   int port = http.bind();     // config.port 0: the OS picks a free port
//   http.listen();              // serves until stop() (from another thread)
#pragma once

#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "queue.hpp"
#include "settings.hpp"
#include "store.hpp"

namespace mps::server {

struct ServerConfig {
    std::string host = "127.0.0.1";
    int port = 8080;                // 0: any free port
    std::string web_dir;            // served at "/" when not empty
    Limits limits;                  // largest run accepted (422 beyond)
    long max_queued = 64;           // 503 + Retry-After beyond
    std::size_t max_body = 1 << 20; // bytes; 413 beyond
    std::size_t max_study_jobs = 64;
    std::string token;              // when set, POST and DELETE need "Bearer <token>"
    std::string version = "0.0.0";
    int http_threads = 4;
    bool access_log = false;        // one line a request on stderr
};

class HttpServer {
public:
    HttpServer(ServerConfig config, jobs::Store& store, jobs::JobQueue& queue);
    ~HttpServer();
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    // Binds to config.host:config.port. Returns the port, or -1 on failure.
    int bind();
    // Serves on the bound socket until stop(). False if not bound or on a socket error.
    bool listen();
    void stop();
    bool is_running() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// ---- a small client (tests, load tool) ---------------------------------------------

struct HttpResponse {
    int status = 0;      // 0: no response (error says why)
    std::string body;
    std::multimap<std::string, std::string> headers;  // names lowercased
    std::string error;
    std::string header(const std::string& lowercase_name) const;
};

using HeaderList = std::vector<std::pair<std::string, std::string>>;

class HttpClient {
public:
    HttpClient(const std::string& host, int port, bool keep_alive = false);
    ~HttpClient();
    HttpClient(const HttpClient&) = delete;
    HttpClient& operator=(const HttpClient&) = delete;

    // method: GET, POST, DELETE, PUT, PATCH. content_type empty: no Content-Type header.
    HttpResponse request(const std::string& method, const std::string& path,
                         const std::string& body = "", const std::string& content_type = "",
                         const HeaderList& headers = {});

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace mps::server
