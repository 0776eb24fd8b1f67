// Faces that pass through each other: the check of a deformed surface against its rest shape
// that needs CGAL (behind io::validate). Register and simulate both ask it.
#pragma once
#include <array>
#include <vector>

#include "sim/volume.hpp"

namespace phrenic::pipeline {

struct Crossings {
  std::vector<std::array<int, 2>> pairs;   // every pair of faces (f < g) that intersect at `now`
  int apart = 0;                           // those farther apart at `rest` than their longest rest edge
  std::vector<std::array<int, 2>> first_apart;   // up to 10 of them
};

// The faces of `tris` that intersect at `now`. Pairs that touch or nearly touch at rest (the
// authors' cartilage meets the diaphragm at coincident particles) are not counted apart: a
// crossing between faces that were apart is a surface passing through another.
Crossings crossings(const sim::Triangles& tris, const std::vector<sim::Vec3>& rest, const std::vector<sim::Vec3>& now);

}  // namespace phrenic::pipeline
