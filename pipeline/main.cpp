// phrenic: the command-line tool. Exit status 0 on success, 2 for bad usage or bad input (one
// "error:" line naming the file, the place and what was expected), 1 for a failure while running.
#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>

#include "io/errors.hpp"
#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"

namespace {

namespace fs = std::filesystem;
using namespace phrenic;

int run_simulate(const std::string& scene_path, const std::string& loads, const std::string& out_dir,
                 bool no_frames, bool quiet) {
  const std::string ext = fs::path(scene_path).extension().string();
  pipeline::LoadedScene scene;
  if (ext == ".pml") {
    std::string lml = loads;
    const fs::path beside = fs::path(scene_path).replace_extension(".lml");
    if (lml.empty() && fs::exists(beside)) lml = beside.string();
    scene = pipeline::load_pml_scene(scene_path, lml);
  } else {
    if (!loads.empty()) throw io::InputError("--loads: only for a PML model; a scene file names its loads itself");
    scene = pipeline::load_scene(scene_path);
  }
  sim::Model model;
  try {
    model = sim::compile(scene.spec);
  } catch (const sim::CompileError& e) {
    throw io::InputError(scene_path + ": " + e.what());
  }
  if (!quiet)
    std::cerr << "simulate: " << model.n << " particles, " << model.fibres.size() << " fibres, "
              << model.substeps << " substep(s) per " << model.integrator.time_step << " s step\n";
  pipeline::SimulateOptions options;
  options.out_dir = out_dir;
  options.frames = !no_frames;
  options.progress = !quiet;
  const pipeline::SimulateResult r = pipeline::simulate(scene, model, options);
  if (out_dir.empty()) std::cout << r.summary.dump(2) << "\n";
  if (!r.status.ok()) {
    std::cerr << "error: " << scene_path << ": " << r.status.message << "\n";
    return 1;
  }
  if (!quiet) {
    const auto& ms = r.summary["measures"];
    std::cerr << "simulate: " << r.steps << " steps in " << r.wall_s << " s ("
              << r.summary["steps_per_s"].get<double>() << " steps/s); end-inspiration dV = "
              << ms["delta_V_ml"].get<double>() << " ml, dH = " << ms["delta_H_mm"].get<double>()
              << " mm, dL = " << ms["delta_L_mm"].get<double>() << " mm\n";
    if (!out_dir.empty()) std::cerr << "simulate: wrote " << out_dir << "/summary.json\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"phrenic: patient-specific diaphragm and trunk model"};
  app.require_subcommand(1);

  std::string scene, loads, out_dir;
  bool no_frames = false, quiet = false;
  CLI::App* simulate = app.add_subcommand("simulate", "Simulate a scene (YAML) or a PML model");
  simulate->add_option("SCENE", scene, "scene file (.yaml) or PML model (.pml)")->required();
  simulate->add_option("--out", out_dir, "folder for summary.json, monitors.csv and frames (default: print the summary)");
  simulate->add_option("--loads", loads, "LML loads for a PML model (default: the .lml beside it)");
  simulate->add_flag("--no-frames", no_frames, "write no .vtp frames");
  simulate->add_flag("--quiet", quiet, "no progress on stderr");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    if (*simulate) return run_simulate(scene, loads, out_dir, no_frames, quiet);
  } catch (const io::InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
