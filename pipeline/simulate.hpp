// The simulate stage: compile a scene, run it, write what it measured.
#pragma once
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "io/surface.hpp"
#include "pipeline/scene.hpp"
#include "sim/model.hpp"
#include "sim/monitors.hpp"
#include "sim/step.hpp"

namespace phrenic::pipeline {

// What --error-estimate runs besides the scene: nothing, the scene at half its time step, or
// that and the scene one refinement finer.
enum class ErrorEstimate { None, TimeStep, TimeStepAndRefine };

struct SimulateOptions {
  std::string out_dir;          // empty: write nothing, only return the result
  bool frames = true;           // .vtp frames and the .pvd series
  bool progress = false;        // a line on stderr every simulated second
  ErrorEstimate error_estimate = ErrorEstimate::None;   // summary.json's error_estimate
  bool keep_samples = false;    // SimulateResult::samples: the monitors at every monitors.csv row
  // Called at every monitors.csv row with its monitors and the positions (predict's recorders).
  std::function<void(const sim::Sample&, const std::vector<sim::Vec3>&)> observe;
};

struct SimulateResult {
  sim::Status status;           // Ok, or why the run stopped
  nlohmann::json summary;       // what summary.json holds
  sim::Sample end_inspiration;  // monitors at the end of inspiration
  sim::Sample final;            // monitors at the end of the run
  std::vector<sim::Vec3> end_inspiration_x;   // positions at the end of inspiration
  std::vector<sim::Sample> samples;           // with keep_samples: one per monitors.csv row
  double wall_s = 0;            // time spent stepping
  long steps = 0;
};

// Runs the scene. Output files are written into a hidden folder inside out_dir and moved into
// place only when the run succeeds; a run that fails leaves summary.json (stable: false) alone.
SimulateResult simulate(const LoadedScene& scene, const sim::Model& model, const SimulateOptions& options);

// The error of a run's end-inspiration ΔV and diaphragm, estimated by running the scene again at
// half its integration step with the same integrator (half its time step and, for the explicit
// step, half its safety factor; the error of a first-order integrator is twice the change) and, with
// TimeStepAndRefine, one refinement finer (the change to it, as a second-order method's 4/3 of
// it); the two add. JSON: delta_V_ml, diaphragm_max_mm, method, and each part's figures and time.
// `finer`: the scene one refinement finer (default: its file loaded refined once more).
nlohmann::json estimate_error(const LoadedScene& scene, const sim::Model& model, const SimulateResult& run,
                              ErrorEstimate what, const LoadedScene* finer = nullptr);

// Refuses (io::InputError) an estimate the scene cannot have: one refinement finer of a PML model
// or of per-particle materials (refined, they are not the same model).
void check_error_estimate(const LoadedScene& scene, ErrorEstimate what);

// The scene's diaphragm (measures.diaphragm's triangles, repeats dropped) at positions x.
io::Surface diaphragm_surface(const LoadedScene& scene, const std::vector<sim::Vec3>& x);

// The diaphragm as a surface of its own: the particles its triangles use (vertex v is particle
// particle[v]) and its triangles over them.
struct DiaphragmMesh {
  std::vector<int> particle;
  std::vector<std::array<int, 3>> triangles;
  io::Surface at(const std::vector<sim::Vec3>& x) const;   // at the model's positions x
};
DiaphragmMesh diaphragm_mesh(const LoadedScene& scene);

}  // namespace phrenic::pipeline
