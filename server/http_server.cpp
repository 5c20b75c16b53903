// server/http_server.cpp: see http_server.hpp (server layer). The checks that need no
// database run on the event thread before a body is read (Host, route, token, content
// type); the handlers run on http_core's handler threads, call the store or the queue,
// and answer with params.hpp's JSON texts; every error is application/problem+json and
// names no server path.
#include "server/http_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <map>

#include "jobs/archive.hpp"
#include "jobs/bodies.hpp"
#include "jobs/mpsf.hpp"
#include "jobs/params.hpp"
#include "jobs/run_folder.hpp"
#include "jobs/stats_stream.hpp"
#include "jobs/study.hpp"
#include "server/http_core.hpp"
#include "server/openapi.hpp"

namespace mps::server {
namespace fs = std::filesystem;
using http::Request;
using http::Response;
using mps::FieldError;

namespace {

const char* const kJson = "application/json";
const char* const kProblem = "application/problem+json";

Response problem_response(int status, const std::string& detail,
                          const std::vector<FieldError>& errors = {}) {
    Response res;
    res.status = status;
    res.set_body(jobs::problem_to_json(status, http::reason_phrase(status), detail, errors),
                 kProblem);
    res.set_header("Cache-Control", "no-store");
    return res;
}

void problem(Response& res, int status, const std::string& detail,
             const std::vector<FieldError>& errors = {}) {
    std::vector<http::Header> keep = std::move(res.headers);
    res = problem_response(status, detail, errors);
    for (http::Header& h : keep) res.set_header(std::move(h.name), std::move(h.value));
}

void json(Response& res, int status, std::string body) {
    res.status = status;
    res.set_header("Cache-Control", "no-store");
    res.set_body(std::move(body), kJson);
}

std::string lower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

// application/json, or any +json type, with or without parameters (charset=utf-8).
bool is_json_type(const std::string& content_type) {
    std::string media = lower(content_type.substr(0, content_type.find(';')));
    media.erase(
        std::remove_if(media.begin(), media.end(), [](unsigned char c) { return std::isspace(c); }),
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
    return http::parse_digits(s, 18);
}

// ?limit= of a list: `fallback` by default, else an integer in [1, max].
long long list_limit(const Request& req, long long fallback, long long max,
                     std::vector<FieldError>& errors) {
    if (!req.has_param("limit")) return fallback;
    const long long limit = parse_count(req.param("limit"));
    if (limit >= 1 && limit <= max) return limit;
    errors.push_back({"limit", "must be an integer in [1, " + std::to_string(max) + "]"});
    return 0;
}

// A cursor parameter (the next of a previous page): a positive integer.
long long cursor_param(const Request& req, const char* name, std::vector<FieldError>& errors) {
    if (!req.has_param(name)) return 0;
    const long long v = parse_count(req.param(name));
    if (v < 1) errors.push_back({name, "must be the next value of a previous page"});
    return v < 1 ? 0 : v;
}

bool is_ip_literal(const std::string& name) {
    unsigned char buf[16];
    if (inet_pton(AF_INET, name.c_str(), buf) == 1) return true;
    return name.size() > 2 && name.front() == '[' && name.back() == ']' &&
           inet_pton(AF_INET6, name.substr(1, name.size() - 2).c_str(), buf) == 1;
}

// The host part of a Host header ("a.b:8080" -> "a.b", "[::1]:80" -> "[::1]"), lowercased;
// empty if malformed.
std::string host_name(const std::string& host) {
    std::string name = host;
    if (!name.empty() && name.front() == '[') {
        const std::size_t close = name.find(']');
        if (close == std::string::npos) return {};
        const std::string rest = name.substr(close + 1);
        if (!rest.empty() && (rest[0] != ':' || parse_count(rest.substr(1)) < 0)) return {};
        return lower(name.substr(0, close + 1));
    }
    const std::size_t colon = name.find(':');
    if (colon != std::string::npos) {
        if (parse_count(name.substr(colon + 1)) < 0) return {};
        name = name.substr(0, colon);
    }
    return lower(name);
}

const std::map<std::string, std::string>& mime_types() {
    static const std::map<std::string, std::string> types = {
        {".html", "text/html; charset=utf-8"},
        {".js", "text/javascript; charset=utf-8"},
        {".mjs", "text/javascript; charset=utf-8"},
        {".css", "text/css; charset=utf-8"},
        {".json", kJson},
        {".map", kJson},
        {".svg", "image/svg+xml"},
        {".png", "image/png"},
        {".ico", "image/x-icon"},
        {".txt", "text/plain; charset=utf-8"},
        {".wasm", "application/wasm"},
        {".mpsf", "application/octet-stream"},
        {".vtp", "application/xml"}};
    return types;
}

// Wrong-token attempts per client address: a token bucket each, at most 4096 addresses
// remembered (the oldest forgotten first). Event thread only.
class AuthThrottle {
public:
    AuthThrottle(int burst, double per_second) : burst_(burst), rate_(per_second) {}
    // Takes one attempt; 0 when allowed, else the seconds to wait.
    int take(const std::string& peer) {
        const double now =
            std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
                .count();
        auto it = buckets_.find(peer);
        if (it == buckets_.end()) {
            if (buckets_.size() >= 4096) {
                auto oldest = std::min_element(
                    buckets_.begin(), buckets_.end(),
                    [](const auto& a, const auto& b) { return a.second.last < b.second.last; });
                buckets_.erase(oldest);
            }
            it = buckets_.emplace(peer, Bucket{double(burst_), now}).first;
        }
        Bucket& b = it->second;
        b.tokens = std::min<double>(burst_, b.tokens + (now - b.last) * rate_);
        b.last = now;
        if (b.tokens >= 1) {
            b.tokens -= 1;
            return 0;
        }
        return std::max(1, static_cast<int>(std::ceil((1 - b.tokens) / rate_)));
    }

private:
    struct Bucket {
        double tokens, last;
    };
    int burst_;
    double rate_;
    std::map<std::string, Bucket> buckets_;
};

// ---- the API's URLs: the routes below and the links in bodies, from one place ----------

const std::string kJobs = "/api/jobs";
const std::string kStudies = "/api/studies";

std::string job_url(const std::string& id) {
    return kJobs + "/" + id;
}
std::string study_url(const std::string& id) {
    return kStudies + "/" + id;
}

jobs::Links job_links(const jobs::JobRecord& job) {
    const std::string self = job_url(job.id);
    jobs::Links links = {{"self", self},
                         {"stats", self + "/stats"},
                         {"stats_csv", self + "/stats?format=csv"},
                         {"frames", self + "/frames"},
                         {"archive", self + "/archive"},
                         {"cancel", self + "/cancel"}};
    if (job.study_id) links.push_back({"study", study_url(*job.study_id)});
    return links;
}

jobs::Links study_links(const jobs::StudyRecord& study) {
    return {{"self", study_url(study.id)}};
}

}  // namespace

// ---- the server ----------------------------------------------------------------------

struct HttpServer::Impl {
    ServerConfig config;
    jobs::Store& store;
    jobs::JobQueue& queue;
    http::Router router;
    std::unique_ptr<http::Server> server;
    AuthThrottle throttle;
    std::string presets_body, openapi_body;  // the same for the server's life
    fs::path web_root;                       // canonical web_dir, or empty

    Impl(ServerConfig c, jobs::Store& s, jobs::JobQueue& q)
        : config(std::move(c)),
          store(s),
          queue(q),
          throttle(std::max(1, config.auth_burst), std::max(1e-3, config.auth_per_second)) {}

    using Handler = std::function<void(Request&, Response&)>;

    // The job named by the first capture, or a 404 answered.
    std::optional<jobs::JobRecord> find_job(const Request& req, Response& res) {
        const std::string& id = req.captures.at(0);
        auto job = store.get_job(id);
        if (!job) problem(res, 404, "no job with id '" + id + "'");
        return job;
    }

    void setup();
    std::optional<Response> check_head(Request& req);
    void handle(Request& req, Response& res);
    void serve_static(const Request& req, Response& res);
    void routes_service();
    void routes_jobs();
    void routes_files();
    void routes_studies();
    bool host_allowed(const std::string& host) const;
};

bool HttpServer::Impl::host_allowed(const std::string& host) const {
    if (host.empty()) return true;  // HTTP/1.0 without Host: no browser sends that
    const std::string name = host_name(host);
    if (name.empty()) return false;
    if (name == "localhost" || is_ip_literal(name)) return true;
    if (name == lower(config.host)) return true;
    for (const std::string& allowed : config.allowed_hosts)
        if (name == lower(allowed)) return true;
    return false;
}

// On the event thread, before any body is read: no database, no file.
std::optional<Response> HttpServer::Impl::check_head(Request& req) {
    if (!host_allowed(req.header("host")))
        return problem_response(421,
                                "this server does not answer for the host in the Host "
                                "header; start it with --allowed-host NAME to add a name");
    const http::Handler* handler = nullptr;
    std::string allow;
    switch (router.find(req, &handler, &allow)) {
    case http::Router::Match::Found: break;
    case http::Router::Match::NoMethod: {
        Response r = problem_response(405, "the method " + req.method + " is not allowed here");
        r.set_header("Allow", allow);
        return r;
    }
    case http::Router::Match::NoPath:
        if (web_root.empty() || req.path.rfind("/api/", 0) == 0 || req.path == "/api")
            return problem_response(404, "no such resource");
        if (req.method != "GET" && req.method != "HEAD") {
            Response r = problem_response(405, "static files are read with GET");
            r.set_header("Allow", "GET, HEAD");
            return r;
        }
        return std::nullopt;  // a static file
    }
    const bool changes = req.method != "GET" && req.method != "HEAD";
    if (changes && !config.token.empty() &&
        !equal_constant_time(req.header("authorization"), "Bearer " + config.token)) {
        if (const int wait = throttle.take(req.peer)) {
            Response r = problem_response(429, "too many requests with a wrong token; retry in " +
                                                   std::to_string(wait) + " s");
            r.set_header("Retry-After", std::to_string(wait));
            return r;
        }
        Response r =
            problem_response(401, "this request needs an Authorization: Bearer <token> header");
        r.set_header("WWW-Authenticate", "Bearer realm=\"mps\"");
        return r;
    }
    // Every POST carries JSON: a cross-site form or text/plain POST is refused, and a
    // browser must ask (CORS preflight, which is never granted) before sending JSON.
    if (req.method == "POST" && !is_json_type(req.header("content-type")))
        return problem_response(415,
                                "the body must be JSON, sent with Content-Type: application/json");
    return std::nullopt;
}

void HttpServer::Impl::handle(Request& req, Response& res) {
    try {
        const http::Handler* handler = nullptr;
        std::string allow;
        if (router.find(req, &handler, &allow) == http::Router::Match::Found)
            (*handler)(req, res);
        else
            serve_static(req, res);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "mps-server: internal error on %s %s: %s\n", req.method.c_str(),
                     req.path.c_str(), e.what());
        res = problem_response(500, "internal error (the server's log has the details)");
    } catch (...) {
        res = problem_response(500, "internal error");
    }
    if (config.access_log)
        std::fprintf(stderr, "%s %s %s %d\n", req.peer.c_str(), req.method.c_str(),
                     req.target.c_str(), res.status);
}

void HttpServer::Impl::serve_static(const Request& req, Response& res) {
    // The path is decoded and free of NULs and controls (http_core); no segment may be
    // "." or "..", and the file must resolve inside the web folder.
    std::string rel = req.path.substr(1);
    if (rel.empty() || rel.back() == '/') rel += "index.html";
    for (std::size_t start = 0; start <= rel.size();) {
        const std::size_t slash = std::min(rel.find('/', start), rel.size());
        const std::string seg = rel.substr(start, slash - start);
        if (seg.empty() || seg == "." || seg == "..") return problem(res, 404, "no such file");
        start = slash + 1;
    }
    std::error_code ec;
    fs::path file = fs::weakly_canonical(web_root / rel, ec);
    if (ec || file.string().rfind(web_root.string() + "/", 0) != 0)
        return problem(res, 404, "no such file");
    if (fs::is_directory(file, ec)) file /= "index.html";
    const auto& types = mime_types();
    const auto type = types.find(file.extension().string());
    const std::string mime = type == types.end() ? "application/octet-stream" : type->second;
    long long size = 0;
    switch (http::file_response(file.string(), mime, req, &res, &size)) {
    case http::FileOutcome::Ok: res.set_header("Cache-Control", "no-cache"); return;
    case http::FileOutcome::NotFound: return problem(res, 404, "no such file");
    case http::FileOutcome::BadRange:
        res.set_header("Content-Range", "bytes */" + std::to_string(size));
        return problem(res, 416, "one byte range a request, within the file");
    }
}

void HttpServer::Impl::setup() {
    presets_body = jobs::presets_to_json(-1);
    openapi_body = openapi_document(config.version);
    if (!config.web_dir.empty()) {
        std::error_code ec;
        const fs::path root = fs::canonical(config.web_dir, ec);
        if (!ec && fs::is_directory(root)) web_root = root;
    }
    router.set_id_rule(jobs::valid_id);  // one rule for ids: the store's
    routes_service();
    routes_jobs();
    routes_files();
    routes_studies();

    http::Options o;
    o.max_body = config.max_body;
    o.handler_threads = std::max(1, config.http_threads);
    o.max_connections = std::max(8, config.max_connections);
    o.server_name = "mps-server/" + config.version;
    server = std::make_unique<http::Server>(
        o, [this](Request& req) { return check_head(req); },
        [this](Request& req, Response& res) { handle(req, res); },
        [](int status, const std::string& detail) { return problem_response(status, detail); });
}

void HttpServer::Impl::routes_service() {
    router.add("GET", "/api/health", [this](Request&, Response& res) {
        jobs::HealthInfo h;
        h.queued = store.count_status(jobs::JobStatus::Queued);
        h.running = queue.running();
        h.workers = queue.workers();
        h.version = config.version;
        if (config.storage) {
            h.problems = config.storage->degraded_reasons();
            h.data_bytes = config.storage->used();
            h.data_quota = config.storage->config().max_data_bytes;
            h.free_bytes = config.storage->free_bytes();
        }
        if (store.writes_failing())
            h.problems.push_back("the database cannot be written: the disk is full");
        h.executor = queue.executor();
        if (h.executor == "slurm") {
            h.slurm_answers = queue.slurm_answers(&h.slurm_message);
            if (!h.slurm_answers) h.problems.push_back("Slurm does not answer: " + h.slurm_message);
        }
        json(res, 200, jobs::health_to_json(h));
    });
    router.add("GET", "/api/presets",
               [this](Request&, Response& res) { json(res, 200, presets_body); });
    router.add("GET", "/api/openapi.json",
               [this](Request&, Response& res) { json(res, 200, openapi_body); });
}

void HttpServer::Impl::routes_jobs() {
    router.add("POST", kJobs, [this](Request& req, Response& res) {
        const jobs::ParseResult parsed = jobs::parse_job(req.body, config.limits);
        if (parsed.syntax_error) return problem(res, 400, parsed.errors.front().message);
        if (!parsed.ok()) return problem(res, 422, "invalid parameters: see errors", parsed.errors);
        std::vector<jobs::JobRecord> created;
        std::string why;
        switch (queue.submit({parsed.settings}, config.max_queued, &created, std::nullopt, {}, &why,
                             parsed.priority)) {
        case jobs::CreateOutcome::QueueFull:
            res.set_header("Retry-After", "30");
            return problem(res, 503,
                           "the queue is full (" + std::to_string(config.max_queued) +
                               " jobs waiting); retry later");
        case jobs::CreateOutcome::Full: return problem(res, 507, why);
        case jobs::CreateOutcome::Error:
            return problem(res, 500, "cannot store the job: " + store.last_error());
        case jobs::CreateOutcome::Created: break;
        }
        if (created.empty()) return problem(res, 500, "the job was stored but cannot be read back");
        res.set_header("Location", job_url(created.front().id));
        json(res, 201, jobs::job_to_json(created.front(), job_links(created.front())));
    });

    router.add("GET", kJobs, [this](Request& req, Response& res) {
        std::vector<FieldError> errors;
        std::optional<jobs::JobStatus> status;
        if (req.has_param("status")) {
            status = jobs::parse_job_status(req.param("status"));
            if (!status) errors.push_back({"status", "must be one of " + jobs::job_status_list()});
        }
        std::optional<std::string> executor;
        if (req.has_param("executor")) {
            executor = req.param("executor");
            if (*executor != "local" && *executor != "slurm")
                errors.push_back({"executor", "must be local or slurm"});
        }
        const long long limit = list_limit(req, 50, 200, errors);
        const long long cursor = cursor_param(req, "cursor", errors);
        if (!errors.empty()) return problem(res, 422, "invalid query parameters", errors);
        json(res, 200,
             jobs::job_page_to_json(
                 store.list_jobs(status, static_cast<int>(limit), cursor, executor), job_links));
    });

    router.add("GET", kJobs + "/{id}", [this](Request& req, Response& res) {
        if (auto job = find_job(req, res)) json(res, 200, jobs::job_to_json(*job, job_links(*job)));
    });

    router.add("POST", kJobs + "/{id}/cancel", [this](Request& req, Response& res) {
        const std::string id = req.captures.at(0);
        std::optional<jobs::JobRecord> job;
        switch (queue.cancel(id, &job)) {
        case jobs::CancelOutcome::NotFound: return problem(res, 404, "no job with id '" + id + "'");
        case jobs::CancelOutcome::AlreadyFinished:
            return problem(res, 409,
                           std::string("the job has already finished (status ") +
                               (job ? jobs::to_string(job->status) : "?") + ")");
        case jobs::CancelOutcome::Full:
            return problem(res, 507,
                           "the job is being stopped, but the disk is too full to "
                           "record it; it shows as cancelled once there is room");
        case jobs::CancelOutcome::Error:
            return problem(res, 500, "cannot cancel: " + store.last_error());
        case jobs::CancelOutcome::Cancelled: break;
        }
        if (!job) return problem(res, 500, "the job vanished while being cancelled");
        json(res, 200, jobs::job_to_json(*job, job_links(*job)));
    });

    router.add("DELETE", kJobs + "/{id}", [this](Request& req, Response& res) {
        const std::string id = req.captures.at(0);
        std::string error;
        switch (queue.remove(id, &error)) {
        case jobs::DeleteOutcome::NotFound: return problem(res, 404, "no job with id '" + id + "'");
        case jobs::DeleteOutcome::Full: return problem(res, 507, error);
        case jobs::DeleteOutcome::Error: return problem(res, 500, error);
        case jobs::DeleteOutcome::Deleted: res.status = 204; return;
        }
    });

    // Statistics, a page at a time (rows after `after`, at most `limit`), streamed from
    // the store's read connections as the client reads.
    router.add("GET", kJobs + "/{id}/stats", [this](Request& req, Response& res) {
        std::vector<FieldError> errors;
        const std::string format = req.has_param("format") ? req.param("format") : "json";
        if (format != "json" && format != "csv")
            errors.push_back({"format", "must be \"json\" or \"csv\""});
        const long long limit = list_limit(req, 10000, 50000, errors);
        long long after = -1;
        if (req.has_param("after")) {
            after = parse_count(req.param("after"));
            if (after < 0)
                errors.push_back({"after", "must be a row number (the next of a previous page)"});
        }
        if (!errors.empty()) return problem(res, 422, "invalid query parameters", errors);
        auto job = find_job(req, res);
        if (!job) return;
        std::optional<jobs::StatsPage> page =
            store.stats_page(job->id, static_cast<long>(after), static_cast<long>(limit));
        if (!page) return problem(res, 500, "cannot read the statistics: " + store.last_error());
        const bool csv = format == "csv";
        if (page->next)
            res.set_header("Link", "<" + job_url(job->id) + "/stats?format=" + format +
                                       "&after=" + std::to_string(*page->next) +
                                       "&limit=" + std::to_string(limit) + ">; rel=\"next\"");
        auto stream = std::make_shared<jobs::StatsStream>(
            store, job->id, *page,
            csv ? jobs::StatsStream::Format::Csv : jobs::StatsStream::Format::Json);
        res.status = 200;
        res.set_header("Cache-Control", "no-store");
        if (csv) {
            res.set_header("Content-Type", "text/csv; charset=utf-8");
            res.set_header("Content-Disposition", "inline; filename=\"" + job->id + "-stats.csv\"");
        } else {
            res.set_header("Content-Type", kJson);
        }
        res.producer = [stream](char* buf, std::size_t cap) { return stream->read(buf, cap); };
    });
}

void HttpServer::Impl::routes_files() {
    router.add("GET", kJobs + "/{id}/frames", [this](Request& req, Response& res) {
        auto job = find_job(req, res);
        if (!job) return;
        jobs::FrameListing listing;
        listing.times = store.frame_times(job->id);
        if (!listing.times.empty())
            listing.bounds = jobs::RunFolder(queue.job_dir(job->id)).bounds(&listing.particles);
        json(res, 200, jobs::frames_to_json(listing));
    });

    // Frame k as .mpsf, or (suffix .vtp) as VTK XML; one byte range honoured.
    auto frame = [this](bool vtp) {
        return [this, vtp](Request& req, Response& res) {
            auto job = find_job(req, res);
            if (!job) return;
            const std::string& text = req.captures.at(1);
            const long long k = parse_count(text);
            const long long count = static_cast<long long>(store.frame_times(job->id).size());
            if (k < 0 || k >= count)
                return problem(res, 404,
                               "no frame " + text + " (the job has " + std::to_string(count) +
                                   " frames so far)");
            const jobs::RunFolder folder(queue.job_dir(job->id));
            const std::string name = vtp ? folder.vtp_name(k) : folder.mpsf_name(k);
            long long size = 0;
            switch (http::file_response(vtp ? folder.vtp(k) : folder.mpsf(k),
                                        vtp ? "application/xml" : "application/octet-stream", req,
                                        &res, &size)) {
            case http::FileOutcome::Ok:
                res.set_header("Content-Disposition",
                               "inline; filename=\"" + job->id + "-" + name + "\"");
                return;
            case http::FileOutcome::NotFound: return problem(res, 404, "the frame's file is gone");
            case http::FileOutcome::BadRange:
                res.set_header("Content-Range", "bytes */" + std::to_string(size));
                return problem(res, 416, "one byte range a request, within the file");
            }
        };
    };
    router.add("GET", kJobs + "/{id}/frames/{n}", frame(false));
    router.add("GET", kJobs + "/{id}/frames/{n}.vtp", frame(true));

    // A ustar of the job's files, entries under "<id>/", streamed as the client reads.
    router.add("GET", kJobs + "/{id}/archive", [this](Request& req, Response& res) {
        auto job = find_job(req, res);
        if (!job) return;
        const jobs::RunFolder folder(queue.job_dir(job->id));
        auto archive = std::make_shared<jobs::RunArchive>(folder, job->id + "/");
        res.status = 200;
        res.set_header("Content-Type", "application/x-tar");
        res.set_header("Content-Disposition", "attachment; filename=\"" + job->id + ".tar\"");
        res.producer = [archive](char* buf, std::size_t cap) { return archive->read(buf, cap); };
    });
}

void HttpServer::Impl::routes_studies() {
    router.add("POST", kStudies, [this](Request& req, Response& res) {
        const jobs::StudyRequest study =
            jobs::parse_study(req.body, config.limits, config.max_study_jobs);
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
        std::string why;
        switch (queue.submit(runs, config.max_queued, &created, record, indices, &why)) {
        case jobs::CreateOutcome::QueueFull:
            res.set_header("Retry-After", "30");
            return problem(res, 503,
                           "the queue cannot take " + std::to_string(runs.size()) +
                               " more jobs (limit " + std::to_string(config.max_queued) +
                               " waiting); retry later");
        case jobs::CreateOutcome::Full: return problem(res, 507, why);
        case jobs::CreateOutcome::Error:
            return problem(res, 500, "cannot store the study: " + store.last_error());
        case jobs::CreateOutcome::Created: break;
        }
        res.set_header("Location", study_url(record.id));
        json(res, 201, jobs::study_to_json(record, created, study_links(record), job_links));
    });

    router.add("GET", kStudies, [this](Request& req, Response& res) {
        std::vector<FieldError> errors;
        const long long limit = list_limit(req, 50, 200, errors);
        const long long cursor = cursor_param(req, "cursor", errors);
        if (!errors.empty()) return problem(res, 422, "invalid query parameters", errors);
        json(res, 200,
             jobs::study_list_to_json(store.list_studies(static_cast<int>(limit), cursor),
                                      study_links));
    });

    router.add("GET", kStudies + "/{id}", [this](Request& req, Response& res) {
        const std::string id = req.captures.at(0);
        auto study = store.get_study(id);
        if (!study) return problem(res, 404, "no study with id '" + id + "'");
        json(res, 200,
             jobs::study_to_json(*study, store.study_jobs(id), study_links(*study), job_links));
    });

    router.add("DELETE", kStudies + "/{id}", [this](Request& req, Response& res) {
        const std::string id = req.captures.at(0);
        std::string error;
        switch (queue.remove_study(id, &error)) {
        case jobs::DeleteOutcome::NotFound:
            return problem(res, 404, "no study with id '" + id + "'");
        case jobs::DeleteOutcome::Full: return problem(res, 507, error);
        case jobs::DeleteOutcome::Error: return problem(res, 500, error);
        case jobs::DeleteOutcome::Deleted: res.status = 204; return;
        }
    });
}

HttpServer::HttpServer(ServerConfig config, jobs::Store& store, jobs::JobQueue& queue)
    : impl_(std::make_unique<Impl>(std::move(config), store, queue)) {
    impl_->setup();
}

HttpServer::~HttpServer() {
    stop();
}

int HttpServer::bind() {
    return impl_->server->bind(impl_->config.host, impl_->config.port);
}

std::string HttpServer::error() const {
    return impl_->server->error();
}

bool HttpServer::listen() {
    return impl_->server->run();
}

void HttpServer::stop() {
    impl_->server->stop();
}

bool HttpServer::is_running() const {
    return impl_->server->running();
}

}  // namespace mps::server
