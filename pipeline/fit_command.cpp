// phrenic fit: reads the targets, runs the fit, writes its folder atomically.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>
#include <unistd.h>

#include "io/errors.hpp"
#include "io/trace.hpp"
#include "io/vtk.hpp"
#include "pipeline/commands.hpp"
#include "pipeline/compare.hpp"
#include "pipeline/files.hpp"
#include "pipeline/fit.hpp"
#include "pipeline/simulate.hpp"
#include "registration/transform.hpp"
#include "sim/model.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;

namespace {

// "a=1,b=2" → {a: 1, b: 2}; every key must be one of `keys` (any key when `keys` is empty).
std::map<std::string, double> parse_pairs(const std::string& text, const std::string& option,
                                          const std::vector<std::string>& keys) {
  std::map<std::string, double> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    std::string known;
    for (const auto& k : keys) known += (known.empty() ? "" : ", ") + k;
    if (eq == std::string::npos || (!keys.empty() && std::find(keys.begin(), keys.end(), key) == keys.end()))
      throw io::InputError(option + ": '" + item + "': expected KEY=VALUE" + (known.empty() ? "" : " with KEY one of " + known));
    if (out.count(key)) throw io::InputError(option + ": " + key + " is given twice");
    const std::string value = item.substr(eq + 1);
    const std::optional<double> v = parse_finite(value);
    if (!v) throw io::InputError(option + ": " + key + ": '" + value + "' is not a finite number");
    out[key] = *v;
  }
  return out;
}

// The reference must be in the scene's frame: an axes code that says otherwise is refused (a fit
// compares surfaces where they are; `phrenic register` brings a scene onto a patient).
void check_reference_axes(const sim::SceneSpec& spec, const std::string& code) {
  if (code.empty()) return;
  registration::AnatomicalAxes axes;
  try {
    axes = registration::parse_axes(code);
  } catch (const std::invalid_argument& e) {
    throw io::InputError(std::string("--reference-axes: ") + e.what());
  }
  const double agree = std::min(axes.superior.dot(spec.measures.superior.normalized()), axes.left.dot(spec.measures.left.normalized()));
  if (agree < 1 - 1e-6)
    throw io::InputError("--reference-axes " + code +
                         ": the reference's axes are not the scene's (measures.superior and measures.left); a fit compares "
                         "the surfaces where they are, so bring the scene onto the patient first (phrenic register)");
}

// ΔV over time from a trace's column (ml), for --trace.
FitTargets::Curve volume_curve(const std::string& path, const std::string& column, const std::string& time_column) {
  if (column.empty()) throw io::InputError("--trace: needs --volume-column (the column of the measured ΔV, ml)");
  io::TraceReadOptions o;
  o.column = column;
  o.time_column = time_column;
  const io::Trace t = io::read_trace(path, o);
  FitTargets::Curve c;
  c.path = path;
  for (size_t i = 0; i < t.t.size(); ++i) {
    c.t_s.push_back(t.t[i] - t.t.front());
    c.delta_V_ml.push_back(t.value[i]);
  }
  for (const auto& w : t.warnings) std::cerr << "fit: " << path << ": " << w << "\n";
  return c;
}

}  // namespace

namespace {

int fit_into(const FitArgs& a);

}  // namespace

// A fit refused or failed before it wrote anything leaves no folder it made.
int run_fit(const FitArgs& a) {
  const bool existed = !a.out_dir.empty() && fs::exists(a.out_dir);
  try {
    return fit_into(a);
  } catch (...) {
    std::error_code ignored;
    if (!existed && !a.out_dir.empty() && fs::is_directory(a.out_dir) && fs::is_empty(a.out_dir, ignored))
      fs::remove(a.out_dir, ignored);
    throw;
  }
}

namespace {

int fit_into(const FitArgs& a) {
  if (a.out_dir.empty()) throw io::InputError("--out: required (the folder for fit.json and fitted.yaml)");
  if (fs::exists(a.out_dir) && !fs::is_directory(a.out_dir)) throw io::InputError("--out " + a.out_dir + ": exists and is not a folder");
  const std::string ext = fs::path(a.scene).extension().string();
  if (ext != ".yaml" && ext != ".yml") throw io::InputError(a.scene + ": fit needs a scene file (.yaml), which fitted.yaml rewrites");
  if (a.threads < 0) throw io::InputError("--threads: expected 0 (every core) or more");
  if (a.max_iterations < 1) throw io::InputError("--max-iterations: expected 1 or more");
  if (!(a.fd_step > 0 && a.fd_step < 0.5)) throw io::InputError("--fd-step: expected a number in (0, 0.5)");
  const LoadedScene scene = load_scene(a.scene);

  FitTargets targets;
  if (a.has_delta_v) {
    if (!std::isfinite(a.delta_v)) throw io::InputError("--delta-v: expected a finite volume in ml");
    targets.delta_V_ml = a.delta_v;
  }
  // dL, dH, dR, or any end-inspiration measure by its summary.json name (checked once simulated)
  for (const auto& [key, v] : parse_pairs(a.measures, "--measures", {})) {
    const std::string name = key == "dL" ? "delta_L_mm" : key == "dH" ? "delta_H_mm" : key == "dR" ? "delta_R_mm" : key;
    if (name.rfind("delta_", 0) != 0 || name == "delta_V_ml" || name == "delta_V_percent")
      throw io::InputError("--measures: '" + key + "': expected dL, dH, dR or a measure's name (delta_..._mm; ΔV is --delta-v)");
    if (targets.measures.count(name)) throw io::InputError("--measures: " + name + " is given twice");
    targets.measures[name] = v;
  }
  if (!a.reference.empty()) {
    check_reference_axes(scene.spec, a.reference_axes);
    targets.reference = read_measurable_surface(a.reference);
    targets.reference_path = a.reference;
  } else if (!a.reference_axes.empty()) {
    throw io::InputError("--reference-axes: only with --reference");
  }
  if (!a.trace.empty()) targets.volume_curve = volume_curve(a.trace, a.volume_column, a.time_column);
  else if (!a.volume_column.empty()) throw io::InputError("--volume-column: only with --trace");

  FitOptions options;
  options.free = parse_free(scene.spec, a.free);
  for (const auto& [key, v] : parse_pairs(a.sigma, "--sigma", {"dV", "measures", "surface", "curve"})) {
    if (!(v > 0)) throw io::InputError("--sigma " + key + ": expected an uncertainty > 0");
    if (key == "dV") options.sigmas.delta_V_ml = v;
    if (key == "measures") options.sigmas.measure_mm = v;
    if (key == "surface") options.sigmas.surface_mm = v;
    if (key == "curve") options.sigmas.curve_ml = v;
  }
  options.threads = a.threads;
  options.max_iterations = a.max_iterations;
  options.fd_step = a.fd_step;
  options.progress = !a.quiet;

  if (!a.quiet) {
    std::cerr << "fit: " << scene.spec.geometry.positions.size() << " particles; free:";
    for (const auto& f : options.free) std::cerr << " " << f.info.name << " [" << f.lower << ", " << f.upper << "]";
    std::cerr << "\n";
  }
  // fitted.yaml must be writable, and say what was fitted, at any value the fit may reach: tried
  // before the fit, at the initial values and at both bounds
  auto check_fitted_yaml = [&](const std::vector<std::string>& names, const Eigen::VectorXd& values) {
    FitResult trial;
    trial.names = names;
    trial.value = values;
    // in a hidden folder of its own, which the next run removes if this one is killed
    const fs::path folder = fs::path(a.out_dir) / (".partial-fitcheck-" + std::to_string(::getpid()));
    RemovedFolder remove_check(folder);
    fs::create_directories(folder);
    const fs::path check = folder / "fitted.yaml";
    write_file_atomically(check.string(), fitted_scene_yaml(scene, trial, folder.string()));
    const LoadedScene back = load_scene(check.string());
    for (size_t k = 0; k < names.size(); ++k) {
      const double now = describe_parameter(back.spec, names[k]).value;
      if (!(std::abs(now - values[k]) <= 1e-9 * std::abs(values[k])))
        throw std::runtime_error("fitted.yaml would state " + names[k] + " = " + std::to_string(now) + " where the fit has " +
                                 std::to_string(values[k]));
    }
  };
  {
    std::vector<std::string> names;
    Eigen::VectorXd initial(options.free.size()), lower(options.free.size()), upper(options.free.size());
    for (size_t k = 0; k < options.free.size(); ++k) {
      names.push_back(options.free[k].info.name);
      initial[k] = std::clamp(options.free[k].info.value, options.free[k].lower, options.free[k].upper);
      lower[k] = options.free[k].lower;
      upper[k] = options.free[k].upper;
    }
    for (const Eigen::VectorXd* v : {&initial, &lower, &upper}) check_fitted_yaml(names, *v);
  }
  const FitResult result = fit(scene, targets, options);
  nlohmann::json j = fit_json(result, targets, options);
  j["scene"] = a.scene;

  // The fitted scene, run once over its whole duration; everything goes to a hidden folder first.
  const fs::path dir(a.out_dir);
  const StagingFolder partial(dir);
  check_fitted_yaml(result.names, result.value);   // written and read back in a hidden folder of its own
  write_file_atomically((partial / "fitted.yaml").string(), fitted_scene_yaml(scene, result, a.out_dir));
  const LoadedScene fitted = with_parameters(scene, result.names, result.value);
  SimulateOptions so;
  so.out_dir = partial.path().string();
  so.frames = false;
  const SimulateResult run = simulate(fitted, sim::compile(fitted.spec), so);
  j["fitted_run"] = {{"stable", run.status.ok()}, {"summary", "summary.json"}};
  if (run.status.ok())
    io::write_vtp((partial / "end_inspiration_diaphragm.vtp").string(), diaphragm_mesh(fitted).at(run.end_inspiration_x));
  else
    j["fitted_run"]["error"] = run.status.message;
  write_json_atomically((partial / "fit.json").string(), j);
  partial.publish({"fit.json", "fitted.yaml", "summary.json", "monitors.csv", "end_inspiration_diaphragm.vtp"});

  if (!a.quiet) {
    std::cerr << "fit: " << (result.converged ? "converged" : "stopped") << " after " << result.iterations << " iterations, "
              << result.evaluations << " simulations, " << result.wall_s << " s (" << result.message << ")\n";
    for (size_t k = 0; k < result.names.size(); ++k)
      std::cerr << "fit: " << result.names[k] << " = " << result.value[k] << " ± " << result.std[k] << " " << options.free[k].info.unit
                << (result.why_undetermined[k].empty() ? "" : "  (not determined: " + result.why_undetermined[k] + ")")
                << "\n";
    for (const auto& n : result.notes) std::cerr << "fit: note: " << n << "\n";
    std::cerr << "fit: wrote " << (dir / "fit.json").string() << ", fitted.yaml, summary.json\n";
  }
  if (!run.status.ok()) {
    std::cerr << "error: " << a.scene << ": the fitted scene does not run to its end: " << run.status.message << "\n";
    return 1;
  }
  return 0;
}

}  // namespace

}  // namespace phrenic::pipeline
