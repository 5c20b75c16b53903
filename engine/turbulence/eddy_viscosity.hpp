// engine/turbulence/eddy_viscosity.hpp: the eddy-viscosity closures of docs/method.md section 6
// as pointwise formulas (engine layer). The stage that evaluates them for every particle,
// with velocity gradients from the MPS gradient operator, is Simulation's
// eddy_viscosity() (simulation.cpp).
//
//   none           no viscous term at all (the study's inviscid case)
//   laminar        nu_t = 0: molecular viscosity only
//   constant       nu_t = turbulence.eddy_viscosity
//   mixing-length  nu_t = L_m^2 J, L_m = kappa z sqrt(1 - z/H)   (Prandtl; the study's
//                  zero-equation model: from the log law u = (u*/kappa) ln z, giving
//                  nu_t = kappa u* z (1 - z/H) in uniform flow)
//   smagorinsky    nu_t = (Cs l0)^2 J, Cs = 0.18   (MPS-LES, Gotoh, Shibahara & Sakai 2001)
//
// J = sqrt(2 (du/dx)^2 + 2 (dw/dz)^2 + (du/dz + dw/dx)^2), the 2-D strain-rate magnitude.
// Closures act on water; air keeps its molecular viscosity.
#pragma once

#include <cmath>

#include "engine/settings.hpp"

namespace mps {

struct VelocityGradient {
    double du_dx = 0, du_dz = 0, dw_dx = 0, dw_dz = 0;
};

inline double strain_rate(const VelocityGradient& g) {
    const double shear = g.du_dz + g.dw_dx;
    return std::sqrt(2.0 * g.du_dx * g.du_dx + 2.0 * g.dw_dz * g.dw_dz + shear * shear);
}

// Prandtl's mixing length at height z above the bed in water of local depth H; 0 outside
// (0, H) (docs/method.md: the [choice] for particles above the surface or below the bed).
inline double mixing_length(double z, double depth, double kappa) {
    if (!(z > 0) || !(z < depth)) return 0.0;
    return kappa * z * std::sqrt(1.0 - z / depth);
}

inline bool needs_velocity_gradient(TurbulenceModel m) {
    return m == TurbulenceModel::MixingLength || m == TurbulenceModel::Smagorinsky;
}

// The closures that add an eddy viscosity nu_t (the ones time.viscous_scheme = auto
// integrates implicitly).
inline bool has_eddy_viscosity(TurbulenceModel m) {
    return m == TurbulenceModel::Constant || needs_velocity_gradient(m);
}

}  // namespace mps
