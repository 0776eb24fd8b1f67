// Backward (implicit) Euler, for scenes whose explicit step would be tiny (docs/model.md).
//
// A substep of length h solves, for the velocities v at its end,
//   r(v) = M ((1 + c h) v − v₀) − h F(x₀ + h v, t + h) = 0        (c the damping rate)
// by Newton's method. Each Newton system (M (1 + c h) − h² ∂F/∂x) δ = −r is solved by
// conjugate gradients, with ∂F/∂x·w from a forward difference of the forces, preconditioned by
// P = M (1 + c h) + h² H₀: H₀ the Gauss–Newton Hessian of shape memory at rest (3×3 blocks), the
// membranes' rest stiffness and the fibres at their strongest, factored once at compile in single
// precision. Stable at any h when the forces derive from
// an energy (the matrix is then symmetric), so it needs gradient reactions.
// Constrained volumes are part of each Newton system: δ meets the linearised volumes, h ∇Vᵀδ =
// V_target − V, by a particular solution plus projected conjugate gradients in their null space,
// so the projection after the step only removes the linearisation's remainder. (Projecting after
// an unconstrained solve settles off the constrained equilibrium once h² K outweighs M.)
#pragma once
#include <memory>
#include <string>

#include "sim/model.hpp"

namespace phrenic::sim {

// The factored preconditioner for substep h; CompileError when it cannot be factored.
std::shared_ptr<const ImplicitSolver> build_implicit_solver(const Model& model, double h);

// One substep from s.x, s.v at s.t: leaves x₀ + h v in s.x and v in s.v (imposed axes set to their
// values at t + h, constraints not yet applied). False, with why, when Newton does not converge.
bool implicit_substep(const Model& model, State& s, double h, std::string& why);

}  // namespace phrenic::sim
