#include "sim/step.hpp"

#include <cmath>
#include <sstream>

#include "sim/implicit.hpp"
#include "sim/sanity.hpp"
#include "sim/shape_memory.hpp"
#include "sim/volume.hpp"

namespace phrenic::sim {

namespace {

// Shape memory: k (P_minE − P) on P, its reaction on the neighbours (sim/shape_memory.hpp).
void shape_memory_forces(const Model& m, const std::vector<Vec3>& x, std::vector<Vec3>& f) {
  const auto& sm = m.shape;
  std::vector<const Vec3*> nbr;
  std::vector<Vec3> reaction;
  for (size_t e = 0; e < sm.size(); ++e) {
    const int p = sm.particle[e];
    const int begin = sm.offset[e], count = sm.offset[e + 1] - begin;
    nbr.resize(count);
    reaction.resize(count);
    for (int i = 0; i < count; ++i) nbr[i] = &x[sm.neighbours[begin + i]];
    LocalFrame frame;
    const bool full = sm.full_frame[e] && neighbourhood_frame(nbr.data(), count, sm.ref[e], frame);
    const Vec3 target = full ? shape_target(frame, sm.local[e])
                             : distance_target(neighbourhood_centre(nbr.data(), count), x[p], sm.gamma0[e]);
    const Vec3 force = sm.k[e] * (target - x[p]);
    f[p] += force;
    if (full && sm.gradient_reactions) {
      frame_reactions(nbr.data(), count, sm.ref[e], frame, sm.local[e], force, reaction.data());
      for (int i = 0; i < count; ++i) f[sm.neighbours[begin + i]] += reaction[i];
    } else {
      const Vec3 share = force / count;
      for (int i = 0; i < count; ++i) f[sm.neighbours[begin + i]] -= share;
    }
  }
}

// Muscle fibres: A s k (P_j − P_i) on i, the opposite on j.
void fibre_forces(const Model& m, const std::vector<Vec3>& x, double a, std::vector<Vec3>& f) {
  const auto& fb = m.fibres;
  for (size_t e = 0; e < fb.size(); ++e) {
    const int i = fb.ends[e][0], j = fb.ends[e][1];
    const Vec3 force = (a * fb.scale[e] * fb.k[e]) * (x[j] - x[i]);
    f[i] += force;
    f[j] -= force;
  }
}

// Pressure in the cavities, p = pressure A − elastance (V − V0), on their surfaces: f = p ∂V/∂x.
void pressure_forces(const Model& m, const std::vector<Vec3>& x, double a, std::vector<Vec3>& f) {
  for (const auto& v : m.volumes) {
    if (v.elastance == 0 && v.pressure == 0) continue;
    const double pressure = v.pressure * a - v.elastance * (volume_of(m, v, x) - v.rest);
    add_volume_gradient(m, v, x, pressure, f);
  }
}

// Gravity, focal forces and accelerations.
void external_forces(const Model& m, const std::vector<Vec3>& x, double t, std::vector<Vec3>& f) {
  if (!m.gravity.isZero())
    for (int p = 0; p < m.n; ++p) f[p] += m.mass[p] * m.gravity;
  for (const auto& load : m.focal) {
    Vec3 dir = load.direction;
    if (load.toward >= 0) {
      const Vec3 d = x[load.toward] - x[load.particle];
      const double len = d.norm();
      dir = len > 0 ? Vec3(d / len) : Vec3::Zero();
    }
    const double value = m.tables[load.table].at(t);
    f[load.particle] += (load.acceleration ? m.mass[load.particle] : 1.0) * value * dir;
  }
}


}  // namespace

double internal_energy(const Model& m, const std::vector<Vec3>& x, double a) {
  double e = 0;
  const auto& sm = m.shape;
  std::vector<const Vec3*> nbr;
  for (size_t i = 0; i < sm.size(); ++i) {
    const int p = sm.particle[i];
    const int begin = sm.offset[i], count = sm.offset[i + 1] - begin;
    nbr.resize(count);
    for (int j = 0; j < count; ++j) nbr[j] = &x[sm.neighbours[begin + j]];
    LocalFrame frame;
    if (sm.full_frame[i] && neighbourhood_frame(nbr.data(), count, sm.ref[i], frame)) {
      e += 0.5 * sm.k[i] * (x[p] - shape_target(frame, sm.local[i])).squaredNorm();
    } else {
      const double stretch = (x[p] - neighbourhood_centre(nbr.data(), count)).norm() - sm.gamma0[i];
      e += 0.5 * sm.k[i] * stretch * stretch;
    }
  }
  for (const auto& t : m.membrane) e += membrane_energy(t, x);
  for (size_t f = 0; f < m.fibres.size(); ++f)
    e += 0.5 * a * m.fibres.scale[f] * m.fibres.k[f] * (x[m.fibres.ends[f][1]] - x[m.fibres.ends[f][0]]).squaredNorm();
  return e;
}

double kinetic_energy(const Model& m, const std::vector<Vec3>& v) {
  double e = 0;
  for (int p : m.active) e += 0.5 * m.mass[p] * v[p].squaredNorm();
  return e;
}

void internal_forces(const Model& m, const std::vector<Vec3>& x, double a, std::vector<Vec3>& f) {
  for (auto& v : f) v.setZero();
  shape_memory_forces(m, x, f);
  for (const auto& t : m.membrane) add_membrane_forces(t, x, f);
  if (a != 0) fibre_forces(m, x, a, f);
}

void position_forces(const Model& m, const std::vector<Vec3>& x, double a, std::vector<Vec3>& f) {
  internal_forces(m, x, a, f);
  pressure_forces(m, x, a, f);
}

void total_forces(const Model& m, const std::vector<Vec3>& x, double t, std::vector<Vec3>& f) {
  position_forces(m, x, m.activation.at(t), f);
  external_forces(m, x, t, f);
}

void apply_boundary_conditions(const Model& m, double t, std::vector<Vec3>& x, bool all) {
  for (const auto& c : all ? m.imposed : m.moving_imposed)
    x[c.particle][c.axis] = m.rest[c.particle][c.axis] + m.tables[c.table].at(t) * c.amount;
}

bool project_volumes(const Model& m, double t, std::vector<Vec3>& x, std::vector<Vec3>& scratch,
                     std::string& why) {
  // Each projection is exact for its own volume; volumes that share particles disturb each other,
  // so sweep until every one held before its projection (a single volume needs one pass).
  constexpr double kTolerance = 1e-13;
  constexpr int kSweeps = 20;
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    double worst = 0;
    for (const auto& v : m.volumes) {
      if (!v.constrained) continue;
      const double target = v.rest * (v.rest_scale ? v.rest_scale->at(t) : 1.0);
      double before = 0;
      if (!project_volume(x, v.triangles, m.projection_weight, v.particles, target, scratch, before)) {
        bool movable = false;
        for (int p : v.particles) movable = movable || !m.projection_weight[p].isZero();
        std::ostringstream out;
        out << "volume '" << v.name << "' cannot be kept at " << target << " mm3 (it is " << before << " mm3): "
            << (movable ? "no step along its gradient reaches it (the cubic has no real root)"
                        : "none of its particles can move (all are held)");
        why = out.str();
        return false;
      }
      worst = std::max(worst, std::abs(before - target) / target);
    }
    if (worst <= kTolerance || m.constrained_count == 1) return true;
  }
  return true;   // converged to round-off; the residual is reported by the monitors
}

namespace {

// The first active particle with a non-finite position or velocity, or -1.
int first_non_finite(const Model& m, const State& s) {
  for (int p : m.active)
    if (!s.x[p].allFinite() || !s.v[p].allFinite()) return p;
  return -1;
}

// Puts the state back where the step started, so that a failed step leaves the last good one.
void roll_back(const Model& m, State& s, double t) {
  for (int p : m.active) {
    s.x[p] = s.start_x[p];
    s.v[p] = s.start_v[p];
  }
  s.t = t;
}

// A substep that failed: why, and what code the step reports.
struct SubstepFailure {
  Status::Code code = Status::Code::Ok;
  std::string message;
};

constexpr int kMaxSplits = 6;   // an implicit substep whose Newton fails is halved, at most 2⁶-fold

// One substep of length h: integration, constraints, velocities, the finite check. An implicit
// substep whose Newton iteration does not converge is done as two of h/2 instead.
SubstepFailure substep(const Model& m, State& s, double h, int splits) {
  SubstepFailure failure;
  for (int p : m.active) s.previous[p] = s.x[p];
  if (m.integrator_type == IntegratorType::ImplicitEuler) {
    // 1–2. backward Euler: the velocities at the end of the substep, and their positions
    std::vector<Vec3> v_start;
    if (splits < kMaxSplits) v_start = s.v;
    if (!implicit_substep(m, s, h, failure.message)) {
      if (splits == kMaxSplits) {
        // say what the state was doing where Newton gave up: a fold is the usual cause
        if (const Status sane = check_sane(m, s); !sane.ok()) failure.message += "; at its last iterate, " + sane.message;
        return {Status::Code::SolverFailed, failure.message};
      }
      for (int p : m.active) {
        s.x[p] = s.previous[p];
        s.v[p] = v_start[p];
      }
      ++s.splits;
      if (SubstepFailure first = substep(m, s, h / 2, splits + 1); first.code != Status::Code::Ok) return first;
      return substep(m, s, h / 2, splits + 1);
    }
  } else {
    // 1. forces at the current positions
    total_forces(m, s.x, s.t, s.force);
    // 2. semi-implicit Euler: velocities (damping taken implicitly), then predicted positions
    const double damping = 1 / (1 + m.integrator.damping * h);
    for (int p : m.active) {
      s.v[p] = (s.v[p] + h * m.inv_mass[p] * s.force[p]) * damping;
      s.x[p] += h * s.v[p].cwiseProduct(m.free_axes[p]);
    }
  }
  s.t += h;
  // 3. constraints: boundary conditions, then volumes
  apply_boundary_conditions(m, s.t, s.x, false);
  if (m.any_constrained && !project_volumes(m, s.t, s.x, s.scratch, failure.message))
    return {Status::Code::VolumeFailed, failure.message};
  // 4. velocities that agree with where the constraints put the particles
  for (int p : m.active) s.v[p] = (s.x[p] - s.previous[p]) / h;
  // 5. no non-finite value goes further than the substep that made it
  if (const int bad = first_non_finite(m, s); bad >= 0) {
    std::ostringstream out;
    out << "non-finite position or velocity of particle id " << m.ids[bad] << " at t = " << s.t << " s";
    return {Status::Code::NonFinite, out.str()};
  }
  return failure;
}

}  // namespace

Status step(const Model& m, State& s) {
  const double h = m.integrator.time_step / m.substeps;
  const double t0 = s.t;
  for (int p : m.active) {
    s.start_x[p] = s.x[p];
    s.start_v[p] = s.v[p];
  }
  Status status;
  for (int sub = 0; sub < m.substeps; ++sub) {
    const SubstepFailure failure = substep(m, s, h, 0);
    if (failure.code != Status::Code::Ok) {
      roll_back(m, s, t0);
      return {failure.code, failure.message};
    }
  }
  ++s.step;

  // 6. divergence: particles flung away, energy out of all proportion
  double worst_displacement = 0;
  for (int p : m.active) worst_displacement = std::max(worst_displacement, (s.x[p] - m.rest[p]).norm());
  const double speed_limit = 10 * m.size * std::max(m.omega_max, 1 / m.integrator.time_step);
  const double energy_limit = 0.5 * speed_limit * speed_limit;
  if (worst_displacement > 2 * m.size || kinetic_energy(m, s.v) > energy_limit * m.total_mass) {
    std::ostringstream out;
    out << "the simulation diverged at t = " << s.t << " s (largest displacement " << worst_displacement
        << " mm for a model " << m.size << " mm across): lower time_step or the stiffnesses";
    status = {Status::Code::Diverged, out.str()};
  }
  return status;
}

}  // namespace phrenic::sim
