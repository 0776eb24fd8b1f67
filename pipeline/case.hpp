// Case files (YAML) for `phrenic run`: one patient's inputs and what to do with them, every
// default filled in. The schema (type, default and range of every key) is in docs/case.md.
//
// load_case() checks everything it can before a stage runs: unknown keys and out-of-range values
// ("FILE:LINE: key: what was expected"), files that do not exist, axes codes that are not codes,
// and a patient surface whose dome does not face the superior axis its code declares.
#pragma once
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "pipeline/labels.hpp"
#include <vector>

namespace phrenic::pipeline {

// A surface the case names: a file (any format io::read_surface reads), its axes, its units.
struct CaseSurface {
  std::string path;                    // absolute, or relative to the working folder
  std::string axes;                    // an axes code (LSA, LPS, RAS...): its +x +y +z
  double scale_to_mm = 1;              // units: mm 1, cm 10, m 1000
  std::vector<std::string> repairs;    // as `phrenic convert --repair`
  LabelInput labels;                   // a label image (NIfTI, a slice stack's .json): labels, face
};

enum class Calibration { None, DeltaV, Measures, Reference };

struct CaseSpec {
  std::string path;                    // the case file
  std::string name;
  bool synthetic = false;              // the reference is made by phrenic (a twin), and said so
  std::string description;
  CaseSurface patient;                 // end-expiration diaphragm
  std::optional<CaseSurface> reference;   // end-inspiration diaphragm
  std::string template_scene;          // a scene file (.yaml)
  bool similarity = false;             // registration estimates a uniform scale too

  // What was measured on the patient: ΔV (ml) and measures by their summary.json names (mm).
  std::optional<double> measured_delta_V_ml;
  std::map<std::string, double> measured;   // delta_L_mm, delta_H_mm, ...
  // Further columns for the report's table of measures (e.g. the paper's model), by name.
  std::map<std::string, std::map<std::string, double>> columns;

  Calibration calibration = Calibration::None;
  std::vector<std::string> free;       // the fit's free parameters ("NAME" or "NAME=LO:HI"); empty: fit's defaults
  std::map<std::string, double> sigma; // dV, measures, surface (ml, mm)
  int max_iterations = 30;

  struct Trace {
    std::string path, column, time_column;
    std::optional<double> tidal_volume_ml;
    std::optional<bool> invert;
    double max_duration_s = 0;         // 0: all of it
    double time_step = 0;              // 0: predict's default
  };
  std::optional<Trace> trace;

  int refine = 0;                      // refinements beyond the template's own
  std::string integrator;              // "" (the scene's), auto, explicit, implicit
  double time_step = 0;                // s; 0: the scene's
  std::string error_estimate = "time_step";   // none, time_step, time_step_and_refine
  int threads = 0;                     // 0: every core; results do not depend on it
  std::uint64_t seed = 1;              // the comparison's area sampling
  double sample_density = 2;           // comparison samples per mm²

  bool write_frames = false;           // simulate/ frames
  bool write_html = true;              // report.html

  nlohmann::json effective;            // the case with every default filled in (report.json)
};

// Reads and checks a case file; io::InputError ("FILE:LINE: key: ...") on any problem.
CaseSpec load_case(const std::string& path);

// Refuses (io::InputError naming the file and the code) a surface whose dome does not face
// the superior axis of `axes`: its rim must lie below its middle along that axis.
void check_dome_faces_superior(const std::string& path, const std::string& axes, const std::string& key);

}  // namespace phrenic::pipeline
