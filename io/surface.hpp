// The one in-memory surface every stage uses: vertices + triangles, optional per-vertex data
// arrays and per-vertex region labels. No stage cares which file format a surface came from.
#pragma once
#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

namespace phrenic::io {

struct DataArray {
  std::string name;
  int components = 1;             // 1 for scalars, 3 for vectors
  std::vector<double> values;     // vertices × components, vertex-major
};

struct Surface {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;
  std::vector<std::array<int, 2>> lines;     // polylines split into segments (VTK lines)
  std::vector<DataArray> point_data;         // per-vertex arrays, each vertices.size() long
  // Region labels: empty, or one per triangle, indexing region_names (a PML component, an OBJ
  // group or object, a glTF mesh).
  std::vector<int> triangle_region;
  std::vector<std::string> region_names;
};

}  // namespace phrenic::io
