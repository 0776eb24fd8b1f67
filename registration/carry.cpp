#include "registration/carry.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>

namespace phrenic::registration {

namespace {

using Vec3 = Eigen::Vector3d;

// Farthest-point subset of `points`: starts at the point farthest from their centroid, then adds
// the point farthest from those chosen, until `count` are chosen or every remaining point
// coincides with a chosen one (so no centre is repeated). Deterministic: ties go to the lowest index.
std::vector<int> farthest_points(const std::vector<Vec3>& points, int count) {
  const int n = int(points.size());
  Vec3 centroid = Vec3::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= n;
  int first = 0;
  for (int i = 1; i < n; ++i)
    if ((points[i] - centroid).squaredNorm() > (points[first] - centroid).squaredNorm()) first = i;
  std::vector<int> chosen{first};
  std::vector<double> d2(n, std::numeric_limits<double>::infinity());
  while (int(chosen.size()) < count) {
    const Vec3& last = points[chosen.back()];
    int next = -1;
    double best = 0;
    for (int i = 0; i < n; ++i) {
      d2[i] = std::min(d2[i], (points[i] - last).squaredNorm());
      if (d2[i] > best) {
        best = d2[i];
        next = i;
      }
    }
    if (next < 0) break;   // every point sits on a chosen centre
    chosen.push_back(next);
  }
  return chosen;
}

// The affine directions the centres span: principal axes whose extent is not negligible.
// Coplanar centres (a flat patch) leave the gradient along the normal undetermined; it is set to
// zero rather than making the system singular.
Eigen::MatrixXd spanned_axes(const std::vector<Vec3>& centres, const Vec3& origin, double length) {
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& c : centres) covariance += (c - origin) * (c - origin).transpose();
  covariance /= double(centres.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  std::vector<Vec3> axes;
  for (int k = 2; k >= 0; --k)
    if (eigen.eigenvalues()[k] > 1e-16 * length * length) axes.push_back(eigen.eigenvectors().col(k));
  Eigen::MatrixXd out(3, axes.size());
  for (size_t k = 0; k < axes.size(); ++k) out.col(k) = axes[k];
  return out;
}

void check_points(const std::vector<Vec3>& points, const char* what) {
  for (size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite())
      throw std::invalid_argument(std::string("carry_displacement: ") + what + " " + std::to_string(i) + " is not finite");
}

}  // namespace

std::vector<Vec3> carry_displacement(const std::vector<Vec3>& sources, const std::vector<Vec3>& displacement,
                                     const std::vector<Vec3>& points, const CarryOptions& options) {
  if (sources.empty()) throw std::invalid_argument("carry_displacement: no source points");
  if (displacement.size() != sources.size())
    throw std::invalid_argument("carry_displacement: " + std::to_string(sources.size()) + " sources but " +
                                std::to_string(displacement.size()) + " displacements");
  if (options.max_centres < 1) throw std::invalid_argument("carry_displacement: max_centres must be at least 1");
  if (!(options.regularisation >= 0) || !std::isfinite(options.regularisation))
    throw std::invalid_argument("carry_displacement: regularisation must be a finite number >= 0");
  check_points(sources, "source");
  check_points(displacement, "displacement");
  check_points(points, "point");

  const std::vector<int> pick = farthest_points(sources, options.max_centres);
  const int m = int(pick.size());
  std::vector<Vec3> centre(m);
  Eigen::MatrixXd values(m, 3);
  for (int i = 0; i < m; ++i) {
    centre[i] = sources[pick[i]];
    values.row(i) = displacement[pick[i]].transpose();
  }
  // Centred and scaled coordinates: kernel entries of order 1, a well-conditioned system.
  Vec3 origin = Vec3::Zero();
  for (const auto& c : centre) origin += c;
  origin /= m;
  double length = 0;
  for (const auto& c : centre) length += (c - origin).squaredNorm();
  length = std::sqrt(length / m);
  if (!(length > 0)) length = 1;   // a single centre (or all at one place): a constant field
  const Eigen::MatrixXd axes = spanned_axes(centre, origin, length);
  const int q = 1 + int(axes.cols());
  auto local = [&](const Vec3& x) -> Vec3 { return (x - origin) / length; };

  // The spline f(x) = Σ w_i |x − c_i| + a_0 + Σ_k a_k (e_k · x) with Σ w_i = 0, Σ w_i (e_k · c_i) = 0,
  // and f(c_i) − λ w_i = d_i. With φ(r) = r the kernel matrix K is conditionally *negative*
  // definite (−r is the biharmonic Green's function in 3D), so smoothing subtracts λ: the saddle
  // system [[K − λI, P], [Pᵀ, 0]] is symmetric indefinite, solved by LU with partial pivoting.
  const int size = m + q;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(size, size);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(size, 3);
  std::vector<Vec3> u(m);
  for (int i = 0; i < m; ++i) u[i] = local(centre[i]);
  double mean_k = 0;
  for (int i = 0; i < m; ++i)
    for (int j = i + 1; j < m; ++j) {
      a(i, j) = a(j, i) = (u[i] - u[j]).norm();
      mean_k += a(i, j);
    }
  if (m > 1) mean_k /= 0.5 * m * (m - 1);
  const double lambda = options.regularisation * std::max(mean_k, 1.0);
  for (int i = 0; i < m; ++i) {
    a(i, i) = -lambda;
    a(i, m) = a(m, i) = 1;
    for (int k = 1; k < q; ++k) a(i, m + k) = a(m + k, i) = axes.col(k - 1).dot(u[i]);
  }
  rhs.topRows(m) = values;
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(a);
  Eigen::MatrixXd coefficients = lu.solve(rhs);
  // The residual of the solve, refined once when rounding left more than a trace of it.
  const double scale = std::max(rhs.norm(), std::numeric_limits<double>::min());
  Eigen::MatrixXd residual = rhs - a * coefficients;
  if (residual.norm() > 1e-12 * scale) {
    coefficients += lu.solve(residual);
    residual = rhs - a * coefficients;
  }
  if (!coefficients.allFinite() || residual.norm() > 1e-6 * scale)
    throw std::runtime_error("carry_displacement: the spline system is singular (relative residual " +
                             std::to_string(residual.norm() / scale) + ")");

  // Evaluation, split over threads by point ranges (each point independent: the same bits for
  // any thread count).
  std::vector<Vec3> out(points.size());
  const Eigen::MatrixXd w = coefficients.topRows(m);
  const Eigen::MatrixXd affine = coefficients.bottomRows(q);
  auto evaluate = [&](size_t begin, size_t end) {
    for (size_t p = begin; p < end; ++p) {
      const Vec3 x = local(points[p]);
      Eigen::RowVector3d f = affine.row(0);
      for (int k = 1; k < q; ++k) f += axes.col(k - 1).dot(x) * affine.row(k);
      for (int i = 0; i < m; ++i) f += (x - u[i]).norm() * w.row(i);
      out[p] = f.transpose();
    }
  };
  const size_t work = points.size() * size_t(m);
  const unsigned hardware = std::max(1u, std::thread::hardware_concurrency());
  const size_t threads = work < 2'000'000 ? 1 : std::min<size_t>(hardware, points.size());
  // Slice t of the points to thread t; a slice whose thread cannot be started is done here.
  std::vector<std::thread> pool;
  std::size_t started = 1;
  try {
    for (; started < threads; ++started)
      pool.emplace_back(evaluate, points.size() * started / threads, points.size() * (started + 1) / threads);
  } catch (const std::system_error&) {
  }
  evaluate(0, points.size() / threads);
  if (started < threads) evaluate(points.size() * started / threads, points.size());
  for (auto& t : pool) t.join();
  return out;
}

}  // namespace phrenic::registration
