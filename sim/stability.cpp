#include "sim/stability.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <complex>
#include <random>

#include "sim/step.hpp"

namespace phrenic::sim {

double estimate_omega_max(const Model& m, const std::vector<Vec3>& x0, double a) {
  // Power iteration on M⁻¹ J over free axes, J v by central differences.
  std::vector<Vec3> v(m.n, Vec3::Zero()), xp(x0), xm(x0), fp(m.n), fm(m.n);
  std::mt19937 rng(kOmegaMaxSeed);
  std::uniform_real_distribution<double> uni(-1, 1);
  double norm = 0;
  for (int p = 0; p < m.n; ++p) {
    if (m.inv_mass[p] == 0) continue;
    v[p] = Vec3(uni(rng), uni(rng), uni(rng)).cwiseProduct(m.free_axes[p]);
    norm += v[p].squaredNorm();
  }
  if (norm == 0) return 0;
  norm = std::sqrt(norm);
  for (auto& e : v) e /= norm;
  double lambda = 0;
  const double eps = 1e-6 * m.size;
  for (int it = 0; it < 60; ++it) {
    for (int p = 0; p < m.n; ++p) {
      xp[p] = x0[p] + eps * v[p];
      xm[p] = x0[p] - eps * v[p];
    }
    position_forces(m, xp, a, fp);
    position_forces(m, xm, a, fm);
    double w2 = 0;
    for (int p = 0; p < m.n; ++p) {
      v[p] = ((fp[p] - fm[p]) / (2 * eps) * m.inv_mass[p]).cwiseProduct(m.free_axes[p]);
      w2 += v[p].squaredNorm();
    }
    const double w = std::sqrt(w2);
    if (!(w > 0)) break;
    lambda = std::max(lambda, w);
    for (auto& e : v) e /= w;
  }
  return std::sqrt(lambda);
}


FlutterCheck check_flutter(const Model& m, const std::vector<Vec3>& x0, double a, int max_axes) {
  FlutterCheck out;
  // The free axes of the moving particles are the unknowns.
  std::vector<std::pair<int, int>> axes;
  for (int p = 0; p < m.n; ++p)
    if (m.inv_mass[p] > 0)
      for (int k = 0; k < 3; ++k)
        if (m.free_axes[p][k] != 0) axes.push_back({p, k});
  out.axes = int(axes.size());
  if (axes.empty() || out.axes > max_axes) return out;
  out.checked = true;

  // J by central differences, one column per free axis.
  const int n = out.axes;
  Eigen::MatrixXd J(n, n);
  std::vector<Vec3> x(x0), fp(m.n), fm(m.n);
  const double eps = 1e-6 * m.size;
  for (int col = 0; col < n; ++col) {
    const auto [p, k] = axes[col];
    x[p][k] = x0[p][k] + eps;
    position_forces(m, x, a, fp);
    x[p][k] = x0[p][k] - eps;
    position_forces(m, x, a, fm);
    x[p][k] = x0[p][k];
    for (int row = 0; row < n; ++row) {
      const auto [q, l] = axes[row];
      J(row, col) = (fp[q][l] - fm[q][l]) / (2 * eps) * m.inv_mass[q];
    }
  }
  const Eigen::VectorXcd mu = Eigen::EigenSolver<Eigen::MatrixXd>(J, false).eigenvalues();
  const double scale = mu.cwiseAbs().maxCoeff();
  const double c = m.integrator.damping;
  out.growth_rate = -kInf;
  for (const std::complex<double>& e : mu) {
    if (std::abs(e) <= 1e-9 * scale) continue;   // a free (zero-stiffness) mode: neutral
    // s² + c s − μ = 0: the faster of the two roots
    const std::complex<double> root = std::sqrt(std::complex<double>(c * c) + 4.0 * e);
    const double growth = 0.5 * (-c + root.real());
    // damping that holds the mode: |b|/√a for μ = −a ± ib, none for a real μ > 0
    const double needed = e.real() < 0 ? std::abs(e.imag()) / std::sqrt(-e.real()) : kInf;
    if (growth > out.growth_rate) {
      out.growth_rate = growth;
      out.worst_real = e.real();
      out.worst_imag = e.imag();
      out.statically_unstable = e.real() >= 0;
      out.required_damping = needed;
    }
  }
  if (!std::isfinite(out.growth_rate)) out.growth_rate = 0;
  return out;
}

}  // namespace phrenic::sim
