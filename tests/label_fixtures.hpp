// Analytic label images for the label tests: an ellipsoid (or the dome above a plane through it)
// rasterised on a rotated, shifted grid, and the exact distances to its surface and its slices.
#pragma once
#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "io/label_image.hpp"

namespace phrenic::test {

struct Ellipsoid {
  Eigen::Vector3d semi;                                  // semi-axes, mm, along the grid's axes
  Eigen::Matrix4d frame = Eigen::Matrix4d::Identity();   // grid mm → world (a rotation and a shift)
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();      // in grid mm (set by rasterise)
  double cut = -std::numeric_limits<double>::infinity(); // a dome: only grid z − centre z ≥ cut

  Eigen::Vector3d grid(const Eigen::Vector3d& world) const {
    return frame.topLeftCorner<3, 3>().transpose() * (world - frame.topRightCorner<3, 1>()) - centre;
  }
  bool inside(const Eigen::Vector3d& q) const { return q.cwiseQuotient(semi).norm() < 1 && q.z() >= cut; }
  // First-order distance (F − 1) / |∇F| of a world point to the ellipsoid, F = |q / semi|.
  double distance(const Eigen::Vector3d& world) const {
    const Eigen::Vector3d q = grid(world);
    const double F = q.cwiseQuotient(semi).norm();
    return std::abs(F - 1) / (q.cwiseQuotient(semi.cwiseProduct(semi)) / F).norm();
  }
  // The same in the point's slice (grid z constant): to the ellipse the ellipsoid cuts there.
  double distance_in_slice(const Eigen::Vector3d& world) const {
    const Eigen::Vector3d q = grid(world);
    const double s2 = 1 - (q.z() / semi.z()) * (q.z() / semi.z());
    if (!(s2 > 0)) return std::numeric_limits<double>::infinity();
    const Eigen::Vector2d a = semi.head<2>() * std::sqrt(s2), p = q.head<2>();
    const double F = p.cwiseQuotient(a).norm();
    return std::abs(F - 1) / (p.cwiseQuotient(a.cwiseProduct(a)) / F).norm();
  }
};

// The ellipsoid rasterised on a grid of spacing h (voxel centres inside are label 1): a cube of
// 2 × the largest semi-axis + 8 mm; its centre is put off the voxel centres.
inline io::LabelImage rasterise(Ellipsoid& e, const Eigen::Vector3d& h) {
  io::LabelImage im;
  im.path = "ellipsoid";
  for (int a = 0; a < 3; ++a) im.size[a] = std::int64_t(std::ceil((2 * e.semi.maxCoeff() + 8) / h[a]));   // a cube of grid
  im.spacing = h;
  im.voxel_to_world = e.frame;
  im.voxel_to_world.topLeftCorner<3, 3>() = e.frame.topLeftCorner<3, 3>() * h.asDiagonal();
  im.labels.assign(std::size_t(im.size[0] * im.size[1] * im.size[2]), 0);
  e.centre = 0.5 * Eigen::Vector3d(double(im.size[0] - 1) * h[0], double(im.size[1] - 1) * h[1], double(im.size[2] - 1) * h[2]) +
             Eigen::Vector3d(0.31, -0.17, 0.23);
  for (std::int64_t k = 0; k < im.size[2]; ++k)
    for (std::int64_t j = 0; j < im.size[1]; ++j)
      for (std::int64_t i = 0; i < im.size[0]; ++i)
        if (e.inside(Eigen::Vector3d(double(i) * h[0], double(j) * h[1], double(k) * h[2]) - e.centre))
          im.labels[std::size_t(i + im.size[0] * (j + im.size[1] * k))] = 1;
  return im;
}

}  // namespace phrenic::test
