// Every sample runs as a test, and the command line keeps its promises (exit codes, files).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/vtk.hpp"
#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"
#include "sim/stability.hpp"
#include "test_util.hpp"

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

using phrenic::test::read_file;

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace

// The healthy sample in physical units keeps the physiology of the per-particle model it
// replaced (ΔV 406 ml at the end of inspiration): within ±10 %, both domes descending.
TEST(Samples, HealthyTrunkBreathesIn) {
  const auto r = run_sample("trunk-healthy.yaml");
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  const auto& m = r.end_inspiration.measures;
  EXPECT_NEAR(m.delta_V_ml, 406, 40.6);   // the thorax gains volume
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

// The authors' 252-particle model with the paper's per-particle parameters runs as published.
TEST(Samples, PaperModelBreathesIn) {
  const auto r = run_sample("trunk-paper.yaml");
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  const auto& m = r.end_inspiration.measures;
  EXPECT_NEAR(m.delta_V_ml, 405.7, 0.5);   // as measured before the physical parametrization existed
  EXPECT_GT(m.delta_H_left_mm, 0);
  EXPECT_GT(m.delta_H_right_mm, 0);
  EXPECT_EQ(r.summary["particles"].get<int>(), 252);
}

TEST(Samples, RunsAreDeterministic) {
  const auto a = run_sample("trunk-healthy.yaml");
  const auto b = run_sample("trunk-healthy.yaml");
  EXPECT_EQ(a.final.measures.delta_V_ml, b.final.measures.delta_V_ml);   // bit for bit
  EXPECT_EQ(a.final.max_displacement, b.final.max_displacement);
}

// Frames label each triangle with its component (the cell array Region): the triangles of the
// scene's diaphragm in end_inspiration.vtp are diaphragm_surface()'s, corner for corner.
TEST(Samples, EndInspirationFrameRegionIsTheDiaphragmSurface) {
  auto scene = pipeline::load_scene(std::string(PHRENIC_SAMPLES) + "/trunk-healthy.yaml");
  scene.spec.integrator.duration = scene.spec.activation.end_inspiration();   // inspiration only,
  scene.spec.output.frame_every = 0;                                          // one frame
  const sim::Model model = sim::compile(scene.spec);
  const fs::path out = fresh_dir("phrenic-frame-regions");
  pipeline::SimulateOptions options;
  options.out_dir = out.string();
  const auto r = pipeline::simulate(scene, model, options);
  ASSERT_TRUE(r.status.ok()) << r.status.message;

  const io::Surface frame = io::read_vtp((out / "end_inspiration.vtp").string());
  ASSERT_EQ(frame.triangle_region.size(), frame.triangles.size());
  const auto& names = frame.region_names;
  EXPECT_NE(std::find(names.begin(), names.end(), "abdomen"), names.end());
  const auto named = std::find(names.begin(), names.end(), scene.spec.measures.diaphragm);
  ASSERT_NE(named, names.end()) << "no region " << scene.spec.measures.diaphragm;
  for (std::size_t region = 0; region < names.size(); ++region)   // every region owns a triangle
    EXPECT_NE(std::count(frame.triangle_region.begin(), frame.triangle_region.end(), int(region)), 0)
        << names[region];

  std::vector<std::array<int, 3>> kept;
  for (std::size_t t = 0; t < frame.triangles.size(); ++t)
    if (frame.triangle_region[t] == int(named - names.begin())) kept.push_back(frame.triangles[t]);
  const io::Surface diaphragm = pipeline::diaphragm_surface(scene, r.end_inspiration_x);
  ASSERT_FALSE(diaphragm.triangles.empty());
  ASSERT_EQ(kept.size(), diaphragm.triangles.size());
  std::size_t differing = 0;
  for (std::size_t t = 0; t < kept.size(); ++t)
    for (int k = 0; k < 3; ++k)
      differing += frame.vertices[kept[t][k]] != diaphragm.vertices[diaphragm.triangles[t][k]];
  EXPECT_EQ(differing, 0u) << "corners of the diaphragm region that are not diaphragm_surface()'s";
}

TEST(Cli, SimulateWritesSummaryMonitorsAndFrames) {
  const fs::path out = fresh_dir("phrenic-cli-simulate");
  ASSERT_EQ(run_phrenic("simulate " PHRENIC_SAMPLES "/trunk-healthy.yaml --quiet --out " + out.string(),
                    (out / "log.txt").string()), 0)
      << read_file((out / "log.txt").string());
  const auto summary = nlohmann::json::parse(read_file((out / "summary.json").string()));
  for (const char* key : {"steps", "substeps", "wall_s", "steps_per_s", "particles", "stable", "volumes",
                          "measures", "parameters"})
    EXPECT_TRUE(summary.contains(key)) << key;
  for (const char* key : {"delta_V_ml", "delta_V_percent", "delta_L_mm", "delta_H_mm", "delta_R_mm"})
    EXPECT_TRUE(summary["measures"].contains(key)) << key;
  EXPECT_EQ(summary["steps"].get<int>(), 4500);
  EXPECT_EQ(summary["particles"].get<int>(), 643);   // the sample's geometry is refined once
  EXPECT_TRUE(summary["volumes"]["abdomen"].contains("max_rel_error"));
  // the seed of the stability estimate's random start, which sets the substeps (issue 17)
  EXPECT_EQ(summary["parameters"]["omega_max_seed"].get<unsigned>(), sim::kOmegaMaxSeed);
  EXPECT_TRUE(fs::exists(out / "monitors.csv"));
  EXPECT_TRUE(fs::exists(out / "frames.pvd"));
  EXPECT_TRUE(fs::exists(out / "frame_000000.vtp"));
  EXPECT_TRUE(fs::exists(out / "end_inspiration.vtp"));
  const std::string csv = read_file((out / "monitors.csv").string());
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
  const std::string log = read_file((out / "log.txt").string());
  EXPECT_EQ(log.rfind("error: ", 0), 0u) << log;
  EXPECT_NE(log.find("missing.pml"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(target));
  EXPECT_EQ(run_phrenic("simulate", (out / "log2.txt").string()), 2);        // usage
  EXPECT_EQ(run_phrenic("simulate --help", (out / "log3.txt").string()), 0);
}

TEST(Cli, DivergenceStopsWithAClearErrorAndNoNaN) {
  // A time step far past the stability bound with sub-stepping capped at 1: compile refuses.
  const fs::path out = fresh_dir("phrenic-cli-stiff");
  std::string text = read_file(PHRENIC_SAMPLES "/trunk-healthy.yaml");
  text.replace(text.find("time_step: 0.001"), 16, "time_step: 0.5");
  text.replace(text.find("integrator:"), 11, "integrator:\n  max_substeps: 1\n  type: semi_implicit_euler");
  fs::copy_file(PHRENIC_SAMPLES "/human-trunk.pml", out / "human-trunk.pml");
  std::ofstream(out / "stiff.yaml") << text;
  EXPECT_EQ(run_phrenic("simulate " + (out / "stiff.yaml").string() + " --out " + (out / "r").string(),
                    (out / "log.txt").string()), 2);
  const std::string log = read_file((out / "log.txt").string());
  EXPECT_NE(log.find("substeps for stability"), std::string::npos) << log;
}

TEST(Cli, SimulatesAPmlModelDirectly) {
  const fs::path out = fresh_dir("phrenic-cli-pml");
  EXPECT_EQ(run_phrenic("simulate " PHRENIC_TEST_DATA "/camitk/human-trunk.pml --quiet --no-frames --out " + out.string(),
                    (out / "log.txt").string()), 0) << read_file((out / "log.txt").string());
  const auto summary = nlohmann::json::parse(read_file((out / "summary.json").string()));
  EXPECT_TRUE(summary["stable"].get<bool>());
  // no loads, no fibres activated... the model stays at rest
  EXPECT_LT(summary["max_displacement_mm"].get<double>(), 1e-6);
}

// phrenic check / convert: every bad mesh gets a clear answer, bad files exit 2 and write nothing.
TEST(Cli, CheckAnswersEveryBadMesh) {
  const fs::path out = fresh_dir("phrenic-cli-check");
  int loaded = 0, refused = 0;
  for (const auto& e : fs::directory_iterator(PHRENIC_TEST_DATA "/bad-meshes")) {
    if (e.path().extension() == ".md") continue;
    const std::string log = (out / (e.path().filename().string() + ".log")).string();
    const int status = run_phrenic("check --json " + e.path().string(), log);
    const std::string text = read_file(log);
    if (status == 0) {
      const auto j = nlohmann::json::parse(text);
      EXPECT_GT(j["faces"].get<int>(), 0) << e.path();
      for (const char* key : {"vertices", "faces", "closed", "manifold", "components", "boundary_edges", "bbox_mm", "problems"})
        EXPECT_TRUE(j.contains(key)) << key << " in " << e.path();
      ++loaded;
    } else {
      EXPECT_EQ(status, 2) << e.path() << ": " << text;
      EXPECT_EQ(text.rfind("error: " + e.path().string(), 0), 0u) << text;
      EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << "one line: " << text;
      ++refused;
    }
  }
  EXPECT_EQ(loaded, 11);
  EXPECT_EQ(refused, 13);
}

TEST(Cli, CheckReportsTheRealDefects) {
  const fs::path out = fresh_dir("phrenic-cli-check2");
  ASSERT_EQ(run_phrenic("check --json " PHRENIC_TEST_DATA "/bad-meshes/joined_tetrahedra.obj", (out / "j.log").string()), 0);
  const auto j = nlohmann::json::parse(read_file((out / "j.log").string()));
  EXPECT_FALSE(j["manifold"].get<bool>());
  EXPECT_GT(j["nonmanifold_edges"].get<int>(), 0);
  ASSERT_EQ(run_phrenic("check --json " PHRENIC_TEST_DATA "/bodyparts3d/liver_FMA7197.obj", (out / "l.log").string()), 0);
  const auto liver = nlohmann::json::parse(read_file((out / "l.log").string()));
  EXPECT_TRUE(liver["closed"].get<bool>());
  EXPECT_NEAR(liver["volume_mm3"].get<double>() / 1000, 1568.1, 0.1);
}

TEST(Cli, BadFilesExitTwoAndWriteNothing) {
  const fs::path out = fresh_dir("phrenic-cli-badfiles");
  std::ofstream(out / "empty.stl").close();
  std::ofstream(out / "garbage.ply") << "this is not a mesh\n\x01\x02";
  {
    std::ofstream stl(out / "truncated.stl", std::ios::binary);
    std::string header(80, ' ');
    stl << header;
    const uint32_t facets = 1000;
    stl.write(reinterpret_cast<const char*>(&facets), 4);
    stl << std::string(50 * 3, '\0');
  }
  fs::create_directories(out / "a-directory.obj");
  for (const std::string name : {"empty.stl", "garbage.ply", "truncated.stl", "a-directory.obj", "missing.off"}) {
    const fs::path target = out / (name + ".vtp");
    const std::string log = (out / (name + ".log")).string();
    EXPECT_EQ(run_phrenic("convert " + (out / name).string() + " " + target.string(), log), 2) << read_file(log);
    const std::string text = read_file(log);
    EXPECT_NE(text.find((out / name).string()), std::string::npos) << text;
    EXPECT_FALSE(fs::exists(target)) << target;
    EXPECT_EQ(run_phrenic("check " + (out / name).string(), log), 2) << read_file(log);
  }
}

TEST(Cli, ConvertRepairsAndRoundTripsCanonicalPml) {
  const fs::path out = fresh_dir("phrenic-cli-convert");
  const fs::path vtp = out / "diaphragm.vtp";
  ASSERT_EQ(run_phrenic("convert " PHRENIC_TEST_DATA "/bodyparts3d/diaphragm_FMA13295.obj " + vtp.string() +
                            " --repair weld,drop-degenerate,orient",
                        (out / "c.log").string()), 0) << read_file((out / "c.log").string());
  ASSERT_EQ(run_phrenic("check --json " + vtp.string(), (out / "k.log").string()), 0);
  const auto j = nlohmann::json::parse(read_file((out / "k.log").string()));
  EXPECT_EQ(j["duplicate_vertices"].get<int>(), 0);
  EXPECT_EQ(j["degenerate_faces"].get<int>(), 0);
  EXPECT_EQ(run_phrenic("convert x.obj y.vtp --repair polish", (out / "bad.log").string()), 2);
  // PML to PML: CamiTK's canonical form, byte for byte
  const fs::path pml = out / "trunk.pml";
  ASSERT_EQ(run_phrenic("convert " PHRENIC_TEST_DATA "/camitk/human-trunk.pml " + pml.string(), (out / "p.log").string()), 0);
  EXPECT_EQ(read_file(pml.string()), read_file(PHRENIC_TEST_DATA "/camitk/human-trunk.pml"));
}

// A run that compiles but fails while running: exit 1, one error line, only a summary.json that
// says so, no frames and no partial folder, and no NaN anywhere. One dome particle is flung 5 m
// upward within the first step, far beyond twice the model's size: the explicit step reports the
// divergence at that step; the implicit one cannot converge through it and says so.
TEST(Cli, RuntimeFailureExitsOneAndLeavesOnlyTheSummary) {
  for (const auto& [type, expected] : {std::pair{"semi_implicit_euler", "diverged at t = 0.001 s"},
                                       std::pair{"implicit_euler", "the implicit step did not converge at t = "}}) {
    const fs::path out = fresh_dir(std::string("phrenic-cli-diverge-") + type);
    std::string text = read_file(PHRENIC_SAMPLES "/trunk-healthy.yaml");
    const std::string key = "boundaries:\n";
    text.replace(text.find(key), key.size(),
                 key + "  fling: {where: {ids: [10]}, direction: [0, 1, 0], value: [[0, 0], [0.001, 5000]]}\n");
    const std::string integrator = "integrator:\n";
    text.replace(text.find(integrator), integrator.size(), integrator + "  type: " + type + "\n");
    fs::copy_file(PHRENIC_SAMPLES "/human-trunk.pml", out / "human-trunk.pml");
    std::ofstream(out / "fling.yaml") << text;
    const fs::path result = out / "result";
    fs::create_directories(result);
    std::ofstream(result / "frame_000100.vtp") << "an old frame";   // from an earlier run
    const std::string log = (out / "log.txt").string();
    ASSERT_EQ(run_phrenic("simulate " + (out / "fling.yaml").string() + " --quiet --out " + result.string(), log), 1)
        << read_file(log);
    const std::string message = read_file(log);
    EXPECT_NE(message.find("error: "), std::string::npos) << message;
    EXPECT_NE(message.find(expected), std::string::npos) << message;
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(result)) names.push_back(e.path().filename().string());
    EXPECT_EQ(names, std::vector<std::string>{"summary.json"});
    const std::string summary_text = read_file((result / "summary.json").string());
    EXPECT_EQ(summary_text.find("null"), std::string::npos) << "a NaN written as null";
    const auto summary = nlohmann::json::parse(summary_text);
    EXPECT_FALSE(summary["stable"].get<bool>());
    EXPECT_NE(summary["error"].get<std::string>().find(expected), std::string::npos);
  }
}

// --error-estimate on the paper's model: the estimate (the change at half the substep, times
// h/(h − h')) is within a factor 2 of the true error, measured here against a run at a tenth of the
// scene's substep. The estimate's runs leave the main run's figures as they were.
TEST(ErrorEstimate, TheTimeStepErrorOfThePaperModelIsWithinAFactorTwo) {
  auto scene = pipeline::load_scene(PHRENIC_SAMPLES "/trunk-paper.yaml");
  const sim::Model model = sim::compile(scene.spec);
  pipeline::SimulateOptions options;
  options.error_estimate = pipeline::ErrorEstimate::TimeStep;
  const pipeline::SimulateResult run = pipeline::simulate(scene, model, options);
  ASSERT_TRUE(run.status.ok()) << run.status.message;
  EXPECT_EQ(run.end_inspiration.measures.delta_V_ml, run_sample("trunk-paper.yaml").end_inspiration.measures.delta_V_ml);
  const auto& e = run.summary["error_estimate"];
  ASSERT_TRUE(e.contains("delta_V_ml")) << e.dump();
  EXPECT_NEAR(e["time_step"]["halved_substep_s"].get<double>(), e["time_step"]["substep_s"].get<double>() / 2,
              1e-12 * e["time_step"]["substep_s"].get<double>());
  auto fine = scene;
  fine.spec.integrator.safety /= 16;
  fine.spec.integrator.type = sim::IntegratorType::SemiImplicitEuler;   // the scene's own integrator
  const sim::Model fine_model = sim::compile(fine.spec);
  ASSERT_GE(fine_model.substeps, 8 * model.substeps);
  const pipeline::SimulateResult reference = pipeline::simulate(fine, fine_model, {});
  const double truth = std::abs(run.end_inspiration.measures.delta_V_ml - reference.end_inspiration.measures.delta_V_ml);
  ASSERT_GT(truth, 1e-3);   // ml: an error to estimate
  const double estimate = e["delta_V_ml"].get<double>();
  EXPECT_GT(estimate, truth / 2) << "true error " << truth << " ml";
  EXPECT_LT(estimate, truth * 2) << "true error " << truth << " ml";
}

// --error-estimate-refine on the healthy sample at refine 0: the finer run is the sample itself
// (refine 1), bit for bit, and the estimate adds its 4/3 share to the time step's.
TEST(ErrorEstimate, OneRefinementFinerIsTheSceneRefinedOnceMore) {
  const fs::path dir = fresh_dir("phrenic-error-estimate-refine");
  std::string yaml = read_file(PHRENIC_SAMPLES "/trunk-healthy.yaml");
  yaml.replace(yaml.find("refine: 1"), 9, "refine: 0");
  test::write_file((dir / "coarse.yaml").string(), yaml);
  fs::copy_file(PHRENIC_SAMPLES "/human-trunk.pml", dir / "human-trunk.pml");
  const std::string log = (dir / "log.txt").string();
  ASSERT_EQ(run_phrenic("simulate " + (dir / "coarse.yaml").string() + " --no-frames --error-estimate --error-estimate-refine --out " +
                            (dir / "out").string(),
                        log),
            0)
      << read_file(log);
  const auto summary = nlohmann::json::parse(read_file((dir / "out" / "summary.json").string()));
  const auto& e = summary["error_estimate"];
  EXPECT_EQ(e["refine"]["particles"], 643);
  EXPECT_EQ(e["refine"]["delta_V_ml"].get<double>(), run_sample("trunk-healthy.yaml").end_inspiration.measures.delta_V_ml);
  const double change = std::abs(e["refine"]["delta_V_change_ml"].get<double>());
  EXPECT_GT(change, 10);   // refine 0 is well off refine 1 (docs/model.md)
  EXPECT_GE(e["delta_V_ml"].get<double>(), 4.0 / 3 * change);
  EXPECT_NE(read_file(log).find("estimated error"), std::string::npos);
}

// A per-particle scene cannot be refined for an estimate (it would not be the same model): exit 2
// before anything runs, naming the material.
TEST(ErrorEstimate, RefiningAPerParticleSceneIsRefused) {
  const fs::path dir = fresh_dir("phrenic-error-estimate-refused");
  const std::string log = (dir / "log.txt").string();
  EXPECT_EQ(run_phrenic("simulate " PHRENIC_SAMPLES "/trunk-paper.yaml --error-estimate --error-estimate-refine --out " +
                            (dir / "out").string(),
                        log),
            2);
  const std::string message = read_file(log);
  EXPECT_NE(message.find("per particle"), std::string::npos) << message;
  EXPECT_NE(message.find("materials."), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir / "out" / "summary.json"));
  EXPECT_EQ(run_phrenic("simulate " PHRENIC_SAMPLES "/trunk-paper.yaml --error-estimate-refine", log), 2);
  EXPECT_NE(read_file(log).find("only with --error-estimate"), std::string::npos) << read_file(log);
}

// integrator.type: auto says what it chose and why, in the notes summary.json carries: the healthy
// sample's explicit step would need 24 substeps (backward Euler), the paper's model 2 (explicit).
TEST(Samples, AutoSaysWhichIntegratorItChoseAndWhy) {
  for (const auto& [sample, expected] : {std::pair{"trunk-healthy.yaml", "auto chose implicit_euler: the explicit step needs 24 substep(s)"},
                                         std::pair{"trunk-paper.yaml", "auto chose semi_implicit_euler: the explicit step needs 2 substep(s)"}}) {
    const auto j = run_sample(sample).summary;
    bool found = false;
    for (const auto& note : j["notes"]) found = found || note.get<std::string>().find(expected) != std::string::npos;
    EXPECT_TRUE(found) << sample << ": " << j["notes"].dump();
  }
}
