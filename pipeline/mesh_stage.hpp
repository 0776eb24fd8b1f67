// The import stage: read a surface, validate it, optionally repair it (phrenic check, convert).
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/surface_io.hpp"
#include "io/validate.hpp"

namespace phrenic::pipeline {

// The JSON of `phrenic check` (DESIGN §4): vertices, faces, closed, manifold, components,
// boundary_edges, volume_mm3 (when closed), bbox_mm, problems, and more.
nlohmann::json report_json(const std::string& path, const io::ReadResult& read, const io::MeshReport& report);

// "weld", "weld=0.01", "drop-degenerate", "orient", "keep-largest=1", "fill-holes=50",
// "scale=1000", "thoracic-face" (comma-separated or repeated); InputError for anything else.
io::RepairOptions parse_repairs(const std::vector<std::string>& items);

}  // namespace phrenic::pipeline
