// tests/engine_helpers.hpp: what the engine's test files share (tests only): error
// descriptions, bitwise comparison of statistics rows, the dam break at a coarse
// spacing, and running a simulation while collecting its rows or to its stability.
#pragma once

#include <cstring>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "engine/simulation.hpp"

namespace mps::test {

inline std::string describe(const std::vector<FieldError>& errors) {
    std::string s;
    for (const FieldError& e : errors) s += e.field + ": " + e.message + "\n";
    return s;
}

// Bitwise equality of doubles (so that NaN == NaN and -0 != +0 would both show up).
inline bool same_bits(double a, double b) {
    return std::memcmp(&a, &b, sizeof a) == 0;
}

// Every column of the table (engine/stats_row.hpp), every gauge and probe, bit for bit.
inline bool same_row(const StatsRow& a, const StatsRow& b) {
    if (a.gauges.size() != b.gauges.size() || a.probes.size() != b.probes.size()) return false;
    for (size_t k = 0; k < a.gauges.size(); ++k)
        if (!same_bits(a.gauges[k], b.gauges[k])) return false;
    for (size_t k = 0; k < a.probes.size(); ++k)
        if (!same_bits(a.probes[k], b.probes[k])) return false;
    for (const StatsColumn& c : stats_columns())
        if (!same_bits(c.get(a), c.get(b))) return false;
    return true;
}

// The dam-break preset's values (settings.hpp defaults) at a coarser spacing.
inline Settings dam_break(double l0, double end) {
    Settings s;  // dam-break preset = the defaults: L = 0.146, 2L column, 4L tank
    s.particle_spacing = l0;
    s.time.end = end;
    s.threads = 1;
    return s;
}

// The hydrostatic preset's tank (still water 0.1 m deep filling a 0.2 m tank, 0.15 m high,
// l0 = 5 mm) with the engine's default scheme, one thread, no gauges.
inline Settings still_water(double end) {
    Settings s;
    s.scenario = Scenario::Hydrostatic;
    s.particle_spacing = 0.005;
    s.geometry.column_height = 0.1;
    s.geometry.column_width = s.geometry.tank_length = 0.2;
    s.geometry.tank_height = 0.15;
    s.time.end = end;
    s.threads = 1;
    s.output.gauges = {};
    return s;
}

inline std::unique_ptr<Simulation> make(const Settings& s) {
    std::vector<FieldError> errors;
    auto sim = Simulation::create(s, Limits{}, &errors);
    INFO(describe(errors));
    REQUIRE(sim);
    REQUIRE(errors.empty());
    return sim;
}

// Runs a simulation of s to its end (or its instability) and returns its stability.
inline Stability run_stability(const Settings& s) {
    auto sim = make(s);
    while (sim->step()) {}
    return sim->stability();
}

// "stable 0 until 0.048 'mechanical energy ...'", for INFO().
inline std::string describe(const Stability& st) {
    std::ostringstream out;
    out << "stable " << st.stable << " until " << st.stable_until << " '" << st.reason << "'";
    return out.str();
}

// Runs to the end; a stats row at t = 0, then at the first step at or past every multiple
// of `interval` (as jobs::run_to_folder does), and the final state.
inline std::vector<StatsRow> run_rows(Simulation& sim, double interval) {
    std::vector<StatsRow> rows{sim.measure()};
    double next = interval;
    while (sim.step()) {
        if (sim.time() >= next - 1e-9 * interval) {
            rows.push_back(sim.measure());
            while (next <= sim.time() + 1e-9 * interval) next += interval;
        }
    }
    if (rows.back().t != sim.time()) rows.push_back(sim.measure());
    return rows;
}

}  // namespace mps::test
