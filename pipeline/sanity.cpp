#include "pipeline/sanity.hpp"

#include <algorithm>
#include <limits>

#include "io/validate.hpp"
#include "registration/distance.hpp"

namespace phrenic::pipeline {

Crossings crossings(const sim::Triangles& tris, const std::vector<sim::Vec3>& rest, const std::vector<sim::Vec3>& now) {
  Crossings c;
  if (tris.empty()) return c;
  io::Surface s;
  s.vertices = now;
  s.triangles = tris;
  io::ValidateOptions options;
  options.self_intersections = true;
  c.pairs = io::validate(s, options).intersecting_faces;
  for (const auto& [f, g] : c.pairs) {
    const auto& ta = tris[f];
    const auto& tb = tris[g];
    // an upper bound of the rest gap (vertex to triangle, both ways), and the longest rest edge
    double gap = std::numeric_limits<double>::infinity(), edge = 0;
    for (int k = 0; k < 3; ++k) {
      gap = std::min(gap, (rest[ta[k]] - registration::closest_point_on_triangle(rest[ta[k]], rest[tb[0]], rest[tb[1]], rest[tb[2]]).point).norm());
      gap = std::min(gap, (rest[tb[k]] - registration::closest_point_on_triangle(rest[tb[k]], rest[ta[0]], rest[ta[1]], rest[ta[2]]).point).norm());
      edge = std::max({edge, (rest[ta[k]] - rest[ta[(k + 1) % 3]]).norm(), (rest[tb[k]] - rest[tb[(k + 1) % 3]]).norm()});
    }
    if (gap > edge) {
      ++c.apart;
      if (c.first_apart.size() < 10) c.first_apart.push_back({f, g});
    }
  }
  return c;
}

}  // namespace phrenic::pipeline
