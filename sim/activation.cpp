#include <algorithm>

#include "sim/spec.hpp"

namespace phrenic::sim {

double Table::at(double t) const {
  if (points.empty()) return 0;
  if (t <= points.front()[0]) return points.front()[1];
  if (t >= points.back()[0]) return points.back()[1];
  const auto it = std::upper_bound(points.begin(), points.end(), t,
                                   [](double v, const std::array<double, 2>& p) { return v < p[0]; });
  const auto& b = *it;
  const auto& a = *(it - 1);
  const double s = (t - a[0]) / (b[0] - a[0]);
  return a[1] + s * (b[1] - a[1]);
}

double ActivationSpec::at(double t) const {
  if (table) return table->at(t);
  // The paper's profile: rise, fast fall, normal fall, rest.
  if (t <= 0) return 0;
  if (t < rise_s) return t / rise_s;
  t -= rise_s;
  if (t < fast_fall_s) return 1 - (1 - fast_fall_to) * t / fast_fall_s;
  t -= fast_fall_s;
  if (t < slow_fall_s) return fast_fall_to * (1 - t / slow_fall_s);
  return 0;
}

double ActivationSpec::end_inspiration() const {
  if (!table) return rise_s;
  double best_t = 0, best = -1;
  for (const auto& p : table->points)
    if (p[1] > best) {
      best = p[1];
      best_t = p[0];
    }
  return best_t;
}

}  // namespace phrenic::sim
