#include "pipeline/run_report.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "io/surface_io.hpp"
#include "pipeline/files.hpp"
#include "registration/transform.hpp"
#include "report/html.hpp"
#include "report/render.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

std::string phrenic_version() { return PHRENIC_VERSION; }
std::string phrenic_git_hash() { return PHRENIC_GIT_HASH; }

CompareOptions case_compare_options(const CaseSpec& c) {
  CompareOptions o;
  o.seed = c.seed;
  o.density_per_mm2 = c.sample_density;
  o.threads = c.threads;
  o.tolerances_mm = {1, 2, 3, 5};
  return o;
}

json apex_curves(const std::string& apex_csv) {
  std::istringstream in(apex_csv);
  std::string line;
  std::getline(in, line);   // header: time_s,activation,delta_V_ml,left_si,left_ap,left_lr,right_si,...
  std::vector<std::array<double, 5>> rows;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::vector<double> v;
    for (std::string f; std::getline(fields, f, ',');) v.push_back(std::stod(f));
    if (v.size() >= 9) rows.push_back({v[0], v[1], v[2], v[3], v[6]});
  }
  const size_t every = std::max<size_t>(1, (rows.size() + 1999) / 2000);
  json out = {{"time_s", json::array()}, {"activation", json::array()}, {"delta_V_ml", json::array()},
              {"left_si_mm", json::array()}, {"right_si_mm", json::array()}};
  const char* keys[] = {"time_s", "activation", "delta_V_ml", "left_si_mm", "right_si_mm"};
  for (size_t i = 0; i < rows.size(); i += every)
    for (int k = 0; k < 5; ++k) out[keys[k]].push_back(rows[i][k]);
  return out;
}

namespace {

// The rows of the table of measures: the paper's four (ΔV, ΔL, ΔH, ΔR) and every other measured one.
json measures_table(const CaseSpec& c, const json& predicted) {
  std::vector<std::pair<std::string, std::string>> names = {
      {"delta_V_ml", "ΔV (ml)"}, {"delta_L_mm", "ΔL (mm)"}, {"delta_H_mm", "ΔH (mm)"}, {"delta_R_mm", "ΔR (mm)"}};
  for (const auto& measured : c.measured) {
    const std::string& name = measured.first;   // (a lambda cannot use a structured binding in C++17)
    if (std::none_of(names.begin(), names.end(), [&](const auto& n) { return n.first == name; })) names.push_back({name, name});
  }
  json rows = json::array();
  for (const auto& [name, label] : names) {
    json reference = nullptr;
    if (name == "delta_V_ml" && c.measured_delta_V_ml) reference = *c.measured_delta_V_ml;
    if (c.measured.count(name)) reference = c.measured.at(name);
    const json value = predicted.contains(name) ? predicted[name] : json(nullptr);
    json columns = json::object();
    for (const auto& [column, values] : c.columns) {
      if (name == "delta_V_ml") columns[column] = values.count("delta_V_ml") ? json(values.at("delta_V_ml")) : json(nullptr);
      else columns[column] = values.count(name) ? json(values.at(name)) : json(nullptr);
    }
    const json error = reference.is_number() && value.is_number() ? json(value.get<double>() - reference.get<double>()) : json(nullptr);
    rows.push_back({{"measure", name}, {"label", label}, {"reference", reference}, {"predicted", value}, {"error", error}, {"columns", columns}});
  }
  return rows;
}

// The runs behind the error estimate, with their run times: this one, at half the step, finer.
json accuracy_figure(const json& accuracy, const json& simulated, const std::vector<StageRecord>& stages) {
  json runs = json::array();
  if (accuracy.is_null() || accuracy.contains("error")) return {{"runs", runs}};
  double simulate_wall = 0;
  for (const auto& s : stages)
    if (s.name == "simulate") simulate_wall = s.run_wall_s;
  const json& summary = simulated["summary"];
  const json& ts = accuracy["time_step"];
  runs.push_back({{"name", "this run"}, {"particles", summary["particles"]}, {"substep_s", ts["substep_s"]},
                  {"delta_V_ml", summary["measures"]["delta_V_ml"]}, {"wall_s", simulate_wall}});
  runs.push_back({{"name", "half the step"}, {"particles", summary["particles"]}, {"substep_s", ts["halved_substep_s"]},
                  {"delta_V_ml", ts["delta_V_ml"]}, {"wall_s", ts["wall_s"]}});
  if (accuracy.contains("refine")) {
    const json& r = accuracy["refine"];
    runs.push_back({{"name", "one refinement finer"}, {"particles", r["particles"]}, {"substep_s", ts["substep_s"]},
                    {"delta_V_ml", r["delta_V_ml"]}, {"wall_s", r["wall_s"]}});
  }
  return {{"runs", runs}, {"delta_V_ml", accuracy["delta_V_ml"]}, {"diaphragm_max_mm", accuracy["diaphragm_max_mm"]},
          {"method", accuracy["method"]}};
}

// Each vertex's share of the area: a third of each triangle it is a corner of.
std::vector<double> vertex_areas(const io::Surface& s) {
  std::vector<double> a(s.vertices.size(), 0);
  for (const auto& t : s.triangles) {
    const double area = 0.5 * (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).norm();
    for (int v : t) a[v] += area / 3;
  }
  return a;
}

const io::DataArray* find_array(const io::Surface& s, const std::string& name) {
  for (const auto& a : s.point_data)
    if (a.name == name) return &a;
  return nullptr;
}

// The distances predicted → reference per vertex, weighted by the vertex's area, in 0.5 mm bins;
// the shares within 1, 2, 3, 5 mm are the comparison's own (area-weighted samples).
json histogram(const io::Surface& predicted, const json& comparison) {
  const io::DataArray* d = find_array(predicted, "Distance");
  if (!d) return nullptr;
  const std::vector<double> area = vertex_areas(predicted);
  const double most = *std::max_element(d->values.begin(), d->values.end());
  const int bins = std::clamp(int(std::ceil(most / 0.5)), 1, 60);
  std::vector<double> weight(bins, 0);
  double total = 0;
  for (size_t v = 0; v < d->values.size(); ++v) {
    weight[std::min(bins - 1, int(d->values[v] / 0.5))] += area[v];
    total += area[v];
  }
  json centres = json::array(), share = json::array(), cumulative = json::array();
  double sum = 0;
  for (int b = 0; b < bins; ++b) {
    sum += weight[b];
    centres.push_back(0.5 * b + 0.25);
    share.push_back(100 * weight[b] / total);
    cumulative.push_back(100 * sum / total);
  }
  json within = json::array();
  for (const char* t : {"1", "2", "3", "5"}) within.push_back(100 * comparison["predicted_to_reference"]["within_mm"][t].get<double>());
  return {{"centres_mm", centres}, {"share_percent", share}, {"cumulative_percent", cumulative}, {"within_percent", within},
          {"weights", "per vertex, a third of the area of each triangle around it"}};
}

}  // namespace

json report_json(const ReportInputs& in) {
  json stages = json::array();
  for (const auto& s : in.stages)
    stages.push_back({{"name", s.name}, {"key", s.key}, {"cached", s.cached}, {"wall_s", s.wall_s}, {"run_wall_s", s.run_wall_s}});
  json inputs = json::object();
  for (const auto& [name, hash] : in.hashes.items()) inputs[name] = {{"sha256", hash}};
  const json& summary = in.simulated["summary"];
  json registration = nullptr;
  if (!in.registration.is_null())
    registration = {{"residuals", in.registration["residuals"]},
                    {"residuals_rigid_only", in.registration["residuals_rigid_only"]},
                    {"rigid", in.registration["rigid"]},
                    {"quality", in.registration["quality"]},
                    {"warnings", in.registration["warnings"]}};
  return {{"phrenic", in.version},
          {"case", in.c.effective},
          {"inputs", inputs},
          {"threads", in.c.threads},
          {"seed", in.c.seed},
          {"stages", stages},
          {"checks", in.check},
          {"registration", registration},
          {"fit", in.fit},
          {"measures", {{"predicted", summary["measures"]}, {"table", measures_table(in.c, summary["measures"])}}},
          {"simulation", {{"particles", summary["particles"]}, {"steps", summary["steps"]}, {"stable", summary["stable"]},
                          {"parameters", summary["parameters"]}, {"volumes", summary["volumes"]}, {"wall_s", summary["wall_s"]}}},
          {"comparison", in.comparison},
          {"prediction", in.prediction.is_null() ? json(nullptr) : in.prediction["predict"]},
          {"accuracy", accuracy_figure(in.accuracy, in.simulated, in.stages)},
          {"warnings", in.warnings},
          {"total_wall_s", in.total_wall_s}};
}

void write_report_html(const std::string& path, const json& report, const fs::path& out, const CaseSpec& c) {
  const registration::AnatomicalAxes axes = registration::parse_axes(c.patient.axes);
  report::Page page;
  page.title = "phrenic report: " + c.name;
  const bool compared = !report["comparison"].is_null();
  io::Surface predicted = io::read_surface((out / (compared ? "compare/predicted.vtp" : "simulate/end_inspiration_diaphragm.vtp")).string()).surface;
  const io::Surface rest = io::read_surface((out / "simulate/rest_diaphragm.vtp").string()).surface;
  std::vector<double> values(predicted.vertices.size());
  std::string title;
  if (compared) {
    const io::DataArray* s = find_array(predicted, "Signed");
    if (!s) s = find_array(predicted, "Distance");
    values = s->values;
    title = std::string(s->name == "Signed" ? "signed" : "unsigned") + " distance to the reference";
  } else {
    for (size_t v = 0; v < values.size(); ++v) values[v] = (rest.vertices[v] - predicted.vertices[v]).dot(axes.superior);
    title = "descent from end-expiration";
  }
  for (const report::View& view : report::standard_views(axes.superior, axes.left)) {
    report::Picture picture;
    picture.width = 360;   // three side by side
    picture.height = 300;
    picture.title = title + ", from " + (view.name == "superior" ? "above" : view.name == "left" ? "the left" : "the front");
    page.pictures.push_back({"Predicted end-inspiration diaphragm coloured by " + title + " (mm), seen from " +
                                 (view.name == "superior" ? "above" : view.name == "left" ? "the patient's left" : "the front"),
                             report::base64(report::render_png(predicted, values, view, picture))});
  }
  page.meshes.push_back({"predicted end-inspiration", "#c0392b", predicted});
  if (compared) page.meshes.push_back({"reference end-inspiration", "#7f8c8d", io::read_surface((out / "compare/reference.vtp").string()).surface});
  else page.meshes.push_back({"end-expiration (registered template)", "#7f8c8d", rest});

  page.data = {{"report", report}, {"superior", {axes.superior.x(), axes.superior.y(), axes.superior.z()}},
               {"anterior", {axes.anterior().x(), axes.anterior().y(), axes.anterior().z()}}};
  json fig;
  fig["inspiration"] = read_json_file(out / "simulate" / "stage.json")["result"]["curves"];
  const fs::path predict_stage = out / "predict" / "stage.json";
  fig["apex"] = report["prediction"].is_null() ? json(nullptr) : read_json_file(predict_stage)["result"]["apex"];
  fig["histogram"] = compared ? histogram(predicted, report["comparison"]) : json(nullptr);
  fig["accuracy"] = report["accuracy"];
  page.data["figures"] = fig;
  json columns = json::array();
  for (const auto& [name, v] : c.columns) columns.push_back(name);
  json rows = json::array();
  for (const auto& r : report["measures"]["table"]) {
    json cells = json::array();
    for (const auto& [name, v] : c.columns) cells.push_back(r["columns"][name]);
    rows.push_back({{"label", r["label"]}, {"reference", r["reference"]}, {"predicted", r["predicted"]}, {"error", r["error"]}, {"columns", cells}});
  }
  page.data["table"] = {{"columns", columns}, {"rows", rows}};
  write_file_atomically(path, report::page_html(page));
}

}  // namespace phrenic::pipeline
