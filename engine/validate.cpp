// engine/validate.cpp: Simulation::validate (engine layer): every range and consistency
// error of a Settings, each naming its JSON key (docs/parameters.md gives the ranges),
// in time independent of the values (the particle and step counts are arithmetic).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "engine/kernels/kernels.hpp"
#include "engine/simulation.hpp"

namespace mps {
namespace {

std::string fmt(const char* f, double a) {
    char buf[160];
    std::snprintf(buf, sizeof buf, f, a);
    return buf;
}
std::string fmt2(const char* f, double a, double b) {
    char buf[200];
    std::snprintf(buf, sizeof buf, f, a, b);
    return buf;
}

}  // namespace

std::vector<FieldError> Simulation::validate(const Settings& s, const Limits& limits) {
    std::vector<FieldError> e;
    auto bad = [&](const std::string& field, const std::string& msg) { e.push_back({field, msg}); };
    auto positive = [&](const char* field, double v) {
        if (!(v > 0) || !std::isfinite(v)) bad(field, fmt("must be a positive number, got %g", v));
    };
    auto in_range = [&](const char* field, double v, double lo, double hi, bool lo_open = false) {
        const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
        if (!ok) {
            char buf[200];
            std::snprintf(buf, sizeof buf, "must be in %s%g, %g], got %g", lo_open ? "(" : "[", lo,
                          hi, v);
            bad(field, buf);
        }
    };
    const GeometrySettings& g = s.geometry;
    positive("geometry.column_width", g.column_width);
    positive("geometry.column_height", g.column_height);
    positive("geometry.tank_length", g.tank_length);
    positive("geometry.tank_height", g.tank_height);
    if (s.scenario != Scenario::Hydrostatic && g.column_width > g.tank_length)
        bad("geometry.column_width",
            fmt2("the column (%g m) must fit in the tank (tank_length %g m)", g.column_width,
                 g.tank_length));
    if (g.column_height > g.tank_height)
        bad("geometry.column_height",
            fmt2("the column (%g m) must fit under the tank's top (tank_height %g m)",
                 g.column_height, g.tank_height));
    const double l0 = s.particle_spacing;
    positive("particle_spacing", l0);
    const double smallest = std::min(g.column_width, g.column_height);
    if (l0 > 0 && smallest > 0 && l0 > smallest / 4)
        bad("particle_spacing",
            fmt2("must be at most a quarter of the column's smaller side (%g m), got %g m",
                 smallest / 4, l0));
    if (s.dimension != 2) bad("dimension", "only 2 (the vertical x-z plane) is implemented");
    if (s.threads < 0 || s.threads > 256) bad("threads", "must be in [0, 256] (0: every core)");

    if (!find_kernel(s.mps.kernel))
        bad("kernel", "unknown kernel '" + s.mps.kernel + "'; one of " + kernel_ids());
    in_range("mps.radius_number_density", s.mps.radius_number_density, 1.0, 4.0, true);
    in_range("mps.radius_gradient", s.mps.radius_gradient, 1.0, 4.0, true);
    in_range("mps.radius_laplacian", s.mps.radius_laplacian, 1.0, 4.0, true);
    in_range("mps.surface_threshold", s.mps.surface_threshold, 0.0, 1.0, true);
    in_range("mps.relaxation", s.mps.relaxation, 0.0, 1.0, true);
    in_range("mps.compressibility", s.mps.compressibility, 0.0, 1e-3);
    in_range("mps.collision_distance", s.mps.collision_distance, 0.0, 0.99);
    in_range("mps.restitution", s.mps.restitution, 0.0, 1.0);
    in_range("mps.density_weight", s.mps.density_weight, 0.0, 1.0);
    in_range("mps.stabilization_distance", s.mps.stabilization_distance, 0.0, 0.99, true);
    in_range("mps.shifting_coefficient", s.mps.shifting_coefficient, 0.0, 10.0);
    if (s.mps.surface_pressure == SurfacePressure::Extrapolated &&
        s.mps.gradient != GradientModel::Corrected)
        bad("mps.surface_pressure",
            "\"extrapolated\" needs mps.gradient = \"corrected\" (the surface particles' "
            "weight is carried only by the corrected gradient of the extrapolated value)");

    if (s.mps.laplacian == LaplacianModel::HigherOrder) {
        const Kernel* k = find_kernel(s.mps.kernel);
        if (k && !k->laplacian)
            bad("mps.laplacian",
                "\"higher-order\" needs a kernel whose Laplacian is positive, KF1 or KF3 (" +
                    s.mps.kernel + "'s is negative near r = 0)");
    }

    positive("fluid.water_density", s.fluid.water_density);
    positive("fluid.air_density", s.fluid.air_density);
    in_range("fluid.water_viscosity", s.fluid.water_viscosity, 0.0, 1.0);
    in_range("fluid.air_viscosity", s.fluid.air_viscosity, 0.0, 1.0);
    in_range("fluid.gravity", s.fluid.gravity, 0.0, 1000.0);
    in_range("turbulence.eddy_viscosity", s.turbulence.eddy_viscosity, 0.0, 1.0);
    in_range("turbulence.kappa", s.turbulence.kappa, 0.0, 1.0, true);
    in_range("turbulence.smagorinsky_cs", s.turbulence.smagorinsky_cs, 0.0, 1.0, true);
    in_range("surface_tension.sigma", s.surface_tension.sigma, 0.0, 10.0);

    in_range("solver.tolerance", s.solver.tolerance, 0.0, 1e-2, true);
    if (s.solver.max_iterations < 1 || s.solver.max_iterations > 1000000)
        bad("solver.max_iterations", "must be in [1, 1000000]");
    if (s.solver.sweeps < 1 || s.solver.sweeps > 10000)
        bad("solver.sweeps", "must be in [1, 10000]");

    const TimeSettings& t = s.time;
    if (!(t.end > 0) || !std::isfinite(t.end))
        bad("time.end", fmt("must be a positive number of seconds, got %g", t.end));
    else if (t.end > limits.max_end_time)
        bad("time.end",
            fmt2("run too long: %g s is beyond the limit of %g s", t.end, limits.max_end_time));
    // A lower bound on the step: below a microsecond a run's step count is beyond any
    // use (and the work limit below would refuse it anyway).
    if (t.dt) in_range("time.dt", *t.dt, 1e-6, 0.1);
    if (t.dt_max) in_range("time.dt_max", *t.dt_max, 1e-6, 0.1);
    in_range("time.courant", t.courant, 0.0, 1.0, true);
    in_range("time.viscous_number", t.viscous_number, 0.0, 0.5, true);
    in_range("time.acceleration_number", t.acceleration_number, 0.0, 10.0);
    in_range("stability.max_escaped_fraction", s.stability.max_escaped_fraction, 0.0, 1.0, true);
    in_range("stability.max_energy_growth", s.stability.max_energy_growth, 0.0, 100.0, true);

    const OutputSettings& o = s.output;
    in_range("output.frame_interval", o.frame_interval, 0.0, 1e6);
    if (o.frame_interval > 0 && t.end > 0 && std::isfinite(t.end)) {
        const double frames = std::floor(t.end / o.frame_interval + 1e-9) + 1;
        if (frames > limits.max_frames)
            bad("output.frame_interval",
                fmt2("too many frames: %g frames is beyond the limit of %g", frames,
                     double(limits.max_frames)));
    }
    in_range("output.stats_interval", o.stats_interval, 0.0, 1e6, true);
    in_range("output.checkpoint_interval", o.checkpoint_interval, 0.0, 1e6, false);
    if (o.stats_interval > 0 && t.end > 0 && t.end / o.stats_interval > 1e6)
        bad("output.stats_interval", "too many statistics rows (more than 1e6)");
    if (o.gauges.size() > 64) bad("output.gauges", "at most 64 gauges");
    for (size_t k = 0; k < o.gauges.size() && k < 64; ++k) {
        const double x = o.gauges[k];
        if (!(x >= 0 && x <= g.tank_length))
            bad("output.gauges[" + std::to_string(k) + "]",
                fmt2("gauge x = %g m is outside the tank (0 to %g m)", x, g.tank_length));
    }
    if (o.pressure_probes.size() > 64) bad("output.pressure_probes", "at most 64 probes");
    for (size_t k = 0; k < o.pressure_probes.size() && k < 64; ++k) {
        const Point2 q = o.pressure_probes[k];
        if (!(q.x >= 0 && q.x <= g.tank_length && q.z >= 0 && q.z <= g.tank_height))
            bad("output.pressure_probes[" + std::to_string(k) + "]",
                fmt2("probe (%g, %g) m is outside the tank", q.x, q.z) +
                    fmt2(" (x 0 to %g m, z 0 to %g m)", g.tank_length, g.tank_height));
    }

    if (e.empty()) {
        const ParticleCounts c = estimate_particles(s);
        if (c.total() > limits.max_particles)
            bad("particle_spacing",
                fmt2("run too large: %g particles is beyond the limit of %g; use a larger "
                     "particle_spacing",
                     double(c.total()), double(limits.max_particles)));
        if (c.water == 0) bad("geometry.column_width", "the scenario holds no water particle");
        // The work: particles x steps, the steps estimated before the run (a lower bound:
        // the adaptive step shrinks as the flow speeds up).
        const double steps = estimate_steps(s);
        const double work = double(c.total()) * steps;
        if (e.empty() && work > limits.max_work) {
            const char* field = t.dt ? "time.dt" : (t.dt_max ? "time.dt_max" : "time.end");
            char buf[400];
            std::snprintf(buf, sizeof buf,
                          "run too costly: about %.3g particles x %.3g steps = %.3g particle-steps "
                          "is beyond the limit of %.3g; use a larger particle_spacing or time.dt, "
                          "or a shorter time.end",
                          double(c.total()), steps, work, limits.max_work);
            bad(field, buf);
        }
    }
    return e;
}

}  // namespace mps
