// server/http_server.cpp: see http_server.hpp (server layer; the only translation unit
// that includes httplib.h). Handlers check the request, call the store or the queue,
// and answer with params.hpp's JSON texts; every error is application/problem+json.
#include "http_server.hpp"

#include <httplib.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "frames.hpp"
#include "params.hpp"
#include "tar.hpp"

namespace mps::server {
namespace fs = std::filesystem;
using httplib::Request;
using httplib::Response;
using mps::FieldError;

namespace {

const char* const kJson = "application/json";
const char* const kProblem = "application/problem+json";
const char* const kId = "([A-Za-z0-9_-]{1,64})";  // ids in paths; others never match a route

const char* reason(int status) {
    switch (status) {
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 409: return "Conflict";
    case 413: return "Payload Too Large";
    case 415: return "Unsupported Media Type";
    case 422: return "Unprocessable Content";
    case 500: return "Internal Server Error";
    case 503: return "Service Unavailable";
    default: return status >= 500 ? "Server Error" : "Client Error";
    }
}

void problem(Response& res, int status, const std::string& detail,
             const std::vector<FieldError>& errors = {}) {
    res.status = status;
    res.set_content(jobs::problem_to_json(status, reason(status), detail, errors), kProblem);
}

void json(Response& res, int status, const std::string& body) {
    res.status = status;
    res.set_header("Cache-Control", "no-store");
    res.set_content(body, kJson);
}

std::string lower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

// application/json, or any +json type, with or without parameters (charset=utf-8).
bool is_json_type(const std::string& content_type) {
    std::string media = lower(content_type.substr(0, content_type.find(';')));
    media.erase(std::remove_if(media.begin(), media.end(),
                               [](unsigned char c) { return std::isspace(c); }),
                media.end());
    return media == kJson || (media.size() > 5 && media.compare(media.size() - 5, 5, "+json") == 0);
}

// Compares in a time that depends on the length only (not on where they differ).
bool equal_constant_time(const std::string& a, const std::string& b) {
    if (a.size() != b.size()) return false;
    unsigned char diff = 0;
    for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
    return diff == 0;
}

// A non-negative integer of at most 18 digits, or -1.
long long parse_count(const std::string& s) {
    if (s.empty() || s.size() > 18) return -1;
    long long v = 0;
    for (char c : s) {
        if (c < '0' || c > '9') return -1;
        v = v * 10 + (c - '0');
    }
    return v;
}

// ?limit= of a list: 50 by default, else an integer in [1, 200] (an error added if not).
int list_limit(const httplib::Request& req, std::vector<FieldError>& errors) {
    if (!req.has_param("limit")) return 50;
    const long long limit = parse_count(req.get_param_value("limit"));
    if (limit >= 1 && limit <= 200) return static_cast<int>(limit);
    errors.push_back({"limit", "must be an integer in [1, 200]"});
    return 0;
}

bool read_whole(const std::string& path, std::string* out) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return false;
    std::ostringstream ss;
    ss << in.rdbuf();
    *out = ss.str();
    return static_cast<bool>(in) || in.eof();
}

// Streams a file with its size known up front; 404 if it cannot be opened.
void send_file(Response& res, const std::string& path, const std::string& mime,
               const std::string& download_name) {
    auto in = std::make_shared<std::ifstream>(path, std::ios::binary);
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    if (!*in || ec) return problem(res, 404, "file not found");
    res.status = 200;
    if (!download_name.empty())
        res.set_header("Content-Disposition", "inline; filename=\"" + download_name + "\"");
    res.set_content_provider(
        static_cast<std::size_t>(size), mime,
        [in](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
            char buf[64 * 1024];
            in->clear();
            in->seekg(static_cast<std::streamoff>(offset));
            const std::size_t want = std::min(length, sizeof buf);
            in->read(buf, static_cast<std::streamsize>(want));
            const auto got = static_cast<std::size_t>(in->gcount());
            return got > 0 && sink.write(buf, got);
        });
}

}  // namespace

// ---- the server ----------------------------------------------------------------------

struct HttpServer::Impl {
    ServerConfig config;
    jobs::Store& store;
    jobs::JobQueue& queue;
    httplib::Server svr;
    bool bound = false;
    int listen_fd = -1;  // the listening socket, to raise httplib's backlog of 5

    Impl(ServerConfig c, jobs::Store& s, jobs::JobQueue& q)
        : config(std::move(c)), store(s), queue(q) {}

    using Handler = std::function<void(const Request&, Response&)>;

    // Never lets an exception out of a handler.
    Handler guarded(Handler h) {
        return [h = std::move(h)](const Request& req, Response& res) {
            try {
                h(req, res);
            } catch (const std::exception& e) {
                problem(res, 500, std::string("internal error: ") + e.what());
            } catch (...) {
                problem(res, 500, "internal error");
            }
        };
    }

    // The job named by the first path match, or a 404 answered.
    std::optional<jobs::JobRecord> find_job(const Request& req, Response& res) {
        const std::string id = req.matches[1];
        auto job = store.get_job(id);
        if (!job) problem(res, 404, "no job with id '" + id + "'");
        return job;
    }

    using BodyHandler = std::function<void(const Request&, Response&, const std::string& body)>;

    // A POST route that reads its body itself: httplib would otherwise wait for a body
    // that a request without Content-Length (curl -X POST) never sends. json_body: the
    // body must be JSON (415 before anything is read) of at most max_body bytes (413).
    void post(const std::string& pattern, bool json_body, BodyHandler h) {
        svr.Post(pattern, [this, json_body, h = std::move(h)](const Request& req, Response& res,
                                                              const httplib::ContentReader& reader) {
            guarded([&](const Request&, Response&) {
                if (json_body && !is_json_type(req.get_header_value("Content-Type"))) {
                    res.set_header("Connection", "close");  // the unread body stays unread
                    return problem(res, 415, "the body must be JSON, sent with Content-Type: "
                                             "application/json");
                }
                std::string body;
                const bool has_body =
                    req.has_header("Content-Length") ||
                    lower(req.get_header_value("Transfer-Encoding")).find("chunked") != std::string::npos;
                bool too_large = false;
                if (has_body && !reader([&](const char* data, std::size_t n) {
                        if (body.size() + n > config.max_body) return !(too_large = true);
                        body.append(data, n);
                        return true;
                    })) {
                    res.set_header("Connection", "close");
                    if (too_large || res.status == 413)
                        return problem(res, 413, "the request body is larger than the server "
                                                 "accepts (" + std::to_string(config.max_body) + " bytes)");
                    return problem(res, 400, "cannot read the request body");
                }
                h(req, res, body);
            })(req, res);
        });
    }

    void setup();
    void routes_jobs();
    void routes_files();
    void routes_studies();
};

void HttpServer::Impl::setup() {
    const int threads = std::max(1, config.http_threads);
    svr.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    svr.set_payload_max_length(config.max_body);
    svr.set_read_timeout(10, 0);
    svr.set_write_timeout(30, 0);
    // One response a connection. A pool thread serves a connection for as long as it
    // is kept alive, so 100 persistent clients would queue behind 4 threads (p99 of
    // seconds, measured); closing after each response keeps every client's wait short.
    svr.set_keep_alive_max_count(1);
    // SO_REUSEADDR only: httplib's default SO_REUSEPORT would let a second server
    // share the port silently.
    svr.set_socket_options([this](int sock) {
        int yes = 1;
        setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
        listen_fd = sock;
    });

    // Bearer token on every request that changes state.
    svr.set_pre_routing_handler([this](const Request& req, Response& res) {
        const bool changes = req.method != "GET" && req.method != "HEAD" && req.method != "OPTIONS";
        if (!changes || config.token.empty()) return httplib::Server::HandlerResponse::Unhandled;
        if (equal_constant_time(req.get_header_value("Authorization"), "Bearer " + config.token))
            return httplib::Server::HandlerResponse::Unhandled;
        res.set_header("WWW-Authenticate", "Bearer realm=\"mps\"");
        problem(res, 401, "this request needs an Authorization: Bearer <token> header");
        return httplib::Server::HandlerResponse::Handled;
    });
    // Statuses httplib sets itself (404 no route, 413 body too large, 400 bad request
    // line) get a problem body too.
    svr.set_error_handler(httplib::Server::HandlerWithResponse([](const Request& req, Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        std::string detail = "request failed";
        if (res.status == 404) detail = "no such resource: " + req.path;
        if (res.status == 413) detail = "the request body is larger than the server accepts";
        problem(res, res.status, detail);
        return httplib::Server::HandlerResponse::Handled;
    }));
    svr.set_exception_handler([](const Request&, Response& res, std::exception_ptr) {
        problem(res, 500, "internal error");
    });
    if (config.access_log)
        svr.set_logger([](const Request& req, const Response& res) {
            std::fprintf(stderr, "%s %s %d\n", req.method.c_str(), req.path.c_str(), res.status);
        });

    svr.Get("/api/health", guarded([this](const Request&, Response& res) {
        jobs::HealthInfo h;
        h.queued = store.count_status("queued");
        h.running = queue.running();
        h.workers = queue.workers();
        h.version = config.version;
        json(res, 200, jobs::health_to_json(h));
    }));
    svr.Get("/api/presets", guarded([](const Request&, Response& res) {
        json(res, 200, jobs::presets_to_json(-1));
    }));
    svr.Get("/api/openapi.json", guarded([this](const Request&, Response& res) {
        json(res, 200, jobs::openapi_json(config.version));
    }));
    routes_jobs();
    routes_files();
    routes_studies();

    if (!config.web_dir.empty() && fs::is_directory(config.web_dir)) {
        svr.set_file_extension_and_mimetype_mapping("mjs", "text/javascript");
        svr.set_file_extension_and_mimetype_mapping("js", "text/javascript");
        svr.set_file_extension_and_mimetype_mapping("wasm", "application/wasm");
        svr.set_file_extension_and_mimetype_mapping("map", kJson);
        svr.set_file_extension_and_mimetype_mapping("mpsf", "application/octet-stream");
        svr.set_file_extension_and_mimetype_mapping("vtp", "application/xml");
        svr.set_mount_point("/", config.web_dir);
    }
}

void HttpServer::Impl::routes_jobs() {
    post("/api/jobs", true, [this](const Request&, Response& res, const std::string& body) {
        const jobs::ParseResult parsed = jobs::parse_job(body, config.limits);
        if (parsed.syntax_error) return problem(res, 400, parsed.errors.front().message);
        if (!parsed.ok())
            return problem(res, 422, "invalid parameters: see errors", parsed.errors);
        std::vector<jobs::JobRecord> created;
        switch (queue.submit({parsed.settings}, config.max_queued, &created)) {
        case jobs::CreateOutcome::QueueFull:
            res.set_header("Retry-After", "30");
            return problem(res, 503, "the queue is full (" + std::to_string(config.max_queued) +
                                         " jobs waiting); retry later");
        case jobs::CreateOutcome::Error:
            return problem(res, 500, "cannot store the job: " + store.last_error());
        case jobs::CreateOutcome::Created: break;
        }
        if (created.empty()) return problem(res, 500, "the job was stored but cannot be read back");
        res.set_header("Location", "/api/jobs/" + created.front().id);
        json(res, 201, jobs::job_to_json(created.front()));
    });

    svr.Get("/api/jobs", guarded([this](const Request& req, Response& res) {
        std::vector<FieldError> errors;
        const std::string status = req.get_param_value("status");
        static const char* const kStatuses[] = {"queued", "running", "succeeded", "failed",
                                                "cancelled"};
        if (!status.empty() && std::find(std::begin(kStatuses), std::end(kStatuses), status) ==
                                   std::end(kStatuses))
            errors.push_back({"status", "must be one of queued, running, succeeded, failed, "
                                        "cancelled"});
        const int limit = list_limit(req, errors);
        long long cursor = 0;
        if (req.has_param("cursor")) {
            cursor = parse_count(req.get_param_value("cursor"));
            if (cursor < 1) errors.push_back({"cursor", "must be the next value of a previous page"});
        }
        if (!errors.empty()) return problem(res, 422, "invalid query parameters", errors);
        json(res, 200, jobs::job_page_to_json(store.list_jobs(status, limit, cursor)));
    }));

    svr.Get(std::string("/api/jobs/") + kId, guarded([this](const Request& req, Response& res) {
        if (auto job = find_job(req, res)) json(res, 200, jobs::job_to_json(*job));
    }));

    post(std::string("/api/jobs/") + kId + "/cancel", false,
         [this](const Request& req, Response& res, const std::string&) {
        const std::string id = req.matches[1];
        std::optional<jobs::JobRecord> job;
        switch (queue.cancel(id, &job)) {
        case jobs::CancelOutcome::NotFound: return problem(res, 404, "no job with id '" + id + "'");
        case jobs::CancelOutcome::AlreadyFinished:
            return problem(res, 409, "the job has already finished (status " +
                                         (job ? job->status : std::string("?")) + ")");
        case jobs::CancelOutcome::Error:
            return problem(res, 500, "cannot cancel: " + store.last_error());
        case jobs::CancelOutcome::Cancelled: break;
        }
        if (!job) return problem(res, 500, "the job vanished while being cancelled");
        json(res, 200, jobs::job_to_json(*job));
    });

    svr.Delete(std::string("/api/jobs/") + kId, guarded([this](const Request& req, Response& res) {
        const std::string id = req.matches[1];
        std::string error;
        switch (queue.remove(id, &error)) {
        case jobs::DeleteOutcome::NotFound: return problem(res, 404, "no job with id '" + id + "'");
        case jobs::DeleteOutcome::Error: return problem(res, 500, error);
        case jobs::DeleteOutcome::Deleted: res.status = 204; return;
        }
    }));

    svr.Get(std::string("/api/jobs/") + kId + "/stats", guarded([this](const Request& req, Response& res) {
        const std::string format = req.has_param("format") ? req.get_param_value("format") : "json";
        if (format != "json" && format != "csv")
            return problem(res, 422, "invalid query parameters",
                           {{"format", "must be \"json\" or \"csv\""}});
        auto job = find_job(req, res);
        if (!job) return;
        const jobs::StatsTable table = store.stats(job->id);
        if (format == "json") return json(res, 200, jobs::stats_to_json(table));
        std::string csv;
        const std::vector<std::string> names = jobs::stats_column_names(table.gauges);
        for (std::size_t i = 0; i < names.size(); ++i) csv += (i ? "," : "") + names[i];
        csv += "\n";
        for (const StatsRow& row : table.rows) csv += jobs::format_stats_row(row);
        res.status = 200;
        res.set_header("Content-Disposition", "inline; filename=\"" + job->id + "-stats.csv\"");
        res.set_content(csv, "text/csv; charset=utf-8");
    }));
}

void HttpServer::Impl::routes_files() {
    svr.Get(std::string("/api/jobs/") + kId + "/frames", guarded([this](const Request& req, Response& res) {
        auto job = find_job(req, res);
        if (!job) return;
        jobs::FrameListing listing;
        listing.times = store.frame_times(job->id);
        jobs::Frame first;
        if (!listing.times.empty() &&
            jobs::read_mpsf((fs::path(queue.job_dir(job->id)) / "frames" / jobs::frame_file_name(0)).string(),
                            &first, nullptr) &&
            first.size() > 0) {
            const auto [xmin, xmax] = std::minmax_element(first.x.begin(), first.x.end());
            const auto [zmin, zmax] = std::minmax_element(first.z.begin(), first.z.end());
            listing.bounds = jobs::FrameListing::Bounds{*xmin, *xmax, *zmin, *zmax};
            listing.particles = static_cast<long>(first.size());
        }
        json(res, 200, jobs::frames_to_json(listing));
    }));

    // Frame k as .mpsf, or (suffix .vtp) as VTK XML.
    auto frame = [this](bool vtp) {
        return guarded([this, vtp](const Request& req, Response& res) {
            auto job = find_job(req, res);
            if (!job) return;
            const long long k = parse_count(req.matches[2]);
            const long long count = static_cast<long long>(store.frame_times(job->id).size());
            if (k < 0 || k >= count)
                return problem(res, 404, "no frame " + std::string(req.matches[2]) + " (the job has " +
                                             std::to_string(count) + " frames so far)");
            const std::string name = vtp ? jobs::vtp_file_name(long(k)) : jobs::frame_file_name(long(k));
            send_file(res, (fs::path(queue.job_dir(job->id)) / "frames" / name).string(),
                      vtp ? "application/xml" : "application/octet-stream", job->id + "-" + name);
        });
    };
    svr.Get(std::string("/api/jobs/") + kId + "/frames/([0-9]{1,18})", frame(false));
    svr.Get(std::string("/api/jobs/") + kId + "/frames/([0-9]{1,18})\\.vtp", frame(true));

    // A ustar of the job's files, entries under "<id>/", streamed a file at a time (each
    // file is read whole when its turn comes, so a running job gives whole files).
    svr.Get(std::string("/api/jobs/") + kId + "/archive", guarded([this](const Request& req, Response& res) {
        auto job = find_job(req, res);
        if (!job) return;
        const fs::path dir = queue.job_dir(job->id);
        auto names = std::make_shared<std::vector<std::string>>();
        for (const char* name : {"params.json", "result.json", "stats.csv", "frames.pvd"})
            if (fs::is_regular_file(dir / name)) names->push_back(name);
        std::vector<std::string> vtps;
        std::error_code ec;
        for (const auto& entry : fs::directory_iterator(dir / "frames", ec))
            if (entry.path().extension() == ".vtp") vtps.push_back("frames/" + entry.path().filename().string());
        std::sort(vtps.begin(), vtps.end());
        names->insert(names->end(), vtps.begin(), vtps.end());
        auto next = std::make_shared<std::size_t>(0);
        const std::string prefix = job->id + "/";
        res.status = 200;
        res.set_header("Content-Disposition", "attachment; filename=\"" + job->id + ".tar\"");
        res.set_chunked_content_provider(
            "application/x-tar",
            [names, next, dir, prefix](std::size_t, httplib::DataSink& sink) {
                while (*next < names->size()) {
                    const std::string& name = (*names)[(*next)++];
                    std::string data;
                    if (!read_whole((dir / name).string(), &data)) continue;  // deleted meanwhile
                    const std::string header = jobs::tar_header(prefix + name, data.size(), std::time(nullptr));
                    if (header.empty()) continue;
                    const std::string pad = jobs::tar_padding(data.size());
                    return sink.write(header.data(), header.size()) &&
                           sink.write(data.data(), data.size()) && sink.write(pad.data(), pad.size());
                }
                const std::string end = jobs::tar_end();
                if (!sink.write(end.data(), end.size())) return false;
                sink.done();
                return true;
            });
    }));
}

void HttpServer::Impl::routes_studies() {
    post("/api/studies", true, [this](const Request&, Response& res, const std::string& body) {
        const jobs::StudyRequest study = jobs::parse_study(body, config.limits, config.max_study_jobs);
        if (study.syntax_error) return problem(res, 400, study.errors.front().message);
        if (!study.ok()) return problem(res, 422, "invalid study: see errors", study.errors);
        const jobs::StudyRecord record{jobs::new_id(), jobs::now_iso8601(), study.base_json,
                                       study.vary_json};
        std::vector<Settings> runs;
        std::vector<int> indices;
        for (std::size_t i = 0; i < study.cases.size(); ++i) {
            runs.push_back(study.cases[i].settings);
            indices.push_back(static_cast<int>(i));
        }
        std::vector<jobs::JobRecord> created;
        switch (queue.submit(runs, config.max_queued, &created, record, indices)) {
        case jobs::CreateOutcome::QueueFull:
            res.set_header("Retry-After", "30");
            return problem(res, 503, "the queue cannot take " + std::to_string(runs.size()) +
                                         " more jobs (limit " + std::to_string(config.max_queued) +
                                         " waiting); retry later");
        case jobs::CreateOutcome::Error:
            return problem(res, 500, "cannot store the study: " + store.last_error());
        case jobs::CreateOutcome::Created: break;
        }
        res.set_header("Location", "/api/studies/" + record.id);
        json(res, 201, jobs::study_to_json(record, created));
    });

    svr.Get("/api/studies", guarded([this](const Request& req, Response& res) {
        std::vector<FieldError> errors;
        const int limit = list_limit(req, errors);
        if (!errors.empty()) return problem(res, 422, "invalid query parameters", errors);
        json(res, 200, jobs::study_list_to_json(store.list_studies(limit)));
    }));

    svr.Get(std::string("/api/studies/") + kId, guarded([this](const Request& req, Response& res) {
        const std::string id = req.matches[1];
        auto study = store.get_study(id);
        if (!study) return problem(res, 404, "no study with id '" + id + "'");
        json(res, 200, jobs::study_to_json(*study, store.study_jobs(id)));
    }));
}

HttpServer::HttpServer(ServerConfig config, jobs::Store& store, jobs::JobQueue& queue)
    : impl_(std::make_unique<Impl>(std::move(config), store, queue)) {
    impl_->setup();
}

HttpServer::~HttpServer() { stop(); }

int HttpServer::bind() {
    Impl& m = *impl_;
    int port = m.config.port;
    if (port == 0) {
        port = m.svr.bind_to_any_port(m.config.host);
    } else if (!m.svr.bind_to_port(m.config.host, port)) {
        port = -1;
    }
    m.bound = port > 0;
    // httplib listens with a backlog of 5: a burst of clients (100 pollers) would see
    // dropped SYNs and 1 s retransmits. Listening again on Linux just raises the backlog.
    if (m.bound && m.listen_fd >= 0) ::listen(m.listen_fd, SOMAXCONN);
    return m.bound ? port : -1;
}

bool HttpServer::listen() { return impl_->bound && impl_->svr.listen_after_bind(); }

void HttpServer::stop() {
    if (impl_->svr.is_running()) impl_->svr.stop();
}

bool HttpServer::is_running() const { return impl_->svr.is_running(); }

// ---- the client ----------------------------------------------------------------------

std::string HttpResponse::header(const std::string& name) const {
    const auto it = headers.find(name);
    return it == headers.end() ? std::string() : it->second;
}

struct HttpClient::Impl {
    httplib::Client client;
    Impl(const std::string& host, int port) : client(host, port) {}
};

HttpClient::HttpClient(const std::string& host, int port, bool keep_alive)
    : impl_(std::make_unique<Impl>(host, port)) {
    impl_->client.set_keep_alive(keep_alive);
    impl_->client.set_connection_timeout(5, 0);
    impl_->client.set_read_timeout(30, 0);
    impl_->client.set_url_encode(false);  // send paths as given (tests send odd ones)
}

HttpClient::~HttpClient() = default;

HttpResponse HttpClient::request(const std::string& method, const std::string& path,
                                 const std::string& body, const std::string& content_type,
                                 const HeaderList& headers) {
    Request req;
    req.method = method;
    req.path = path;
    req.body = body;
    for (const auto& [name, value] : headers) req.headers.emplace(name, value);
    if (!content_type.empty()) req.headers.emplace("Content-Type", content_type);
    HttpResponse out;
    httplib::Result r = impl_->client.send(req);
    if (!r) {
        out.error = httplib::to_string(r.error());
        return out;
    }
    out.status = r->status;
    out.body = r->body;
    for (const auto& [name, value] : r->headers) out.headers.emplace(lower(name), value);
    return out;
}

}  // namespace mps::server
