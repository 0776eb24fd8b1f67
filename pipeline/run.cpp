#include "pipeline/run.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <sstream>
#include <unistd.h>

#include "io/errors.hpp"
#include "io/surface_io.hpp"
#include "io/trace.hpp"
#include "io/validate.hpp"
#include "io/vtk.hpp"
#include "pipeline/case.hpp"
#include "pipeline/compare.hpp"
#include "pipeline/files.hpp"
#include "pipeline/fit.hpp"
#include "pipeline/mesh_stage.hpp"
#include "pipeline/predict.hpp"
#include "pipeline/register.hpp"
#include "pipeline/run_report.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The stages of one run, each in its own folder of DIR, taken from the cache when its key matches.
class Stages {
 public:
  // Removes the hidden folders of earlier runs that were killed (their process is gone).
  Stages(fs::path out, bool quiet) : out_(std::move(out)), quiet_(quiet) {
    for (const auto& p : remove_stale_partials(out_))
      if (!quiet_) std::cerr << "run: removed " << p.string() << ", left by a run that was stopped\n";
  }

  // The stage's result: stage.json's when out/name holds one with this key, otherwise what
  // body(folder) returns, body writing its files into folder (a hidden sibling of out/name that
  // replaces it when body returns; removed when body throws).
  json run(const std::string& name, const json& key_parts, const std::function<json(const fs::path&)>& body) {
    const auto t0 = std::chrono::steady_clock::now();
    StageRecord rec;
    rec.name = name;
    rec.key = sha256_text(key_parts.dump());
    const fs::path folder = out_ / name;
    if (fs::is_regular_file(folder / "stage.json")) {
      try {
        json cached = read_json_file(folder / "stage.json");
        if (cached.value("key", "") == rec.key) {
          rec.cached = true;
          rec.result = cached["result"];
          rec.run_wall_s = cached.value("wall_s", 0.0);
        }
      } catch (const std::exception&) {
        // an unreadable record is a cache miss
      }
    }
    if (!quiet_) std::cerr << "run: " << name << (rec.cached ? ": cached (inputs unchanged)\n" : ": running\n");
    if (!rec.cached) {
      const fs::path hidden = out_ / ("." + name + ".partial-" + std::to_string(::getpid()));
      RemovedFolder guard(hidden);
      fs::remove_all(hidden);
      fs::create_directories(hidden);
      rec.result = body(hidden);
      rec.run_wall_s = seconds_since(t0);
      write_file_atomically((hidden / "stage.json").string(),
                            json{{"stage", name}, {"key", rec.key}, {"inputs", key_parts}, {"wall_s", rec.run_wall_s}, {"result", rec.result}}.dump(1) + "\n");
      fs::remove_all(folder);
      fs::rename(hidden, folder);
    }
    rec.wall_s = seconds_since(t0);
    if (!quiet_) std::cerr << "run: " << name << ": " << (rec.cached ? "from the cache" : "done") << " in " << rec.wall_s << " s\n";
    records_.push_back(rec);
    return records_.back().result;
  }
  const std::string& key(const std::string& name) const {
    for (const auto& r : records_)
      if (r.name == name) return r.key;
    static const std::string none;
    return none;
  }
  const std::vector<StageRecord>& records() const { return records_; }

 private:
  fs::path out_;
  bool quiet_;
  std::vector<StageRecord> records_;
};

// The case's repairs, with its units first.
std::vector<std::string> repairs_of(const CaseSurface& s) {
  std::vector<std::string> r = s.repairs;
  if (s.scale_to_mm != 1) {
    std::ostringstream scale;
    scale << "scale=" << s.scale_to_mm;
    r.insert(r.begin(), scale.str());
  }
  return r;
}

RegisterTarget load_case_surface(const CaseSurface& s) { return load_target(s.path, s.axes, repairs_of(s), s.labels); }

json check_surface(const CaseSurface& s) {
  const RegisterTarget t = load_case_surface(s);
  io::ReadResult read;
  read.surface = t.surface;
  read.format = fs::path(s.path).extension().string();
  if (!read.format.empty()) read.format.erase(0, 1);   // ".vtp" → "vtp"
  read.notes = t.notes;
  const io::MeshReport report = io::validate(t.surface);
  return report_json(s.path, read, report);
}

// The scene the case simulates: the registered scene (registered at the case's resolution: a
// registered scene states its selections and fibres per particle, so refining it afterwards is not
// the same model), with the case's integrator and the fitted parameters.
LoadedScene case_scene(const CaseSpec& c, LoadedScene scene, const json& fit) {
  auto& integrator = scene.spec.integrator;
  if (c.integrator == "auto") integrator.type = sim::IntegratorType::Auto;
  if (c.integrator == "explicit") integrator.type = sim::IntegratorType::SemiImplicitEuler;
  if (c.integrator == "implicit") integrator.type = sim::IntegratorType::ImplicitEuler;
  if (c.time_step > 0) integrator.time_step = c.time_step;
  if (!fit.is_null()) {
    const auto names = fit["names"].get<std::vector<std::string>>();
    Eigen::VectorXd values(names.size());
    for (size_t k = 0; k < names.size(); ++k) values[k] = fit["parameters"][names[k]]["value"].get<double>();
    scene = with_parameters(scene, names, values);
  }
  return scene;
}

// A surface's SHA-256; a slice stack's: of its sidecar's and its slices' hashes.
std::string surface_hash(const std::string& path) {
  if (!io::is_label_image_path(path) || io::is_nifti_path(path)) return sha256_file(path);
  std::string all;
  for (const auto& f : io::label_image_files(path)) all += sha256_file(f) + "\n";
  return sha256_text(all);
}

// Every input file's SHA-256, by the name the case gives it.
json input_hashes(const CaseSpec& c, const RegisterTemplate& t) {
  json h;
  h["case"] = sha256_file(c.path);
  h["patient"] = surface_hash(c.patient.path);
  if (c.reference) h["reference"] = surface_hash(c.reference->path);
  h["template"] = sha256_file(c.template_scene);
  if (t.scene) h["template_geometry"] = sha256_file(t.scene->geometry_path);
  if (!t.lml_path.empty()) h["template_loads"] = sha256_file(t.lml_path);
  if (c.trace) h["trace"] = sha256_file(c.trace->path);
  return h;
}

// Checks what can be checked before any stage runs: the template (loaded at the case's
// resolution), its parameters, the trace.
void check_case(const CaseSpec& c, const LoadedScene& t) {
  if (c.refine > 0 || c.error_estimate == "time_step_and_refine") {
    try {
      check_error_estimate(t, ErrorEstimate::TimeStepAndRefine);
    } catch (const io::InputError& e) {
      throw io::InputError(c.path + ": simulation: refining this template is not the same model (" + e.what() + ")");
    }
  }
  if (c.calibration != Calibration::None) parse_free(t.spec, c.free);
  if (c.calibration == Calibration::DeltaV && t.spec.measures.pulmonary_volume.empty())
    throw io::InputError(c.path + ": calibration.type: delta_v needs a template with measures.pulmonary_volume");
  if (c.trace) {
    io::TraceReadOptions o;
    o.column = c.trace->column;
    o.time_column = c.trace->time_column;
    io::read_trace(c.trace->path, o);
  }
  if (c.reference && c.reference->axes != c.patient.axes)
    throw io::InputError(c.path + ": reference.axes: " + c.reference->axes + " is not patient.axes " + c.patient.axes +
                         "; give both surfaces in the same frame (the predicted diaphragm is in the patient's)");
}

}  // namespace

int run_case(const std::string& case_path, const RunOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  if (o.out_dir.empty()) throw io::InputError("--out: required (the folder for report.json and the stages)");
  if (fs::exists(o.out_dir) && !fs::is_directory(o.out_dir)) throw io::InputError("--out " + o.out_dir + ": exists and is not a folder");
  CaseSpec c = load_case(case_path);
  if (o.threads >= 0) c.effective["threads"] = c.threads = o.threads;
  const RegisterTemplate templ = load_template(c.template_scene, "", "", c.refine);
  check_case(c, *templ.scene);
  const json hashes = input_hashes(c, templ);
  const json version = {{"version", phrenic_version()}, {"git", phrenic_git_hash()}};
  const fs::path out(o.out_dir);
  fs::create_directories(out);
  Stages stages(out, o.quiet);
  std::vector<std::string> warnings;

  // 1. check: read, repair and validate the patient's surfaces
  const json check = stages.run("check", {{"code", version}, {"patient", hashes["patient"]}, {"reference", hashes.value("reference", "")},
                                           {"case", {c.effective["patient"], c.effective["reference"]}}},
                                 [&](const fs::path&) {
                                   json j = {{"patient", check_surface(c.patient)}};
                                   if (c.reference) j["reference"] = check_surface(*c.reference);
                                   return j;
                                 });
  for (const auto& [which, r] : check.items())
    for (const auto& w : r.value("warnings", json::array())) warnings.push_back(which + ": " + w.get<std::string>());

  // 2. register the template onto the patient
  // into `folder`; the registered scene in memory, its paths naming `final_folder`'s files
  auto register_into = [&](const RegisterTemplate& t, const fs::path& folder, const fs::path& final_folder, LoadedScene& scene) {
    RegisterInputs inputs;
    inputs.templ = t;
    inputs.target = load_case_surface(c.patient);
    RegisterOptions ro;
    ro.similarity = c.similarity;
    ro.threads = c.threads;
    RegisterResult r = register_template(inputs, ro);
    json j = write_registration(folder.string(), inputs, ro, r);
    if (!r.ok) {
      std::string why;
      for (const auto& f : r.failures) why += (why.empty() ? "" : "; ") + f;
      throw std::runtime_error("register: the registered model is rejected: " + why);
    }
    j.erase("timings_s");   // times are the stage's (report.json's stages)
    scene = registered_scene(inputs, r, final_folder.string());
    return j;
  };
  std::optional<LoadedScene> registered_live;   // when the stage runs (RegisterScene tests: the files' scene)
  const json reg = stages.run("register", {{"check", stages.key("check")}, {"template", hashes["template"]},
                                            {"geometry", hashes.value("template_geometry", "")}, {"loads", hashes.value("template_loads", "")},
                                            {"case", c.effective["registration"]}, {"refine", c.refine}},
                               [&](const fs::path& folder) {
                                 LoadedScene scene;
                                 json j = register_into(templ, folder, out / "register", scene);
                                 registered_live = std::move(scene);
                                 return j;
                               });
  for (const auto& w : reg.value("warnings", json::array())) warnings.push_back("register: " + w.get<std::string>());
  const LoadedScene registered = registered_live ? *registered_live : load_scene((out / "register" / "registered.yaml").string());

  // what every stage that simulates reads of the case (the error estimate is the accuracy stage's)
  const json scene_keys = {{"refine", c.refine}, {"integrator", c.integrator}, {"time_step", c.time_step}};

  // 3. fit the parameters to what was measured
  json fit = nullptr;
  std::string scene_key = stages.key("register");
  if (c.calibration != Calibration::None) {
    fit = stages.run("fit", {{"register", stages.key("register")}, {"case", {c.effective["calibration"], c.effective["measured"], scene_keys}},
                             {"reference", hashes.value("reference", "")}},
                     [&](const fs::path& folder) {
                       const LoadedScene scene = case_scene(c, registered, nullptr);
                       FitTargets targets;
                       if (c.calibration != Calibration::Reference && c.measured_delta_V_ml) targets.delta_V_ml = c.measured_delta_V_ml;
                       if (c.calibration == Calibration::Measures) targets.measures = c.measured;
                       if (c.calibration == Calibration::Reference) {
                         targets.reference = load_case_surface(*c.reference).surface;
                         targets.reference_path = c.reference->path;
                       }
                       FitOptions fo;
                       fo.free = parse_free(scene.spec, c.free);
                       if (c.sigma.count("dV")) fo.sigmas.delta_V_ml = c.sigma.at("dV");
                       if (c.sigma.count("measures")) fo.sigmas.measure_mm = c.sigma.at("measures");
                       if (c.sigma.count("surface")) fo.sigmas.surface_mm = c.sigma.at("surface");
                       fo.threads = c.threads;
                       fo.max_iterations = c.max_iterations;
                       fo.progress = !o.quiet;
                       const FitResult r = pipeline::fit(scene, targets, fo);
                       json j = fit_json(r, targets, fo);
                       j.erase("wall_s");
                       write_json_atomically((folder / "fit.json").string(), j);
                       write_file_atomically((folder / "fitted.yaml").string(), fitted_scene_yaml(scene, r, folder.string()));
                       return j;
                     });
    scene_key = stages.key("fit");
  }
  const LoadedScene scene = case_scene(c, registered, fit);

  // 4. simulate the inspiration
  std::optional<SimulateResult> live;
  auto simulate_scene = [&](const std::string& folder, bool frames) {
    sim::Model model;
    try {
      model = sim::compile(scene.spec);
    } catch (const sim::CompileError& e) {
      throw std::runtime_error(std::string("simulate: the case's scene does not compile: ") + e.what());
    }
    SimulateOptions so;
    so.out_dir = folder;
    so.frames = frames;
    so.keep_samples = true;
    SimulateResult r = simulate(scene, model, so);
    if (!r.status.ok()) throw std::runtime_error("simulate: " + r.status.message);
    return std::pair{std::move(model), std::move(r)};
  };
  sim::Model model;
  const json simulated = stages.run("simulate", {{"scene", scene_key}, {"case", {scene_keys, c.write_frames}}},
                                     [&](const fs::path& folder) {
                                       auto [m, r] = simulate_scene(folder.string(), c.write_frames);
                                       const DiaphragmMesh d = diaphragm_mesh(scene);
                                       io::write_vtp((folder / "end_inspiration_diaphragm.vtp").string(), d.at(r.end_inspiration_x));
                                       io::write_vtp((folder / "rest_diaphragm.vtp").string(), d.at(scene.spec.geometry.positions));
                                       json curves = {{"t_s", json::array()}, {"activation", json::array()}, {"delta_V_ml", json::array()}};
                                       for (const auto& s : r.samples) {
                                         curves["t_s"].push_back(s.t);
                                         curves["activation"].push_back(s.activation);
                                         curves["delta_V_ml"].push_back(s.measures.delta_V_ml);
                                       }
                                       json summary = r.summary;
                                       model = std::move(m);
                                       live = std::move(r);
                                       return json{{"summary", summary}, {"curves", curves}};
                                     });

  // 5. accuracy: the run against a finer time step (and mesh), with the run times
  json accuracy = nullptr;
  if (c.error_estimate != "none") {
    accuracy = stages.run("accuracy", {{"simulate", stages.key("simulate")}, {"error_estimate", c.error_estimate}}, [&](const fs::path& folder) {
      if (!live) {
        auto [m, r] = simulate_scene("", false);
        model = std::move(m);
        live = std::move(r);
      }
      const bool refine = c.error_estimate == "time_step_and_refine";
      std::optional<LoadedScene> finer;
      if (refine) {   // the template one refinement finer, registered onto the patient too
        LoadedScene scene;
        register_into(load_template(c.template_scene, "", "", c.refine + 1), folder / "finer", out / "accuracy" / "finer", scene);
        finer = case_scene(c, scene, fit);
      }
      return estimate_error(scene, model, *live, refine ? ErrorEstimate::TimeStepAndRefine : ErrorEstimate::TimeStep,
                            finer ? &*finer : nullptr);
    });
    if (accuracy.contains("error")) warnings.push_back("accuracy: " + accuracy["error"].get<std::string>());
  }

  // 6. predict over the breathing trace
  json prediction = nullptr;
  if (c.trace) {
    prediction = stages.run("predict", {{"scene", scene_key}, {"trace", hashes["trace"]}, {"case", {c.effective["trace"], scene_keys}}},
                            [&](const fs::path& folder) {
                              io::TraceReadOptions ro;
                              ro.column = c.trace->column;
                              ro.time_column = c.trace->time_column;
                              const io::Trace trace = io::read_trace(c.trace->path, ro);
                              PredictOptions po;
                              po.tidal_volume_ml = c.trace->tidal_volume_ml;
                              po.invert = c.trace->invert;
                              po.time_step = c.trace->time_step;
                              po.max_duration_s = c.trace->max_duration_s;
                              po.threads = c.threads;
                              po.progress = !o.quiet;
                              std::string note;
                              if (!fit.is_null()) {
                                try {
                                  po.uncertainty = read_fit((out / "fit" / "fit.json").string());
                                } catch (const io::InputError& e) {
                                  note = std::string("no uncertainty band: ") + e.what();
                                }
                              }
                              PredictResult r = predict(scene, trace, po);
                              if (!note.empty()) r.json["warnings"].push_back(note);
                              r.json.erase("wall_s");
                              r.json.erase("run_wall_s");
                              r.json.erase("real_time_factor");
                              write_prediction(folder.string(), r);
                              return json{{"predict", r.json}, {"apex", apex_curves(r.apex_csv)}};
                            });
    for (const auto& w : prediction["predict"].value("warnings", json::array())) warnings.push_back("predict: " + w.get<std::string>());
  }

  // 7. compare the predicted end-inspiration diaphragm with the reference
  json comparison = nullptr;
  const CompareOptions compare_options = case_compare_options(c);
  if (c.reference) {
    comparison = stages.run("compare", {{"simulate", stages.key("simulate")}, {"check", stages.key("check")}, {"case", c.effective["compare"]},
                                        {"seed", c.seed}},
                            [&](const fs::path& folder) {
                              const io::Surface predicted = io::read_surface((out / "simulate" / "end_inspiration_diaphragm.vtp").string()).surface;
                              const io::Surface reference = load_case_surface(*c.reference).surface;
                              const CompareResult r = compare_surfaces(predicted, reference, compare_options);
                              io::write_vtp((folder / "predicted.vtp").string(), with_distances(predicted, r.predicted_to_reference));
                              io::write_vtp((folder / "reference.vtp").string(), with_distances(reference, r.reference_to_predicted));
                              json j = compare_json(r, compare_options);
                              j.erase("timings_s");
                              write_json_atomically((folder / "compare.json").string(), j);
                              return j;
                            });
  }

  // a stage this case does not have leaves no folder of an earlier case's behind
  for (const char* name : {"check", "register", "fit", "simulate", "accuracy", "predict", "compare"})
    if (stages.key(name).empty()) fs::remove_all(out / name);

  // 8. the report
  ReportInputs in{c, hashes, version, stages.records(), check, reg, fit, simulated, accuracy, prediction, comparison, warnings};
  in.total_wall_s = seconds_since(start);
  const json report = report_json(in);
  write_json_atomically((out / "report.json").string(), report);
  if (c.write_html) write_report_html((out / "report.html").string(), report, out, c);
  if (!o.quiet) {
    std::cerr << "run: wrote " << (out / "report.json").string();
    if (c.write_html) std::cerr << " and " << (out / "report.html").string();
    std::cerr << " (" << seconds_since(start) << " s)\n";
  }
  return 0;
}

}  // namespace phrenic::pipeline
