#include "registration/nonrigid.hpp"

#include <Eigen/Geometry>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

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
  for (const auto& t : surface.triangles) {
    const std::array<int, 3> c = {compact[t[0]], compact[t[1]], compact[t[2]]};
    m.triangles.push_back(c);
    for (int k = 0; k < 3; ++k) {
      const int a = c[k], b = c[(k + 1) % 3];
      if (a != b) m.edges.push_back({std::min(a, b), std::max(a, b)});
    }
  }
  std::sort(m.edges.begin(), m.edges.end());
  m.edges.erase(std::unique(m.edges.begin(), m.edges.end()), m.edges.end());
  if (m.edges.empty()) return "the moving surface has no edges";
  m.oriented = consistently_oriented(surface);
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

// The normal equations A X = B of one step, A = α (M ⊗ G)ᵀ(M ⊗ G) + Dᵀ W² D, B = Dᵀ W² U.
// The pattern (a full 4 × 4 block per vertex, a diagonal one per edge) is built once; a step only
// rewrites the values.
class NormalEquations {
 public:
  NormalEquations(const Moving& m, double gamma) : v_(m.v) {
    const int n = int(m.v.size());
    const double g2[4] = {1, 1, 1, gamma * gamma};
    std::vector<Eigen::Triplet<double>> pattern;
    pattern.reserve(16 * std::size_t(n) + 8 * m.edges.size());
    for (int i = 0; i < n; ++i)
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) pattern.emplace_back(4 * i + r, 4 * i + c, 1.0);
    for (const auto& e : m.edges)
      for (int k = 0; k < 4; ++k) {
        pattern.emplace_back(4 * e[0] + k, 4 * e[1] + k, 1.0);
        pattern.emplace_back(4 * e[1] + k, 4 * e[0] + k, 1.0);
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
  }

  // A for stiffness α and weights w; B for the closest points u (normalised coordinates).
  void set(double alpha, const std::vector<double>& w, const std::vector<Vector3d>& u) {
    double* values = A_.valuePtr();
    for (std::size_t k = 0; k < stiffness_.size(); ++k) values[k] = alpha * stiffness_[k];
    B_.setZero(A_.rows(), 3);
    for (std::size_t i = 0; i < v_.size(); ++i) {
      if (w[i] == 0) continue;
      const Eigen::Matrix4d vv = w[i] * v_[i] * v_[i].transpose();
      for (int k = 0; k < 16; ++k) values[diagonal_slot_[16 * i + k]] += vv(k / 4, k % 4);
      B_.middleRows<4>(4 * i) = w[i] * v_[i] * u[i].transpose();
    }
  }

  const Sparse& A() const { return A_; }
  const Transforms& B() const { return B_; }

 private:
  const std::vector<Vector4d>& v_;
  Sparse A_;
  Transforms B_;
  std::vector<double> stiffness_;        // (Mᵀ M) ⊗ G², per stored entry of A
  std::vector<int> diagonal_slot_;       // 16 per vertex: where its 4 × 4 block lies in A's values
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

// The closest points of the deformed vertices and which of them are kept.
struct Correspondences {
  std::vector<Vector3d> u;        // closest points, normalised coordinates
  std::vector<double> w;          // 1 kept, 0 rejected
  std::vector<int> triangle;      // closest target triangle (the next query's hints)
  int kept = 0, far = 0, turned = 0, on_boundary = 0;
  double rms_mm = std::numeric_limits<double>::quiet_NaN();  // over the kept ones
};

// `deformed` is the moving surface reduced (m.triangles) at its current positions.
Correspondences correspond(const Moving& m, const io::Surface& deformed, const io::Surface& target,
                           const SurfaceDistance& target_distance, const NonrigidOptions& o,
                           const std::vector<int>& hints) {
  const std::vector<Vector3d>& p = deformed.vertices;
  const std::vector<Closest> closest = target_distance.closest_all(p, o.threads, hints);
  const std::vector<Vector3d> normal = vertex_normals(deformed);
  const double min_cos = std::cos(o.max_normal_angle_deg * M_PI / 180);
  // Normals of an unoriented surface (either one) can only be compared up to sign.
  const bool oriented = target_distance.signed_available() && m.oriented;
  Correspondences c;
  c.u.resize(p.size());
  c.w.assign(p.size(), 0.0);
  c.triangle.resize(p.size());
  double sum_d2 = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Closest& q = closest[i];
    c.triangle[i] = q.triangle;
    c.u[i] = (q.point - m.centre) / m.scale;
    if (!(q.distance <= o.max_distance_mm)) {
      ++c.far;
      continue;
    }
    const auto& t = target.triangles[q.triangle];
    const Vector3d face = (target.vertices[t[1]] - target.vertices[t[0]])
                              .cross(target.vertices[t[2]] - target.vertices[t[0]]);
    const double norms = face.norm() * normal[i].norm();
    if (norms > 0) {
      const double cos = face.dot(normal[i]) / norms;
      if ((oriented ? cos : std::abs(cos)) < min_cos) {
        ++c.turned;
        continue;
      }
    }
    if (o.reject_target_boundary && q.on_boundary) {
      ++c.on_boundary;
      continue;
    }
    c.w[i] = 1;
    ++c.kept;
    sum_d2 += q.distance * q.distance;
  }
  if (c.kept > 0) c.rms_mm = std::sqrt(sum_d2 / c.kept);
  return c;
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
                              const SurfaceDistance& target_distance, const NonrigidOptions& options) {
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

  NormalEquations equations(m, options.gamma);
  Solver solver(options);
  Transforms X = Transforms::Zero(4 * m.v.size(), 3);
  for (std::size_t i = 0; i < m.v.size(); ++i) X.middleRows<3>(4 * i).setIdentity();
  io::Surface shape;  // the reduced moving surface at its current positions
  shape.triangles = m.triangles;
  shape.vertices = deformed(m, X);
  Correspondences c = correspond(m, shape, target, target_distance, options, {});

  for (const double alpha : options.stiffness) {
    for (int step = 0; step < options.max_steps_per_stiffness; ++step) {
      if (c.kept == 0) return fail(none_survive(c, options));
      equations.set(alpha, c.w, c.u);
      if (const std::string why = solver.solve(equations.A(), equations.B(), X, result.solver_iterations);
          !why.empty()) {
        std::ostringstream where;
        where << why << " at stiffness " << alpha << ", step " << step + 1;
        return fail(where.str());
      }
      ++result.steps;
      result.rejected = int(c.w.size()) - c.kept;
      std::vector<Vector3d> next = deformed(m, X);
      double moved = 0;
      for (std::size_t i = 0; i < next.size(); ++i) moved = std::max(moved, (next[i] - shape.vertices[i]).norm());
      shape.vertices = std::move(next);
      c = correspond(m, shape, target, target_distance, options, c.triangle);
      if (moved < options.tolerance) break;
    }
    result.rms_history.push_back(c.rms_mm);
  }
  if (c.kept == 0) return fail("after the last stiffness, " + none_survive(c, options));
  for (std::size_t i = 0; i < m.original.size(); ++i) result.vertices[m.original[i]] = shape.vertices[i];
  result.ok = true;
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

}  // namespace phrenic::registration
