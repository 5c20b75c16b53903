// jobs/params.hpp: the parameter layer (jobs layer). Presets; reading a job's JSON, or
// mps-run's PRESET|PARAMS.json and --set arguments, into mps::Settings with every bad
// field named; and every JSON text the project writes (params.json, result.json, the
// preset list, error lists, the params schema).
//
// jobs/json_codec.cpp (the only translation unit that includes nlohmann/json) implements
// it; this header does
// not, so its callers deal in std::string JSON texts and plain structs.
//
//   mps::jobs::ParseResult r = mps::jobs::parse_job(body, limits);
//   if (!r.ok()) reply(r.syntax_error ? 400 : 422, errors_to_json(r.errors));
//   write("params.json", settings_to_json(r.settings));
//
// Parameter keys are the ones in the comments of engine/settings.hpp: nested objects in
// JSON ({"time": {"end": 0.5}}), dotted names in errors and --set ("time.end").
// docs/parameters.md lists them with their types, units and ranges.
#pragma once

#include <string>
#include <vector>

#include "engine/settings.hpp"
#include "jobs/presets.hpp"
#include "jobs/run_result.hpp"

namespace mps::jobs {

// ---- Parsing -----------------------------------------------------------------------

struct ParseResult {
    // The resolved settings. When !ok() this is a best effort: every value that was
    // given correctly is applied, every bad one left at the preset's value.
    Settings settings;
    // The preset the params were applied over (kDefaultPreset when none was named).
    std::string preset;
    // Every problem found: structural ones (unknown keys, wrong types, bad enum values,
    // duplicate keys) in document order, then Simulation::validate's range and size
    // errors (except on fields that already have a structural error).
    std::vector<FieldError> errors;
    // True when the text is not JSON at all (a single error with field ""); an HTTP
    // server answers 400 for this and 422 for the other errors.
    bool syntax_error = false;
    // A job body's "priority" (beside "preset" and "params"): -100..100, 0 by default; a
    // higher one is run first (docs/api.md).
    int priority = 0;

    bool ok() const { return errors.empty(); }
};

// A job body: either {"preset": NAME, "params": {...}} (both keys optional; params
// override the preset, which defaults to kDefaultPreset), or a bare params object
// applied over kDefaultPreset (a params.json written by settings_to_json is one).
// Unknown keys are rejected, with a "did you mean" when a known key is close. A null
// time.dt / time.dt_max clears the preset's value (Courant-limited step, no cap).
// Ends with Simulation::validate(settings, limits).
ParseResult parse_job(const std::string& json_text, const Limits& limits);

// What mps-run's first argument turned out to be.
enum class CliSource {
    Preset,    // text is a preset name
    JsonText,  // text is the contents of a params file (any shape parse_job accepts)
};

// mps-run PARAMS.json|PRESET [--set key=value ...]: resolves the source, then applies
// each override in order (a later one wins), then validates once. An override is
// "dotted.key=value"; value is read as JSON when it parses as JSON (0.5, null, true,
// [0.1,0.2], "text"), otherwise as a plain string (kernel=KF6, phases=water-air).
// A group may be set whole: time={"end":0.5,"dt":null}.
// Errors name the dotted key; a malformed override (no '=', empty key) names the
// whole argument. A malformed JSON source sets syntax_error and stops there.
// validate false: the structural errors only (the base of a study, whose combinations are
// validated one by one).
ParseResult resolve_cli(CliSource kind, const std::string& text,
                        const std::vector<std::string>& set_overrides, const Limits& limits,
                        bool validate = true);

// ---- Writing JSON ------------------------------------------------------------------
// indent as in nlohmann::json::dump: spaces per level, or -1 for one compact line.

// The fully resolved params object: every key, nested, in settings.hpp order; time.dt
// and time.dt_max null when absent. Doubles are written exactly (shortest text that
// reads back to the same double), so parse_job(settings_to_json(s)).settings == s.
std::string settings_to_json(const Settings& s, int indent = 2);

// result.json (docs/api.md): stable, stable_until, instability_reason (null when
// stable), cancelled, stopped (the limit that stopped the run, else null), sim_time,
// steps, particles {water, air, wall, dummy}, wall_time_s, particle_steps_per_s, frames,
// limit_violations, max_courant, max_viscous_substeps, mean_free_surface_count,
// front_error (null when absent), young_laplace {sigma_over_r, interior_pressure}
// (scenario drop with surface tension, else null), lattice {n0_number_density,
// n0_gradient, n0_laplacian, lambda}, profile {neighbours, viscosity, collision,
// number_density, assemble, solve, correct, checks} (seconds). Non-finite numbers are
// written as null.
std::string result_to_json(const RunResult& r, int indent = 2);

// GET /api/presets: [{"name", "description", "params": settings_to_json object}, ...].
std::string presets_to_json(int indent = 2);

// [{"field": ..., "message": ...}, ...]
std::string errors_to_json(const std::vector<FieldError>& errors, int indent = 2);

// An OpenAPI 3.0 schema object of the params object: every key with its type, enum
// values and default, additionalProperties false (time.dt and time.dt_max nullable).
// For the OpenAPI document. Ranges are not in it (Simulation::validate owns them).
std::string params_schema_json(int indent = 2);
// An OpenAPI 3.0 schema object of a statistics page (GET .../stats), one property a
// column of engine/stats_row.hpp's table with its unit and description.
std::string stats_page_schema_json();

// Every parameter key, dotted, in settings.hpp order ("scenario", ..., "output.gauges").
std::vector<std::string> param_keys();

}  // namespace mps::jobs
