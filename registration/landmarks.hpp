// Landmarks: anatomical points a user marked on both surfaces (register --landmarks). Closest
// points cannot see a surface slide along itself; a landmark pins where a point of it goes.
#pragma once
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "registration/transform.hpp"

namespace phrenic::registration {

// A point of the moving surface and where it must go.
struct Landmark {
  Eigen::Vector3d moving, target;
};

// The similarity (rotation and translation, and a scale when `similarity`) taking the landmarks'
// moving points onto their targets in least squares (Umeyama), when three or more span a plane;
// nothing otherwise (on a line, the rotation about it is free).
std::optional<Similarity> landmark_alignment(const std::vector<Landmark>& landmarks, bool similarity);

// The displacement at each of `points` of the smooth field through the landmarks (moving point →
// target): Gaussian radial functions, of width the median distance from a landmark to its nearest
// other, fitted so that the field takes each moving point onto its target. It fades to nothing
// away from the landmarks, so a few of them, noisy, cannot tilt or stretch what lies far from them.
std::vector<Eigen::Vector3d> landmark_field(const std::vector<Landmark>& landmarks, const std::vector<Eigen::Vector3d>& points);

}  // namespace phrenic::registration
