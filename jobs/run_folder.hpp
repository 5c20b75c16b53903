// jobs/run_folder.hpp: the layout of a run's folder, in one place (jobs layer). The runner
// writes it, the server serves from it, mps-run leaves it for the user:
//
//   params.json         every parameter, resolved (written first)
//   stats.csv           a statistics row a line (jobs/stats_csv.hpp)
//   frames/NNNNN.mpsf   frame k, binary (jobs/mpsf.hpp)
//   frames/NNNNN.vtp    frame k, VTK (jobs/vtk.hpp)
//   frames/bounds.txt   xmin xmax zmin zmax particles of frame 0 (walls do not move)
//   frames.pvd          the .vtp series with times, for ParaView
//   result.json         the summary, written last
//   checkpoint.bin      the whole state for a resume (jobs/checkpoint.hpp), and the one
//   checkpoint.prev.bin before it; recoveries: the server's crash recoveries of the run
//   job.sh, slurm-params.json, attempt, slurm-N.out: the slurm executor's batch script,
//   the parameters it runs, its current attempt, Slurm's output (jobs/slurm.hpp)
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "engine/particles.hpp"
#include "jobs/records.hpp"

namespace mps::jobs {

class RunFolder {
public:
    explicit RunFolder(std::string dir) : dir_(std::move(dir)) {}
    const std::string& dir() const { return dir_; }

    std::string params() const { return dir_ + "/params.json"; }
    std::string result() const { return dir_ + "/result.json"; }
    std::string stats() const { return dir_ + "/stats.csv"; }
    std::string pvd() const { return dir_ + "/frames.pvd"; }
    std::string frames_dir() const { return dir_ + "/frames"; }
    std::string mpsf(long k) const { return frames_dir() + "/" + mpsf_name(k); }
    std::string vtp(long k) const { return frames_dir() + "/" + vtp_name(k); }
    static std::string mpsf_name(long k);  // "00003.mpsf" (more digits past 99999)
    static std::string vtp_name(long k);   // "00003.vtp"
    // The .vtp's path as frames.pvd names it ("frames/00003.vtp").
    static std::string pvd_entry(long k) { return "frames/" + vtp_name(k); }

    // Creates frames/ and removes the frames of an earlier run in the same folder.
    bool prepare(std::string* error) const;
    bool has_frame(long k) const;  // both files of frame k exist

    // The extent of frame 0, written once when frame 0 is (atomically).
    bool write_bounds(const Particles& p, std::string* error) const;
    // The bounds and particle count of frame 0; from bounds.txt, or (folders written
    // before it existed) from frame 0 itself. Nothing before frame 0.
    std::optional<FrameListing::Bounds> bounds(long* particles = nullptr) const;

    // The files of the archive, relative to the folder and in its order: params.json,
    // result.json, stats.csv, frames.pvd (those that exist), then frames/*.vtp sorted.
    std::vector<std::string> archive_members() const;

private:
    std::string dir_;
};

}  // namespace mps::jobs
