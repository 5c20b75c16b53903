// engine/neighbors/neighbor_grid.cpp: see neighbor_grid.hpp.
#include "engine/neighbors/neighbor_grid.hpp"

#include <algorithm>
#include <cmath>

namespace mps {

void NeighborGrid::build(const std::vector<double>& x, const std::vector<double>& z,
                         const std::vector<std::uint8_t>& include, double radius, int threads) {
    const int n = static_cast<int>(x.size());
    offset_.assign(n + 1, 0);
    index_.clear();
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

    const double r2 = radius * radius;
    auto scan = [&](int i, auto&& visit) {
        const int c = cell_of_[i];
        const int cx = c % nx, cz = c / nx;
        for (int dz = -1; dz <= 1; ++dz) {
            const int zz = cz + dz;
            if (zz < 0 || zz >= nz) continue;
            for (int dx = -1; dx <= 1; ++dx) {
                const int xx = cx + dx;
                if (xx < 0 || xx >= nx) continue;
                const int cell = zz * nx + xx;
                for (int s = cell_start_[cell]; s < cell_start_[cell + 1]; ++s) {
                    const int j = sorted_[s];
                    if (j == i) continue;
                    const double ddx = x[j] - x[i], ddz = z[j] - z[i];
                    if (ddx * ddx + ddz * ddz < r2) visit(j);
                }
            }
        }
    };

    // Pass 1 counts, pass 2 fills; both parallel over particles.
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (int i = 0; i < n; ++i) {
        if (cell_of_[i] < 0) continue;
        int count = 0;
        scan(i, [&](int) { ++count; });
        offset_[i + 1] = count;
    }
    for (int i = 0; i < n; ++i) offset_[i + 1] += offset_[i];
    index_.resize(offset_[n]);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (int i = 0; i < n; ++i) {
        if (cell_of_[i] < 0) continue;
        int k = offset_[i];
        scan(i, [&](int j) { index_[k++] = j; });
        std::sort(index_.begin() + offset_[i], index_.begin() + offset_[i + 1]);
    }
}

}  // namespace mps
