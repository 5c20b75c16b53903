// engine/neighbors/neighbor_grid.hpp: a cell-grid neighbour search producing a CSR list
// (engine layer). Cells have the search radius as their side, particles are sorted into
// them by a counting sort, and each particle scans its 3 x 3 block of cells. Every pair
// closer than the radius appears twice (i in j's list and j in i's), each list sorted by
// index, so loops over neighbours need no atomics and give the same sums every run.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/thread_block.hpp"

namespace mps {

class NeighborGrid {
public:
    // Lists, for every particle with include[i] != 0, the included particles j != i with
    // |r_j - r_i| < radius. Excluded particles get empty lists. threads > 0. With
    // 0 < near_radius < radius a second, shorter list is kept too: the same neighbours
    // closer than near_radius, in the same order (a subsequence of the first), for the
    // loops whose support is small (the gradient's, the collisions').
    void build(const std::vector<double>& x, const std::vector<double>& z,
               const std::vector<std::uint8_t>& include, double radius, int threads,
               double near_radius = 0);

    // Neighbours of i: index[begin(i)] ... index[end(i) - 1].
    int begin(int i) const { return offset_[i]; }
    int end(int i) const { return offset_[i + 1]; }
    const std::vector<int>& index() const { return index_; }
    long pair_count() const { return static_cast<long>(index_.size()); }
    // The near list (the full one when none was asked for):
    // near_index()[near_begin(i)] ... near_index()[near_end(i) - 1].
    int near_begin(int i) const { return has_near_ ? near_offset_[i] : offset_[i]; }
    int near_end(int i) const { return has_near_ ? near_offset_[i + 1] : offset_[i + 1]; }
    const std::vector<int>& near_index() const { return has_near_ ? near_index_ : index_; }

private:
    std::vector<int> offset_, index_;
    bool has_near_ = false;
    std::vector<int> near_offset_, near_index_;
    std::vector<int> cell_start_, cell_of_, sorted_, fill_;
    // A thread's share of build(): its block of particles, their lists, and the runs
    // being merged (kept, so a build allocates nothing once they have grown).
    struct alignas(64) Scratch {  // a cache line of its own: no false sharing
        ThreadBlock block;
        std::vector<int> list, runs, merged, near;
    };
    std::vector<Scratch> team_;
};

}  // namespace mps
