// jobs/storage.cpp: see storage.hpp (jobs layer).
#include "jobs/storage.hpp"

#include <sys/statvfs.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "engine/simulation.hpp"
#include "jobs/mpsf.hpp"
#include "jobs/vtk.hpp"

namespace mps::jobs {
namespace fs = std::filesystem;

Storage::Storage(StorageConfig config) : config_(std::move(config)) {
    rescan();
}

long long folder_bytes(const std::string& dir) {
    long long total = 0;
    std::error_code ec;
    for (fs::recursive_directory_iterator
             it(dir, fs::directory_options::skip_permission_denied, ec),
         end;
         !ec && it != end; it.increment(ec)) {
        std::error_code size_ec;
        if (it->is_regular_file(size_ec)) {
            const auto n = it->file_size(size_ec);
            if (!size_ec) total += static_cast<long long>(n);
        }
    }
    return total;
}

void Storage::rescan() {
    files_ = folder_bytes((fs::path(config_.data_dir) / "jobs").string());
}

void Storage::add(long long delta) {
    long long now = files_ += delta;
    if (now < 0) files_ = 0;
}

long long Storage::database_bytes() const {
    long long total = 0;
    for (const char* name : {"mps.db", "mps.db-wal", "mps.db-shm"}) {
        std::error_code ec;
        const auto n = fs::file_size(fs::path(config_.data_dir) / name, ec);
        if (!ec) total += static_cast<long long>(n);
    }
    return total;
}

long long Storage::used() const {
    return files_.load() + database_bytes();
}

long long Storage::free_bytes() const {
    struct statvfs st {};
    if (statvfs(config_.data_dir.c_str(), &st) != 0) return -1;
    return static_cast<long long>(st.f_bavail) * static_cast<long long>(st.f_frsize);
}

std::string Storage::refuse_new(long long bytes, long long pending) const {
    if (config_.max_data_bytes > 0) {
        const long long used_now = used();
        if (used_now + pending + bytes > config_.max_data_bytes)
            return "the data folder's quota would be exceeded: " + human_bytes(used_now) + " of " +
                   human_bytes(config_.max_data_bytes) + " used, " + human_bytes(pending) +
                   " still to come from the jobs queued and running, and the run writes about " +
                   human_bytes(bytes) + "; delete finished jobs to make room";
    }
    if (config_.min_free_bytes > 0) {
        const long long free_now = free_bytes();
        if (free_now >= 0 && free_now - bytes < config_.min_free_bytes)
            return "the disk is nearly full: " + human_bytes(free_now) +
                   " free, the run writes about " + human_bytes(bytes) + ", and " +
                   human_bytes(config_.min_free_bytes) +
                   " are kept free; delete finished jobs to make room";
    }
    return {};
}

std::string Storage::stop_running(long long job_bytes) const {
    if (config_.max_job_bytes > 0 && job_bytes > config_.max_job_bytes)
        return "stopped: the job's output reached " + human_bytes(job_bytes) +
               ", beyond the per-job budget of " + human_bytes(config_.max_job_bytes);
    if (config_.max_data_bytes > 0) {
        const long long used_now = used();
        if (used_now > config_.max_data_bytes)
            return "stopped: the data folder reached its quota (" + human_bytes(used_now) + " of " +
                   human_bytes(config_.max_data_bytes) + ")";
    }
    if (config_.min_free_bytes > 0) {
        const long long free_now = free_bytes();
        if (free_now >= 0 && free_now < config_.min_free_bytes)
            return "stopped: the disk is nearly full (" + human_bytes(free_now) + " free, " +
                   human_bytes(config_.min_free_bytes) + " are kept free)";
    }
    return {};
}

std::vector<std::string> Storage::degraded_reasons() const {
    std::vector<std::string> out;
    if (config_.max_data_bytes > 0) {
        const long long used_now = used();
        if (used_now >= config_.max_data_bytes)
            out.push_back("the data folder is at its quota (" + human_bytes(used_now) + " of " +
                          human_bytes(config_.max_data_bytes) + "): new jobs are refused");
    }
    if (config_.min_free_bytes > 0) {
        const long long free_now = free_bytes();
        if (free_now >= 0 && free_now < config_.min_free_bytes)
            out.push_back("the disk is nearly full (" + human_bytes(free_now) + " free, " +
                          human_bytes(config_.min_free_bytes) +
                          " kept free): new jobs are refused");
    }
    return out;
}

long long estimate_output_bytes(const Settings& s) {
    const double end = s.time.end;
    if (!(end > 0) || !std::isfinite(end)) return 0;
    const ParticleCounts c = estimate_particles(s);
    const double n = static_cast<double>(c.total());
    // A frame: .mpsf exactly (mpsf_byte_size), .vtp as one particle's frame plus 62
    // bytes each further particle (11 arrays: 10 Float32 values, 2 UInt8, 2 Int64).
    static const double vtp_one = [] {
        Particles p;
        p.add(Kind::Water, 0, 0, 1000, 1e-6);
        return static_cast<double>(encode_vtp(0, p).size());
    }();
    const double frame = static_cast<double>(mpsf_byte_size(0)) +
                         static_cast<double>(mpsf_byte_size(1) - mpsf_byte_size(0)) * n + vtp_one +
                         62.0 * (n - 1);
    auto count = [&](double interval) {
        return interval > 0 ? std::floor(end / interval + 1e-9) + 2 : 0.0;  // + the final one
    };
    const double frames = count(s.output.frame_interval);
    const double rows = count(s.output.stats_interval);
    const double gauges =
        static_cast<double>(s.output.gauges.size() + s.output.pressure_probes.size());
    // stats.csv (about 14 characters a value) and the rows in SQLite (measured: about
    // 150 bytes a row and 50 a gauge or probe value), frames.pvd (80 bytes a frame), params and
    // result (a few kB).
    const double stats = rows * ((13 + gauges) * 14.0 + 150.0 + 50.0 * gauges);
    // Two checkpoints (checkpoint.bin and the one before), each 101 bytes a particle (11
    // doubles, an 8-byte index, 5 flag bytes) and the statistics rows again in binary
    // (measured: 194,416 bytes for 1,632 particles and 201 rows; this gives 199,632).
    const double checkpoints = s.output.checkpoint_interval > 0
                                   ? 2.0 * (101.0 * n + rows * (15 + gauges) * 8.0 + 4096.0)
                                   : 0.0;
    const double total = frames * (frame + 80.0) + stats + checkpoints + 8192.0;
    return total > 9e18 ? static_cast<long long>(9e18) : static_cast<long long>(total);
}

std::string human_bytes(long long bytes) {
    const double b = static_cast<double>(bytes);
    char buf[32];
    if (b >= 1e9)
        std::snprintf(buf, sizeof buf, "%.1f GB", b / 1e9);
    else if (b >= 1e6)
        std::snprintf(buf, sizeof buf, "%.1f MB", b / 1e6);
    else if (b >= 1e3)
        std::snprintf(buf, sizeof buf, "%.0f kB", b / 1e3);
    else
        std::snprintf(buf, sizeof buf, "%lld B", bytes);
    return buf;
}

}  // namespace mps::jobs
