// engine/scenario.cpp: the particles of the dam break, the hydrostatic tank and the drop
// (method.md section 2; walls of section 9).
//
// Every particle sits on one square lattice of spacing l0 whose cells tile the plane
// with the tank's inner corner at the origin: x from the left wall, z from the floor.
// The tank's inner box is [0, tank_length] x [0, tank_height]. Outside it, lattice cells
// one and two cells deep are wall particles (they take part in the pressure equation),
// three and four cells deep are dummy particles (number density only), the usual MPS
// practice. Inside it, the water column [0, column_width] x [0, column_height] is water
// (the hydrostatic tank fills the whole length; the drop is a column_width x
// column_height block centred in the tank, for surface tension); with phases = water-air
// every other inner cell up to tank_height is air.
#include <cmath>

#include "simulation.hpp"

namespace mps {
namespace {

template <class Visit>
void lay_out(const Settings& s, Visit&& visit) {
    const double l0 = s.particle_spacing;
    const GeometrySettings& g = s.geometry;
    const long nx_tank = std::lround(g.tank_length / l0);
    const long nz_tank = std::lround(g.tank_height / l0);
    const double water_width =
        s.scenario == Scenario::Hydrostatic ? g.tank_length : g.column_width;
    const long nx_water = std::lround(water_width / l0);
    const long nz_water = std::lround(g.column_height / l0);
    // The water block's first cell: at the left wall and the floor, or centred.
    const bool drop = s.scenario == Scenario::Drop;
    const long i0 = drop ? (nx_tank - nx_water) / 2 : 0;
    const long j0 = drop ? (nz_tank - nz_water) / 2 : 0;
    constexpr long kLayers = 4;  // 2 wall + 2 dummy
    for (long j = -kLayers; j < nz_tank; ++j) {
        for (long i = -kLayers; i < nx_tank + kLayers; ++i) {
            const double x = (i + 0.5) * l0, z = (j + 0.5) * l0;
            const long out_x = i < 0 ? -i : (i >= nx_tank ? i - nx_tank + 1 : 0);
            const long out_z = j < 0 ? -j : 0;
            const long layer = std::max(out_x, out_z);
            if (layer >= 3) visit(Kind::Dummy, x, z);
            else if (layer >= 1) visit(Kind::Wall, x, z);
            else if (i >= i0 && i < i0 + nx_water && j >= j0 && j < j0 + nz_water)
                visit(Kind::Water, x, z);
            else if (s.phases == PhaseSet::WaterAir) visit(Kind::Air, x, z);
        }
    }
}

}  // namespace

ParticleCounts estimate_particles(const Settings& s) {
    ParticleCounts c;
    if (!(s.particle_spacing > 0)) return c;
    lay_out(s, [&](Kind k, double, double) {
        switch (k) {
            case Kind::Water: ++c.water; break;
            case Kind::Air: ++c.air; break;
            case Kind::Wall: ++c.wall; break;
            case Kind::Dummy: ++c.dummy; break;
        }
    });
    return c;
}

Particles build_scenario(const Settings& s) {
    Particles p;
    const FluidSettings& f = s.fluid;
    lay_out(s, [&](Kind k, double x, double z) {
        const bool air = k == Kind::Air;
        p.add(k, x, z, air ? f.air_density : f.water_density,
              air ? f.air_viscosity : f.water_viscosity);
    });
    return p;
}

}  // namespace mps
