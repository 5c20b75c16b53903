// jobs/checkpoint.hpp: a run's checkpoint file (jobs layer: files only). The runner
// writes the engine's whole state (engine/simulation.hpp, EngineState) and its own (the
// output schedules, the statistics so far) into the run folder, atomically and durably;
// `mps-run --resume DIR` and the server's recovery continue from it, bit for bit as the
// run would have gone on (docs/reliability.md).
//
// Layout, little-endian: "MPSCHK01", u32 format version, u64 FNV-1a hash of the run's
// params.json text, the sections (doubles, 64-bit integers, byte and string arrays, each
// array with its u64 length), and a trailing u64 FNV-1a hash of every byte before it. A
// file cut short, bit-flipped, of another format version or of other parameters is
// refused with a message that says which.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "engine/simulation.hpp"

namespace mps::jobs {

// The runner's own state at the checkpoint.
struct RunnerState {
    double stats_next = 0, frames_next = 0;  // the schedules' next due times
    double t_stats = -1, t_frame = -1;       // the times of the last row and frame
    std::vector<double> frame_times;         // frame k's time (frames.pvd)
    std::vector<StatsRow> rows;              // every statistics row written so far
    long long bytes_written = 0, pvd_bytes = 0;
    double drop_sum = 0, drop_radius = 0;
    long drop_samples = 0;
    double wall_s = 0;  // wall seconds the run had taken (before any earlier resume too)
};

struct Checkpoint {
    EngineState engine;
    RunnerState runner;
};

inline constexpr unsigned kCheckpointFormat = 1;

// FNV-1a, 64 bits.
unsigned long long fnv1a64(std::string_view bytes);

std::string encode_checkpoint(const Checkpoint& c, std::string_view params_text);
// False (and *error) when the bytes are not a whole, intact checkpoint of this format for
// these parameters. columns: the statistics' point columns (gauges, probes) of the run.
bool decode_checkpoint(std::string_view bytes, std::string_view params_text,
                       const PointColumns& columns, Checkpoint* out, std::string* error);

// In the run folder: checkpoint.bin, the previous one kept as checkpoint.prev.bin.
std::string checkpoint_path(const std::string& dir);
std::string previous_checkpoint_path(const std::string& dir);
// Writes a new checkpoint durably (temporary file, fsync, the current one renamed to
// the previous, the new one renamed in, the folder fsynced).
bool write_checkpoint(const std::string& dir, const Checkpoint& c, std::string_view params_text,
                      std::string* error);
// The newest usable checkpoint: checkpoint.bin, else checkpoint.prev.bin. *used names the
// file read; *error says why each was refused when neither is usable.
bool load_checkpoint(const std::string& dir, std::string_view params_text,
                     const PointColumns& columns, Checkpoint* out, std::string* used,
                     std::string* error);

}  // namespace mps::jobs
