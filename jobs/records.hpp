// jobs/records.hpp: the job service's plain records (jobs layer; plain data, no JSON,
// SQL or HTTP). The store reads and writes them, json_codec.cpp turns them into JSON texts,
// the server passes them between the two.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/simulation.hpp"

namespace mps::jobs {

// A job's state, and its one spelling: in the database, the API and the viewer.
enum class JobStatus { Queued, Running, Succeeded, Failed, Cancelled };
inline constexpr std::array<JobStatus, 5> kJobStatuses = {JobStatus::Queued, JobStatus::Running,
                                                          JobStatus::Succeeded, JobStatus::Failed,
                                                          JobStatus::Cancelled};

inline const char* to_string(JobStatus s) {
    switch (s) {
    case JobStatus::Queued: return "queued";
    case JobStatus::Running: return "running";
    case JobStatus::Succeeded: return "succeeded";
    case JobStatus::Failed: return "failed";
    case JobStatus::Cancelled: return "cancelled";
    }
    return "failed";  // unreachable
}

inline std::optional<JobStatus> parse_job_status(std::string_view text) {
    for (JobStatus s : kJobStatuses)
        if (text == to_string(s)) return s;
    return std::nullopt;
}

// Queued or running: it may still change.
inline bool is_live(JobStatus s) {
    return s == JobStatus::Queued || s == JobStatus::Running;
}

// "queued, running, succeeded, failed, cancelled", for messages.
inline std::string job_status_list() {
    std::string out;
    for (JobStatus s : kJobStatuses) out += (out.empty() ? "" : ", ") + std::string(to_string(s));
    return out;
}

// One job, as stored (docs/api.md, "The job object"). Timestamps are ISO 8601 UTC texts
// ("2024-05-01T12:00:00.123Z"); an empty optional is JSON null.
struct JobRecord {
    long long seq = 0;  // insertion order: the list cursor, newest first
    std::string id;     // 16 lowercase hex digits
    JobStatus status = JobStatus::Queued;
    std::string created_at;
    std::optional<std::string> started_at, finished_at;
    double progress = 0;  // 0..1
    double sim_time = 0;  // s
    long step = 0;
    std::optional<double> eta_s;
    std::string params_json;                 // the resolved params (settings_to_json)
    std::optional<std::string> result_json;  // result.json once finished
    std::optional<std::string> error;
    std::optional<std::string> study_id;
    int study_index = -1;                     // the combination, in the study's order
    std::string executor = "local";           // "local" or "slurm" (docs/cluster.md)
    std::optional<std::string> slurm_job_id;  // the Slurm job running it (slurm executor)
    int priority = 0;                         // -100..100, higher runs first
};

// A page of GET /api/jobs: newest first; next is the cursor of the following page.
struct JobPage {
    std::vector<JobRecord> jobs;
    std::optional<std::string> next;
};

// GET /api/health.
struct HealthInfo {
    std::string status = "ok";          // "degraded" when problems is not empty
    std::vector<std::string> problems;  // why it is degraded, a sentence each
    long queued = 0, running = 0;
    int workers = 0;
    std::string version;
    long long data_bytes = -1, data_quota = 0, free_bytes = -1;  // -1 / 0: unknown / none
    std::string executor = "local";                              // "local" or "slurm"
    bool slurm_answers = false;  // slurm: whether sinfo answered (at most 10 s ago)
    std::string slurm_message;   // slurm: what sinfo said when it did not
};

// GET /api/jobs/{id}/frames. Bounds are those of frame 0 (walls do not move), absent
// before the first frame.
struct FrameListing {
    std::vector<double> times;  // of frames 0..count-1
    struct Bounds {
        double xmin, xmax, zmin, zmax;
    };
    std::optional<Bounds> bounds;
    long particles = 0;
};

// A job's statistics rows, from the store.
struct StatsTable {
    PointColumns points;  // the eta@X and p@X:Z columns
    std::vector<StatsRow> rows;
};

// A parameter sweep: the request as given and its combinations' jobs.
struct StudyRecord {
    std::string id;
    std::string created_at;
    std::string base_json;  // the "base" object of the request
    std::string vary_json;  // the "vary" object of the request (key order kept)
};

// A study in a list: the record and how many of its jobs are in each status.
struct StudySummary {
    StudyRecord study;
    std::vector<std::pair<JobStatus, int>> status_counts;  // e.g. {Succeeded, 16}
};

}  // namespace mps::jobs
