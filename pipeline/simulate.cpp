#include "pipeline/simulate.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "io/json_text.hpp"
#include "io/errors.hpp"
#include "io/vtk.hpp"
#include "mesh/topology.hpp"
#include "registration/distance.hpp"
#include "pipeline/files.hpp"
#include "sim/stability.hpp"
#include "pipeline/sanity.hpp"
#include "sim/sanity.hpp"
#include "sim/volume.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const char* kind_name(sim::Kind k) {
  return k == sim::Kind::Rigid ? "rigid" : k == sim::Kind::Elastic ? "elastic" : "muscular";
}

// The cells of every frame: the model's triangles (m.surface), each labelled with the component
// it comes from (the first holding it, as compile() keeps it; regions are the components that own
// a triangle, in the geometry's order), and its segments.
io::Surface frame_cells(const sim::GeometrySpec& g, const sim::Model& m) {
  std::map<std::array<int, 3>, int> component_of;   // sorted corners → first component
  for (int c = 0; c < int(g.components.size()); ++c)
    for (std::array<int, 3> t : g.components[c].triangles) {
      std::sort(t.begin(), t.end());
      component_of.emplace(t, c);
    }
  io::Surface out;
  out.triangles = m.surface;
  out.lines = m.lines;
  std::vector<int> region_of(g.components.size(), -1);
  for (std::array<int, 3> t : m.surface) {
    std::sort(t.begin(), t.end());
    const auto it = component_of.find(t);
    if (it == component_of.end()) throw std::logic_error("simulate: a model triangle belongs to no component");
    int& region = region_of[it->second];
    if (region < 0) {
      region = int(out.region_names.size());
      out.region_names.push_back(g.components[it->second].name);
    }
    out.triangle_region.push_back(region);
  }
  return out;
}

// The whole model as a surface with per-vertex arrays, for a .vtp frame: `cells` at s.
io::Surface frame_surface(const io::Surface& cells, const sim::Model& m, const sim::State& s) {
  io::Surface out = cells;
  out.vertices = s.x;
  io::DataArray disp{"Displacement", 3, {}}, kind{"Kind", 1, {}}, held{"Held", 1, {}};
  for (int p = 0; p < m.n; ++p) {
    const sim::Vec3 d = s.x[p] - m.rest[p];
    disp.values.insert(disp.values.end(), {d.x(), d.y(), d.z()});
    kind.values.push_back(double(int(m.kind[p])));
    held.values.push_back(m.inv_mass[p] == 0 ? 1.0 : 0.0);
  }
  out.point_data = {disp, kind, held};
  return out;
}

// Every measure, by its name in summary.json and monitors.csv (in the CSV's column order).
const std::pair<const char*, double sim::Measures::*> kMeasures[] = {
    {"delta_V_ml", &sim::Measures::delta_V_ml}, {"delta_V_percent", &sim::Measures::delta_V_percent},
    {"delta_L_mm", &sim::Measures::delta_L_mm}, {"delta_H_mm", &sim::Measures::delta_H_mm},
    {"delta_H_left_mm", &sim::Measures::delta_H_left_mm}, {"delta_H_right_mm", &sim::Measures::delta_H_right_mm},
    {"delta_R_mm", &sim::Measures::delta_R_mm}, {"delta_H_dome_mm", &sim::Measures::delta_H_dome_mm},
    {"delta_H_dome_left_mm", &sim::Measures::delta_H_dome_left_mm}, {"delta_H_dome_right_mm", &sim::Measures::delta_H_dome_right_mm},
    {"delta_H_insertion_mm", &sim::Measures::delta_H_insertion_mm}, {"delta_H_coronal_mm", &sim::Measures::delta_H_coronal_mm},
    {"delta_H_coronal_left_mm", &sim::Measures::delta_H_coronal_left_mm}, {"delta_H_coronal_right_mm", &sim::Measures::delta_H_coronal_right_mm},
    {"delta_R_apposition_mm", &sim::Measures::delta_R_apposition_mm}, {"delta_R_insertion_mm", &sim::Measures::delta_R_insertion_mm},
    {"delta_R_coronal_mm", &sim::Measures::delta_R_coronal_mm},
};

json measures_json(const sim::Measures& ms) {
  json j = json::object();
  for (const auto& [name, field] : kMeasures) j[name] = ms.*field;
  return j;
}

std::string csv_header(const sim::Model& m) {
  std::string h = "t_s,activation,kinetic_energy,max_displacement_mm";
  for (const auto& v : m.volumes) h += ",volume_" + v.name + "_mm3";
  for (const auto& [name, field] : kMeasures) h += std::string(",") + name;
  return h;
}

std::string csv_row(const sim::Sample& s) {
  std::ostringstream out;
  out << std::setprecision(10) << s.t << ',' << s.activation << ',' << s.kinetic_energy << ','
      << s.max_displacement;
  for (double v : s.volumes) out << ',' << v;
  for (const auto& [name, field] : kMeasures) out << ',' << s.measures.*field;
  return out.str();
}

json parameters_json(const LoadedScene& scene, const sim::Model& m) {
  const auto& spec = scene.spec;
  json materials = json::object();
  bool physical = false;
  for (const auto& mat : spec.materials) {
    json j = {{"kind", kind_name(mat.kind)}};
    if (mat.bending_rigidity) {
      physical = true;
      j["bending_rigidity_N_mm"] = *mat.bending_rigidity;
      j["surface_density_g_mm2"] = *mat.surface_density;
      if (mat.membrane_modulus) {
        j["membrane_modulus_N_per_mm"] = *mat.membrane_modulus;
        j["poisson_ratio"] = mat.poisson_ratio;
      }
    } else if (mat.kind != sim::Kind::Rigid) {
      j["k_elasticity"] = mat.k_elasticity;
      if (mat.particle_mass) j["mass_g"] = *mat.particle_mass;
    }
    materials[mat.component] = j;
  }
  json stiffness = json::object();
  for (const auto& r : spec.stiffness) stiffness[r.name] = r.factor;
  json activation;
  if (spec.activation.table) {
    activation = {{"profile", "table"}, {"table", spec.activation.table->points}};
  } else {
    activation = {{"profile", "paper"},
                  {"rise_s", spec.activation.rise_s},
                  {"fast_fall_s", spec.activation.fast_fall_s},
                  {"fast_fall_to", spec.activation.fast_fall_to},
                  {"slow_fall_s", spec.activation.slow_fall_s}};
  }
  double active = 0;
  for (double s : m.fibres.scale) active += s > 0;
  json out = {{"materials", materials},
          {"stiffness_factors", stiffness},
          {"reactions", spec.reactions == sim::Reactions::Gradient ? "gradient" : "equal"},
          {"parametrization", physical ? "physical" : "per_particle"},
          {"fibres", m.fibres.size()},
          {"active_fibres", active},
          {"elastic_particles", m.shape.size()},
          {"time_step_s", m.integrator.time_step},
          {"substep_s", m.integrator.time_step / m.substeps},
          {"omega_max_per_s", m.omega_max},
          {"omega_max_seed", sim::kOmegaMaxSeed},
          {"flutter_checked", m.flutter_checked},
          {"duration_s", m.integrator.duration},
          {"damping_per_s", m.integrator.damping},
          {"safety", m.integrator.safety},
          {"integrator", m.integrator_type == sim::IntegratorType::ImplicitEuler ? "implicit_euler" : "semi_implicit_euler"},
          {"gravity_mm_s2", {spec.gravity.x(), spec.gravity.y(), spec.gravity.z()}},
          {"activation", activation},
          {"refine", scene.refine}};
  // keys that have no value for this model are left out
  if (std::isfinite(m.stable_step)) out["stable_substep_s"] = m.stable_step;
  if (m.flutter_checked) out["growth_rate_per_s"] = m.growth_rate;
  if (spec.fibres && spec.fibres->active_tension) out["active_tension_N_per_mm"] = *spec.fibres->active_tension;
  else if (spec.fibres) out["k_muscle"] = spec.fibres->k_muscle;
  out["membrane_triangles"] = m.membrane.size();
  return out;
}

// The largest magnitude each monitor reaches over the samples of a run (its sign kept).
struct Extremes {
  sim::Measures measures;
  double kinetic_energy = 0, max_displacement = 0;
  static void keep(double& extreme, double value) {
    if (std::abs(value) > std::abs(extreme)) extreme = value;
  }
  void observe(const sim::Sample& s) {
    for (const auto& [name, field] : kMeasures) keep(measures.*field, s.measures.*field);
    keep(kinetic_energy, s.kinetic_energy);
    keep(max_displacement, s.max_displacement);
  }
  json json_value() const {
    json j = measures_json(measures);
    j["kinetic_energy"] = kinetic_energy;
    j["max_displacement_mm"] = max_displacement;
    return j;
  }
};

// What an earlier run wrote into the folder, so that no old frame sits beside new results.
void remove_earlier_outputs(const fs::path& out) {
  for (const auto& entry : fs::directory_iterator(out)) {
    const std::string name = entry.path().filename().string();
    const bool frame = name.rfind("frame_", 0) == 0 && entry.path().extension() == ".vtp";
    if (frame || name == "end_inspiration.vtp" || name == "frames.pvd" || name == "monitors.csv" || name == "summary.json")
      fs::remove(entry.path());
  }
}

}  // namespace

SimulateResult simulate(const LoadedScene& scene, const sim::Model& m, const SimulateOptions& opt) {
  SimulateResult result;
  const sim::MeasureBaseline baseline = sim::measure_baseline(m);
  sim::State state = sim::initial_state(m);
  const long steps = std::lround(m.integrator.duration / m.integrator.time_step);
  const long ei_step = std::lround(m.activation.end_inspiration() / m.integrator.time_step);

  // Files go to a hidden folder first and move into out_dir only when the run succeeds; the
  // folder goes away however the run ends.
  std::optional<StagingFolder> staging;
  if (!opt.out_dir.empty()) staging.emplace(opt.out_dir);
  const fs::path partial = staging ? staging->path() : fs::path();
  std::ofstream csv;
  if (!partial.empty()) {
    csv.open(partial / "monitors.csv");
    csv << csv_header(m) << '\n';
  }
  std::vector<io::PvdEntry> frames;
  const io::Surface cells = partial.empty() || !opt.frames ? io::Surface() : frame_cells(scene.spec.geometry, m);
  auto write_frame = [&](const std::string& name) {
    if (partial.empty() || !opt.frames) return;
    io::write_vtp((partial / name).string(), frame_surface(cells, m, state));
  };

  std::vector<double> max_rel_error(m.volumes.size(), 0.0);
  auto track_volumes = [&]() {
    for (size_t v = 0; v < m.volumes.size(); ++v) {
      if (!m.volumes[v].constrained) continue;
      const auto& vol = m.volumes[v];
      const double target = vol.rest * (vol.rest_scale ? vol.rest_scale->at(state.t) : 1.0);
      const double now = sim::volume_of(m, vol, state.x);
      max_rel_error[v] = std::max(max_rel_error[v], std::abs(now - target) / target);
    }
  };
  Extremes peak;
  // Monitors, frames and the end-inspiration sample, at the steps that ask for them.
  auto record = [&](long k) {
    // the same samples with or without files, so that the extremes do not depend on --out
    const bool row = k % m.output.monitor_every == 0 || k == steps;
    if (row || k == ei_step) {
      const sim::Sample s = sim::sample(m, state, baseline);
      peak.observe(s);
      if (row && csv.is_open()) csv << csv_row(s) << '\n';
      if (row && opt.keep_samples) result.samples.push_back(s);
      if (row && opt.observe) opt.observe(s, state.x);
      if (k == ei_step) {
        result.end_inspiration = s;
        result.end_inspiration_x = state.x;
      }
      if (k == steps) result.final = s;
    }
    if (opt.frames && m.output.frame_every > 0 && (k % m.output.frame_every == 0 || k == steps)) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%06ld.vtp", k);
      write_frame(name);
      frames.push_back({state.t, name});
    }
    if (k == ei_step) write_frame("end_inspiration.vtp");
  };

  // Physically sane, not only finite: no triangle turned over, no volume collapsed (at every monitor
  // row), no face through another that was apart at rest (at the end of inspiration and the end).
  auto sane = [&](long k) -> sim::Status {
    const bool row = k % m.output.monitor_every == 0 || k == steps || k == ei_step;
    if (!row) return {};
    if (sim::Status s = sim::check_sane(m, state); !s.ok()) return s;
    if (k != ei_step && k != steps) return {};
    const Crossings c = crossings(m.surface, m.rest, state.x);
    if (c.apart == 0) return {};
    std::ostringstream out;
    out << c.apart << " pair(s) of surface triangles pass through each other at t = " << state.t
        << " s that were apart at rest (the first, as particle ids:";
    for (const auto& [f, g] : c.first_apart) {
      const auto &a = m.surface[f], &b = m.surface[g];
      out << " (" << m.ids[a[0]] << ", " << m.ids[a[1]] << ", " << m.ids[a[2]] << ")×(" << m.ids[b[0]] << ", " << m.ids[b[1]]
          << ", " << m.ids[b[2]] << ")";
    }
    out << ")";
    return {sim::Status::Code::Unphysical, out.str()};
  };

  record(0);
  double wall = 0;
  long k = 0;
  double next_progress = 1;
  while (k < steps) {
    const auto t0 = std::chrono::steady_clock::now();
    result.status = sim::step(m, state);
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++k;
    if (!result.status.ok()) break;
    result.status = sane(k);
    if (!result.status.ok()) break;
    track_volumes();
    record(k);
    if (opt.progress && state.t >= next_progress) {
      std::cerr << "simulate: t = " << state.t << " s of " << m.integrator.duration << " s\n";
      next_progress += 1;
    }
  }
  if (!result.status.ok()) result.final = sim::sample(m, state, baseline);
  result.wall_s = wall;
  result.steps = k;

  const bool stable = result.status.ok();
  json volumes = json::object();
  for (size_t v = 0; v < m.volumes.size(); ++v) {
    json j = {{"rest_mm3", m.volumes[v].rest},
              {"final_mm3", result.final.volumes.empty() ? m.volumes[v].rest : result.final.volumes[v]},
              {"constrained", m.volumes[v].constrained}};
    if (m.volumes[v].constrained) j["max_rel_error"] = max_rel_error[v];
    if (!result.end_inspiration.volumes.empty()) j["end_inspiration_mm3"] = result.end_inspiration.volumes[v];
    volumes[m.volumes[v].name] = j;
  }
  json& sum = result.summary;
  sum = {{"scene", scene.spec.name},
         {"steps", k},
         {"substeps", m.substeps},
         {"wall_s", wall},
         {"steps_per_s", wall > 0 ? k / wall : 0.0},
         {"substeps_per_s", wall > 0 ? k * double(m.substeps) / wall : 0.0},
         {"particles", m.n},
         {"moving_particles", [&] { int c = 0; for (double w : m.inv_mass) c += w > 0; return c; }()},
         {"stable", stable},
         {"end_inspiration_s", m.activation.end_inspiration()},
         {"volumes", volumes},
         {"measures", measures_json(result.end_inspiration.measures)},
         {"measures_final", measures_json(result.final.measures)},
         {"max_displacement_mm", result.final.max_displacement},
         {"measures_extreme", peak.json_value()},
         {"parameters", parameters_json(scene, m)},
         {"notes", [&] { auto n = scene.notes; n.insert(n.end(), m.notes.begin(), m.notes.end()); return n; }()}};
  if (!stable) {
    sum["error"] = result.status.message;
    // A diverged state's measures may be NaN: written as null, and listed.
    const auto nulled = io::null_non_finite(sum);
    if (!nulled.empty()) sum["non_finite_as_null"] = nulled;
  }
  if (stable && opt.error_estimate != ErrorEstimate::None) sum["error_estimate"] = estimate_error(scene, m, result, opt.error_estimate);
  if (m.integrator_type == sim::IntegratorType::ImplicitEuler)
    sum["implicit"] = {{"newton_iterations", state.newton_iterations},
                       {"solver_iterations", state.solver_iterations},
                       {"halved_substeps", state.splits}};

  if (!opt.out_dir.empty()) {
    csv.close();
    if (!csv) throw std::runtime_error("cannot write " + (partial / "monitors.csv").string());
    const fs::path out(opt.out_dir);
    remove_earlier_outputs(out);
    if (stable) {
      if (opt.frames && !frames.empty()) io::write_pvd((partial / "frames.pvd").string(), frames);
      write_json_atomically((partial / "summary.json").string(), sum);
      std::vector<std::string> names;
      for (const auto& entry : fs::directory_iterator(partial)) names.push_back(entry.path().filename().string());
      staging->publish(names);
    } else {
      write_json_atomically((partial / "summary.json").string(), sum);
      staging->publish({"summary.json"});
    }
  }
  return result;
}

io::Surface diaphragm_surface(const LoadedScene& scene, const std::vector<sim::Vec3>& x) {
  io::Surface s;
  s.vertices = x;
  for (const auto& c : scene.spec.geometry.components)
    if (c.name == scene.spec.measures.diaphragm) s.triangles = c.triangles;
  mesh::drop_degenerate_and_duplicate(s.triangles);
  return s;
}

io::Surface DiaphragmMesh::at(const std::vector<sim::Vec3>& x) const {
  io::Surface s;
  s.triangles = triangles;
  s.vertices.reserve(particle.size());
  for (int p : particle) s.vertices.push_back(x[p]);
  return s;
}

DiaphragmMesh diaphragm_mesh(const LoadedScene& scene) {
  const io::Surface whole = diaphragm_surface(scene, scene.spec.geometry.positions);
  DiaphragmMesh d;
  std::vector<int> index(whole.vertices.size(), -1);
  for (const auto& t : whole.triangles) {
    std::array<int, 3> local{};
    for (int k = 0; k < 3; ++k) {
      if (index[t[k]] < 0) {
        index[t[k]] = int(d.particle.size());
        d.particle.push_back(t[k]);
      }
      local[k] = index[t[k]];
    }
    d.triangles.push_back(local);
  }
  return d;
}

void check_error_estimate(const LoadedScene& scene, ErrorEstimate what) {
  if (what != ErrorEstimate::TimeStepAndRefine) return;
  if (fs::path(scene.path).extension() != ".yaml" && fs::path(scene.path).extension() != ".yml")
    throw io::InputError(scene.path + ": --error-estimate-refine needs a scene file (a PML model has no refine key)");
  // explicit fibre pairs (a registered scene's) are split in series when refined, not doubled
  // across the muscle's width as generated fibres are: the muscle comes out weaker (a registered
  // trunk refined once more lost 40 % of its ΔV)
  if (scene.spec.fibres && !scene.spec.fibres->pairs.empty() && !scene.spec.fibres->generate)
    throw io::InputError(scene.path + ": --error-estimate-refine: fibres.pairs are stated per particle, and refined they are "
                         "not the same muscle; register the template at the finer resolution instead (phrenic run does)");
  for (const auto& m : scene.spec.materials)
    if (m.kind != sim::Kind::Rigid && !m.bending_rigidity)
      throw io::InputError(scene.path + ": --error-estimate-refine: materials." + m.component +
                           " is per particle (k_elasticity); refined, it is not the same model (docs/model.md), so "
                           "only physical scenes (bending_rigidity) can be refined for an error estimate");
}

json estimate_error(const LoadedScene& scene, const sim::Model& model, const SimulateResult& run, ErrorEstimate what,
                    const LoadedScene* finer) {
  if (!finer) check_error_estimate(scene, what);   // a finer scene given is the caller's to vouch for
  // Runs a variant of the scene, in memory; the time includes compiling it. h: its substep.
  auto rerun = [](const LoadedScene& variant, double& wall, double& h) {
    const auto t0 = std::chrono::steady_clock::now();
    SimulateResult r;
    try {
      const sim::Model m = sim::compile(variant.spec);
      h = m.integrator.time_step / m.substeps;
      r = simulate(variant, m, {});
    } catch (const sim::CompileError& e) {
      r.status = {sim::Status::Code::SolverFailed, std::string("it does not compile: ") + e.what()};
    }
    wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  };
  // a variant that fails gives no estimate, and the summary says why
  auto failed = [](const std::string& which, const SimulateResult& r) {
    return json{{"error", "the run " + which + " failed: " + r.status.message}};
  };
  if (run.end_inspiration_x.empty())
    return json{{"error", "the run ends before the end of inspiration, where the error is estimated"}};
  const io::Surface coarse = diaphragm_surface(scene, run.end_inspiration_x);   // no triangles: no diaphragm measure
  // 1. half the integration step, with the same integrator: half the time step and half the
  // explicit step's safety factor, so that the explicit step takes as many substeps per (halved)
  // step as before, each half as long; the same particles, so the change is per particle
  LoadedScene half = scene;
  half.spec.integrator.type = model.integrator_type;
  half.spec.integrator.time_step /= 2;
  half.spec.integrator.safety /= 2;
  double wall_half = 0, h_half = 0;
  const SimulateResult h = rerun(half, wall_half, h_half);
  if (!h.status.ok()) return failed("at half the step", h);
  const double h_run = model.integrator.time_step / model.substeps;
  if (!(h_half < h_run)) return json{{"error", "the run at half the step did not take a shorter step"}};
  double moved = 0;
  for (const auto& t : coarse.triangles)
    for (int p : t) moved = std::max(moved, (run.end_inspiration_x[p] - h.end_inspiration_x[p]).norm());
  const double dv_change = h.end_inspiration.measures.delta_V_ml - run.end_inspiration.measures.delta_V_ml;
  json j;
  j["time_step"] = {{"substep_s", h_run},
                    {"halved_substep_s", h_half},
                    {"delta_V_ml", h.end_inspiration.measures.delta_V_ml},
                    {"delta_V_change_ml", dv_change},
                    {"diaphragm_max_change_mm", moved},
                    {"wall_s", wall_half}};
  // first order: q(h) − q* ≈ (q(h) − q(h')) h / (h − h'), twice the change when h' = h/2
  const double richardson = h_run / (h_run - h_half);
  double dv = richardson * std::abs(dv_change), dmax = richardson * moved;
  std::string method = "time step: the change at half the substep x h/(h - h') (first-order integrators)";
  if (what == ErrorEstimate::TimeStepAndRefine) {
    // 2. one refinement finer: other particles, so the distance to the finer diaphragm
    const LoadedScene fine = finer ? *finer : load_scene(scene.path, 1);
    double wall_fine = 0, h_fine = 0;
    const SimulateResult f = rerun(fine, wall_fine, h_fine);
    if (!f.status.ok()) return failed("one refinement finer", f);
    double far = 0;
    if (!coarse.triangles.empty()) {
      const registration::SurfaceDistance finer_surface(diaphragm_surface(fine, f.end_inspiration_x));
      for (const auto& t : coarse.triangles)
        for (int p : t) far = std::max(far, finer_surface.closest(run.end_inspiration_x[p]).distance);
    }
    const double change = f.end_inspiration.measures.delta_V_ml - run.end_inspiration.measures.delta_V_ml;
    j["refine"] = {{"refine", fine.refine},
                   {"particles", fine.spec.geometry.positions.size()},
                   {"delta_V_ml", f.end_inspiration.measures.delta_V_ml},
                   {"delta_V_change_ml", change},
                   {"diaphragm_max_distance_mm", far},
                   {"wall_s", wall_fine}};
    dv += 4.0 / 3 * std::abs(change);
    dmax += 4.0 / 3 * far;
    method += "; resolution: 4/3 x the change one refinement finer (second order in the mesh size)";
  }
  j["delta_V_ml"] = dv;
  j["diaphragm_max_mm"] = dmax;
  j["method"] = method;
  return j;
}

}  // namespace phrenic::pipeline
