#include "pipeline/mesh_stage.hpp"

#include <sstream>

#include "io/errors.hpp"

namespace phrenic::pipeline {

nlohmann::json report_json(const std::string& path, const io::ReadResult& read, const io::MeshReport& r) {
  nlohmann::json j = {
      {"file", path},
      {"format", read.format},
      {"vertices", r.vertices},
      {"faces", r.faces},
      {"closed", r.closed},
      {"manifold", r.manifold},
      {"components", r.components},
      {"component_faces", r.component_faces},
      {"boundary_edges", r.boundary_edges},
      {"boundary_loops", r.boundary_loops},
      {"nonmanifold_edges", r.nonmanifold_edges},
      {"nonmanifold_vertices", r.nonmanifold_vertices},
      {"degenerate_faces", r.degenerate_faces},
      {"duplicate_faces", r.duplicate_faces},
      {"duplicate_vertices", r.duplicate_vertices},
      {"isolated_vertices", r.isolated_vertices},
      {"consistently_oriented", r.consistently_oriented},
      {"outward", r.outward},
      {"self_intersections", r.self_intersections},
      {"area_mm2", r.area_mm2},
      {"bbox_mm", {{r.bbox_mm[0], r.bbox_mm[1], r.bbox_mm[2]}, {r.bbox_mm[3], r.bbox_mm[4], r.bbox_mm[5]}}},
      {"problems", r.problems},
      {"warnings", r.warnings},
      {"notes", read.notes}};
  if (r.closed) j["volume_mm3"] = r.volume_mm3;
  return j;
}

io::RepairOptions parse_repairs(const std::vector<std::string>& items) {
  io::RepairOptions o;
  std::vector<std::string> words;
  for (const auto& item : items) {
    std::stringstream in(item);
    std::string w;
    while (std::getline(in, w, ','))
      if (!w.empty()) words.push_back(w);
  }
  for (const auto& w : words) {
    const auto eq = w.find('=');
    const std::string name = w.substr(0, eq);
    const std::string value = eq == std::string::npos ? "" : w.substr(eq + 1);
    auto number = [&](double lo, double hi) {
      double v = 0;
      try {
        size_t used = 0;
        v = std::stod(value, &used);
        if (used != value.size()) throw std::invalid_argument(value);
      } catch (const std::exception&) {
        throw io::InputError("--repair " + w + ": '" + value + "' is not a number");
      }
      if (!(v >= lo && v <= hi))
        throw io::InputError("--repair " + w + ": " + value + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      return v;
    };
    if (name == "weld") {
      o.weld = true;
      if (!value.empty()) o.weld_tolerance_mm = number(0, 100);
    } else if (name == "drop-degenerate" && value.empty()) {
      o.drop_degenerate = true;
    } else if (name == "orient" && value.empty()) {
      o.orient = true;
    } else if (name == "keep-largest") {
      o.keep_largest = value.empty() ? 1 : int(number(1, 1e6));
    } else if (name == "fill-holes") {
      o.fill_holes_max_edges = value.empty() ? 100 : number(3, 1e7);
    } else if (name == "scale") {
      o.scale = number(1e-9, 1e9);
    } else if (name == "thoracic-face" && value.empty()) {
      o.thoracic_face = true;
    } else {
      throw io::InputError("--repair: '" + w +
                           "' is not a repair (expected weld[=TOL_MM], drop-degenerate, orient, keep-largest[=N], "
                           "fill-holes[=MAX_EDGES], scale=FACTOR, thoracic-face)");
    }
  }
  return o;
}

}  // namespace phrenic::pipeline
