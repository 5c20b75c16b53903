// engine/settings.hpp: every parameter of a simulation, as plain structs with their
// defaults in this one place (engine layer: no JSON, HTTP or SQLite).
//
// Units are SI throughout. The JSON key of each field is given in its comment; the
// parameter parser in jobs/ maps these keys one to one and docs/parameters.md documents
// them. validate() in simulation.hpp checks ranges and returns every bad field.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace mps {

enum class Scenario { DamBreak, Hydrostatic, Drop };
enum class PhaseSet { Water, WaterAir };
// None is the study's inviscid case (no viscous term at all); Laminar keeps the molecular
// viscosity only; the other three add an eddy viscosity nu_t to it (docs/method.md section 6).
enum class TurbulenceModel { None, Laminar, Constant, MixingLength, Smagorinsky };
enum class SolverKind { ConjugateGradient, Cholmod, JacobiSweeps };
// How a pair's density enters the pressure terms of two phases (docs/method.md section 8).
enum class InterfaceModel { Smoothed, Harmonic };
// The pressure equation's source (docs/method.md section 7).
enum class PressureSource { Density, Mixed };
// The pressure gradient of the correction: Koshizuka & Oka's, or with the corrective
// matrix that makes it exact for a linear field (docs/method.md section 7).
enum class GradientModel { Standard, Corrected };
// The pressure equation's Laplacian: Koshizuka & Oka's, or the higher-order one of Khayyer
// & Gotoh (2010) from the kernel's own Laplacian (docs/method.md section 7).
enum class LaplacianModel { Standard, HigherOrder };
// The Dirichlet value of a free-surface water particle: 0 at its centre, or the pressure
// extrapolated to the surface l0 / 2 beyond it (docs/method.md section 8).
enum class SurfacePressure { Zero, Extrapolated };
// The density a wall particle has in the smoothed two-phase interface: the water's, or
// its fluid neighbours' mean (docs/method.md section 8).
enum class WallDensity { Water, Fluid };
// A repair of too-close pairs after the pressure correction (docs/method.md section 7).
enum class AntiClustering { None, Collision, DynamicStabilization };
// Which fluid particles are shifted towards a uniform spacing each step.
enum class Shifting { None, Air, All };
// The viscous term's time integration: explicit sub-steps (the study's), backward Euler,
// or auto: implicit under an eddy-viscosity closure, explicit otherwise.
enum class ViscousScheme { Auto, Explicit, Implicit };
// The viscosity of a water-air pair: the harmonic mean of the dynamic viscosities, each
// side accelerated by it over its own density (equal and opposite forces), or the harmonic
// mean of the kinematic ones on both sides (before session 19; docs/method.md section 6).
enum class InterfaceViscosity { Dynamic, Kinematic };
// The pressure force on a water particle from an air neighbour: the water's own gradient
// term (before session 20), or the reaction to what the air's gradient takes from the
// pair, so the pair's pressure forces are equal and opposite (docs/method.md section 8).
enum class InterfaceForce { Gradient, Reaction };

struct GeometrySettings {
    double column_width = 0.146;   // geometry.column_width: water column width L (m)
    double column_height = 0.292;  // geometry.column_height: water column height (m), 2L
    double tank_length = 0.584;    // geometry.tank_length: inner tank length (m), 4L
    double tank_height = 0.438;    // geometry.tank_height: height of the side walls (m)
};

struct FluidSettings {
    double water_density = 1000.0;    // fluid.water_density (kg/m^3)
    double water_viscosity = 1.0e-6;  // fluid.water_viscosity: kinematic (m^2/s)
    double air_density = 1.2;         // fluid.air_density (kg/m^3)
    double air_viscosity = 1.5e-5;    // fluid.air_viscosity: kinematic (m^2/s)
    double gravity = 9.81;            // fluid.gravity: acceleration, pointing down (m/s^2)
    // fluid.interface_viscosity: the viscosity of a water-air pair
    InterfaceViscosity interface_viscosity = InterfaceViscosity::Dynamic;
};

struct TurbulenceSettings {
    TurbulenceModel model = TurbulenceModel::Laminar;  // turbulence.model
    double eddy_viscosity = 1.0e-4;  // turbulence.eddy_viscosity: for "constant" (m^2/s)
    double kappa = 0.41;             // turbulence.kappa: von Karman constant
    double smagorinsky_cs = 0.18;    // turbulence.smagorinsky_cs
};

struct SurfaceTensionSettings {
    double sigma = 0.0;  // surface_tension.sigma: coefficient (N/m); 0 switches it off
};

// Radii are in units of the particle spacing l0.
struct MpsSettings {
    std::string kernel = "KF1";           // kernel: "KF1" ... "KF6" (kernels.hpp)
    double radius_number_density = 3.1;   // mps.radius_number_density: re for n_i (l0)
    double radius_gradient = 2.1;         // mps.radius_gradient: re for the gradient (l0)
    double radius_laplacian = 3.1;        // mps.radius_laplacian: re for the Laplacian (l0)
    double surface_threshold = 0.97;      // mps.surface_threshold: beta, n* < beta n0 is surface
    double relaxation = 0.2;              // mps.relaxation: factor on the PPE source term
    double compressibility = 0.45e-9;     // mps.compressibility: (1/Pa) on the PPE diagonal
    double collision_distance = 0.5;      // mps.collision_distance: (l0)
    double restitution = 0.2;             // mps.restitution: collision coefficient
    bool clamp_negative_pressure = true;  // mps.clamp_negative_pressure
    InterfaceModel interface = InterfaceModel::Smoothed;        // mps.interface
    WallDensity wall_density = WallDensity::Fluid;              // mps.wall_density
    InterfaceForce interface_force = InterfaceForce::Gradient;  // mps.interface_force
    PressureSource pressure_source = PressureSource::Density;   // mps.pressure_source
    double density_weight = 0.01;  // mps.density_weight: gamma, the mixed source's density term
    GradientModel gradient = GradientModel::Standard;                       // mps.gradient
    LaplacianModel laplacian = LaplacianModel::Standard;                    // mps.laplacian
    SurfacePressure surface_pressure = SurfacePressure::Zero;               // mps.surface_pressure
    AntiClustering anti_clustering = AntiClustering::DynamicStabilization;  // mps.anti_clustering
    double stabilization_distance = 0.8;  // mps.stabilization_distance: (l0) for the repair
    Shifting shifting = Shifting::Air;    // mps.shifting
    double shifting_coefficient = 2.0;    // mps.shifting_coefficient: A in D = A l0 |u| dt
};

struct SolverSettings {
    SolverKind kind = SolverKind::ConjugateGradient;  // solver.kind: "cg" | "cholmod"
    double tolerance = 1.0e-7;  // solver.tolerance: relative residual |b - Ax| / |b|
    int max_iterations = 2000;  // solver.max_iterations
    int sweeps = 20;            // solver.sweeps: point-Jacobi sweeps a step ("jacobi-sweeps")
};

struct TimeSettings {
    double end = 1.0;                // time.end: simulated seconds
    std::optional<double> dt;        // time.dt: fixed step (s), >= 1e-6; absent: Courant-limited
    double courant = 0.2;            // time.courant: C = u_max dt / l0
    double viscous_number = 0.1;     // time.viscous_number: nu_max dt / l0^2 limit
    double acceleration_number = 0;  // time.acceleration_number: c, dt <= c sqrt(l0/|a|); 0 off
    ViscousScheme viscous_scheme = ViscousScheme::Auto;  // time.viscous_scheme
    std::optional<double> dt_max;  // time.dt_max: cap on the adaptive step (s)
};

struct StabilitySettings {
    double max_escaped_fraction = 0.01;  // stability.max_escaped_fraction
    double max_energy_growth = 0.10;     // stability.max_energy_growth: of initial energy
    bool stop_when_unstable = true;      // stability.stop_when_unstable
};

// A point of the tank's plane, x from the left wall and z from the floor (m).
struct Point2 {
    double x = 0;
    double z = 0;
    bool operator==(const Point2& o) const { return x == o.x && z == o.z; }
};

struct OutputSettings {
    double frame_interval = 0.02;   // output.frame_interval (s); 0: no frames
    double stats_interval = 0.005;  // output.stats_interval (s)
    std::vector<double> gauges = {0.08, 0.20, 0.32, 0.44};  // output.gauges: x (m)
    std::vector<Point2> pressure_probes;  // output.pressure_probes: [x, z] points (m)
    // output.checkpoint_interval (wall s): the runner's checkpoint of the whole state every
    // this many seconds of wall time and at the end (jobs/checkpoint.hpp); 0: none.
    double checkpoint_interval = 60;
};

struct Settings {
    Scenario scenario = Scenario::DamBreak;  // scenario: "dam-break" | "hydrostatic" | "drop"
    double particle_spacing = 0.0073;        // particle_spacing: l0 (m)
    PhaseSet phases = PhaseSet::Water;       // phases: "water" | "water-air"
    int dimension = 2;                       // dimension: only 2 for now
    int threads = 0;  // threads: 0 automatic (a thread per 4,000 particles, up to every core)
    // Engine only, not a job parameter: every this many steps the particles are re-sorted
    // in memory by grid cell (Simulation::particles() keeps the built order); 0: never.
    int reorder_steps = 100;
    GeometrySettings geometry;
    FluidSettings fluid;
    TurbulenceSettings turbulence;
    SurfaceTensionSettings surface_tension;
    MpsSettings mps;
    SolverSettings solver;
    TimeSettings time;
    StabilitySettings stability;
    OutputSettings output;
};

// What one run may cost at most; a request beyond these is rejected as "too large".
// The command line and the server each choose their own (the server's are configurable).
struct Limits {
    long max_particles = 500000;
    double max_end_time = 60.0;  // simulated seconds
    long max_frames = 5000;
    // Particles (all kinds) x estimate_steps: the run's work in particle-steps.
    double max_work = 1e12;
    // Bytes the run writes (jobs layer's estimate_output_bytes); 0: no limit. The engine
    // does not check it (it knows no file formats); parse_job does.
    long long max_output_bytes = 0;
    // The most OpenMP threads a run may use (0: every core): the server's share of the
    // cores per job. threads = 0 picks within it; a larger positive threads is cut to it.
    int max_threads = 0;
};

// A parameter that failed validation: the JSON key and a sentence saying what is wrong.
struct FieldError {
    std::string field;
    std::string message;
};

}  // namespace mps
