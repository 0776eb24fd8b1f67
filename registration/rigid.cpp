#include "registration/rigid.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "mesh/topology.hpp"

namespace phrenic::registration {

namespace {

using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kCloseEigenvalues = 0.8;   // smaller / larger above this: the axes may swap
constexpr int kTrialIterations = 8;         // ICP steps each principal-axes candidate gets
constexpr int kTrialSamples = 1000;         // samples a candidate's trial uses at most
constexpr double kDamping = 1e-9;           // relative Tikhonov term: undetermined motions stay put

// ---- geometry of one surface -----------------------------------------------------------------

V3 corner(const io::Surface& s, int t, int k) { return s.vertices[s.triangles[t][k]]; }

// Area, area-weighted centroid and covariance (second moment about the centroid / area) of the
// triangles as a thin shell: ∫ x xᵀ dA over a triangle is A/12 (aaᵀ + bbᵀ + ccᵀ + ssᵀ), s = a+b+c.
struct Shape {
  double area = 0;
  double extent = 0;            // bounding-box diagonal
  V3 centroid = V3::Zero();
  M3 covariance = M3::Zero();
  V3 eigenvalues = V3::Zero();  // ascending
  M3 axes = M3::Identity();     // eigenvectors as columns, a rotation (det +1)
};

Shape shape_of(const io::Surface& s) {
  Shape shape;
  if (s.triangles.empty()) return shape;
  V3 lo = V3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto& f : s.triangles)
    for (int v : f) {
      lo = lo.cwiseMin(s.vertices[v]);
      hi = hi.cwiseMax(s.vertices[v]);
    }
  shape.extent = (hi - lo).norm();
  const V3 origin = (lo + hi) / 2;   // moments about the box centre: no large cancellation
  V3 first = V3::Zero();
  M3 second = M3::Zero();
  for (int t = 0; t < int(s.triangles.size()); ++t) {
    const V3 a = corner(s, t, 0) - origin, b = corner(s, t, 1) - origin, c = corner(s, t, 2) - origin;
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const V3 sum = a + b + c;
    shape.area += area;
    first += area / 3 * sum;
    second += area / 12 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + sum * sum.transpose());
  }
  if (!(shape.area > 0)) return shape;
  const V3 mean = first / shape.area;
  shape.centroid = origin + mean;
  shape.covariance = second / shape.area - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<M3> eigen(shape.covariance);
  shape.eigenvalues = eigen.eigenvalues();
  shape.axes = eigen.eigenvectors();
  if (shape.axes.determinant() < 0) shape.axes.col(2) = -shape.axes.col(2);
  return shape;
}

// Why `shape` cannot be registered, or "".
std::string degeneracy(const Shape& shape, const std::string& which) {
  const std::string head = "the " + which + " surface is degenerate: ";
  if (!(shape.area > 1e-12 * shape.extent * shape.extent) || !(shape.eigenvalues[2] > 0))
    return head + "its triangles have no area (its vertices coincide or lie on a line), so its "
                  "principal axes and normals are undefined";
  if (shape.eigenvalues[1] <= 1e-10 * shape.eigenvalues[2])
    return head + "its vertices lie on a line, so its principal axes and normals are undefined";
  if (shape.eigenvalues[0] <= 1e-10 * shape.eigenvalues[2])
    return head + "its vertices are coplanar (a flat sheet: point-to-plane ICP cannot fix its sliding within the plane)";
  return "";
}

void check_input(const io::Surface& moving, const io::Surface& target, const SurfaceDistance& distance,
                 const RigidOptions& o) {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("align_rigid: " + what); };
  if (!(o.trim_fraction >= 0 && o.trim_fraction <= 0.9)) fail("trim_fraction must be in [0, 0.9]");
  if (o.max_iterations < 0) fail("max_iterations must be >= 0");
  if (!(o.tolerance_mm >= 0)) fail("tolerance_mm must be >= 0");
  if (!(o.max_distance_mm > 0)) fail("max_distance_mm must be > 0");
  if (!(o.max_normal_angle_deg > 0 && o.max_normal_angle_deg <= 180)) fail("max_normal_angle_deg must be in (0, 180]");
  if (o.threads < 0) fail("threads must be >= 0");
  if (o.max_samples < 6) fail("max_samples must be >= 6");
  if (distance.triangle_count() != int(target.triangles.size()))
    fail("target_distance has " + std::to_string(distance.triangle_count()) + " triangles, the target " +
         std::to_string(target.triangles.size()));
  if (o.initial && (!o.initial->rotation.allFinite() || !o.initial->translation.allFinite() ||
                    !(o.initial->scale > 0) || !std::isfinite(o.initial->scale)))
    fail("the initial transform is not finite or its scale not positive");
  for (const auto* s : {&moving, &target}) {
    const char* which = s == &moving ? "moving" : "target";
    for (std::size_t t = 0; t < s->triangles.size(); ++t)
      for (int v : s->triangles[t])
        if (v < 0 || v >= int(s->vertices.size()))
          fail(std::string(which) + " triangle " + std::to_string(t) + " names vertex " + std::to_string(v) +
               " of " + std::to_string(s->vertices.size()));
  }
  for (std::size_t i = 0; i < moving.vertices.size(); ++i)
    if (!moving.vertices[i].allFinite()) fail("moving vertex " + std::to_string(i) + " is not finite");
}

// ---- initial rotations -------------------------------------------------------------------------

// The frame (superior, left, anterior) as the columns of a rotation; superior kept, left made
// orthogonal to it.
M3 anatomical_frame(const AnatomicalAxes& axes, const std::string& which) {
  const double s_norm = axes.superior.norm();
  if (!(s_norm > 0) || !std::isfinite(s_norm))
    throw std::invalid_argument("align_rigid: the " + which + " superior axis is zero or not finite");
  const V3 superior = axes.superior / s_norm;
  const V3 left_raw = axes.left - axes.left.dot(superior) * superior;
  if (!(left_raw.norm() > 1e-6 * axes.left.norm()) || !left_raw.allFinite())
    throw std::invalid_argument("align_rigid: the " + which + " left axis is zero or parallel to superior");
  const V3 left = left_raw.normalized();
  M3 frame;
  frame << superior, left, left.cross(superior);
  return frame;
}

// Rotations target.axes · P · moving.axesᵀ for the proper signed permutations P that map each
// principal axis to itself or to an axis of close eigenvalue (on either surface).
std::vector<M3> principal_candidates(const Shape& moving, const Shape& target) {
  const auto close = [](const V3& e, int i, int j) {
    return std::min(e[i], e[j]) > kCloseEigenvalues * std::max(e[i], e[j]);
  };
  std::vector<M3> out;
  std::array<int, 3> perm = {0, 1, 2};
  do {
    bool allowed = true;
    for (int i = 0; i < 3; ++i)
      if (perm[i] != i && !close(moving.eigenvalues, i, perm[i]) && !close(target.eigenvalues, i, perm[i]))
        allowed = false;
    if (!allowed) continue;
    for (int signs = 0; signs < 8; ++signs) {
      M3 p = M3::Zero();
      for (int i = 0; i < 3; ++i) p(perm[i], i) = (signs >> i & 1) ? -1 : 1;
      if (p.determinant() > 0) out.push_back(target.axes * p * moving.axes.transpose());
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  return out;
}

// ---- ICP ---------------------------------------------------------------------------------------

// One iteration's correspondences.
struct Match {
  std::vector<Closest> closest;   // per sample
  std::vector<V3> target_normal;  // the target's normal at each closest point
  std::vector<int> kept;          // samples used after rejection and trimming, ascending
  int far = 0, normal = 0, boundary = 0;   // rejected: too far, normals apart, on the target's rim
  double rms = 0;                 // over kept
  int accepted = 0;               // before trimming
  std::vector<double> residual;   // every sample's distance, max_distance_mm when rejected, ascending
};

class Icp {
 public:
  Icp(std::vector<V3> points, std::vector<V3> normals, const TargetNormals& target_normals,
      const SurfaceDistance& distance, const RigidOptions& options, bool signed_normals)
      : points_(std::move(points)), normals_(std::move(normals)), target_normals_(target_normals),
        distance_(distance), options_(options), signed_normals_(signed_normals),
        cos_max_(std::cos(options.max_normal_angle_deg * kPi / 180)),
        dim_(options.similarity ? 7 : 6) {}

  int samples() const { return int(points_.size()); }
  int minimum() const { return dim_; }

  // Closest points of T(samples), rejections and trimming; `hints` in and out.
  Match match(const Similarity& t, std::vector<int>& hints) const {
    std::vector<V3> moved(points_.size());
    for (std::size_t i = 0; i < points_.size(); ++i) moved[i] = t.apply(points_[i]);
    Match m;
    m.closest = distance_.closest_all(moved, options_.threads, hints);
    m.target_normal.resize(points_.size());
    hints.resize(points_.size());
    std::vector<std::pair<double, int>> accepted;   // (distance, sample)
    std::vector<double> residual(points_.size(), options_.max_distance_mm);
    for (int i = 0; i < samples(); ++i) {
      const Closest& c = m.closest[i];
      hints[i] = c.triangle;
      if (!(c.distance <= options_.max_distance_mm)) {
        ++m.far;
        continue;
      }
      const V3 n = m.target_normal[i] = target_normals_.at(c);
      const double cosine = (t.rotation * normals_[i]).dot(n);
      if (n.squaredNorm() == 0 || (signed_normals_ ? cosine : std::abs(cosine)) < cos_max_) {
        ++m.normal;
        continue;
      }
      if (options_.reject_target_boundary && c.on_boundary) {
        ++m.boundary;
        continue;
      }
      accepted.emplace_back(c.distance, i);
      residual[i] = c.distance;
    }
    std::sort(accepted.begin(), accepted.end());
    m.accepted = int(accepted.size());
    const std::size_t keep = accepted.size() - std::size_t(options_.trim_fraction * double(accepted.size()));
    double sum = 0;
    for (std::size_t k = 0; k < keep; ++k) {
      m.kept.push_back(accepted[k].second);
      sum += accepted[k].first * accepted[k].first;
    }
    std::sort(m.kept.begin(), m.kept.end());
    m.rms = keep > 0 ? std::sqrt(sum / double(keep)) : 0;
    std::sort(residual.begin(), residual.end());
    m.residual = std::move(residual);
    return m;
  }

  // The point-to-plane Gauss-Newton step from T, composed with T.
  Similarity step(const Similarity& t, const Match& m) const {
    V3 centre = V3::Zero();
    for (int i : m.kept) centre += t.apply(points_[i]);
    centre /= double(m.kept.size());
    double spread = 0;
    for (int i : m.kept) spread += (t.apply(points_[i]) - centre).squaredNorm();
    spread = std::sqrt(spread / double(m.kept.size()));
    if (!(spread > 0)) spread = 1;
    // Unknowns (ω·L, δt, σ·L): rotation and log-scale columns divided by the spread L balance them.
    Eigen::Matrix<double, 7, 7> a = Eigen::Matrix<double, 7, 7>::Zero();
    Eigen::Matrix<double, 7, 1> g = Eigen::Matrix<double, 7, 1>::Zero();
    for (int i : m.kept) {
      const V3 p = t.apply(points_[i]);
      const Closest& c = m.closest[i];
      const V3& n = m.target_normal[i];
      const V3 r = p - centre;
      Eigen::Matrix<double, 7, 1> row;
      row << r.cross(n) / spread, n, n.dot(r) / spread;
      const double b = n.dot(p - c.point);
      a += row * row.transpose();
      g += b * row;
    }
    Eigen::VectorXd xi;
    {
      Eigen::MatrixXd system = a.topLeftCorner(dim_, dim_);
      const double damping = kDamping * system.trace() / dim_;
      system.diagonal().array() += damping;
      xi = system.ldlt().solve(-g.head(dim_));
    }
    const V3 omega = xi.head<3>() / spread;
    const V3 shift = xi.segment<3>(3);
    const double sigma = dim_ == 7 ? xi[6] / spread : 0;
    const double angle = omega.norm();
    Similarity delta;
    delta.rotation = angle > 0 ? M3(Eigen::AngleAxisd(angle, omega / angle)) : M3::Identity();
    delta.scale = std::exp(sigma);
    delta.translation = centre - delta.scale * (delta.rotation * centre) + shift;
    Similarity next = delta.after(t);
    next.rotation = Eigen::Quaterniond(next.rotation).normalized().toRotationMatrix();
    return next;
  }

 private:
  std::vector<V3> points_, normals_;
  const TargetNormals& target_normals_;
  const SurfaceDistance& distance_;
  const RigidOptions& options_;
  bool signed_normals_;
  double cos_max_;
  int dim_;
};

struct Run {
  Similarity transform;
  Match last;
  std::vector<double> history;
  int steps = 0;
  bool enough = true;             // every iteration had enough correspondences
};

// ICP from `start`: at most `max_steps` steps, ending on a measured transform.
Run run_icp(const Icp& icp, const Similarity& start, int max_steps, double tolerance) {
  Run run;
  run.transform = start;
  std::vector<int> hints;
  for (;;) {
    run.last = icp.match(run.transform, hints);
    if (int(run.last.kept.size()) < icp.minimum()) {
      run.enough = false;
      return run;
    }
    run.history.push_back(run.last.rms);
    const std::size_t n = run.history.size();
    if (n >= 2 && std::abs(run.history[n - 1] - run.history[n - 2]) < tolerance) return run;
    if (run.steps == max_steps) return run;
    run.transform = icp.step(run.transform, run.last);
    ++run.steps;
  }
}

// Which trial run to continue (-1 when none had enough correspondences): least trimmed squares
// over a common count, the RMS of each run's K smallest residuals (a rejected sample counting as
// max_distance_mm) with K half the largest number of accepted correspondences of any run. A
// common K ranks a wrong pose that overlaps a little more (a nearly symmetric shape flipped onto a
// partial target) behind the right one, and a pose that matches only a small piece behind both.
int best_run(const std::vector<Run>& runs, int minimum) {
  int most = 0;
  for (const Run& r : runs)
    if (r.enough) most = std::max(most, r.last.accepted);
  const std::size_t count = std::size_t(std::max(minimum, most / 2));
  int best = -1;
  double best_score = std::numeric_limits<double>::infinity();
  for (int k = 0; k < int(runs.size()); ++k) {
    if (!runs[k].enough) continue;
    const std::vector<double>& residual = runs[k].last.residual;
    double sum = 0;
    for (std::size_t i = 0; i < std::min(count, residual.size()); ++i) sum += residual[i] * residual[i];
    if (sum < best_score) {
      best_score = sum;
      best = k;
    }
  }
  return best;
}

std::string number(double x) {
  std::ostringstream out;
  out << x;
  return out.str();
}

std::string no_overlap(const Match& m, int samples, int minimum, const RigidOptions& o) {
  return "no overlap: " + std::to_string(m.kept.size()) + " of " + std::to_string(samples) +
         " moving samples have a correspondence (at least " + std::to_string(minimum) + " needed; " +
         std::to_string(m.far) + " farther than " + number(o.max_distance_mm) + " mm, " + std::to_string(m.normal) +
         " with normals more than " + number(o.max_normal_angle_deg) + " degrees apart, " +
         std::to_string(m.boundary) + " on the target's boundary); are the surfaces near each other and oriented alike?";
}

// At most `count` of `items`, evenly strided (all of them when there are fewer).
std::vector<int> strided(const std::vector<int>& items, int count) {
  if (int(items.size()) <= count) return items;
  std::vector<int> out(count);
  for (int k = 0; k < count; ++k) out[k] = items[std::size_t(k) * items.size() / std::size_t(count)];
  return out;
}

}  // namespace

RigidResult align_rigid(const io::Surface& moving, const io::Surface& target,
                        const SurfaceDistance& target_distance, const RigidOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  check_input(moving, target, target_distance, options);
  RigidResult result;
  const auto finish = [&]() -> RigidResult& {
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return result;
  };

  // Shapes; a degenerate one stops here.
  const Shape moving_shape = shape_of(moving), target_shape = shape_of(target);
  for (const auto& [shape, which] : {std::pair{&moving_shape, "moving"}, std::pair{&target_shape, "target"}}) {
    result.message = degeneracy(*shape, which);
    if (!result.message.empty()) return finish();
  }

  // Samples: moving vertices with a defined normal.
  const std::vector<V3> normals = mesh::vertex_normals(moving.vertices, moving.triangles);
  std::vector<int> usable;
  for (int v = 0; v < int(moving.vertices.size()); ++v)
    if (normals[v].squaredNorm() > 0) usable.push_back(v);
  const bool target_oriented = mesh::consistently_oriented(target.triangles);
  const bool signed_normals = target_oriented && mesh::consistently_oriented(moving.triangles);
  const TargetNormals target_normals(target, target_oriented);
  const auto make_icp = [&](const std::vector<int>& chosen) {
    std::vector<V3> points, point_normals;
    for (int v : chosen) {
      points.push_back(moving.vertices[v]);
      point_normals.push_back(normals[v]);
    }
    return Icp(std::move(points), std::move(point_normals), target_normals, target_distance, options,
               signed_normals);
  };
  const Icp icp = make_icp(strided(usable, options.max_samples));
  if (icp.samples() < icp.minimum()) {
    result.message = "the moving surface has " + std::to_string(icp.samples()) +
                     " vertices on triangles of positive area (at least " + std::to_string(icp.minimum()) +
                     " needed)";
    return finish();
  }

  // Stage 1: the initial transform.
  const double scale = options.similarity ? std::sqrt(target_shape.area / moving_shape.area) : 1.0;
  const auto from_rotation = [&](const M3& rotation) {
    return Similarity{rotation, scale, target_shape.centroid - scale * (rotation * moving_shape.centroid)};
  };
  Similarity start;
  if (options.initial) {
    start = *options.initial;
    result.initialisation = "given";
  } else if (options.moving_axes && options.target_axes) {
    start = from_rotation(anatomical_frame(*options.target_axes, "target") *
                          anatomical_frame(*options.moving_axes, "moving").transpose());
    result.initialisation = "anatomical axes";
  } else {
    const std::vector<M3> candidates = principal_candidates(moving_shape, target_shape);
    result.initialisation = "principal axes (best of " + std::to_string(candidates.size()) + ")";
    const Icp trial = make_icp(strided(usable, kTrialSamples));
    std::vector<Run> runs;
    for (const M3& rotation : candidates)
      runs.push_back(run_icp(trial, from_rotation(rotation), kTrialIterations, options.tolerance_mm));
    const int best = best_run(runs, trial.minimum());
    if (best < 0) {
      result.transform = from_rotation(candidates[0]);
      result.message = no_overlap(runs[0].last, trial.samples(), trial.minimum(), options) +
                       " (after centroid and principal-axes alignment)";
      return finish();
    }
    start = runs[best].transform;
  }

  // Stage 2: ICP from there.
  const Run run = run_icp(icp, start, options.max_iterations, options.tolerance_mm);
  result.transform = run.transform;
  result.iterations = run.steps;
  result.rms_history = run.history;
  result.correspondences = int(run.last.kept.size());
  result.rms_mm = run.last.rms;
  if (!run.enough) {
    result.message = no_overlap(run.last, icp.samples(), icp.minimum(), options);
    return finish();
  }
  if (!result.transform.rotation.allFinite() || !result.transform.translation.allFinite() ||
      !std::isfinite(result.transform.scale)) {
    result.message = "ICP diverged (the transform is not finite)";
    return finish();
  }
  result.ok = true;
  return finish();
}


TargetNormals::TargetNormals(const io::Surface& s, bool smooth) : surface_(s), smooth_(smooth) {
  face_.resize(s.triangles.size());
  for (int t = 0; t < int(s.triangles.size()); ++t) {
    const V3 n = (corner(s, t, 1) - corner(s, t, 0)).cross(corner(s, t, 2) - corner(s, t, 0));
    const double length = n.norm();
    face_[t] = length > 0 ? V3(n / length) : V3::Zero();
  }
  if (smooth_) vertex_ = mesh::vertex_normals(s.vertices, s.triangles);
}

V3 TargetNormals::at(const Closest& c) const {
  const V3& face = face_[c.triangle];
  if (!smooth_ || face.squaredNorm() == 0) return face;
  const auto& f = surface_.triangles[c.triangle];
  const V3 a = surface_.vertices[f[0]], b = surface_.vertices[f[1]], d = surface_.vertices[f[2]];
  // Barycentrics of the closest point (it lies in the triangle): sub-areas along the face normal.
  const double wa = (b - c.point).cross(d - c.point).dot(face), wb = (d - c.point).cross(a - c.point).dot(face),
               wd = (a - c.point).cross(b - c.point).dot(face);
  const V3 n = std::max(wa, 0.0) * vertex_[f[0]] + std::max(wb, 0.0) * vertex_[f[1]] + std::max(wd, 0.0) * vertex_[f[2]];
  const double length = n.norm();
  return length > 0 ? V3(n / length) : face;
}

}  // namespace phrenic::registration
