// Exact point-to-surface distance: the closest point on a triangle, and a query object over a
// whole surface (a bounding-volume hierarchy built once, queried many times, from many threads).
//
// Everything is double precision and exact up to rounding: the closest point is computed in
// every Voronoi region of the triangle (three vertices, three edges, the face), and a degenerate
// (zero-area) or needle triangle is handled as its edges. The hierarchy only prunes; it never
// approximates, so a query returns the same distance as a brute-force loop over all triangles.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::registration {

// Which part of triangle (a, b, c) a closest point lies on.
enum class Feature : std::uint8_t { VertexA, VertexB, VertexC, EdgeAB, EdgeBC, EdgeCA, Face };

struct TrianglePoint {
  Eigen::Vector3d point;
  Feature feature = Feature::Face;
};

// The point of triangle (a, b, c) closest to p, and the feature it lies on.
TrianglePoint closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                        const Eigen::Vector3d& b, const Eigen::Vector3d& c);

// The answer to one query.
struct Closest {
  Eigen::Vector3d point = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  double distance = std::numeric_limits<double>::infinity();   // unsigned, mm
  // Positive on the side the triangles' normals point to (outside of an outward closed
  // surface); NaN when the surface has no consistent orientation (see signed_available()).
  double signed_distance = std::numeric_limits<double>::quiet_NaN();
  int triangle = -1;                  // index into the surface's triangles
  Feature feature = Feature::Face;
  bool on_boundary = false;           // the closest feature is a boundary edge or vertex
};

class SurfaceDistance {
 public:
  // Copies the geometry of `surface` (its triangles; lines are ignored) and builds the hierarchy.
  // Requires at least one triangle and finite vertices (checked at the edge: std::invalid_argument).
  explicit SurfaceDistance(const io::Surface& surface);

  // The closest point of the surface to p. Thread-safe: the object is not modified.
  Closest closest(const Eigen::Vector3d& p) const;
  // The same answer, usually faster when `hint_triangle` (e.g. last iteration's closest triangle
  // for this point) is near the answer: the hint only tightens the search bound.
  Closest closest(const Eigen::Vector3d& p, int hint_triangle) const;

  // closest() for every point; `threads` 0 = hardware concurrency. The result does not depend
  // on the number of threads (each point is answered independently). `hints` empty or one per point.
  std::vector<Closest> closest_all(const std::vector<Eigen::Vector3d>& points, int threads = 0,
                                   const std::vector<int>& hints = {}) const;

  // True when the sign is defined: every edge has at most two triangles and the triangles
  // sharing an edge are oriented consistently (a closed surface, or an oriented open patch).
  bool signed_available() const { return signed_available_; }
  int triangle_count() const { return int(triangles_.size()); }

 private:
  // A node stores both children's boxes, so one fetch (one 64-byte cache line) decides which
  // child to visit first. The boxes are floats rounded outwards: they still contain their
  // triangles, so pruning stays exact. child[i] indexes nodes_ when count[i] == 0, else it is
  // the first of count[i] leaf triangles (an empty side, in a one-triangle surface, has a box
  // at infinity).
  struct Node {
    float lo[2][3], hi[2][3];
    int child[2];
    int count[2];
  };
  struct Triangle {
    Eigen::Vector3d a, b, c;
    // Lower bound of the distance, before the exact test: with h = normal · p − offset (the
    // height above the plane) and r the distance of p's projection from the centroid,
    // distance² ≥ h² + max(0, r − radius)². A thin triangle has a zero normal: its bound is
    // the distance to its bounding sphere.
    Eigen::Vector3d normal;           // unit
    Eigen::Vector3d centroid;
    double offset;                    // normal · centroid
    double radius;                    // of the centroid's circle through the farthest corner
    int index;                        // in the surface
    bool thin;                        // needle or zero area: the robust (slower) closest point
  };
  int build(const std::vector<Eigen::Vector3d>& vertices, std::vector<int>& order,
            const std::vector<Eigen::Vector3d>& centroids, int begin, int end);
  Triangle make_triangle(const std::vector<Eigen::Vector3d>& vertices, int t) const;
  void compute_pseudo_normals(const io::Surface& surface);
  void test_triangle(int slot, const Eigen::Vector3d& p, Closest& best, double& best_d2) const;
  void search(const Eigen::Vector3d& p, Closest& best, double& best_d2) const;
  void finish(const Eigen::Vector3d& p, Closest& best) const;

  std::vector<Triangle> triangles_;   // in leaf order
  std::vector<Node> nodes_;
  std::vector<int> leaf_slot_;        // original triangle index → position in triangles_
  static constexpr int kLeafSize = 8;
  // Pseudo-normals (angle-weighted at vertices, summed at edges) for the sign; boundary flags.
  std::vector<Eigen::Vector3d> face_normal_;                 // per original triangle
  std::vector<std::array<Eigen::Vector3d, 3>> edge_normal_;  // per triangle: AB, BC, CA
  std::vector<std::array<bool, 3>> edge_on_boundary_;
  std::vector<Eigen::Vector3d> vertex_normal_;
  std::vector<bool> vertex_on_boundary_;
  std::vector<std::array<int, 3>> corners_;                  // the surface's triangles
  bool signed_available_ = false;
};

}  // namespace phrenic::registration
