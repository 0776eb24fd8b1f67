// Elastic matching: optimal-step non-rigid ICP (Amberg, Romdhani & Vetter, CVPR 2007).
//
// Every vertex i of the moving surface gets an affine transform X_i (4×3); one step minimises
//   Σ_i w_i |X_iᵀ v_i − u_i|²  +  α Σ_edges (i,j) |G (X_i − X_j)|²,   G = diag(1, 1, 1, γ)
// (v_i = [x_i; 1], the edges those of the moving triangles) for the current closest points u_i.
// Coordinates are centred on the moving vertices' centroid and divided by their RMS radius, so
// α and γ mean the same whatever the units or the position of the surface; α counts in edges
// (√α is roughly the radius, in edges, over which one correspondence is felt), so the same
// schedule is stiffer in mm on a coarser mesh. Vertices of no triangle are left where they are.
//
// Weights w_i: 1 for a closest point, 0 (dropped) when farther than max_distance_mm, when the
// deformed vertex normal and the target's normal there (its vertex normals interpolated over the
// closest triangle when the target is consistently oriented, else the face normal) differ by
// more than max_normal_angle_deg (compared up to sign when either surface is not oriented), or
// when u_i lies on the target's boundary, so an open or partial target does not drag the rim;
// dropped vertices follow their neighbours' transforms through the stiffness. A rim pair (below)
// weighs schedule_rim_weight.
//
// Rim pairs (rim_distance_mm > 0): a vertex on the moving surface's boundary takes, instead, its
// closest point on the target's boundary when that lies within rim_distance_mm, the two rims run
// within 30° of parallel there (seen along the moving normal; a staircase's risers, running
// across the surface, do not pair), and the vertex lies beside the target's rim, not beyond its
// end (a partial target's rim meeting its cut would drag the moving rim along itself). Closest
// points cannot see a smooth surface slide, stretch or shear along itself; the rim can.
//
// Before the schedule, a global stage (global_steps > 0) gives every vertex the same transform,
// fitted to the surface pairs point-to-plane (n nᵀ; the worst global_trim of them by distance
// left out, as the deformation's bumps are) and to the rim pairs point-to-line (I − t tᵀ, weight
// rim_weight), until no vertex moves more than tolerance. Which transform depends on the share
// of the moving rim paired with the target's rim after the rigid stage:
//  - at least affine_min_rim_share: affine (it recovers the deformation's stretch and shear);
//  - at least rigid_min_rim_share: rigid until it settles, then affine with the linear part
//    pulled toward the rigid one by partial_stretch_prior (relative to the data's weight): a free
//    affine drifts, as stretch toward a missing side is not observed;
//  - less: none.
// A step that would invert the surface or stretch it beyond [1/1.5, 1.5] ends the stage. In the
// schedule, rim pairs within half the mean edge length keep the rims together (schedule_rim_weight);
// farther ones are left out there, since a jagged rim pulled onto a smooth one folds triangles.
// On the registration ground truth (tests/test_register.cpp, 20 mm deformation) the rim pairs
// and the global stage take the vertex error from 3.8 to 1.5 mm; partial_stretch_prior from
// 0.04 to 0.1 keeps the partial target within 2 mm (1.7–1.9), 0.07 is the middle.
//
// A target rebuilt from thick slices (slices.found, registration/slices.hpp) is matched through
// what its staircase holds exactly instead: its terraces lie flat whatever the slope beneath
// (closest points there pull toward the steps), its risers' mid-heights lie on the organ. Below,
// d is the stack's direction, "height" a position along d, "flattened" projected onto the plane
// normal to d, and a terrace's slice the slab of its height ± half the spacing.
//  - Contour pairs: every contour point c takes its closest point on the deformed moving surface,
//    as barycentric weights β of one moving triangle (corners k), and adds
//    w_c |Σ_k β_k X_kᵀ v_k − c|² (in the global stage point-to-plane, along the moving normal);
//    w_c is contour_weight times the contour length c stands for, scaled so that all of them
//    weigh as one closest point per moving vertex. A contour point is dropped when farther than
//    max_distance_mm, when its closest point lies on the moving boundary, or when the moving
//    normal, flattened, faces away from the riser's normal, flattened (moving pieces whose normal
//    lies within about 12° of d are not tested).
//  - Slab pairs: a vertex whose closest point lies on a terrace (normal within the stack's
//    flat_angle_deg of d) is pulled only when it lies outside that terrace's slice, with weight 1
//    along d, back to the slice's face; closest points on risers are dropped.
//  - Rim pairs leave a vertex's height free (point-to-line becomes the one direction normal to the
//    rim and to d; the rim's height is only known to a slice). The rim's crossings of the
//    mid-planes, where it is known, take their closest point on the moving rim (point-to-line in
//    the global stage) and weigh, in all, what the rim pairs do (rim_weight, schedule_rim_weight,
//    times the number of moving rim vertices); in the schedule, like the rim pairs, only those
//    within half the mean edge length (farther, the pull of a few heavy pairs on a jagged rim
//    folded a triangle in bench_register). None without rim pairs (rim_distance_mm = 0).
// On the registration ground truth's staircase (tests/test_register.cpp, 20 mm deformation) the
// vertex error falls from 2.7 to 1.9 mm and the residual to the truth from 1.1 to 0.46 mm.
//
// For each stiffness α of the schedule, steps repeat until no vertex moves more than tolerance
// mm in a step, or max_steps_per_stiffness. The defaults take few steps per level on purpose:
// run to convergence, a stiff level lets the template slide along the target (it fits a stiff
// shape better by sliding than by bending) and later levels do not undo it: on the tests'
// ground truth (schedule 10, 5, 2, 1), 5 steps per level instead of 1 double the mean vertex
// error (0.86 → 1.69 mm).
//
// The normal equations (α (M⊗G)ᵀ(M⊗G) + DᵀW²D) X = DᵀW²U, 4n × 4n, one pattern built once,
// are solved by Eigen's conjugate gradients (Jacobi preconditioner) warm-started from the
// previous step's transforms, or by an LDLT refactorisation at every step (exact, much slower
// beyond a few thousand vertices). Only the distance queries use threads; the result does not
// depend on their number.
#pragma once
#include <limits>
#include <string>
#include <vector>

#include "io/surface.hpp"
#include "registration/distance.hpp"
#include "registration/landmarks.hpp"
#include "registration/slices.hpp"

namespace phrenic::registration {

enum class NonrigidSolver { ConjugateGradient, LDLT };

struct NonrigidOptions {
  std::vector<double> stiffness = {5, 2, 1, 0.5, 0.2};  // α schedule, each > 0 (normally decreasing)
  double gamma = 1;                            // weight of the translation part in G, > 0
  int max_steps_per_stiffness = 3;             // >= 1
  double tolerance = 0.3;                      // max |ΔX v| (mm) that ends a stiffness level or global phase, >= 0
  double max_distance_mm = 30;                 // > 0
  double max_normal_angle_deg = 60;            // (0, 180]
  bool reject_target_boundary = true;
  double rim_distance_mm = 0;                  // >= 0; 0: no rim pairs, and so no global stage
  double rim_weight = 10;                      // of a rim pair in the global stage, > 0
  double schedule_rim_weight = 10;             // of a rim pair in the schedule, >= 0
  int global_steps = 0;                        // most steps of the global stage, >= 0 (0: none)
  double global_trim = 0.3;                    // share of the surface pairs left out there, [0, 0.9]
  double affine_min_rim_share = 0.8;           // [0, 1]
  double rigid_min_rim_share = 0.3;            // [0, affine_min_rim_share]
  double partial_stretch_prior = 0.07;         // >= 0 (0: rigid only)
  double contour_weight = 1;                   // a slice stack's contours, in closest points per moving vertex, > 0
  NonrigidSolver solver = NonrigidSolver::ConjugateGradient;
  double solver_tolerance = 1e-4;              // CG: relative residual |AX − B| / |B|, per column, (0, 1)
  int max_solver_iterations = 2000;            // CG: per column and step; more is a failure
  int threads = 0;                             // for the distance queries; 0 = all cores
  // Landmarks (registration/landmarks.hpp), point-to-point in the global stage and the schedule,
  // each moving point taken at its closest point on the moving surface (a material point from
  // then on). In all they weigh landmark_weight closest points per moving vertex, shared equally.
  std::vector<Landmark> landmarks;
  double landmark_weight = 0.1;                // > 0
  double max_landmark_distance_mm = 10;        // a landmark's moving point lies at most this far from the surface, > 0
};

// When not ok (bad options, a moving surface without edges, no correspondence left, the solver
// failing), message says why and vertices are the moving surface's, unchanged.
struct NonrigidResult {
  bool ok = false;
  std::string message;
  // The matched moving surface, same order; a vertex of no triangle stays where it is.
  std::vector<Eigen::Vector3d> vertices;
  int steps = 0;                               // linear solves of the schedule
  int global_steps = 0;                        // steps of the global stage
  std::string global_model;                    // what ran: "affine", "rigid", "rigid, then damped affine" or "none"
  int rim_vertices = 0;                        // moving vertices on a boundary edge
  int rim_pairs_at_start = 0;                  // of those, paired with the target's rim after the rigid stage
  int solver_iterations = 0;                   // conjugate-gradient iterations, all solves and columns
  // After each stiffness level: the RMS distance (mm) from the deformed vertices to their
  // correspondences (closest points, or rim points for rim pairs), over those kept at that
  // moment (the set the next step would use).
  std::vector<double> rms_history;
  int rejected = 0;                            // correspondences dropped at the last step (slice stack: contour points)
  int contour_points = 0;                      // of a slice stack (0: none)
  int contour_pairs = 0;                       // of those, kept at the last step
  double contour_rms_mm = std::numeric_limits<double>::quiet_NaN();   // their distance to the matched surface
  int rim_crossing_pairs = 0;                  // the slice stack's rim crossings kept at the last step
  // Per landmark: the distance (mm) from its moving point, matched, to its target.
  std::vector<double> landmark_after_mm;
  double seconds = 0;                          // wall time of the whole call
};

// `target_distance` must have been built from `target` (the normals come from target's triangles).
// `slices`: the target's slice stack when detect_slices() found one, else the default (none).
NonrigidResult match_nonrigid(const io::Surface& moving, const io::Surface& target,
                              const SurfaceDistance& target_distance, const NonrigidOptions& options,
                              const SliceStack& slices = SliceStack());

}  // namespace phrenic::registration
