// jobs/checkpoint.cpp: see checkpoint.hpp.
#include "jobs/checkpoint.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <type_traits>

#include "jobs/files.hpp"

namespace mps::jobs {
namespace fs = std::filesystem;

unsigned long long fnv1a64(std::string_view bytes) {
    unsigned long long h = 1469598103934665603ULL;
    for (unsigned char c : bytes) {
        h ^= c;
        h *= 1099511628211ULL;
    }
    return h;
}

namespace {

constexpr char kMagic[8] = {'M', 'P', 'S', 'C', 'H', 'K', '0', '1'};
static_assert(sizeof(double) == 8, "doubles are IEEE 754 binary64");

class Writer {
public:
    void raw(const void* p, std::size_t n) { out_.append(static_cast<const char*>(p), n); }
    void u64(unsigned long long v) {
        unsigned char b[8];
        for (int k = 0; k < 8; ++k) b[k] = static_cast<unsigned char>(v >> (8 * k));
        raw(b, 8);
    }
    void i64(long long v) { u64(static_cast<unsigned long long>(v)); }
    void f64(double v) {
        unsigned long long bits;
        std::memcpy(&bits, &v, 8);
        u64(bits);
    }
    void str(const std::string& s) {
        u64(s.size());
        raw(s.data(), s.size());
    }
    void doubles(const std::vector<double>& v) {
        u64(v.size());
        for (double x : v) f64(x);
    }
    template <class T>
    void bytes(const std::vector<T>& v) {
        static_assert(sizeof(T) == 1, "one byte a value");
        u64(v.size());
        raw(v.data(), v.size());
    }
    void ints(const std::vector<int>& v) {
        u64(v.size());
        for (int x : v) i64(x);
    }
    std::string& text() { return out_; }

private:
    std::string out_;
};

// Reads what Writer wrote; the first failure sticks and every later read returns zeros.
class Reader {
public:
    explicit Reader(std::string_view in) : in_(in) {}
    bool ok() const { return ok_; }
    bool at_end() const { return pos_ == in_.size(); }
    bool raw(void* p, std::size_t n) {
        if (!ok_ || in_.size() - pos_ < n) {
            ok_ = false;
            std::memset(p, 0, n);
            return false;
        }
        std::memcpy(p, in_.data() + pos_, n);
        pos_ += n;
        return true;
    }
    unsigned long long u64() {
        unsigned char b[8];
        raw(b, 8);
        unsigned long long v = 0;
        for (int k = 0; k < 8; ++k) v |= static_cast<unsigned long long>(b[k]) << (8 * k);
        return v;
    }
    long long i64() { return static_cast<long long>(u64()); }
    double f64() {
        const unsigned long long bits = u64();
        double v;
        std::memcpy(&v, &bits, 8);
        return v;
    }
    // A length that the bytes left can hold (each element at least `unit` bytes).
    std::size_t length(std::size_t unit) {
        const unsigned long long n = u64();
        if (!ok_ || n > (in_.size() - pos_) / unit) {
            ok_ = false;
            return 0;
        }
        return static_cast<std::size_t>(n);
    }
    std::string str() {
        std::string s(length(1), '\0');
        raw(s.data(), s.size());
        return s;
    }
    std::vector<double> doubles() {
        std::vector<double> v(length(8));
        for (double& x : v) x = f64();
        return v;
    }
    template <class T>
    std::vector<T> bytes() {
        std::vector<T> v(length(1));
        raw(v.data(), v.size());
        return v;
    }
    std::vector<int> ints() {
        std::vector<int> v(length(8));
        for (int& x : v) x = static_cast<int>(i64());
        return v;
    }

private:
    std::string_view in_;
    std::size_t pos_ = 0;
    bool ok_ = true;
};

void put_profile(Writer& w, const Profile& p) {
    for (double v : {p.neighbours, p.viscosity, p.collision, p.number_density, p.assemble, p.solve,
                     p.correct, p.stabilisers, p.checks})
        w.f64(v);
}

void get_profile(Reader& r, Profile& p) {
    for (double* v : {&p.neighbours, &p.viscosity, &p.collision, &p.number_density, &p.assemble,
                      &p.solve, &p.correct, &p.stabilisers, &p.checks})
        *v = r.f64();
}

void put_particles(Writer& w, const Particles& p) {
    for (const auto* v : {&p.x, &p.z, &p.u, &p.w, &p.p, &p.n, &p.nu_t, &p.rho, &p.nu})
        w.doubles(*v);
    w.bytes(p.kind);
    w.bytes(p.flags);
}

void get_particles(Reader& r, Particles& p) {
    for (auto* v : {&p.x, &p.z, &p.u, &p.w, &p.p, &p.n, &p.nu_t, &p.rho, &p.nu}) *v = r.doubles();
    p.kind = r.bytes<Kind>();
    p.flags = r.bytes<std::uint8_t>();
}

void put_engine(Writer& w, const EngineState& e) {
    put_particles(w, e.particles);
    w.ints(e.id);
    w.bytes(e.active);
    w.bytes(e.dirichlet);
    w.bytes(e.outer_layer);
    w.doubles(e.rho_s);
    w.doubles(e.jump);
    for (double v : {e.t, e.dt_last, e.energy0, e.accel_max, e.max_courant}) w.f64(v);
    for (long v : {e.steps, e.violations, e.viscous_iterations}) w.i64(v);
    for (bool v : {e.violation_counted, e.done, e.reordered}) w.i64(v ? 1 : 0);
    w.i64(e.max_substeps);
    w.i64(e.threads);
    w.i64(e.stability.stable ? 1 : 0);
    w.f64(e.stability.stable_until);
    w.str(e.stability.reason);
    put_profile(w, e.profile);
    w.i64(e.solve_ok ? 1 : 0);
    w.i64(e.solve_iterations);
    w.f64(e.solve_residual);
    w.str(e.solve_message);
}

void get_engine(Reader& r, EngineState& e) {
    get_particles(r, e.particles);
    e.id = r.ints();
    e.active = r.bytes<std::uint8_t>();
    e.dirichlet = r.bytes<std::uint8_t>();
    e.outer_layer = r.bytes<std::uint8_t>();
    e.rho_s = r.doubles();
    e.jump = r.doubles();
    for (double* v : {&e.t, &e.dt_last, &e.energy0, &e.accel_max, &e.max_courant}) *v = r.f64();
    for (long* v : {&e.steps, &e.violations, &e.viscous_iterations}) *v = r.i64();
    for (bool* v : {&e.violation_counted, &e.done, &e.reordered}) *v = r.i64() != 0;
    e.max_substeps = static_cast<int>(r.i64());
    e.threads = static_cast<int>(r.i64());
    e.stability.stable = r.i64() != 0;
    e.stability.stable_until = r.f64();
    e.stability.reason = r.str();
    get_profile(r, e.profile);
    e.solve_ok = r.i64() != 0;
    e.solve_iterations = static_cast<int>(r.i64());
    e.solve_residual = r.f64();
    e.solve_message = r.str();
}

void put_runner(Writer& w, const RunnerState& s) {
    for (double v : {s.stats_next, s.frames_next, s.t_stats, s.t_frame}) w.f64(v);
    w.doubles(s.frame_times);
    w.u64(s.rows.size());
    for (const StatsRow& row : s.rows) {
        for (const StatsColumn& c : stats_columns()) w.f64(c.get(row));
        w.doubles(row.gauges);
        w.doubles(row.probes);
    }
    w.i64(s.bytes_written);
    w.i64(s.pvd_bytes);
    w.f64(s.drop_sum);
    w.f64(s.drop_radius);
    w.i64(s.drop_samples);
    w.f64(s.wall_s);
}

bool get_runner(Reader& r, const PointColumns& columns, RunnerState& s, std::string* error) {
    for (double* v : {&s.stats_next, &s.frames_next, &s.t_stats, &s.t_frame}) *v = r.f64();
    s.frame_times = r.doubles();
    const std::size_t nrows = r.length(8 * stats_columns().size());
    s.rows.resize(nrows);
    for (StatsRow& row : s.rows) {
        for (const StatsColumn& c : stats_columns()) c.set(row, r.f64());
        row.gauges = r.doubles();
        row.probes = r.doubles();
        if (r.ok() && (row.gauges.size() != columns.gauges.size() ||
                       row.probes.size() != columns.probes.size())) {
            *error = "its statistics rows have other gauge or probe columns than the run";
            return false;
        }
    }
    s.bytes_written = r.i64();
    s.pvd_bytes = r.i64();
    s.drop_sum = r.f64();
    s.drop_radius = r.f64();
    s.drop_samples = static_cast<long>(r.i64());
    s.wall_s = r.f64();
    return true;
}

void set_error(std::string* error, const std::string& what) {
    if (error) *error = what;
}

// Writes bytes to path durably: a temporary beside it, written, fsynced and renamed.
bool write_synced(const std::string& tmp, std::string_view bytes, std::string* error) {
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) {
        set_error(error, "cannot create " + tmp + ": " + std::strerror(errno));
        return false;
    }
    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t k = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) {
            const int err = errno;
            ::close(fd);
            ::unlink(tmp.c_str());
            set_error(error, "cannot write " + tmp + ": " + std::strerror(err));
            return false;
        }
        done += static_cast<std::size_t>(k);
    }
    if (::fsync(fd) != 0) {
        const int err = errno;
        ::close(fd);
        ::unlink(tmp.c_str());
        set_error(error, "cannot sync " + tmp + ": " + std::strerror(err));
        return false;
    }
    ::close(fd);
    return true;
}

void sync_directory(const std::string& dir) {
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return;
    ::fsync(fd);
    ::close(fd);
}

}  // namespace

std::string encode_checkpoint(const Checkpoint& c, std::string_view params_text) {
    Writer w;
    w.raw(kMagic, sizeof kMagic);
    w.u64(kCheckpointFormat);
    w.u64(fnv1a64(params_text));
    put_engine(w, c.engine);
    put_runner(w, c.runner);
    w.u64(fnv1a64(w.text()));
    return std::move(w.text());
}

bool decode_checkpoint(std::string_view bytes, std::string_view params_text,
                       const PointColumns& columns, Checkpoint* out, std::string* error) {
    std::string why;
    if (bytes.size() < sizeof kMagic + 24 || std::memcmp(bytes.data(), kMagic, 8) != 0) {
        set_error(error, "not a checkpoint of this program (no MPSCHK01 header)");
        return false;
    }
    Reader head(bytes.substr(8, 16));
    const unsigned long long format = head.u64();
    const unsigned long long params_hash = head.u64();
    const std::string_view body = bytes.substr(0, bytes.size() - 8);
    Reader tail(bytes.substr(bytes.size() - 8));
    if (tail.u64() != fnv1a64(body)) {
        set_error(error, "corrupt or cut short (its checksum does not match its contents)");
        return false;
    }
    if (format != kCheckpointFormat) {
        set_error(error, "written by another version of the program (checkpoint format " +
                             std::to_string(format) + ", this one reads " +
                             std::to_string(kCheckpointFormat) + ")");
        return false;
    }
    if (params_hash != fnv1a64(params_text)) {
        set_error(error, "written for other parameters than the run folder's params.json");
        return false;
    }
    Reader r(body.substr(24));
    Checkpoint c;
    get_engine(r, c.engine);
    if (!get_runner(r, columns, c.runner, &why)) {
        set_error(error, why);
        return false;
    }
    if (!r.ok() || !r.at_end()) {
        set_error(error, "its sections do not have the sizes they declare");
        return false;
    }
    *out = std::move(c);
    return true;
}

std::string checkpoint_path(const std::string& dir) {
    return dir + "/checkpoint.bin";
}
std::string previous_checkpoint_path(const std::string& dir) {
    return dir + "/checkpoint.prev.bin";
}

bool write_checkpoint(const std::string& dir, const Checkpoint& c, std::string_view params_text,
                      std::string* error) {
    const std::string path = checkpoint_path(dir), tmp = path + ".tmp";
    if (!write_synced(tmp, encode_checkpoint(c, params_text), error)) return false;
    std::error_code ec;
    if (fs::exists(path, ec)) {
        fs::rename(path, previous_checkpoint_path(dir), ec);
        if (ec) {
            set_error(error, "cannot keep the previous checkpoint: " + ec.message());
            return false;
        }
    }
    fs::rename(tmp, path, ec);
    if (ec) {
        set_error(error, "cannot rename " + tmp + " to " + path + ": " + ec.message());
        return false;
    }
    sync_directory(dir);
    return true;
}

bool load_checkpoint(const std::string& dir, std::string_view params_text,
                     const PointColumns& columns, Checkpoint* out, std::string* used,
                     std::string* error) {
    std::string reasons;
    for (const std::string& path : {checkpoint_path(dir), previous_checkpoint_path(dir)}) {
        std::string bytes, why;
        std::error_code ec;
        if (!fs::exists(path, ec)) {
            reasons += (reasons.empty() ? "" : "; ") + path + ": none";
            continue;
        }
        if (read_whole_file(path, &bytes, &why) &&
            decode_checkpoint(bytes, params_text, columns, out, &why)) {
            if (used) *used = path;
            return true;
        }
        reasons += (reasons.empty() ? "" : "; ") + path + ": " + why;
    }
    set_error(error, "no usable checkpoint (" + reasons + ")");
    return false;
}

}  // namespace mps::jobs
