// tests/test_params.cpp: the parameter layer (jobs/params.hpp): presets, job JSON and
// mps-run --set parsing with every error named, and the JSON texts written.
// These tests check the exact JSON texts written (jobs/json_codec.cpp).
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "engine/simulation.hpp"
#include "jobs/params.hpp"

using namespace mps;
using namespace mps::jobs;

namespace {

const Limits kLimits;  // the defaults: every preset must fit them

// Every member of Settings, compared exactly (doubles bit for bit via ==).
bool same_settings(const Settings& a, const Settings& b) {
    const auto& ga = a.geometry;
    const auto& gb = b.geometry;
    const auto& fa = a.fluid;
    const auto& fb = b.fluid;
    const auto& ta = a.turbulence;
    const auto& tb = b.turbulence;
    const auto& ma = a.mps;
    const auto& mb = b.mps;
    const auto& sa = a.solver;
    const auto& sb = b.solver;
    const auto& ia = a.time;
    const auto& ib = b.time;
    const auto& xa = a.stability;
    const auto& xb = b.stability;
    const auto& oa = a.output;
    const auto& ob = b.output;
    return a.scenario == b.scenario && a.particle_spacing == b.particle_spacing &&
           a.phases == b.phases && a.dimension == b.dimension && a.threads == b.threads &&
           ga.column_width == gb.column_width && ga.column_height == gb.column_height &&
           ga.tank_length == gb.tank_length && ga.tank_height == gb.tank_height &&
           fa.water_density == fb.water_density && fa.water_viscosity == fb.water_viscosity &&
           fa.air_density == fb.air_density && fa.air_viscosity == fb.air_viscosity &&
           fa.gravity == fb.gravity && fa.interface_viscosity == fb.interface_viscosity &&
           ta.model == tb.model && ta.eddy_viscosity == tb.eddy_viscosity && ta.kappa == tb.kappa &&
           ta.smagorinsky_cs == tb.smagorinsky_cs &&
           a.surface_tension.sigma == b.surface_tension.sigma && ma.kernel == mb.kernel &&
           ma.radius_number_density == mb.radius_number_density &&
           ma.radius_gradient == mb.radius_gradient && ma.radius_laplacian == mb.radius_laplacian &&
           ma.surface_threshold == mb.surface_threshold && ma.relaxation == mb.relaxation &&
           ma.compressibility == mb.compressibility &&
           ma.collision_distance == mb.collision_distance && ma.restitution == mb.restitution &&
           ma.clamp_negative_pressure == mb.clamp_negative_pressure &&
           ma.interface == mb.interface && ma.interface_force == mb.interface_force &&
           ma.pressure_source == mb.pressure_source && ma.density_weight == mb.density_weight &&
           ma.gradient == mb.gradient && ma.laplacian == mb.laplacian &&
           ma.surface_pressure == mb.surface_pressure && ma.wall_density == mb.wall_density &&
           ma.anti_clustering == mb.anti_clustering &&
           ma.stabilization_distance == mb.stabilization_distance && ma.shifting == mb.shifting &&
           ma.shifting_coefficient == mb.shifting_coefficient && sa.kind == sb.kind &&
           sa.tolerance == sb.tolerance && sa.max_iterations == sb.max_iterations &&
           sa.sweeps == sb.sweeps && ia.end == ib.end && ia.dt == ib.dt &&
           ia.courant == ib.courant && ia.viscous_number == ib.viscous_number &&
           ia.dt_max == ib.dt_max && ia.acceleration_number == ib.acceleration_number &&
           ia.viscous_scheme == ib.viscous_scheme &&
           xa.max_escaped_fraction == xb.max_escaped_fraction &&
           xa.max_energy_growth == xb.max_energy_growth &&
           xa.stop_when_unstable == xb.stop_when_unstable &&
           oa.frame_interval == ob.frame_interval && oa.stats_interval == ob.stats_interval &&
           oa.gauges == ob.gauges && oa.pressure_probes == ob.pressure_probes &&
           oa.checkpoint_interval == ob.checkpoint_interval;
}

const FieldError* error_on(const ParseResult& r, const std::string& field) {
    for (const FieldError& e : r.errors)
        if (e.field == field) return &e;
    return nullptr;
}

bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

std::string all_errors(const ParseResult& r) {
    std::string s;
    for (const FieldError& e : r.errors) s += "[" + e.field + "] " + e.message + "\n";
    return s;
}

}  // namespace

TEST_CASE("every preset parses by name and passes validation", "[params]") {
    const std::vector<std::string> expected = {
        "dam-break",     "dam-break-fine",          "dam-break-paper",
        "dam-break-air", "dam-break-wall-pressure", "hydrostatic",
        "drop"};
    REQUIRE(presets().size() == expected.size());
    for (std::size_t i = 0; i < expected.size(); ++i) {
        const Preset& p = presets()[i];
        INFO(p.name);
        CHECK(p.name == expected[i]);
        CHECK(!p.description.empty());
        CHECK(find_preset(p.name) == &p);
        CHECK(Simulation::validate(p.settings, kLimits).empty());

        const ParseResult r = parse_job("{\"preset\": \"" + p.name + "\"}", kLimits);
        INFO(all_errors(r));
        CHECK(r.ok());
        CHECK(r.preset == p.name);
        CHECK(same_settings(r.settings, p.settings));

        const ParseResult cli = resolve_cli(CliSource::Preset, p.name, {}, kLimits);
        CHECK(cli.ok());
        CHECK(same_settings(cli.settings, p.settings));
    }
    CHECK(find_preset("dam-brake") == nullptr);
    CHECK(preset_names() ==
          "dam-break, dam-break-fine, dam-break-paper, dam-break-air, "
          "dam-break-wall-pressure, hydrostatic, drop");
}

TEST_CASE("presets hold the values they promise", "[params]") {
    // The dam break is the defaults of settings.hpp with the mixing-length closure
    // (docs/validation.md: the front within 5 %); the other presets start from the defaults.
    Settings defaults;
    const Settings& dam = find_preset("dam-break")->settings;
    CHECK(dam.turbulence.model == TurbulenceModel::MixingLength);
    CHECK_FALSE(same_settings(dam, defaults));
    defaults.turbulence.model = TurbulenceModel::MixingLength;
    defaults.mps.pressure_source = PressureSource::Mixed;
    defaults.mps.kernel = "KF5";
    defaults.mps.anti_clustering = AntiClustering::None;
    CHECK(same_settings(dam, defaults));
    CHECK(find_preset("dam-break-air")->settings.turbulence.model == TurbulenceModel::Laminar);
    CHECK(dam.particle_spacing == 0.0073);
    CHECK(dam.geometry.column_width == 0.146);
    CHECK(dam.geometry.tank_length == 0.584);

    CHECK(find_preset("dam-break-fine")->settings.particle_spacing == 0.0025);

    const Settings& paper = find_preset("dam-break-paper")->settings;
    CHECK(paper.particle_spacing == 0.016);
    REQUIRE(paper.time.dt.has_value());
    CHECK(*paper.time.dt == 0.003);
    CHECK(paper.mps.radius_number_density == 1.6);
    CHECK(paper.mps.radius_gradient == 1.6);
    CHECK(paper.mps.radius_laplacian == 1.6);
    CHECK(paper.phases == PhaseSet::WaterAir);
    CHECK(paper.turbulence.model == TurbulenceModel::MixingLength);
    CHECK(paper.time.end == 4.0);
    CHECK(paper.output.gauges == std::vector<double>{0.08, 0.20, 0.32, 0.44, 0.56});
    CHECK(paper.mps.interface == InterfaceModel::Harmonic);
    CHECK(paper.mps.shifting == Shifting::All);
    CHECK(paper.mps.anti_clustering == AntiClustering::DynamicStabilization);
    CHECK(paper.time.viscous_scheme == ViscousScheme::Explicit);

    const Settings& air = find_preset("dam-break-air")->settings;
    CHECK(air.phases == PhaseSet::WaterAir);
    CHECK(air.particle_spacing == 0.0073);
    CHECK(air.mps.pressure_source == PressureSource::Mixed);

    const Settings& wall = find_preset("dam-break-wall-pressure")->settings;
    CHECK(wall.particle_spacing == 0.0075);
    CHECK(wall.turbulence.model == TurbulenceModel::MixingLength);
    CHECK(wall.mps.gradient == GradientModel::Corrected);
    CHECK(wall.mps.wall_density == WallDensity::Fluid);
    CHECK(wall.mps.pressure_source == PressureSource::Density);
    CHECK(wall.output.pressure_probes == std::vector<Point2>{{3.22, 0.16}});

    const Settings& still = find_preset("hydrostatic")->settings;
    CHECK(still.scenario == Scenario::Hydrostatic);
    CHECK(still.geometry.column_height == 0.1);
    CHECK(still.geometry.column_width == 0.2);
    CHECK(still.geometry.tank_length == 0.2);
    CHECK(still.geometry.tank_height == 0.15);
    CHECK(still.particle_spacing == 0.005);
    CHECK(still.time.end == 1.0);
    CHECK(still.output.gauges == std::vector<double>{0.1});
    CHECK(still.mps.pressure_source == PressureSource::Mixed);
    CHECK(still.mps.gradient == GradientModel::Corrected);
    CHECK(still.mps.surface_pressure == SurfacePressure::Extrapolated);
}

TEST_CASE("params override the preset they are applied over", "[params]") {
    SECTION("preset and params") {
        const ParseResult r = parse_job(R"({"preset": "dam-break-paper",
            "params": {"kernel": "KF3", "time": {"end": 0.5, "dt": null},
                       "turbulence": {"model": "constant", "eddy_viscosity": 2e-4}}})",
                                        kLimits);
        INFO(all_errors(r));
        REQUIRE(r.ok());
        CHECK(r.preset == "dam-break-paper");
        CHECK(r.settings.mps.kernel == "KF3");
        CHECK(r.settings.time.end == 0.5);
        CHECK(!r.settings.time.dt.has_value());  // null clears the preset's fixed step
        CHECK(r.settings.turbulence.model == TurbulenceModel::Constant);
        CHECK(r.settings.turbulence.eddy_viscosity == 2e-4);
        CHECK(r.settings.particle_spacing == 0.016);  // untouched keys keep the preset's
        CHECK(r.settings.phases == PhaseSet::WaterAir);
    }
    SECTION("params without a preset start from dam-break") {
        const ParseResult r = parse_job(R"({"params": {"phases": "water-air"}})", kLimits);
        REQUIRE(r.ok());
        CHECK(r.preset == "dam-break");
        CHECK(r.settings.phases == PhaseSet::WaterAir);
    }
    SECTION("a bare params object") {
        const ParseResult r = parse_job(R"({"particle_spacing": 0.01, "threads": 2,
            "solver": {"kind": "cholmod", "max_iterations": 500.0},
            "stability": {"stop_when_unstable": false},
            "output": {"gauges": [0.1, 0.3], "frame_interval": 0}})",
                                        kLimits);
        INFO(all_errors(r));
        REQUIRE(r.ok());
        CHECK(r.preset == "dam-break");
        CHECK(r.settings.particle_spacing == 0.01);
        CHECK(r.settings.threads == 2);
        CHECK(r.settings.solver.kind == SolverKind::Cholmod);
        CHECK(r.settings.solver.max_iterations == 500);  // 500.0 is an integer
        CHECK(!r.settings.stability.stop_when_unstable);
        CHECK(r.settings.output.gauges == std::vector<double>{0.1, 0.3});
        CHECK(r.settings.output.frame_interval == 0.0);
        CHECK(r.settings.time.end == 1.0);
    }
    SECTION("an empty object is the default preset") {
        const ParseResult r = parse_job("{}", kLimits);
        REQUIRE(r.ok());
        CHECK(same_settings(r.settings, find_preset("dam-break")->settings));
    }
}

TEST_CASE("unknown keys are named, with a suggestion when one is close", "[params]") {
    SECTION("top level") {
        const ParseResult r = parse_job(R"({"kernal": "KF2"})", kLimits);
        REQUIRE(r.errors.size() == 1);
        CHECK(r.errors[0].field == "kernal");
        CHECK(contains(r.errors[0].message, "unknown"));
        CHECK(contains(r.errors[0].message, "did you mean \"kernel\""));
    }
    SECTION("nested") {
        const ParseResult r = parse_job(R"({"time": {"ends": 2}})", kLimits);
        REQUIRE(r.errors.size() == 1);
        CHECK(r.errors[0].field == "time.ends");
        CHECK(contains(r.errors[0].message, "did you mean \"time.end\""));
        CHECK(r.settings.time.end == 1.0);
    }
    SECTION("inside params") {
        const ParseResult r =
            parse_job(R"({"preset": "dam-break", "params": {"time": {"ends": 2}}})", kLimits);
        REQUIRE(r.errors.size() == 1);
        CHECK(r.errors[0].field == "time.ends");
    }
    SECTION("misspelt group, and a key in the wrong group") {
        const ParseResult r =
            parse_job(R"({"tmie": {"end": 2}, "courant": 0.1, "zzz": 1})", kLimits);
        REQUIRE(r.errors.size() == 3);
        CHECK(r.errors[0].field == "tmie");
        CHECK(contains(r.errors[0].message, "did you mean \"time\""));
        CHECK(r.errors[1].field == "courant");
        CHECK(contains(r.errors[1].message, "did you mean \"time.courant\""));
        CHECK(r.errors[2].field == "zzz");
        CHECK(!contains(r.errors[2].message, "did you mean"));
    }
    SECTION("dotted keys must be nested in JSON") {
        const ParseResult r = parse_job(R"({"time.end": 2})", kLimits);
        REQUIRE(r.errors.size() == 1);
        CHECK(r.errors[0].field == "time.end");
        CHECK(contains(r.errors[0].message, "nest"));
    }
    SECTION("parameters beside a preset belong in params") {
        const ParseResult r =
            parse_job(R"({"preset": "dam-break", "kernel": "KF2", "parms": {}})", kLimits);
        REQUIRE(r.errors.size() == 2);
        CHECK(r.errors[0].field == "kernel");
        CHECK(contains(r.errors[0].message, "params"));
        CHECK(r.errors[1].field == "parms");
        CHECK(contains(r.errors[1].message, "did you mean \"params\""));
    }
}

TEST_CASE("wrong types are named with what was given", "[params]") {
    auto single = [](const std::string& json) {
        const ParseResult r = parse_job(json, kLimits);
        INFO(json << "\n" << all_errors(r));
        REQUIRE(r.errors.size() == 1);
        return r.errors[0];
    };
    FieldError e = single(R"({"particle_spacing": "0.01"})");
    CHECK(e.field == "particle_spacing");
    CHECK(e.message == "must be a number, got string \"0.01\"");

    e = single(R"({"threads": 2.5})");
    CHECK(e.field == "threads");
    CHECK(contains(e.message, "must be an integer"));

    e = single(R"({"solver": {"max_iterations": 1e12}})");
    CHECK(e.field == "solver.max_iterations");

    e = single(R"({"stability": {"stop_when_unstable": 1}})");
    CHECK(e.field == "stability.stop_when_unstable");
    CHECK(contains(e.message, "true or false"));

    e = single(R"({"time": {"dt": "auto"}})");
    CHECK(e.field == "time.dt");
    CHECK(contains(e.message, "number or null"));

    e = single(R"({"time": {"end": null}})");
    CHECK(e.field == "time.end");
    CHECK(contains(e.message, "got null"));

    e = single(R"({"time": 5})");
    CHECK(e.field == "time");
    CHECK(contains(e.message, "must be an object"));

    e = single(R"({"output": {"gauges": [0.1, "x", 0.3]}})");
    CHECK(e.field == "output.gauges[1]");

    e = single(R"({"output": {"gauges": 0.1}})");
    CHECK(e.field == "output.gauges");
    CHECK(contains(e.message, "array"));

    e = single(R"({"output": {"pressure_probes": [[3.22, 0.16], [0.1]]}})");
    CHECK(e.field == "output.pressure_probes[1]");
    CHECK(contains(e.message, "[x, z]"));
    e = single(R"({"output": {"pressure_probes": {"x": 1}}})");
    CHECK(e.field == "output.pressure_probes");
    e = single(R"({"output": {"pressure_probes": [[0.5, 0.1], [9, 0.1]]}})");
    CHECK(e.field == "output.pressure_probes[1]");
    CHECK(contains(e.message, "outside the tank"));
    {
        const ParseResult bad = parse_job(
            R"({"output": {"pressure_probes": [[0.1, 0.1], "x", [1, "a"], [0.2, -1]]}})", kLimits);
        REQUIRE(bad.errors.size() == 2);  // the shapes first; ranges once every one parses
        CHECK(bad.errors[0].field == "output.pressure_probes[1]");
        CHECK(bad.errors[1].field == "output.pressure_probes[2]");
        const ParseResult good =
            parse_job(R"({"output": {"pressure_probes": [[0.584, 0.016], [0.3, 0]]}})", kLimits);
        REQUIRE(good.ok());
        CHECK(good.settings.output.pressure_probes ==
              std::vector<Point2>{{0.584, 0.016}, {0.3, 0}});
        CHECK(contains(settings_to_json(good.settings, -1),
                       "\"pressure_probes\":[[0.584,0.016],[0.3,0.0]]"));
    }

    e = single(R"({"params": [1]})");
    CHECK(e.field == "params");

    e = single("[1, 2]");
    CHECK(e.field == "");
    CHECK(contains(e.message, "object"));
}

TEST_CASE("bad enumeration values list the allowed ones", "[params]") {
    const ParseResult r = parse_job(R"({"scenario": "dambreak", "phases": "air",
        "kernel": "KF9", "turbulence": {"model": "k-epsilon"}, "solver": {"kind": 3},
        "mps": {"gradient": "smooth"}})",
                                    kLimits);
    REQUIRE(r.errors.size() == 6);
    REQUIRE(error_on(r, "mps.gradient"));
    CHECK(contains(error_on(r, "mps.gradient")->message, "\"standard\" or \"corrected\""));
    const FieldError* e = error_on(r, "scenario");
    REQUIRE(e);
    CHECK(contains(e->message, "\"dam-break\", \"hydrostatic\" or \"drop\""));
    CHECK(contains(e->message, "got string \"dambreak\""));
    REQUIRE(error_on(r, "phases"));
    CHECK(contains(error_on(r, "phases")->message, "\"water-air\""));
    REQUIRE(error_on(r, "kernel"));
    CHECK(contains(error_on(r, "kernel")->message, "\"KF1\""));
    CHECK(contains(error_on(r, "kernel")->message, "\"KF6\""));
    REQUIRE(error_on(r, "turbulence.model"));
    CHECK(contains(error_on(r, "turbulence.model")->message, "\"mixing-length\""));
    REQUIRE(error_on(r, "solver.kind"));
    CHECK(contains(error_on(r, "solver.kind")->message, "\"cholmod\""));
    CHECK(contains(error_on(r, "turbulence.model")->message, "\"laminar\""));
    // Bad values are not applied: the job keeps its base's, the dam-break preset's.
    CHECK(r.settings.scenario == Scenario::DamBreak);
    CHECK(r.settings.mps.kernel == find_preset("dam-break")->settings.mps.kernel);
}

TEST_CASE("the higher-order Laplacian needs a kernel with a positive Laplacian", "[params]") {
    const ParseResult bad =
        parse_job(R"({"kernel": "KF2", "mps": {"laplacian": "higher-order"}})", kLimits);
    REQUIRE(bad.errors.size() == 1);
    REQUIRE(error_on(bad, "mps.laplacian"));
    CHECK(contains(error_on(bad, "mps.laplacian")->message, "KF1 or KF3"));
    for (const char* kernel : {"KF1", "KF3"}) {
        INFO(kernel);
        const ParseResult good = parse_job(
            std::string(R"({"kernel": ")") + kernel + R"(", "mps": {"laplacian": "higher-order"}})",
            kLimits);
        CHECK(good.errors.empty());
        CHECK(good.settings.mps.laplacian == LaplacianModel::HigherOrder);
    }
    const ParseResult typo = parse_job(R"({"mps": {"laplacian": "HL"}})", kLimits);
    REQUIRE(error_on(typo, "mps.laplacian"));
    CHECK(contains(error_on(typo, "mps.laplacian")->message, "\"standard\" or \"higher-order\""));
}

TEST_CASE("the extrapolated surface pressure needs the corrected gradient", "[params]") {
    const ParseResult bad = parse_job(
        R"({"mps": {"surface_pressure": "extrapolated", "gradient": "standard"}})", kLimits);
    REQUIRE(bad.errors.size() == 1);
    REQUIRE(error_on(bad, "mps.surface_pressure"));
    CHECK(contains(error_on(bad, "mps.surface_pressure")->message, "mps.gradient"));
    const ParseResult good = parse_job(
        R"({"mps": {"surface_pressure": "extrapolated", "gradient": "corrected"}})", kLimits);
    CHECK(good.errors.empty());
    const ParseResult typo = parse_job(R"({"mps": {"surface_pressure": "ghost"}})", kLimits);
    REQUIRE(error_on(typo, "mps.surface_pressure"));
    CHECK(
        contains(error_on(typo, "mps.surface_pressure")->message, "\"zero\" or \"extrapolated\""));
}

TEST_CASE("every enumeration value reads and writes back", "[params]") {
    const std::vector<std::pair<std::string, std::vector<std::string>>> enums = {
        {"scenario", {"dam-break", "hydrostatic"}},
        {"phases", {"water", "water-air"}},
        {"kernel", {"KF1", "KF2", "KF3", "KF4", "KF5", "KF6"}},
        {"turbulence.model", {"none", "laminar", "constant", "mixing-length", "smagorinsky"}},
        {"solver.kind", {"cg", "cholmod", "jacobi-sweeps"}},
        {"mps.interface", {"smoothed", "harmonic"}},
        {"mps.wall_density", {"water", "fluid"}},
        {"fluid.interface_viscosity", {"dynamic", "kinematic"}},
        {"mps.interface_force", {"gradient", "reaction"}},
        {"mps.pressure_source", {"density", "mixed"}},
        {"mps.gradient", {"standard", "corrected"}},
        {"mps.laplacian", {"standard", "higher-order"}},
        {"mps.surface_pressure", {"zero", "extrapolated"}},
        {"mps.anti_clustering", {"none", "collision", "dynamic-stabilization"}},
        {"mps.shifting", {"none", "air", "all"}},
        {"time.viscous_scheme", {"auto", "explicit", "implicit"}},
    };
    for (const auto& [key, values] : enums) {
        for (const std::string& value : values) {
            INFO(key << " = " << value);
            // (the extrapolated surface pressure needs the corrected gradient, the
            // higher-order Laplacian KF1 or KF3)
            const ParseResult r =
                resolve_cli(CliSource::Preset, "dam-break",
                            {"mps.gradient=corrected", "kernel=KF1", key + "=" + value}, kLimits);
            CHECK(error_on(r, key) == nullptr);
            const std::string leaf = key.substr(key.rfind('.') + 1);
            CHECK(contains(settings_to_json(r.settings, -1), "\"" + leaf + "\":\"" + value + "\""));
        }
    }
}

TEST_CASE("several errors are all reported, in document order", "[params]") {
    const ParseResult r = parse_job(R"({"preset": "dam-break", "params": {
        "kernel": "KF0", "time": {"end": "long", "courrant": 0.1},
        "output": {"gauges": [true]}, "threads": -1.5, "geometry": {"column_width": 0.12}}})",
                                    kLimits);
    INFO(all_errors(r));
    REQUIRE(r.errors.size() == 5);
    CHECK(r.errors[0].field == "kernel");
    CHECK(r.errors[1].field == "time.end");
    CHECK(r.errors[2].field == "time.courrant");
    CHECK(r.errors[3].field == "output.gauges[0]");
    CHECK(r.errors[4].field == "threads");
    // The good value is still applied.
    CHECK(r.settings.geometry.column_width == 0.12);
    CHECK(r.preset == "dam-break");
}

TEST_CASE("keys given twice are rejected", "[params]") {
    const ParseResult r =
        parse_job(R"({"params": {"time": {"end": 1, "end": 2}}, "preset": "dam-break"})", kLimits);
    REQUIRE(r.errors.size() == 1);
    CHECK(r.errors[0].field == "time.end");
    CHECK(contains(r.errors[0].message, "more than once"));
}

TEST_CASE("malformed JSON gives one error with the parser's position", "[params]") {
    for (const std::string text :
         {R"({"kernel": })", "", "{\"time\": {\"end\": 1}", "{'a': 1}", "{\"a\": 1e400}"}) {
        INFO(text);
        const ParseResult r = parse_job(text, kLimits);
        REQUIRE(r.errors.size() == 1);
        CHECK(r.syntax_error);
        CHECK(r.errors[0].field == "");
        CHECK(contains(r.errors[0].message, "malformed JSON"));
    }
    const ParseResult r = parse_job("{\n  \"kernel\": ,\n}", kLimits);
    CHECK(contains(r.errors[0].message, "line 2"));
    CHECK(contains(r.errors[0].message, "column"));
    CHECK(!parse_job("{\"kernel\": 1}", kLimits).syntax_error);  // valid JSON, bad value
}

TEST_CASE("an unknown preset is named with the known ones", "[params]") {
    const ParseResult r =
        parse_job(R"({"preset": "dam-brake", "params": {"time": {"end": 2}}})", kLimits);
    REQUIRE(r.errors.size() == 1);
    CHECK(r.errors[0].field == "preset");
    CHECK(contains(r.errors[0].message, "did you mean \"dam-break\""));
    CHECK(contains(r.errors[0].message, preset_names()));
    CHECK(r.settings.time.end == 2.0);  // params are still checked and applied

    const ParseResult wrong_type = parse_job(R"({"preset": 3})", kLimits);
    REQUIRE(wrong_type.errors.size() == 1);
    CHECK(wrong_type.errors[0].field == "preset");

    const ParseResult cli = resolve_cli(CliSource::Preset, "nope", {}, kLimits);
    REQUIRE(cli.errors.size() == 1);
    CHECK(cli.errors[0].field == "preset");
}

TEST_CASE("range errors come from Simulation::validate", "[params]") {
    const ParseResult r = parse_job(R"({"particle_spacing": -0.01})", kLimits);
    CHECK(error_on(r, "particle_spacing"));
    CHECK(!r.syntax_error);

    Limits tiny;
    tiny.max_particles = 10;
    CHECK(!parse_job("{}", tiny).ok());
    CHECK(!resolve_cli(CliSource::Preset, "dam-break", {}, tiny).ok());
}

TEST_CASE("settings_to_json round-trips exactly", "[params]") {
    for (const Preset& p : presets()) {
        INFO(p.name);
        const ParseResult r = parse_job(settings_to_json(p.settings), kLimits);
        INFO(all_errors(r));
        CHECK(r.ok());
        CHECK(same_settings(r.settings, p.settings));
    }

    // Awkward doubles, every enum value changed, both optionals set.
    Settings s;
    s.scenario = Scenario::Hydrostatic;
    s.particle_spacing = 0.1 + 0.2;  // 0.30000000000000004
    s.phases = PhaseSet::WaterAir;
    s.threads = 3;
    s.mps.kernel = "KF5";
    s.geometry.column_width = 1.0 / 3.0;
    s.geometry.column_height = std::nextafter(0.292, 1.0);
    s.fluid.gravity = 9.80665;
    s.fluid.water_viscosity = 1.0034e-6;
    s.turbulence.model = TurbulenceModel::Smagorinsky;
    s.surface_tension.sigma = 0.0728;
    s.mps.compressibility = 4.5e-10;
    s.mps.clamp_negative_pressure = false;
    s.solver.kind = SolverKind::Cholmod;
    s.mps.interface = InterfaceModel::Harmonic;
    s.mps.wall_density = WallDensity::Water;
    s.mps.pressure_source = PressureSource::Mixed;
    s.mps.density_weight = 1.0 / 7.0;
    s.mps.gradient = GradientModel::Corrected;
    s.mps.surface_pressure = SurfacePressure::Extrapolated;
    s.mps.anti_clustering = AntiClustering::Collision;
    s.mps.stabilization_distance = 0.7;
    s.mps.shifting = Shifting::All;
    s.mps.shifting_coefficient = 1.5;
    s.solver.sweeps = 7;
    s.time.acceleration_number = 0.3;
    s.time.viscous_scheme = ViscousScheme::Explicit;
    s.output.checkpoint_interval = 12.5;
    s.solver.tolerance = 1e-300;
    s.solver.max_iterations = 123456;
    s.time.dt = 2.5e-4;
    s.time.dt_max = 1e-3;
    s.time.end = 0.7 * 3.0;  // 2.0999999999999996
    s.stability.stop_when_unstable = false;
    s.output.gauges = {};
    const std::string text = settings_to_json(s);
    const ParseResult r = parse_job(text, kLimits);
    // No structural error: whatever is reported is validate's opinion of the ranges.
    const std::vector<FieldError> ranges = Simulation::validate(s, kLimits);
    REQUIRE(r.errors.size() == ranges.size());
    const Settings& back = r.settings;
    CHECK(same_settings(back, s));
    CHECK(settings_to_json(back) == text);
    CHECK(settings_to_json(back, -1) == settings_to_json(s, -1));
}

TEST_CASE("settings_to_json writes every key, nested, dt null when absent", "[params]") {
    const std::string text = settings_to_json(Settings{}, -1);
    for (const std::string& key : param_keys()) {
        const std::string leaf = key.substr(key.rfind('.') + 1);
        INFO(key);
        CHECK(contains(text, "\"" + leaf + "\":"));
    }
    CHECK(contains(text, "\"time\":{\"end\":1.0,\"dt\":null,"));
    CHECK(contains(text, "\"dt_max\":null"));
    CHECK(contains(text, "\"kernel\":\"KF1\""));
    CHECK(contains(text, "\"gauges\":[0.08,0.2,0.32,0.44]"));
    CHECK(text.rfind("{\"scenario\":\"dam-break\",\"particle_spacing\":0.0073,", 0) == 0);
    CHECK(param_keys().size() == 61);
}

TEST_CASE("mps-run --set overrides", "[params][cli]") {
    SECTION("numbers, strings, arrays, null, booleans") {
        const ParseResult r =
            resolve_cli(CliSource::Preset, "dam-break-paper",
                        {"time.end=0.5", "kernel=KF6", "output.gauges=[0.1,0.2]", "time.dt=null",
                         "phases=water", "stability.stop_when_unstable=false",
                         "scenario=\"dam-break\"", "solver.kind=cholmod", "threads=2"},
                        kLimits);
        INFO(all_errors(r));
        REQUIRE(r.ok());
        CHECK(r.preset == "dam-break-paper");
        CHECK(r.settings.time.end == 0.5);
        CHECK(r.settings.mps.kernel == "KF6");
        CHECK(r.settings.output.gauges == std::vector<double>{0.1, 0.2});
        CHECK(!r.settings.time.dt.has_value());
        CHECK(r.settings.phases == PhaseSet::Water);
        CHECK(!r.settings.stability.stop_when_unstable);
        CHECK(r.settings.solver.kind == SolverKind::Cholmod);
        CHECK(r.settings.threads == 2);
        CHECK(r.settings.particle_spacing == 0.016);
    }
    SECTION("a later override wins; a whole group may be set") {
        const ParseResult r = resolve_cli(
            CliSource::Preset, "dam-break",
            {"time.end=0.5", "time.end=0.25", R"(time={"dt":0.001,"courant":0.1})"}, kLimits);
        REQUIRE(r.ok());
        CHECK(r.settings.time.end == 0.25);
        CHECK(r.settings.time.dt == 0.001);
        CHECK(r.settings.time.courant == 0.1);
    }
    SECTION("errors name the key") {
        const ParseResult r =
            resolve_cli(CliSource::Preset, "dam-break",
                        {"time.end", "=3", "time.ends=1", "time.end=soon", "kernel=KF7",
                         "time..end=1", "output.gauges=[0.1,\"a\"]"},
                        kLimits);
        INFO(all_errors(r));
        REQUIRE(r.errors.size() == 7);
        CHECK(r.errors[0].field == "time.end");
        CHECK(contains(r.errors[0].message, "key=value"));
        CHECK(r.errors[1].field == "=3");
        CHECK(r.errors[2].field == "time.ends");
        CHECK(contains(r.errors[2].message, "did you mean \"time.end\""));
        CHECK(r.errors[3].field == "time.end");
        CHECK(r.errors[3].message == "must be a number, got string \"soon\"");
        CHECK(r.errors[4].field == "kernel");
        CHECK(r.errors[5].field == "time..end");
        CHECK(r.errors[6].field == "output.gauges[1]");
    }
    SECTION("over a params file") {
        const ParseResult r = resolve_cli(
            CliSource::JsonText, R"({"preset": "hydrostatic", "params": {"time": {"end": 2}}})",
            {"particle_spacing=0.004"}, kLimits);
        REQUIRE(r.ok());
        CHECK(r.preset == "hydrostatic");
        CHECK(r.settings.time.end == 2.0);
        CHECK(r.settings.particle_spacing == 0.004);
        CHECK(r.settings.scenario == Scenario::Hydrostatic);

        const ParseResult written =
            resolve_cli(CliSource::JsonText, settings_to_json(r.settings), {}, kLimits);
        REQUIRE(written.ok());
        CHECK(same_settings(written.settings, r.settings));
    }
    SECTION("a malformed params file stops before the overrides") {
        const ParseResult r = resolve_cli(CliSource::JsonText, "{", {"time.ends=1"}, kLimits);
        REQUIRE(r.errors.size() == 1);
        CHECK(r.syntax_error);
        CHECK(r.errors[0].field == "");
    }
}

TEST_CASE("result_to_json writes the result.json of docs/api.md", "[params][result]") {
    RunResult r;
    r.stable = true;
    r.stable_until = 1.0;
    r.sim_time = 1.0;
    r.steps = 812;
    r.particles.water = 800;
    r.particles.air = 0;
    r.particles.wall = 120;
    r.particles.dummy = 130;
    r.wall_time_s = 2.5;
    r.particle_steps_per_s = 341040.0;
    r.frames = 51;
    r.max_courant = 0.2;
    r.viscous_iterations_per_step = 7.5;
    r.mean_free_surface_count = 42.5;
    r.lattice = {6.539697, 6.539697, 6.539697, 1.388351};
    r.profile.solve = 1.25;
    std::string text = result_to_json(r, -1);
    CHECK(text.rfind(R"({"stable":true,"stable_until":1.0,"instability_reason":null,)"
                     R"("cancelled":false,"stopped":null,"sim_time":1.0,"steps":812,)"
                     R"("particles":{"water":800,"air":0,"wall":120,"dummy":130},)",
                     0) == 0);
    for (const char* key :
         {"\"wall_time_s\":2.5", "\"particle_steps_per_s\":341040.0", "\"frames\":51",
          "\"limit_violations\":0", "\"max_courant\":0.2", "\"mean_free_surface_count\":42.5",
          "\"viscous_iterations_per_step\":7.5", "\"front_error\":null",
          "\"lattice\":{\"n0_number_density\":6.539697,", "\"lambda\":1.388351}",
          "\"profile\":{\"neighbours\":0.0,", "\"solve\":1.25", "\"checks\":0.0}}"}) {
        INFO(key);
        CHECK(contains(text, key));
    }

    r.stable = false;
    r.instability_reason = "energy grew by more than 10 %";
    r.front_error = 0.104;
    r.max_courant = std::nan("");
    text = result_to_json(r);
    CHECK(contains(text, "\"instability_reason\": \"energy grew by more than 10 %\""));
    CHECK(contains(text, "\"front_error\": 0.104"));
    CHECK(contains(text, "\"max_courant\": null"));
}

TEST_CASE("presets, errors and schema as JSON", "[params]") {
    const std::string list = presets_to_json(-1);
    CHECK(list.rfind("[{\"name\":\"dam-break\",\"description\":\"", 0) == 0);
    for (const Preset& p : presets()) CHECK(contains(list, "\"name\":\"" + p.name + "\""));
    CHECK(contains(list, "\"params\":{\"scenario\":\"hydrostatic\""));

    CHECK(errors_to_json({}, -1) == "[]");
    CHECK(errors_to_json({{"time.end", "must be \"a\" number"}, {"", "x"}}, -1) ==
          R"([{"field":"time.end","message":"must be \"a\" number"},{"field":"","message":"x"}])");

    const std::string schema = params_schema_json(-1);
    CHECK(contains(schema, "\"additionalProperties\":false"));
    CHECK(contains(schema,
                   "\"kernel\":{\"type\":\"string\",\"enum\":[\"KF1\",\"KF2\",\"KF3\","
                   "\"KF4\",\"KF5\",\"KF6\"],\"default\":\"KF1\"}"));
    CHECK(contains(schema, "\"dt\":{\"type\":\"number\",\"nullable\":true,\"default\":null}"));
    CHECK(contains(schema, "\"gauges\":{\"type\":\"array\",\"items\":{\"type\":\"number\"}"));
}

namespace {
// A page of docs/, found from this file's path (absolute in CMake builds).
std::string read_doc(const std::string& name) {
    std::string path = __FILE__;
    path = path.substr(0, path.rfind("tests/")) + "docs/" + name;
    std::ifstream in(path);
    INFO(path);
    REQUIRE(in.good());
    std::stringstream buffer;
    buffer << in.rdbuf();
    return buffer.str();
}
}  // namespace

TEST_CASE("docs/parameters.md documents every key", "[params][docs]") {
    const std::string doc = read_doc("parameters.md");
    for (const std::string& key : param_keys()) {
        INFO(key);
        CHECK(contains(doc, "| `" + key + "`"));
    }
    for (const Preset& p : presets()) CHECK(contains(doc, "`" + p.name + "`"));
}

TEST_CASE("docs/api.md documents every statistics column with its unit, in order",
          "[params][docs]") {
    const std::string doc = read_doc("api.md");
    std::size_t last = 0;
    for (const StatsColumn& c : stats_columns()) {
        INFO(c.name);
        const std::string row =
            "| `" + std::string(c.name) + "` | " + (*c.unit ? c.unit : "-") + " | ";
        const std::size_t at = doc.find(row);
        CHECK(at != std::string::npos);
        CHECK(at >= last);
        last = at;
    }
}

TEST_CASE("a job's priority: an integer in [-100, 100] beside preset and params", "[params]") {
    const Limits limits;
    ParseResult r = parse_job(R"({"preset": "dam-break", "priority": 7})", limits);
    CHECK(r.ok());
    CHECK(r.priority == 7);
    r = parse_job(R"({"params": {"time": {"end": 0.1}}, "priority": -100})", limits);
    CHECK(r.ok());
    CHECK(r.priority == -100);
    CHECK(parse_job(R"({"preset": "dam-break"})", limits).priority == 0);
    for (const char* bad :
         {R"({"priority": 101})", R"({"priority": "high"})", R"({"priority": 1.5})",
          R"({"preset": "dam-break", "priority": null})"}) {
        INFO(bad);
        r = parse_job(bad, limits);
        REQUIRE(r.errors.size() == 1);
        CHECK(r.errors[0].field == "priority");
        CHECK(r.errors[0].message.find("[-100, 100]") != std::string::npos);
    }
}
