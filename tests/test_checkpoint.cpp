// tests/test_checkpoint.cpp: checkpoints and resume (jobs/checkpoint.hpp, resume_in_folder
// in jobs/runner.hpp) against the oracle of the same run uninterrupted: the statistics and
// every frame file byte for byte; and every damaged or foreign checkpoint refused with a
// message that says why.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "engine/simulation.hpp"
#include "jobs/checkpoint.hpp"
#include "jobs/files.hpp"
#include "jobs/params.hpp"
#include "jobs/run_folder.hpp"
#include "jobs/runner.hpp"
#include "tests/temp_dir.hpp"

namespace fs = std::filesystem;
using namespace mps;
using namespace mps::jobs;

namespace {

std::string slurp(const std::string& path) {
    std::string s, error;
    read_whole_file(path, &s, &error);
    return s;
}

// A short dam break with frames and a checkpoint every 5 ms of wall time after the last
// one's write (every step would cost a file sync each, some 60 ms on this machine's disk).
// extrapolated: the hydrostatic preset's surface treatment (the corrected gradient, the
// surface pressure extrapolated from the last step's pressures, which is state the
// checkpoint must carry).
Settings small_run(int threads, bool extrapolated = false) {
    Settings s;
    if (extrapolated) {
        s.mps.gradient = GradientModel::Corrected;
        s.mps.surface_pressure = SurfacePressure::Extrapolated;
    }
    s.particle_spacing = 0.0146;
    s.time.end = 0.25;
    s.output.frame_interval = 0.05;
    s.output.stats_interval = 0.02;  // longer than a step, so that schedules matter
    s.turbulence.model = TurbulenceModel::MixingLength;  // the implicit viscous solve too
    s.threads = threads;
    s.output.checkpoint_interval = 0.005;
    return s;
}

// The files of the folder that a run's result consists of (not the checkpoints and the
// result, whose wall times differ), by name.
std::vector<std::pair<std::string, std::string>> outputs(const std::string& dir) {
    std::vector<std::pair<std::string, std::string>> files;
    for (const char* name : {"stats.csv", "frames.pvd", "params.json"})
        files.emplace_back(name, slurp(dir + "/" + name));
    std::vector<std::string> frames;
    for (const auto& e : fs::directory_iterator(dir + "/frames"))
        frames.push_back(e.path().filename().string());
    std::sort(frames.begin(), frames.end());
    for (const std::string& f : frames) files.emplace_back(f, slurp(dir + "/frames/" + f));
    return files;
}

}  // namespace

TEST_CASE("a run resumed from an earlier checkpoint ends bit for bit as the run uninterrupted",
          "[checkpoint]") {
    for (const auto& [threads, extrapolated] :
         {std::pair{1, false}, std::pair{2, false}, std::pair{1, true}}) {
        INFO("threads = " << threads << ", extrapolated surface pressure " << extrapolated);
        const Settings s = small_run(threads, extrapolated);
        test::ScratchDir whole("ckpt_whole_"), cut("ckpt_cut_");
        REQUIRE(run_to_folder(s, Limits{}, whole.path.string()).ok);

        // The interrupted run: the last checkpoint before step 40 kept aside, the run
        // stopped at step 70 (its rows and frames run past the kept checkpoint, as after a
        // crash).
        const std::string dir = cut.path.string();
        const std::string kept = dir + "/kept.bin";
        RunHooks hooks;
        hooks.check_limits = [&](const RunUsage& u) -> std::string {
            if (u.steps == 40 && fs::exists(checkpoint_path(dir)))
                fs::copy_file(checkpoint_path(dir), kept);
            return u.steps >= 70 ? "stopped for the test" : "";
        };
        const RunOutcome first = run_to_folder(s, Limits{}, dir, hooks);
        REQUIRE(first.ok);
        REQUIRE(fs::exists(kept));
        fs::rename(kept, checkpoint_path(dir));
        fs::remove(previous_checkpoint_path(dir));
        const auto frames_before =
            std::distance(fs::directory_iterator(dir + "/frames"), fs::directory_iterator());

        ResumeInfo info;
        long resumed_step = -1;
        RunHooks again;
        again.on_resume = [&](double, long step) { resumed_step = step; };
        const RunOutcome second = resume_in_folder(dir, Limits{}, again, &info);
        REQUIRE(second.ok);
        CHECK(resumed_step > 0);
        CHECK(resumed_step <= 40);
        CHECK(info.step == resumed_step);
        CHECK(info.checkpoint == checkpoint_path(dir));
        CHECK(second.result.stable);
        CHECK(second.result.sim_time == s.time.end);
        CHECK(frames_before > 2);  // frames past the checkpoint existed and were rewritten

        const auto a = outputs(whole.path.string()), b = outputs(dir);
        REQUIRE(a.size() == b.size());
        long differing = 0;
        for (size_t k = 0; k < a.size(); ++k) {
            INFO(a[k].first << " / " << b[k].first);
            CHECK(a[k].first == b[k].first);
            differing += a[k].second != b[k].second;
        }
        CHECK(differing == 0);
        CHECK(a.size() > 10);  // stats, pvd, params, bounds and the frames' .mpsf and .vtp
    }
}

TEST_CASE("a damaged, foreign or missing checkpoint is refused with the reason", "[checkpoint]") {
    Settings s = small_run(1);
    s.time.end = 0.05;
    s.output.checkpoint_interval = 1e-9;  // every step: a previous checkpoint exists
    test::ScratchDir d("ckpt_bad_");
    const std::string dir = d.path.string();
    REQUIRE(run_to_folder(s, Limits{}, dir).ok);
    const std::string params = settings_to_json(s);
    const PointColumns columns = PointColumns::of(s.output);
    const std::string good = slurp(checkpoint_path(dir));
    Checkpoint c;
    std::string error;
    REQUIRE(decode_checkpoint(good, params, columns, &c, &error));
    CHECK(c.engine.t == s.time.end);

    SECTION("a flipped bit or a cut: the checksum") {
        std::string flipped = good;
        flipped[flipped.size() / 2] ^= 0x10;
        CHECK_FALSE(decode_checkpoint(flipped, params, columns, &c, &error));
        CHECK(error.find("corrupt or cut short") != std::string::npos);
        CHECK_FALSE(
            decode_checkpoint(good.substr(0, good.size() - 100), params, columns, &c, &error));
        CHECK(error.find("corrupt or cut short") != std::string::npos);
        CHECK_FALSE(decode_checkpoint("hello", params, columns, &c, &error));
        CHECK(error.find("not a checkpoint") != std::string::npos);
    }
    SECTION("another format version, other parameters") {
        std::string other = good;
        other[8] = 7;  // the format version's low byte, then the checksum made to match
        std::string body = other.substr(0, other.size() - 8);
        unsigned long long h = fnv1a64(body);
        for (int k = 0; k < 8; ++k) other[body.size() + k] = static_cast<char>(h >> (8 * k));
        CHECK_FALSE(decode_checkpoint(other, params, columns, &c, &error));
        CHECK(error.find("another version of the program") != std::string::npos);
        Settings t = s;
        t.time.end = 0.06;
        CHECK_FALSE(decode_checkpoint(good, settings_to_json(t), columns, &c, &error));
        CHECK(error.find("other parameters") != std::string::npos);
    }
    SECTION("the newest damaged: the previous one is used; neither: the run is not resumed") {
        std::string prev_before = slurp(previous_checkpoint_path(dir));
        REQUIRE(!prev_before.empty());
        std::string cut = good.substr(0, good.size() / 2);
        REQUIRE(write_atomic(checkpoint_path(dir), cut, &error));
        std::string used;
        REQUIRE(load_checkpoint(dir, params, columns, &c, &used, &error));
        CHECK(used == previous_checkpoint_path(dir));
        REQUIRE(write_atomic(previous_checkpoint_path(dir), cut, &error));
        CHECK_FALSE(load_checkpoint(dir, params, columns, &c, &used, &error));
        CHECK(error.find("no usable checkpoint") != std::string::npos);
        const RunOutcome r = resume_in_folder(dir, Limits{});
        CHECK_FALSE(r.ok);
        CHECK(r.error.find("corrupt or cut short") != std::string::npos);
    }
    SECTION("a state that does not fit the settings: the engine says so") {
        Settings t = s;
        t.particle_spacing = 0.02;
        std::vector<FieldError> errors;
        CHECK(Simulation::restore(t, Limits{}, c.engine, &errors) == nullptr);
        REQUIRE(!errors.empty());
        CHECK(errors.back().field == "checkpoint");
        CHECK(errors.back().message.find("particles") != std::string::npos);
    }
}

TEST_CASE("a run is recovered after a crash at most kMaxRecoveries times", "[checkpoint]") {
    test::ScratchDir d("ckpt_recoveries_");
    const std::string dir = d.path.string();
    for (int k = 0; k < kMaxRecoveries; ++k) CHECK(count_recovery(dir));
    CHECK_FALSE(count_recovery(dir));
    CHECK(slurp(dir + "/recoveries") == std::to_string(kMaxRecoveries) + "\n");
}
