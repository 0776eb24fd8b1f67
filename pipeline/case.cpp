#include "pipeline/case.hpp"

#include <filesystem>
#include <cmath>
#include <map>
#include <set>

#include "io/errors.hpp"
#include "io/surface_io.hpp"
#include "pipeline/yaml_reader.hpp"
#include "registration/transform.hpp"
#include "sim/geometry.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;

namespace {

// A file the case names, relative to the case's folder; it must exist.
std::string file_key(const YamlReader& in, const YAML::Node& node, const std::string& key, const fs::path& folder) {
  const std::string name = in.text(node, key);
  if (name.empty()) in.fail(node, key, "expected a file name");
  const fs::path p = fs::path(name).is_absolute() ? fs::path(name) : folder / name;
  if (!fs::is_regular_file(p)) in.fail(node, key, "no such file: " + p.string());
  return p.lexically_normal().string();
}

std::string axes_key(const YamlReader& in, const YAML::Node& node, const std::string& key) {
  const std::string code = in.text(node, key);
  try {
    registration::parse_axes(code);
  } catch (const std::invalid_argument& e) {
    in.fail(node, key, e.what());
  }
  return code;
}

CaseSurface surface_key(const YamlReader& in, const YAML::Node& node, const std::string& key, const fs::path& folder) {
  if (node.IsScalar()) in.fail(node, key, "expected a map: {surface: FILE, axes: CODE, units: mm, repairs: [...]}");
  in.keys(node, key, {"surface", "axes", "units", "repairs", "labels", "face", "face_pieces"});
  CaseSurface s;
  if (!node["surface"]) in.fail(node, key + ".surface", "required (the surface file, or a label image)");
  s.path = file_key(in, node["surface"], key + ".surface", folder);
  if (io::is_label_image_path(s.path)) {
    // a label image: its frame is RAS (io/label_image.hpp), its unit mm; labels and face say what is taken
    for (const char* k : {"units", "repairs"})
      if (node[k]) in.fail(node[k], key + "." + k, "a label image's surface is in mm and made closed; it takes no " + std::string(k));
    s.axes = node["axes"] ? axes_key(in, node["axes"], key + ".axes") : "RAS";
    if (s.axes != "RAS") in.fail(node["axes"], key + ".axes", "a label image's world frame is RAS, not " + s.axes);
    if (const YAML::Node l = node["labels"]) {
      const auto label = [&](const YAML::Node& n, const std::string& where) {
        const double v = in.number(n, where, -2147483648.0, 2147483647.0);
        if (v != std::floor(v)) in.fail(n, where, "expected a whole number (a label)");
        s.labels.labels.push_back(int(v));
      };
      if (l.IsScalar()) label(l, key + ".labels");
      else if (l.IsSequence())
        for (size_t i = 0; i < l.size(); ++i) label(l[i], key + ".labels[" + std::to_string(i) + "]");
      else in.fail(l, key + ".labels", "expected a label or a list of labels");
    }
    if (const YAML::Node f = node["face"]) {
      try {
        s.labels.face = io::parse_face(in.text(f, key + ".face"), key + ".face");
      } catch (const io::InputError&) {
        in.fail(f, key + ".face", "expected superior, inferior or all");
      }
    }
    s.labels.face_pieces = in.integer(node, key, "face_pieces", 0, 0, 1000);
    return s;
  }
  for (const char* k : {"labels", "face", "face_pieces"})
    if (node[k]) in.fail(node[k], key + "." + k, "only for a label image (.nii, .nii.gz, a slice stack's .json)");
  if (!node["axes"]) in.fail(node, key + ".axes", "required: the surface's axes code, e.g. LPS (+x left, +y posterior, +z superior)");
  s.axes = axes_key(in, node["axes"], key + ".axes");
  if (const YAML::Node u = node["units"]) {
    const std::string units = in.text(u, key + ".units");
    static const std::map<std::string, double> scale = {{"mm", 1}, {"cm", 10}, {"m", 1000}};
    if (!scale.count(units)) in.fail(u, key + ".units", "expected mm, cm or m, got '" + units + "'");
    s.scale_to_mm = scale.at(units);
  }
  if (const YAML::Node r = node["repairs"]) s.repairs = in.texts(r, key + ".repairs");
  for (const auto& r : s.repairs)
    if (r.rfind("scale", 0) == 0) in.fail(node["repairs"], key + ".repairs", "give the units with `units`, not a scale repair");
  return s;
}

std::map<std::string, double> measures_key(const YamlReader& in, const YAML::Node& node, const std::string& key,
                                           std::optional<double>* delta_v) {
  if (!node.IsMap()) in.fail(node, key, "expected a map of measures: delta_V_ml, delta_L_mm, delta_H_mm, ...");
  std::map<std::string, double> out;
  for (auto it = node.begin(); it != node.end(); ++it) {
    const std::string name = in.name_of(it->first, key);
    const std::string at = YamlReader::join(key, name);
    if (name == "delta_V_ml") {
      const double v = in.number(it->second, at, -1e5, 1e5);
      if (delta_v) *delta_v = v;
      else out[name] = v;
      continue;
    }
    if (name.rfind("delta_", 0) != 0 || name.size() < 9 || name.substr(name.size() - 3) != "_mm")
      in.fail(it->first, at, "expected delta_V_ml or a measure's name delta_..._mm (docs/measures.md)");
    if (out.count(name)) in.fail(it->first, at, "given twice");
    out[name] = in.number(it->second, at, -1e4, 1e4);
  }
  return out;
}

}  // namespace

void check_dome_faces_superior(const std::string& path, const std::string& axes, const std::string& key) {
  const io::Surface s = io::read_surface(path).surface;
  if (s.triangles.empty()) throw io::InputError(path + ": no triangles (" + key + " must be a diaphragm surface)");
  const Eigen::Vector3d up = registration::parse_axes(axes).superior;
  std::set<int> rim;
  for (const auto& [edge, n] : sim::edge_counts(s.triangles))
    if (n == 1) rim.insert({edge.first, edge.second});
  if (rim.empty()) return;   // closed: no rim to be below the middle (a lung base is cut first)
  double area = 0, middle = 0, rim_height = 0;
  Eigen::Vector3d lo = s.vertices[s.triangles[0][0]], hi = lo;
  for (const auto& t : s.triangles) {
    const Eigen::Vector3d &a = s.vertices[t[0]], &b = s.vertices[t[1]], &c = s.vertices[t[2]];
    const double w = 0.5 * (b - a).cross(c - a).norm();
    area += w;
    middle += w * up.dot(a + b + c) / 3;
    for (const auto* p : {&a, &b, &c}) {
      lo = lo.cwiseMin(*p);
      hi = hi.cwiseMax(*p);
    }
  }
  for (int v : rim) rim_height += up.dot(s.vertices[v]);
  const double rise = middle / area - rim_height / rim.size();
  const double extent = (hi - lo).norm();
  if (!(rise > 0.05 * extent)) {
    std::ostringstream out;
    out << path << ": " << key << " " << axes << " says superior is (" << up.transpose() << "), but along it the surface's middle lies "
        << rise << " mm above its rim (a diaphragm's dome rises; expected at least 5 % of its " << extent
        << " mm extent): the axes code does not match this surface";
    throw io::InputError(out.str());
  }
}

CaseSpec load_case(const std::string& path) {
  const YAML::Node root = load_yaml_file(path, "case");
  const YamlReader in(path);
  const fs::path folder = fs::path(path).parent_path();
  CaseSpec c;
  c.path = path;
  in.keys(root, "", {"name", "synthetic", "description", "patient", "reference", "template", "registration", "measured",
                     "columns", "calibration", "trace", "simulation", "threads", "seed", "compare", "outputs"});
  c.name = root["name"] ? in.text(root["name"], "name") : fs::path(path).stem().string();
  c.synthetic = in.boolean(root, "", "synthetic", false);
  if (root["description"]) c.description = in.text(root["description"], "description");
  if (!root["patient"]) in.fail(root, "patient", "required: the patient's end-expiration diaphragm {surface, axes}");
  c.patient = surface_key(in, root["patient"], "patient", folder);
  if (root["reference"]) c.reference = surface_key(in, root["reference"], "reference", folder);
  if (!root["template"]) in.fail(root, "template", "required: the template scene (.yaml)");
  c.template_scene = file_key(in, root["template"], "template", folder);
  const std::string ext = fs::path(c.template_scene).extension().string();
  if (ext != ".yaml" && ext != ".yml") in.fail(root["template"], "template", "expected a scene file (.yaml)");
  if (const YAML::Node r = root["registration"]) {
    in.keys(r, "registration", {"similarity"});
    c.similarity = in.boolean(r, "registration", "similarity", false);
  }
  if (const YAML::Node m = root["measured"]) c.measured = measures_key(in, m, "measured", &c.measured_delta_V_ml);
  if (const YAML::Node cols = root["columns"]) {
    if (!cols.IsMap()) in.fail(cols, "columns", "expected a map: column name → measures");
    in.unique_names(cols, "columns");
    for (auto it = cols.begin(); it != cols.end(); ++it)
      c.columns[it->first.Scalar()] = measures_key(in, it->second, "columns." + it->first.Scalar(), nullptr);
  }
  if (const YAML::Node cal = root["calibration"]) {
    in.keys(cal, "calibration", {"type", "free", "sigma", "max_iterations"});
    const std::string type = cal["type"] ? in.text(cal["type"], "calibration.type") : "none";
    static const std::map<std::string, Calibration> types = {
        {"none", Calibration::None}, {"delta_v", Calibration::DeltaV}, {"measures", Calibration::Measures}, {"reference", Calibration::Reference}};
    if (!types.count(type)) in.fail(cal["type"], "calibration.type", "expected none, delta_v, measures or reference, got '" + type + "'");
    c.calibration = types.at(type);
    if (cal["free"]) c.free = in.texts(cal["free"], "calibration.free");
    if (const YAML::Node s = cal["sigma"]) {
      in.keys(s, "calibration.sigma", {"dV", "measures", "surface"});
      for (auto it = s.begin(); it != s.end(); ++it)
        c.sigma[it->first.Scalar()] = in.number(it->second, "calibration.sigma." + it->first.Scalar(), 1e-9, 1e6);
    }
    c.max_iterations = in.integer(cal, "calibration", "max_iterations", 30, 1, 1000);
    if (c.calibration == Calibration::DeltaV && !c.measured_delta_V_ml)
      in.fail(cal["type"], "calibration.type", "delta_v needs measured.delta_V_ml");
    if (c.calibration == Calibration::Measures && c.measured.empty())
      in.fail(cal["type"], "calibration.type", "measures needs measured measures (delta_L_mm, ...)");
    if (c.calibration == Calibration::Reference && !c.reference)
      in.fail(cal["type"], "calibration.type", "reference needs a reference surface");
  }
  if (const YAML::Node t = root["trace"]) {
    in.keys(t, "trace", {"file", "column", "time_column", "tidal_volume_ml", "invert", "max_duration_s", "time_step"});
    CaseSpec::Trace tr;
    if (!t["file"]) in.fail(t, "trace.file", "required (a breathing trace, docs/trace.md)");
    tr.path = file_key(in, t["file"], "trace.file", folder);
    if (t["column"]) tr.column = in.text(t["column"], "trace.column");
    if (t["time_column"]) tr.time_column = in.text(t["time_column"], "trace.time_column");
    if (t["tidal_volume_ml"]) tr.tidal_volume_ml = in.number(t["tidal_volume_ml"], "trace.tidal_volume_ml", 1, 1e4);
    if (t["invert"]) tr.invert = in.boolean(t, "trace", "invert", false);
    tr.max_duration_s = in.number(t, "trace", "max_duration_s", 0, 0, 1e6);
    tr.time_step = in.number(t, "trace", "time_step", 0, 0, 1);
    c.trace = tr;
  }
  if (const YAML::Node s = root["simulation"]) {
    in.keys(s, "simulation", {"refine", "integrator", "time_step", "error_estimate"});
    c.refine = in.integer(s, "simulation", "refine", 0, 0, 4);
    if (s["integrator"]) {
      c.integrator = in.text(s["integrator"], "simulation.integrator");
      if (c.integrator != "auto" && c.integrator != "explicit" && c.integrator != "implicit")
        in.fail(s["integrator"], "simulation.integrator", "expected auto, explicit or implicit, got '" + c.integrator + "'");
    }
    c.time_step = in.number(s, "simulation", "time_step", 0, 0, 1);
    if (s["error_estimate"]) {
      c.error_estimate = in.text(s["error_estimate"], "simulation.error_estimate");
      if (c.error_estimate != "none" && c.error_estimate != "time_step" && c.error_estimate != "time_step_and_refine")
        in.fail(s["error_estimate"], "simulation.error_estimate", "expected none, time_step or time_step_and_refine");
    }
  }
  c.threads = in.integer(root, "", "threads", 0, 0, 1024);
  c.seed = std::uint64_t(in.number(root, "", "seed", 1, 0, 9.0e15));
  if (const YAML::Node cmp = root["compare"]) {
    in.keys(cmp, "compare", {"sample_density"});
    c.sample_density = in.number(cmp, "compare", "sample_density", 2, 1e-3, 100);
  }
  if (const YAML::Node o = root["outputs"]) {
    in.keys(o, "outputs", {"frames", "html"});
    c.write_frames = in.boolean(o, "outputs", "frames", false);
    c.write_html = in.boolean(o, "outputs", "html", true);
  }

  // The axes must match the surfaces before any stage runs.
  auto check_axes = [&](const CaseSurface& s, const char* key) {
    if (io::is_label_image_path(s.path)) return;   // its frame is its header's
    try {
      check_dome_faces_superior(s.path, s.axes, key);
    } catch (const io::InputError& e) {
      in.fail(root[std::string(key).substr(0, std::string(key).find('.'))]["axes"], key, e.what());
    }
  };
  check_axes(c.patient, "patient.axes");
  if (c.reference) check_axes(*c.reference, "reference.axes");

  auto surface_json = [](const CaseSurface& s) {
    nlohmann::json j{{"surface", s.path}, {"axes", s.axes}, {"scale_to_mm", s.scale_to_mm}, {"repairs", s.repairs}};
    if (io::is_label_image_path(s.path))
      j["label_image"] = {{"labels", s.labels.labels}, {"face", io::face_name(s.labels.face)}, {"face_pieces", s.labels.face_pieces}};
    return j;
  };
  nlohmann::json& e = c.effective;
  e["name"] = c.name;
  e["synthetic"] = c.synthetic;
  e["description"] = c.description;
  e["patient"] = surface_json(c.patient);
  e["reference"] = c.reference ? surface_json(*c.reference) : nlohmann::json(nullptr);
  e["template"] = c.template_scene;
  e["registration"] = {{"similarity", c.similarity}};
  nlohmann::json measured = c.measured;
  if (c.measured_delta_V_ml) measured["delta_V_ml"] = *c.measured_delta_V_ml;
  e["measured"] = measured;
  e["columns"] = c.columns;
  static const char* names[] = {"none", "delta_v", "measures", "reference"};
  e["calibration"] = {{"type", names[int(c.calibration)]}, {"free", c.free}, {"sigma", c.sigma}, {"max_iterations", c.max_iterations}};
  if (c.trace)
    e["trace"] = {{"file", c.trace->path},
                  {"column", c.trace->column},
                  {"time_column", c.trace->time_column},
                  {"tidal_volume_ml", c.trace->tidal_volume_ml ? nlohmann::json(*c.trace->tidal_volume_ml) : nlohmann::json(nullptr)},
                  {"invert", c.trace->invert ? nlohmann::json(*c.trace->invert) : nlohmann::json(nullptr)},
                  {"max_duration_s", c.trace->max_duration_s},
                  {"time_step", c.trace->time_step}};
  else
    e["trace"] = nullptr;
  e["simulation"] = {{"refine", c.refine}, {"integrator", c.integrator.empty() ? "scene" : c.integrator},
                     {"time_step", c.time_step}, {"error_estimate", c.error_estimate}};
  e["threads"] = c.threads;
  e["seed"] = c.seed;
  e["compare"] = {{"sample_density", c.sample_density}};
  e["outputs"] = {{"frames", c.write_frames}, {"html", c.write_html}};
  return c;
}

}  // namespace phrenic::pipeline
