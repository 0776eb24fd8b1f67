// fit.json and fitted.yaml: what a fit writes.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "pipeline/fit.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json finite_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

}  // namespace

std::string fitted_scene_yaml(const LoadedScene& scene, const FitResult& result, const std::string& folder) {
  // the PML by a path relative to the new folder. An absolute one stays so, unless it lies beside
  // the folder (a run's register/registered.pml beside its fit/): then the outputs move together.
  const fs::path here = fs::absolute(folder).lexically_normal(), pml = fs::absolute(scene.geometry_path).lexically_normal();
  const fs::path beside = pml.lexically_relative(here.parent_path());
  const bool within = !beside.empty() && *beside.begin() != "..";
  const fs::path relative = fs::path(scene.geometry_path).is_absolute() && !within ? fs::path() : fs::relative(pml, here);
  LoadedScene fitted = with_parameters(scene, result.names, result.value);
  fitted.spec.name = scene.spec.name + "-fitted";
  std::string comment = scene.spec.name + " with parameters fitted by phrenic fit (see fit.json):";
  for (size_t j = 0; j < result.names.size(); ++j) comment += (j ? ", " : " ") + result.names[j];
  return scene_yaml(fitted.spec, relative.empty() ? pml.string() : relative.string(), scene.refine, scene.per_particle_scale, comment);
}

json fit_json(const FitResult& r, const FitTargets& targets, const FitOptions& options) {
  json parameters = json::object();
  for (size_t j = 0; j < r.names.size(); ++j) {
    const bool determined = std::find(r.undetermined.begin(), r.undetermined.end(), r.names[j]) == r.undetermined.end();
    parameters[r.names[j]] = {{"value", r.value[j]},   {"std", finite_or_null(r.std[j])}, {"initial", r.initial[j]},
                              {"lower", r.lower[j]},   {"upper", r.upper[j]},             {"unit", options.free[j].info.unit},
                              {"determined", determined}};
    if (!determined) parameters[r.names[j]]["why"] = r.why_undetermined[j];
  }
  json correlation = json::array();
  for (int i = 0; i < r.correlation.rows(); ++i) {
    json row = json::array();
    for (int j = 0; j < r.correlation.cols(); ++j) row.push_back(finite_or_null(r.correlation(i, j)));
    correlation.push_back(row);
  }
  json residuals = json::object();
  json t = json::object();
  double surface2 = 0, curve2 = 0;
  int surface_n = 0, curve_n = 0;
  for (size_t i = 0; i < r.residual_names.size(); ++i) {
    const std::string& name = r.residual_names[i];
    if (name.rfind("surface:", 0) == 0) surface2 += r.residuals[i] * r.residuals[i], ++surface_n;
    else if (name.rfind("volume_curve", 0) == 0) curve2 += r.residuals[i] * r.residuals[i], ++curve_n;
    else residuals[name] = finite_or_null(r.residuals[i]);
  }
  if (surface_n) residuals["surface"] = {{"count", surface_n}, {"sum_of_squares", surface2}};
  if (curve_n) residuals["volume_curve"] = {{"count", curve_n}, {"rms", std::sqrt(curve2 / curve_n)}};
  const FitSigmas& s = options.sigmas;
  if (targets.delta_V_ml) t["delta_V_ml"] = {{"value", *targets.delta_V_ml}, {"sigma", s.volume()}};
  for (const auto& [name, value] : targets.measures)
    t[name] = {{"value", value}, {"sigma", s.measure()}};
  if (targets.reference)
    t["reference"] = {{"path", targets.reference_path}, {"vertices", targets.reference->vertices.size()},
                      {"sigma_mm", s.surface()}};
  if (targets.volume_curve)
    t["volume_curve"] = {{"path", targets.volume_curve->path}, {"points", targets.volume_curve->t_s.size()},
                         {"sigma_ml", s.curve()}};
  json out = {{"parameters", parameters},
              {"names", r.names},
              {"correlation", correlation},
              {"undetermined", r.undetermined},
              {"targets", t},
              {"residuals", residuals},
              {"cost", r.cost},
              {"residual_variance", r.residual_variance},
              {"sigmas_given", r.sigmas_given},
              {"evaluations", r.evaluations},
              {"iterations", r.iterations},
              {"converged", r.converged},
              {"solver_message", r.message},
              {"fd_step", options.fd_step},
              {"wall_s", r.wall_s},
              {"measures", r.measures},
              {"history", r.history},
              {"notes", r.notes}};
  if (!r.surface.is_null()) out["surface"] = r.surface;
  return out;
}

}  // namespace phrenic::pipeline
