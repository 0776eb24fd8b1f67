// phrenic predict: reads the scene, the trace and a fit, runs the prediction, writes its folder
// atomically.
#include <cmath>
#include <filesystem>
#include <iostream>

#include "io/errors.hpp"
#include "io/vtk.hpp"
#include "pipeline/commands.hpp"
#include "pipeline/files.hpp"
#include "pipeline/fit.hpp"
#include "pipeline/predict.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;

void write_prediction(const std::string& out_dir, const PredictResult& r) {
  const fs::path dir(out_dir);
  const StagingFolder partial(dir);
  fs::create_directories(partial / "phases");
  std::vector<io::PvdEntry> entries;
  for (size_t b = 0; b < r.phases.size(); ++b) {
    const std::string name = r.json["phases"][b]["file"].get<std::string>();
    io::write_vtp((partial / name).string(), r.phases[b]);
    entries.push_back({double(10 * b), name});
  }
  io::write_pvd((partial / "phases.pvd").string(), entries);
  io::write_vtp((partial / "envelope.vtp").string(), r.envelope);
  write_file_atomically((partial / "apex.csv").string(), r.apex_csv);
  write_json_atomically((partial / "summary.json").string(), r.summary);
  write_json_atomically((partial / "predict.json").string(), r.json);
  partial.publish({"phases", "phases.pvd", "envelope.vtp", "apex.csv", "summary.json", "predict.json"});
}

int run_predict(const PredictArgs& a) {
  if (a.out_dir.empty()) throw io::InputError("--out: required (the folder for predict.json and the phases)");
  if (fs::exists(a.out_dir) && !fs::is_directory(a.out_dir)) throw io::InputError("--out " + a.out_dir + ": exists and is not a folder");
  if (a.invert && a.no_invert) throw io::InputError("--invert and --no-invert: give one of them");
  if (a.has_tidal_volume && !(a.tidal_volume > 0 && std::isfinite(a.tidal_volume)))
    throw io::InputError("--tidal-volume: expected a volume > 0 ml");
  if (!(a.time_step >= 0 && std::isfinite(a.time_step))) throw io::InputError("--time-step: expected a step > 0 s");
  if (!(a.max_duration >= 0 && std::isfinite(a.max_duration))) throw io::InputError("--max-duration: expected a duration > 0 s");
  if (a.threads < 0) throw io::InputError("--threads: expected 0 (every core) or more");
  const std::string ext = fs::path(a.scene).extension().string();
  if (ext != ".yaml" && ext != ".yml") throw io::InputError(a.scene + ": predict needs a scene file (.yaml)");
  LoadedScene scene = load_scene(a.scene);
  PredictOptions options;
  if (!a.fit.empty()) {
    const ParameterUncertainty u = read_fit(a.fit);
    for (const auto& name : u.names) describe_parameter(scene.spec, name);   // refuses a name the scene lacks
    scene = with_parameters(scene, u.names, u.value);
    options.uncertainty = u;
  }
  io::TraceReadOptions read;
  read.column = a.column;
  read.time_column = a.time_column;
  const io::Trace trace = io::read_trace(a.trace, read);
  if (a.has_tidal_volume) options.tidal_volume_ml = a.tidal_volume;
  if (a.invert) options.invert = true;
  if (a.no_invert) options.invert = false;
  options.time_step = a.time_step;
  options.max_duration_s = a.max_duration;
  options.threads = a.threads;
  options.progress = !a.quiet;

  PredictResult r = predict(scene, trace, options);
  r.json["scene"] = a.scene;
  if (!a.fit.empty()) r.json["fit"] = a.fit;

  write_prediction(a.out_dir, r);
  const fs::path dir(a.out_dir);
  if (!a.quiet) {
    const auto& j = r.json;
    std::cerr << "predict: " << j["breaths"] << " breaths over " << j["duration_s"].get<double>() << " s in "
              << j["run_wall_s"].get<double>() << " s (" << j["real_time_factor"].get<double>() << "x real time); mean tidal volume "
              << j["tidal_volume_ml"]["mean"].get<double>() << " ml; dome SI peak-to-peak left "
              << j["domes"]["left"]["si_peak_to_peak_mm"]["mean"].get<double>() << " mm, right "
              << j["domes"]["right"]["si_peak_to_peak_mm"]["mean"].get<double>() << " mm\n";
    for (const auto& w : j["warnings"]) std::cerr << "predict: warning: " << w.get<std::string>() << "\n";
    std::cerr << "predict: wrote " << (dir / "predict.json").string() << ", apex.csv, envelope.vtp, phases/\n";
  }
  return 0;
}

}  // namespace phrenic::pipeline
