// engine/simulation_impl.hpp: the state of a run and the declarations of its stages
// (engine layer; internal to engine/simulation.cpp, which holds the step and the public
// API, and engine/simulation_stages.cpp, which holds the stages). docs/method.md
// section 7 is the step these implement.
#pragma once

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "engine/kernels/kernels.hpp"
#include "engine/neighbors/neighbor_grid.hpp"
#include "engine/operators.hpp"
#include "engine/pressure/jacobi_cg2.hpp"
#include "engine/pressure/pressure_solver.hpp"
#include "engine/simulation.hpp"
#include "engine/surface/young_laplace.hpp"
#include "engine/turbulence/eddy_viscosity.hpp"

namespace mps {
namespace detail {

inline std::string fmt2(const char* f, double a, double b) {
    char buf[200];
    std::snprintf(buf, sizeof buf, f, a, b);
    return buf;
}

class StageTimer {
public:
    explicit StageTimer(double& slot) : slot_(slot), t0_(std::chrono::steady_clock::now()) {}
    ~StageTimer() {
        slot_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    }

private:
    double& slot_;
    std::chrono::steady_clock::time_point t0_;
};

}  // namespace detail

struct Simulation::Impl {
    Settings s;
    Particles P;
    int threads = 1;
    int max_threads = 0;  // Limits::max_threads (0: no cap)
    int d = 2;
    double l0 = 0;
    const Kernel* kernel = nullptr;
    double re_n = 0, re_g = 0, re_l = 0;  // radii (m)
    double skin = 0, search_radius = 0;
    // The near list's support: re_g (the gradient's, the largest of the small ones: the
    // collisions' and the repair's are below l0), when it is below the list's; else 0.
    double near_cover = 0;
    LatticeConstants lat;
    double lap_coef = 0;  // 2d / (lambda n0_laplacian)
    // mps.laplacian = "higher-order": 2d / sum_lattice r^2 lap w, else 0 (assemble()).
    double hl_coef = 0;
    // |sum_j (r_j - r_i)/r_ij w_ij| of a particle on a flat surface of the lattice, and the
    // fraction of it above which a low-density particle counts as surface.
    double m_flat = 0;
    static constexpr double kAsymmetry = 0.2;
    // reorder_by_cell() sorts once this fraction of the particles is out of cell order.
    static constexpr double kReorderDescents = 0.05;
    static constexpr double kViscousTolerance = 1e-8;  // implicit viscosity: |r| / |u^n|
    static constexpr int kViscousMaxIterations = 500;
    YoungLaplaceJump young_laplace;  // the surface tension's geometry

    NeighborGrid grid;
    // Memory order (Settings::reorder_steps): id[i] is particle i's index in the order the
    // run was built in, which particles() and the frames keep; view is that order's copy.
    std::vector<int> id;
    bool reordered = false;
    mutable Particles view;
    mutable long view_step = -1;
    std::vector<int> perm;         // scratch of reorder_by_cell()
    std::vector<double> gather_d;  // its gather buffers
    std::vector<std::uint8_t> gather_b;
    std::vector<int> gather_i;
    std::vector<Kind> gather_k;
    std::vector<int> cell_count;
    std::vector<double> x_built, z_built;
    std::vector<std::uint8_t> active;   // not escaped
    std::vector<std::uint8_t> in_grid;  // active and inside the domain's box
    bool grid_stale = true;

    std::vector<double> u_star, w_star, u_tmp, w_tmp, ax, az;  // scratch
    // Each fluid particle's p_hat and gradient operator (A_xx, A_xz, A_zz) for the
    // interface reaction (mps.interface_force = "reaction").
    std::vector<double> phat, op;
    std::vector<double> w_n;  // w(r_ij, re_n) at r*, per neighbour-list slot (number_density)
    std::vector<double> u_start, w_start;  // velocity at the step's start (the acceleration)
    double accel_max = 0;                  // largest |du/dt| of a fluid particle, last step
    int max_substeps = 1;                  // the most viscous sub-steps a step took
    std::vector<double> depth_top;         // per l0-wide column: water surface z
    std::vector<double> jump;  // Young-Laplace jump sigma k near the surface (Pa), else 0
    // mps.surface_pressure = "extrapolated": a surface water particle's Dirichlet value
    // (Pa), else 0 (extrapolate_surface_pressure()).
    std::vector<double> surface_p;
    bool extrapolated_surface() const {
        return s.mps.surface_pressure == SurfacePressure::Extrapolated;
    }
    std::vector<std::uint8_t> outer_layer;    // the outermost surface layer (surface tension)
    std::vector<double> rho_s;                // density smoothed across the interface
    bool wall_fluid_density = false;          // mps.wall_density = "fluid" (init)
    bool dynamic_interface_viscosity = true;  // fluid.interface_viscosity = "dynamic" (init)
    bool interface_reaction = false;  // two phases and mps.interface_force = "reaction" (init)
    bool two_phase = false;
    bool harmonic = false;  // mps.interface = harmonic
    std::vector<std::uint8_t> dirichlet;
    std::vector<int> unknown;
    CsrMatrix A;
    std::vector<double> b, xsol;
    std::unique_ptr<PressureSolver> solver;
    SolveReport last_solve;
    // time.viscous_scheme = implicit: the viscous system, its rows and its solver.
    bool implicit_viscous = false;  // resolved from time.viscous_scheme in init()
    std::vector<int> viscous_row;
    // sqrt(rho_i / rho_water), the implicit rows' symmetric scaling; filled only in two
    // phases with the dynamic interface viscosity (elsewhere every row's is 1).
    std::vector<double> vscale;
    CsrMatrix Av;
    std::vector<double> bv, xv;
    std::vector<double> bw, xw;
    std::unique_ptr<JacobiCg2> viscous_solver;
    long viscous_iterations = 0;  // CG iterations of the viscous solves, the whole run

    double t = 0, dt_last = 0;
    long steps = 0;
    bool done = false;
    Stability stab;
    Profile prof;
    long violations = 0;
    bool violation_counted = false;  // this step's fixed dt already counted
    double max_c = 0;
    double energy0 = 0;
    long water_count = 0;
    double escape_ceiling = 0;

    // The near list (built at near_cover + skin) serves every support up to near_cover.
    Stencil stencil(double re) const {
        const bool near = near_cover > 0 && re <= near_cover;
        const double listed = near ? near_cover + skin : search_radius;
        return Stencil{P.x, P.z, grid, *kernel, re, near, 2 * re > listed};
    }
    // x / rho of the pair (i, j) in the pressure equation (docs/method.md section 8):
    //   smoothed (Khayyer & Gotoh 2013): x 2 / (rho~_i + rho~_j) on the smoothed densities;
    //   harmonic (Duan, Chen, Koshizuka & Xiang 2017): x (1/rho_i + 1/rho_j) / 2 on the raw
    //     densities; a fluid-wall pair takes the fluid's own 1/rho, the same that the
    //     correction step applies to the fluid particle, so air against a wall is treated
    //     as air (not as a mean with the wall's nominal density).
    // (Written as x * 2.0 / (...) so that the smoothed form rounds as it always has.)
    double over_rho_pair(int i, int j, double x) const {
        if (!harmonic) return x * 2.0 / (rho_s[i] + rho_s[j]);
        const bool fi = is_fluid(P.kind[i]), fj = is_fluid(P.kind[j]);
        if (fi && fj) return x * 0.5 * (1.0 / P.rho[i] + 1.0 / P.rho[j]);
        return x / (fi || !fj ? P.rho[i] : P.rho[j]);
    }
    // x / rho for the correction step's pressure gradient term of fluid particle i from
    // neighbour j: the pair's smoothed value, or (harmonic) i's own density, so that a
    // pair's pressure forces are of equal size.
    double over_rho_gradient(int i, int j, double x) const {
        return harmonic ? x / P.rho[i] : x * 2.0 / (rho_s[i] + rho_s[j]);
    }
    bool tension() const { return s.surface_tension.sigma > 0; }
    // Surface tension's jump as i's pressure equation and gradient see neighbour j: the
    // pressure p_j + jump_shift(i, j) (water sees air's plus the jump, air water's minus).
    double jump_shift(int i, int j) const {
        const Kind a = P.kind[i], c = P.kind[j];
        if (a == c || !is_fluid(a) || !is_fluid(c)) return 0.0;
        return a == Kind::Water ? jump[i] : -jump[j];  // the water particle's jump
    }
    // A Dirichlet particle's pressure: for water (against the void) the jump plus the
    // extrapolated surface pressure, else 0.
    double dirichlet_value(int i) const {
        return P.kind[i] == Kind::Water ? jump[i] + surface_p[i] : 0.0;
    }
    void extrapolate_surface_pressure();
    bool init(std::vector<FieldError>* errors);
    double choose_time_step();
    void refresh_neighbours();
    void reorder_by_cell();
    const Particles& built_order() const;
    void eddy_viscosity();
    void water_depth_columns();
    void surface_tension();
    void predict(double dt);
    bool implicit_viscosity(double dt);
    void interface_reaction_terms(const Stencil& grad);
    // M's row starts for the rows row_of[i] >= 0 (pairs within re_l); at_number_density:
    // at the positions of the last number_density(), whose marks in w_n it may use.
    void size_rows(const std::vector<int>& row_of, int m, CsrMatrix& M,
                   bool at_number_density) const;
    // nu_ij of the velocity Laplacian as it acts on i (docs/method.md section 6), nui =
    // nu_i + nu_t,i: the arithmetic mean within a phase; across a water-air pair (by
    // fluid.interface_viscosity) mu_ij / rho_i, mu_ij the harmonic mean of the dynamic
    // viscosities rho (nu + nu_t), so that m_i a_i = -m_j a_j, or the harmonic mean of
    // the kinematic ones on both sides (its force on the water ~50 times too large).
    double nu_pair(int i, int j, double nui) const {
        if (!is_fluid(P.kind[j])) return nui;  // a wall at rest takes i's own value
        const double nuj = P.nu[j] + P.nu_t[j];
        if (P.kind[j] == P.kind[i]) return 0.5 * (nui + nuj);
        if (dynamic_interface_viscosity) {
            const double mi = P.rho[i] * nui, mj = P.rho[j] * nuj;
            return mi + mj > 0 ? 2 * mi * mj / (mi + mj) / P.rho[i] : 0;
        }
        return nui + nuj > 0 ? 2 * nui * nuj / (nui + nuj) : 0;
    }
    void collide(double dt);
    void number_density();
    void assemble(double dt);
    void solve_pressure();
    void correct(double dt);
    void anti_clustering(double dt);
    void shift(double dt);
    void keep_inside_walls();
    void check_stability(double t_before);
    void mark_unstable(double t_before, const std::string& why);
    double mechanical_energy() const;
    bool step();
};

}  // namespace mps
