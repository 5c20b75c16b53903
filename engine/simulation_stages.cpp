// engine/simulation_stages.cpp: the stages of the step (engine layer), in the order
// Simulation::Impl::step() (engine/simulation.cpp) calls them; each one's formula and
// source is in its comment and in docs/method.md sections 6-9.
#include <omp.h>

#include <algorithm>
#include <cmath>

#include "engine/simulation_impl.hpp"

namespace mps {
using detail::fmt2;

// The corrected gradient's floor on det(M_i) (d / n0)^2 (1 on a full lattice), below which
// the standard gradient is used (correct()).
constexpr double kMinCorrectiveDet = 0.5;

// Local water depth for the mixing length: the top of the highest water particle in each
// column of width l0; a particle's H is the larger of its own column's and the adjacent
// column nearer to it (a window of about 2 l0, docs/method.md section 6).
void Simulation::Impl::water_depth_columns() {
    const long ncol = std::lround(s.geometry.tank_length / l0) + 1;
    depth_top.assign(ncol, 0.0);
    for (size_t i = 0; i < P.size(); ++i) {
        if (P.kind[i] != Kind::Water || !active[i]) continue;
        const long c = std::clamp<long>(static_cast<long>(std::floor(P.x[i] / l0)), 0, ncol - 1);
        depth_top[c] = std::max(depth_top[c], P.z[i] + 0.5 * l0);
    }
}

// Step 0: the eddy viscosity nu_t of every water particle (docs/method.md section 6). The
// velocity gradient is the MPS gradient over water and wall neighbours (walls at rest),
// the same support as the single-phase free surface.
void Simulation::Impl::eddy_viscosity() {
    const TurbulenceModel model = s.turbulence.model;
    const long n = static_cast<long>(P.size());
    if (!needs_velocity_gradient(model)) {
        const double value = model == TurbulenceModel::Constant ? s.turbulence.eddy_viscosity : 0.0;
        for (long i = 0; i < n; ++i) P.nu_t[i] = P.kind[i] == Kind::Water ? value : 0.0;
        return;
    }
    const bool mixing = model == TurbulenceModel::MixingLength;
    if (mixing) water_depth_columns();
    const long ncol = static_cast<long>(depth_top.size());
    const double kappa = s.turbulence.kappa;
    const double smag_length = s.turbulence.smagorinsky_cs * l0;
    const double coef = d / lat.n0_gradient;
    const Stencil grad = stencil(re_g);
    auto not_air = [&](int j) { return P.kind[j] != Kind::Air; };
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        P.nu_t[i] = 0;
        if (P.kind[i] != Kind::Water || !active[i]) continue;
        const std::array<double, 4> sums = gradient_sums2(
            grad, i, [&](int j) { return P.u[j]; }, [&](int j) { return P.w[j]; }, not_air);
        VelocityGradient g;
        g.du_dx = sums[0] * coef;
        g.du_dz = sums[1] * coef;
        g.dw_dx = sums[2] * coef;
        g.dw_dz = sums[3] * coef;
        double length = smag_length;
        if (mixing) {
            const long c =
                std::clamp<long>(static_cast<long>(std::floor(P.x[i] / l0)), 0, ncol - 1);
            const double centre = (c + 0.5) * l0;
            const long other = std::clamp<long>(P.x[i] < centre ? c - 1 : c + 1, 0, ncol - 1);
            const double depth = std::max(depth_top[c], depth_top[other]);
            length = mixing_length(P.z[i], depth, kappa);
        }
        P.nu_t[i] = length * length * strain_rate(g);
    }
}

// Step 1: viscosity and gravity. The Laplacian of the velocity uses the pairwise
// viscosity nu_ij (docs/method.md section 6): the arithmetic mean of nu + nu_t within a
// phase, across a water-air pair the dynamic viscosities' harmonic mean over rho_i
// (nu_pair()); a wall neighbour (at rest) takes the fluid particle's own value.
// Explicit (sub-stepped) or implicit (implicit_viscosity()).
void Simulation::Impl::predict(double dt) {
    const long n = static_cast<long>(P.size());
    const bool viscous = s.turbulence.model != TurbulenceModel::None;
    const double g = s.fluid.gravity;
    const Stencil lap = stencil(re_l);
    // The explicit viscous term is stable for nu dt / l0^2 up to time.viscous_number; a
    // fixed dt beyond it (the paper's 3 ms under a large eddy viscosity) is split into
    // that many viscous sub-steps, the pressure step keeping dt.
    auto substeps_needed = [&] {
        double numax = 0;
#pragma omp parallel for reduction(max : numax) schedule(dynamic, 256) num_threads(threads)
        for (long i = 0; i < n; ++i)
            if (is_fluid(P.kind[i]) && active[i]) numax = std::max(numax, P.nu[i] + P.nu_t[i]);
        const double ratio = numax * dt / (s.time.viscous_number * l0 * l0);
        return std::clamp(static_cast<int>(std::ceil(ratio * (1 - 1e-9))), 1, kMaxViscousSubsteps);
    };
    const bool implicit = viscous && implicit_viscous;
    int sub = viscous && !implicit ? substeps_needed() : 1;
    // u_star holds the velocity being advanced; u_tmp the next sub-step's.
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        u_star[i] = u_start[i] = P.u[i];
        w_star[i] = w_start[i] = P.w[i];
    }
    // Implicit: one solve; should it not converge (not seen), the explicit sub-steps.
    bool explicit_steps = viscous;
    if (implicit) {
        explicit_steps = !implicit_viscosity(dt);
        if (explicit_steps) sub = substeps_needed();
    }
    max_substeps = std::max(max_substeps, sub);
    const double hs = dt / sub;
    for (int k = 0; k < sub && explicit_steps; ++k) {
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
        for (long i = 0; i < n; ++i) {
            u_tmp[i] = u_star[i];
            w_tmp[i] = w_star[i];
            if (!is_fluid(P.kind[i]) || !active[i]) continue;
            const double nui = P.nu[i] + P.nu_t[i];
            const std::array<double, 2> l = laplacian_sums2(
                lap, i, [&](int j) { return nu_pair(i, j, nui); }, [&](int j) { return u_star[j]; },
                [&](int j) { return w_star[j]; });
            u_tmp[i] += hs * lap_coef * l[0];
            w_tmp[i] += hs * lap_coef * l[1];
        }
        std::swap(u_star, u_tmp);
        std::swap(w_star, w_tmp);
    }
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        P.u[i] = u_star[i];
        P.w[i] = w_star[i] - dt * g;
        P.x[i] += dt * P.u[i];
        P.z[i] += dt * P.w[i];
    }
}

// Step 1, implicit viscosity (time.viscous_scheme = implicit): backward Euler,
//     u_i - h sum_j nu_ij (u_j - u_i) w_ij = u_i^n,     h = dt 2d / (lambda n0),
// the same pairwise viscosity and Laplacian as the explicit form; a wall or dummy
// neighbour (at rest, u_j = 0) adds h nu_i w_ij to the diagonal. One row per active fluid
// particle. Across a water-air pair nu_ij = mu_ij / rho_i differs from nu_ji (nu_pair()):
// air row i is then scaled by s_i = sqrt(rho_i / rho_water) and solved for s_i u_i, which
// makes the off-diagonal h mu_ij w_ij / (rho_water s_i s_j) symmetric (water: s = 1,
// the rows as they were). The matrix is symmetric and diagonally dominant, so
// Jacobi-CG warm-started from u^n solves it for u and for w in a few iterations, and the
// step needs no viscous limit (docs/method.md section 6). False if a solve failed.
bool Simulation::Impl::implicit_viscosity(double dt) {
    const int n = static_cast<int>(P.size());
    viscous_row.resize(n);
    int m = 0;
    for (int i = 0; i < n; ++i) viscous_row[i] = is_fluid(P.kind[i]) && active[i] ? m++ : -1;
    const bool scaled = two_phase && dynamic_interface_viscosity;
    if (scaled) {
        vscale.resize(n);
        for (int i = 0; i < n; ++i)
            vscale[i] =
                P.kind[i] == Kind::Water ? 1.0 : std::sqrt(P.rho[i] / s.fluid.water_density);
    }
    auto scale = [&](int i) { return scaled ? vscale[i] : 1.0; };
    const std::vector<int>& nb = grid.index();
    const double re2 = re_l * re_l;
    size_rows(viscous_row, m, Av, false);  // at r^n, before number_density()
    bv.resize(m);
    xv.resize(m);
    const double h = dt * lap_coef;
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (int i = 0; i < n; ++i) {
        const int row = viscous_row[i];
        if (row < 0) continue;
        const double nui = P.nu[i] + P.nu_t[i];
        int slot = Av.row_start[row];
        int diag = -1;
        double sum = 0;
        for (int k = grid.begin(i); k < grid.end(i); ++k) {
            const int j = nb[k];
            if (!active[j]) continue;
            const double dx = P.x[j] - P.x[i], dz = P.z[j] - P.z[i];
            const double r2 = dx * dx + dz * dz;
            if (r2 >= re2) continue;
            if (diag < 0 && j > i) diag = slot++;
            const double a = h * nu_pair(i, j, nui) * kernel->weight(std::sqrt(r2), re_l);
            sum += a;
            if (viscous_row[j] >= 0) {
                Av.col[slot] = viscous_row[j];
                Av.val[slot] = scaled && P.kind[j] != P.kind[i] ? -a * vscale[i] / vscale[j] : -a;
                ++slot;
            }
        }
        if (diag < 0) diag = slot++;
        Av.col[diag] = row;
        Av.val[diag] = 1.0 + sum;
    }
    bw.resize(m);
    xw.resize(m);
    for (int i = 0; i < n; ++i) {
        const int row = viscous_row[i];
        if (row < 0) continue;
        bv[row] = xv[row] = P.u[i] * scale(i);
        bw[row] = xw[row] = P.w[i] * scale(i);
    }
    const SolveReport r = viscous_solver->solve(Av, {&bv, &bw}, {&xv, &xw});
    viscous_iterations += r.iterations;
    if (!r.ok) return false;
    for (int i = 0; i < n; ++i) {
        const int row = viscous_row[i];
        if (row < 0) continue;
        u_star[i] = xv[row] / scale(i);
        w_star[i] = xw[row] / scale(i);
    }
    return true;
}

// Step 2: pairs of particles closer than collision_distance * l0 that approach each other
// exchange momentum along their line of centres with restitution e (MPS-Basic's model).
// A wall neighbour counts as a particle at rest with the fluid particle's mass.
void Simulation::Impl::collide(double dt) {
    const long n = static_cast<long>(P.size());
    const double rc = s.mps.collision_distance * l0;
    if (rc <= 0) return;
    const double e = s.mps.restitution;
    const Stencil near = stencil(rc);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        u_star[i] = P.u[i];
        w_star[i] = P.w[i];
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        const double mi = P.rho[i];
        for_each_neighbour(near, i, [&](int j, double dx, double dz, double r2) {
            if (r2 <= 0) return;
            const double r = std::sqrt(r2);
            const double ex = dx / r, ez = dz / r;
            const double approach = (P.u[i] - P.u[j]) * ex + (P.w[i] - P.w[j]) * ez;
            if (approach <= 0) return;
            const double mj = is_fluid(P.kind[j]) ? P.rho[j] : mi;
            const double impulse = (1.0 + e) * mj / (mi + mj) * approach;
            u_star[i] -= impulse * ex;
            w_star[i] -= impulse * ez;
        });
    }
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        P.x[i] += dt * (u_star[i] - P.u[i]);
        P.z[i] += dt * (w_star[i] - P.w[i]);
        P.u[i] = u_star[i];
        P.w[i] = w_star[i];
    }
}

// Step 3: number density at r*, and the surface. Dirichlet (p = 0) rows: dummies, and
// fluid or wall particles with n* < beta n0. The free-surface flag of a water particle
// counts water and wall neighbours only (docs/method.md section 8; in one phase the same set).
void Simulation::Impl::number_density() {
    const long n = static_cast<long>(P.size());
    const double n0 = lat.n0_number_density;
    const double beta = s.mps.surface_threshold;
    const std::vector<int>& nb = grid.index();
    const double re_n2 = re_n * re_n;
    // The pair weights w(r_ij, re_n) at r*, kept for assemble() (the same positions; the
    // Laplacian's radius is usually re_n's), in the neighbour list's slots; -1 beyond re_n.
    w_n.resize(static_cast<size_t>(grid.pair_count()));
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        P.flags[i] &= static_cast<std::uint8_t>(~kFreeSurface);
        if (P.kind[i] == Kind::Dummy || !active[i]) {
            P.n[i] = 0;
            dirichlet[i] = 1;
            continue;
        }
        double ni = 0, n_water = 0, rho_sum = 0, w_fluid = 0;
        double mx = 0, mz = 0, mwx = 0, mwz = 0;  // sum of (r_j - r_i)/r_ij w_ij
        for (int k = grid.begin(static_cast<int>(i)); k < grid.end(static_cast<int>(i)); ++k) {
            const int j = nb[k];
            const double dx = P.x[j] - P.x[i], dz = P.z[j] - P.z[i];
            const double r2 = dx * dx + dz * dz;
            if (r2 >= re_n2) {
                w_n[k] = -1;  // beyond re_n: size_rows() and assemble() skip the slot
                continue;
            }
            const double r = std::sqrt(r2);
            const double wij = kernel->weight(r, re_n);
            w_n[k] = wij;
            ni += wij;
            const double f = r > 0 ? wij / r : 0.0;
            mx += dx * f;
            mz += dz * f;
            if (P.kind[j] != Kind::Air) {
                n_water += wij;
                mwx += dx * f;
                mwz += dz * f;
            }
            if (is_fluid(P.kind[j])) {
                rho_sum += P.rho[j] * wij;
                w_fluid += wij;
            }
        }
        // Two phases: the density seen by the pressure terms is smoothed over the fluid
        // neighbours (Khayyer & Gotoh 2013), the particle itself weighted as n0, so the
        // 1000 : 1.2 jump is spread over the kernel's width.
        if (two_phase && !harmonic && is_fluid(P.kind[i]))
            rho_s[i] = (P.rho[i] * n0 + rho_sum) / (n0 + w_fluid);
        // A wall particle has no phase of its own: with mps.wall_density = "fluid" (the
        // default) it takes the mean density of its fluid neighbours, so that a wall under
        // air is seen as air by its own row and by the air beside it (with "water", the
        // water's density, it carries a pressure of its own, up to 2 kPa in air at 30 Pa;
        // docs/method.md section 8).
        else if (two_phase && !harmonic && wall_fluid_density && P.kind[i] == Kind::Wall)
            rho_s[i] = w_fluid > 0 ? rho_sum / w_fluid : P.rho[i];
        P.n[i] = ni;
        // A low number density marks the surface only where the neighbours also sit to
        // one side: interior particles of a momentarily sparse region keep their row.
        // A particle with under half the lattice's density is surface in any case (a
        // lone particle has no asymmetry to measure).
        auto is_surface = [&](double nd, double ax_, double az_) {
            return nd < beta * n0 && (nd < 0.5 * n0 || std::hypot(ax_, az_) > kAsymmetry * m_flat);
        };
        dirichlet[i] = is_surface(ni, mx, mz);
        const bool surface =
            P.kind[i] == Kind::Water ? is_surface(n_water, mwx, mwz) : dirichlet[i];
        if (surface) P.flags[i] |= kFreeSurface;
    }
}

// Step 3a: mps.surface_pressure = "extrapolated" (docs/method.md section 8). A particle
// stands for the square l0 wide about its centre, so the free surface lies l0 / 2 beyond
// the centres of the surface layer, not on them; p = 0 there, extrapolated linearly back
// to the centre, gives the Dirichlet value (the ghost-fluid idea of placing the boundary
// value where the boundary is: Gibou, Fedkiw, Cheng & Kang 2002)
//   p_i = (l0 / 2) max(0, n_i . grad p_i),   n_i = sum_j r_ij / r_ij w_ij / |...|,
// n_i the unit vector towards i's neighbours (into the water), grad p_i the corrected
// gradient (corrective_matrix(); the standard one is half the slope on a one-sided
// support) of the last step's pressures about p_i. Where M_i is unusable (a lone or
// collinear spray particle) p_i stays 0. Lagging by a step is stable: a value too high
// lowers the slope it is computed from.
void Simulation::Impl::extrapolate_surface_pressure() {
    const long n = static_cast<long>(P.size());
    if (surface_p.size() != static_cast<size_t>(n)) surface_p.assign(n, 0.0);
    if (!extrapolated_surface()) return;
    const double coef = d / lat.n0_gradient;
    const double half = 0.5 * l0;
    const Stencil grad = stencil(re_g);
    auto solid_or_fluid = [&](int j) { return P.kind[j] != Kind::Dummy && active[j] != 0; };
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        surface_p[i] = 0;
        if (P.kind[i] != Kind::Water || !active[i] || !dirichlet[i]) continue;
        std::array<double, 3> m{0, 0, 0};  // M_i and the sum towards the neighbours, one pass
        double nx = 0, nz = 0;
        for_each_neighbour(
            grad, i,
            [&](int, double dx, double dz, double r2) {
                if (r2 <= 0) return;
                add_corrective(grad, dx, dz, r2, m);
                const double r = std::sqrt(r2);
                const double f = grad.kernel.weight(r, grad.re) / r;
                nx += dx * f;
                nz += dz * f;
            },
            solid_or_fluid);
        std::array<double, 2> g = gradient_sums(
            grad, i, P.p[i], [&](int j) { return P.p[j]; }, [](int, double f) { return f; },
            solid_or_fluid);
        if (!apply_corrective(m, coef, kMinCorrectiveDet, g)) continue;
        const double norm = std::hypot(nx, nz);
        if (norm > 0) surface_p[i] = half * std::max(0.0, (nx * g[0] + nz * g[1]) / norm);
    }
}

// Step 3b: surface tension, the third term of the study's correction step, as the
// Young-Laplace jump sigma k of surface/young_laplace.hpp. The pressure equation and the
// correction step's gradient apply it:
//   * a free surface (single phase): the Dirichlet value of a surface water particle is
//     p_i = sigma k_i instead of 0, and on the outermost layer the gradient is taken
//     about i's own pressure (p_hat_i = p_i), so lower pressure inside pulls it in: the
//     study's term with the discrete delta_s n of the gradient operator. (The layers
//     below keep p_hat_i = min: an attraction there clusters particles; docs/study.md.)
//   * the water-air interface: the ghost-fluid shift of Kang, Fedkiw & Liu (2000): in the
//     pressure equation and the gradient a water particle sees an air neighbour's pressure
//     plus the jump, an air particle a water neighbour's minus it (jump_shift()).
// A force of its own on the surface particles does not work here: a particle whose
// pressure is pinned to 0 has nothing to push against.
void Simulation::Impl::surface_tension() {
    const long n = static_cast<long>(P.size());
    if (jump.size() != static_cast<size_t>(n)) jump.assign(n, 0.0);
    if (!tension()) return;  // off: the jump stays 0
    young_laplace.compute(P, active, grid, s.surface_tension.sigma, threads, jump, outer_layer);
}

// Pass 1 of a Laplacian-shaped CSR matrix (the pressure equation, the implicit viscous
// term): row row_of[i] >= 0 of particle i holds the diagonal and each neighbour j with
// row_of[j] >= 0 within re_l. Sizes row_start, col and val for the m rows.
void Simulation::Impl::size_rows(const std::vector<int>& row_of, int m, CsrMatrix& M,
                                 bool at_number_density) const {
    const int n = static_cast<int>(P.size());
    const std::vector<int>& nb = grid.index();
    const double re2 = re_l * re_l;
    // At number_density()'s positions with re_l = re_n, it has marked the slots within
    // re_l (w_n >= 0): the same test without the distances.
    const bool marked = at_number_density && re_l == re_n;
    M.rows = m;
    M.row_start.assign(m + 1, 0);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (int i = 0; i < n; ++i) {
        if (row_of[i] < 0) continue;
        int count = 1;
        for (int k = grid.begin(i); k < grid.end(i); ++k) {
            const int j = nb[k];
            if (row_of[j] < 0) continue;
            if (marked) {
                count += w_n[k] >= 0;
                continue;
            }
            const double dx = P.x[j] - P.x[i], dz = P.z[j] - P.z[i];
            if (dx * dx + dz * dz < re2) ++count;
        }
        M.row_start[row_of[i] + 1] = count;
    }
    for (int r = 0; r < m; ++r) M.row_start[r + 1] += M.row_start[r];
    M.col.resize(M.row_start[m]);
    M.val.resize(M.row_start[m]);
}

// Step 4a: the pressure equation's rows, one per non-Dirichlet fluid or wall particle.
void Simulation::Impl::assemble(double dt) {
    const int n = static_cast<int>(P.size());
    int m = 0;
    for (int i = 0; i < n; ++i) unknown[i] = dirichlet[i] ? -1 : m++;
    const std::vector<int>& nb = grid.index();
    size_rows(unknown, m, A, true);  // pass 1
    b.resize(m);
    xsol.resize(m);
    const double n0 = lat.n0_number_density;
    const double kappa_dt2 = s.mps.compressibility / (dt * dt);
    const bool mixed = s.mps.pressure_source == PressureSource::Mixed;
    // Tanaka & Masunaga (2010)'s mixed source: gamma times the density deviation plus
    // (1 - gamma) times the velocity divergence; else the deviation with a relaxation factor.
    const double gamma = s.mps.density_weight;
    const double relax_dt2 = (mixed ? gamma : s.mps.relaxation) / (dt * dt);
    const double div_coef = d / lat.n0_gradient;
    const double re_g2 = re_g * re_g;
    const bool tension_on = tension();
    const bool extrapolated = extrapolated_surface();
    const bool same_radius = re_l == re_n;  // then number_density() has w(r_ij, re_l)
    // mps.laplacian = "higher-order" (Khayyer & Gotoh 2010, Appl. Ocean Res. 32:124): the
    // Laplacian is the divergence of the kernel-weighted gradient, whose pair weight is the
    // kernel's own Laplacian, lap w = w'' + (d - 1) w'/r (re/r^3 for KF1 in 2-D):
    //   <lap p>_i = c sum_j (p_j - p_i) lap w(r_ij),   c = 2d / sum_lattice r^2 lap w,
    // c making it exact for a quadratic field on the initial lattice, as lambda does for
    // the standard form (Khayyer & Gotoh write c = 1/n0, 0.62 of this at re = 3.1 l0).
    const bool higher_order = hl_coef > 0;
    // Slots number_density() marked beyond re_n = re_l hold no pair of either sum here.
    const bool skip_marked = same_radius && re_g <= re_l;
    // Pass 2: coefficients. Neighbour lists are sorted by index and unknown ids grow with
    // the index, so each row comes out sorted; the diagonal is slotted in its place.
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (int i = 0; i < n; ++i) {
        const int row = unknown[i];
        if (row < 0) continue;
        int slot = A.row_start[row];
        int diag = -1;
        double sum = 0, known = 0;  // known: sum a_ij p_j of Dirichlet neighbours, and jumps
        double div = 0;             // the mixed source: sum (u_j - u_i).r_ij / r^2 w(r, re_g)
        for (int k = grid.begin(i); k < grid.end(i); ++k) {
            const int j = nb[k];
            if (P.kind[j] == Kind::Dummy || !active[j]) continue;
            if (skip_marked && w_n[k] < 0) continue;  // beyond re_l (>= re_g): nothing to add
            const double dx = P.x[j] - P.x[i], dz = P.z[j] - P.z[i];
            const double r2 = dx * dx + dz * dz;
            if (mixed && r2 < re_g2 && r2 > 0)
                div += ((P.u[j] - P.u[i]) * dx + (P.w[j] - P.w[i]) * dz) / r2 *
                       kernel->weight(std::sqrt(r2), re_g);
            if (r2 >= re_l * re_l) continue;  // the same test as pass 1
            if (diag < 0 && j > i) diag = slot++;
            double cij;  // the Laplacian's weight of the pair
            if (higher_order)
                cij = hl_coef * kernel->laplacian2d(std::sqrt(r2), re_l);
            else
                cij = lap_coef * (same_radius ? w_n[k] : kernel->weight(std::sqrt(r2), re_l));
            const double aij = over_rho_pair(i, j, cij);
            sum += aij;
            if (unknown[j] >= 0) {
                A.col[slot] = unknown[j];
                A.val[slot] = -aij;
                ++slot;
            } else if (tension_on || extrapolated) {
                known += aij * dirichlet_value(j);
            }
            if (tension_on) known += aij * jump_shift(i, j);
        }
        if (diag < 0) diag = slot++;
        A.col[diag] = row;
        A.val[diag] = sum + kappa_dt2;
        b[row] = relax_dt2 * (P.n[i] - n0) / n0 + known;
        if (mixed) b[row] -= (1 - gamma) * div_coef * div / dt;
        xsol[row] = P.p[i];  // warm start
    }
}

// Step 4b: solve, scatter, clamp.
void Simulation::Impl::solve_pressure() {
    last_solve = solver->solve(A, b, xsol);
    const long n = static_cast<long>(P.size());
    const bool clamp = s.mps.clamp_negative_pressure;
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        const int row = unknown[i];
        if (row < 0) {  // Dirichlet: 0, or the Young-Laplace jump with surface tension
            P.p[i] = dirichlet_value(i);
            continue;
        }
        double p = xsol[row];
        if (clamp && p < 0) p = 0;
        P.p[i] = p;
    }
}

// Step 5: the pressure gradient with p_hat_i = min(p_i, p_j) over the gradient's support,
// density-weighted, and the position correction. With mps.gradient = "corrected" an
// interior row's sums are multiplied by the inverse of its corrective matrix
// M_i = sum_j w_ij r_ij (x) r_ij / r_ij^2 instead of d / n0 (Randles & Libersky 1996;
// in MPS Khayyer & Gotoh 2011, J. Comput. Phys. 230:3093): exact for a linear pressure
// field on any particle arrangement. Where M_i is near singular (det(M_i) (d/n0)^2 below
// kMinCorrectiveDet, a lattice's is 1) and on Dirichlet rows the standard factor stays,
// but for surface water with mps.surface_pressure = "extrapolated": its value is the
// surface's, extrapolated l0 / 2 in, and only the corrected gradient of it carries the
// surface particle's weight (the standard one, a one-sided sum, gives half the slope).
// With mps.interface_force = "reaction" (two phases) a water particle's term from an air
// neighbour j is not its own but minus the air's, scaled by the masses:
//   a_i += (rho_j / rho_i) A_j f_ji (r_i - r_j),  f_ji = (p_i - p_hat_j) w_ij / r_ij^2
//                                                         x the pair's 1 / rho (as j sees i),
// A_j the air particle's d / n0 or inverse corrective matrix, so m_i a_i = -m_j a_j for
// each water-air pair (docs/method.md section 8). The air keeps its own terms.
void Simulation::Impl::correct(double dt) {
    const long n = static_cast<long>(P.size());
    const double coef = d / lat.n0_gradient;
    const Stencil grad = stencil(re_g);
    auto solid_or_fluid = [&](int j) { return P.kind[j] != Kind::Dummy && active[j] != 0; };
    const bool tension_on = tension();
    const bool extrapolated = extrapolated_surface();
    const bool corrected = s.mps.gradient == GradientModel::Corrected;
    if (interface_reaction) {
        phat.resize(n);
        op.resize(3 * n);
    }
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        ax[i] = az[i] = 0;
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        // p_hat_i: the least pressure around i; on the outermost layer of a free surface
        // under tension, i's own jump sigma k_i (see surface_tension()). Under tension a
        // neighbour's pressure is seen across the water-air jump.
        auto seen = [&](int j) { return tension_on ? P.p[j] + jump_shift(i, j) : P.p[j]; };
        // The corrective matrix M_i, where it is used, is gathered in the same pass.
        const bool use_m =
            corrected && (!dirichlet[i] || (extrapolated && P.kind[i] == Kind::Water));
        const bool own_ref = tension_on && dirichlet[i] && outer_layer[i];
        double pmin = P.p[i];
        std::array<double, 3> m{0, 0, 0};
        if (!own_ref || use_m)
            for_each_neighbour(
                grad, i,
                [&](int j, double dx, double dz, double r2) {
                    if (!own_ref) pmin = std::min(pmin, seen(j));
                    if (use_m) add_corrective(grad, dx, dz, r2, m);
                },
                solid_or_fluid);
        std::array<double, 2> g = gradient_sums(
            grad, i, pmin, seen, [&](int j, double f) { return over_rho_gradient(i, j, f); },
            solid_or_fluid);
        if (use_m)
            apply_corrective(m, coef, kMinCorrectiveDet, g);
        else
            g = {coef * g[0], coef * g[1]};
        ax[i] = -g[0];
        az[i] = -g[1];
        if (interface_reaction) {
            phat[i] = pmin;
            std::array<double, 2> cx{1, 0}, cz{0, 1};  // the operator's columns
            if (use_m) {
                apply_corrective(m, coef, kMinCorrectiveDet, cx);
                apply_corrective(m, coef, kMinCorrectiveDet, cz);
            } else {
                cx = {coef, 0};
                cz = {0, coef};
            }
            op[3 * i] = cx[0];
            op[3 * i + 1] = cx[1];
            op[3 * i + 2] = cz[1];
        }
    }
    if (interface_reaction) interface_reaction_terms(grad);
    double amax2 = 0;
#pragma omp parallel for schedule(dynamic, 256) reduction(max : amax2) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        P.u[i] += dt * ax[i];
        P.w[i] += dt * az[i];
        P.x[i] += dt * dt * ax[i];
        P.z[i] += dt * dt * az[i];
        const double du = P.u[i] - u_start[i], dw = P.w[i] - w_start[i];
        amax2 = std::max(amax2, du * du + dw * dw);
    }
    accel_max = std::sqrt(amax2) / dt;  // the step's whole change: gravity, viscosity, pressure
}

// mps.interface_force = "reaction" (the header of correct()): for each water particle i,
// its gradient terms from air neighbours taken out of a_i again (with i's own p_hat and
// operator A_i, as correct() applied them) and the reactions to the air's terms put in.
void Simulation::Impl::interface_reaction_terms(const Stencil& grad) {
    const long n = static_cast<long>(P.size());
    const bool tension_on = tension();
    auto seen = [&](int i, int j) { return tension_on ? P.p[j] + jump_shift(i, j) : P.p[j]; };
    auto air = [&](int j) { return P.kind[j] == Kind::Air && active[j] != 0; };
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (P.kind[i] != Kind::Water || !active[i]) continue;
        const int wi = static_cast<int>(i);
        double own_x = 0, own_z = 0, rx = 0, rz = 0;
        for_each_neighbour(
            grad, wi,
            [&](int j, double dx, double dz, double r2) {
                if (r2 <= 0) return;
                const double wr = grad.kernel.weight(std::sqrt(r2), grad.re) / r2;
                // i's own term from j, as correct() summed it
                const double f_own = over_rho_gradient(wi, j, (seen(wi, j) - phat[i]) * wr);
                own_x += f_own * dx;
                own_z += f_own * dz;
                // the reaction to j's term from i: (rho_j / rho_i) A_j f_ji (r_i - r_j)
                const double f =
                    (P.rho[j] / P.rho[i]) * over_rho_gradient(j, wi, (seen(j, wi) - phat[j]) * wr);
                const double* a = &op[3 * j];
                rx -= f * (a[0] * dx + a[1] * dz);
                rz -= f * (a[1] * dx + a[2] * dz);
            },
            air);
        const double* a = &op[3 * i];
        ax[i] += a[0] * own_x + a[1] * own_z + rx;
        az[i] += a[1] * own_x + a[2] * own_z + rz;
    }
}

// The walls' planes (x = 0 and x = tank_length below the walls' top, z = 0) bound the
// particle centres: a fluid particle that crossed one is put back on it and its normal
// velocity reflected with the restitution coefficient. Where the wall particles near the
// surface carry p = 0 nothing else stops a fast splash from entering the wall.
void Simulation::Impl::keep_inside_walls() {
    const long n = static_cast<long>(P.size());
    const double xmax = s.geometry.tank_length, ztop = s.geometry.tank_height;
    const double e = s.mps.restitution;
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        if (P.z[i] < 0 && P.x[i] > 0 && P.x[i] < xmax) {
            P.z[i] = 0;
            if (P.w[i] < 0) P.w[i] = -e * P.w[i];
        }
        if (P.z[i] < ztop) {
            if (P.x[i] < 0 && P.x[i] > -0.5 * l0) {
                P.x[i] = 0;
                if (P.u[i] < 0) P.u[i] = -e * P.u[i];
            } else if (P.x[i] > xmax && P.x[i] < xmax + 0.5 * l0) {
                P.x[i] = xmax;
                if (P.u[i] > 0) P.u[i] = -e * P.u[i];
            }
        }
    }
}

void Simulation::Impl::mark_unstable(double t_before, const std::string& why) {
    if (!stab.stable) return;
    stab.stable = false;
    stab.stable_until = t_before;
    stab.reason = why;
    if (s.stability.stop_when_unstable) done = true;
}

// Step 6: the instability criteria of docs/method.md section 9, and escaped particles.
void Simulation::Impl::check_stability(double t_before) {
    const long n = static_cast<long>(P.size());
    long nonfinite = -1;
    double umax = 0;
    const double xlo = -0.5 * l0, xhi = s.geometry.tank_length + 0.5 * l0;
    const double zlo = -0.5 * l0;
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        if (!std::isfinite(P.x[i]) || !std::isfinite(P.z[i]) || !std::isfinite(P.u[i]) ||
            !std::isfinite(P.w[i]) || !std::isfinite(P.p[i])) {
            if (nonfinite < 0) nonfinite = i;
            continue;
        }
        umax = std::max(umax, std::hypot(P.u[i], P.w[i]));
        if (P.x[i] < xlo || P.x[i] > xhi || P.z[i] < zlo || P.z[i] > escape_ceiling) {
            active[i] = 0;
            P.flags[i] |= kEscaped;
            P.flags[i] &= static_cast<std::uint8_t>(~kFreeSurface);
            P.u[i] = P.w[i] = P.p[i] = 0;
            grid_stale = true;
        }
    }
    // A fixed step is also judged by the speeds it produced (a run can blow up from rest
    // within its first step).
    if (s.time.dt && dt_last > 0) {
        const double c = umax * dt_last / l0;
        if (c > max_c) max_c = c;
        if (c > s.time.courant && !violation_counted) ++violations;
    }
    if (nonfinite >= 0) {
        mark_unstable(t_before, "non-finite position, velocity or pressure (particle " +
                                    std::to_string(id[nonfinite]) + ")");
        return;
    }
    if (!last_solve.ok && !(last_solve.residual < 1e3 * s.solver.tolerance)) {
        mark_unstable(t_before, "pressure solve failed: " + last_solve.message);
        return;
    }
    long escaped = 0;
    for (long i = 0; i < n; ++i) escaped += (P.kind[i] == Kind::Water && !active[i]);
    if (water_count > 0 &&
        escaped > s.stability.max_escaped_fraction * static_cast<double>(water_count)) {
        mark_unstable(t_before, fmt2("%.3g%% of the water particles left the tank (limit %.3g%%)",
                                     100.0 * escaped / water_count,
                                     100.0 * s.stability.max_escaped_fraction));
        return;
    }
    const double e = mechanical_energy();
    if (energy0 > 0 && e > (1.0 + s.stability.max_energy_growth) * energy0) {
        mark_unstable(t_before,
                      fmt2("mechanical energy grew %.3g%% above its initial value "
                           "(limit %.3g%%)",
                           100.0 * (e / energy0 - 1.0), 100.0 * s.stability.max_energy_growth));
        return;
    }
    if (stab.stable) stab.stable_until = t;
}

}  // namespace mps
