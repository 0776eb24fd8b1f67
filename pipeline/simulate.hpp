// The simulate stage: compile a scene, run it, write what it measured.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "pipeline/scene.hpp"
#include "sim/model.hpp"
#include "sim/monitors.hpp"
#include "sim/step.hpp"

namespace phrenic::pipeline {

struct SimulateOptions {
  std::string out_dir;          // empty: write nothing, only return the result
  bool frames = true;           // .vtp frames and the .pvd series
  bool progress = false;        // a line on stderr every simulated second
};

struct SimulateResult {
  sim::Status status;           // Ok, or why the run stopped
  nlohmann::json summary;       // what summary.json holds
  sim::Sample end_inspiration;  // monitors at the end of inspiration
  sim::Sample final;            // monitors at the end of the run
  double wall_s = 0;            // time spent stepping
  long steps = 0;
};

// Runs the scene. Output files are written into a hidden folder inside out_dir and moved into
// place only when the run succeeds; a run that fails leaves summary.json (stable: false) alone.
SimulateResult simulate(const LoadedScene& scene, const sim::Model& model, const SimulateOptions& options);

}  // namespace phrenic::pipeline
