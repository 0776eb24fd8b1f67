#include "sim/volume.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace phrenic::sim {

Vec3 reference_point(const std::vector<Vec3>& x, const Triangles& tris) {
  Vec3 sum = Vec3::Zero();
  for (const auto& t : tris) sum += x[t[0]] + x[t[1]] + x[t[2]];
  return tris.empty() ? sum : Vec3(sum / (3.0 * tris.size()));
}

double plane_capped_volume(const std::vector<Vec3>& x, const Triangles& tris, const Vec3& s,
                           double top) {
  double v = 0;
  for (const auto& t : tris) {
    const Vec3 area = 0.5 * (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]);
    const double height = top - s.dot(x[t[0]] + x[t[1]] + x[t[2]]) / 3;
    v += height * s.dot(area);
  }
  return v;
}

void plane_capped_gradient(const std::vector<Vec3>& x, const Triangles& tris, const Vec3& s,
                           double top, double scale, std::vector<Vec3>& grad) {
  // d[h (s·A)] = (s·A) dh + h d(s·A), with dh/dx_a = −s/3 and d(s·A)/da = ½ s × (c − b).
  for (const auto& t : tris) {
    const Vec3 &a = x[t[0]], &b = x[t[1]], &c = x[t[2]];
    const double projected = 0.5 * s.dot((b - a).cross(c - a));
    const double height = top - s.dot(a + b + c) / 3;
    const Vec3 common = -(projected / 3) * s;
    grad[t[0]] += scale * (common + 0.5 * height * s.cross(c - b));
    grad[t[1]] += scale * (common + 0.5 * height * s.cross(a - c));
    grad[t[2]] += scale * (common + 0.5 * height * s.cross(b - a));
  }
}

void volume_gradient(const std::vector<Vec3>& x, const Triangles& tris, const Vec3& o,
                     std::vector<Vec3>& grad, double scale) {
  const double s = scale / 6;
  for (const auto& t : tris) {
    const Vec3 a = x[t[0]] - o, b = x[t[1]] - o, c = x[t[2]] - o;
    grad[t[0]] += s * b.cross(c);
    grad[t[1]] += s * c.cross(a);
    grad[t[2]] += s * a.cross(b);
  }
}

std::array<double, 4> volume_cubic(const std::vector<Vec3>& x, const std::vector<Vec3>& g,
                                   const Triangles& tris, const Vec3& o) {
  // det[a + λ ga, b + λ gb, c + λ gc] expanded in powers of λ, triangle by triangle.
  std::array<double, 4> c{0, 0, 0, 0};
  for (const auto& t : tris) {
    const Vec3 a = x[t[0]] - o, b = x[t[1]] - o, cc = x[t[2]] - o;
    const Vec3& ga = g[t[0]];
    const Vec3& gb = g[t[1]];
    const Vec3& gc = g[t[2]];
    const Vec3 bxc = b.cross(cc), cxa = cc.cross(a), axb = a.cross(b);
    const Vec3 gaxgb = ga.cross(gb), gbxgc = gb.cross(gc), gcxga = gc.cross(ga);
    c[0] += a.dot(bxc);
    c[1] += ga.dot(bxc) + gb.dot(cxa) + gc.dot(axb);
    c[2] += cc.dot(gaxgb) + a.dot(gbxgc) + b.dot(gcxga);
    c[3] += ga.dot(gbxgc);
  }
  for (double& v : c) v /= 6.0;
  return c;
}

namespace {

// Newton's method on the cubic from a starting guess; a few steps polish a closed-form root.
// A step is kept only when it lowers the residual (near a double root f' vanishes and a full
// step would throw the root away).
double polish_root(const std::array<double, 4>& c, double r) {
  auto f = [&](double x) { return ((c[3] * x + c[2]) * x + c[1]) * x + c[0]; };
  double fr = f(r);
  for (int it = 0; it < 8 && fr != 0; ++it) {
    const double df = (3 * c[3] * r + 2 * c[2]) * r + c[1];
    if (df == 0) break;
    const double next = r - fr / df;
    const double fnext = f(next);
    if (!(std::abs(fnext) < std::abs(fr))) break;
    r = next;
    fr = fnext;
  }
  return r;
}

// Real roots of c0 + c1 λ + c2 λ² + c3 λ³ (degree dropping when leading terms vanish).
std::vector<double> real_roots(const std::array<double, 4>& c) {
  const double scale = std::max({std::abs(c[1]), std::abs(c[2]), std::abs(c[3])});
  std::vector<double> roots;
  if (scale == 0) return roots;
  const double eps = 1e-14;
  if (std::abs(c[3]) <= eps * scale && std::abs(c[2]) <= eps * scale) {
    roots.push_back(-c[0] / c[1]);
  } else if (std::abs(c[3]) <= eps * scale) {
    // quadratic c2 λ² + c1 λ + c0, in the cancellation-free form
    const double disc = c[1] * c[1] - 4 * c[2] * c[0];
    if (disc < 0) return roots;
    const double q = -0.5 * (c[1] + std::copysign(std::sqrt(disc), c[1]));
    if (q != 0) roots.push_back(c[0] / q);
    roots.push_back(q / c[2]);
  } else {
    // monic cubic λ³ + a λ² + b λ + d by the trigonometric / Cardano formulas
    const double a = c[2] / c[3], b = c[1] / c[3], d = c[0] / c[3];
    const double q = (a * a - 3 * b) / 9;
    const double r = (2 * a * a * a - 9 * a * b + 27 * d) / 54;
    const double q3 = q * q * q;
    if (r * r < q3) {
      const double theta = std::acos(std::clamp(r / std::sqrt(q3), -1.0, 1.0));
      const double s = -2 * std::sqrt(q);
      const double pi = 3.14159265358979323846;
      roots.push_back(s * std::cos(theta / 3) - a / 3);
      roots.push_back(s * std::cos((theta + 2 * pi) / 3) - a / 3);
      roots.push_back(s * std::cos((theta - 2 * pi) / 3) - a / 3);
    } else {
      const double big = -std::copysign(std::cbrt(std::abs(r) + std::sqrt(r * r - q3)), r);
      const double small = big == 0 ? 0 : q / big;
      roots.push_back(big + small - a / 3);
      // At (or within rounding of) a double root the formula keeps only the simple root: the
      // double one sits at a critical point, a root of 3 c3 λ² + 2 c2 λ + c1 (solved without
      // cancellation), where the cubic touches zero.
      const double disc = 4 * c[2] * c[2] - 12 * c[3] * c[1];
      if (disc >= 0) {
        const double qd = -0.5 * (2 * c[2] + std::copysign(std::sqrt(disc), c[2]));
        std::vector<double> critical;
        if (qd != 0) critical = {qd / (3 * c[3]), c[1] / qd};
        for (double x : critical) {
          const double f = ((c[3] * x + c[2]) * x + c[1]) * x + c[0];
          const double size = std::abs(c[3] * x * x * x) + std::abs(c[2] * x * x) + std::abs(c[1] * x) + std::abs(c[0]);
          if (std::abs(f) <= 1e-12 * size) roots.push_back(x);
        }
      }
    }
  }
  for (double& x : roots) x = polish_root(c, x);
  return roots;
}

}  // namespace

bool cubic_root_nearest_zero(const std::array<double, 4>& c, double& root) {
  if (c[0] == 0) {
    root = 0;
    return true;
  }
  bool found = false;
  for (double r : real_roots(c)) {
    if (!std::isfinite(r)) continue;
    if (!found || std::abs(r) < std::abs(root)) root = r;
    found = true;
  }
  return found;
}

namespace {
constexpr double kAtTarget = 1e-13;   // relative volume error a projection leaves alone (what project_volumes asks)
}  // namespace

bool project_volume(std::vector<Vec3>& x, const Triangles& tris, const std::vector<Vec3>& weights,
                    const std::vector<int>& particles, double target, std::vector<Vec3>& g,
                    double& before) {
  // The cubic's coefficients in three passes, sharing work (volume_cubic() is the plain
  // expansion the tests compare this with): c0 and ∂V/∂x per triangle; c1 = Σ g·∂V/∂x per
  // particle; c2 and c3 per triangle.
  Vec3 o = Vec3::Zero();
  for (int p : particles) {
    o += x[p];
    g[p].setZero();
  }
  o /= double(particles.size());
  double c0 = 0;
  for (const auto& t : tris) {
    const Vec3 a = x[t[0]] - o, b = x[t[1]] - o, c = x[t[2]] - o;
    const Vec3 bxc = b.cross(c);
    c0 += a.dot(bxc);
    g[t[0]] += bxc;
    g[t[1]] += c.cross(a);
    g[t[2]] += a.cross(b);
  }
  before = c0 / 6;
  // already at the target to round-off: a projection would only add round-off of its own
  if (std::abs(before - target) <= kAtTarget * std::abs(target)) return true;
  double c1 = 0;
  for (int p : particles) {
    const Vec3 grad = g[p] / 6.0;
    g[p] = grad.cwiseProduct(weights[p]);
    c1 += g[p].dot(grad);
  }
  double c2 = 0, c3 = 0;
  for (const auto& t : tris) {
    const Vec3 &ga = g[t[0]], &gb = g[t[1]], &gc = g[t[2]];
    const Vec3 gbxgc = gb.cross(gc);
    c2 += (x[t[2]] - o).dot(ga.cross(gb)) + (x[t[0]] - o).dot(gbxgc) + (x[t[1]] - o).dot(gc.cross(ga));
    c3 += ga.dot(gbxgc);
  }
  const std::array<double, 4> c{before - target, c1, c2 / 6, c3 / 6};
  double lambda = 0;
  if (!cubic_root_nearest_zero(c, lambda)) return false;
  for (int p : particles) x[p] += lambda * g[p];
  return true;
}

}  // namespace phrenic::sim
