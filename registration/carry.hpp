// Carrying a displacement known on some points (the matched diaphragm) to other points (the
// rest of the trunk) smoothly: a 3D thin-plate (biharmonic, φ(r) = r) spline with an affine
// part, fitted on up to max_centres of the known points (farthest-point subset), so it
// interpolates them, decays to the affine part far away, and has no folds where it is smooth.
#pragma once
#include <Eigen/Core>
#include <vector>

namespace phrenic::registration {

struct CarryOptions {
  int max_centres = 800;                       // spline centres (farthest-point subset of the sources)
  double regularisation = 1e-6;                // relative smoothing (0: exact interpolation)
};

// The displacement at each of `points` given displacement[i] at sources[i].
std::vector<Eigen::Vector3d> carry_displacement(const std::vector<Eigen::Vector3d>& sources,
                                                const std::vector<Eigen::Vector3d>& displacement,
                                                const std::vector<Eigen::Vector3d>& points,
                                                const CarryOptions& options = {});

}  // namespace phrenic::registration
