#include "pipeline/compare.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <stdexcept>
#include <string_view>

#include <Eigen/Geometry>

#include "io/errors.hpp"
#include "io/input_limits.hpp"
#include "io/slice_stack.hpp"
#include "io/surface_io.hpp"

namespace phrenic::pipeline {

namespace {

using registration::Closest;
using registration::SurfaceDistance;
using registration::SurfaceSamples;

// Neumaier's compensated sum: the error of n additions stays near one rounding, not n.
class Sum {
 public:
  void add(double x) {
    const double t = s_ + x;
    c_ += std::abs(s_) >= std::abs(x) ? (s_ - t) + x : (x - t) + s_;
    s_ = t;
  }
  double value() const { return s_ + c_; }

 private:
  double s_ = 0, c_ = 0;
};

double weight_of(const std::vector<double>& weights, std::size_t i) { return weights.empty() ? 1.0 : weights[i]; }

// The indices of `values` in increasing order of value (ties by index: the same on every run).
std::vector<std::size_t> sorted_order(const std::vector<double>& values) {
  std::vector<std::size_t> order(values.size());
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return values[a] < values[b] || (values[a] == values[b] && a < b);
  });
  return order;
}

double quantile_in_order(const std::vector<double>& values, const std::vector<double>& weights,
                         const std::vector<std::size_t>& order, double total, double q) {
  if (order.empty() || !(total > 0)) return Stats::kNaN;
  const double target = q * total;
  Sum cumulative;
  for (std::size_t i : order) {
    cumulative.add(weight_of(weights, i));
    if (cumulative.value() >= target) return values[i];
  }
  return values[order.back()];   // q·total above the rounded total
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double surface_area(const io::Surface& s) {
  Sum area;
  for (const auto& t : s.triangles)
    area.add(0.5 * (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).norm());
  return area.value();
}

// The shortest text that reads back as the same double.
std::string shortest(double value) {
  char buf[32];
  return std::string(buf, std::to_chars(buf, buf + sizeof buf, value).ptr);
}

nlohmann::json number_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

// Why a point has no counterpart on the other surface, if it has none.
enum class Match { Matched, BeyondCutoff, BeyondRim };

// p, with its closest point c on the surface `to`: beyond the cut-off, beyond the rim (the closest
// point on the rim and p off to the side of it in the closest triangle's plane), or matched.
Match classify(const Eigen::Vector3d& p, const Closest& c, const io::Surface& to, const CompareOptions& o) {
  if (c.distance > o.cutoff_mm) return Match::BeyondCutoff;
  if (!c.on_boundary || !(c.distance > o.rim_tolerance_mm)) return Match::Matched;
  const auto& t = to.triangles[c.triangle];
  const Eigen::Vector3d normal = (to.vertices[t[1]] - to.vertices[t[0]]).cross(to.vertices[t[2]] - to.vertices[t[0]]);
  const Eigen::Vector3d offset = p - c.point;
  // No plane (a zero-area triangle): all of the offset counts as sideways.
  const Eigen::Vector3d sideways =
      normal.squaredNorm() > 0 ? Eigen::Vector3d(offset - offset.dot(normal) / normal.squaredNorm() * normal) : offset;
  return sideways.norm() > o.rim_tolerance_mm ? Match::BeyondRim : Match::Matched;
}

void check_options(const CompareOptions& o) {
  auto refuse = [](const std::string& what) { throw std::invalid_argument("compare: " + what); };
  if (!(o.density_per_mm2 > 0) || !std::isfinite(o.density_per_mm2))
    refuse("the sample density must be a positive number of samples per mm²");
  if (!(o.cutoff_mm >= 0)) refuse("the cut-off must be ≥ 0 mm");
  if (!(o.rim_tolerance_mm >= 0)) refuse("the rim tolerance must be ≥ 0 mm");
  if (o.max_samples_per_surface < 1) refuse("at least one sample per surface");
  if (o.threads < 0) refuse("the thread count must be ≥ 0 (0: every core)");
  for (double t : o.tolerances_mm)
    if (!(t >= 0) || !std::isfinite(t)) refuse("tolerances must be finite and ≥ 0 mm");
}

// The samples of `s` at the requested density, or at the one that gives the cap.
SurfaceSamples sample(const io::Surface& s, const char* name, const CompareOptions& o, SurfaceInfo& info) {
  const double area = surface_area(s);
  if (!(area > 0)) throw std::invalid_argument(std::string("compare: the ") + name + " surface has no area");
  info.density_per_mm2 = std::min(o.density_per_mm2, double(o.max_samples_per_surface) / area);
  info.capped = info.density_per_mm2 < o.density_per_mm2;
  SurfaceSamples samples = registration::sample_surface(s, info.density_per_mm2, o.seed);
  info.vertices = s.vertices.size();
  info.triangles = s.triangles.size();
  info.samples = samples.points.size();
  return samples;
}

nlohmann::json directed_json(const DirectedStats& d, const CompareOptions& o) {
  nlohmann::json within = nlohmann::json::object();
  for (std::size_t t = 0; t < o.tolerances_mm.size(); ++t)
    within[shortest(o.tolerances_mm[t])] = d.within_mm2[t] / d.area_mm2;
  nlohmann::json matched = stats_json(d.matched, true);
  matched["area_share"] = d.matched.weight / d.area_mm2;
  return {// the headline: area-weighted, with the maximum over samples and vertices
          {"mean", number_or_null(d.area_weighted.mean)},
          {"rms", number_or_null(d.area_weighted.rms)},
          {"median", number_or_null(d.area_weighted.median)},
          {"p95", number_or_null(d.area_weighted.p95)},
          {"max", d.max},
          {"area_weighted", stats_json(d.area_weighted, true)},
          {"vertices", stats_json(d.vertices, false)},
          {"matched", matched},
          {"within_mm", within},
          {"unmatched",
           {{"area_share", d.unmatched_area_share},
            {"vertex_share", d.unmatched_vertex_share},
            {"beyond_cutoff_area_share", d.beyond_cutoff_area_share},
            {"beyond_rim_area_share", d.beyond_rim_area_share}}},
          {"signed", d.signed_available}};
}

nlohmann::json sampling_json(const SurfaceInfo& s) {
  return {{"samples", s.samples}, {"density_per_mm2", s.density_per_mm2}, {"capped", s.capped}};
}

// ---- point files ---------------------------------------------------------------------------

bool blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

std::string_view trimmed(std::string_view text) {
  while (!text.empty() && blank(text.front())) text.remove_prefix(1);
  while (!text.empty() && blank(text.back())) text.remove_suffix(1);
  return text;
}

// The fields of a line: between commas when it has any (each trimmed), else between blanks.
std::vector<std::string_view> fields_of(std::string_view line) {
  std::vector<std::string_view> fields;
  const bool commas = line.find(',') != std::string_view::npos;
  std::size_t start = 0;
  while (start <= line.size()) {
    std::size_t end = start;
    while (end < line.size() && (commas ? line[end] != ',' : !blank(line[end]))) ++end;
    if (commas || end > start) fields.push_back(trimmed(line.substr(start, end - start)));
    start = end + 1;
    if (!commas)
      while (start < line.size() && blank(line[start])) ++start;
  }
  return fields;
}

// The whole field as a number (no locale; a leading '+' allowed).
bool number_in(std::string_view field, double& value) {
  if (field.size() > 1 && field.front() == '+' && field[1] != '-') field.remove_prefix(1);
  const auto result = std::from_chars(field.data(), field.data() + field.size(), value);
  return !field.empty() && result.ec == std::errc() && result.ptr == field.data() + field.size();
}

}  // namespace

std::vector<std::vector<double>> read_number_rows(const std::string& path, std::size_t columns, const std::string& row,
                                                  const std::string& things, const char* format) {
  static const char* const kWords[] = {"zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine"};
  const std::string count = columns < 10 ? kWords[columns] : std::to_string(columns);
  const std::string bytes = io::read_input_file(path, format);
  io::check_line_lengths(path, bytes);
  std::vector<std::vector<double>> rows;
  bool first = true;
  std::size_t number = 0;
  for (std::size_t start = 0; start < bytes.size(); ) {
    const std::size_t end = std::min(bytes.find('\n', start), bytes.size());
    std::string_view text = std::string_view(bytes).substr(start, end - start);
    start = end + 1;
    ++number;
    text = trimmed(text.substr(0, text.find('#')));
    if (text.empty()) continue;
    const std::vector<std::string_view> fields = fields_of(text);
    std::vector<double> values(columns);
    bool numbers = fields.size() == columns, any_number = false;
    for (std::size_t k = 0; k < fields.size(); ++k) {
      double v;
      const bool is_number = number_in(fields[k], v);
      any_number = any_number || is_number;
      numbers = numbers && is_number;
      if (is_number && k < columns) values[k] = v;
    }
    const bool header = first && !any_number;
    first = false;
    if (header) continue;
    const std::string where = path + ":" + std::to_string(number) + ": ";
    if (!numbers) {
      const std::string shown = text.size() > 60 ? std::string(text.substr(0, 60)) + "..." : std::string(text);
      throw io::InputError(where + "expected " + count + " numbers " + row +
                           " (separated by commas or blanks), got " + std::to_string(fields.size()) + " field(s): '" + shown + "'");
    }
    for (double v : values)
      if (!std::isfinite(v)) throw io::InputError(where + "expected finite numbers, got '" + std::string(text) + "'");
    rows.push_back(std::move(values));
  }
  if (rows.empty()) throw io::InputError(path + ": no " + things + " (expected lines of " + count + " numbers " + row + ")");
  return rows;
}

namespace {

std::vector<Eigen::Vector3d> read_text_points(const std::string& path) {
  std::vector<Eigen::Vector3d> points;
  for (const std::vector<double>& r : read_number_rows(path, 3, "x, y, z", "points", "point")) points.emplace_back(r[0], r[1], r[2]);
  return points;
}

}  // namespace

// ---- statistics --------------------------------------------------------------------------------

double weighted_quantile(const std::vector<double>& values, const std::vector<double>& weights, double q) {
  Sum total;
  for (std::size_t i = 0; i < values.size(); ++i) total.add(weight_of(weights, i));
  return quantile_in_order(values, weights, sorted_order(values), total.value(), q);
}

Stats summarize(const std::vector<double>& values, const std::vector<double>& weights) {
  Stats s;
  s.count = values.size();
  if (s.count == 0) return s;
  Sum w, wd, wd2;
  double largest = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double wi = weight_of(weights, i), d = values[i];
    w.add(wi);
    wd.add(wi * d);
    wd2.add(wi * d * d);
    largest = std::max(largest, d);
  }
  s.weight = w.value();
  s.mean = wd.value() / s.weight;
  s.rms = std::sqrt(wd2.value() / s.weight);
  s.max = largest;
  const std::vector<std::size_t> order = sorted_order(values);
  s.median = quantile_in_order(values, weights, order, s.weight, 0.5);
  s.p95 = quantile_in_order(values, weights, order, s.weight, 0.95);
  return s;
}

nlohmann::json stats_json(const Stats& s, bool area) {
  nlohmann::json j = {{"count", s.count},
                      {"mean", number_or_null(s.mean)},
                      {"rms", number_or_null(s.rms)},
                      {"median", number_or_null(s.median)},
                      {"p95", number_or_null(s.p95)},
                      {"max", number_or_null(s.max)}};
  if (area) j["area_mm2"] = s.weight;
  return j;
}

// ---- comparing two surfaces ------------------------------------------------------------------

DirectedStats directed(const io::Surface& to, const SurfaceDistance& to_distance, const io::Surface& from,
                       const SurfaceSamples& samples, const CompareOptions& options) {
  const std::size_t ns = samples.points.size(), nv = from.vertices.size();
  // One batch: the samples, then the vertices.
  std::vector<Eigen::Vector3d> points;
  points.reserve(ns + nv);
  points.insert(points.end(), samples.points.begin(), samples.points.end());
  points.insert(points.end(), from.vertices.begin(), from.vertices.end());
  const std::vector<Closest> closest = to_distance.closest_all(points, options.threads);

  DirectedStats r;
  const std::size_t nt = options.tolerances_mm.size();
  std::vector<Sum> within(nt);
  Sum beyond_cutoff, beyond_rim;
  std::vector<double> distance(ns), matched_distance, matched_weight;
  for (std::size_t i = 0; i < ns; ++i) {
    const Closest& c = closest[i];
    const double w = samples.weights[i];
    distance[i] = c.distance;
    for (std::size_t t = 0; t < nt; ++t)
      if (c.distance <= options.tolerances_mm[t]) within[t].add(w);
    switch (classify(samples.points[i], c, to, options)) {
      case Match::Matched:
        matched_distance.push_back(c.distance);
        matched_weight.push_back(w);
        break;
      case Match::BeyondCutoff: beyond_cutoff.add(w); break;
      case Match::BeyondRim: beyond_rim.add(w); break;
    }
  }
  r.area_weighted = summarize(distance, samples.weights);
  r.matched = summarize(matched_distance, matched_weight);
  r.area_mm2 = r.area_weighted.weight;
  for (const Sum& s : within) r.within_mm2.push_back(s.value());
  r.beyond_cutoff_area_share = beyond_cutoff.value() / r.area_mm2;
  r.beyond_rim_area_share = beyond_rim.value() / r.area_mm2;
  r.unmatched_area_share = r.beyond_cutoff_area_share + r.beyond_rim_area_share;

  // Vertices: every one gets its distances (the .vtp arrays); the statistics take those that a
  // triangle uses (an isolated vertex is not part of the surface).
  std::vector<char> used(nv, 0);
  for (const auto& t : from.triangles)
    for (int v : t) used[v] = 1;
  r.signed_available = to_distance.signed_available();
  r.vertex_distance.resize(nv);
  if (r.signed_available) r.vertex_signed.resize(nv);
  std::vector<double> used_distance;
  std::size_t unmatched_vertices = 0;
  for (std::size_t v = 0; v < nv; ++v) {
    const Closest& c = closest[ns + v];
    r.vertex_distance[v] = c.distance;
    if (r.signed_available) r.vertex_signed[v] = c.signed_distance;
    if (!used[v]) continue;
    used_distance.push_back(c.distance);
    if (classify(from.vertices[v], c, to, options) != Match::Matched) ++unmatched_vertices;
  }
  r.vertices = summarize(used_distance);
  r.unmatched_vertex_share = used_distance.empty() ? 0.0 : double(unmatched_vertices) / double(used_distance.size());
  r.max = std::max(ns ? r.area_weighted.max : 0.0, used_distance.empty() ? 0.0 : r.vertices.max);
  return r;
}

CompareResult compare_surfaces(const io::Surface& predicted, const io::Surface& reference,
                               const CompareOptions& options) {
  check_options(options);
  const auto start = std::chrono::steady_clock::now();
  const SurfaceDistance to_reference(reference);
  const double build_s = seconds_since(start);
  CompareResult r = compare_surfaces(predicted, reference, to_reference, options);
  r.timings.build_s += build_s;   // both queries' construction, as without a prebuilt one
  r.timings.total_s += build_s;
  return r;
}

CompareResult compare_surfaces(const io::Surface& predicted, const io::Surface& reference,
                               const SurfaceDistance& to_reference, const CompareOptions& options) {
  check_options(options);
  if (to_reference.triangle_count() != int(reference.triangles.size()))
    throw std::invalid_argument("compare: the reference's distance query has " + std::to_string(to_reference.triangle_count()) +
                                " triangles, the reference " + std::to_string(reference.triangles.size()));
  const auto start = std::chrono::steady_clock::now();
  CompareResult r;
  const SurfaceDistance to_predicted(predicted);
  r.predicted.signed_available = to_predicted.signed_available();
  r.reference.signed_available = to_reference.signed_available();
  r.timings.build_s = seconds_since(start);

  auto step = std::chrono::steady_clock::now();
  const SurfaceSamples predicted_samples = sample(predicted, "predicted", options, r.predicted);
  const SurfaceSamples reference_samples = sample(reference, "reference", options, r.reference);
  r.timings.sampling_s = seconds_since(step);

  step = std::chrono::steady_clock::now();
  r.predicted_to_reference = directed(reference, to_reference, predicted, predicted_samples, options);
  r.reference_to_predicted = directed(predicted, to_predicted, reference, reference_samples, options);
  r.timings.queries_s = seconds_since(step);

  const DirectedStats &pr = r.predicted_to_reference, &rp = r.reference_to_predicted;
  r.predicted.area_mm2 = pr.area_mm2;
  r.reference.area_mm2 = rp.area_mm2;
  r.hausdorff = std::max(pr.max, rp.max);
  for (std::size_t t = 0; t < options.tolerances_mm.size(); ++t)
    r.surface_dice.push_back((pr.within_mm2[t] + rp.within_mm2[t]) / (pr.area_mm2 + rp.area_mm2));
  r.timings.total_s = seconds_since(start);
  return r;
}

nlohmann::json compare_json(const CompareResult& r, const CompareOptions& o) {
  nlohmann::json dice = nlohmann::json::object();
  for (std::size_t t = 0; t < o.tolerances_mm.size(); ++t) dice[shortest(o.tolerances_mm[t])] = r.surface_dice[t];
  auto counts = [](const SurfaceInfo& s) {
    return nlohmann::json{{"vertices", s.vertices}, {"triangles", s.triangles}, {"area_mm2", s.area_mm2}};
  };
  nlohmann::json notes = nlohmann::json::array();
  for (const auto& [info, name] : {std::pair{&r.predicted, "predicted"}, std::pair{&r.reference, "reference"}}) {
    if (info->capped)
      notes.push_back(std::string("the ") + name + " surface is sampled at " + shortest(info->density_per_mm2) +
                      " per mm² instead of " + shortest(o.density_per_mm2) + ": at most about " +
                      std::to_string(o.max_samples_per_surface) + " samples per surface");
  }
  if (!r.predicted_to_reference.signed_available)
    notes.push_back("predicted_to_reference is unsigned (no Signed array on the predicted surface): the reference is "
                    "not consistently oriented");
  if (!r.reference_to_predicted.signed_available)
    notes.push_back("reference_to_predicted is unsigned (no Signed array on the reference surface): the predicted "
                    "surface is not consistently oriented");
  return {{"units", "mm"},
          {"predicted_to_reference", directed_json(r.predicted_to_reference, o)},
          {"reference_to_predicted", directed_json(r.reference_to_predicted, o)},
          {"hausdorff", r.hausdorff},
          {"surface_dice", dice},
          {"cutoff_mm", number_or_null(o.cutoff_mm)},
          {"rim_tolerance_mm", o.rim_tolerance_mm},
          {"sampling",
           {{"seed", o.seed},
            {"density_per_mm2", o.density_per_mm2},
            {"max_samples_per_surface", o.max_samples_per_surface},
            {"predicted", sampling_json(r.predicted)},
            {"reference", sampling_json(r.reference)}}},
          {"signed_available", {{"predicted", r.predicted.signed_available}, {"reference", r.reference.signed_available}}},
          {"surfaces", {{"predicted", counts(r.predicted)}, {"reference", counts(r.reference)}}},
          {"timings_s",
           {{"build", r.timings.build_s},
            {"sampling", r.timings.sampling_s},
            {"queries", r.timings.queries_s},
            {"total", r.timings.total_s}}},
          {"notes", notes}};
}

// ---- points: phrenic distance -----------------------------------------------------------------

std::vector<Eigen::Vector3d> read_points(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (auto& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".csv" || ext == ".xyz" || ext == ".txt" || ext == ".pts") return read_text_points(path);
  return io::read_surface(path).surface.vertices;
}

std::string distance_csv(const std::vector<Eigen::Vector3d>& points, const std::vector<Closest>& closest) {
  std::string out = "index,x,y,z,distance,signed_distance,closest_x,closest_y,closest_z\n";
  out.reserve(out.size() + points.size() * 160);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Closest& c = closest[i];
    out += std::to_string(i);
    for (double v : {points[i].x(), points[i].y(), points[i].z(), c.distance}) (out += ',') += shortest(v);
    out += ',';
    if (std::isfinite(c.signed_distance)) out += shortest(c.signed_distance);
    for (double v : {c.point.x(), c.point.y(), c.point.z()}) (out += ',') += shortest(v);
    out += '\n';
  }
  return out;
}

io::Surface read_measurable_surface(const std::string& path, const LabelInput& labels) {
  if (io::is_label_image_path(path)) return label_image_surface(io::read_label_image(path), labels);
  refuse_label_options(labels, path);
  io::Surface s = io::read_surface(path).surface;
  bool area = false;
  for (const auto& t : s.triangles)
    area = area || (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).squaredNorm() > 0;
  if (!area) throw io::InputError(path + ": no triangle of positive area (every triangle is degenerate)");
  return s;
}

// The surface with its distances to the other one as per-vertex arrays (replacing any of the same name).
io::Surface with_distances(io::Surface s, const DirectedStats& d) {
  auto put = [&](const std::string& name, const std::vector<double>& values) {
    s.point_data.erase(std::remove_if(s.point_data.begin(), s.point_data.end(),
                                      [&](const io::DataArray& a) { return a.name == name; }),
                       s.point_data.end());
    if (!values.empty()) s.point_data.push_back({name, 1, values});
  };
  put("Distance", d.vertex_distance);
  put("Signed", d.vertex_signed);
  return s;
}

}  // namespace phrenic::pipeline
