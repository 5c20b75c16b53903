// engine/simulation_stabilisers.cpp: the optional stages after the pressure correction
// (engine layer), each chosen by name in settings.hpp (defaults: dynamic stabilization and
// shifting of the air, chosen by measurement in docs/validation.md); docs/method.md
// section 7 has their formulas.
//
// * anti_clustering (mps.anti_clustering), pairs closer than a distance repaired after
//   the correction, so that the pressure's own clustering is undone in the same step:
//   - "collision": the collision model of step 2 (collide(), collision_distance and
//     restitution) applied once more;
//   - "dynamic-stabilization": after Tsuruta, Khayyer & Gotoh (2013, Comput. Fluids
//     82:158): a pair (i, j) closer than r_s = stabilization_distance l0 gets the velocity
//     that separates it to r_s within the step, shared by mass:
//         du_i = -sum_j m_j / (m_i + m_j) (r_s - r_ij) / dt e_ij,  e_ij = (r_j - r_i) / r_ij,
//     whether or not the pair approaches (a wall neighbour is at rest with infinite mass:
//     the fluid particle takes the whole repair). Positions move by du_i dt. This is the
//     direct velocity form; the paper writes the repair as a pressure-gradient-like term.
// * shift (mps.shifting): particle shifting (Lind, Xu, Stansby & Rogers 2012, J. Comput.
//   Phys. 231:1499, with the diffusion coefficient of Skillen et al. 2013, Comput. Methods
//   Appl. Mech. Eng. 265:163):
//         dr_i = -D grad C_i,   D = A l0 |u_i| dt,
//         grad C_i = (d / n0_grad) sum_j (r_j - r_i) / r_ij^2 w(r_ij, re_g),
//   |dr_i| at most 0.1 l0, no velocity correction. grad C points to where the neighbours
//   crowd, so particles move towards uniform spacing. "air" shifts the air particles only
//   (their neighbours: every fluid and wall particle); "all" shifts water too, its
//   neighbours water and walls, and a water particle flagged free surface (which in two
//   phases includes the water-air interface) keeps only the shift along the surface
//   (the component along the surface's normal removed): never across the liquid's
//   surface. That normal is the direction of the number density's moment
//   sum_j (r_j - r_i) / r_ij w(r_ij, re_n) over water and walls.
#include <omp.h>

#include <algorithm>
#include <cmath>

#include "engine/simulation_impl.hpp"

namespace mps {

void Simulation::Impl::anti_clustering(double dt) {
    const AntiClustering kind = s.mps.anti_clustering;
    if (kind == AntiClustering::None) return;
    if (kind == AntiClustering::Collision) {
        collide(dt);
        return;
    }
    const long n = static_cast<long>(P.size());
    const double rs = s.mps.stabilization_distance * l0;
    const Stencil near = stencil(rs);
    auto solid_or_fluid = [&](int j) { return P.kind[j] != Kind::Dummy && active[j] != 0; };
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        u_star[i] = w_star[i] = 0;
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        const double mi = P.rho[i];
        double du = 0, dw = 0;
        for_each_neighbour(
            near, i,
            [&](int j, double dx, double dz, double r2) {
                if (r2 <= 0) return;
                const double r = std::sqrt(r2);
                const double share = is_fluid(P.kind[j]) ? P.rho[j] / (mi + P.rho[j]) : 1.0;
                const double speed = share * (rs - r) / dt;
                du -= speed * dx / r;
                dw -= speed * dz / r;
            },
            solid_or_fluid);
        u_star[i] = du;
        w_star[i] = dw;
    }
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        P.u[i] += u_star[i];
        P.w[i] += w_star[i];
        P.x[i] += dt * u_star[i];
        P.z[i] += dt * w_star[i];
    }
}

void Simulation::Impl::shift(double dt) {
    const Shifting which = s.mps.shifting;
    if (which == Shifting::None) return;
    const long n = static_cast<long>(P.size());
    const double coef = d / lat.n0_gradient;
    const double a = s.mps.shifting_coefficient;
    const double cap = 0.1 * l0;
    const Stencil grad = stencil(re_g), wide = stencil(re_n);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        u_star[i] = w_star[i] = 0;
        const Kind k = P.kind[i];
        if (!is_fluid(k) || !active[i]) continue;
        if (k == Kind::Water && which != Shifting::All) continue;
        const bool water = k == Kind::Water;
        double gx = 0, gz = 0;
        for_each_neighbour(
            grad, i,
            [&](int, double dx, double dz, double r2) {
                if (r2 <= 0) return;
                const double f = kernel->weight(std::sqrt(r2), re_g) / r2;
                gx += dx * f;
                gz += dz * f;
            },
            [&](int j) {
                return P.kind[j] != Kind::Dummy && active[j] != 0 &&
                       !(water && P.kind[j] == Kind::Air);
            });
        gx *= coef;
        gz *= coef;
        const double diffusion = a * l0 * std::hypot(P.u[i], P.w[i]) * dt;
        double sx = -diffusion * gx, sz = -diffusion * gz;
        if (water && (P.flags[i] & kFreeSurface)) {
            // Only along the surface: remove the component along the surface's normal,
            // the direction of sum_j (r_j - r_i) / r_ij w(r_ij, re_n) over the water and
            // wall neighbours (the wider support sees the surface, not i's own offset).
            double nx = 0, nz = 0;
            for_each_neighbour(
                wide, i,
                [&](int, double dx, double dz, double r2) {
                    if (r2 <= 0) return;
                    const double r = std::sqrt(r2);
                    const double f = kernel->weight(r, re_n) / r;
                    nx += dx * f;
                    nz += dz * f;
                },
                [&](int j) {
                    return P.kind[j] != Kind::Dummy && active[j] != 0 && P.kind[j] != Kind::Air;
                });
            const double n2 = nx * nx + nz * nz;
            if (n2 > 0) {
                const double along = (sx * nx + sz * nz) / n2;
                sx -= along * nx;
                sz -= along * nz;
            }
        }
        const double len = std::hypot(sx, sz);
        if (len > cap) {
            sx *= cap / len;
            sz *= cap / len;
        }
        u_star[i] = sx;
        w_star[i] = sz;
    }
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        P.x[i] += u_star[i];
        P.z[i] += w_star[i];
    }
}

}  // namespace mps
