// CGAL's AABB tree over a surface's triangles (the baseline, and a second oracle). All of CGAL
// stays in this translation unit. Default settings, as a user of CGAL would have them: exact-free
// Simple_cartesian<double> kernel, triangle primitives that dereference an iterator into the
// triangle list, and the search structure (a k-d tree over sample points that gives each query
// its first hint) built at construction by accelerate_distance_queries().
//
// Once built, the tree is not modified by queries (closest_point is const, and the lazy builds it
// would otherwise trigger are done here up front), so queries may run from several threads.
#include "registration/cgal_distance.hpp"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace phrenic::registration {

namespace {
using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Iterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, Iterator>;
using Traits = CGAL::AABB_traits<Kernel, Primitive>;   // AABB_traits_3 only from CGAL 6
using AabbTree = CGAL::AABB_tree<Traits>;
}  // namespace

struct CgalDistance::Tree {
  std::vector<Triangle> triangles;   // the primitives point into this; it outlives the tree
  AabbTree tree;
};

CgalDistance::CgalDistance(const io::Surface& surface) : tree_(std::make_unique<Tree>()) {
  if (surface.triangles.empty())
    throw std::invalid_argument("CgalDistance: the surface has no triangles");
  const int n = int(surface.vertices.size());
  tree_->triangles.reserve(surface.triangles.size());
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    Point corner[3];
    for (int k = 0; k < 3; ++k) {
      const int v = surface.triangles[t][k];
      if (v < 0 || v >= n)
        throw std::invalid_argument("CgalDistance: triangle " + std::to_string(t) +
                                    " names vertex " + std::to_string(v) + " of " +
                                    std::to_string(n));
      const Eigen::Vector3d& x = surface.vertices[v];
      if (!x.allFinite())
        throw std::invalid_argument("CgalDistance: vertex " + std::to_string(v) +
                                    " is not finite");
      corner[k] = Point(x.x(), x.y(), x.z());
    }
    tree_->triangles.emplace_back(corner[0], corner[1], corner[2]);
  }
  tree_->tree.insert(tree_->triangles.cbegin(), tree_->triangles.cend());
  tree_->tree.build();
  tree_->tree.accelerate_distance_queries();
}

CgalDistance::~CgalDistance() = default;

Eigen::Vector3d CgalDistance::closest_point(const Eigen::Vector3d& p) const {
  const Point q = tree_->tree.closest_point(Point(p.x(), p.y(), p.z()));
  return {q.x(), q.y(), q.z()};
}

}  // namespace phrenic::registration
