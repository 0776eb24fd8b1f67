// Elastic matching: optimal-step non-rigid ICP (Amberg, Romdhani & Vetter, CVPR 2007).
//
// Every vertex i of the moving surface gets an affine transform X_i (4×3); one step minimises
//   Σ_i w_i |X_iᵀ v_i − u_i|²  +  α Σ_edges (i,j) |G (X_i − X_j)|²,   G = diag(1, 1, 1, γ)
// (v_i = [x_i; 1]) for the current closest points u_i. Coordinates are centred on the moving
// vertices' centroid and divided by their RMS radius, so α and γ mean the same whatever the units
// or the position of the surface. Weights w_i ∈ {0, 1}: a correspondence is dropped when farther
// than max_distance_mm, when the deformed vertex normal and the normal of the closest target
// triangle differ by more than max_normal_angle_deg (compared up to sign when the target has no
// consistent orientation), or when u_i lies on the target's boundary, so an open or partial
// target does not drag the rim; dropped vertices follow their neighbours through the stiffness.
// For each stiffness α of the schedule (decreasing), steps repeat until no vertex moves more than
// tolerance mm in a step, or max_steps_per_stiffness. The sparse normal equations
// (α (M⊗G)ᵀ(M⊗G) + DᵀW²D) X = DᵀW²U are solved by conjugate gradients (Eigen, Jacobi
// preconditioner), warm-started from the previous step's transforms; LDLT refactorisation at
// every step is the alternative. The result does not depend on the number of threads.
#pragma once
#include <string>
#include <vector>

#include "io/surface.hpp"
#include "registration/distance.hpp"

namespace phrenic::registration {

enum class NonrigidSolver { ConjugateGradient, LDLT };

struct NonrigidOptions {
  std::vector<double> stiffness = {100, 50, 20, 10, 5, 2, 1};  // α schedule, > 0
  double gamma = 1;                            // weight of the translation part in G
  int max_steps_per_stiffness = 20;
  double tolerance = 1e-3;                     // max |ΔX v| (mm) that ends a stiffness level
  double max_distance_mm = 30;
  double max_normal_angle_deg = 60;
  bool reject_target_boundary = true;
  NonrigidSolver solver = NonrigidSolver::ConjugateGradient;
  double solver_tolerance = 1e-6;              // CG: relative residual |AX − B| / |B|, per column, (0, 1)
  int max_solver_iterations = 2000;            // CG: per column and step; more is a failure
  int threads = 0;                             // for the distance queries; 0 = all cores
};

// When not ok (bad options, a moving surface without edges, no correspondence left, the solver
// failing), message says why and vertices are the moving surface's, unchanged.
struct NonrigidResult {
  bool ok = false;
  std::string message;
  // The matched moving surface, same order; a vertex of no triangle stays where it is.
  std::vector<Eigen::Vector3d> vertices;
  int steps = 0;                               // linear solves
  int solver_iterations = 0;                   // conjugate-gradient iterations, all solves and columns
  // After each stiffness level: the RMS distance (mm) from the deformed vertices to their closest
  // target points, over the vertices whose correspondence passes the three rejection tests at
  // that moment (the set the next step would use).
  std::vector<double> rms_history;
  int rejected = 0;                            // correspondences dropped at the last step
  double seconds = 0;                          // wall time of the whole call
};

NonrigidResult match_nonrigid(const io::Surface& moving, const io::Surface& target,
                              const SurfaceDistance& target_distance, const NonrigidOptions& options);

}  // namespace phrenic::registration
