// Area-weighted samples of a surface, reproducible from a seed: the points over which the
// headline comparison statistics are computed (vertex-only statistics over-weight dense parts
// and miss what lies between vertices).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::registration {

struct SurfaceSamples {
  std::vector<Eigen::Vector3d> points;
  std::vector<double> weights;        // the area (mm²) each sample stands for; they sum to the area
  std::vector<int> triangle;          // the triangle each sample lies in
};

// Stratified sampling: every triangle of positive area gets max(1, round(area × density))
// points, uniform in the triangle, each weighted area / count; zero-area triangles get none.
// The same surface, density (samples per mm², > 0) and seed give the same samples on every
// platform (own generator, no std:: distributions).
SurfaceSamples sample_surface(const io::Surface& surface, double density_per_mm2, std::uint64_t seed);

}  // namespace phrenic::registration
