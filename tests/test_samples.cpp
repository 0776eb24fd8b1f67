// Every sample runs as a test, and the command line keeps its promises (exit codes, files).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

pipeline::SimulateResult run_sample(const std::string& name) {
  const auto scene = pipeline::load_scene(std::string(PHRENIC_SAMPLES) + "/" + name);
  const sim::Model model = sim::compile(scene.spec);
  return pipeline::simulate(scene, model, {});
}

// Runs the phrenic executable, returns its exit status.
int run_phrenic(const std::string& args, const std::string& log) {
  const std::string cmd = std::string(PHRENIC_EXE) + " " + args + " > " + log + " 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST(Samples, HealthyTrunkBreathesIn) {
  const auto r = run_sample("trunk-healthy.yaml");
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  const auto& m = r.end_inspiration.measures;
  EXPECT_GT(m.delta_V_ml, 0);          // the thorax gains volume
  EXPECT_GT(m.delta_H_left_mm, 0);     // both domes descend
  EXPECT_GT(m.delta_H_right_mm, 0);
  EXPECT_GT(m.delta_L_mm, 0);          // the apposition zone shortens
  EXPECT_LE(r.summary["volumes"]["abdomen"]["max_rel_error"].get<double>(), 1e-12);
  EXPECT_TRUE(r.summary["stable"].get<bool>());
  // breathing out: at the end of the cycle the volume is back within 5 % of its swing
  EXPECT_LT(std::abs(r.final.measures.delta_V_ml), 0.05 * m.delta_V_ml);
}

// The paper: paralysis halves ΔV and the paralysed hemidiaphragm moves up during inspiration.
TEST(Samples, ParalysedHemidiaphragmMovesUp) {
  const auto healthy = run_sample("trunk-healthy.yaml");
  const auto paralysed = run_sample("trunk-hemiparalysis.yaml");
  ASSERT_TRUE(paralysed.status.ok()) << paralysed.status.message;
  const auto& h = healthy.end_inspiration.measures;
  const auto& p = paralysed.end_inspiration.measures;
  EXPECT_GT(p.delta_V_ml, 0);
  EXPECT_LT(p.delta_V_ml, 0.6 * h.delta_V_ml);   // the paper: about halved
  EXPECT_GT(p.delta_V_ml, 0.3 * h.delta_V_ml);
  EXPECT_GT(p.delta_H_right_mm, 0.8 * h.delta_H_right_mm);   // the active dome descends as before
  EXPECT_LT(p.delta_H_left_mm, 0);                           // the paralysed dome rises
}

TEST(Samples, RunsAreDeterministic) {
  const auto a = run_sample("trunk-healthy.yaml");
  const auto b = run_sample("trunk-healthy.yaml");
  EXPECT_EQ(a.final.measures.delta_V_ml, b.final.measures.delta_V_ml);   // bit for bit
  EXPECT_EQ(a.final.max_displacement, b.final.max_displacement);
}

TEST(Cli, SimulateWritesSummaryMonitorsAndFrames) {
  const fs::path out = fresh_dir("phrenic-cli-simulate");
  ASSERT_EQ(run_phrenic("simulate " PHRENIC_SAMPLES "/trunk-healthy.yaml --quiet --out " + out.string(),
                    (out / "log.txt").string()), 0)
      << read_text((out / "log.txt").string());
  const auto summary = nlohmann::json::parse(read_text((out / "summary.json").string()));
  for (const char* key : {"steps", "substeps", "wall_s", "steps_per_s", "particles", "stable", "volumes",
                          "measures", "parameters"})
    EXPECT_TRUE(summary.contains(key)) << key;
  for (const char* key : {"delta_V_ml", "delta_V_percent", "delta_L_mm", "delta_H_mm", "delta_R_mm"})
    EXPECT_TRUE(summary["measures"].contains(key)) << key;
  EXPECT_EQ(summary["steps"].get<int>(), 4500);
  EXPECT_EQ(summary["particles"].get<int>(), 252);
  EXPECT_TRUE(summary["volumes"]["abdomen"].contains("max_rel_error"));
  EXPECT_TRUE(fs::exists(out / "monitors.csv"));
  EXPECT_TRUE(fs::exists(out / "frames.pvd"));
  EXPECT_TRUE(fs::exists(out / "frame_000000.vtp"));
  EXPECT_TRUE(fs::exists(out / "end_inspiration.vtp"));
  const std::string csv = read_text((out / "monitors.csv").string());
  EXPECT_EQ(csv.find("nan"), std::string::npos);
  EXPECT_EQ(csv.find("inf"), std::string::npos);
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_NE(e.path().filename().string().rfind(".partial", 0), 0u) << "left a partial folder";
}

TEST(Cli, BadSceneExitsTwoAndWritesNothing) {
  const fs::path out = fresh_dir("phrenic-cli-bad");
  const fs::path scene = out / "bad.yaml";
  std::ofstream(scene) << "geometry: {pml: missing.pml}\nmaterials: {}\n";
  const fs::path target = out / "result";
  EXPECT_EQ(run_phrenic("simulate " + scene.string() + " --out " + target.string(), (out / "log.txt").string()), 2);
  const std::string log = read_text((out / "log.txt").string());
  EXPECT_EQ(log.rfind("error: ", 0), 0u) << log;
  EXPECT_NE(log.find("missing.pml"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(target));
  EXPECT_EQ(run_phrenic("simulate", (out / "log2.txt").string()), 2);        // usage
  EXPECT_EQ(run_phrenic("simulate --help", (out / "log3.txt").string()), 0);
}

TEST(Cli, DivergenceStopsWithAClearErrorAndNoNaN) {
  // A time step far past the stability bound with sub-stepping capped at 1: compile refuses.
  const fs::path out = fresh_dir("phrenic-cli-stiff");
  std::string text = read_text(PHRENIC_SAMPLES "/trunk-healthy.yaml");
  text.replace(text.find("time_step: 0.001"), 16, "time_step: 0.5");
  text.replace(text.find("integrator:"), 11, "integrator:\n  max_substeps: 1");
  fs::copy_file(PHRENIC_SAMPLES "/human-trunk.pml", out / "human-trunk.pml");
  std::ofstream(out / "stiff.yaml") << text;
  EXPECT_EQ(run_phrenic("simulate " + (out / "stiff.yaml").string() + " --out " + (out / "r").string(),
                    (out / "log.txt").string()), 2);
  const std::string log = read_text((out / "log.txt").string());
  EXPECT_NE(log.find("substeps for stability"), std::string::npos) << log;
}

TEST(Cli, SimulatesAPmlModelDirectly) {
  const fs::path out = fresh_dir("phrenic-cli-pml");
  EXPECT_EQ(run_phrenic("simulate " PHRENIC_TEST_DATA "/camitk/human-trunk.pml --quiet --no-frames --out " + out.string(),
                    (out / "log.txt").string()), 0) << read_text((out / "log.txt").string());
  const auto summary = nlohmann::json::parse(read_text((out / "summary.json").string()));
  EXPECT_TRUE(summary["stable"].get<bool>());
  // no loads, no fibres activated... the model stays at rest
  EXPECT_LT(summary["max_displacement_mm"].get<double>(), 1e-6);
}
