// engine/neighbors/neighbor_grid.cpp: see neighbor_grid.hpp.
#include "engine/neighbors/neighbor_grid.hpp"

#include "engine/thread_block.hpp"

#include <algorithm>
#include <cmath>

#include <omp.h>

namespace mps {

void NeighborGrid::build(const std::vector<double>& x, const std::vector<double>& z,
                         const std::vector<std::uint8_t>& include, double radius, int threads,
                         double near_radius) {
    const int n = static_cast<int>(x.size());
    offset_.assign(n + 1, 0);
    index_.clear();
    has_near_ = near_radius > 0 && near_radius < radius;
    if (has_near_) {
        near_offset_.assign(n + 1, 0);
        near_index_.clear();
    }
    if (n == 0) return;

    double xmin = INFINITY, xmax = -INFINITY, zmin = INFINITY, zmax = -INFINITY;
    for (int i = 0; i < n; ++i) {
        if (!include[i] || !std::isfinite(x[i]) || !std::isfinite(z[i])) continue;
        xmin = std::min(xmin, x[i]);
        xmax = std::max(xmax, x[i]);
        zmin = std::min(zmin, z[i]);
        zmax = std::max(zmax, z[i]);
    }
    if (!(xmin <= xmax)) return;  // nothing included
    // Cells of the search radius; if the included particles span a box that would need
    // far more cells than particles, the cells grow instead (correct, only slower).
    double h = radius;
    const double max_cells = 16.0 * n + 4096.0;
    while (((xmax - xmin) / h + 1) * ((zmax - zmin) / h + 1) > max_cells) h *= 2;
    const int nx = static_cast<int>((xmax - xmin) / h) + 1;
    const int nz = static_cast<int>((zmax - zmin) / h) + 1;
    const long ncell = static_cast<long>(nx) * nz;

    // Counting sort of the included particles into cells (row-major, x fastest).
    cell_of_.assign(n, -1);
    cell_start_.assign(ncell + 1, 0);
    for (int i = 0; i < n; ++i) {
        if (!include[i] || !std::isfinite(x[i]) || !std::isfinite(z[i])) continue;
        const int cx = std::min(nx - 1, static_cast<int>((x[i] - xmin) / h));
        const int cz = std::min(nz - 1, static_cast<int>((z[i] - zmin) / h));
        cell_of_[i] = cz * nx + cx;
        ++cell_start_[cell_of_[i] + 1];
    }
    for (long c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
    sorted_.assign(cell_start_[ncell], 0);
    fill_.assign(cell_start_.begin(), cell_start_.end() - 1);
    for (int i = 0; i < n; ++i)
        if (cell_of_[i] >= 0) sorted_[fill_[cell_of_[i]]++] = i;  // ascending i per cell

    // One pass over the particles: each thread takes a contiguous block and writes its
    // particles' lists into a buffer of its own, each list merged from the sorted runs of
    // the (up to) nine cells scanned, so it comes out in ascending index order without a
    // sort; the buffers are then concatenated in thread order. The lists are the same as
    // a scan and a sort would give (the test against brute force), so every sum over them
    // is too. Nothing is allocated once the buffers have grown.
    const double r2 = radius * radius, near_r2 = has_near_ ? near_radius * near_radius : 0.0;
    const int want = std::max(1, threads);
    if (static_cast<int>(team_.size()) < want) team_.resize(want);
    int used = 1;
#pragma omp parallel num_threads(want)
    {
        const int t = omp_get_thread_num(), nt = omp_get_num_threads();
        if (t == 0) used = nt;
        Scratch& b = team_[t];
        b.block = thread_block(n, t, nt);
        b.list.clear();
        b.near.clear();
        for (int i = b.block.lo; i < b.block.hi; ++i) {
            const int c = cell_of_[i];
            if (c < 0) {
                offset_[i + 1] = 0;
                if (has_near_) near_offset_[i + 1] = 0;
                continue;
            }
            const int cx = c % nx, cz = c / nx;
            b.runs.clear();
            int bounds[10];
            int nr = 0;
            bounds[0] = 0;
            for (int dz = -1; dz <= 1; ++dz) {
                const int zz = cz + dz;
                if (zz < 0 || zz >= nz) continue;
                for (int dx = -1; dx <= 1; ++dx) {
                    const int xx = cx + dx;
                    if (xx < 0 || xx >= nx) continue;
                    const int cell = zz * nx + xx;
                    // Room for the whole cell, then each candidate written and kept by
                    // advancing the end over it: no branch on the distance, which a
                    // disordered flow takes at random (docs/performance.md, session 11).
                    int size = bounds[nr];
                    b.runs.resize(size + cell_start_[cell + 1] - cell_start_[cell]);
                    int* out = b.runs.data();
                    for (int k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k) {
                        const int j = sorted_[k];
                        const double ddx = x[j] - x[i], ddz = z[j] - z[i];
                        const double d2 = ddx * ddx + ddz * ddz;
                        // 2j + [closer than near_radius]: the order is j's, the flag rides
                        // through the merge.
                        out[size] = 2 * j + (d2 < near_r2);
                        size += (d2 < r2) & (j != i);
                    }
                    b.runs.resize(size);
                    if (size > bounds[nr]) bounds[++nr] = size;  // a non-empty run
                }
            }
            // Merge neighbouring runs pairwise until one is left (runs ascend within a
            // cell, and the cells' sets are disjoint).
            while (nr > 1) {
                b.merged.resize(b.runs.size());
                int m = 0;
                for (int r = 0; r < nr; r += 2) {
                    const int* first = b.runs.data() + bounds[r];
                    const int* mid = b.runs.data() + bounds[std::min(r + 1, nr)];
                    const int* last = b.runs.data() + bounds[std::min(r + 2, nr)];
                    std::merge(first, mid, mid, last, b.merged.data() + bounds[r]);
                    bounds[++m] = bounds[std::min(r + 2, nr)];
                }
                nr = m;
                std::swap(b.runs, b.merged);
            }
            // One pass over the merged run: every entry into the list, the flagged ones
            // into the near list (kept branch-free, as above; without a near list the
            // flags are all 0 and its buffer stays empty).
            const size_t list_at = b.list.size(), before = b.near.size();
            b.list.resize(list_at + b.runs.size());
            b.near.resize(before + b.runs.size());
            size_t kept = before;
            for (size_t q = 0; q < b.runs.size(); ++q) {
                const int v = b.runs[q];
                b.list[list_at + q] = v >> 1;
                b.near[kept] = v >> 1;
                kept += v & 1;
            }
            b.near.resize(kept);
            offset_[i + 1] = static_cast<int>(b.runs.size());
            if (has_near_) near_offset_[i + 1] = static_cast<int>(kept - before);
        }
    }
    for (int i = 0; i < n; ++i) offset_[i + 1] += offset_[i];
    index_.resize(offset_[n]);
    for (int t = 0; t < used; ++t)
        std::copy(team_[t].list.begin(), team_[t].list.end(),
                  index_.begin() + offset_[team_[t].block.lo]);
    if (!has_near_) return;
    for (int i = 0; i < n; ++i) near_offset_[i + 1] += near_offset_[i];
    near_index_.resize(near_offset_[n]);
    for (int t = 0; t < used; ++t)
        std::copy(team_[t].near.begin(), team_[t].near.end(),
                  near_index_.begin() + near_offset_[team_[t].block.lo]);
}

}  // namespace mps
