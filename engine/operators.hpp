// engine/operators.hpp: the MPS operators of docs/method.md section 4 for one particle i,
// over its neighbour list, in the forms the step uses (engine layer, header-only so the
// stages inline them):
//
//   n_i            = sum_{j != i} w(r_ij)
//   <grad phi>_i   = (d / n0) sum_j (phi_j - phi_i) (r_j - r_i) / r_ij^2 w(r_ij)
//   <lap phi>_i    = (2d / (lambda n0)) sum_j (phi_j - phi_i) w(r_ij)
//   corrected grad = M_i^-1 sum_j (phi_j - phi_i) r_ij / r_ij^2 w(r_ij),
//                    M_i = sum_j w(r_ij) r_ij (x) r_ij / r_ij^2
//
// Koshizuka & Oka (1996); the corrective matrix Randles & Libersky (1996), in MPS Khayyer &
// Gotoh (2011, J. Comput. Phys. 230:3093). n0 and lambda belong to the same kernel and radius (see
// lattice_sums in kernels.hpp). A neighbour mask lets a caller leave out, say, dummy
// particles; by default every listed neighbour within re counts. The functions return
// the sums; the caller applies d / n0 or 2d / (lambda n0).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "engine/kernels/kernels.hpp"
#include "engine/neighbors/neighbor_grid.hpp"

namespace mps {

struct Stencil {
    const std::vector<double>& x;
    const std::vector<double>& z;
    const NeighborGrid& grid;
    const Kernel& kernel;
    double re;          // support (m)
    bool near = false;  // the grid's near list covers re (it is shorter; the same sums)
    // Select the pairs inside re before visiting them (for_each_neighbour), where a good
    // share of the list lies beyond re; a support far inside the list's radius (the
    // collisions') keeps the plain loop, whose branch is then nearly always the same.
    bool compact = false;
};

struct AllNeighbours {
    bool operator()(int) const { return true; }
};

// visit(j, dx, dz, r2) for each listed neighbour j with r_ij < re and use(j), in the
// list's order. visit must not move particles (the distances of a chunk are taken before
// its visits): every caller accumulates and writes positions in a later loop.
template <class Visit, class Use = AllNeighbours>
inline void for_each_neighbour(const Stencil& s, int i, Visit&& visit, Use use = {}) {
    const std::vector<int>& nb = s.near ? s.grid.near_index() : s.grid.index();
    const double re2 = s.re * s.re;
    const int first = s.near ? s.grid.near_begin(i) : s.grid.begin(i);
    const int last = s.near ? s.grid.near_end(i) : s.grid.end(i);
    const double xi = s.x[i], zi = s.z[i];
    if (!s.compact) {
        for (int k = first; k < last; ++k) {
            const int j = nb[k];
            const double dx = s.x[j] - xi, dz = s.z[j] - zi;
            const double r2 = dx * dx + dz * dz;
            if (r2 >= re2 || !use(j)) continue;
            visit(j, dx, dz, r2);
        }
        return;
    }
    // In chunks: the first pass keeps the pairs inside re without a branch (the count
    // advances by the comparison), the second visits them. A branch on r < re taken at
    // random, as it is once the particles leave the lattice, costs a pipeline flush a miss
    // and serialises the pairs' square roots and divisions (docs/performance.md, session
    // 11). The same pairs in the same order: the same sums, bit for bit.
    constexpr int kChunk = 64;
    int js[kChunk];
    double r2s[kChunk];
    for (int k0 = first; k0 < last; k0 += kChunk) {
        const int k1 = std::min(last, k0 + kChunk);
        int m = 0;
        for (int k = k0; k < k1; ++k) {
            const int j = nb[k];
            const double dx = s.x[j] - xi, dz = s.z[j] - zi;
            const double r2 = dx * dx + dz * dz;
            js[m] = j;
            r2s[m] = r2;
            m += r2 < re2;
        }
        for (int q = 0; q < m; ++q) {
            const int j = js[q];
            if (use(j)) visit(j, s.x[j] - xi, s.z[j] - zi, r2s[q]);
        }
    }
}

// ---- the step's forms ------------------------------------------------------------------
// engine/simulation.cpp calls these (tests/test_engine.cpp checks them on a lattice). They
// return the sums over neighbours; the caller applies d / n0 or 2d / (lambda n0).

// {sum_j (phi_j - phi_i) x_ij / r_ij^2 w_ij, ... z_ij ..., the same for psi}: the velocity
// gradient tensor's sums of two fields (u, w), for the eddy viscosity.
template <class Phi, class Psi, class Use = AllNeighbours>
inline std::array<double, 4> gradient_sums2(const Stencil& s, int i, Phi&& phi, Psi&& psi,
                                            Use use = {}) {
    const double phi_i = phi(i), psi_i = psi(i);
    std::array<double, 4> g{0, 0, 0, 0};
    for_each_neighbour(
        s, i,
        [&](int j, double dx, double dz, double r2) {
            if (r2 <= 0) return;
            const double f = s.kernel.weight(std::sqrt(r2), s.re) / r2;
            const double da = phi(j) - phi_i, db = psi(j) - psi_i;
            g[0] += da * dx * f;
            g[1] += da * dz * f;
            g[2] += db * dx * f;
            g[3] += db * dz * f;
        },
        use);
    return g;
}

// {sum_j factor(j, (phi_j - ref) / r_ij^2 w_ij) x_ij, ... z_ij}: the pressure gradient's
// sums about a reference value ref (p_hat_i), with a pair factor (the density weight
// 2 / (rho_i + rho_j), applied as the caller writes it).
template <class Phi, class Factor, class Use = AllNeighbours>
inline std::array<double, 2> gradient_sums(const Stencil& s, int i, double ref, Phi&& phi,
                                           Factor&& factor, Use use = {}) {
    double gx = 0, gz = 0;
    for_each_neighbour(
        s, i,
        [&](int j, double dx, double dz, double r2) {
            if (r2 <= 0) return;
            const double wij = s.kernel.weight(std::sqrt(r2), s.re);
            const double f = factor(j, (phi(j) - ref) / r2 * wij);
            gx += f * dx;
            gz += f * dz;
        },
        use);
    return {gx, gz};
}

// One neighbour's term of M_i, for a caller that gathers M_i in a pass of its own.
inline void add_corrective(const Stencil& s, double dx, double dz, double r2,
                           std::array<double, 3>& m) {
    if (r2 <= 0) return;
    const double f = s.kernel.weight(std::sqrt(r2), s.re) / r2;
    m[0] += f * dx * dx;
    m[1] += f * dx * dz;
    m[2] += f * dz * dz;
}

// {M_xx, M_xz, M_zz} of the corrective matrix M_i = sum_j w_ij r_ij (x) r_ij / r_ij^2
// (Randles & Libersky 1996; in MPS Khayyer & Gotoh 2011): M_i^-1 times gradient_sums()
// about ref = phi_i is exact for a linear field phi on any arrangement of the neighbours.
// On a full lattice M_i = (n0 / d) I, so d / n0 is its inverse there.
template <class Use = AllNeighbours>
inline std::array<double, 3> corrective_matrix(const Stencil& s, int i, Use use = {}) {
    std::array<double, 3> m{0, 0, 0};
    for_each_neighbour(
        s, i, [&](int, double dx, double dz, double r2) { add_corrective(s, dx, dz, r2, m); }, use);
    return m;
}

// M^-1 g for the corrective matrix m = {M_xx, M_xz, M_zz} when det(M) coef^2 >= min_det
// (coef = d / n0: 1 on a full lattice); otherwise coef g, the standard operator. Returns
// whether M was used.
inline bool apply_corrective(const std::array<double, 3>& m, double coef, double min_det,
                             std::array<double, 2>& g) {
    const double det = m[0] * m[2] - m[1] * m[1];
    if (!(det * coef * coef >= min_det)) {
        g = {coef * g[0], coef * g[1]};
        return false;
    }
    g = {(m[2] * g[0] - m[1] * g[1]) / det, (m[0] * g[1] - m[1] * g[0]) / det};
    return true;
}

// {sum_j weight(j) (phi_j - phi_i) w_ij, the same for psi}: the Laplacian's sums of two
// fields (u, w) with a pair weight (the viscosity nu_ij).
template <class Weight, class Phi, class Psi>
inline std::array<double, 2> laplacian_sums2(const Stencil& s, int i, Weight&& weight, Phi&& phi,
                                             Psi&& psi) {
    const double phi_i = phi(i), psi_i = psi(i);
    double la = 0, lb = 0;
    for_each_neighbour(s, i, [&](int j, double, double, double r2) {
        const double wij = s.kernel.weight(std::sqrt(r2), s.re);
        const double k = weight(j);
        la += k * (phi(j) - phi_i) * wij;
        lb += k * (psi(j) - psi_i) * wij;
    });
    return {la, lb};
}

}  // namespace mps
