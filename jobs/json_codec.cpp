// jobs/json_codec.cpp: every JSON text of the project (jobs layer), for the JSON-free
// headers that declare them: params.hpp (reading a job's parameters, params.json,
// result.json, the params and stats schemas), study.hpp (a study's body, its expansion
// and its bodies), bodies.hpp (the API's other bodies). The house rule keeps
// nlohmann/json in one translation unit: this one; what is not JSON text lives elsewhere
// (presets.cpp, suggest.cpp, study.cpp, the OpenAPI document in server/openapi.json).
//
// One table, fields(), drives reading, writing and the schema: each row is a dotted key,
// its type, and how to reach the member of Settings. A new parameter in settings.hpp is
// one new row here and one in docs/parameters.md.
#include "jobs/params.hpp"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <functional>
#include <optional>
#include <set>
#include <utility>

#include <nlohmann/json.hpp>

#include "engine/kernels/kernels.hpp"
#include "engine/simulation.hpp"
#include "jobs/bodies.hpp"
#include "jobs/mpsf.hpp"
#include "jobs/stats_csv.hpp"
#include "jobs/storage.hpp"
#include "jobs/study.hpp"
#include "jobs/suggest.hpp"

namespace mps::jobs {
namespace {

// Ordered, so that written files follow settings.hpp and errors follow the document.
using Json = nlohmann::ordered_json;
using Errors = std::vector<FieldError>;

// ---- Bounds on what a request can cost ---------------------------------------------
// Parsing and validating a body costs time and memory in proportion to its size (at most
// the server's --max-body), never more: nesting is capped before the parser runs, "did
// you mean" is looked up for short keys only, and the errors reported are capped.

constexpr int kMaxDepth = 32;               // objects and arrays nested in a body
constexpr std::size_t kMaxErrors = 50;      // errors reported; one more says how many more
constexpr std::size_t kMaxSuggestKey = 64;  // longer keys get no suggestion
constexpr std::size_t kMaxFieldText = 128;  // an error's field name is cut beyond this
constexpr std::size_t kMaxMessageText = 400;

// The deepest nesting of objects and arrays in a JSON text (strings skipped).
int nesting_depth(const std::string& text) {
    int depth = 0, deepest = 0;
    bool in_string = false, escaped = false;
    for (const char c : text) {
        if (in_string) {
            if (escaped)
                escaped = false;
            else if (c == '\\')
                escaped = true;
            else if (c == '"')
                in_string = false;
            continue;
        }
        if (c == '"')
            in_string = true;
        else if (c == '{' || c == '[')
            deepest = std::max(deepest, ++depth);
        else if (c == '}' || c == ']')
            --depth;
    }
    return deepest;
}

std::string cut(const std::string& s, std::size_t n) {
    return s.size() <= n ? s : s.substr(0, n) + "...";
}

// At most kMaxErrors errors, each of bounded size; the rest counted in one more.
void bound_errors(Errors& errors) {
    for (FieldError& e : errors) {
        e.field = cut(e.field, kMaxFieldText);
        e.message = cut(e.message, kMaxMessageText);
    }
    if (errors.size() > kMaxErrors) {
        const std::size_t more = errors.size() - kMaxErrors;
        errors.resize(kMaxErrors);
        errors.push_back({"", "... and " + std::to_string(more) + " more errors not listed"});
    }
}

// ---- Text helpers ------------------------------------------------------------------

// Dumps any value; bytes that are not UTF-8 (possible in --set strings) are replaced.
std::string dump(const Json& j, int indent) {
    return j.dump(indent, ' ', false, Json::error_handler_t::replace);
}

std::string json_quote(const std::string& s) {
    return dump(Json(s), -1);
}

// What a value is, for "got ..." in messages: `string "abc"`, `number 2.5`, `null`.
std::string describe(const Json& v) {
    switch (v.type()) {
    case Json::value_t::null: return "null";
    case Json::value_t::boolean: return v.get<bool>() ? "boolean true" : "boolean false";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float: return "number " + dump(v, -1);
    case Json::value_t::string: {
        std::string s = v.get<std::string>();
        if (s.size() > 40) s = s.substr(0, 40) + "...";
        return "string " + json_quote(s);
    }
    case Json::value_t::array: return "an array";
    case Json::value_t::object: return "an object";
    default: return v.type_name();
    }
}

// "\"a\", \"b\" or \"c\""
std::string alternatives(const std::vector<std::string>& choices) {
    std::string s;
    for (std::size_t i = 0; i < choices.size(); ++i) {
        if (i > 0) s += (i + 1 == choices.size()) ? " or " : ", ";
        s += json_quote(choices[i]);
    }
    return s;
}

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> parts;
    std::size_t start = 0;
    for (std::size_t i = 0; i <= s.size(); ++i) {
        if (i == s.size() || s[i] == sep) {
            parts.push_back(s.substr(start, i - start));
            start = i + 1;
        }
    }
    return parts;
}

// ---- Enumerations ------------------------------------------------------------------

template <class E>
struct Name {
    E value;
    const char* text;
};

constexpr std::array<Name<Scenario>, 3> kScenarios{{
    {Scenario::DamBreak, "dam-break"},
    {Scenario::Hydrostatic, "hydrostatic"},
    {Scenario::Drop, "drop"},
}};
constexpr std::array<Name<PhaseSet>, 2> kPhaseSets{{
    {PhaseSet::Water, "water"},
    {PhaseSet::WaterAir, "water-air"},
}};
constexpr std::array<Name<TurbulenceModel>, 5> kTurbulenceModels{{
    {TurbulenceModel::None, "none"},
    {TurbulenceModel::Laminar, "laminar"},
    {TurbulenceModel::Constant, "constant"},
    {TurbulenceModel::MixingLength, "mixing-length"},
    {TurbulenceModel::Smagorinsky, "smagorinsky"},
}};
constexpr std::array<Name<SolverKind>, 3> kSolverKinds{{
    {SolverKind::ConjugateGradient, "cg"},
    {SolverKind::Cholmod, "cholmod"},
    {SolverKind::JacobiSweeps, "jacobi-sweeps"},
}};
constexpr std::array<Name<InterfaceModel>, 2> kInterfaceModels{{
    {InterfaceModel::Smoothed, "smoothed"},
    {InterfaceModel::Harmonic, "harmonic"},
}};
constexpr std::array<Name<WallDensity>, 2> kWallDensities{{
    {WallDensity::Water, "water"},
    {WallDensity::Fluid, "fluid"},
}};
constexpr std::array<Name<InterfaceViscosity>, 2> kInterfaceViscosities{{
    {InterfaceViscosity::Dynamic, "dynamic"},
    {InterfaceViscosity::Kinematic, "kinematic"},
}};
constexpr std::array<Name<InterfaceForce>, 2> kInterfaceForces{{
    {InterfaceForce::Gradient, "gradient"},
    {InterfaceForce::Reaction, "reaction"},
}};
constexpr std::array<Name<PressureSource>, 2> kPressureSources{{
    {PressureSource::Density, "density"},
    {PressureSource::Mixed, "mixed"},
}};
constexpr std::array<Name<GradientModel>, 2> kGradientModels{{
    {GradientModel::Standard, "standard"},
    {GradientModel::Corrected, "corrected"},
}};
constexpr std::array<Name<LaplacianModel>, 2> kLaplacianModels{{
    {LaplacianModel::Standard, "standard"},
    {LaplacianModel::HigherOrder, "higher-order"},
}};
constexpr std::array<Name<SurfacePressure>, 2> kSurfacePressures{{
    {SurfacePressure::Zero, "zero"},
    {SurfacePressure::Extrapolated, "extrapolated"},
}};
constexpr std::array<Name<AntiClustering>, 3> kAntiClustering{{
    {AntiClustering::None, "none"},
    {AntiClustering::Collision, "collision"},
    {AntiClustering::DynamicStabilization, "dynamic-stabilization"},
}};
constexpr std::array<Name<Shifting>, 3> kShifting{{
    {Shifting::None, "none"},
    {Shifting::Air, "air"},
    {Shifting::All, "all"},
}};
constexpr std::array<Name<ViscousScheme>, 3> kViscousSchemes{{
    {ViscousScheme::Auto, "auto"},
    {ViscousScheme::Explicit, "explicit"},
    {ViscousScheme::Implicit, "implicit"},
}};

// Each table lists every enumerator in declaration order, up to the last one declared
// today; an enumerator inserted in settings.hpp breaks this until it is named here (one
// appended after the last is not caught: the enums carry no count).
template <class E, std::size_t N>
constexpr bool complete(const std::array<Name<E>, N>& names, E last) {
    for (std::size_t i = 0; i < N; ++i)
        if (static_cast<std::size_t>(names[i].value) != i) return false;
    return static_cast<std::size_t>(last) + 1 == N;
}
static_assert(complete(kScenarios, Scenario::Drop));
static_assert(complete(kPhaseSets, PhaseSet::WaterAir));
static_assert(complete(kTurbulenceModels, TurbulenceModel::Smagorinsky));
static_assert(complete(kSolverKinds, SolverKind::JacobiSweeps));
static_assert(complete(kInterfaceModels, InterfaceModel::Harmonic));
static_assert(complete(kWallDensities, WallDensity::Fluid));
static_assert(complete(kInterfaceViscosities, InterfaceViscosity::Kinematic));
static_assert(complete(kInterfaceForces, InterfaceForce::Reaction));
static_assert(complete(kPressureSources, PressureSource::Mixed));
static_assert(complete(kGradientModels, GradientModel::Corrected));
static_assert(complete(kLaplacianModels, LaplacianModel::HigherOrder));
static_assert(complete(kSurfacePressures, SurfacePressure::Extrapolated));
static_assert(complete(kAntiClustering, AntiClustering::DynamicStabilization));
static_assert(complete(kShifting, Shifting::All));
static_assert(complete(kViscousSchemes, ViscousScheme::Implicit));

template <class E, std::size_t N>
std::vector<std::string> texts(const std::array<Name<E>, N>& names) {
    std::vector<std::string> out;
    for (const auto& n : names) out.push_back(n.text);
    return out;
}

template <class E, std::size_t N>
std::string text_of(const std::array<Name<E>, N>& names, E value) {
    for (const auto& n : names)
        if (n.value == value) return n.text;
    return "?";  // unreachable while the tables list every enumerator
}

template <class E, std::size_t N>
E value_of(const std::array<Name<E>, N>& names, const std::string& text) {
    for (const auto& n : names)
        if (text == n.text) return n.value;
    return names[0].value;  // unreachable: text was checked against texts(names)
}

std::vector<std::string> kernel_choices() {
    std::vector<std::string> out;
    for (const Kernel& k : kernels()) out.push_back(k.id);
    return out;
}

// ---- Reading one value -------------------------------------------------------------
// Each returns the value, or nothing after adding an error naming `key`.

std::optional<double> read_number(const Json& v, const std::string& key, Errors& errors) {
    if (!v.is_number()) {
        errors.push_back({key, "must be a number, got " + describe(v)});
        return std::nullopt;
    }
    return v.get<double>();
}

// The outer optional is "read correctly", the inner one the value (null: absent).
std::optional<std::optional<double>> read_number_or_null(const Json& v, const std::string& key,
                                                         Errors& errors) {
    if (v.is_null()) return std::optional<double>();
    if (!v.is_number()) {
        errors.push_back({key, "must be a number or null, got " + describe(v)});
        return std::nullopt;
    }
    return std::optional<double>(v.get<double>());
}

// Any JSON number with no fractional part that fits an int (2 and 2.0 alike).
std::optional<int> read_integer(const Json& v, const std::string& key, Errors& errors) {
    bool fits = false;
    long long value = 0;
    if (v.is_number_unsigned()) {
        const auto u = v.get<unsigned long long>();
        fits = u <= static_cast<unsigned long long>(INT_MAX);
        value = static_cast<long long>(fits ? u : 0);
    } else if (v.is_number_integer()) {
        value = v.get<long long>();
        fits = value >= INT_MIN && value <= INT_MAX;
    } else if (v.is_number_float()) {
        const double d = v.get<double>();
        if (std::floor(d) != d) {
            errors.push_back({key, "must be an integer, got " + describe(v)});
            return std::nullopt;
        }
        fits = d >= INT_MIN && d <= INT_MAX;
        value = fits ? static_cast<long long>(d) : 0;
    } else {
        errors.push_back({key, "must be an integer, got " + describe(v)});
        return std::nullopt;
    }
    if (!fits) {
        errors.push_back({key, "must be an integer of at most 10 digits, got " + describe(v)});
        return std::nullopt;
    }
    return static_cast<int>(value);
}

std::optional<bool> read_boolean(const Json& v, const std::string& key, Errors& errors) {
    if (!v.is_boolean()) {
        errors.push_back({key, "must be true or false, got " + describe(v)});
        return std::nullopt;
    }
    return v.get<bool>();
}

std::optional<std::string> read_choice(const Json& v, const std::string& key,
                                       const std::vector<std::string>& choices, Errors& errors) {
    if (v.is_string()) {
        const std::string s = v.get<std::string>();
        if (std::find(choices.begin(), choices.end(), s) != choices.end()) return s;
    }
    errors.push_back({key, "must be one of " + alternatives(choices) + ", got " + describe(v)});
    return std::nullopt;
}

// An array of numbers; each bad element is named "key[i]".
std::optional<std::vector<double>> read_number_list(const Json& v, const std::string& key,
                                                    Errors& errors) {
    if (!v.is_array()) {
        errors.push_back({key, "must be an array of numbers, got " + describe(v)});
        return std::nullopt;
    }
    std::vector<double> out;
    bool good = true;
    std::size_t bad = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
        if (v[i].is_number()) {
            out.push_back(v[i].get<double>());
        } else {
            if (++bad <= kMaxErrors)
                errors.push_back({key + "[" + std::to_string(i) + "]",
                                  "must be a number, got " + describe(v[i])});
            good = false;
        }
    }
    if (!good) return std::nullopt;
    return out;
}

// An array of [x, z] pairs of numbers; a bad element is named "key[i]".
std::optional<std::vector<Point2>> read_point_list(const Json& v, const std::string& key,
                                                   Errors& errors) {
    if (!v.is_array()) {
        errors.push_back({key, "must be an array of [x, z] points, got " + describe(v)});
        return std::nullopt;
    }
    std::vector<Point2> out;
    std::size_t bad = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
        const Json& e = v[i];
        if (e.is_array() && e.size() == 2 && e[0].is_number() && e[1].is_number()) {
            out.push_back({e[0].get<double>(), e[1].get<double>()});
        } else if (++bad <= kMaxErrors) {
            errors.push_back({key + "[" + std::to_string(i) + "]",
                              "must be a point [x, z] of two numbers (m), got " + describe(e)});
        }
    }
    if (bad > 0) return std::nullopt;
    return out;
}

// ---- The parameter table -----------------------------------------------------------

enum class Type { Number, NumberOrNull, Integer, Boolean, Choice, NumberList, PointList };

struct Field {
    std::string key;  // dotted
    Type type;
    std::vector<std::string> choices;  // Type::Choice: the allowed strings
    // Applies a JSON value to the setting, or adds errors naming `key`.
    std::function<void(Settings&, const Json&, const std::string& key, Errors&)> read;
    std::function<Json(const Settings&)> write;
};

// The member of a Settings (const or not) that a field reads and writes.
#define MEMBER(path)       \
    [](auto& s) -> auto& { \
        return s.path;     \
    }

// A field whose JSON value is one scalar: read(v, key, errors) gives it or names the
// error; the setting is written back as it is.
template <class At, class Read>
Field scalar(std::string key, Type type, At at, Read read) {
    return {std::move(key),
            type,
            {},
            [at, read](Settings& s, const Json& v, const std::string& k, Errors& e) {
                if (auto x = read(v, k, e)) at(s) = *x;
            },
            [at](const Settings& s) { return Json(at(s)); }};
}

template <class At>
Field number(std::string key, At at) {
    return scalar(std::move(key), Type::Number, at, read_number);
}

template <class At>
Field integer(std::string key, At at) {
    return scalar(std::move(key), Type::Integer, at, read_integer);
}

template <class At>
Field boolean(std::string key, At at) {
    return scalar(std::move(key), Type::Boolean, at, read_boolean);
}

template <class At>
Field number_or_null(std::string key, At at) {
    return {std::move(key),
            Type::NumberOrNull,
            {},
            [at](Settings& s, const Json& v, const std::string& k, Errors& e) {
                if (auto x = read_number_or_null(v, k, e)) at(s) = *x;
            },
            [at](const Settings& s) {
                const std::optional<double>& x = at(s);
                return x ? Json(*x) : Json(nullptr);
            }};
}

template <class E, std::size_t N, class At>
Field enumeration(std::string key, const std::array<Name<E>, N>& names, At at) {
    std::vector<std::string> choices = texts(names);
    const auto* table = &names;  // a namespace-scope constant; captured by pointer
    return {std::move(key), Type::Choice, choices,
            [table, choices, at](Settings& s, const Json& v, const std::string& k, Errors& e) {
                if (auto x = read_choice(v, k, choices, e)) at(s) = value_of(*table, *x);
            },
            [table, at](const Settings& s) { return Json(text_of(*table, at(s))); }};
}

// A string member restricted to a list (the kernel id).
template <class At>
Field text_choice(std::string key, std::vector<std::string> choices, At at) {
    return {std::move(key), Type::Choice, choices,
            [choices, at](Settings& s, const Json& v, const std::string& k, Errors& e) {
                if (auto x = read_choice(v, k, choices, e)) at(s) = *x;
            },
            [at](const Settings& s) { return Json(at(s)); }};
}

template <class At>
Field number_list(std::string key, At at) {
    return {std::move(key),
            Type::NumberList,
            {},
            [at](Settings& s, const Json& v, const std::string& k, Errors& e) {
                if (auto x = read_number_list(v, k, e)) at(s) = std::move(*x);
            },
            [at](const Settings& s) { return Json(at(s)); }};
}

template <class At>
Field point_list(std::string key, At at) {
    return {std::move(key),
            Type::PointList,
            {},
            [at](Settings& s, const Json& v, const std::string& k, Errors& e) {
                if (auto x = read_point_list(v, k, e)) at(s) = std::move(*x);
            },
            [at](const Settings& s) {
                Json out = Json::array();
                for (const Point2& q : at(s)) out.push_back(Json::array({q.x, q.z}));
                return out;
            }};
}

// Every parameter, in settings.hpp order (the order of params.json).
const std::vector<Field>& fields() {
    static const std::vector<Field> table = {
        enumeration("scenario", kScenarios, MEMBER(scenario)),
        number("particle_spacing", MEMBER(particle_spacing)),
        enumeration("phases", kPhaseSets, MEMBER(phases)),
        integer("dimension", MEMBER(dimension)),
        integer("threads", MEMBER(threads)),
        text_choice("kernel", kernel_choices(), MEMBER(mps.kernel)),

        number("geometry.column_width", MEMBER(geometry.column_width)),
        number("geometry.column_height", MEMBER(geometry.column_height)),
        number("geometry.tank_length", MEMBER(geometry.tank_length)),
        number("geometry.tank_height", MEMBER(geometry.tank_height)),

        number("fluid.water_density", MEMBER(fluid.water_density)),
        number("fluid.water_viscosity", MEMBER(fluid.water_viscosity)),
        number("fluid.air_density", MEMBER(fluid.air_density)),
        number("fluid.air_viscosity", MEMBER(fluid.air_viscosity)),
        enumeration("fluid.interface_viscosity", kInterfaceViscosities,
                    MEMBER(fluid.interface_viscosity)),
        number("fluid.gravity", MEMBER(fluid.gravity)),

        enumeration("turbulence.model", kTurbulenceModels, MEMBER(turbulence.model)),
        number("turbulence.eddy_viscosity", MEMBER(turbulence.eddy_viscosity)),
        number("turbulence.kappa", MEMBER(turbulence.kappa)),
        number("turbulence.smagorinsky_cs", MEMBER(turbulence.smagorinsky_cs)),

        number("surface_tension.sigma", MEMBER(surface_tension.sigma)),

        number("mps.radius_number_density", MEMBER(mps.radius_number_density)),
        number("mps.radius_gradient", MEMBER(mps.radius_gradient)),
        number("mps.radius_laplacian", MEMBER(mps.radius_laplacian)),
        number("mps.surface_threshold", MEMBER(mps.surface_threshold)),
        number("mps.relaxation", MEMBER(mps.relaxation)),
        number("mps.compressibility", MEMBER(mps.compressibility)),
        number("mps.collision_distance", MEMBER(mps.collision_distance)),
        number("mps.restitution", MEMBER(mps.restitution)),
        boolean("mps.clamp_negative_pressure", MEMBER(mps.clamp_negative_pressure)),
        enumeration("mps.interface", kInterfaceModels, MEMBER(mps.interface)),
        enumeration("mps.interface_force", kInterfaceForces, MEMBER(mps.interface_force)),
        enumeration("mps.wall_density", kWallDensities, MEMBER(mps.wall_density)),
        enumeration("mps.pressure_source", kPressureSources, MEMBER(mps.pressure_source)),
        number("mps.density_weight", MEMBER(mps.density_weight)),
        enumeration("mps.gradient", kGradientModels, MEMBER(mps.gradient)),
        enumeration("mps.laplacian", kLaplacianModels, MEMBER(mps.laplacian)),
        enumeration("mps.surface_pressure", kSurfacePressures, MEMBER(mps.surface_pressure)),
        enumeration("mps.anti_clustering", kAntiClustering, MEMBER(mps.anti_clustering)),
        number("mps.stabilization_distance", MEMBER(mps.stabilization_distance)),
        enumeration("mps.shifting", kShifting, MEMBER(mps.shifting)),
        number("mps.shifting_coefficient", MEMBER(mps.shifting_coefficient)),

        enumeration("solver.kind", kSolverKinds, MEMBER(solver.kind)),
        number("solver.tolerance", MEMBER(solver.tolerance)),
        integer("solver.max_iterations", MEMBER(solver.max_iterations)),
        integer("solver.sweeps", MEMBER(solver.sweeps)),

        number("time.end", MEMBER(time.end)),
        number_or_null("time.dt", MEMBER(time.dt)),
        number("time.courant", MEMBER(time.courant)),
        number("time.viscous_number", MEMBER(time.viscous_number)),
        number("time.acceleration_number", MEMBER(time.acceleration_number)),
        enumeration("time.viscous_scheme", kViscousSchemes, MEMBER(time.viscous_scheme)),
        number_or_null("time.dt_max", MEMBER(time.dt_max)),

        number("stability.max_escaped_fraction", MEMBER(stability.max_escaped_fraction)),
        number("stability.max_energy_growth", MEMBER(stability.max_energy_growth)),
        boolean("stability.stop_when_unstable", MEMBER(stability.stop_when_unstable)),

        number("output.frame_interval", MEMBER(output.frame_interval)),
        number("output.stats_interval", MEMBER(output.stats_interval)),
        number_list("output.gauges", MEMBER(output.gauges)),
        point_list("output.pressure_probes", MEMBER(output.pressure_probes)),
        number("output.checkpoint_interval", MEMBER(output.checkpoint_interval)),
    };
    return table;
}

#undef MEMBER

const Field* find_field(const std::string& key) {
    for (const Field& f : fields())
        if (f.key == key) return &f;
    return nullptr;
}

// "geometry", "time", ...: the prefixes of the dotted keys, in table order.
const std::vector<std::string>& groups() {
    static const std::vector<std::string> list = [] {
        std::vector<std::string> out;
        for (const Field& f : fields()) {
            const std::vector<std::string> parts = split(f.key, '.');
            std::string prefix;
            for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
                prefix += (i ? "." : "") + parts[i];
                if (std::find(out.begin(), out.end(), prefix) == out.end()) out.push_back(prefix);
            }
        }
        return out;
    }();
    return list;
}

bool is_group(const std::string& key) {
    const auto& g = groups();
    return std::find(g.begin(), g.end(), key) != g.end();
}

// The two keys of the {"preset", "params"} form of a job.
const std::vector<std::string> kJobKeys = {"preset", "params", "priority"};

std::string unknown_key_message(const std::string& key, bool job_keys_too) {
    if (key.size() > kMaxSuggestKey) return "unknown parameter";
    std::vector<std::string> candidates = groups();
    for (const Field& f : fields()) candidates.push_back(f.key);
    if (job_keys_too) candidates.insert(candidates.end(), kJobKeys.begin(), kJobKeys.end());
    std::string message = "unknown parameter";
    if (auto guess = closest_match(key, candidates))
        message += "; did you mean " + json_quote(*guess) + "?";
    return message;
}

// Applies the keys of a params object (or of the group `prefix` within it) over s.
// job_keys_too: suggest "preset"/"params" for unknown top-level keys (job bodies).
void apply_params(const Json& object, const std::string& prefix, Settings& s, Errors& errors,
                  bool job_keys_too) {
    for (const auto& item : object.items()) {
        const std::string& name = item.key();
        const Json& value = item.value();
        const std::string key = prefix.empty() ? name : prefix + "." + name;
        if (name.find('.') != std::string::npos) {
            const std::vector<std::string> parts = split(name, '.');
            std::string nested = json_quote(parts[0]) + ": {" + json_quote(parts[1]) + ": ...}";
            if (find_field(key) || is_group(key))
                errors.push_back({key, "keys do not contain dots; nest them: " + nested});
            else
                errors.push_back({key, errors.size() < kMaxErrors ? unknown_key_message(key, false)
                                                                  : "unknown parameter"});
        } else if (const Field* f = find_field(key)) {
            f->read(s, value, key, errors);
        } else if (is_group(key)) {
            if (value.is_object())
                apply_params(value, key, s, errors, false);
            else
                errors.push_back(
                    {key, "must be an object of " + key + ".* parameters, got " + describe(value)});
        } else {
            errors.push_back({key, errors.size() < kMaxErrors
                                       ? unknown_key_message(key, job_keys_too && prefix.empty())
                                       : "unknown parameter"});
        }
    }
}

// ---- Parsing text ------------------------------------------------------------------

struct Document {
    Json value;
    std::vector<std::string> duplicate_keys;  // dotted paths of keys given twice (capped)
};

// Why a text is refused before it is parsed (nesting too deep), or "".
std::string refuse_unparsed(const std::string& text) {
    if (nesting_depth(text) > kMaxDepth)
        return "JSON nested deeper than " + std::to_string(kMaxDepth) +
               " levels of objects and arrays; no parameter needs more than 2";
    return {};
}

// Parses JSON text, noting duplicate keys (which nlohmann would silently collapse).
// On a syntax error returns nothing and sets *error to the parser's message.
std::optional<Document> parse_document(const std::string& text, std::string* error) {
    struct Frame {
        bool object;
        std::set<std::string> keys;
        std::string key;  // the key being read, in an object
    };
    std::vector<Frame> stack;
    Document doc;
    auto path = [&stack] {
        std::string p;
        for (const Frame& f : stack) {
            if (!f.object)
                p += "[]";
            else
                p += (p.empty() ? "" : ".") + f.key;
        }
        return p;
    };
    auto callback = [&](int, Json::parse_event_t event, Json& parsed) {
        switch (event) {
        case Json::parse_event_t::object_start: stack.push_back({true, {}, {}}); break;
        case Json::parse_event_t::array_start: stack.push_back({false, {}, {}}); break;
        case Json::parse_event_t::object_end:
        case Json::parse_event_t::array_end: stack.pop_back(); break;
        case Json::parse_event_t::key: {
            Frame& top = stack.back();
            top.key = parsed.get<std::string>();
            if (!top.keys.insert(top.key).second && doc.duplicate_keys.size() <= kMaxErrors)
                doc.duplicate_keys.push_back(path());
            break;
        }
        case Json::parse_event_t::value: break;
        }
        return true;
    };
    try {
        doc.value = Json::parse(text, callback);
    } catch (const Json::exception& e) {
        // "[json.exception.parse_error.101] parse error at line 1, column 9: ..."
        std::string what = e.what();
        const std::size_t end = what.find("] ");
        if (what.rfind("[json.exception.", 0) == 0 && end != std::string::npos)
            what = what.substr(end + 2);
        *error = "malformed JSON: " + what;
        return std::nullopt;
    }
    return doc;
}

std::string unknown_preset_message(const std::string& name) {
    std::string message = "unknown preset " + json_quote(name);
    std::vector<std::string> names;
    for (const Preset& p : presets()) names.push_back(p.name);
    if (auto guess = closest_match(name, names))
        message += "; did you mean " + json_quote(*guess) + "?";
    return message + " (known presets: " + preset_names() + ")";
}

// Sets r.preset and r.settings from a preset name, or adds an error on "preset".
void start_from_preset(const std::string& name, ParseResult& r) {
    if (const Preset* p = find_preset(name)) {
        r.preset = p->name;
        r.settings = p->settings;
    } else {
        r.errors.push_back({"preset", unknown_preset_message(name)});
    }
}

// Reads a parsed job body (either form) into r, without validating ranges.
void read_job(const Document& doc, ParseResult& r) {
    start_from_preset(kDefaultPreset, r);
    const Json& body = doc.value;
    if (!body.is_object()) {
        r.errors.push_back({"", "a job must be a JSON object, got " + describe(body)});
        return;
    }
    const bool wrapped =
        body.contains("preset") || body.contains("params") || body.contains("priority");
    for (std::string key : doc.duplicate_keys) {
        if (wrapped && key.rfind("params.", 0) == 0) key = key.substr(7);
        r.errors.push_back({key, "given more than once"});
    }
    if (!wrapped) {
        apply_params(body, "", r.settings, r.errors, true);
        return;
    }
    if (body.contains("preset")) {
        const Json& preset = body["preset"];
        if (preset.is_string())
            start_from_preset(preset.get<std::string>(), r);
        else
            r.errors.push_back({"preset", "must be a preset name (" + preset_names() + "), got " +
                                              describe(preset)});
    }
    for (const auto& item : body.items()) {
        const std::string& key = item.key();
        if (key == "preset") continue;
        if (key == "priority") {
            const Json& v = item.value();
            if (v.is_number_integer() && v.get<long long>() >= -100 && v.get<long long>() <= 100)
                r.priority = static_cast<int>(v.get<long long>());
            else
                r.errors.push_back(
                    {"priority", "must be an integer in [-100, 100], got " + describe(v)});
        } else if (key == "params") {
            if (item.value().is_object())
                apply_params(item.value(), "", r.settings, r.errors, false);
            else
                r.errors.push_back({"params", "must be an object, got " + describe(item.value())});
        } else if (find_field(key) || is_group(key)) {
            r.errors.push_back({key,
                                "misplaced: beside \"preset\", parameters go inside "
                                "\"params\""});
        } else {
            std::string message = "unknown key";
            if (auto guess = closest_match(key, kJobKeys))
                message += "; did you mean " + json_quote(*guess) + "?";
            r.errors.push_back(
                {key, message + " (a job is {\"preset\": NAME, \"params\": {...}})"});
        }
    }
}

// True when a and b name the same parameter, or one is an element or member of the other.
bool same_field(const std::string& a, const std::string& b) {
    auto within = [](const std::string& inner, const std::string& outer) {
        return inner.size() > outer.size() && inner.compare(0, outer.size(), outer) == 0 &&
               (inner[outer.size()] == '.' || inner[outer.size()] == '[');
    };
    return a == b || within(a, b) || within(b, a);
}

// Appends Simulation::validate's errors, except on fields already reported; then the
// output budget, which needs the file formats the engine does not know.
void validate_into(ParseResult& r, const Limits& limits) {
    const Errors structural = r.errors;
    for (FieldError& e : Simulation::validate(r.settings, limits)) {
        const bool reported =
            std::any_of(structural.begin(), structural.end(),
                        [&](const FieldError& s) { return same_field(s.field, e.field); });
        if (!reported) r.errors.push_back(std::move(e));
    }
    if (r.errors.empty() && limits.max_output_bytes > 0) {
        const long long bytes = estimate_output_bytes(r.settings);
        if (bytes > limits.max_output_bytes)
            r.errors.push_back({"output.frame_interval",
                                "the run would write about " + human_bytes(bytes) +
                                    ", beyond the per-job output budget of " +
                                    human_bytes(limits.max_output_bytes) +
                                    "; use a larger output.frame_interval or particle_spacing"});
    }
}

// Applies one "--set key=value" to r.settings.
void apply_override(const std::string& arg, ParseResult& r) {
    const std::size_t eq = arg.find('=');
    if (eq == std::string::npos || eq == 0) {
        r.errors.push_back(
            {arg, "--set expects key=value, e.g. time.end=0.5; got " + json_quote(arg)});
        return;
    }
    const std::string key = arg.substr(0, eq);
    const std::string text = arg.substr(eq + 1);
    const std::vector<std::string> parts = split(key, '.');
    if (std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); })) {
        r.errors.push_back({key, unknown_key_message(key, false)});
        return;
    }
    Json value = Json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (value.is_discarded()) value = text;  // not JSON: a plain string (kernel=KF6)
    // {"time": {"end": value}}, then read like any params object.
    for (auto part = parts.rbegin(); part != parts.rend(); ++part) {
        Json wrapper = Json::object();
        wrapper[*part] = std::move(value);
        value = std::move(wrapper);
    }
    apply_params(value, "", r.settings, r.errors, false);
}

// ---- Writing -----------------------------------------------------------------------

Json settings_object(const Settings& s) {
    Json out = Json::object();
    for (const Field& f : fields()) {
        const std::vector<std::string> parts = split(f.key, '.');
        Json* at = &out;
        for (std::size_t i = 0; i + 1 < parts.size(); ++i) at = &(*at)[parts[i]];
        (*at)[parts.back()] = f.write(s);
    }
    return out;
}

Json finite_or_null(double x) {
    return std::isfinite(x) ? Json(x) : Json(nullptr);
}

Json schema_of(const Field& f, const Settings& defaults) {
    Json s = Json::object();
    switch (f.type) {
    case Type::Number: s["type"] = "number"; break;
    case Type::NumberOrNull:  // OpenAPI 3.0's spelling (3.1 would be a type array)
        s["type"] = "number";
        s["nullable"] = true;
        break;
    case Type::Integer: s["type"] = "integer"; break;
    case Type::Boolean: s["type"] = "boolean"; break;
    case Type::Choice:
        s["type"] = "string";
        s["enum"] = f.choices;
        break;
    case Type::NumberList:
        s["type"] = "array";
        s["items"] = {{"type", "number"}};
        break;
    case Type::PointList:  // [[x, z], ...]
        s["type"] = "array";
        s["items"] = {
            {"type", "array"}, {"items", {{"type", "number"}}}, {"minItems", 2}, {"maxItems", 2}};
        break;
    }
    s["default"] = f.write(defaults);
    return s;
}

Json object_schema() {
    return {{"type", "object"}, {"additionalProperties", false}, {"properties", Json::object()}};
}

}  // namespace

// ---- Public functions --------------------------------------------------------------

ParseResult parse_job(const std::string& json_text, const Limits& limits) {
    ParseResult r;
    start_from_preset(kDefaultPreset, r);
    if (std::string why = refuse_unparsed(json_text); !why.empty()) {
        r.errors.push_back({"", why});
        return r;
    }
    std::string syntax;
    const std::optional<Document> doc = parse_document(json_text, &syntax);
    if (!doc) {
        r.errors.push_back({"", syntax});
        r.syntax_error = true;
        return r;
    }
    read_job(*doc, r);
    validate_into(r, limits);
    bound_errors(r.errors);
    return r;
}

ParseResult resolve_cli(CliSource kind, const std::string& text,
                        const std::vector<std::string>& set_overrides, const Limits& limits,
                        bool validate) {
    ParseResult r;
    start_from_preset(kDefaultPreset, r);
    if (kind == CliSource::Preset) {
        start_from_preset(text, r);
    } else {
        if (std::string why = refuse_unparsed(text); !why.empty()) {
            r.errors.push_back({"", why});
            return r;
        }
        std::string syntax;
        const std::optional<Document> doc = parse_document(text, &syntax);
        if (!doc) {
            r.errors.push_back({"", syntax});
            r.syntax_error = true;
            return r;
        }
        read_job(*doc, r);
    }
    for (const std::string& arg : set_overrides) apply_override(arg, r);
    if (validate) validate_into(r, limits);
    bound_errors(r.errors);
    return r;
}

std::string settings_to_json(const Settings& s, int indent) {
    return dump(settings_object(s), indent);
}

std::string result_to_json(const RunResult& r, int indent) {
    Json j = Json::object();
    j["stable"] = r.stable;
    j["stable_until"] = finite_or_null(r.stable_until);
    j["instability_reason"] = r.stable ? Json(nullptr) : Json(r.instability_reason);
    j["cancelled"] = r.cancelled;
    j["stopped"] = r.stopped.empty() ? Json(nullptr) : Json(r.stopped);
    j["sim_time"] = finite_or_null(r.sim_time);
    j["steps"] = r.steps;
    j["particles"] = {{"water", r.particles.water},
                      {"air", r.particles.air},
                      {"wall", r.particles.wall},
                      {"dummy", r.particles.dummy}};
    j["wall_time_s"] = finite_or_null(r.wall_time_s);
    j["particle_steps_per_s"] = finite_or_null(r.particle_steps_per_s);
    j["frames"] = r.frames;
    j["limit_violations"] = r.limit_violations;
    j["max_courant"] = finite_or_null(r.max_courant);
    j["max_viscous_substeps"] = r.max_viscous_substeps;
    j["viscous_iterations_per_step"] = finite_or_null(r.viscous_iterations_per_step);
    j["mean_free_surface_count"] = finite_or_null(r.mean_free_surface_count);
    j["front_error"] = r.front_error ? finite_or_null(*r.front_error) : Json(nullptr);
    j["young_laplace"] =
        r.young_laplace
            ? Json{{"sigma_over_r", finite_or_null(r.young_laplace->sigma_over_r)},
                   {"interior_pressure", finite_or_null(r.young_laplace->interior_pressure)}}
            : Json(nullptr);
    j["lattice"] = {{"n0_number_density", finite_or_null(r.lattice.n0_number_density)},
                    {"n0_gradient", finite_or_null(r.lattice.n0_gradient)},
                    {"n0_laplacian", finite_or_null(r.lattice.n0_laplacian)},
                    {"lambda", finite_or_null(r.lattice.lambda)}};
    const Profile& p = r.profile;
    j["profile"] = {{"neighbours", p.neighbours}, {"viscosity", p.viscosity},
                    {"collision", p.collision},   {"number_density", p.number_density},
                    {"assemble", p.assemble},     {"solve", p.solve},
                    {"correct", p.correct},       {"stabilisers", p.stabilisers},
                    {"checks", p.checks}};
    return dump(j, indent);
}

std::string presets_to_json(int indent) {
    Json list = Json::array();
    for (const Preset& p : presets())
        list.push_back({{"name", p.name},
                        {"description", p.description},
                        {"params", settings_object(p.settings)}});
    return dump(list, indent);
}

std::string errors_to_json(const std::vector<FieldError>& errors, int indent) {
    Json list = Json::array();
    for (const FieldError& e : errors) list.push_back({{"field", e.field}, {"message", e.message}});
    return dump(list, indent);
}

std::string params_schema_json(int indent) {
    const Settings defaults;
    Json schema = {{"title", "MPS simulation parameters"},
                   {"description", "See docs/parameters.md; ranges are checked by the server."}};
    schema.update(object_schema());
    for (const Field& f : fields()) {
        const std::vector<std::string> parts = split(f.key, '.');
        Json* at = &schema;
        for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
            Json& properties = (*at)["properties"];
            if (!properties.contains(parts[i])) properties[parts[i]] = object_schema();
            at = &properties[parts[i]];
        }
        (*at)["properties"][parts.back()] = schema_of(f, defaults);
    }
    return dump(schema, indent);
}

std::string stats_page_schema_json() {
    Json columns = Json::object();
    for (const StatsColumn& c : stats_columns()) {
        std::string about = c.description;
        if (*c.unit) about += " (" + std::string(c.unit) + ")";
        columns[c.name] = {
            {"type", "array"},
            {"description", about},
            {"items", {{"type", c.count ? "integer" : "number"}, {"nullable", true}}}};
    }
    const Json gauge = {
        {"type", "array"},
        {"description",
         "eta@X: surface elevation at gauge x = X (m), one per output.gauges value; "
         "p@X:Z: pressure at probe (x, z) = (X, Z) (Pa), one per output.pressure_probes point"},
        {"items", {{"type", "number"}, {"nullable", true}}}};
    const Json page = {
        {"type", "object"},
        {"description", "a page of a job's statistics rows, column by column (docs/api.md)"},
        {"properties",
         {{"count", {{"type", "integer"}, {"description", "rows in this page"}}},
          {"after",
           {{"type", "integer"}, {"description", "the page holds the rows after this one"}}},
          {"next",
           {{"type", "integer"},
            {"nullable", true},
            {"description", "after= of the next page; null on the last"}}},
          {"columns",
           {{"type", "object"}, {"properties", columns}, {"additionalProperties", gauge}}}}}};
    return dump(page, -1);
}

std::vector<std::string> param_keys() {
    std::vector<std::string> keys;
    for (const Field& f : fields()) keys.push_back(f.key);
    return keys;
}

}  // namespace mps::jobs

// ---- The API's bodies (bodies.hpp, study.hpp) ---------------------------------------
namespace mps::jobs {
namespace {

Json optional_text(const std::optional<std::string>& s) {
    return s ? Json(*s) : Json(nullptr);
}

// A JSON text this program wrote (params, result), embedded as a value; null if absent
// or unreadable.
Json embedded(const std::optional<std::string>& text) {
    if (!text) return nullptr;
    Json j = Json::parse(*text, nullptr, /*allow_exceptions=*/false);
    return j.is_discarded() ? Json(nullptr) : j;
}

Json links_object(const Links& links) {
    Json out = Json::object();
    for (const auto& [name, url] : links) out[name] = url;
    return out;
}

Json job_object(const JobRecord& job, const Links& links) {
    Json j = Json::object();
    j["id"] = job.id;
    j["status"] = to_string(job.status);
    j["created_at"] = job.created_at;
    j["started_at"] = optional_text(job.started_at);
    j["finished_at"] = optional_text(job.finished_at);
    j["progress"] = finite_or_null(job.progress);
    j["sim_time"] = finite_or_null(job.sim_time);
    j["step"] = job.step;
    j["eta_s"] = job.eta_s ? finite_or_null(*job.eta_s) : Json(nullptr);
    j["params"] = embedded(job.params_json);
    j["result"] = embedded(job.result_json);
    j["error"] = optional_text(job.error);
    j["study"] = optional_text(job.study_id);
    j["priority"] = job.priority;
    j["executor"] = job.executor;
    j["slurm_job_id"] = optional_text(job.slurm_job_id);
    j["links"] = links_object(links);
    return j;
}

}  // namespace

std::string job_to_json(const JobRecord& job, const Links& links, int indent) {
    return dump(job_object(job, links), indent);
}

std::string job_page_to_json(const JobPage& page, const JobLinks& links, int indent) {
    Json list = Json::array();
    for (const JobRecord& job : page.jobs) list.push_back(job_object(job, links(job)));
    return dump({{"jobs", list}, {"next", optional_text(page.next)}}, indent);
}

std::string health_to_json(const HealthInfo& h, int indent) {
    auto known = [](long long v) { return v >= 0 ? Json(v) : Json(nullptr); };
    return dump(
        {{"status", h.problems.empty() ? h.status : std::string("degraded")},
         {"problems", h.problems},
         {"queued", h.queued},
         {"running", h.running},
         {"workers", h.workers},
         {"version", h.version},
         {"disk",
          {{"used_bytes", known(h.data_bytes)},
           {"quota_bytes", h.data_quota > 0 ? Json(h.data_quota) : Json(nullptr)},
           {"free_bytes", known(h.free_bytes)}}},
         {"executor", h.executor},
         {"slurm", h.executor == "slurm"
                       ? Json{{"answers", h.slurm_answers},
                              {"message", h.slurm_answers ? Json(nullptr) : Json(h.slurm_message)}}
                       : Json(nullptr)}},
        indent);
}

std::string problem_to_json(int status, const std::string& title, const std::string& detail,
                            const std::vector<FieldError>& errors, int indent) {
    Json j = {{"type", "about:blank"}, {"title", title}, {"status", status}, {"detail", detail}};
    if (!errors.empty()) {
        Json list = Json::array();
        for (const FieldError& e : errors)
            list.push_back({{"field", e.field}, {"message", e.message}});
        j["errors"] = list;
    }
    return dump(j, indent);
}

std::string frames_to_json(const FrameListing& f, int indent) {
    Json times = Json::array();
    for (double t : f.times) times.push_back(finite_or_null(t));
    Json bounds = nullptr;
    if (f.bounds)
        bounds = {{"xmin", f.bounds->xmin},
                  {"xmax", f.bounds->xmax},
                  {"zmin", f.bounds->zmin},
                  {"zmax", f.bounds->zmax}};
    Json fields = Json::array();
    const std::pair<const char*, const char*> layout[] = {
        {"x", "f32"},   {"z", "f32"},        {"u", "f32"},
        {"w", "f32"},   {"pressure", "f32"}, {"eddy_viscosity", "f32"},
        {"kind", "u8"}, {"flags", "u8"}};
    for (const auto& [name, type] : layout) fields.push_back({{"name", name}, {"type", type}});
    return dump({{"count", f.times.size()},
                 {"times", times},
                 {"particles", f.particles},
                 {"bounds", bounds},
                 {"fields", fields},
                 {"format", "mpsf"},
                 {"version", kMpsfVersion}},
                indent);
}

StudyRequest parse_study(const std::string& json_text, const Limits& limits,
                         std::size_t max_cases) {
    StudyRequest r;
    if (std::string why = refuse_unparsed(json_text); !why.empty()) {
        r.errors.push_back({"", why});
        return r;
    }
    std::string syntax;
    const std::optional<Document> doc = parse_document(json_text, &syntax);
    if (!doc) {
        r.errors.push_back({"", syntax});
        r.syntax_error = true;
        return r;
    }
    const Json& body = doc->value;
    if (!body.is_object()) {
        r.errors.push_back(
            {"", "a study must be a JSON object {\"base\": ..., \"vary\": ...}, got " +
                     describe(body)});
        return r;
    }
    for (const std::string& key : doc->duplicate_keys)
        r.errors.push_back({key, "given more than once"});
    for (const auto& item : body.items())
        if (item.key() != "base" && item.key() != "vary")
            r.errors.push_back(
                {item.key(), "unknown key (a study is {\"base\": {...}, \"vary\": {...}})"});

    const Json base = body.contains("base") ? body["base"] : Json::object();
    r.base_json = dump(base, -1);
    // The base is read once; each combination starts from a copy of it.
    ParseResult base_read;
    start_from_preset(kDefaultPreset, base_read);
    if (!base.is_object()) {
        r.errors.push_back(
            {"base", "must be a job object (params, or {preset, params}), got " + describe(base)});
    } else {
        std::string base_syntax;
        const std::optional<Document> base_doc = parse_document(r.base_json, &base_syntax);
        if (base_doc) read_job(*base_doc, base_read);
        ParseResult checked = base_read;
        validate_into(checked, limits);
        for (FieldError e : checked.errors) {
            e.field = e.field.empty() ? "base" : "base." + e.field;
            r.errors.push_back(std::move(e));
        }
    }

    const std::vector<std::string> known = param_keys();
    std::vector<std::string> keys;
    std::vector<std::vector<std::string>> values;  // each value's compact JSON text
    if (!body.contains("vary") || !body["vary"].is_object() || body["vary"].empty()) {
        r.errors.push_back(
            {"vary",
             "must be an object of at least one \"dotted.key\": [values]" +
                 std::string(body.contains("vary") ? ", got " + describe(body["vary"]) : "")});
    } else {
        const Json& vary = body["vary"];
        r.vary_json = dump(vary, -1);
        for (const auto& item : vary.items()) {
            const std::string field = "vary." + item.key();
            if (std::find(known.begin(), known.end(), item.key()) == known.end()) {
                r.errors.push_back({field, unknown_key_message(item.key(), false)});
            } else if (!item.value().is_array() || item.value().empty()) {
                r.errors.push_back(
                    {field, "must be a non-empty array of values, got " + describe(item.value())});
            } else {
                keys.push_back(item.key());
                values.emplace_back();
                for (const Json& v : item.value()) values.back().push_back(dump(v, -1));
            }
        }
    }
    if (!r.ok()) {
        bound_errors(r.errors);
        return r;
    }

    StudyRequest expanded = expand_study(base_read, keys, values, limits, max_cases);
    expanded.base_json = std::move(r.base_json);
    expanded.vary_json = std::move(r.vary_json);
    return expanded;
}

StudyRequest expand_study(const ParseResult& base, const std::vector<std::string>& keys,
                          const std::vector<std::vector<std::string>>& values, const Limits& limits,
                          std::size_t max_cases) {
    StudyRequest r;
    r.keys = keys;
    std::vector<std::size_t> sizes;
    for (const auto& v : values) sizes.push_back(v.size());
    const std::optional<std::size_t> count = combination_count(sizes, max_cases);
    if (!count) {
        char buf[200];
        std::snprintf(buf, sizeof buf, "too many combinations: %.6g is beyond the limit of %zu",
                      combination_product(sizes), max_cases);
        r.errors.push_back({"vary", buf});
        return r;
    }
    std::set<std::pair<std::string, std::string>> seen;  // (field, message) reported
    for (std::size_t index = 0; index < *count; ++index) {
        const std::vector<std::size_t> pick = combination(index, sizes);
        StudyCase c;
        ParseResult p = base;
        std::string label;
        for (std::size_t k = 0; k < keys.size(); ++k) {
            const std::string& text = values[k][pick[k]];
            c.values.push_back(text);
            apply_override(keys[k] + "=" + text, p);
            label += (k ? ", " : "") + keys[k] + " = " + text;
        }
        validate_into(p, limits);
        for (const FieldError& e : p.errors) {
            const auto key = std::find(keys.begin(), keys.end(), e.field);
            FieldError out =
                key != keys.end()
                    ? FieldError{"vary." + e.field + "[" +
                                     std::to_string(pick[key - keys.begin()]) + "]",
                                 e.message}
                    : FieldError{"base." + e.field, e.message + " (with " + label + ")"};
            if (seen.insert({out.field, e.message}).second) r.errors.push_back(std::move(out));
        }
        c.settings = p.settings;
        r.cases.push_back(std::move(c));
        if (r.errors.size() > kMaxErrors) break;  // enough to say what is wrong
    }
    if (!r.ok()) r.cases.clear();
    bound_errors(r.errors);
    return r;
}

namespace {
// Every job status at 0, to be counted up.
Json zero_status_counts() {
    Json counts = Json::object();
    for (JobStatus s : kJobStatuses) counts[to_string(s)] = 0;
    return counts;
}
}  // namespace

std::string study_to_json(const StudyRecord& study, const std::vector<JobRecord>& jobs,
                          const Links& study_links, const JobLinks& job_links, int indent) {
    Json vary = Json::parse(study.vary_json, nullptr, false);
    if (!vary.is_object()) vary = Json::object();
    std::vector<std::string> keys;
    std::vector<Json> values;
    std::vector<std::size_t> sizes;
    for (const auto& item : vary.items()) {
        keys.push_back(item.key());
        values.push_back(item.value().is_array() ? item.value() : Json::array());
        sizes.push_back(values.back().size());
    }
    // The values of combination `index` (study.hpp: the last key changing fastest).
    auto pick = [&](std::size_t index) { return combination(index, sizes); };
    Json counts = zero_status_counts();
    Json runs = Json::array(), job_list = Json::array();
    auto result_of = [](const JobRecord& j, const char* key) {
        const Json r = embedded(j.result_json);
        return r.is_object() && r.contains(key) ? r[key] : Json(nullptr);
    };
    for (const JobRecord& j : jobs) {
        const char* status = to_string(j.status);
        counts[status] = counts[status].get<int>() + 1;
        Json row = {{"job_id", j.id}, {"status", status}};
        Json vals = Json::object();
        if (j.study_index >= 0) {
            const auto p = pick(static_cast<std::size_t>(j.study_index));
            for (std::size_t k = 0; k < keys.size(); ++k)
                vals[keys[k]] = p[k] < values[k].size() ? values[k][p[k]] : Json(nullptr);
        }
        row["values"] = vals;
        for (const char* key : {"stable", "stable_until", "instability_reason",
                                "mean_free_surface_count", "front_error"})
            row[key] = result_of(j, key);
        row["error"] = optional_text(j.error);
        runs.push_back(row);
        job_list.push_back(job_object(j, job_links(j)));
    }
    Json table = nullptr;
    if (keys.size() == 1 || keys.size() == 2) {
        const std::size_t nrows = values[0].size();
        const std::size_t ncols = keys.size() == 2 ? values[1].size() : 1;
        Json cells = Json::array();
        for (std::size_t r = 0; r < nrows; ++r) {
            Json line = Json::array();
            for (std::size_t c = 0; c < ncols; ++c) line.push_back(nullptr);
            cells.push_back(line);
        }
        for (const JobRecord& j : jobs) {
            if (j.study_index < 0) continue;
            const auto p = pick(static_cast<std::size_t>(j.study_index));
            const std::size_t r = p[0], c = keys.size() == 2 ? p[1] : 0;
            if (r >= nrows || c >= ncols) continue;
            cells[r][c] = {{"job_id", j.id},
                           {"status", to_string(j.status)},
                           {"stable", result_of(j, "stable")},
                           {"stable_until", result_of(j, "stable_until")}};
        }
        table = {{"rows_key", keys[0]},
                 {"columns_key", keys.size() == 2 ? Json(keys[1]) : Json(nullptr)},
                 {"rows", values[0]},
                 {"columns", keys.size() == 2 ? values[1] : Json::array()},
                 {"cells", cells}};
    }
    Json base = Json::parse(study.base_json, nullptr, false);
    return dump({{"id", study.id},
                 {"created_at", study.created_at},
                 {"base", base.is_discarded() ? Json(nullptr) : base},
                 {"vary", vary},
                 {"counts", counts},
                 {"table", table},
                 {"runs", runs},
                 {"jobs", job_list},
                 {"links", links_object(study_links)}},
                indent);
}

std::string study_list_to_json(const StudyPage& page,
                               const std::function<Links(const StudyRecord&)>& links) {
    Json list = Json::array();
    for (const StudySummary& s : page.studies) {
        Json vary = Json::parse(s.study.vary_json, nullptr, false);
        Json counts = zero_status_counts();
        for (const auto& [status, n] : s.status_counts) counts[to_string(status)] = n;
        list.push_back({{"id", s.study.id},
                        {"created_at", s.study.created_at},
                        {"vary", vary.is_discarded() ? Json(nullptr) : vary},
                        {"counts", counts},
                        {"links", links_object(links(s.study))}});
    }
    return dump({{"studies", list}, {"next", optional_text(page.next)}}, -1);
}

}  // namespace mps::jobs
