#include "pipeline/predict.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <thread>

#include "io/errors.hpp"
#include "pipeline/fit_parameters.hpp"
#include "pipeline/parallel.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"

namespace phrenic::pipeline {

using nlohmann::json;
using sim::Vec3;

namespace {

constexpr int kPhases = 10;
// The default step over a trace (a scene's own, when coarser): against 1 ms it changes the mean
// tidal volume by 0.07 % and the domes' motion by 0.006 mm (docs/predict.md).
constexpr double kDefaultStep = 0.01;

// What stays the same over every run of one prediction.
struct Setup {
  std::vector<Breath> breaths;             // times from the first breath's start
  double duration = 0, time_step = 0;
  DiaphragmMesh diaphragm;
  std::vector<Vec3> rest;                  // the diaphragm's vertices at rest
  std::array<int, 2> apex{};               // left and right dome apex, as diaphragm vertices
  Vec3 superior, left, anterior;           // unit
};

// One simulation over the trace, recorded.
struct Recording {
  bool ok = false;
  std::string why;
  struct Row {
    double t, activation, delta_V;
    std::array<Vec3, 2> apex;              // displacement of each apex from rest
  };
  std::vector<Row> rows;
  std::array<std::vector<Vec3>, kPhases> phase_sum;
  std::array<int, kPhases> phase_count{};
  std::vector<double> excursion;
  std::vector<Vec3> direction;
  json summary;
  double wall_s = 0;
  // per breath: tidal volume (the largest ΔV in the breath over its start's) and each apex's
  // superior–inferior peak-to-peak excursion
  std::vector<double> tidal_ml;
  std::array<std::vector<double>, 2> si_peak_to_peak;
  double mean_tidal() const {
    double s = 0;
    for (double v : tidal_ml) s += v;
    return tidal_ml.empty() ? 0 : s / double(tidal_ml.size());
  }
};

// Which of the 10 amplitude bins of its breath's inhale the time t falls in, or −1 outside every
// inhale: the amplitude is A(t) over A at the breath's peak, as a 4D-CT sorts by its surrogate.
int phase_bin(const Setup& s, const sim::ActivationSpec& a, double t) {
  for (const Breath& b : s.breaths) {
    if (t < b.start_s || t > b.peak_s) continue;
    const double peak = a.at(b.peak_s);
    if (!(peak > 0)) return -1;
    return std::clamp(int(std::floor(kPhases * a.at(t) / peak)), 0, kPhases - 1);
  }
  return -1;
}

// The monitors.csv rows of a run: every this many steps, a row every ~20 ms.
int row_every(double time_step) { return std::max(1, int(std::lround(0.02 / time_step))); }

// The scene driven by the activation over the trace.
LoadedScene over_trace(const LoadedScene& base, const sim::Table& activation, const Setup& s) {
  LoadedScene scene = base;
  sim::SceneSpec& spec = scene.spec;
  spec.activation.table = activation;
  spec.integrator.time_step = s.time_step;
  spec.integrator.duration = std::ceil(s.duration / s.time_step - 1e-9) * s.time_step;   // the last breath ends inside
  spec.output.frame_every = 0;
  spec.output.monitor_every = row_every(s.time_step);
  return scene;
}

Recording run(const LoadedScene& base, const sim::Table& activation, const Setup& s) {
  Recording rec;
  const LoadedScene scene = over_trace(base, activation, s);
  const sim::SceneSpec& spec = scene.spec;
  sim::Model model;
  try {
    model = sim::compile(spec);
  } catch (const sim::CompileError& e) {
    rec.why = e.what();
    return rec;
  }
  const size_t nv = s.diaphragm.particle.size();
  for (auto& p : rec.phase_sum) p.assign(nv, Vec3::Zero());
  rec.excursion.assign(nv, 0.0);
  rec.direction.assign(nv, Vec3::Zero());
  SimulateOptions o;
  o.frames = false;
  o.observe = [&](const sim::Sample& sample, const std::vector<Vec3>& x) {
    Recording::Row row{sample.t, sample.activation, sample.measures.delta_V_ml, {}};
    for (int side = 0; side < 2; ++side) row.apex[side] = x[s.diaphragm.particle[s.apex[side]]] - s.rest[s.apex[side]];
    rec.rows.push_back(row);
    const int bin = phase_bin(s, spec.activation, sample.t);
    for (size_t v = 0; v < nv; ++v) {
      const Vec3& now = x[s.diaphragm.particle[v]];
      if (bin >= 0) rec.phase_sum[bin][v] += now;
      const Vec3 d = now - s.rest[v];
      if (d.norm() > rec.excursion[v]) {
        rec.excursion[v] = d.norm();
        rec.direction[v] = d.normalized();
      }
    }
    if (bin >= 0) ++rec.phase_count[bin];
  };
  const auto t0 = std::chrono::steady_clock::now();
  const SimulateResult r = simulate(scene, model, o);
  rec.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  rec.summary = r.summary;
  if (!r.status.ok()) {
    rec.why = r.status.message;
    return rec;
  }
  for (const Breath& b : s.breaths) {
    if (b.end_s > spec.integrator.duration + 1e-9) break;   // a breath the run does not finish
    double start = 0, most = -1e300;
    std::array<double, 2> lo{1e300, 1e300}, hi{-1e300, -1e300};
    bool first = true;
    for (const auto& row : rec.rows) {
      if (row.t < b.start_s - 1e-9 || row.t > b.end_s + 1e-9) continue;
      if (first) start = row.delta_V, first = false;
      most = std::max(most, row.delta_V);
      for (int side = 0; side < 2; ++side) {
        const double si = row.apex[side].dot(s.superior);
        lo[side] = std::min(lo[side], si);
        hi[side] = std::max(hi[side], si);
      }
    }
    if (first) continue;
    rec.tidal_ml.push_back(most - start);
    for (int side = 0; side < 2; ++side) rec.si_peak_to_peak[side].push_back(hi[side] - lo[side]);
  }
  rec.ok = true;
  return rec;
}

// The dome apexes: on each side of the diaphragm's rest centroid (along `left`), its highest
// vertex (along `superior`).
std::array<int, 2> apexes(const std::vector<Vec3>& rest, const Vec3& superior, const Vec3& left) {
  Vec3 c = Vec3::Zero();
  for (const auto& x : rest) c += x;
  c /= double(rest.size());
  std::array<int, 2> best{-1, -1};
  for (int v = 0; v < int(rest.size()); ++v) {
    const int side = left.dot(rest[v] - c) > 0 ? 0 : 1;
    if (best[side] < 0 || superior.dot(rest[v]) > superior.dot(rest[best[side]])) best[side] = v;
  }
  return best;
}

template <class F>
double mean_of(const std::vector<Breath>& breaths, F f) {
  double sum = 0;
  for (const Breath& b : breaths) sum += f(b);
  return breaths.empty() ? 0 : sum / double(breaths.size());
}

std::vector<Vec3> phase_mean(const Recording& r, int bin) {
  std::vector<Vec3> x = r.phase_sum[bin];
  for (auto& v : x) v /= double(r.phase_count[bin]);
  return x;
}

json mean_max(const std::vector<double>& v) {
  double sum = 0, most = 0;
  for (double x : v) sum += x, most = std::max(most, x);
  return {{"mean", v.empty() ? 0.0 : sum / double(v.size())}, {"max", most}};
}

std::string apex_csv(const Recording& r, const Setup& s) {
  std::ostringstream out;
  out << "time_s,activation,delta_V_ml,left_si_mm,left_ap_mm,left_lr_mm,right_si_mm,right_ap_mm,right_lr_mm\n";
  out << std::setprecision(10);
  for (const auto& row : r.rows) {
    out << row.t << ',' << row.activation << ',' << row.delta_V;
    for (int side = 0; side < 2; ++side)
      out << ',' << row.apex[side].dot(s.superior) << ',' << row.apex[side].dot(s.anterior) << ',' << row.apex[side].dot(s.left);
    out << '\n';
  }
  return out.str();
}

}  // namespace

ParameterUncertainty read_fit(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw io::InputError(path + ": not a readable file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    throw io::InputError(path + ": not valid JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("names") || !j.contains("parameters") || !j.contains("correlation"))
    throw io::InputError(path + ": not a fit.json (expected names, parameters and correlation, as phrenic fit writes)");
  ParameterUncertainty u;
  try {
    u.names = j["names"].get<std::vector<std::string>>();
    const int n = int(u.names.size());
    u.value.resize(n);
    u.std.resize(n);
    u.correlation.resize(n, n);
    for (int k = 0; k < n; ++k) {
      const json& p = j["parameters"].at(u.names[k]);
      u.value[k] = p.at("value").get<double>();
      if (p.at("std").is_null())
        throw io::InputError(path + ": parameters." + u.names[k] + ".std is null: the fit did not determine it, so its uncertainty cannot be carried into a prediction");
      u.std[k] = p.at("std").get<double>();
      for (int l = 0; l < n; ++l) {
        const json& c = j["correlation"].at(k).at(l);
        u.correlation(k, l) = c.is_null() ? (k == l ? 1.0 : 0.0) : c.get<double>();
      }
    }
  } catch (const json::exception& e) {
    throw io::InputError(path + ": " + e.what());
  }
  return u;
}

PredictResult predict(const LoadedScene& scene, const io::Trace& trace, const PredictOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const sim::SceneSpec& spec = scene.spec;
  if (spec.measures.diaphragm.empty() || spec.measures.pulmonary_volume.empty())
    throw io::InputError(scene.path + ": predict needs measures.diaphragm and measures.pulmonary_volume");
  PredictResult out;
  out.breaths = detect_breaths(trace, options.invert);
  std::vector<std::string> warnings = trace.warnings;
  for (const auto& w : out.breaths.warnings) warnings.push_back(w);

  Setup s;
  const double t0 = out.breaths.breaths.front().start_s;
  for (Breath b : out.breaths.breaths) {
    b.start_s -= t0, b.peak_s -= t0, b.end_s -= t0;
    s.breaths.push_back(b);
  }
  s.duration = s.breaths.back().end_s;
  if (options.max_duration_s > 0) s.duration = std::min(s.duration, options.max_duration_s);
  if (s.breaths.front().end_s > s.duration)
    throw io::InputError(trace.path + ": --max-duration " + std::to_string(options.max_duration_s) + " s ends before the first breath does (at " +
                         std::to_string(s.breaths.front().end_s) + " s)");
  // only whole breaths: a breath the duration cuts feeds neither the phases nor the figures
  while (s.breaths.back().end_s > s.duration + 1e-9) s.breaths.pop_back();
  s.duration = s.breaths.back().end_s;
  s.time_step = options.time_step > 0 ? options.time_step : std::max(spec.integrator.time_step, kDefaultStep);
  s.diaphragm = diaphragm_mesh(scene);
  s.rest = s.diaphragm.at(spec.geometry.positions).vertices;
  s.superior = spec.measures.superior.normalized();
  s.left = spec.measures.left.normalized();
  s.anterior = s.left.cross(s.superior);
  s.apex = apexes(s.rest, s.superior, s.left);
  if (s.apex[0] < 0 || s.apex[1] < 0)
    throw io::InputError(scene.path + ": the diaphragm (measures.diaphragm) has no vertex on one side of its centroid along measures.left");
  if (options.uncertainty)
    for (const auto& name : options.uncertainty->names) describe_parameter(spec, name);   // InputError for a name the scene lacks

  // A(t) over the simulated time only, so that the deepest sample and the clipped ones are among
  // those simulated. A is linear in the scale until it clips: it is taken from the activation at a
  // scale small enough that nothing clips.
  constexpr double kProbe = 1e-3;
  std::vector<std::array<double, 2>> probe;
  for (const auto& p : activation_from_trace(trace, out.breaths, kProbe, nullptr))
    if (p[0] <= s.duration + 1e-9) probe.push_back(p);
  auto activation_at = [&](double scale) {
    sim::Table t;
    out.clipped = 0;
    for (const auto& p : probe) {
      const double a = p[1] * (scale / kProbe);
      out.clipped += a > 1 + 1e-9;
      t.points.push_back({p[0], std::min(a, 1.0)});
    }
    return t;
  };

  auto attempt = [&](double scale, const char* what) {
    Recording r = run(scene, activation_at(scale), s);
    if (!r.ok) throw std::runtime_error(scene.path + ": the " + std::string(what) + " run stopped: " + r.why);
    if (options.progress)
      std::cerr << "predict: " << what << " run, scale " << scale << ": mean tidal volume " << r.mean_tidal() << " ml ("
                << r.wall_s << " s)\n";
    return r;
  };

  // The deepest simulated sample reaches A = 1 unless a tidal volume is asked for: then the scale
  // is found by secant steps on the mean tidal volume (nearly proportional to it while nothing clips).
  double deepest = 0;
  for (const auto& p : probe) deepest = std::max(deepest, p[1]);
  if (!(deepest > 0)) throw io::InputError(trace.path + ": no sample rises above the end-expiratory baseline");
  double scale = kProbe / deepest;
  {
    // bad input shows before any run: a scene that does not compile over the trace (a step too
    // large for its substeps, say), or a step too coarse to put a row in every amplitude bin
    const LoadedScene first = over_trace(scene, activation_at(scale), s);
    try {
      sim::compile(first.spec);
    } catch (const sim::CompileError& e) {
      throw io::InputError(scene.path + ": " + e.what());
    }
    std::array<int, kPhases> rows{};
    const long steps = std::lround(first.spec.integrator.duration / s.time_step);
    for (long k = 0; k <= steps; k += row_every(s.time_step))
      if (const int b = phase_bin(s, first.spec.activation, double(k) * s.time_step); b >= 0) ++rows[b];
    for (int b = 0; b < kPhases; ++b)
      if (rows[b] == 0)
        throw io::InputError(trace.path + ": no monitor row falls in amplitude bin " + std::to_string(b) + " of any inhale at a " +
                             std::to_string(s.time_step) + " s step: give a finer --time-step");
  }
  Recording rec = attempt(scale, "first");
  json calibration = {{"method", options.tidal_volume_ml ? "tidal_volume" : "deepest_breath_full_activation"}};
  if (options.tidal_volume_ml) {
    const double target = *options.tidal_volume_ml;
    double s0 = scale, v0 = rec.mean_tidal();
    if (!(v0 > 0)) throw std::runtime_error(scene.path + ": the breaths give no tidal volume to calibrate (" + std::to_string(v0) + " ml)");
    double s1 = s0 * target / v0;
    int iterations = 1;
    for (; std::abs(rec.mean_tidal() - target) > 0.002 * target && iterations < 10; ++iterations) {
      rec = attempt(s1, "calibration");
      const double v1 = rec.mean_tidal();
      if (std::abs(v1 - v0) < 1e-6 * target) {   // saturated: every breath clipped alike
        s0 = s1;
        scale = s1;
        break;
      }
      const double next = v1 == v0 ? s1 : s1 + (target - v1) * (s1 - s0) / (v1 - v0);
      s0 = s1, v0 = v1, s1 = std::clamp(next, 0.2 * s1, 5 * s1);
      scale = s0;
    }
    if (std::abs(rec.mean_tidal() - target) > 0.01 * target)
      throw std::runtime_error(scene.path + ": the tidal volume " + std::to_string(target) + " ml cannot be reached: the nearest was " +
                               std::to_string(rec.mean_tidal()) + " ml with " + std::to_string(out.clipped) +
                               " activation samples clipped at 1 (the scene's full activation is too weak; fit it first)");
    calibration["iterations"] = iterations;
    calibration["target_ml"] = target;
  }
  out.scale = scale;
  out.activation = activation_at(scale).points;   // also sets out.clipped for this scale
  if (out.clipped)
    warnings.push_back(std::to_string(out.clipped) + " activation samples above 1 were clipped: breaths deeper than the scene's full activation");
  calibration["scale"] = scale;
  calibration["clipped_samples"] = out.clipped;
  for (int b = 0; b < kPhases; ++b)
    if (rec.phase_count[b] == 0) throw std::runtime_error(trace.path + ": no sample falls in amplitude bin " + std::to_string(b) + " of the inhale");

  // The uncertainty: one run per parameter moved by one standard deviation; a vertex's Sigma is
  // the root of the trace of J C Jᵀ (C = its deviations and correlation), linearised.
  std::vector<Recording> moved;
  if (options.uncertainty) {
    const ParameterUncertainty& u = *options.uncertainty;
    moved.resize(u.names.size());
    const int threads = options.threads > 0 ? options.threads : int(std::max(1u, std::thread::hardware_concurrency()));
    const sim::Table a = activation_at(scale);
    parallel_for(int(u.names.size()), threads, [&](int k) {
      LoadedScene v = scene;
      set_parameter(v.spec, u.names[k], u.value[k] + u.std[k]);
      moved[k] = run(v, a, s);
    });
    for (size_t k = 0; k < moved.size(); ++k)
      if (!moved[k].ok) throw std::runtime_error(scene.path + ": the run with " + u.names[k] + " one deviation up stopped: " + moved[k].why);
  }
  auto combined = [&](const std::vector<double>& delta) {   // sqrt(Σ ρ_kl δ_k δ_l)
    double v = 0;
    for (size_t k = 0; k < delta.size(); ++k)
      for (size_t l = 0; l < delta.size(); ++l) v += options.uncertainty->correlation(k, l) * delta[k] * delta[l];
    return std::sqrt(std::max(0.0, v));
  };

  std::vector<double> sigma_max(kPhases, 0.0);
  for (int b = 0; b < kPhases; ++b) {
    io::Surface phase;
    phase.triangles = s.diaphragm.triangles;
    phase.vertices = phase_mean(rec, b);
    // one region, the diaphragm's component, as the simulate frames name it (their Region array)
    phase.triangle_region.assign(phase.triangles.size(), 0);
    phase.region_names = {scene.spec.measures.diaphragm};
    if (!moved.empty()) {
      std::vector<std::vector<Vec3>> dx;
      for (const auto& m : moved) {
        std::vector<Vec3> x = phase_mean(m, b);
        for (size_t v = 0; v < x.size(); ++v) x[v] -= phase.vertices[v];
        dx.push_back(x);
      }
      io::DataArray sigma{"Sigma", 1, {}};
      for (size_t v = 0; v < phase.vertices.size(); ++v) {
        double var = 0;
        for (size_t k = 0; k < dx.size(); ++k)
          for (size_t l = 0; l < dx.size(); ++l) var += options.uncertainty->correlation(k, l) * dx[k][v].dot(dx[l][v]);
        sigma.values.push_back(std::sqrt(std::max(0.0, var)));
        sigma_max[b] = std::max(sigma_max[b], sigma.values.back());
      }
      phase.point_data.push_back(sigma);
    }
    out.phases.push_back(phase);
  }
  out.envelope.triangles = s.diaphragm.triangles;
  out.envelope.vertices = s.rest;
  io::DataArray excursion{"Excursion", 1, rec.excursion}, direction{"Direction", 3, {}};
  for (const auto& d : rec.direction) direction.values.insert(direction.values.end(), {d.x(), d.y(), d.z()});
  out.envelope.point_data = {excursion, direction};
  out.apex_csv = apex_csv(rec, s);
  out.summary = rec.summary;

  const double simulated = out.activation.empty() ? 0 : std::min(s.duration, out.activation.back()[0]);
  json domes = json::object();
  const char* side_name[2] = {"left", "right"};
  for (int side = 0; side < 2; ++side) {
    json d = {{"si_peak_to_peak_mm", mean_max(rec.si_peak_to_peak[side])},
              {"apex_rest_mm", {s.rest[s.apex[side]].x(), s.rest[s.apex[side]].y(), s.rest[s.apex[side]].z()}}};
    if (!moved.empty()) {
      std::vector<double> delta;
      for (const auto& m : moved) delta.push_back(mean_max(m.si_peak_to_peak[side])["mean"].get<double>() - d["si_peak_to_peak_mm"]["mean"].get<double>());
      d["si_peak_to_peak_mm"]["sigma"] = combined(delta);
    }
    domes[side_name[side]] = d;
  }
  json phases = json::array();
  for (int b = 0; b < kPhases; ++b) {
    json p = {{"file", "phases/phase_" + std::string(b < 1 ? "0" : "") + std::to_string(10 * b) + ".vtp"},
              {"amplitude", {0.1 * b, 0.1 * (b + 1)}},
              {"samples", rec.phase_count[b]}};
    if (!moved.empty()) p["sigma_max_mm"] = sigma_max[b];
    phases.push_back(p);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.json = {{"trace", {{"path", trace.path}, {"column", trace.column}, {"time_column", trace.time_column}, {"inverted", out.breaths.inverted}}},
              {"duration_s", simulated},
              {"breaths", rec.tidal_ml.size()},
              {"breaths_in_trace", out.breaths.breaths.size()},
              {"mean_period_s", mean_of(s.breaths, [](const Breath& b) { return b.end_s - b.start_s; })},
              {"mean_inhale_s", mean_of(s.breaths, [](const Breath& b) { return b.peak_s - b.start_s; })},
              {"tidal_volume_ml", mean_max(rec.tidal_ml)},
              {"calibration", calibration},
              {"time_step_s", s.time_step},
              {"integrator", rec.summary["parameters"]["integrator"]},
              {"particles", rec.summary["particles"]},
              {"run_wall_s", rec.wall_s},
              {"real_time_factor", rec.wall_s > 0 ? simulated / rec.wall_s : 0.0},
              {"wall_s", wall},
              {"domes", domes},
              {"phases", phases},
              {"uncertainty", moved.empty() ? json(nullptr) : json{{"parameters", options.uncertainty->names}, {"method", "linearised: one run per parameter moved by one deviation"}}},
              {"warnings", warnings}};
  return out;
}

}  // namespace phrenic::pipeline
