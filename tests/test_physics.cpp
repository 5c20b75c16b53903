// tests/test_physics.cpp: the study's physics (docs/method.md sections 6 and 8) against
// analytic values: strain rate and eddy viscosity of a linear shear flow, the mixing
// length's profile, the inviscid case, two phases against one, a drop's Young-Laplace
// pressure, and a study.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "engine/simulation.hpp"
#include "engine/turbulence/eddy_viscosity.hpp"
#include "jobs/runner.hpp"
#include "jobs/validation_data.hpp"
#include "tests/temp_dir.hpp"

using namespace mps;
namespace fs = std::filesystem;

namespace {

constexpr double kL0 = 0.01;
constexpr int kNx = 30, kNz = 20;  // water lattice, floor at z = 0

// A block of water on the lattice (x, z) = ((i + 0.5) l0, (j + 0.5) l0), no walls, at rest
// or in the shear u = s z, with gravity off so that only the closure acts.
Particles shear_block(double s) {
    Particles p;
    for (int j = 0; j < kNz; ++j)
        for (int i = 0; i < kNx; ++i) {
            p.add(Kind::Water, (i + 0.5) * kL0, (j + 0.5) * kL0, 1000.0, 1e-6);
            p.u.back() = s * (j + 0.5) * kL0;
        }
    return p;
}

Settings block_settings(TurbulenceModel model) {
    Settings s;
    s.particle_spacing = kL0;
    s.geometry = {kNx * kL0, kNz * kL0, kNx * kL0, 2 * kNz * kL0};
    s.fluid.gravity = 0;
    s.turbulence.model = model;
    s.time.end = 1e-4;
    s.time.dt = 1e-4;  // one short step: the closure is evaluated on the initial field
    s.output.gauges = {};
    s.threads = 1;
    return s;
}

// Interior: the gradient's whole support (2.1 l0) lies inside the block.
bool interior(const Particles& p, size_t i) {
    const double m = 3 * kL0;
    return p.x[i] > m && p.x[i] < kNx * kL0 - m && p.z[i] > m && p.z[i] < kNz * kL0 - m;
}

// The free block with u = 0.1 m/s profile(z / H), gravity off, nu + nu_t = nu, run with
// a fixed dt to kDecayEnd: the kinetic energy left (a fraction of the start) and the most
// viscous sub-steps a step took.
constexpr double kDecayEnd = 0.04;  // s
struct Decay {
    double energy_left = 0;
    int substeps = 0;
    long viscous_iterations = 0;  // of the implicit solves, the whole run
};
template <class Profile>
Decay shear_decay(double nu, double dt, ViscousScheme scheme, Profile profile) {
    Settings s = block_settings(TurbulenceModel::Constant);
    s.turbulence.eddy_viscosity = nu - 1e-6;  // plus the particles' molecular 1e-6
    s.time.end = kDecayEnd;
    s.time.dt = dt;
    s.time.viscous_scheme = scheme;
    Particles p = shear_block(0.0);
    const double depth = kNz * kL0;
    for (size_t i = 0; i < p.size(); ++i) p.u[i] = 0.1 * profile(p.z[i] / depth);
    std::vector<FieldError> errors;
    auto sim = Simulation::create_from(s, std::move(p), &errors);
    REQUIRE(sim);
    const double e0 = sim->measure().kinetic_energy;
    while (sim->step()) {}
    REQUIRE(sim->stability().stable);
    return {sim->measure().kinetic_energy / e0, sim->max_viscous_substeps(),
            sim->viscous_iterations()};
}

std::unique_ptr<Simulation> one_step(const Settings& s, Particles p) {
    std::vector<FieldError> errors;
    auto sim = Simulation::create_from(s, std::move(p), &errors);
    REQUIRE(sim);
    sim->step();
    return sim;
}

}  // namespace

TEST_CASE("strain rate J of a linear shear u = s z equals s on interior particles",
          "[turbulence]") {
    const double shear = 3.0;  // 1/s
    Settings s = block_settings(TurbulenceModel::Smagorinsky);
    auto sim = one_step(s, shear_block(shear));
    const Particles& p = sim->particles();
    const double length = s.turbulence.smagorinsky_cs * kL0;
    int checked = 0;
    for (size_t i = 0; i < p.size(); ++i) {
        if (!interior(p, i)) continue;
        // nu_t = (Cs l0)^2 J, so J = nu_t / (Cs l0)^2.
        CHECK(p.nu_t[i] / (length * length) == Approx(shear).epsilon(1e-9));
        ++checked;
    }
    CHECK(checked > 100);
    // The formula itself: pure shear and pure strain.
    CHECK(strain_rate({0, 2.0, 0, 0}) == Approx(2.0));
    CHECK(strain_rate({1.0, 0, 0, -1.0}) == Approx(2.0));  // sqrt(2 + 2)
}

TEST_CASE("the mixing length follows kappa z sqrt(1 - z/H) and vanishes outside (0, H)",
          "[turbulence]") {
    const double kappa = 0.41, depth = 0.3;
    CHECK(mixing_length(0.1, depth, kappa) == Approx(kappa * 0.1 * std::sqrt(1 - 0.1 / depth)));
    CHECK(mixing_length(0.0, depth, kappa) == 0.0);
    CHECK(mixing_length(depth, depth, kappa) == 0.0);
    CHECK(mixing_length(0.4, depth, kappa) == 0.0);
    CHECK(mixing_length(-0.01, depth, kappa) == 0.0);
    // Its maximum is at z = 2H/3 (d/dz [z^2 (1 - z/H)] = 0).
    const double zmax = 2 * depth / 3;
    CHECK(mixing_length(zmax, depth, kappa) > mixing_length(zmax - 1e-3, depth, kappa));
    CHECK(mixing_length(zmax, depth, kappa) > mixing_length(zmax + 1e-3, depth, kappa));
}

TEST_CASE("mixing-length eddy viscosity of a shear flow is kappa^2 z^2 (1 - z/H) s",
          "[turbulence]") {
    const double shear = 2.0;
    Settings s = block_settings(TurbulenceModel::MixingLength);
    auto sim = one_step(s, shear_block(shear));
    const Particles& p = sim->particles();
    const double depth = kNz * kL0;  // the top of the highest particle
    int checked = 0;
    for (size_t i = 0; i < p.size(); ++i) {
        if (!interior(p, i)) continue;
        const double lm = mixing_length(p.z[i], depth, s.turbulence.kappa);
        CHECK(p.nu_t[i] == Approx(lm * lm * shear).epsilon(1e-6));
        ++checked;
    }
    CHECK(checked > 100);
}

TEST_CASE("eddy viscosity is zero in fluid at rest, constant where asked", "[turbulence]") {
    for (TurbulenceModel m : {TurbulenceModel::MixingLength, TurbulenceModel::Smagorinsky,
                              TurbulenceModel::Laminar, TurbulenceModel::None}) {
        auto sim = one_step(block_settings(m), shear_block(0.0));
        for (double v : sim->particles().nu_t) CHECK(v == 0.0);
    }
    Settings s = block_settings(TurbulenceModel::Constant);
    s.turbulence.eddy_viscosity = 2.5e-4;
    Particles p = shear_block(0.0);
    p.add(Kind::Air, 0.5 * kL0, (kNz + 2.5) * kL0, 1.2, 1.5e-5);
    auto sim = one_step(s, std::move(p));
    const Particles& q = sim->particles();
    for (size_t i = 0; i < q.size(); ++i)
        CHECK(q.nu_t[i] == (q.kind[i] == Kind::Water ? 2.5e-4 : 0.0));
}

// The statistics of a short coarse dam break, every row.
static std::vector<StatsRow> dam_break_rows(Settings s) {
    std::vector<FieldError> errors;
    auto sim = Simulation::create(s, Limits{}, &errors);
    REQUIRE(sim);
    std::vector<StatsRow> rows{sim->measure()};
    while (sim->step()) rows.push_back(sim->measure());
    rows.push_back(sim->measure());
    return rows;
}

TEST_CASE(
    "a fixed dt five times over the viscous limit is sub-stepped and decays as a "
    "step within it does",
    "[turbulence]") {
    // u = U sin(pi z / H) in the block, gravity off, nu + nu_t = 0.05 m^2/s: the viscous
    // limit nu dt / l0^2 <= 0.1 allows dt = 2e-4 s. A 1e-3 s step is split into 5 viscous
    // sub-steps (explicit diffusion at 5x its limit would blow up); its kinetic energy
    // after 0.04 s (0.82 of the start) must match the 2e-4 s run's.
    const double nu = 0.05, limit = 0.1 * kL0 * kL0 / nu;
    // Explicit: auto would be implicit under this eddy viscosity.
    auto sine = [](double zeta) { return std::sin(M_PI * zeta); };
    const Decay big_run = shear_decay(nu, 5 * limit, ViscousScheme::Explicit, sine);
    const Decay small_run = shear_decay(nu, limit, ViscousScheme::Explicit, sine);
    const int sub_big = big_run.substeps, sub_small = small_run.substeps;
    const double big = big_run.energy_left, small = small_run.energy_left;
    INFO("kinetic energy left: " << big << " (5x the limit) vs " << small << " (the limit)");
    CHECK(sub_big == 5);
    CHECK(sub_small == 1);
    CHECK(small < 0.9);  // the viscosity acted (0.82 measured)
    CHECK(big == Approx(small).epsilon(0.05));
}

TEST_CASE(
    "implicit viscosity: a shear wave decays as the analytic solution at 1x, 5x and 25x the "
    "explicit limit, with no sub-steps",
    "[turbulence]") {
    // u = U cos(pi z / H) in the free block (no walls: its top and bottom are free,
    // du/dz = 0 there), gravity off, nu = 0.05 m^2/s. The mode decays as
    // exp(-nu (pi/H)^2 t): kinetic energy exp(-2 nu (pi/H)^2 t), 0.373 at t = 0.04 s.
    // Measured: explicit at the limit 0.384; implicit 0.385 / 0.387 / 0.395 at 1x / 5x / 25x
    // (the discrete Laplacian, lattice and free edges included: 3 to 6 % above the
    // analytic value). An unstable explicit step at 5x would blow up instead.
    const double nu = 0.05, limit = 0.1 * kL0 * kL0 / nu, depth = kNz * kL0;
    const double k2 = (M_PI / depth) * (M_PI / depth), t_end = kDecayEnd;
    auto cosine = [](double zeta) { return std::cos(M_PI * zeta); };
    const double exact = std::exp(-2 * nu * k2 * t_end);
    // The solves' iterations a step (reported as viscous_iterations_per_step) grow with
    // the step, as the system's conditioning does (1 + nu dt 2d / (lambda n0) times the
    // lattice's spread of weights).
    double per_step_before = 0;
    for (double factor : {1.0, 5.0, 25.0}) {
        const Decay r = shear_decay(nu, factor * limit, ViscousScheme::Implicit, cosine);
        const double implicit = r.energy_left;
        const double steps = std::ceil(t_end / (factor * limit) - 1e-9);
        const double per_step = r.viscous_iterations / steps;
        INFO(factor << "x the limit: kinetic energy left " << implicit << ", analytic " << exact
                    << "; viscous iterations a step " << per_step);
        CHECK(r.substeps == 1);
        CHECK(implicit == Approx(exact).epsilon(0.08));
        CHECK(per_step > per_step_before);
        per_step_before = per_step;
    }
    const Decay ex = shear_decay(nu, limit, ViscousScheme::Explicit, cosine);
    INFO("explicit at the limit: " << ex.energy_left << ", analytic " << exact);
    CHECK(ex.energy_left == Approx(exact).epsilon(0.05));
    CHECK(ex.viscous_iterations == 0);  // no implicit solve
}

static Settings coarse_dam_break(TurbulenceModel m) {
    Settings s;
    s.particle_spacing = 0.0146;  // L/10
    s.turbulence.model = m;
    s.time.end = 0.3;
    s.threads = 1;
    return s;
}

TEST_CASE("inviscid runs have no viscous contribution at all", "[turbulence]") {
    // With turbulence.model = none the molecular viscosity must not matter: a huge one
    // gives bit-identical statistics. With laminar it must matter.
    Settings a = coarse_dam_break(TurbulenceModel::None);
    Settings b = a;
    b.fluid.water_viscosity = 0.05;
    const auto ra = dam_break_rows(a), rb = dam_break_rows(b);
    REQUIRE(ra.size() == rb.size());
    for (size_t k = 0; k < ra.size(); ++k) {
        CHECK(ra[k].front_x == rb[k].front_x);
        CHECK(ra[k].kinetic_energy == rb[k].kinetic_energy);
    }
    Settings c = b;
    c.turbulence.model = TurbulenceModel::Laminar;
    const auto rc = dam_break_rows(c);
    CHECK(rc.back().kinetic_energy < 0.9 * ra.back().kinetic_energy);  // viscous damping
}

TEST_CASE("a two-phase dam break keeps the single-phase front over the first 0.3 s",
          "[two-phase]") {
    Settings one = coarse_dam_break(TurbulenceModel::Laminar);
    one.particle_spacing = 0.0073;  // L/20: the interface treatment needs a few layers
    Settings two = one;
    two.phases = PhaseSet::WaterAir;
    const auto r1 = dam_break_rows(one), r2 = dam_break_rows(two);
    REQUIRE(r2.back().t == Approx(0.3));
    // Compare at the single-phase rows' times, interpolating the two-phase front.
    double worst = 0;
    size_t k = 1;
    for (const StatsRow& a : r1) {
        if (a.t <= 0.02) continue;  // the first instants: both fronts still at the column
        while (k + 1 < r2.size() && r2[k].t < a.t) ++k;
        const StatsRow &p0 = r2[k - 1], &p1 = r2[k];
        const double f = p1.t > p0.t ? (a.t - p0.t) / (p1.t - p0.t) : 0;
        const double x2 = p0.front_x + f * (p1.front_x - p0.front_x);
        worst = std::max(worst, std::abs(x2 - a.front_x) / a.front_x);
    }
    INFO("largest relative difference of the fronts: " << worst);
    CHECK(worst < 0.05);
    // Air of density 1.2 holds the water back only a little: the front must not lead.
    CHECK(r2.back().front_x <= r1.back().front_x * 1.01);
}

namespace {

struct DropResult {
    double jump = 0;                          // mean interior pressure over the second half (Pa)
    double sigma_over_r = 0;                  // Young-Laplace, R of a disc of the patch's area
    double square_start = 0, square_end = 0;  // squareness(): sqrt(2) square, 1 disc
    bool stable = false;
};

// The centroid of all the particles (the drops below are water only).
std::pair<double, double> centroid(const Particles& q) {
    double cx = 0, cz = 0;
    for (size_t i = 0; i < q.size(); ++i) {
        cx += q.x[i];
        cz += q.z[i];
    }
    return {cx / q.size(), cz / q.size()};
}

// The reach of the water along the diagonals over its reach along the axes: the largest
// distance from the centroid of a particle within 10 degrees of each of the eight
// directions. sqrt(2) for the lattice square, 1 for a disc.
double squareness(const Particles& q) {
    const auto [cx, cz] = centroid(q);
    double reach[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    for (size_t i = 0; i < q.size(); ++i) {
        const double dx = q.x[i] - cx, dz = q.z[i] - cz;
        const double sector = std::atan2(dz, dx) / (M_PI / 4);  // -4 .. 4
        const double k = std::round(sector);
        if (std::abs(sector - k) > 10.0 / 45.0) continue;
        const int d = (static_cast<int>(k) + 8) % 8;
        reach[d] = std::max(reach[d], std::hypot(dx, dz));
    }
    return (reach[1] + reach[3] + reach[5] + reach[7]) /
           (reach[0] + reach[2] + reach[4] + reach[6]);
}

// A square m x m patch of water (l0 = 0.5 mm) without gravity or walls, sigma (N/m),
// nu = 1e-4 m^2/s (Ohnesorge number about 0.16 at m = 20: damped within 0.1 s).
DropResult square_drop(int m, double end, double sigma = 0.0728) {
    Settings s;
    const double l0 = 0.0005, c = 0.05;
    s.particle_spacing = l0;
    s.geometry.tank_length = s.geometry.tank_height = 0.1;  // the box that bounds escape
    s.geometry.column_width = s.geometry.column_height = 0.05;
    s.fluid.gravity = 0;
    s.fluid.water_viscosity = 1e-4;
    s.surface_tension.sigma = sigma;
    s.time.end = end;
    s.output.gauges = {};
    s.threads = 1;
    Particles p;
    for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j)
            p.add(Kind::Water, c + (i - 0.5 * (m - 1)) * l0, c + (j - 0.5 * (m - 1)) * l0, 1000.0,
                  s.fluid.water_viscosity);
    std::vector<FieldError> errors;
    auto sim = Simulation::create_from(s, std::move(p), &errors);
    REQUIRE(sim);
    DropResult out;
    const double radius = m * l0 / std::sqrt(M_PI);
    out.sigma_over_r = sigma / radius;
    out.square_start = squareness(sim->particles());
    double sum = 0;
    int samples = 0;
    while (sim->step()) {
        if (sim->time() < 0.5 * end) continue;
        // Mean pressure of the water within R/2 of its centroid.
        sum += jobs::drop_pressure(sim->particles(), l0).interior_pressure;
        ++samples;
    }
    out.jump = sum / samples;
    out.square_end = squareness(sim->particles());
    out.stable = sim->stability().stable;
    return out;
}

}  // namespace

TEST_CASE("a square patch under surface tension becomes a circle with p = sigma/R inside",
          "[surface-tension]") {
    // Young-Laplace in 2D: p_inside - p_outside = sigma / R. Measured here (docs/study.md):
    // -1.8 % (14 x 14), -4.4 % (20 x 20), +1.9 % (30 x 30); the tolerance is 8 %.
    for (int m : {14, 20, 30}) {
        const DropResult r = square_drop(m, 0.3);
        INFO(m << " x " << m << ": interior " << r.jump << " Pa, sigma/R " << r.sigma_over_r
               << " Pa; diagonal / axis reach " << r.square_start << " -> " << r.square_end);
        REQUIRE(r.stable);
        CHECK(r.jump == Approx(r.sigma_over_r).epsilon(0.08));
        CHECK(r.square_start > 1.3);  // the square
        CHECK(r.square_end < 1.1);    // a circle, to within one particle of the reach
    }
}

TEST_CASE("without surface tension the patch keeps its square and no pressure",
          "[surface-tension]") {
    // The control: the rounding and the pressure above come from sigma alone.
    const DropResult r = square_drop(20, 0.1, 0.0);
    REQUIRE(r.stable);
    CHECK(r.jump == Approx(0.0).margin(0.05));
    CHECK(r.square_end > 1.3);
}

TEST_CASE("a strained drop oscillates at Rayleigh's capillary frequency", "[surface-tension]") {
    // Mode n = 2 of a 2D drop: omega^2 = n (n^2 - 1) sigma / (rho R^3) (Rayleigh 1879;
    // Lamb, Hydrodynamics, section 275), damped by 2 n (n - 1) nu / R^2. A disc of water
    // (R = 11 l0, l0 = 0.5 mm, no gravity) starts with the strain u = a x, w = -a z; the
    // shape's anisotropy (Ixx - Izz) / (Ixx + Izz) then swings about its mean, and the
    // period from its mean crossings is compared. Measured -5 %; the tolerance is 10 %.
    Settings s;
    const double l0 = 0.0005, c = 0.05, sigma = 0.0728, nu = 1e-4, a = 2.0;
    s.particle_spacing = l0;
    s.geometry.tank_length = s.geometry.tank_height = 0.1;
    s.geometry.column_width = s.geometry.column_height = 0.05;
    s.fluid.gravity = 0;
    s.fluid.water_viscosity = nu;
    s.surface_tension.sigma = sigma;
    s.time.end = 0.5;
    s.output.gauges = {};
    s.threads = 1;
    Particles p;
    const double disc = 20 * l0 / std::sqrt(M_PI);
    for (int i = -20; i < 20; ++i)
        for (int j = -20; j < 20; ++j) {
            const double x = (i + 0.5) * l0, z = (j + 0.5) * l0;
            if (std::hypot(x, z) > disc) continue;
            p.add(Kind::Water, c + x, c + z, 1000.0, nu);
            p.u.back() = a * x;
            p.w.back() = -a * z;
        }
    const double radius = std::sqrt(p.size() * l0 * l0 / M_PI);
    std::vector<FieldError> errors;
    auto sim = Simulation::create_from(s, std::move(p), &errors);
    REQUIRE(sim);
    std::vector<double> t, shape;
    double next = 0;
    while (sim->step()) {
        if (sim->time() < next) continue;
        next += 0.0025;
        const Particles& q = sim->particles();
        const auto [cx, cz] = centroid(q);
        double ixx = 0, izz = 0;
        for (size_t i = 0; i < q.size(); ++i) {
            ixx += (q.x[i] - cx) * (q.x[i] - cx);
            izz += (q.z[i] - cz) * (q.z[i] - cz);
        }
        t.push_back(sim->time());
        shape.push_back((ixx - izz) / (ixx + izz));
    }
    REQUIRE(sim->stability().stable);
    double mean = 0;
    for (double v : shape) mean += v;
    mean /= shape.size();
    std::vector<double> crossings;
    for (size_t k = 1; k < shape.size(); ++k)
        if ((shape[k - 1] - mean) * (shape[k] - mean) < 0) {
            const double f = (mean - shape[k - 1]) / (shape[k] - shape[k - 1]);
            crossings.push_back(t[k - 1] + f * (t[k] - t[k - 1]));
        }
    REQUIRE(crossings.size() >= 5);  // two periods and more
    const double period = 2 * (crossings.back() - crossings.front()) / (crossings.size() - 1);
    const double omega2 = 6 * sigma / (1000.0 * std::pow(radius, 3));
    const double damping = 4 * nu / (radius * radius);
    const double expected = 2 * M_PI / std::sqrt(omega2 - damping * damping);
    INFO("period " << period << " s against " << expected << " s, " << crossings.size()
                   << " crossings");
    CHECK(period == Approx(expected).epsilon(0.10));
}

TEST_CASE("mps-run study runs every combination and writes one row each", "[study]") {
    const mps::test::ScratchDir scratch("mps_study_test_");
    const fs::path dir = scratch.path / "study";
    const std::string cmd = std::string(MPS_BIN_DIR) +
                            "/mps-run study --base dam-break --set particle_spacing=0.0146 "
                            "--set time.end=0.1 --set output.frame_interval=0 "
                            "--vary kernel=KF1,KF6 --vary turbulence.model=none,mixing-length "
                            "--out " +
                            dir.string() + " > /dev/null";
    REQUIRE(std::system(cmd.c_str()) == 0);
    std::ifstream in(dir / "study.csv");
    std::string header, line;
    std::getline(in, header);
    CHECK(header.rfind("kernel,turbulence.model,stable,stable_until,instability_reason,"
                       "mean_free_surface_count,front_error",
                       0) == 0);
    std::vector<std::string> rows;
    while (std::getline(in, line))
        if (!line.empty()) rows.push_back(line);
    REQUIRE(rows.size() == 4);
    CHECK(rows[0].rfind("KF1,none,", 0) == 0);
    CHECK(rows[1].rfind("KF1,mixing-length,", 0) == 0);
    CHECK(rows[2].rfind("KF6,none,", 0) == 0);
    CHECK(rows[3].rfind("KF6,mixing-length,", 0) == 0);
    for (const std::string& r : rows) {
        CHECK(r.find(",true,0.1,") != std::string::npos);  // stable to the end
    }
    int folders = 0;
    for (const auto& e : fs::directory_iterator(dir))
        folders += e.is_directory() && fs::exists(e.path() / "result.json");
    CHECK(folders == 4);
}

TEST_CASE(
    "across a water-air interface the viscous forces are equal and opposite: the two layers' "
    "momentum is conserved",
    "[turbulence][two-phase]") {
    // A free block (no walls, gravity off): water below at u = 0.1 m/s under an eddy
    // viscosity, air at rest above. One step: what the water loses in x-momentum
    // (sum rho u, per unit volume of a particle) the air gains, with the dynamic
    // viscosities' harmonic mean (fluid.interface_viscosity = "dynamic"), explicit or
    // implicit. The kinematic mean (before session 19) applies the same nu_ij to both
    // sides, so the air gains rho_air / rho_water of what the water loses. Measured:
    // 1.00000 / 1.00008 (explicit / implicit), kinematic 0.00120.
    for (auto iv : {InterfaceViscosity::Dynamic, InterfaceViscosity::Kinematic})
        for (auto scheme : {ViscousScheme::Explicit, ViscousScheme::Implicit}) {
            Settings s = block_settings(TurbulenceModel::Constant);
            s.phases = PhaseSet::WaterAir;
            s.fluid.interface_viscosity = iv;
            s.time.viscous_scheme = scheme;
            s.turbulence.eddy_viscosity = 1e-4;
            Particles p;
            for (int j = 0; j < kNz; ++j)
                for (int i = 0; i < kNx; ++i) {
                    const bool water = j < kNz / 2;
                    p.add(water ? Kind::Water : Kind::Air, (i + 0.5) * kL0, (j + 0.5) * kL0,
                          water ? 1000.0 : 1.2, water ? 1e-6 : 1.5e-5);
                    p.u.back() = water ? 0.1 : 0.0;
                }
            auto momentum = [](const Particles& q, Kind k) {
                double m = 0;
                for (size_t i = 0; i < q.size(); ++i)
                    if (q.kind[i] == k) m += q.rho[i] * q.u[i];
                return m;
            };
            const double water0 = momentum(p, Kind::Water), air0 = momentum(p, Kind::Air);
            auto sim = one_step(s, std::move(p));
            const double lost = water0 - momentum(sim->particles(), Kind::Water);
            const double gained = momentum(sim->particles(), Kind::Air) - air0;
            const bool dynamic = iv == InterfaceViscosity::Dynamic;
            INFO((dynamic ? "dynamic" : "kinematic")
                 << (scheme == ViscousScheme::Explicit ? ", explicit" : ", implicit")
                 << ": the water lost " << lost << ", the air gained " << gained);
            REQUIRE(gained > 0);
            CHECK(gained / lost == Approx(dynamic ? 1.0 : 1.2 / 1000.0).epsilon(1e-3));
        }
}

TEST_CASE(
    "the interface reaction: the water takes the reaction to each air neighbour's pressure "
    "force, so the pair's momentum is conserved",
    "[two-phase]") {
    // One water particle and three air particles around it, 1.3-1.7 l0 away and more than
    // the gradient's 2.1 l0 from each other, so that every pressure pair in the correction
    // is a water-air pair; no walls, gravity off, no viscous term, no shifting. No row is
    // a free surface (threshold 0) and the pressure may go negative, so the solve loads
    // every particle. One step: with mps.interface_force = "reaction" the water's change
    // of momentum (rho u, rho w) is minus the air's, to round-off; with the water's own
    // gradient term ("gradient") it is not. Measured: with the reaction the water's change
    // (-0.4245, -0.0433) and the air's (+0.4245, +0.0433) sum to 0.0; with the gradient the
    // water's is (-220.5, +2.87), 520 times the air's.
    for (auto force : {InterfaceForce::Reaction, InterfaceForce::Gradient}) {
        Settings s = block_settings(TurbulenceModel::None);
        s.phases = PhaseSet::WaterAir;
        s.mps.interface_force = force;
        s.mps.surface_threshold = 0;
        s.mps.clamp_negative_pressure = false;
        s.mps.shifting = Shifting::None;
        Particles p;
        const double cx = 0.15, cz = 0.1;  // inside the block's geometry
        p.add(Kind::Water, cx, cz, 1000.0, 1e-6);
        for (auto [ax, az] : {std::pair{1.3, 0.0}, {-0.8, 1.4}, {-0.5, -1.6}})
            p.add(Kind::Air, cx + ax * kL0, cz + az * kL0, 1.2, 1.5e-5);
        p.u[0] = 0.05;
        p.w[0] = 0.1;
        auto momentum = [](const Particles& q) {
            std::array<double, 4> m{0, 0, 0, 0};  // water x, z; air x, z
            for (size_t i = 0; i < q.size(); ++i) {
                const int k = q.kind[i] == Kind::Water ? 0 : 2;
                m[k] += q.rho[i] * q.u[i];
                m[k + 1] += q.rho[i] * q.w[i];
            }
            return m;
        };
        const auto before = momentum(p);
        auto sim = one_step(s, std::move(p));
        const auto after = momentum(sim->particles());
        const double water_x = after[0] - before[0], water_z = after[1] - before[1];
        const double air_x = after[2] - before[2], air_z = after[3] - before[3];
        const double water = std::hypot(water_x, water_z);
        const double left = std::hypot(water_x + air_x, water_z + air_z);
        const bool reaction = force == InterfaceForce::Reaction;
        INFO((reaction ? "reaction" : "gradient")
             << ": the water's change " << water_x << ", " << water_z << ", the air's " << air_x
             << ", " << air_z);
        REQUIRE(std::hypot(air_x, air_z) > 0);
        if (reaction)
            CHECK(left < 1e-9 * water);
        else
            CHECK(left > 0.5 * water);
    }
}
