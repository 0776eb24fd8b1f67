// The predict stage (phrenic predict): the diaphragm over a real breathing trace. The trace's
// breaths become the activation A(t) (pipeline/breathing.hpp), scaled so that the mean tidal
// volume is what the user gives, or so that the deepest breath reaches the scene's full
// activation; the scene is simulated over the whole trace and recorded as a 4D-CT would bin it.
// Definitions in docs/predict.md.
#pragma once
#include <Eigen/Core>
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "io/surface.hpp"
#include "io/trace.hpp"
#include "pipeline/breathing.hpp"
#include "pipeline/scene.hpp"

namespace phrenic::pipeline {

// Parameter uncertainty to carry into the prediction: the fit's free parameters at their values,
// each with its standard deviation, and their correlation.
struct ParameterUncertainty {
  std::vector<std::string> names;
  Eigen::VectorXd value, std;
  Eigen::MatrixXd correlation;
};

// fit.json's parameters (value, std, correlation); io::InputError naming the file for a file that
// is not a fit's, or a parameter whose deviation is not finite (undetermined: it cannot be carried).
ParameterUncertainty read_fit(const std::string& path);

struct PredictOptions {
  std::optional<double> tidal_volume_ml;   // calibrate A's scale to this mean tidal volume
  std::optional<bool> invert;              // the trace's polarity (default: detected)
  double time_step = 0;                    // s; 0: the scene's
  double max_duration_s = 0;               // simulate at most this much of the trace; 0: all of it
  std::optional<ParameterUncertainty> uncertainty;   // per-vertex Sigma on the phases
  int threads = 0;                         // simulations at once (the uncertainty's); 0: every core
  bool progress = false;
};

struct PredictResult {
  BreathAnalysis breaths;                  // every breath of the trace (predict.json: those simulated)
  double scale = 1;                        // A = clamp(scale (s − b) / mean_amplitude, 0, 1)
  int clipped = 0;                         // activation samples above 1, clipped
  std::vector<std::array<double, 2>> activation;   // (t, A), t from the first breath's start
  std::vector<io::Surface> phases;         // 10 amplitude bins of the inhale, diaphragm only
  io::Surface envelope;                    // rest diaphragm with Excursion and Direction
  std::string apex_csv;                    // apex.csv's text
  nlohmann::json summary;                  // the run's summary.json
  nlohmann::json json;                     // predict.json
};

// Runs the prediction; io::InputError for a trace with no usable breath or a scene without a
// diaphragm or pulmonary volume, std::runtime_error when a simulation fails or the tidal volume
// cannot be reached with A ≤ 1.
PredictResult predict(const LoadedScene& scene, const io::Trace& trace, const PredictOptions& options);

// The prediction's folder, written atomically: phases/phase_00.vtp … phase_90.vtp, phases.pvd,
// envelope.vtp, apex.csv, summary.json, predict.json.
void write_prediction(const std::string& out_dir, const PredictResult& result);

}  // namespace phrenic::pipeline
