// Stability of the explicit integration, estimated when a scene is compiled.
#pragma once
#include "sim/model.hpp"

namespace phrenic::sim {

// Largest natural frequency ω (1/s) of the linearised forces about x at activation a, by power
// iteration on M⁻¹ ∂F/∂x (position_forces) over the free axes, with finite-difference products.
// The explicit substep must stay below 2/ω. The start vector is drawn from std::mt19937 seeded
// with kOmegaMaxSeed (summary.json names it).
constexpr unsigned kOmegaMaxSeed = 12345;
double estimate_omega_max(const Model& model, const std::vector<Vec3>& x, double a);

// Shape memory shares its reaction equally among the neighbours: momentum is conserved but the
// forces are not the gradient of an energy, so J = M⁻¹ ∂F/∂x is not symmetric and can have
// complex eigenvalues μ = −a ± ib. With damping c (s² + c s − μ = 0) such a mode grows unless
// c ≥ |b|/√a; a real μ > 0 grows whatever the damping. check_flutter() computes J densely (by
// finite differences) and its eigenvalues, for models with at most max_axes free axes.
struct FlutterCheck {
  bool checked = false;          // false: the model has more than max_axes free axes
  int axes = 0;                  // free axes
  double growth_rate = 0;        // 1/s, the fastest mode's growth with the model's damping
  double worst_real = 0, worst_imag = 0;   // that mode's eigenvalue μ (1/s²)
  double required_damping = 0;   // 1/s, the damping that would hold that mode (inf: none can)
  bool statically_unstable = false;        // that mode has Re μ ≥ 0
};
FlutterCheck check_flutter(const Model& model, const std::vector<Vec3>& x, double a, int max_axes);

}  // namespace phrenic::sim
