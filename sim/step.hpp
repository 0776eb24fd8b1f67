// The simulation step: forces, integration, constraints, checks (DESIGN §2, §5).
#pragma once
#include "sim/model.hpp"
#include <string>

namespace phrenic::sim {

// What a step reports. The step never throws: it detects non-finite values, divergence and
// failed volume projections, stops, and says why. (Unphysical comes from check_sane, sim/sanity.hpp.)
struct Status {
  enum class Code { Ok, NonFinite, Diverged, VolumeFailed, SolverFailed, Unphysical } code = Code::Ok;
  std::string message;
  bool ok() const { return code == Code::Ok; }
};

// Internal forces only (shape memory with its reactions, membranes, muscle fibres at activation a).
void internal_forces(const Model& model, const std::vector<Vec3>& x, double a,
                     std::vector<Vec3>& f);

// The energy of the internal forces: Σ ½ k |P − P_minE|² (distance memory:
// ½ k (|P − G| − γ0)²) + the membranes' + Σ ½ A s k_muscle |P_j − P_i|². internal_forces = −∂E/∂x exactly when
// the reactions are the gradient's (Reactions::Gradient); with equal shares they are not.
double internal_energy(const Model& model, const std::vector<Vec3>& x, double a);

// Internal forces plus the cavities' pressure at activation a: the forces that depend on positions.
void position_forces(const Model& model, const std::vector<Vec3>& x, double a,
                     std::vector<Vec3>& f);

// Every force at time t: internal forces, gravity, focal forces and accelerations (as m a).
void total_forces(const Model& model, const std::vector<Vec3>& x, double t,
                  std::vector<Vec3>& f);

// Sets the imposed axes of x to their prescribed values at time t: all of them, or only those
// whose prescribed value changes over time (the held ones never move).
void apply_boundary_conditions(const Model& model, double t, std::vector<Vec3>& x, bool all);

// Projects every constrained volume onto its rest volume (times its control at t), sweeping
// until all hold to a relative 1e-13 (they may share particles). False if a projection fails.
bool project_volumes(const Model& model, double t, std::vector<Vec3>& x,
                     std::vector<Vec3>& scratch, std::string& why);

// Σ ½ m |v|² (held particles do not move and count nothing).
double kinetic_energy(const Model& model, const std::vector<Vec3>& v);

// Advances the state by one time_step, in model.substeps substeps, with the integrator compile chose.
Status step(const Model& model, State& state);

}  // namespace phrenic::sim
