#include "registration/nonrigid.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <cassert>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <utility>

#include "mesh/topology.hpp"
#include "registration/rigid.hpp"

namespace phrenic::registration {
namespace {

using Eigen::Vector3d;
using Eigen::Vector4d;
using Sparse = Eigen::SparseMatrix<double>;
using Transforms = Eigen::Matrix<double, Eigen::Dynamic, 3>;  // 4m × 3: X_i in rows 4i..4i+3

// Why the options cannot be used, or "" when they can.
std::string check_options(const NonrigidOptions& o) {
  std::ostringstream why;
  if (o.stiffness.empty()) return "the stiffness schedule is empty";
  for (std::size_t k = 0; k < o.stiffness.size(); ++k)
    if (!(o.stiffness[k] > 0) || !std::isfinite(o.stiffness[k])) {
      why << "stiffness[" << k << "] = " << o.stiffness[k] << ", expected a finite value > 0";
      return why.str();
    }
  const auto bad = [&](const char* name, double value, const char* expected) {
    why << name << " = " << value << ", expected " << expected;
    return why.str();
  };
  if (!(o.gamma > 0) || !std::isfinite(o.gamma)) return bad("gamma", o.gamma, "a finite value > 0");
  if (o.max_steps_per_stiffness < 1)
    return bad("max_steps_per_stiffness", o.max_steps_per_stiffness, ">= 1");
  if (!(o.tolerance >= 0) || !std::isfinite(o.tolerance))
    return bad("tolerance", o.tolerance, "a finite value >= 0 mm");
  if (!(o.max_distance_mm > 0)) return bad("max_distance_mm", o.max_distance_mm, "> 0 mm");
  if (!(o.max_normal_angle_deg > 0 && o.max_normal_angle_deg <= 180))
    return bad("max_normal_angle_deg", o.max_normal_angle_deg, "in (0, 180]");
  if (!(o.solver_tolerance > 0 && o.solver_tolerance < 1))
    return bad("solver_tolerance", o.solver_tolerance, "in (0, 1)");
  if (o.max_solver_iterations < 1) return bad("max_solver_iterations", o.max_solver_iterations, ">= 1");
  if (o.threads < 0) return bad("threads", o.threads, ">= 0 (0: all cores)");
  if (!(o.rim_distance_mm >= 0) || !std::isfinite(o.rim_distance_mm))
    return bad("rim_distance_mm", o.rim_distance_mm, "a finite value >= 0 mm (0: no rim pairs)");
  if (!(o.rim_weight > 0) || !std::isfinite(o.rim_weight)) return bad("rim_weight", o.rim_weight, "a finite value > 0");
  if (!(o.schedule_rim_weight >= 0) || !std::isfinite(o.schedule_rim_weight))
    return bad("schedule_rim_weight", o.schedule_rim_weight, "a finite value >= 0");
  if (!(o.partial_stretch_prior >= 0) || !std::isfinite(o.partial_stretch_prior))
    return bad("partial_stretch_prior", o.partial_stretch_prior, "a finite value >= 0");
  if (o.global_steps < 0) return bad("global_steps", o.global_steps, ">= 0");
  if (!(o.global_trim >= 0 && o.global_trim <= 0.9)) return bad("global_trim", o.global_trim, "in [0, 0.9]");
  if (!(o.affine_min_rim_share >= 0 && o.affine_min_rim_share <= 1))
    return bad("affine_min_rim_share", o.affine_min_rim_share, "in [0, 1]");
  if (!(o.contour_weight > 0) || !std::isfinite(o.contour_weight))
    return bad("contour_weight", o.contour_weight, "a finite value > 0");
  if (!(o.rigid_min_rim_share >= 0 && o.rigid_min_rim_share <= o.affine_min_rim_share))
    return bad("rigid_min_rim_share", o.rigid_min_rim_share, "in [0, affine_min_rim_share]");
  if (!(o.landmark_weight > 0) || !std::isfinite(o.landmark_weight))
    return bad("landmark_weight", o.landmark_weight, "a finite value > 0");
  if (!(o.max_landmark_distance_mm > 0)) return bad("max_landmark_distance_mm", o.max_landmark_distance_mm, "> 0 mm");
  for (std::size_t k = 0; k < o.landmarks.size(); ++k)
    if (!o.landmarks[k].moving.allFinite() || !o.landmarks[k].target.allFinite()) {
      why << "landmark " << k + 1 << " is not finite";
      return why.str();
    }
  return "";
}

// The moving surface reduced to the vertices its triangles use, in coordinates centred on their
// centroid and divided by their RMS radius, so the affine and the translation parts of every X_i
// weigh alike and the stiffness does not depend on the units or on where the surface lies.
struct Moving {
  std::vector<int> original;                 // compact index → index in the surface
  std::vector<Vector4d> v;                   // [(x − centre) / scale, 1]
  std::vector<std::array<int, 3>> triangles; // compact indices
  std::vector<std::array<int, 2>> edges;     // unique, first < second
  std::vector<int> rim;                      // compact indices of the vertices on a boundary edge
  std::vector<std::array<int, 2>> rim_edges; // the boundary edges
  std::vector<std::array<int, 2>> rim_neighbours;  // per rim vertex: the two ends of its rim edges (-1: none)
  bool oriented = false;                     // consistently oriented (normals comparable with sign)
  Vector3d centre = Vector3d::Zero();
  double scale = 1;
};

// Fills `m` from `surface`; returns why it cannot be matched, or "".
std::string reduce(const io::Surface& surface, Moving& m) {
  const int n = int(surface.vertices.size());
  std::vector<int> compact(n, -1);
  for (std::size_t t = 0; t < surface.triangles.size(); ++t)
    for (int c : surface.triangles[t]) {
      if (c < 0 || c >= n) {
        std::ostringstream why;
        why << "moving triangle " << t << " refers to vertex " << c << " of " << n;
        return why.str();
      }
      if (compact[c] < 0) {
        if (!surface.vertices[c].allFinite()) return "moving vertex " + std::to_string(c) + " is not finite";
        compact[c] = int(m.original.size());
        m.original.push_back(c);
      }
    }
  for (const auto& t : surface.triangles) m.triangles.push_back({compact[t[0]], compact[t[1]], compact[t[2]]});
  for (const auto& [edge, count] : mesh::edge_counts(m.triangles))
    if (edge.first != edge.second) m.edges.push_back({edge.first, edge.second});
  // A rim vertex has two boundary edges; one where rim loops touch has more, and no rim
  // direction: it is left out of the rim.
  std::vector<std::array<int, 2>> ends(m.original.size(), {-1, -1});
  std::vector<int> rim_degree(m.original.size(), 0);
  const auto add_end = [&](int at, int other) {
    if (rim_degree[at] < 2) ends[at][rim_degree[at]] = other;
    ++rim_degree[at];
  };
  for (const auto& [a, b, triangle] : mesh::boundary_edges(m.triangles)) {
    m.rim_edges.push_back({a, b});
    add_end(a, b);
    add_end(b, a);
  }
  for (std::size_t i = 0; i < ends.size(); ++i)
    if (rim_degree[i] == 1 || rim_degree[i] == 2) {
      m.rim.push_back(int(i));
      m.rim_neighbours.push_back(ends[i]);
    }
  if (m.edges.empty()) return "the moving surface has no edges";
  m.oriented = mesh::consistently_oriented(surface.triangles);
  for (int i : m.original) m.centre += surface.vertices[i];
  m.centre /= double(m.original.size());
  double r2 = 0;
  for (int i : m.original) r2 += (surface.vertices[i] - m.centre).squaredNorm();
  m.scale = std::sqrt(r2 / double(m.original.size()));
  if (!(m.scale > 0)) return "the moving surface has no extent";
  for (int i : m.original) {
    Vector4d v;
    v << (surface.vertices[i] - m.centre) / m.scale, 1;
    m.v.push_back(v);
  }
  return "";
}

// A contour point of a slice-stack target paired with its closest point on the deformed moving
// surface: that point's barycentric weights in one moving triangle.
struct ContourPair {
  std::array<int, 3> corner;   // compact vertex ids
  Vector3d bary;
  Vector3d u;                  // the contour point, normalised coordinates
  Vector3d normal;             // the deformed moving triangle's unit normal
  Vector3d tangent = Vector3d::Zero();   // a rim crossing's: the moving rim's unit tangent
  double w = 0;
  double distance = 0;         // mm
};

// The barycentric weights of x (a point of triangle a, b, c) in that triangle.
Vector3d barycentric(const Vector3d& a, const Vector3d& b, const Vector3d& c, const Vector3d& x) {
  const Vector3d e1 = b - a, e2 = c - a, d = x - a;
  const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2), x1 = d.dot(e1), x2 = d.dot(e2);
  const double det = d11 * d22 - d12 * d12;
  const double beta = (d22 * x1 - d12 * x2) / det, gamma = (d11 * x2 - d12 * x1) / det;
  return Vector3d(1 - beta - gamma, beta, gamma);
}

// The normal equations A X = B of one step, A = α (M ⊗ G)ᵀ(M ⊗ G) + Dᵀ W² D, B = Dᵀ W² U.
// The pattern (a full 4 × 4 block per vertex, a diagonal one per edge, or a full one when
// `coupled`: a contour pair ties the three corners of its triangle) is built once; a step only
// rewrites the values.
class NormalEquations {
 public:
  NormalEquations(const Moving& m, double gamma, bool coupled) : v_(m.v), edges_(m.edges) {
    const int n = int(m.v.size());
    const double g2[4] = {1, 1, 1, gamma * gamma};
    std::vector<Eigen::Triplet<double>> pattern;
    pattern.reserve(16 * std::size_t(n) + (coupled ? 32 : 8) * m.edges.size());
    for (int i = 0; i < n; ++i)
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) pattern.emplace_back(4 * i + r, 4 * i + c, 1.0);
    for (const auto& e : m.edges)
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
          if (coupled || r == c) {
            pattern.emplace_back(4 * e[0] + r, 4 * e[1] + c, 1.0);
            pattern.emplace_back(4 * e[1] + r, 4 * e[0] + c, 1.0);
          }
    A_.resize(4 * n, 4 * n);
    A_.setFromTriplets(pattern.begin(), pattern.end());
    A_.makeCompressed();
    const auto slot = [&](int r, int c) { return int(&A_.coeffRef(r, c) - A_.valuePtr()); };
    // (M ⊗ G)ᵀ(M ⊗ G) = (Mᵀ M) ⊗ G²: the edge graph's Laplacian, each entry times G².
    stiffness_.assign(A_.nonZeros(), 0.0);
    diagonal_slot_.resize(16 * std::size_t(n));
    for (int i = 0; i < n; ++i)
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) diagonal_slot_[16 * i + 4 * r + c] = slot(4 * i + r, 4 * i + c);
    for (const auto& e : m.edges)
      for (int k = 0; k < 4; ++k) {
        stiffness_[slot(4 * e[0] + k, 4 * e[1] + k)] -= g2[k];
        stiffness_[slot(4 * e[1] + k, 4 * e[0] + k)] -= g2[k];
        stiffness_[diagonal_slot_[16 * e[0] + 5 * k]] += g2[k];
        stiffness_[diagonal_slot_[16 * e[1] + 5 * k]] += g2[k];
      }
    if (coupled) {
      edge_slot_.resize(32 * m.edges.size());
      for (std::size_t e = 0; e < m.edges.size(); ++e)
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) {
            edge_slot_[32 * e + 4 * r + c] = slot(4 * m.edges[e][0] + r, 4 * m.edges[e][1] + c);
            edge_slot_[32 * e + 16 + 4 * r + c] = slot(4 * m.edges[e][1] + r, 4 * m.edges[e][0] + c);
          }
    }
  }

  // A for stiffness α and weights w; B for the closest points u (normalised coordinates); and
  // the contour pairs' terms |Σ_k β_k X_kᵀ v_k − u|² (the equations must be coupled for them).
  void set(double alpha, const std::vector<double>& w, const std::vector<Vector3d>& u,
           const std::vector<ContourPair>& contours) {
    double* values = A_.valuePtr();
    for (std::size_t k = 0; k < stiffness_.size(); ++k) values[k] = alpha * stiffness_[k];
    B_.setZero(A_.rows(), 3);
    for (std::size_t i = 0; i < v_.size(); ++i) {
      if (w[i] == 0) continue;
      const Eigen::Matrix4d vv = w[i] * v_[i] * v_[i].transpose();
      for (int k = 0; k < 16; ++k) values[diagonal_slot_[16 * i + k]] += vv(k / 4, k % 4);
      B_.middleRows<4>(4 * i) = w[i] * v_[i] * u[i].transpose();
    }
    for (const ContourPair& c : contours)
      for (int k = 0; k < 3; ++k) {
        const int a = c.corner[k];
        B_.middleRows<4>(4 * a) += c.w * c.bary[k] * v_[a] * c.u.transpose();
        for (int l = 0; l < 3; ++l) {
          const int b = c.corner[l];
          const Eigen::Matrix4d vv = c.w * c.bary[k] * c.bary[l] * v_[a] * v_[b].transpose();
          const int* slots = a == b ? &diagonal_slot_[16 * a] : block_slots(a, b);
          for (int q = 0; q < 16; ++q) values[slots[q]] += vv(q / 4, q % 4);
        }
      }
  }

  const Sparse& A() const { return A_; }
  const Transforms& B() const { return B_; }

 private:
  // The 16 slots of block (a, b) for an edge a–b (row-major).
  const int* block_slots(int a, int b) const {
    const std::array<int, 2> key = {std::min(a, b), std::max(a, b)};
    const auto e = std::size_t(std::lower_bound(edges_.begin(), edges_.end(), key) - edges_.begin());
    assert(e < edges_.size() && edges_[e] == key && !edge_slot_.empty());
    return &edge_slot_[32 * e + (a < b ? 0 : 16)];
  }

  const std::vector<Vector4d>& v_;
  const std::vector<std::array<int, 2>>& edges_;   // sorted, unique
  Sparse A_;
  Transforms B_;
  std::vector<double> stiffness_;        // (Mᵀ M) ⊗ G², per stored entry of A
  std::vector<int> diagonal_slot_;       // 16 per vertex: where its 4 × 4 block lies in A's values
  std::vector<int> edge_slot_;           // coupled: 32 per edge, its blocks (low, high) and (high, low)
};

// Solves the normal equations; warm-started conjugate gradients or an LDLT refactorisation.
class Solver {
 public:
  explicit Solver(const NonrigidOptions& o) : kind_(o.solver) {
    cg_.setTolerance(o.solver_tolerance);
    cg_.setMaxIterations(o.max_solver_iterations);
  }

  // X ← the solution (X on entry is the guess); "" or why it failed.
  std::string solve(const Sparse& A, const Transforms& B, Transforms& X, int& iterations) {
    std::ostringstream why;
    if (kind_ == NonrigidSolver::LDLT) {
      // A piece of the surface with every correspondence dropped has a singular block (only the
      // stiffness): a tiny pull toward the previous transforms (ε I, ε X) keeps it where it was,
      // as the warm-started conjugate gradients do, instead of collapsing it.
      Sparse regularised = A;
      const double epsilon = 1e-10 * A.diagonal().cwiseAbs().maxCoeff();
      for (int k = 0; k < regularised.rows(); ++k) regularised.coeffRef(k, k) += epsilon;
      if (!analysed_) ldlt_.analyzePattern(regularised);
      analysed_ = true;
      ldlt_.factorize(regularised);
      const Transforms rhs = B + epsilon * X;
      if (ldlt_.info() == Eigen::Success) X = ldlt_.solve(rhs);
      if (ldlt_.info() != Eigen::Success || !X.allFinite()) return "the LDLT factorisation failed";
      return "";
    }
    cg_.compute(A);
    for (int k = 0; k < 3; ++k) {
      Eigen::VectorXd x = cg_.solveWithGuess(B.col(k), X.col(k));
      iterations += int(cg_.iterations());
      if (cg_.info() != Eigen::Success || !x.allFinite()) {
        why << "conjugate gradients did not converge (" << cg_.iterations() << " iterations, relative residual "
            << cg_.error() << " > " << cg_.tolerance() << ")";
        return why.str();
      }
      X.col(k) = x;
    }
    return "";
  }

 private:
  NonrigidSolver kind_;
  Eigen::ConjugateGradient<Sparse, Eigen::Lower | Eigen::Upper, Eigen::DiagonalPreconditioner<double>> cg_;
  Eigen::SimplicialLDLT<Sparse> ldlt_;
  bool analysed_ = false;
};

// The deformed positions (mm) X_iᵀ v_i of the used vertices.
std::vector<Vector3d> deformed(const Moving& m, const Transforms& X) {
  std::vector<Vector3d> p(m.v.size());
  for (std::size_t i = 0; i < p.size(); ++i)
    p[i] = m.centre + m.scale * (X.middleRows<4>(4 * i).transpose() * m.v[i]);
  return p;
}

// The closest points of the deformed vertices, which are kept, and what the global stage weighs
// them with: the target's normal (a point-to-plane term) or, for a rim pair, the rim's tangent
// (a point-to-line term).
struct Correspondences {
  std::vector<Vector3d> u;              // closest points, normalised coordinates
  std::vector<double> w;                // weight; 0: rejected
  std::vector<Vector3d> normal;         // the target's unit normal at u (surface pairs)
  std::vector<Vector3d> tangent;        // the target rim's unit tangent at u (rim pairs), else zero
  std::vector<double> distance;         // mm, to u
  std::vector<int> triangle;            // closest target triangle (the next query's hints)
  std::vector<Vector3d> moving_normal;  // the deformed moving surface's vertex normals
  bool signed_normals = false;          // both surfaces oriented: normals compared with sign
  // A slice-stack target: its direction. Its rim's height along it is only known to a slice,
  // so rim pairs leave that part of the position free.
  Vector3d across = Vector3d::Zero();
  int kept = 0, far = 0, turned = 0, on_boundary = 0, rims = 0;
  double rms_mm = std::numeric_limits<double>::quiet_NaN();  // over the kept ones
};

// The target's boundary: its edges of one triangle, each with that triangle and its two end
// vertices, and for every vertex the boundary edges that meet there.
struct TargetRim {
  std::vector<std::array<Vector3d, 2>> segments;
  std::vector<std::array<int, 2>> ends;             // target vertex ids
  std::vector<int> triangle;
  std::map<int, std::vector<int>> segments_at;      // target vertex id → segments
};

TargetRim target_rim(const io::Surface& target) {
  TargetRim rim;
  for (const auto& [a, b, triangle] : mesh::boundary_edges(target.triangles)) {
    const int segment = int(rim.segments.size());
    rim.segments.push_back({target.vertices[a], target.vertices[b]});
    rim.ends.push_back({a, b});
    rim.triangle.push_back(triangle);
    rim.segments_at[a].push_back(segment);
    rim.segments_at[b].push_back(segment);
  }
  return rim;
}

// The closest point to p on the rim, by testing every segment: the point, the segment's unit
// tangent and triangle, and the target vertex when the point is a segment's end (-1 inside one).
struct RimPoint {
  Vector3d point = Vector3d::Zero(), tangent = Vector3d::Zero();
  int triangle = -1;
  int end = -1;
  double distance = std::numeric_limits<double>::infinity();
};

RimPoint closest_on_rim(const TargetRim& rim, const Vector3d& p) {
  RimPoint best;
  double best2 = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < rim.segments.size(); ++k) {
    const Vector3d& a = rim.segments[k][0];
    const Vector3d ab = rim.segments[k][1] - a;
    const double length2 = ab.squaredNorm();
    if (!(length2 > 0)) continue;
    const double t = (p - a).dot(ab) / length2;
    const int end = t <= 0 ? rim.ends[k][0] : t >= 1 ? rim.ends[k][1] : -1;
    const Vector3d x = t <= 0 ? a : t >= 1 ? Vector3d(rim.segments[k][1]) : Vector3d(a + t * ab);   // an end exactly
    const double d2 = (p - x).squaredNorm();
    if (d2 < best2) {
      best2 = d2;
      best.point = x;
      best.tangent = ab / std::sqrt(length2);
      best.triangle = rim.triangle[k];
      best.end = end;
    }
  }
  best.distance = std::sqrt(best2);
  return best;
}

// Whether p lies beside the rim at r (its offset within 60° of perpendicular to the rim), not
// beyond where the rim turns or ends: at a segment's end, beside every segment meeting there.
bool beside_rim(const TargetRim& rim, const RimPoint& r, const Vector3d& p) {
  const Vector3d offset = r.point - p;
  const auto beside = [&](const Vector3d& tangent) { return std::abs(offset.dot(tangent)) <= 0.5 * offset.norm(); };
  if (r.end < 0) return beside(r.tangent);
  const std::vector<int>& meeting = rim.segments_at.at(r.end);
  if (meeting.size() < 2) return false;   // the open end of a rim that is not a loop
  for (int k : meeting) {
    const Vector3d ab = rim.segments[k][1] - rim.segments[k][0];
    if (ab.squaredNorm() > 0 && !beside(ab.normalized())) return false;
  }
  return true;
}

// A rim point as the distance query's answer (for the target's normal there).
Closest rim_closest(const RimPoint& r) {
  Closest c;
  c.point = r.point;
  c.distance = r.distance;
  c.triangle = r.triangle;
  return c;
}

// Which moving rim vertices pair with the target's rim: those within distance_mm, weighing weight.
struct RimPairing {
  double distance_mm = 0, weight = 0;
};

constexpr double kRimAlignment = 0.866;   // cos 30°: rim pairs need rims within 30° of parallel

// Whether the target's normal at a pair and the moving vertex normal differ by more than
// max_normal_angle_deg (up to sign when either surface is not oriented).
bool turned(const Correspondences& c, const Vector3d& target_normal, std::size_t i, double min_cos) {
  const Vector3d& normal = c.moving_normal[i];
  const double norms = target_normal.norm() * normal.norm();
  if (!(norms > 0)) return false;
  const double cos = target_normal.dot(normal) / norms;
  return (c.signed_normals ? cos : std::abs(cos)) < min_cos;
}

// Every vertex against the target (the one distance query of a step): its closest point, kept
// unless too far, turned away or on the target's boundary. `deformed` is the moving surface
// reduced (m.triangles) at its current positions. Rim pairs are added by with_rim_pairs.
Correspondences closest_pairs(const Moving& m, const io::Surface& deformed, const SurfaceDistance& target_distance,
                              const TargetNormals& target_normals, const NonrigidOptions& o, const std::vector<int>& hints) {
  const std::vector<Vector3d>& p = deformed.vertices;
  const std::vector<Closest> closest = target_distance.closest_all(p, o.threads, hints);
  const double min_cos = std::cos(o.max_normal_angle_deg * M_PI / 180);
  Correspondences c;
  const std::size_t n = p.size();
  c.moving_normal = mesh::vertex_normals(deformed.vertices, deformed.triangles);
  c.signed_normals = target_distance.signed_available() && m.oriented;
  c.u.resize(n);
  c.w.assign(n, 0.0);
  c.normal.assign(n, Vector3d::Zero());
  c.tangent.assign(n, Vector3d::Zero());
  c.distance.resize(n);
  c.triangle.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Closest& q = closest[i];
    c.triangle[i] = q.triangle;
    c.distance[i] = q.distance;
    c.u[i] = (q.point - m.centre) / m.scale;
    if (!(q.distance <= o.max_distance_mm)) {
      ++c.far;
      continue;
    }
    c.normal[i] = target_normals.at(q);
    if (turned(c, c.normal[i], i, min_cos)) {
      ++c.turned;
      continue;
    }
    if (o.reject_target_boundary && q.on_boundary) {
      ++c.on_boundary;
      continue;
    }
    c.w[i] = 1;
  }
  return c;
}

// The closest pairs `c` (at the positions `p`) with each moving boundary vertex within
// pairing.distance_mm of the target's boundary, and passing the tests in nonrigid.hpp, taking
// its closest point there instead, with weight pairing.weight; then the kept count and RMS.
Correspondences with_rim_pairs(Correspondences c, const Moving& m, const std::vector<Vector3d>& p, const TargetRim& rim,
                               const TargetNormals& target_normals, const NonrigidOptions& o, const RimPairing& pairing) {
  const double min_cos = std::cos(o.max_normal_angle_deg * M_PI / 180);
  if (pairing.distance_mm > 0 && pairing.weight > 0 && !rim.segments.empty())
    for (std::size_t k = 0; k < m.rim.size(); ++k) {
      const int i = m.rim[k];
      const RimPoint r = closest_on_rim(rim, p[i]);
      // across a slice stack, the distance the pair would pull (its height along the stack left free)
      const Vector3d offset = r.point - p[i];
      if (!((offset - c.across * c.across.dot(offset)).norm() <= pairing.distance_mm)) continue;
      // the two rims run alike there, seen along the moving normal (a cut across the moving
      // surface does not; a staircase's rim steps up and down)
      const auto [a, b] = m.rim_neighbours[k];
      const Vector3d& normal = c.moving_normal[i];
      const Eigen::Matrix3d flat = Eigen::Matrix3d::Identity() - normal * normal.transpose();
      const Vector3d along = flat * (p[b >= 0 ? b : i] - p[a]), target_along = flat * r.tangent;
      if (!(along.norm() > 0) || !(target_along.norm() >= 0.5) ||   // a rim running across the surface, as a staircase's risers do
          !(std::abs(along.dot(target_along)) >= kRimAlignment * along.norm() * target_along.norm()))
        continue;
      // and the vertex lies beside the target's rim, not beyond where it turns (where a partial
      // target's rim meets its cut, the pair would drag the moving rim along itself)
      if (!beside_rim(rim, r, p[i])) continue;
      const Vector3d rim_normal = target_normals.at(rim_closest(r));
      if (turned(c, rim_normal, i, min_cos)) continue;
      const Vector3d at = r.point + c.across * c.across.dot(p[i] - r.point);
      c.u[i] = (at - m.centre) / m.scale;
      c.w[i] = pairing.weight;
      c.normal[i] = rim_normal;
      c.tangent[i] = r.tangent;
      c.distance[i] = (at - p[i]).norm();
      c.triangle[i] = r.triangle;
      ++c.rims;
    }
  double sum_d2 = 0;
  for (std::size_t i = 0; i < c.w.size(); ++i)
    if (c.w[i] > 0) {
      ++c.kept;
      sum_d2 += c.distance[i] * c.distance[i];
    }
  if (c.kept > 0) c.rms_mm = std::sqrt(sum_d2 / c.kept);
  return c;
}

// The contour points of a slice stack against the deformed moving surface `shape` (m.triangles):
// each takes its closest point there, kept unless farther than max_distance_mm, on the moving
// surface's boundary (a contour beyond the moving rim would drag it) or facing away from the
// riser it lies on (compared across the stack: a riser's normal is the organ's, flattened).
// Weights: weight_per_mm times the contour length each point stands for.
std::vector<ContourPair> contour_pairs(const Moving& m, const io::Surface& shape, const SliceStack& stack,
                                       const NonrigidOptions& o, double weight_per_mm, bool signed_normals) {
  std::vector<Vector3d> points;
  points.reserve(stack.contour.size());
  for (const ContourPoint& c : stack.contour) points.push_back(c.point);
  const SurfaceDistance moving_distance(shape);
  const std::vector<Closest> closest = moving_distance.closest_all(points, o.threads);
  const double min_cos = std::cos(o.max_normal_angle_deg * M_PI / 180);
  const Vector3d& d = stack.direction;
  const Eigen::Matrix3d flat = Eigen::Matrix3d::Identity() - d * d.transpose();
  std::vector<ContourPair> pairs;
  for (std::size_t j = 0; j < closest.size(); ++j) {
    const Closest& q = closest[j];
    if (!(q.distance <= o.max_distance_mm) || q.on_boundary) continue;
    ContourPair pair;
    pair.corner = m.triangles[q.triangle];
    const Vector3d &a = shape.vertices[pair.corner[0]], &b = shape.vertices[pair.corner[1]], &c = shape.vertices[pair.corner[2]];
    const Vector3d n = (b - a).cross(c - a);
    if (!(n.squaredNorm() > 0)) continue;
    pair.normal = n.normalized();
    // facing: the moving normal and the riser's, both flattened across the stack; a nearly flat
    // piece of the moving surface (its normal along the stack) is not tested
    const Vector3d moving_flat = flat * pair.normal, riser_flat = flat * stack.contour[j].normal;
    if (moving_flat.norm() > 0.2 && riser_flat.norm() > 0) {
      const double cos = moving_flat.dot(riser_flat) / (moving_flat.norm() * riser_flat.norm());
      if ((signed_normals ? cos : std::abs(cos)) < min_cos) continue;
    }
    pair.bary = barycentric(a, b, c, q.point);
    pair.u = (stack.contour[j].point - m.centre) / m.scale;
    pair.w = weight_per_mm * stack.contour[j].length_mm;
    pair.distance = q.distance;
    pairs.push_back(pair);
  }
  return pairs;
}

// Across a slice stack, the closest points `c` (at the positions p) as slab pairs: a vertex over a
// terrace only when it lies outside that terrace's slice (farther than half the spacing from it
// along the stack), pulled back to the slice's face; every other pair is dropped (the contours
// stand for the risers).
void slab_pairs(Correspondences& c, const Moving& m, const std::vector<Vector3d>& p, const io::Surface& target,
                const SliceStack& stack) {
  const Vector3d& d = stack.direction;
  const double flat = std::cos(stack.flat_angle_deg * M_PI / 180);
  for (std::size_t i = 0; i < c.w.size(); ++i) {
    if (c.w[i] == 0) continue;
    c.w[i] = 0;
    const auto& t = target.triangles[c.triangle[i]];
    const Vector3d n = (target.vertices[t[1]] - target.vertices[t[0]]).cross(target.vertices[t[2]] - target.vertices[t[0]]);
    if (!(std::abs(n.dot(d)) >= flat * n.norm())) continue;   // a riser
    const double above = d.dot(p[i] - (m.centre + m.scale * c.u[i]));
    const double excess = std::abs(above) - 0.5 * stack.spacing_mm;
    if (!(excess > 0)) continue;
    const Vector3d face = p[i] - d * (above > 0 ? excess : -excess);
    c.u[i] = (face - m.centre) / m.scale;
    c.normal[i] = d;
    c.distance[i] = excess;
    c.w[i] = 1;
  }
}

// The landmarks as pairs: each moving point's closest point on the moving surface `shape` (at
// rest), as barycentric weights of one moving triangle, and its target; each weighs `weight`.
// "" or why a landmark cannot be used (off the surface, on a degenerate triangle).
std::string landmark_pairs(const Moving& m, const io::Surface& shape, const NonrigidOptions& o, double weight,
                           std::vector<ContourPair>& pairs) {
  const SurfaceDistance moving_distance(shape);
  for (std::size_t k = 0; k < o.landmarks.size(); ++k) {
    const Closest q = moving_distance.closest(o.landmarks[k].moving);
    std::ostringstream why;
    if (!(q.distance <= o.max_landmark_distance_mm)) {
      why << "landmark " << k + 1 << " lies " << q.distance << " mm from the moving surface (expected within "
          << o.max_landmark_distance_mm << " mm: is it in the template's frame?)";
      return why.str();
    }
    ContourPair pair;
    pair.corner = m.triangles[q.triangle];
    const Vector3d &a = shape.vertices[pair.corner[0]], &b = shape.vertices[pair.corner[1]], &c = shape.vertices[pair.corner[2]];
    const Vector3d n = (b - a).cross(c - a);
    if (!(n.squaredNorm() > 0)) {
      why << "landmark " << k + 1 << " lies on a degenerate moving triangle";
      return why.str();
    }
    pair.bary = barycentric(a, b, c, q.point);
    pair.normal = n.normalized();
    pair.u = (o.landmarks[k].target - m.centre) / m.scale;
    pair.w = weight;
    pairs.push_back(pair);
  }
  return "";
}

// The distances (mm) from the landmark pairs' moving points, on the surface at positions p, to
// their targets.
std::vector<double> landmark_distances(const Moving& m, const std::vector<ContourPair>& landmarks, const std::vector<Vector3d>& p) {
  std::vector<double> d;
  for (const ContourPair& l : landmarks) {
    const Vector3d x = l.bary[0] * p[l.corner[0]] + l.bary[1] * p[l.corner[1]] + l.bary[2] * p[l.corner[2]];
    d.push_back((x - (m.centre + m.scale * l.u)).norm());
  }
  return d;
}

// The global stage's metric of pair i, w_i P_i: point-to-plane (n nᵀ) for a surface pair,
// point-to-line (I − t tᵀ) for a rim pair; across a slice stack, a rim pair only holds the
// direction normal to both the rim and the stack.
Eigen::Matrix3d pair_metric(const Correspondences& c, std::size_t i) {
  const Vector3d& t = c.tangent[i];
  if (t.isZero(0)) return c.w[i] * c.normal[i] * c.normal[i].transpose();
  if (c.across.isZero(0)) return c.w[i] * (Eigen::Matrix3d::Identity() - t * t.transpose());
  const Vector3d e = t.cross(c.across);
  if (!(e.norm() > 1e-6)) return c.w[i] * (Eigen::Matrix3d::Identity() - t * t.transpose());   // a rim along the stack
  return c.w[i] * e.normalized() * e.normalized().transpose();
}

// One pair as the global stage weighs it: the moving point (normalised, homogeneous), its
// target u and the metric w P of its residual.
struct GlobalPair {
  Vector4d v;
  Vector3d u;
  Eigen::Matrix3d P;
};

// The distance below which the best (1 − trim) of `distances` lie (all of them when empty).
double trimmed_below(std::vector<double> distances, double trim) {
  if (distances.empty()) return std::numeric_limits<double>::infinity();
  const std::size_t k = std::size_t((1 - trim) * double(distances.size() - 1));
  std::nth_element(distances.begin(), distances.begin() + k, distances.end());
  return distances[k];
}

// The pairs of one global step: the kept vertex pairs, less the worst `trim` of the surface pairs
// by distance (the rim pairs all stay), and the contour pairs less their worst `trim`
// (point-to-plane along the moving normal: the moving surface passes through the contour).
std::vector<GlobalPair> global_pairs(const Moving& m, const Correspondences& c, const std::vector<ContourPair>& contours,
                                     const std::vector<ContourPair>& crossings, double crossing_weight, double trim,
                                     const std::vector<ContourPair>& landmarks) {
  std::vector<double> surface, contour;
  for (std::size_t i = 0; i < c.w.size(); ++i)
    if (c.w[i] > 0 && c.tangent[i].isZero(0)) surface.push_back(c.distance[i]);
  for (const ContourPair& p : contours) contour.push_back(p.distance);
  const double surface_below = trimmed_below(surface, trim), contour_below = trimmed_below(contour, trim);
  std::vector<GlobalPair> pairs;
  for (std::size_t i = 0; i < c.w.size(); ++i)
    if (c.w[i] > 0 && (!c.tangent[i].isZero(0) || c.distance[i] <= surface_below)) pairs.push_back({m.v[i], c.u[i], pair_metric(c, i)});
  // the pair's point on the moving surface, at rest
  const auto rest = [&](const ContourPair& p) {
    return Vector4d(p.bary[0] * m.v[p.corner[0]] + p.bary[1] * m.v[p.corner[1]] + p.bary[2] * m.v[p.corner[2]]);
  };
  for (const ContourPair& p : contours)
    if (p.distance <= contour_below) pairs.push_back({rest(p), p.u, p.w * p.normal * p.normal.transpose()});
  for (const ContourPair& p : crossings)
    pairs.push_back({rest(p), p.u, crossing_weight * p.w * (Eigen::Matrix3d::Identity() - p.tangent * p.tangent.transpose())});
  for (const ContourPair& p : landmarks) pairs.push_back({rest(p), p.u, p.w * Eigen::Matrix3d::Identity()});
  return pairs;
}

// The rim crossings of a slice stack against the deformed moving rim: each takes its closest point
// there (point-to-line in the global stage), kept when within rim_distance_mm (none when rim
// pairs are off: the target's boundary is then not taken for the organ's rim).
std::vector<ContourPair> crossing_pairs(const Moving& m, const std::vector<Vector3d>& p, const SliceStack& stack,
                                        const NonrigidOptions& o, double weight) {
  std::vector<ContourPair> pairs;
  if (!(o.rim_distance_mm > 0)) return pairs;
  for (const Vector3d& x : stack.rim_crossings) {
    ContourPair best;
    double best_d = std::numeric_limits<double>::infinity();
    for (const auto& e : m.rim_edges) {
      const Vector3d ab = p[e[1]] - p[e[0]];
      if (!(ab.squaredNorm() > 0)) continue;
      const double t = std::clamp((x - p[e[0]]).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      const double d = (p[e[0]] + t * ab - x).norm();
      if (d < best_d) {
        best_d = d;
        best.corner = {e[0], e[1], e[1]};
        best.bary = Vector3d(1 - t, t, 0);
        best.tangent = ab.normalized();
      }
    }
    if (!(best_d <= o.rim_distance_mm)) continue;
    best.normal = Vector3d::Zero();
    best.u = (x - m.centre) / m.scale;
    best.w = weight;
    best.distance = best_d;
    pairs.push_back(best);
  }
  return pairs;
}

// One affine step of the global stage: the single affine transform X (4 × 3, normalised
// coordinates) minimising Σ |√(w_i P_i) (Xᵀ v_i − u_i)|² over the used pairs. A tiny pull toward
// `current` keeps undetermined motions still.
Eigen::Matrix<double, 4, 3> affine_step(const std::vector<GlobalPair>& pairs, const Eigen::Matrix<double, 4, 3>& current,
                                        double stretch_prior,
                                        const Eigen::Matrix3d& toward) {
  // unknowns x[3 r + k] = X(r, k): the block of pair i is (v vᵀ) ⊗ P_i, its right side v ⊗ P_i u_i
  Eigen::Matrix<double, 12, 12> N = Eigen::Matrix<double, 12, 12>::Zero();
  Eigen::Matrix<double, 12, 1> r = Eigen::Matrix<double, 12, 1>::Zero();
  for (const GlobalPair& pair : pairs) {
    const Eigen::Matrix3d& P = pair.P;
    const Vector4d& v = pair.v;
    const Vector3d Pu = P * pair.u;
    for (int a = 0; a < 4; ++a) {
      for (int b = 0; b < 4; ++b) N.block<3, 3>(3 * a, 3 * b) += v[a] * v[b] * P;
      r.segment<3>(3 * a) += v[a] * Pu;
    }
  }
  Eigen::Matrix<double, 12, 1> x;
  for (int a = 0; a < 4; ++a) x.segment<3>(3 * a) = current.row(a).transpose();
  const double epsilon = 1e-9 * std::max(N.trace(), 1e-300);
  Eigen::Matrix<double, 12, 12> Q = epsilon * Eigen::Matrix<double, 12, 12>::Identity();
  Eigen::Matrix<double, 12, 1> q = epsilon * x;
  if (stretch_prior > 0) {   // the linear part pulled toward `toward`
    const double weight = stretch_prior * N.topLeftCorner<9, 9>().trace() / 9;
    Q.topLeftCorner<9, 9>().diagonal().array() += weight;
    for (int a = 0; a < 3; ++a)
      for (int k = 0; k < 3; ++k) q[3 * a + k] += weight * toward(a, k);
  }
  x = (N + Q).ldlt().solve(r + q);
  Eigen::Matrix<double, 4, 3> X;
  for (int a = 0; a < 4; ++a) X.row(a) = x.segment<3>(3 * a).transpose();
  return X;
}

// One rigid step of the global stage: the rotation ω (about the used points' centroid g) and
// translation τ minimising Σ |√(w_i P_i) (p_i + ω × (p_i − g) + τ − u_i)|² (linearised), applied
// as an exact rotation after `current`.
Eigen::Matrix<double, 4, 3> rigid_step(const std::vector<GlobalPair>& pairs, const Eigen::Matrix<double, 4, 3>& current) {
  if (pairs.empty()) return current;
  std::vector<Vector3d> p(pairs.size());
  Vector3d g = Vector3d::Zero();
  for (std::size_t i = 0; i < pairs.size(); ++i) g += p[i] = current.transpose() * pairs[i].v;
  g /= double(pairs.size());
  Eigen::Matrix<double, 6, 6> N = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> r = Eigen::Matrix<double, 6, 1>::Zero();
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const Vector3d q = p[i] - g;
    Eigen::Matrix<double, 3, 6> J;
    J << 0, q.z(), -q.y(), 1, 0, 0,   // ω × q = −[q]× ω
        -q.z(), 0, q.x(), 0, 1, 0,
        q.y(), -q.x(), 0, 0, 0, 1;
    const Eigen::Matrix3d& P = pairs[i].P;
    N += J.transpose() * P * J;
    r += J.transpose() * P * (pairs[i].u - p[i]);
  }
  const double epsilon = 1e-9 * std::max(N.trace(), 1e-300);
  const Eigen::Matrix<double, 6, 1> delta = (N + epsilon * Eigen::Matrix<double, 6, 6>::Identity()).ldlt().solve(r);
  const Vector3d omega = delta.head<3>();
  const Eigen::Matrix3d R = omega.norm() > 0 ? Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix()
                                             : Eigen::Matrix3d::Identity();
  // f(v) = currentᵀ v  ↦  R (f(v) − g) + g + τ
  Eigen::Matrix<double, 4, 3> X = current * R.transpose();
  X.row(3) += (g - R * g + delta.tail<3>()).transpose();
  return X;
}

// "none of the N correspondences survive: F farther than ..., ..."
std::string none_survive(const Correspondences& c, const NonrigidOptions& o) {
  std::ostringstream why;
  why << "none of the " << c.w.size() << " correspondences survive: " << c.far << " farther than "
      << o.max_distance_mm << " mm, " << c.turned << " with normals more than " << o.max_normal_angle_deg
      << " degrees apart (are both surfaces oriented alike?), " << c.on_boundary
      << " on the target's boundary";
  return why.str();
}

}  // namespace

NonrigidResult match_nonrigid(const io::Surface& moving, const io::Surface& target,
                              const SurfaceDistance& target_distance, const NonrigidOptions& options,
                              const SliceStack& slices) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  NonrigidResult result;
  result.vertices = moving.vertices;
  const auto fail = [&](const std::string& why) {
    result.ok = false;
    result.message = "non-rigid matching: " + why;
    result.vertices = moving.vertices;
    result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return result;
  };
  if (const std::string why = check_options(options); !why.empty()) return fail(why);
  if (int(target.triangles.size()) != target_distance.triangle_count())
    return fail("the target has " + std::to_string(target.triangles.size()) + " triangles, its distance query " +
                std::to_string(target_distance.triangle_count()));
  Moving m;
  if (const std::string why = reduce(moving, m); !why.empty()) return fail(why);
  // A slice stack: the contours replace the closest points on its terraces and risers.
  const bool stacked = slices.found && !slices.contour.empty();
  double contour_length = 0;
  for (const ContourPoint& c : slices.contour) contour_length += c.length_mm;
  if (stacked && !(contour_length > 0)) return fail("the slice stack's contour has no length");
  // the contours weigh as much, in all, as one closest point per moving vertex
  const double weight_per_mm = stacked ? options.contour_weight * double(m.v.size()) / contour_length : 0;
  result.contour_points = stacked ? int(slices.contour.size()) : 0;

  Transforms X = Transforms::Zero(4 * m.v.size(), 3);
  for (std::size_t i = 0; i < m.v.size(); ++i) X.middleRows<3>(4 * i).setIdentity();
  io::Surface shape;  // the reduced moving surface at its current positions
  shape.triangles = m.triangles;
  shape.vertices = deformed(m, X);
  // Landmarks: in all, landmark_weight closest points per moving vertex.
  std::vector<ContourPair> landmarks;
  if (!options.landmarks.empty()) {
    const double weight = options.landmark_weight * double(m.v.size()) / double(options.landmarks.size());
    if (const std::string why = landmark_pairs(m, shape, options, weight, landmarks); !why.empty()) return fail(why);
  }
  NormalEquations equations(m, options.gamma, stacked || !landmarks.empty());
  Solver solver(options);
  const TargetRim rim = target_rim(target);
  const TargetNormals target_normals(target, target_distance.signed_available());
  const RimPairing global{options.rim_distance_mm, options.rim_weight};
  // One distance query per step; the rim pairs of either pairing are added to its answer. On a
  // slice stack only the rim pairs are kept of it, and the contour pairs are queried as well.
  Correspondences surface;
  std::vector<ContourPair> contours, crossings;
  // the rim crossings hold the rim's height for the whole rim: in all, they weigh as its pairs do
  const double crossing_share = slices.rim_crossings.empty() ? 0.0 : double(m.rim.size()) / double(slices.rim_crossings.size());
  const auto query = [&](const std::vector<int>& hints) {
    surface = closest_pairs(m, shape, target_distance, target_normals, options, hints);
    if (!stacked) return;
    surface.across = slices.direction;
    if (!slices.smooth_surface) slab_pairs(surface, m, shape.vertices, target, slices);
    contours = contour_pairs(m, shape, slices, options, weight_per_mm, surface.signed_normals);
    crossings = crossing_pairs(m, shape.vertices, slices, options, crossing_share);
  };
  const auto paired = [&](const RimPairing& pairing) {
    Correspondences c = with_rim_pairs(surface, m, shape.vertices, rim, target_normals, options, pairing);
    if (stacked) {   // the kept count and RMS over the contour pairs too
      double sum_d2 = std::isnan(c.rms_mm) ? 0.0 : c.rms_mm * c.rms_mm * c.kept;
      for (const ContourPair& p : contours) sum_d2 += p.distance * p.distance;
      c.kept += int(contours.size());
      c.rms_mm = c.kept > 0 ? std::sqrt(sum_d2 / c.kept) : std::numeric_limits<double>::quiet_NaN();
    }
    return c;
  };
  // Why nothing pairs: on a slice stack, what its terms drop; else what the closest points' tests do.
  const auto nothing_pairs = [&]() {
    if (!stacked) return none_survive(surface, options);
    std::ostringstream why;
    why << "nothing pairs with the slice stack: none of its " << slices.contour.size()
        << " contour points lies within " << options.max_distance_mm
        << " mm of the moving surface off its boundary, facing its riser; no moving vertex lies outside the slice of the "
           "terrace below or above it; no rim vertex or rim crossing pairs";
    return why.str();
  };
  query({});
  Correspondences c = paired(global);
  const auto moved_by = [&](std::vector<Vector3d> next) {   // max |change|, and the new shape
    double moved = 0;
    for (std::size_t i = 0; i < next.size(); ++i) {
      const double d = (next[i] - shape.vertices[i]).norm();
      if (!(d <= moved)) moved = d;   // a NaN counts as moved (infinitely)
    }
    shape.vertices = std::move(next);
    return std::isnan(moved) ? std::numeric_limits<double>::infinity() : moved;
  };

  // The global stage: every vertex one transform, point-to-plane with rim pairs point-to-line.
  // Affine with the target's rim along most of the moving rim. With only part of it, rigid until
  // it settles, then affine with the linear part pulled toward the rigid one (a free affine
  // drifts: toward a missing side, stretch is unobserved). None with little of it.
  enum class Phase { Affine, Rigid, Damped, Done };
  result.rim_vertices = int(m.rim.size());
  result.rim_pairs_at_start = c.rims;
  const double rim_share = m.rim.empty() ? 0.0 : c.rims / double(m.rim.size());
  Phase phase = rim_share >= options.affine_min_rim_share  ? Phase::Affine
                : rim_share >= options.rigid_min_rim_share ? Phase::Rigid
                                                           : Phase::Done;
  int accepted[3] = {0, 0, 0};   // steps taken in each of Affine, Rigid, Damped
  Eigen::Matrix3d rigid_linear = Eigen::Matrix3d::Identity();
  for (int step = 0; phase != Phase::Done && step < options.global_steps; ++step) {
    if (c.kept == 0) return fail(nothing_pairs());
    const std::vector<GlobalPair> pairs = global_pairs(m, c, contours, crossings, options.rim_weight, options.global_trim, landmarks);
    const Eigen::Matrix<double, 4, 3> current = X.topRows<4>();
    const Eigen::Matrix<double, 4, 3> A =
        phase == Phase::Rigid ? rigid_step(pairs, current)
                              : affine_step(pairs, current, phase == Phase::Damped ? options.partial_stretch_prior : 0, rigid_linear);
    // A step that would fold, flatten or blow up the surface (its linear part inverted, or
    // stretching any direction outside [1/1.5, 1.5]) ends the stage where it is.
    if (!A.allFinite()) break;
    const Eigen::Matrix3d linear = A.topRows<3>();
    const Eigen::Vector3d stretch = Eigen::JacobiSVD<Eigen::Matrix3d>(linear).singularValues();
    if (!(linear.determinant() > 0) || !(stretch.minCoeff() > 1 / 1.5) || !(stretch.maxCoeff() < 1.5)) break;
    for (std::size_t i = 0; i < m.v.size(); ++i) X.middleRows<4>(4 * i) = A;
    ++result.global_steps;
    ++accepted[int(phase)];
    const double moved = moved_by(deformed(m, X));
    query(c.triangle);
    c = paired(global);
    if (moved >= options.tolerance) continue;
    if (phase == Phase::Rigid && options.partial_stretch_prior > 0) {
      phase = Phase::Damped;
      rigid_linear = X.topRows<3>();
    } else {
      phase = Phase::Done;
    }
  }
  result.global_model = accepted[0] > 0 ? "affine"
                        : accepted[2] > 0 ? "rigid, then damped affine"
                        : accepted[1] > 0 ? "rigid" : "none";
  // In the schedule, rim pairs only refine: within half the mean edge length (farther, a jagged rim
  // pulled onto a smooth one folds its triangles), weighing schedule_rim_weight.
  double edge_sum = 0;
  for (const auto& e : m.edges) edge_sum += (shape.vertices[e[0]] - shape.vertices[e[1]]).norm();
  const RimPairing refine{std::min(options.rim_distance_mm, 0.5 * edge_sum / double(m.edges.size())), options.schedule_rim_weight};
  c = paired(refine);

  for (const double alpha : options.stiffness) {
    for (int step = 0; step < options.max_steps_per_stiffness; ++step) {
      if (c.kept == 0) return fail(nothing_pairs());
      std::vector<ContourPair> terms = contours;
      terms.insert(terms.end(), landmarks.begin(), landmarks.end());
      for (ContourPair p : crossings) {   // like the rim pairs, within the refining distance only
        if (!(p.distance <= refine.distance_mm)) continue;
        p.w *= options.schedule_rim_weight;
        terms.push_back(p);
      }
      equations.set(alpha, c.w, c.u, terms);
      if (const std::string why = solver.solve(equations.A(), equations.B(), X, result.solver_iterations);
          !why.empty()) {
        std::ostringstream where;
        where << why << " at stiffness " << alpha << ", step " << step + 1;
        return fail(where.str());
      }
      ++result.steps;
      result.rejected = stacked ? int(slices.contour.size() - contours.size()) : int(c.w.size()) - c.kept;
      const double moved = moved_by(deformed(m, X));
      query(c.triangle);
      c = paired(refine);
      if (moved < options.tolerance) break;
    }
    result.rms_history.push_back(c.rms_mm);
  }
  if (c.kept == 0) return fail("after the last stiffness, " + nothing_pairs());
  result.contour_pairs = int(contours.size());
  result.rim_crossing_pairs = int(std::count_if(crossings.begin(), crossings.end(),
                                                [&](const ContourPair& p) { return p.distance <= refine.distance_mm; }));
  if (stacked && !contours.empty()) {
    double sum_d2 = 0;
    for (const ContourPair& p : contours) sum_d2 += p.distance * p.distance;
    result.contour_rms_mm = std::sqrt(sum_d2 / double(contours.size()));
  }
  if (!landmarks.empty()) result.landmark_after_mm = landmark_distances(m, landmarks, shape.vertices);
  for (std::size_t i = 0; i < m.original.size(); ++i) result.vertices[m.original[i]] = shape.vertices[i];
  result.ok = true;
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

}  // namespace phrenic::registration
