// engine/simulation.cpp: the semi-implicit MPS step (docs/method.md sections 4, 6-10).
//
// One step, as in Koshizuka & Oka (1996) with the stabilisers of MPS-Basic; step()
// below is this list, each stage timed into the Profile:
//   0. eddy viscosity nu_t of the closure (turbulence/eddy_viscosity.hpp)
//   1. explicit prediction:  u* = u^n + dt [ lap((nu + nu_t) u) + g ],  r* = r^n + dt u*
//      (the viscous term in sub-steps where a fixed dt breaks nu dt / l0^2 <= 0.1)
//   2. collisions closer than collision_distance * l0 (restitution e)
//   3. number density n* at r*; free surface where n* < beta n0 and the neighbours sit
//      to one side (Dirichlet p = 0); two phases: density smoothed across the interface;
//      surface tension: the Young-Laplace jump sigma k (surface/young_laplace.hpp);
//      mps.surface_pressure = "extrapolated": the Dirichlet value of surface water is
//      the pressure extrapolated to the surface l0/2 beyond its centre
//   4. pressure Poisson equation, density-weighted (Khayyer & Gotoh 2013 form):
//        sum_j a w_ij 2/(rho_i+rho_j) (p_i - p_j) + (kappa/dt^2) p_i
//            = relax/dt^2 (n*_i - n0)/n0,          a = 2d / (lambda n0)
//      (mps.laplacian = "higher-order": a w_ij becomes c lap w(r_ij), Khayyer & Gotoh 2010)
//      under surface tension the Dirichlet value is the jump, and across a water-air
//      pair p_j is seen shifted by it
//   5. correction with the repulsive gradient of Koshizuka, Nobe & Oka (1998):
//        u^{n+1} = u* - dt (d/n0) sum_j 2/(rho_i+rho_j) (p_j - p_hat_i) r_ij/|r_ij|^2 w_ij
//        r^{n+1} = r* + dt (u^{n+1} - u*),  then the walls' planes bound the centres
//      (surface tension's term of the study is in this gradient: see surface_tension())
//   6. checks: non-finite state, failed solve, escaped water, energy growth (with the
//      surface energy sigma L under tension).
#include "engine/simulation.hpp"

#include <omp.h>

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "engine/simulation_impl.hpp"

namespace mps {
using detail::StageTimer;

// ---------------------------------------------------------------------------------------

int auto_threads(long particles, int cap) {
    return static_cast<int>(
        std::clamp<long>(particles / kAutoParticlesPerThread, 1, std::max(1, cap)));
}

bool Simulation::Impl::init(std::vector<FieldError>* errors) {
    kernel = find_kernel(s.mps.kernel);
    if (!kernel) {
        if (errors) errors->push_back({"kernel", "unknown kernel '" + s.mps.kernel + "'"});
        return false;
    }
    // A positive threads is honoured at every size (up to max_threads, the server's share
    // of the cores, when set). threads = 0 (automatic): auto_threads(), up to every core
    // the process may use (or max_threads).
    const int cap = max_threads > 0 ? max_threads : std::max(1, omp_get_num_procs());
    threads = s.threads > 0 ? (max_threads > 0 ? std::min(s.threads, max_threads) : s.threads)
                            : auto_threads(static_cast<long>(P.size()), cap);
    d = s.dimension;
    l0 = s.particle_spacing;
    re_n = s.mps.radius_number_density * l0;
    re_g = s.mps.radius_gradient * l0;
    re_l = s.mps.radius_laplacian * l0;
    const LatticeSums sn = lattice_sums(*kernel, re_n, l0, d);
    const LatticeSums sg = lattice_sums(*kernel, re_g, l0, d);
    const LatticeSums sl = lattice_sums(*kernel, re_l, l0, d);
    lat.n0_number_density = sn.n0;
    lat.n0_gradient = sg.n0;
    lat.n0_laplacian = sl.n0;
    lat.lambda = sl.lambda;
    lap_coef = 2.0 * d / (sl.lambda * sl.n0);
    if (s.mps.laplacian == LaplacianModel::HigherOrder && kernel->laplacian && sl.r2_laplacian > 0)
        hl_coef = 2.0 * d / sl.r2_laplacian;
    {
        const int m = static_cast<int>(std::ceil(s.mps.radius_number_density)) + 1;
        double mz = 0;
        for (int a = -m; a <= m; ++a)
            for (int c = -m; c <= 0; ++c) {
                if (a == 0 && c == 0) continue;
                const double r = l0 * std::sqrt(double(a * a + c * c));
                if (r < re_n) mz += c * l0 / r * kernel->weight(r, re_n);
            }
        m_flat = std::abs(mz);
    }
    young_laplace.init(*kernel, l0, re_n, re_g, sn.n0);
    // Verlet skin: the list holds pairs within re_max + skin and is rebuilt once any
    // particle has moved skin / 2 since the last build.
    skin = 0.6 * l0;
    search_radius = std::max({re_n, re_g, re_l}) + skin;
    // A second list at re_g + skin for the loops of the gradient's support and below:
    // (2.7 / 3.7)^2, about half the pairs, at the usual radii.
    near_cover = re_g + skin < search_radius ? re_g : 0;

    const size_t n = P.size();
    id.resize(n);
    for (size_t i = 0; i < n; ++i) id[i] = static_cast<int>(i);
    active.assign(n, 1);
    u_star.assign(n, 0);
    w_star.assign(n, 0);
    u_start.assign(n, 0);
    w_start.assign(n, 0);
    ax.assign(n, 0);
    az.assign(n, 0);
    u_tmp.assign(n, 0);
    w_tmp.assign(n, 0);
    dirichlet.assign(n, 0);
    unknown.assign(n, -1);
    for (size_t i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i])) {
            P.u[i] = P.w[i] = 0;
        }
        P.nu_t[i] = 0;
    }
    water_count = static_cast<long>(P.count(Kind::Water));
    two_phase = P.count(Kind::Air) > 0;
    rho_s = P.rho;
    harmonic = s.mps.interface == InterfaceModel::Harmonic;
    wall_fluid_density = s.mps.wall_density == WallDensity::Fluid;
    dynamic_interface_viscosity = s.fluid.interface_viscosity == InterfaceViscosity::Dynamic;
    interface_reaction = two_phase && s.mps.interface_force == InterfaceForce::Reaction;
    escape_ceiling = 3.0 * s.geometry.tank_height + 10 * l0;
    solver = make_pressure_solver(s.solver, threads);
    // time.viscous_scheme = auto: implicit under an eddy viscosity, whose explicit limit
    // would need up to 30 sub-steps; laminar water's explicit term costs less than a solve
    // (measured: docs/performance.md).
    implicit_viscous =
        s.time.viscous_scheme == ViscousScheme::Implicit ||
        (s.time.viscous_scheme == ViscousScheme::Auto && has_eddy_viscosity(s.turbulence.model));
    if (implicit_viscous)
        viscous_solver =
            std::make_unique<JacobiCg2>(kViscousTolerance, kViscousMaxIterations, threads);
    // The initial state's number density and free surface, for the t = 0 statistics, and
    // the surface's length for its energy.
    refresh_neighbours();
    number_density();
    surface_tension();
    energy0 = mechanical_energy();
    return true;
}

double Simulation::Impl::mechanical_energy() const {
    const double vol = std::pow(l0, d);
    const double g = s.fluid.gravity;
    double e = 0;
    const long n = static_cast<long>(P.size());
#pragma omp parallel for reduction(+ : e) schedule(static) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        const double m = P.rho[i] * vol;
        e += 0.5 * m * (P.u[i] * P.u[i] + P.w[i] * P.w[i]) + m * g * P.z[i];
    }
    // Under tension the surface's energy sigma L too (L: l0 per outermost particle, per
    // unit depth in 2D): a square drop turning round turns it into kinetic energy.
    if (tension() && d == 2)
        e += s.surface_tension.sigma * l0 *
             static_cast<double>(std::count(outer_layer.begin(), outer_layer.end(), 1));
    return e;
}

double Simulation::Impl::choose_time_step() {
    double umax = 0, numax = 0;
    const long n = static_cast<long>(P.size());
#pragma omp parallel for reduction(max : umax, numax) schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        umax = std::max(umax, std::hypot(P.u[i], P.w[i]));
        if (s.turbulence.model != TurbulenceModel::None && !implicit_viscous)
            numax = std::max(numax, P.nu[i] + P.nu_t[i]);
    }
    const double remaining = s.time.end - t;
    double dt;
    // The acceleration limit dt <= c sqrt(l0 / |a|max) (Monaghan 1992's force condition),
    // |a| the largest over the last step: off (infinite) while c = 0 or nothing accelerated.
    const double c_a = s.time.acceleration_number;
    const double dt_accel = c_a > 0 && accel_max > 0 ? c_a * std::sqrt(l0 / accel_max) : INFINITY;
    if (s.time.dt) {
        dt = *s.time.dt;
        const double c = umax * dt / l0;
        max_c = std::max(max_c, c);
        violation_counted =
            c > s.time.courant || numax * dt / (l0 * l0) > s.time.viscous_number || dt > dt_accel;
        if (violation_counted) ++violations;
    } else {
        // Without a cap the first step (fluid at rest) would be unbounded: the cap is the
        // Courant step at the free-fall speed of the column's height, sqrt(2 g H).
        const double u_ref = std::sqrt(2.0 * s.fluid.gravity * s.geometry.column_height);
        dt = s.time.dt_max ? *s.time.dt_max : s.time.courant * l0 / std::max(u_ref, 1e-3);
        if (umax > 0) dt = std::min(dt, s.time.courant * l0 / umax);
        // The viscous limit nu dt / l0^2 <= viscous_number is met by sub-stepping the
        // viscous term (predict()), not by shrinking the pressure step: an eddy viscosity
        // would otherwise cut dt tenfold, and the density source, which scales as 1/dt^2,
        // stiffens with it until the run blows up (docs/study.md). Only beyond
        // kMaxViscousSubsteps sub-steps does dt itself shrink.
        if (numax > 0)
            dt = std::min(dt, kMaxViscousSubsteps * s.time.viscous_number * l0 * l0 / numax);
        dt = std::min(dt, dt_accel);
        // Capillary waves (Brackbill et al. 1992): dt < sqrt(rho_min l0^3 / (2 pi sigma)).
        if (s.surface_tension.sigma > 0)
            dt = std::min(dt, std::sqrt(s.fluid.water_density * l0 * l0 * l0 /
                                        (2 * M_PI * s.surface_tension.sigma)));
        max_c = std::max(max_c, umax * dt / l0);
    }
    // Never step past time.end, and never end on a sliver of a step: the pressure source
    // scales as 1/dt^2, so a tiny last step would spike the pressure. The steps left are
    // evened out instead (within 10 % of the chosen step).
    if (remaining < 10.0 * dt) {
        const double parts = std::ceil(remaining / dt - 1e-9);
        dt = remaining / std::max(1.0, parts);
    }
    return dt;
}

void Simulation::Impl::refresh_neighbours() {
    const size_t n = P.size();
    bool rebuild = grid_stale;
    if (!rebuild) {
        double maxd2 = 0;
        const long nl = static_cast<long>(n);
#pragma omp parallel for reduction(max : maxd2) schedule(dynamic, 256) num_threads(threads)
        for (long i = 0; i < nl; ++i) {
            if (!is_fluid(P.kind[i]) || !active[i]) continue;
            const double dx = P.x[i] - x_built[i], dz = P.z[i] - z_built[i];
            maxd2 = std::max(maxd2, dx * dx + dz * dz);
        }
        rebuild = !(maxd2 < 0.25 * skin * skin);  // also rebuilds on NaN
    }
    if (!rebuild) return;
    // A particle flung far out in this step (it is declared escaped by the checks at the
    // step's end) must not stretch the grid over an enormous box meanwhile.
    const double lo = -8 * l0, xhi = s.geometry.tank_length + 8 * l0;
    in_grid.resize(n);
    for (size_t i = 0; i < n; ++i)
        in_grid[i] =
            active[i] && P.x[i] >= lo && P.x[i] <= xhi && P.z[i] >= lo && P.z[i] <= escape_ceiling;
    grid.build(P.x, P.z, in_grid, search_radius, threads, near_cover > 0 ? near_cover + skin : 0);
    x_built = P.x;
    z_built = P.z;
    grid_stale = false;
}

// Particles re-sorted in memory by cell (Settings::reorder_steps), so that the neighbours
// a stage reads stay close in memory as the flow mixes them (docs/performance.md). Every
// array that carries a particle's state from one step to the next moves with it; the
// scratch arrays are rewritten before they are read. The physics is the same; sums over
// neighbours then run in another order, so the last bits of a result differ from a run
// that keeps the built order.
void Simulation::Impl::reorder_by_cell() {
    const size_t n = P.size();
    // Cells of side l0 over the box the grid covers (row-major, x fastest): the lattice's
    // own row-by-row order while the particles sit on it; the particles outside the box
    // last. A counting sort, stable. Cells grow where a large, mostly empty tank would
    // need far more of them than particles (as the neighbour grid's do).
    const double lo = -8 * l0, xhi = s.geometry.tank_length + 8 * l0;
    double h = l0;
    long nx = 0, nz = 0;
    do {
        nx = static_cast<long>((xhi - lo) / h) + 1;
        nz = static_cast<long>((escape_ceiling - lo) / h) + 1;
        h *= 2;
    } while (static_cast<double>(nx) * static_cast<double>(nz) > 16.0 * n + 4096.0);
    h /= 2;
    const long outside = nx * nz;  // one bin after the cells for everything else
    gather_i.assign(n, 0);
    cell_count.assign(outside + 2, 0);
    for (size_t i = 0; i < n; ++i) {
        const double cx = (P.x[i] - lo) / h, cz = (P.z[i] - lo) / h;
        const bool inside = active[i] && cx >= 0 && cx < nx && cz >= 0 && cz < nz;
        const long c = inside ? static_cast<long>(cz) * nx + static_cast<long>(cx) : outside;
        gather_i[i] = static_cast<int>(c);
        ++cell_count[c + 1];
    }
    // Sorted already, near enough: few particles out of cell order (a descent of the key
    // from one particle to the next); the particles on the lattice have none.
    long descents = 0;
    for (size_t i = 1; i < n; ++i) descents += gather_i[i] < gather_i[i - 1];
    if (descents < kReorderDescents * static_cast<double>(n)) return;
    for (long c = 0; c <= outside; ++c) cell_count[c + 1] += cell_count[c];
    perm.resize(n);
    for (size_t i = 0; i < n; ++i) perm[cell_count[gather_i[i]]++] = static_cast<int>(i);
    bool identity = true;
    for (size_t k = 0; k < n && identity; ++k) identity = perm[k] == static_cast<int>(k);
    if (identity) return;
    // v[k] = v[perm[k]] through a buffer that is swapped in (no allocation once grown).
    auto gather = [&](auto& v, auto& buffer) {
        if (v.size() != n) return;  // an array a disabled feature never sized
        buffer.resize(n);
        for (size_t k = 0; k < n; ++k) buffer[k] = v[perm[k]];
        v.swap(buffer);
    };
    for (std::vector<double>* v :
         {&P.x, &P.z, &P.u, &P.w, &P.p, &P.n, &P.nu_t, &P.rho, &P.nu, &rho_s, &jump})
        gather(*v, gather_d);
    for (std::vector<std::uint8_t>* v : {&P.flags, &active, &dirichlet, &outer_layer})
        gather(*v, gather_b);
    gather(id, gather_i);
    gather(P.kind, gather_k);
    reordered = true;
    grid_stale = true;
    refresh_neighbours();
}

// The particles in the order the run was built in (what particles() returns).
const Particles& Simulation::Impl::built_order() const {
    if (!reordered) return P;
    if (view_step == steps) return view;
    const size_t n = P.size();
    auto scatter = [&](const auto& from, auto& to) {
        to.resize(n);
        for (size_t i = 0; i < n; ++i) to[id[i]] = from[i];
    };
    scatter(P.x, view.x);
    scatter(P.z, view.z);
    scatter(P.u, view.u);
    scatter(P.w, view.w);
    scatter(P.p, view.p);
    scatter(P.n, view.n);
    scatter(P.nu_t, view.nu_t);
    scatter(P.rho, view.rho);
    scatter(P.nu, view.nu);
    scatter(P.kind, view.kind);
    scatter(P.flags, view.flags);
    view_step = steps;
    return view;
}

bool Simulation::Impl::step() {
    if (done) return false;
    const double t_before = t;
    const double dt = choose_time_step();
    if (!(dt > 0)) {
        done = true;
        return false;
    }
    {
        StageTimer timer(prof.neighbours);
        refresh_neighbours();
        if (s.reorder_steps > 0 && steps % s.reorder_steps == 0) reorder_by_cell();
    }
    {
        StageTimer timer(prof.viscosity);
        eddy_viscosity();
        predict(dt);
    }
    {
        StageTimer timer(prof.neighbours);
        refresh_neighbours();
    }
    {
        StageTimer timer(prof.collision);
        collide(dt);
    }
    {
        StageTimer timer(prof.number_density);
        number_density();
        surface_tension();
        extrapolate_surface_pressure();
    }
    {
        StageTimer timer(prof.assemble);
        assemble(dt);
    }
    {
        StageTimer timer(prof.solve);
        solve_pressure();
    }
    {
        StageTimer timer(prof.correct);
        correct(dt);
    }
    {
        StageTimer timer(prof.stabilisers);
        anti_clustering(dt);
        shift(dt);
    }
    {
        StageTimer timer(prof.correct);
        keep_inside_walls();
    }
    t += dt;
    dt_last = dt;
    ++steps;  // (dt_last is read by the checks)
    {
        StageTimer timer(prof.checks);
        check_stability(t_before);
    }
    if (t >= s.time.end * (1 - 1e-12)) done = true;
    return !done;
}

// ---------------------------------------------------------------------------------------

Simulation::Simulation(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Simulation::~Simulation() = default;

std::unique_ptr<Simulation> Simulation::create(const Settings& s, const Limits& limits,
                                               std::vector<FieldError>* errors) {
    std::vector<FieldError> e = validate(s, limits);
    if (!e.empty()) {
        if (errors) *errors = std::move(e);
        return nullptr;
    }
    return create_from(s, build_scenario(s), errors, limits.max_threads);
}

std::unique_ptr<Simulation> Simulation::create_from(const Settings& s, Particles particles,
                                                    std::vector<FieldError>* errors,
                                                    int max_threads) {
    auto impl = std::make_unique<Impl>();
    impl->s = s;
    impl->max_threads = max_threads;
    impl->P = std::move(particles);
    if (!impl->init(errors)) return nullptr;
    return std::unique_ptr<Simulation>(new Simulation(std::move(impl)));
}

EngineState Simulation::save_state() const {
    const Impl& m = *impl_;
    EngineState e;
    e.particles = m.P;
    e.id = m.id;
    e.active = m.active;
    e.dirichlet = m.dirichlet;
    e.outer_layer = m.outer_layer;
    e.rho_s = m.rho_s;
    e.jump = m.jump;
    e.t = m.t;
    e.dt_last = m.dt_last;
    e.energy0 = m.energy0;
    e.accel_max = m.accel_max;
    e.max_courant = m.max_c;
    e.steps = m.steps;
    e.violations = m.violations;
    e.viscous_iterations = m.viscous_iterations;
    e.violation_counted = m.violation_counted;
    e.done = m.done;
    e.reordered = m.reordered;
    e.max_substeps = m.max_substeps;
    e.threads = m.threads;
    e.stability = m.stab;
    e.profile = m.prof;
    e.solve_ok = m.last_solve.ok;
    e.solve_iterations = m.last_solve.iterations;
    e.solve_residual = m.last_solve.residual;
    e.solve_message = m.last_solve.message;
    return e;
}

std::unique_ptr<Simulation> Simulation::restore(const Settings& s, const Limits& limits,
                                                EngineState e, std::vector<FieldError>* errors) {
    std::vector<FieldError> bad = validate(s, limits);
    const size_t n = e.particles.size();
    auto fail = [&](const std::string& why) {
        bad.push_back({"checkpoint", why});
        if (errors) *errors = std::move(bad);
        return nullptr;
    };
    if (!bad.empty()) {
        if (errors) *errors = std::move(bad);
        return nullptr;
    }
    // The particles the settings build, kind by kind, in the built order.
    const Particles built = build_scenario(s);
    bool sizes = built.size() == n && e.id.size() == n && e.active.size() == n &&
                 e.dirichlet.size() == n && e.rho_s.size() == n && e.jump.size() == n &&
                 (e.outer_layer.empty() || e.outer_layer.size() == n);
    for (const auto* v : {&e.particles.z, &e.particles.u, &e.particles.w, &e.particles.p,
                          &e.particles.n, &e.particles.nu_t, &e.particles.rho, &e.particles.nu})
        sizes = sizes && v->size() == n;
    sizes = sizes && e.particles.kind.size() == n && e.particles.flags.size() == n;
    if (!sizes)
        return fail("holds " + std::to_string(n) + " particles where these parameters build " +
                    std::to_string(built.size()));
    std::vector<std::uint8_t> seen(n, 0);
    for (size_t k = 0; k < n; ++k) {
        const int i = e.id[k];
        if (i < 0 || static_cast<size_t>(i) >= n || seen[i] || e.particles.kind[k] != built.kind[i])
            return fail("does not match the particles these parameters build");
        seen[i] = 1;
    }
    if (!(e.t >= 0) || e.steps < 0) return fail("has a negative time or step count");
    auto impl = std::make_unique<Impl>();
    impl->s = s;
    impl->s.threads = std::max(1, e.threads);  // the run's count (the sums' order), capped
    impl->max_threads = limits.max_threads;
    impl->P = e.particles;  // init() derives the constants; the state then replaces its own
    if (!impl->init(errors)) return nullptr;
    impl->s.threads = s.threads;
    Impl& m = *impl;
    m.P = std::move(e.particles);
    m.id = std::move(e.id);
    m.active = std::move(e.active);
    m.dirichlet = std::move(e.dirichlet);
    m.outer_layer = std::move(e.outer_layer);
    m.rho_s = std::move(e.rho_s);
    m.jump = std::move(e.jump);
    m.t = e.t;
    m.dt_last = e.dt_last;
    m.energy0 = e.energy0;
    m.accel_max = e.accel_max;
    m.max_c = e.max_courant;
    m.steps = e.steps;
    m.violations = e.violations;
    m.viscous_iterations = e.viscous_iterations;
    m.violation_counted = e.violation_counted;
    m.done = e.done;
    m.reordered = e.reordered;
    m.max_substeps = e.max_substeps;
    m.stab = e.stability;
    m.prof = e.profile;
    m.last_solve.ok = e.solve_ok;
    m.last_solve.iterations = e.solve_iterations;
    m.last_solve.residual = e.solve_residual;
    m.last_solve.message = e.solve_message;
    m.grid_stale = true;  // the lists hold the same pairs whenever they are built
    m.view_step = -1;
    return std::unique_ptr<Simulation>(new Simulation(std::move(impl)));
}

bool Simulation::step() {
    return impl_->step();
}
bool Simulation::finished() const {
    return impl_->done;
}
double Simulation::time() const {
    return impl_->t;
}
int Simulation::threads() const {
    return impl_->threads;
}
long Simulation::step_count() const {
    return impl_->steps;
}
double Simulation::last_dt() const {
    return impl_->dt_last;
}
long Simulation::limit_violations() const {
    return impl_->violations;
}
double Simulation::max_courant() const {
    return impl_->max_c;
}
int Simulation::max_viscous_substeps() const {
    return impl_->max_substeps;
}
long Simulation::viscous_iterations() const {
    return impl_->viscous_iterations;
}
const Particles& Simulation::particles() const {
    return impl_->built_order();
}
const Stability& Simulation::stability() const {
    return impl_->stab;
}
const Profile& Simulation::profile() const {
    return impl_->prof;
}
const Settings& Simulation::settings() const {
    return impl_->s;
}
const LatticeConstants& Simulation::lattice() const {
    return impl_->lat;
}

namespace {

// Pressure at each output.pressure_probes point (docs/method.md section 10): the Shepard
// average sum w p / sum w over the fluid and wall particles (not the dummy layers, which
// carry no pressure) within the gradient's radius re_g of the point, with the smooth
// weight w = (1 - r^2/re_g^2)^2, which is finite where a particle sits on the point. 0 where
// no particle is that close (the point is in the void).
std::vector<double> probe_pressures(const std::vector<Point2>& probes, const Particles& P,
                                    const std::vector<std::uint8_t>& active, double re) {
    std::vector<double> sum_wp(probes.size(), 0.0), sum_w(probes.size(), 0.0);
    const double re2 = re * re;
    for (size_t i = 0; i < P.size(); ++i) {
        if (!active[i] || P.kind[i] == Kind::Dummy) continue;
        for (size_t k = 0; k < probes.size(); ++k) {
            const double dx = P.x[i] - probes[k].x, dz = P.z[i] - probes[k].z;
            const double q = (dx * dx + dz * dz) / re2;
            if (q >= 1) continue;
            const double w = (1 - q) * (1 - q);
            sum_wp[k] += w * P.p[i];
            sum_w[k] += w;
        }
    }
    std::vector<double> p(probes.size(), 0.0);
    for (size_t k = 0; k < probes.size(); ++k)
        if (sum_w[k] > 0) p[k] = sum_wp[k] / sum_w[k];
    return p;
}

}  // namespace

// The statistics of docs/method.md section 10 at the current state.
StatsRow Simulation::measure() const {
    const Impl& m = *impl_;
    const Particles& P = m.P;
    StatsRow r;
    r.t = m.t;
    r.step = m.steps;
    r.dt = m.dt_last;
    r.solver_iterations = m.last_solve.iterations;
    r.solver_residual = m.last_solve.residual;
    const double l0 = m.l0;
    const double vol = std::pow(l0, m.d);
    const double g = m.s.fluid.gravity;
    r.front_x = 0;
    r.column_height = 0;
    const std::vector<double>& gx = m.s.output.gauges;
    r.gauges.assign(gx.size(), 0.0);
    for (size_t i = 0; i < P.size(); ++i) {
        const bool water = P.kind[i] == Kind::Water;
        if (!m.active[i]) {
            r.escaped += water;
            continue;
        }
        if (!is_fluid(P.kind[i])) continue;
        const double mass = P.rho[i] * vol;
        const double v2 = P.u[i] * P.u[i] + P.w[i] * P.w[i];
        r.kinetic_energy += 0.5 * mass * v2;
        r.potential_energy += mass * g * P.z[i];
        r.max_speed = std::max(r.max_speed, std::sqrt(v2));
        r.max_pressure = std::max(r.max_pressure, P.p[i]);
        if (!water) continue;
        if (P.flags[i] & kFreeSurface) ++r.free_surface_count;
        if (P.z[i] < 2 * l0) r.front_x = std::max(r.front_x, P.x[i]);
        if (P.x[i] < 2 * l0) r.column_height = std::max(r.column_height, P.z[i]);
        // Surface elevation at a gauge: the top of the highest water particle whose
        // centre lies within l0 of the gauge's x (0 where there is no water).
        for (size_t k = 0; k < gx.size(); ++k)
            if (std::abs(P.x[i] - gx[k]) < l0)
                r.gauges[k] = std::max(r.gauges[k], P.z[i] + 0.5 * l0);
    }
    r.probes = probe_pressures(m.s.output.pressure_probes, P, m.active, m.re_g);
    return r;
}

}  // namespace mps
