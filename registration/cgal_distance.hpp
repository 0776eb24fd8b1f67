// CGAL's AABB tree over a surface's triangles, behind a small interface so CGAL stays in one
// translation unit: the baseline the benchmark measures our hierarchy against, and a second,
// independent oracle in the tests.
#pragma once
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::registration {

class CgalDistance {
 public:
  explicit CgalDistance(const io::Surface& surface);   // builds the tree and its search structure
  ~CgalDistance();
  CgalDistance(const CgalDistance&) = delete;
  CgalDistance& operator=(const CgalDistance&) = delete;

  // The closest point of the surface to p (CGAL's closest_point_and_primitive).
  Eigen::Vector3d closest_point(const Eigen::Vector3d& p) const;

 private:
  struct Tree;
  std::unique_ptr<Tree> tree_;
};

}  // namespace phrenic::registration
