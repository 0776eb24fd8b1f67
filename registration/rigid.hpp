// Initial alignment and rigid (or similarity) ICP of a moving surface onto a target.
//
// Stage 1, initial alignment: the moving surface's area-weighted centroid onto the target's, the
// scale (similarity only) sqrt(target area / moving area), and a rotation:
//  - `initial` given: that transform, as it is ("given");
//  - both anatomical axes given: the rotation taking the moving frame (superior, left, anterior;
//    orthonormalised from superior and left) onto the target's ("anatomical axes");
//  - otherwise principal axes of the area-weighted covariances: the 4 proper sign choices, and the
//    axis permutations where two eigenvalues of a surface are within a ratio of 0.8 (up to 24
//    candidates); each runs 8 ICP iterations on at most 1000 of the samples, and the one whose K
//    smallest residuals have the lowest RMS is kept, K half the most correspondences any
//    candidate found, a rejected sample counting as max_distance_mm ("principal axes (best of N)").
// Stage 2, ICP: the moving surface's vertices (all of those on a triangle of positive area, or a
// deterministic strided subset of max_samples) against the exact distance query, warm-started
// with each point's last closest triangle. A correspondence is rejected when farther than
// max_distance_mm, when the moving vertex normal and the target's normal there differ by more
// than max_normal_angle_deg, or when the closest point is on the target's boundary; then the
// worst trim_fraction of the rest by distance is trimmed. The target's normal at a closest point
// interpolates its area-weighted vertex normals (a noisy target's face normals tilt and would push
// the points sideways), its face normals when it is not consistently oriented; normals are
// compared without sign when either surface is not. Each iteration solves the linearised point-to-plane least squares
// (rotation about the correspondences' centroid + translation, 6×6; with similarity one joint
// 7-parameter linearisation that adds log-scale) by Eigen's LDLT, applies the step as an exact
// rotation (angle-axis) and scale exp(σ), and composes it. Iterations stop when the trimmed RMS
// changes less than tolerance_mm or after max_iterations steps.
//
// Both surfaces should be oriented alike (e.g. both outward) for the normal test to help. The
// result does not depend on the thread count (bit for bit). Options out of range, non-finite
// moving vertices or bad triangle indices throw std::invalid_argument; a degenerate surface (no
// area, collinear or coplanar vertices) or too few correspondences (no overlap) give ok = false
// with a message.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "io/surface.hpp"
#include "registration/distance.hpp"
#include "registration/transform.hpp"

namespace phrenic::registration {

struct RigidOptions {
  bool similarity = false;                     // also estimate a uniform scale
  std::optional<AnatomicalAxes> moving_axes;   // both given: the initial rotation maps one frame to the other
  std::optional<AnatomicalAxes> target_axes;
  int max_iterations = 60;
  double tolerance_mm = 1e-4;                  // stop when the trimmed RMS changes less
  double trim_fraction = 0.1;                  // [0, 0.9]
  double max_distance_mm = 50;                 // correspondences farther are rejected
  double max_normal_angle_deg = 75;
  bool reject_target_boundary = true;
  int threads = 0;                             // for the distance queries; 0 = all cores
  int max_samples = 20000;                     // moving vertices used by ICP (a strided subset beyond), >= 6
  std::optional<Similarity> initial;           // given: stage 1 is skipped, ICP starts from it
};

struct RigidResult {
  bool ok = false;
  std::string message;                         // why not ok (no correspondences, ...)
  Similarity transform;                        // moving → target
  std::string initialisation;                  // "given", "anatomical axes" or "principal axes (best of N)"
  int iterations = 0;                          // ICP steps after stage 1 (a candidate's trial steps not counted)
  double rms_mm = 0;                           // trimmed point-to-point RMS at the end
  std::vector<double> rms_history;             // trimmed RMS before each step, and at the end
  int correspondences = 0;                     // used in the last iteration
  double seconds = 0;
};

// Aligns `moving` onto `target` (whose query object `target_distance` the caller built once).
RigidResult align_rigid(const io::Surface& moving, const io::Surface& target,
                        const SurfaceDistance& target_distance, const RigidOptions& options);

// The target's normal at a closest point: its vertex normals interpolated over the closest
// triangle (smooth: on a noisy target the face normals tilt, and a point-to-plane step along a
// tilted face normal pushes sideways), or the face normal when the target is not consistently
// oriented (`smooth` false: its vertex normals would partly cancel) or the interpolation vanishes.
class TargetNormals {
 public:
  TargetNormals(const io::Surface& surface, bool smooth);   // keeps a reference to `surface`
  // Unit, or zero where undefined (a zero-area triangle). closest.triangle must be one of the
  // surface's triangles.
  Eigen::Vector3d at(const Closest& closest) const;

 private:
  const io::Surface& surface_;
  bool smooth_;
  std::vector<Eigen::Vector3d> face_, vertex_;
};

}  // namespace phrenic::registration
