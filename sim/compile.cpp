// compile(): scene spec → immutable Model. Every check of the spec happens here, once, with a
// message that names the key or particle; the step itself never validates. The materials, shape
// memory, membranes and fibres are compiled in sim/compile_materials.cpp.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "sim/compile_parts.hpp"
#include "sim/geometry.hpp"
#include "sim/implicit.hpp"
#include "sim/refine.hpp"
#include "sim/model.hpp"
#include "sim/stability.hpp"
#include "sim/step.hpp"
#include "sim/volume.hpp"

namespace phrenic::sim {

namespace detail {

// Particles on an edge used by exactly one triangle of tris.
std::set<int> boundary_particles(const std::vector<Tri>& tris) {
  std::set<int> out;
  for (const auto& [edge, count] : mesh::edge_counts(tris))
    if (count == 1) out.insert({edge.first, edge.second});
  return out;
}

// Cleaned-up triangles of a component (no degenerate or repeated triangles).
std::vector<Tri> clean_triangles(const GeometrySpec::Component& c, std::vector<std::string>* notes) {
  std::vector<Tri> tris = c.triangles;
  const int dropped = mesh::drop_degenerate_and_duplicate(tris);
  if (dropped && notes)
    notes->push_back("component '" + c.name + "': dropped " + std::to_string(dropped) +
                     " degenerate or repeated triangles");
  return tris;
}

std::vector<int> resolve(const Index& index, const Selection& s, const std::string& where) {
  const GeometrySpec& g = index.geometry;
  std::set<int> chosen;
  std::vector<Tri> tris;
  if (s.components.empty() && s.ids.empty()) {
    for (int p = 0; p < int(g.positions.size()); ++p) chosen.insert(p);
    for (const auto& c : g.components) {
      auto t = clean_triangles(c, nullptr);
      tris.insert(tris.end(), t.begin(), t.end());
    }
  }
  for (const auto& name : s.components) {
    const auto& c = index.named(name, where);
    chosen.insert(c.particles.begin(), c.particles.end());
    for (const auto& t : c.triangles) chosen.insert(t.begin(), t.end());
    for (const auto& e : c.segments) chosen.insert(e.begin(), e.end());
    auto t = clean_triangles(c, nullptr);
    tris.insert(tris.end(), t.begin(), t.end());
  }
  if (!s.ids.empty()) {
    // ids name the source's particles; on a refined geometry they stand for the particles
    // between them too
    std::vector<char> picked(g.positions.size(), 0);
    for (int id : s.ids) picked[index.by_id(id, where)] = 1;
    close_over_parents(g, picked);
    for (int p = 0; p < int(picked.size()); ++p)
      if (picked[p]) chosen.insert(p);
  }
  if (s.boundary_only) {
    mesh::drop_degenerate_and_duplicate(tris);
    const std::set<int> rim = boundary_particles(tris);
    std::set<int> kept;
    for (int p : chosen)
      if (rim.count(p)) kept.insert(p);
    chosen = kept;
  }
  std::vector<int> out;
  for (int p : chosen) {
    const Vec3& x = g.positions[p];
    if ((x.array() >= s.min.array()).all() && (x.array() <= s.max.array()).all()) out.push_back(p);
  }
  return out;
}

}  // namespace detail

namespace {

using namespace detail;

void check_geometry(const GeometrySpec& g) {
  const size_t n = g.positions.size();
  if (n == 0) fail("geometry: no particles");
  if (g.ids.size() != n || g.masses.size() != n)
    fail("geometry: ", n, " positions but ", g.ids.size(), " ids and ", g.masses.size(), " masses");
  for (size_t p = 0; p < n; ++p)
    if (!g.positions[p].allFinite()) fail("geometry: particle id ", g.ids[p], " has a non-finite position");
  std::set<int> ids(g.ids.begin(), g.ids.end());
  if (ids.size() != n) fail("geometry: particle ids are not unique");
  auto in_range = [&](int p, const std::string& c) {
    if (p < 0 || size_t(p) >= n) fail("geometry: component '", c, "' refers to particle ", p, " of ", n);
  };
  for (const auto& c : g.components) {
    for (int p : c.particles) in_range(p, c.name);
    for (const auto& t : c.triangles) for (int p : t) in_range(p, c.name);
    for (const auto& s : c.segments) for (int p : s) in_range(p, c.name);
  }
}

void check_table(const Table& t, const std::string& where, double lo, double hi) {
  if (t.points.empty()) fail(where, ": a table needs at least one (t, value) point");
  for (size_t i = 0; i < t.points.size(); ++i) {
    const auto& p = t.points[i];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1])) fail(where, ": point ", i, " is not finite");
    if (i && !(p[0] > t.points[i - 1][0])) fail(where, ": times must increase (point ", i, ")");
    if (p[1] < lo || p[1] > hi) fail(where, ": value ", p[1], " at point ", i, " is outside [", lo, ", ", hi, "]");
  }
}

void check_parameters(const SceneSpec& s) {
  const auto& in = s.integrator;
  if (!(in.time_step > 0) || !std::isfinite(in.time_step)) fail("integrator.time_step: ", in.time_step, " is not > 0");
  if (!(in.duration >= 0) || !std::isfinite(in.duration)) fail("integrator.duration: ", in.duration, " is not >= 0");
  if (!(in.damping >= 0) || !std::isfinite(in.damping)) fail("integrator.damping: ", in.damping, " is not >= 0");
  if (!(in.safety > 0 && in.safety <= 1)) fail("integrator.safety: ", in.safety, " is not in (0, 1]");
  if (in.max_substeps < 1) fail("integrator.max_substeps: ", in.max_substeps, " is not >= 1");
  if (!s.gravity.allFinite()) fail("gravity: not finite");
  const auto& a = s.activation;
  if (a.table) check_table(*a.table, "activation.table", 0, 1);
  if (!(a.rise_s >= 0 && a.fast_fall_s >= 0 && a.slow_fall_s >= 0))
    fail("activation: durations must be >= 0");
  if (!(a.fast_fall_to >= 0 && a.fast_fall_to <= 1)) fail("activation.fast_fall_to: ", a.fast_fall_to, " is not in [0, 1]");
  if (a.end_inspiration() > in.duration + 1e-12)
    fail("integrator.duration: ", in.duration, " s ends before the end of inspiration (", a.end_inspiration(),
         " s), where the measures are taken");
  if (s.output.frame_every < 0 || s.output.monitor_every < 1)
    fail("output: frame_every must be >= 0 and monitor_every >= 1");
}

void compile_volumes(const SceneSpec& s, const Index& index, Model& m) {
  std::set<std::string> names;
  for (const auto& vs : s.volumes) {
    const std::string where = "volumes." + vs.name;
    if (!names.insert(vs.name).second) fail(where, ": given twice");
    if (vs.components.empty()) fail(where, ".components: empty");
    Model::Volume v;
    v.name = vs.name;
    v.constrained = vs.constrained;
    for (const auto& name : vs.components) {
      auto t = clean_triangles(index.named(name, where + ".components"), nullptr);
      v.triangles.insert(v.triangles.end(), t.begin(), t.end());
    }
    mesh::drop_degenerate_and_duplicate(v.triangles);
    if (!mesh::orient_consistently(v.triangles)) fail(where, ": the surface is not orientable");
    if (vs.cap_apex && vs.cap_plane) fail(where, ": give cap_apex or cap_plane, not both");
    if (vs.cap_plane) {
      if (vs.constrained) fail(where, ": a plane-capped volume can be monitored, not constrained");
      const int p = index.by_id(*vs.cap_plane, where + ".cap_plane");
      v.plane_cap = true;
      v.top = s.measures.superior.normalized().dot(m.rest[p]);
      m.notes.push_back("volume '" + vs.name + "': closed by walls along the superior axis up to the plane through particle id " + std::to_string(*vs.cap_plane));
    } else if (vs.cap_apex) {
      // Close every boundary loop with a fan of triangles to the apex particle.
      const int apex = index.by_id(*vs.cap_apex, where + ".cap_apex");
      std::vector<std::vector<int>> loops;
      if (!mesh::boundary_loops(v.triangles, loops)) fail(where, ": its boundary is not a set of simple loops, so it cannot be capped");
      for (const auto& loop : loops)
        for (size_t i = 0; i < loop.size(); ++i) {
          const int a = loop[i], b = loop[(i + 1) % loop.size()];
          if (a == apex || b == apex) fail(where, ".cap_apex: particle id ", *vs.cap_apex, " lies on the boundary it should cap");
          v.triangles.push_back({b, a, apex});
        }
      m.notes.push_back("volume '" + vs.name + "': closed " + std::to_string(loops.size()) + " boundary loop(s) with a fan to particle id " + std::to_string(*vs.cap_apex));
    }
    int open = 0, nonmanifold = 0;
    for (const auto& [edge, count] : mesh::edge_counts(v.triangles)) {
      open += count == 1;
      nonmanifold += count > 2;
    }
    if (nonmanifold || (open && !v.plane_cap))
      fail(where, ": the surface is not closed (", open, " boundary edges, ", nonmanifold, " non-manifold edges); add components, cap_apex or cap_plane");
    v.rest = volume_of(m, v, m.rest);
    if (v.rest < 0) {
      for (auto& t : v.triangles) std::swap(t[1], t[2]);
      v.rest = -v.rest;
    }
    if (!(v.rest > 0)) fail(where, ": zero volume");
    if (!(vs.elastance >= 0) || !std::isfinite(vs.elastance)) fail(where, ".elastance: ", vs.elastance, " is not >= 0");
    if (!std::isfinite(vs.pressure)) fail(where, ".pressure: not finite");
    if ((vs.elastance > 0 || vs.pressure != 0) && vs.constrained)
      fail(where, ": a constrained volume takes no pressure or elastance (its volume does not change)");
    v.elastance = vs.elastance;
    v.pressure = vs.pressure;
    std::set<int> used;
    for (const auto& t : v.triangles) used.insert(t.begin(), t.end());
    v.particles.assign(used.begin(), used.end());
    if (vs.rest_scale) {
      if (!vs.constrained) fail(where, ".rest_scale: needs constrained: true (it changes the volume the projection keeps)");
      check_table(*vs.rest_scale, where + ".rest_scale", 1e-3, 1e3);
      v.rest_scale = vs.rest_scale;
    }
    if (v.constrained) {
      bool movable = false;
      for (int p : v.particles) movable = movable || !m.free_axes[p].isZero();
      if (!movable) m.notes.push_back("volume '" + vs.name + "' is constrained but all its particles are held");
    }
    m.any_constrained = m.any_constrained || v.constrained;
    m.constrained_count += v.constrained;
    m.volumes.push_back(std::move(v));
  }
}

void compile_boundaries(const SceneSpec& s, const Index& index, Model& m) {
  m.clamped.assign(m.n, 0);
  for (size_t i = 0; i < s.boundaries.size(); ++i) {
    const auto& b = s.boundaries[i];
    const std::string where = "boundaries." + (b.name.empty() ? std::to_string(i) : b.name);
    check_table(b.value, where + ".value", -kInf, kInf);
    if (!b.direction.allFinite()) fail(where, ".direction: not finite");
    const int table = int(m.tables.size());
    m.tables.push_back(b.value);
    const auto particles = resolve(index, b.where, where);
    if (particles.empty()) fail(where, ": selects no particle");
    if (b.clamped) {
      bool held = b.type == BoundarySpec::Type::Displacement && b.imposed[0] && b.imposed[1] && b.imposed[2];
      for (const auto& point : b.value.points) held = held && point[1] == 0;
      if (!held) fail(where, ".clamped: only a condition that holds every axis (fixed: true) can clamp");
      for (int p : particles) m.clamped[p] = 1;
    }
    for (int p : particles) {
      if (b.type == BoundarySpec::Type::Displacement) {
        for (int axis = 0; axis < 3; ++axis) {
          if (!b.imposed[axis]) continue;
          const Model::Imposed c{p, axis, table, b.direction[axis]};
          m.imposed.push_back(c);
          bool constant = true;
          for (const auto& point : b.value.points) constant = constant && point[1] == b.value.points[0][1];
          if (!constant && c.amount != 0) m.moving_imposed.push_back(c);
          m.free_axes[p][axis] = 0;
        }
      } else {
        Model::Focal f{p, b.direction, -1, table, b.type == BoundarySpec::Type::Acceleration};
        if (b.toward) f.toward = index.by_id(*b.toward, where + ".toward");
        m.focal.push_back(f);
      }
    }
  }
  // A particle held on every axis does not move: it takes no part in the dynamics.
  double largest = 0;
  for (int p = 0; p < m.n; ++p) {
    if (m.free_axes[p].isZero()) m.inv_mass[p] = 0;
    largest = std::max(largest, m.inv_mass[p]);
  }
  std::set<int> moved;
  for (const auto& c : m.moving_imposed) moved.insert(c.particle);
  for (int p = 0; p < m.n; ++p) {
    if (m.inv_mass[p] > 0 || moved.count(p)) m.active.push_back(p);
    m.total_mass += m.mass[p];
  }
  m.projection_weight.resize(m.n);
  for (int p = 0; p < m.n; ++p)
    m.projection_weight[p] = largest > 0 ? Vec3(m.free_axes[p] * (m.inv_mass[p] / largest)) : Vec3::Zero();
}

// The anatomical axes, as unit vectors: plane-capped volumes and the measures use them.
void compile_axes(const SceneSpec& s, Model& m) {
  m.measures = s.measures;
  if (!(s.measures.superior.norm() > 0) || !(s.measures.left.norm() > 0)) fail("measures: axes must be non-zero");
  m.measures.superior.normalize();
  m.measures.left.normalize();
}

// The particles and the volume the paper's measures are taken on.
void compile_measures(const SceneSpec& s, const Index& index, Model& m) {
  if (!s.measures.diaphragm.empty()) {
    Selection sel;
    sel.components = {s.measures.diaphragm};
    m.diaphragm = resolve(index, sel, "measures.diaphragm");
  }
  if (!s.measures.pulmonary_volume.empty()) {
    for (size_t v = 0; v < m.volumes.size(); ++v)
      if (m.volumes[v].name == s.measures.pulmonary_volume) m.pulmonary = int(v);
    if (m.pulmonary < 0) fail("measures.pulmonary_volume: no volume named '", s.measures.pulmonary_volume, "'");
  }
}

// The substep from the explicit stability bound h < 2/ω, with the scene's safety factor.
constexpr int kFlutterAxes = 1200;

void compile_stability(Model& m) {
  double a_max = 0;
  if (m.activation.table) {
    for (const auto& p : m.activation.table->points) a_max = std::max(a_max, p[1]);
  } else {
    a_max = 1;
  }
  m.omega_max = estimate_omega_max(m, m.rest, m.fibres.size() ? a_max : 0);
  const double dt = m.integrator.time_step;
  m.stable_step = m.omega_max > 0 ? m.integrator.safety * 2 / m.omega_max : kInf;
  const double needed = m.omega_max > 0 ? std::ceil(dt / m.stable_step) : 1;

  // The integrator: implicit needs forces that derive from an energy (gradient reactions).
  const bool conservative = m.shape.gradient_reactions || m.shape.size() == 0;
  const IntegratorType asked = m.integrator.type;
  if (asked == IntegratorType::ImplicitEuler && !conservative)
    fail("integrator.type: implicit_euler needs forces that derive from an energy: use elasticity.reactions: gradient "
         "(the paper's equal shares are not conservative)");
  const bool implicit = asked == IntegratorType::ImplicitEuler ||
                        (asked == IntegratorType::Auto && conservative && needed > m.integrator.auto_substeps);
  if (asked == IntegratorType::Auto) {
    std::ostringstream why;
    why << "integrator: auto chose " << (implicit ? "implicit_euler" : "semi_implicit_euler") << ": the explicit step needs "
        << needed << " substep(s) per time_step for stability (auto_substeps " << m.integrator.auto_substeps << ")";
    if (!conservative && needed > m.integrator.auto_substeps) why << ", but the forces do not derive from an energy (equal reactions)";
    m.notes.push_back(why.str());
  }
  if (implicit) {
    m.integrator_type = IntegratorType::ImplicitEuler;
    m.substeps = 1;
    m.implicit = build_implicit_solver(m, dt);
  } else {
    m.integrator_type = IntegratorType::SemiImplicitEuler;
    if (needed > m.integrator.max_substeps) {
      fail("integrator.time_step: ", dt, " s needs ", needed, " substeps for stability (largest stable substep ",
           m.stable_step, " s from ω_max = ", m.omega_max, " 1/s, i.e. the stiffest k/m); lower time_step, lower k, raise max_substeps (",
           m.integrator.max_substeps, ") or use integrator.type: implicit_euler");
    }
    m.substeps = std::max(1, int(needed));
  }

  // Modes the damping must hold down (non-conservative shape memory), at rest, with the fibres
  // relaxed and at their strongest.
  bool driven = !m.gravity.isZero() || !m.focal.empty() || !m.moving_imposed.empty() || (m.fibres.size() && a_max > 0);
  for (const auto& v : m.volumes) driven = driven || v.pressure != 0 || v.rest_scale;
  // With gradient reactions every force derives from an energy (loads toward a particle aside):
  // M⁻¹∂F/∂x has real eigenvalues and no mode can grow at rest, so the dense check is not needed.
  bool toward = false;
  for (const auto& f : m.focal) toward = toward || f.toward >= 0;
  if (conservative && !toward) {
    m.notes.push_back("flutter check skipped: the forces derive from an energy (gradient reactions)");
    return;
  }
  for (double a : {0.0, m.fibres.size() ? a_max : 0.0}) {
    const FlutterCheck check = check_flutter(m, m.rest, a, kFlutterAxes);
    if (!check.checked) {
      m.notes.push_back("flutter check skipped: " + std::to_string(check.axes) + " free axes (the dense check takes at most " +
                        std::to_string(kFlutterAxes) + ")");
      break;
    }
    m.flutter_checked = true;
    m.growth_rate = std::max(m.growth_rate, check.growth_rate);
    // A mode that grows by more than 10 % over the run is refused, when something can excite it
    // (a model nothing drives stays exactly at rest).
    if (check.growth_rate * std::max(m.integrator.duration, 1.0) <= 0.1) continue;
    if (!driven) {
      m.notes.push_back("a mode grows at " + std::to_string(check.growth_rate) + " 1/s at rest, but nothing drives the model");
      continue;
    }
    if (check.statically_unstable)
      fail("the rest shape is not a stable equilibrium at activation ", a, ": a mode grows at ", check.growth_rate,
           " 1/s whatever the damping (M^-1 dF/dx has the eigenvalue ", check.worst_real, " ± ", std::abs(check.worst_imag),
           "i 1/s^2): shape memory's equally shared reactions are not conservative; use elasticity.reactions: gradient, or check the materials and boundary conditions");
    fail("integrator.damping: ", m.integrator.damping, " 1/s lets a mode grow at ", check.growth_rate,
         " 1/s at rest (activation ", a, "): shape memory's shared reactions are not conservative, and M^-1 dF/dx has the eigenvalues ",
         check.worst_real, " ± ", std::abs(check.worst_imag), "i 1/s^2; use damping >= ", std::ceil(check.required_damping * 1.01),
         " 1/s, lower the stiffnesses, or use elasticity.reactions: gradient");
  }
}

}  // namespace

double volume_of(const Model& m, const Model::Volume& v, const std::vector<Vec3>& x) {
  if (v.plane_cap) return plane_capped_volume(x, v.triangles, m.measures.superior, v.top);
  return mesh::signed_volume(x, v.triangles, reference_point(x, v.triangles));
}

void add_volume_gradient(const Model& m, const Model::Volume& v, const std::vector<Vec3>& x,
                         double scale, std::vector<Vec3>& grad) {
  if (v.plane_cap) {
    plane_capped_gradient(x, v.triangles, m.measures.superior, v.top, scale, grad);
    return;
  }
  volume_gradient(x, v.triangles, reference_point(x, v.triangles), grad, scale);
}

Model compile(const SceneSpec& spec) {
  check_geometry(spec.geometry);
  check_parameters(spec);
  const detail::Index index(spec.geometry);
  Model m;
  m.n = int(spec.geometry.positions.size());
  m.rest = spec.geometry.positions;
  m.ids = spec.geometry.ids;
  m.gravity = spec.gravity;
  m.activation = spec.activation;
  m.integrator = spec.integrator;
  m.output = spec.output;
  Vec3 lo = m.rest[0], hi = m.rest[0];
  for (const auto& x : m.rest) {
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  m.size = std::max((hi - lo).norm(), 1e-12);

  const ParticleMaterials materials = assign_materials(spec, index, m);
  compile_boundaries(spec, index, m);
  compile_shape_memory(spec, materials, m);
  compile_membranes(spec, index, materials, m);
  compile_fibres(spec, index, materials.physical, m);
  compile_axes(spec, m);
  compile_volumes(spec, index, m);
  compile_measures(spec, index, m);
  for (const auto& c : spec.geometry.components) {
    auto t = clean_triangles(c, nullptr);
    m.surface.insert(m.surface.end(), t.begin(), t.end());
    m.lines.insert(m.lines.end(), c.segments.begin(), c.segments.end());
  }
  mesh::drop_degenerate_and_duplicate(m.surface);
  compile_stability(m);
  return m;
}

State initial_state(const Model& model) {
  State s;
  s.x = model.rest;
  s.v.assign(model.n, Vec3::Zero());
  s.force.assign(model.n, Vec3::Zero());
  s.previous.assign(model.n, Vec3::Zero());
  s.scratch.assign(model.n, Vec3::Zero());
  s.start_x = s.x;
  s.start_v = s.v;
  apply_boundary_conditions(model, 0, s.x, true);
  return s;
}

std::vector<int> select_particles(const GeometrySpec& geometry, const Selection& selection) {
  return detail::resolve(detail::Index(geometry), selection, "selection");
}

}  // namespace phrenic::sim
