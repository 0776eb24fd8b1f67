// Forces of the discrete model (sim/step.hpp, sim/shape_memory.hpp): equilibrium at rest on
// every PML model of the data, invariance under rigid motions, momentum, the cavity pressure as
// the gradient of an energy, the shape-memory fallbacks, and the integrator's stability verdicts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "pipeline/scene.hpp"
#include "sim/geometry.hpp"
#include "sim/model.hpp"
#include "sim/monitors.hpp"
#include "sim/shape_memory.hpp"
#include "sim/step.hpp"
#include "sim/volume.hpp"
#include "test_util.hpp"

namespace phrenic::sim {
namespace {

namespace fs = std::filesystem;

using test::max_norm;

std::string trunk_scene() { return std::string(PHRENIC_SAMPLES) + "/trunk-healthy.yaml"; }

SceneSpec trunk_spec() { return pipeline::load_scene(trunk_scene()).spec; }

// Every stiffness of the scene ×factor, however the scene states it (physical or per particle).
void scale_stiffness(SceneSpec& spec, double factor) {
  for (auto& m : spec.materials) {
    m.k_elasticity *= factor;
    if (m.bending_rigidity) *m.bending_rigidity *= factor;
    if (m.membrane_modulus) *m.membrane_modulus *= factor;
  }
  if (spec.fibres) {
    spec.fibres->k_muscle *= factor;
    if (spec.fibres->active_tension) *spec.fibres->active_tension *= factor;
  }
}

std::vector<std::string> camitk_models() {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(std::string(PHRENIC_TEST_DATA) + "/camitk"))
    if (e.path().extension() == ".pml") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

double max_k(const Model& m) {
  double k = 0;
  for (double v : m.shape.k) k = std::max(k, v);
  for (size_t f = 0; f < m.fibres.size(); ++f) k = std::max(k, m.fibres.k[f] * m.fibres.scale[f]);
  return k;
}

// The force tolerance: shape memory and fibres are k × (a length), so forces are normalised
// by the stiffest k and the model's size (bounding-box diagonal): |f| ≤ 1e-9 k_max size is a
// relative 1e-9 error on positions, far above round-off (~1e-13) and far below any real error.
double force_tolerance(const Model& m) { return 1e-9 * max_k(m) * m.size; }

// A uniformly random rotation (Shoemake's unit quaternion) and a translation of the order of `size`.
Eigen::Isometry3d random_rigid_motion(std::mt19937& rng, double size) {
  std::uniform_real_distribution<double> u(0, 1), t(-1, 1);
  const double u1 = u(rng), u2 = 2 * M_PI * u(rng), u3 = 2 * M_PI * u(rng);
  const Eigen::Quaterniond q(std::sqrt(u1) * std::cos(u3), std::sqrt(1 - u1) * std::sin(u2),
                             std::sqrt(1 - u1) * std::cos(u2), std::sqrt(u1) * std::sin(u3));
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  motion.linear() = q.normalized().toRotationMatrix();
  motion.translation() = size * Vec3(t(rng), t(rng), t(rng));
  return motion;
}

// The independent volume of a closed mesh (about the centroid of the vertices it uses, long double).
double closed_volume(const std::vector<Vec3>& x, const std::vector<std::array<int, 3>>& tris) {
  return test::oracle_volume_about(x, tris, test::used_vertex_centroid(x, tris));
}

// ---------------------------------------------------------------------------------------------
// Rest is equilibrium, on every PML model of the data (loaded as phrenic simulate loads them).

TEST(ForcesRest, EveryCamitkModelFeelsNoInternalForceAtRest) {
  const auto models = camitk_models();
  ASSERT_GE(models.size(), 6u);
  int with_elasticity = 0;
  for (const auto& path : models) {
    SCOPED_TRACE(path);
    Model model;
    try {
      const auto scene = pipeline::load_pml_scene(path, "");
      model = compile(scene.spec);
    } catch (const CompileError& e) {
      ADD_FAILURE() << fs::path(path).filename() << ": compile() throws: " << e.what();
      continue;
    } catch (const std::exception& e) {
      ADD_FAILURE() << fs::path(path).filename() << ": loading throws: " << e.what();
      continue;
    }
    std::vector<Vec3> f(model.n);
    internal_forces(model, model.rest, 0, f);
    if (model.shape.size() == 0) {
      // Nothing elastic (cube1.pml has no triangles): the force must be exactly zero.
      EXPECT_EQ(max_norm(f), 0);
      continue;
    }
    ++with_elasticity;
    EXPECT_LE(max_norm(f), force_tolerance(model))
        << model.shape.size() << " elastic particles, k_max " << max_k(model) << ", size " << model.size;
    for (const auto& e : f) ASSERT_TRUE(e.allFinite());
  }
  // human-trunk, diaphragm, diaph and the icosahedron at least have shape memory.
  EXPECT_GE(with_elasticity, 4);
}

TEST(ForcesRest, TrunkSceneFeelsNoInternalForceAtRest) {
  const Model model = compile(trunk_spec());
  ASSERT_GT(model.shape.size(), 0u);
  ASSERT_GT(model.fibres.size(), 0u);
  std::vector<Vec3> f(model.n);
  internal_forces(model, model.rest, 0, f);
  EXPECT_LE(max_norm(f), force_tolerance(model));
  // Activation contracts the fibres: the rest is no longer an equilibrium.
  internal_forces(model, model.rest, 1, f);
  EXPECT_GT(max_norm(f), 1e3 * force_tolerance(model));
}

// ---------------------------------------------------------------------------------------------
// Rigid motions leave the shape memory at rest.

void expect_rigid_invariance(const Model& model, std::mt19937& rng) {
  for (int trial = 0; trial < 5; ++trial) {
    const auto motion = random_rigid_motion(rng, model.size);
    std::vector<Vec3> x(model.n), f(model.n);
    for (int p = 0; p < model.n; ++p) x[p] = motion * model.rest[p];
    internal_forces(model, x, 0, f);
    EXPECT_LE(max_norm(f), force_tolerance(model)) << "trial " << trial;
  }
  // Sanity: a non-rigid change (a stretch along x) does produce forces.
  std::vector<Vec3> x(model.rest), f(model.n);
  for (auto& p : x) p.x() *= 1.05;
  internal_forces(model, x, 0, f);
  EXPECT_GT(max_norm(f), 1e3 * force_tolerance(model));
}

TEST(ForcesRigidMotion, TrunkShapeMemoryIsInvariant) {
  std::mt19937 rng(41);
  expect_rigid_invariance(compile(trunk_spec()), rng);
}

TEST(ForcesRigidMotion, DiaphragmModelsAreInvariant) {
  std::mt19937 rng(42);
  for (const char* name : {"diaphragm.pml", "diaph.pml", "human-trunk.pml", "icosahedron.pml"}) {
    SCOPED_TRACE(name);
    const auto scene = pipeline::load_pml_scene(std::string(PHRENIC_TEST_DATA) + "/camitk/" + name, "");
    const Model model = compile(scene.spec);
    ASSERT_GT(model.shape.size(), 0u);
    expect_rigid_invariance(model, rng);
  }
}

// ---------------------------------------------------------------------------------------------
// Newton's third law: the internal forces of any configuration sum to zero.

TEST(ForcesMomentum, InternalForcesSumToZeroOnPerturbedTrunk) {
  const Model model = compile(trunk_spec());
  std::mt19937 rng(43);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<Vec3> x = model.rest, f(model.n);
    const double amount = 0.02 * model.size * (trial + 1);   // up to 10 % of the size
    for (auto& p : x) p += amount * Vec3(u(rng), u(rng), u(rng));
    internal_forces(model, x, 0.7, f);
    Vec3 total = Vec3::Zero();
    double magnitude = 0;
    for (const auto& e : f) {
      total += e;
      magnitude += e.norm();
    }
    ASSERT_GT(magnitude, 0);
    // Round-off only: each force is added once and subtracted in shares.
    EXPECT_LE(total.norm(), 1e-12 * magnitude) << "Σf = " << total.transpose() << ", Σ|f| = " << magnitude;
  }
}

// ---------------------------------------------------------------------------------------------
// Zero activation and no load: the trunk stays at rest.

TEST(ForcesRest, ZeroActivationKeepsTheTrunkAtRest) {
  SceneSpec spec = trunk_spec();
  spec.activation.table = Table{{{0, 0}, {1, 0}}};
  const Model model = compile(spec);
  ASSERT_TRUE(model.gravity.isZero());
  State state = initial_state(model);
  double worst = 0;
  for (int i = 0; i < 500; ++i) {
    const Status status = step(model, state);
    ASSERT_TRUE(status.ok()) << "step " << i << ": " << status.message;
    for (int p = 0; p < model.n; ++p) worst = std::max(worst, (state.x[p] - model.rest[p]).norm());
  }
  EXPECT_LE(worst, 1e-9) << "largest displacement in mm after 500 steps";
}

// ---------------------------------------------------------------------------------------------
// Cavity pressure: f = −∂E/∂x with E = ½ e (V − V0)² − p A V.

// An icosphere (radius r, two subdivisions, radial noise), outward triangles.
struct Ball {
  std::vector<Vec3> x;
  std::vector<Tri> tris;
};
Ball noisy_ball(double r, const Vec3& c, std::mt19937& rng) {
  Ball b;
  b.x = test::icosahedron_vertices();
  b.tris = test::icosahedron_triangles();
  for (int l = 0; l < 2; ++l) {
    std::vector<std::array<int, 2>> parents;
    subdivide(b.x, {&b.tris}, {}, parents);
  }
  std::uniform_real_distribution<double> u(-1, 1);
  for (auto& p : b.x) p = c + r * (1 + 0.1 * u(rng)) * p.normalized();
  if (closed_volume(b.x, b.tris) < 0)
    for (auto& t : b.tris) std::swap(t[1], t[2]);
  return b;
}

SceneSpec ball_scene(const Ball& b, double k, double pressure, double elastance) {
  SceneSpec s;
  s.name = "ball";
  s.geometry.positions = b.x;
  for (size_t p = 0; p < b.x.size(); ++p) {
    s.geometry.ids.push_back(int(p));
    s.geometry.masses.push_back(1);
  }
  GeometrySpec::Component c;
  c.name = "ball";
  c.triangles = b.tris;
  for (size_t p = 0; p < b.x.size(); ++p) c.particles.push_back(int(p));
  s.geometry.components = {c};
  MaterialSpec m;
  m.component = "ball";
  m.k_elasticity = k;
  s.materials = {m};
  VolumeSpec v;
  v.name = "cavity";
  v.components = {"ball"};
  v.pressure = pressure;
  v.elastance = elastance;
  s.volumes = {v};
  return s;
}

// Central differences of E over the free coordinates compared with the pressure forces.
void expect_pressure_is_energy_gradient(const Model& model, const std::vector<Vec3>& x, double a,
                                        const std::function<double(const std::vector<Vec3>&)>& volume,
                                        double v0, double h) {
  const auto& vol = model.volumes[0];
  auto energy = [&](const std::vector<Vec3>& y) {
    const double v = volume(y);
    return 0.5 * vol.elastance * (v - v0) * (v - v0) - vol.pressure * a * v;
  };
  std::vector<Vec3> total(model.n), internal(model.n);
  position_forces(model, x, a, total);
  internal_forces(model, x, a, internal);
  std::vector<Vec3> pressure(model.n), fd = test::central_differences(energy, x, h);
  for (int p = 0; p < model.n; ++p) pressure[p] = total[p] - internal[p];
  double worst = 0;
  for (int p = 0; p < model.n; ++p) {
    fd[p] = model.free_axes[p].isZero() ? Vec3::Zero() : Vec3(-fd[p]);  // the force: −∂E/∂x, free particles
    if (!model.free_axes[p].isZero()) worst = std::max(worst, (pressure[p] - fd[p]).norm());
  }
  const double scale = max_norm(fd);
  ASSERT_GT(scale, 0);
  // E is quadratic in each single coordinate (V is affine or quadratic in it), so central
  // differences are exact but for round-off: relative 1e-7 leaves a wide margin.
  EXPECT_LE(worst, 1e-7 * scale) << "largest pressure force " << scale;
}

TEST(ForcesPressure, ClosedCavityForceIsMinusEnergyGradient) {
  std::mt19937 rng(44);
  const Ball b = noisy_ball(30, Vec3(15, 620, -40), rng);
  const double v0 = closed_volume(b.x, b.tris);
  // p A ≈ 350 Pa against e (V − V0) ≈ 0.05 · 1e4: both terms matter.
  const Model model = compile(ball_scene(b, 1000, -500, 0.05));
  ASSERT_EQ(model.volumes.size(), 1u);
  EXPECT_NEAR(model.volumes[0].rest, v0, 1e-12 * v0);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<Vec3> x = b.x;
    for (auto& p : x) p += 3.0 * Vec3(u(rng), u(rng), u(rng));
    expect_pressure_is_energy_gradient(
        model, x, 0.7, [&](const std::vector<Vec3>& y) { return closed_volume(y, b.tris); }, v0, 0.05);
  }
  // Pure pressure (no elastance) and pure elastance (no activation) separately.
  const Model pressure_only = compile(ball_scene(b, 0, 800, 0));
  const Model elastance_only = compile(ball_scene(b, 0, 0, 0.2));
  std::vector<Vec3> x = b.x;
  for (auto& p : x) p += 2.0 * Vec3(u(rng), u(rng), u(rng));
  auto v = [&](const std::vector<Vec3>& y) { return closed_volume(y, b.tris); };
  expect_pressure_is_energy_gradient(pressure_only, x, 0.4, v, v0, 0.05);
  expect_pressure_is_energy_gradient(elastance_only, x, 0.0, v, v0, 0.05);
}

TEST(ForcesPressure, PlaneCappedThoraxForceIsMinusEnergyGradient) {
  // The trunk's thorax (the diaphragm under the plane through the sternum's top, walls along
  // the superior axis) given a pleural pressure and an elastance.
  SceneSpec spec = trunk_spec();
  for (auto& v : spec.volumes)
    if (v.name == "thorax") {
      v.pressure = -300;
      v.elastance = 2e-4;
    }
  Model model = compile(spec);
  int thorax = -1;
  for (size_t i = 0; i < model.volumes.size(); ++i)
    if (model.volumes[i].name == "thorax") thorax = int(i);
  ASSERT_GE(thorax, 0);
  ASSERT_TRUE(model.volumes[thorax].plane_cap);
  // Keep only the thorax so that the energy below is the whole pressure energy.
  std::swap(model.volumes[0], model.volumes[thorax]);
  model.volumes.resize(1);
  const auto& vol = model.volumes[0];
  const Vec3 s = model.measures.superior;
  std::mt19937 rng(45);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Vec3> x = model.rest;
  for (int p = 0; p < model.n; ++p)
    if (!model.free_axes[p].isZero()) x[p] += 8.0 * Vec3(u(rng), u(rng), u(rng));
  expect_pressure_is_energy_gradient(
      model, x, 0.6,
      [&](const std::vector<Vec3>& y) { return plane_capped_volume(y, vol.triangles, s, vol.top); },
      vol.rest, 0.1);
}

// ---------------------------------------------------------------------------------------------
// Shape-memory fallbacks: one or two neighbours, collinear neighbours, degenerate at run time.

// Particles (ids = indices):
//   0 free, one neighbour (1)                       — a polyline end
//   2 free, two neighbours (3, 4)                   — a polyline interior
//   5 free, a triangle fan over collinear 6, 7, 8   — a flat, collinear neighbourhood
//   9 free, a full hexagonal fan over 10..15        — a regular neighbourhood
// Every other particle is held, so that the force on each free particle is its own
// k (P_minE − P) and nothing else.
SceneSpec fallback_scene() {
  SceneSpec s;
  s.name = "fallbacks";
  auto& g = s.geometry;
  g.positions = {{0, 0, 0},  {10, 0, 0},                                   // 0, 1
                 {0, 20, 0}, {8, 26, 0}, {-9, 24, 3},                      // 2, 3, 4
                 {3, 50, 6}, {-10, 50, 0}, {0, 50, 0}, {12, 50, 0}};       // 5, 6, 7, 8
  g.positions.push_back({0, 80, 4});                                       // 9
  for (int k = 0; k < 6; ++k)
    g.positions.push_back(Vec3(10 * std::cos(k * M_PI / 3), 80 + 10 * std::sin(k * M_PI / 3), 0));
  for (size_t p = 0; p < g.positions.size(); ++p) {
    g.ids.push_back(int(p));
    g.masses.push_back(1);
  }
  GeometrySpec::Component chain, fan, hex;
  chain.name = "chain";
  chain.segments = {{0, 1}, {2, 3}, {2, 4}};
  chain.particles = {0, 1, 2, 3, 4};
  fan.name = "fan";
  fan.triangles = {{5, 6, 7}, {5, 7, 8}};
  fan.particles = {5, 6, 7, 8};
  hex.name = "hex";
  for (int k = 0; k < 6; ++k) hex.triangles.push_back({9, 10 + k, 10 + (k + 1) % 6});
  hex.particles = {9, 10, 11, 12, 13, 14, 15};
  g.components = {chain, fan, hex};
  for (const char* name : {"chain", "fan", "hex"}) {
    MaterialSpec m;
    m.component = name;
    m.k_elasticity = 100;
    s.materials.push_back(m);
  }
  BoundarySpec held;
  held.name = "held";
  held.where.ids = {1, 3, 4, 6, 7, 8, 10, 11, 12, 13, 14, 15};
  s.boundaries = {held};
  return s;
}

int entry_of(const Model& m, int particle) {
  for (size_t e = 0; e < m.shape.size(); ++e)
    if (m.shape.particle[e] == particle) return int(e);
  return -1;
}

Vec3 centre_of(const Model& m, int e, const std::vector<Vec3>& x) {
  Vec3 g = Vec3::Zero();
  const int begin = m.shape.offset[e], end = m.shape.offset[e + 1];
  for (int i = begin; i < end; ++i) g += x[m.shape.neighbours[i]];
  return g / (end - begin);
}

TEST(ForcesShapeMemory, FewOrCollinearNeighboursUseDistanceMemory) {
  const Model model = compile(fallback_scene());
  ASSERT_EQ(model.shape.size(), 4u);   // only the free particles carry a memory
  const int counts[] = {1, 2, 3};
  const int particles[] = {0, 2, 5};
  for (int i = 0; i < 3; ++i) {
    const int e = entry_of(model, particles[i]);
    ASSERT_GE(e, 0);
    EXPECT_EQ(model.shape.offset[e + 1] - model.shape.offset[e], counts[i]);
    EXPECT_EQ(model.shape.full_frame[e], 0) << "particle " << particles[i];
    const Vec3 g = centre_of(model, e, model.rest);
    EXPECT_NEAR(model.shape.gamma0[e], (model.rest[particles[i]] - g).norm(), 1e-12);
  }
  const int hex = entry_of(model, 9);
  ASSERT_GE(hex, 0);
  EXPECT_EQ(model.shape.full_frame[hex], 1);

  // Random configurations: the target is G + γ0 (P − G)/|P − G|.
  std::mt19937 rng(46);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<Vec3> x = model.rest, f(model.n);
    for (auto& p : x) p += 6.0 * Vec3(u(rng), u(rng), u(rng));
    internal_forces(model, x, 0, f);
    for (const auto& e : f) ASSERT_TRUE(e.allFinite());
    for (int p : particles) {
      const int e = entry_of(model, p);
      const double k = model.shape.k[e];
      const Vec3 target = x[p] + f[p] / k;
      const Vec3 g = centre_of(model, e, x);
      EXPECT_NEAR((target - g).norm(), model.shape.gamma0[e], 1e-9) << "particle " << p;
      EXPECT_NEAR((target - g).normalized().dot((x[p] - g).normalized()), 1, 1e-12) << "particle " << p;
    }
    // Each neighbour takes an equal share of the reaction (0 and 2 are the only particles whose
    // memory involves the held 1, 3 and 4).
    EXPECT_LT((f[1] + f[0]).norm(), 1e-9 * f[0].norm() + 1e-12);
    EXPECT_LT((f[3] + 0.5 * f[2]).norm(), 1e-9 * f[2].norm() + 1e-12);
    EXPECT_LT((f[4] + 0.5 * f[2]).norm(), 1e-9 * f[2].norm() + 1e-12);
  }
}

TEST(ForcesShapeMemory, DirectKernels) {
  // neighbourhood_frame refuses fewer than three or collinear neighbours; distance_target keeps
  // |target − G| = γ0 along P − G, and returns P itself when P sits on G.
  const Vec3 a(1, 0, 0), b(2, 0, 0), c(5, 0, 0), d(0, 3, 0);
  LocalFrame frame;
  {
    const Vec3* q[] = {&a, &b};
    EXPECT_FALSE(neighbourhood_frame(q, 2, 0, frame));
  }
  {
    const Vec3* q[] = {&a, &b, &c};
    EXPECT_FALSE(neighbourhood_frame(q, 3, 0, frame));
  }
  {
    const Vec3* q[] = {&a, &d, &c};
    ASSERT_TRUE(neighbourhood_frame(q, 3, 0, frame));
    EXPECT_NEAR(frame.n.norm(), 1, 1e-15);
    EXPECT_NEAR(frame.t1.dot(frame.n), 0, 1e-15);
    EXPECT_NEAR(frame.t2.dot(frame.t1), 0, 1e-15);
    EXPECT_NEAR(std::abs(frame.n.z()), 1, 1e-15);   // the three points lie in z = 0
    EXPECT_NEAR((frame.g - Vec3(2, 1, 0)).norm(), 0, 1e-15);
  }
  const Vec3 g(1, 2, 3), p(4, 6, 3);   // |p − g| = 5
  const Vec3 t = distance_target(g, p, 2.5);
  EXPECT_NEAR((t - Vec3(2.5, 4, 3)).norm(), 0, 1e-14);
  const Vec3 same = distance_target(g, g, 2.5);
  EXPECT_TRUE(same.allFinite());
  EXPECT_EQ(same, g);
}

TEST(ForcesShapeMemory, DegenerateNeighbourhoodAtRunTimeGivesFiniteForces) {
  SceneSpec spec = fallback_scene();
  spec.boundaries.clear();   // everything free: every particle has its own memory
  const Model model = compile(spec);
  const int hex = entry_of(model, 9);
  ASSERT_GE(hex, 0);
  ASSERT_EQ(model.shape.full_frame[hex], 1);
  // (1) every neighbour of 9 at one point, 9 above it: the frame degenerates, distance memory
  //     takes over: |P_minE − G| = γ0 with G the collapsed point.
  std::vector<Vec3> x = model.rest, f(model.n), alone(model.n);
  for (int q = 10; q < 16; ++q) x[q] = Vec3(1, 79, 0.5);
  internal_forces(model, x, 0, f);
  for (const auto& e : f) ASSERT_TRUE(e.allFinite());
  // The force on 9 is its own memory plus reactions from its neighbours' memories; the
  // neighbours' memories can be taken out by holding them (fallback_scene), as below.
  const Model held = compile(fallback_scene());
  internal_forces(held, x, 0, alone);
  for (const auto& e : alone) ASSERT_TRUE(e.allFinite());
  const Vec3 target = x[9] + alone[9] / held.shape.k[entry_of(held, 9)];
  EXPECT_NEAR((target - Vec3(1, 79, 0.5)).norm(), held.shape.gamma0[entry_of(held, 9)], 1e-9);
  // (2) the neighbours and the particle itself all at one point.
  x[9] = Vec3(1, 79, 0.5);
  internal_forces(model, x, 0, f);
  for (const auto& e : f) ASSERT_TRUE(e.allFinite());
  internal_forces(held, x, 0, alone);
  EXPECT_TRUE(alone[9].allFinite());
  // (3) the whole model collapsed onto one point.
  std::fill(x.begin(), x.end(), Vec3(-3, 2, 7));
  internal_forces(model, x, 0, f);
  for (const auto& e : f) ASSERT_TRUE(e.allFinite());
  // (4) collinear at run time: every particle on a line.
  for (int p = 0; p < model.n; ++p) x[p] = Vec3(p, 2.0 * p, -1.0 * p);
  internal_forces(model, x, 0, f);
  for (const auto& e : f) ASSERT_TRUE(e.allFinite());
  // And a step from such a state reports a status (no throw) and keeps positions finite.
  State state = initial_state(model);
  state.x = x;
  const Status status = step(model, state);
  if (!status.ok()) {
    EXPECT_FALSE(status.message.empty());
  }
  for (const auto& p : state.x) EXPECT_TRUE(p.allFinite());
}

// ---------------------------------------------------------------------------------------------
// Stability: stiff parameters, large steps and a step activation run to completion with both
// integrators and agree with a fine reference; what cannot be integrated is refused, saying why.

double worst_volume_error(const Model& model, const std::vector<Vec3>& x) {
  double worst = 0;
  for (const auto& v : model.volumes)
    if (v.constrained) worst = std::max(worst, std::abs(volume_of(model, v, x) - v.rest) / v.rest);
  return worst;
}

// The message compile refuses `spec` with; a failure when it accepts it.
std::string compile_refusal(const SceneSpec& spec) {
  try {
    compile(spec);
  } catch (const CompileError& e) {
    return e.what();
  }
  ADD_FAILURE() << "compile accepted a scene it cannot integrate stably";
  return "";
}

struct RunOutcome {
  int substeps = 0;
  long splits = 0;
  double delta_V = 0;   // ml, at t_end
};

// Compiles `spec` with the integrator `type` and runs it to t_end: compile must accept it, every
// step must succeed and every constrained volume hold to 1e-12.
RunOutcome run_to(SceneSpec spec, IntegratorType type, double t_end) {
  spec.integrator.type = type;
  const Model model = compile(spec);
  State state = initial_state(model);
  const MeasureBaseline base = measure_baseline(model);
  const long steps = std::lround(t_end / model.integrator.time_step);
  for (long i = 0; i < steps; ++i) {
    const Status status = step(model, state);
    EXPECT_TRUE(status.ok()) << "step " << i << ": " << status.message;
    if (!status.ok()) break;
    EXPECT_LE(worst_volume_error(model, state.x), 1e-12) << "step " << i;
  }
  return {model.substeps, state.splits, sample(model, state, base).measures.delta_V_ml};
}

// The stiff trunk (every stiffness ×1000, activated within 0.2 s) at the scene's 1 ms step: the
// explicit step sub-steps it, the implicit one takes it whole, and the two ΔV agree within 1 %.
TEST(Stability, StiffnessTimesThousand) {
  SceneSpec spec = trunk_spec();
  scale_stiffness(spec, 1000);
  spec.activation.rise_s = 0.2;
  const RunOutcome fine = run_to(spec, IntegratorType::SemiImplicitEuler, 0.2);
  const RunOutcome implicit = run_to(spec, IntegratorType::ImplicitEuler, 0.2);
  EXPECT_GT(fine.substeps, 100);
  EXPECT_EQ(implicit.substeps, 1);
  EXPECT_GT(fine.delta_V, 300);   // full activation: the healthy trunk's ~400 ml
  EXPECT_NEAR(implicit.delta_V, fine.delta_V, 0.01 * fine.delta_V);
}

// A 0.1 s step (the inspiration in 20 steps): the explicit integrator sub-steps it, the implicit one
// takes it whole, and both give the scene's own ΔV (at its 1 ms step) within 1 %.
TEST(Stability, TimeStepTimesHundred) {
  SceneSpec spec = trunk_spec();
  const RunOutcome own = run_to(spec, IntegratorType::SemiImplicitEuler, 2.0);
  spec.integrator.time_step *= 100;
  const RunOutcome explicit_run = run_to(spec, IntegratorType::SemiImplicitEuler, 2.0);
  const RunOutcome implicit = run_to(spec, IntegratorType::ImplicitEuler, 2.0);
  EXPECT_GT(explicit_run.substeps, 100);
  EXPECT_EQ(implicit.substeps, 1);
  EXPECT_EQ(implicit.splits, 0);
  EXPECT_GT(own.delta_V, 350);
  EXPECT_NEAR(explicit_run.delta_V, own.delta_V, 0.01 * own.delta_V);
  EXPECT_NEAR(implicit.delta_V, own.delta_V, 0.01 * own.delta_V);
}

// Full activation at once: both integrators run through the jolt and agree within 1 %.
TEST(Stability, ActivationStep) {
  SceneSpec spec = trunk_spec();
  spec.activation.table = Table{{{0, 0}, {1e-6, 1}, {10, 1}}};
  const RunOutcome explicit_run = run_to(spec, IntegratorType::SemiImplicitEuler, 0.5);
  const RunOutcome implicit = run_to(spec, IntegratorType::ImplicitEuler, 0.5);
  EXPECT_GT(explicit_run.delta_V, 300);
  EXPECT_NEAR(implicit.delta_V, explicit_run.delta_V, 0.01 * explicit_run.delta_V);
}

// Every stiffness ×10⁶: the explicit step would need 23 000 substeps, and compile refuses it,
// naming the time step and the implicit integrator; the implicit step runs it at 1 ms and gives
// the scene's ΔV within 2 % (the unscaled parts, the abdomen's volume and the damping, keep the
// equilibria from being exactly the same).
TEST(Stability, StiffnessTimesMillion) {
  SceneSpec spec = trunk_spec();
  const RunOutcome own = run_to(spec, IntegratorType::SemiImplicitEuler, 0.5);
  scale_stiffness(spec, 1e6);
  spec.integrator.type = IntegratorType::SemiImplicitEuler;
  const std::string what = compile_refusal(spec);
  EXPECT_NE(what.find("time_step"), std::string::npos) << what;
  EXPECT_NE(what.find("implicit"), std::string::npos) << what;
  for (IntegratorType type : {IntegratorType::ImplicitEuler, IntegratorType::Auto}) {
    const RunOutcome stiff = run_to(spec, type, 0.5);
    EXPECT_EQ(stiff.substeps, 1);
    EXPECT_NEAR(stiff.delta_V, own.delta_V, 0.02 * own.delta_V);
  }
}

TEST(Stability, SubstepsGrowWithStiffness) {
  SceneSpec spec = trunk_spec();
  spec.reactions = Reactions::Gradient;   // conservative: no growing mode at any stiffness
  spec.integrator.type = IntegratorType::SemiImplicitEuler;   // the explicit step's bound
  const Model base = compile(spec);
  scale_stiffness(spec, 1000);
  const Model stiff = compile(spec);
  EXPECT_GT(stiff.substeps, base.substeps);
  // Every internal force scales with k, so ω_max scales with √1000 (the power iteration starts
  // from the same vector: the ratio is exact but for finite-difference round-off).
  ASSERT_GT(base.omega_max, 0);
  EXPECT_NEAR(stiff.omega_max / base.omega_max, std::sqrt(1000.0), 1e-4 * std::sqrt(1000.0));
  // substeps = ⌈dt / (safety · 2 / ω_max)⌉.
  for (const Model* m : {&base, &stiff}) {
    const double needed = m->integrator.time_step * m->omega_max / (2 * m->integrator.safety);
    EXPECT_EQ(m->substeps, std::max(1, int(std::ceil(needed))));
    EXPECT_LE(m->integrator.time_step / m->substeps, m->stable_step * (1 + 1e-12));
  }
}

// The rest state must be a stable equilibrium: the damped trunk, nudged by 1e-6 mm at zero
// activation and no load, must not drift away over the scene's 4.5 s. For forces that derive
// from an energy, M⁻¹∂F/∂x at rest has real eigenvalues −ω² (ω ≤ 342 1/s here) and damping
// c = 30 1/s shrinks every mode by e^(−c t/2) or at least e^(−ω² t/c); a nudge that grows means
// the forces pump energy into the rest state (non-conservative forces can: a complex pair μ of
// M⁻¹∂F/∂x gives modes growing like Re s, s² + c s − μ = 0). With gradient reactions the trunk
// must simply stay at rest; with the paper's equal shares the nudge may grow, but no faster than
// the growth rate compile() measured (within a transient factor of 3). A non-ok status fails.
class RestStability : public ::testing::TestWithParam<Reactions> {};

TEST_P(RestStability, TinyPerturbationDoesNotDrift) {
  SceneSpec spec = trunk_spec();
  spec.reactions = GetParam();
  spec.activation.table = Table{{{0, 0}, {1, 0}}};
  for (auto& v : spec.volumes) v.pressure = 0;   // nothing drives the model: compile lets it run
  const Model model = compile(spec);
  State state = initial_state(model);
  const double nudge = 1e-6;   // mm
  for (int p : model.active)
    state.x[p] += nudge * Vec3(std::sin(p), std::cos(3 * p), std::sin(7 * p)).cwiseProduct(model.free_axes[p]);
  double worst = 0, last = 0;
  int steps = 0;
  for (; steps < 4500; ++steps) {
    const Status status = step(model, state);
    ASSERT_TRUE(status.ok()) << "step " << steps << ": " << status.message;
    last = 0;
    for (int p = 0; p < model.n; ++p) last = std::max(last, (state.x[p] - model.rest[p]).norm());
    worst = std::max(worst, last);
    if (last > 1) break;   // grown a millionfold: no need to go on
  }
  // conservative forces need no dense check: no mode can grow at rest
  ASSERT_EQ(model.flutter_checked, GetParam() == Reactions::Equal);
  const double allowed = GetParam() == Reactions::Gradient
                             ? 2 * nudge
                             : 3 * nudge * std::exp(std::max(0.0, model.growth_rate) * state.t);

  EXPECT_LE(last, allowed) << "displacement from rest (mm) after " << steps << " steps (" << state.t << " s)";
  EXPECT_LE(worst, std::max(allowed, 10 * nudge)) << "largest displacement from rest (mm) of a 1e-6 mm nudge";
}

INSTANTIATE_TEST_SUITE_P(Stability, RestStability, ::testing::Values(Reactions::Equal, Reactions::Gradient));

// With every stiffness ×1000 the equilibria do not change (shape memory, membranes and fibres
// scale together), only the time scale does: activated as the healthy trunk is, the stiff trunk
// (the integrator compile picks) must run, and its particles stay in the range the healthy
// trunk's reach (~40 mm at full activation), with a ×1.5 margin.
TEST(Stability, StiffTrunkStaysInTheHealthyRange) {
  SceneSpec spec = trunk_spec();
  spec.activation.table = Table{{{0, 0}, {0.2, 1}, {10, 1}}};
  auto largest_displacement = [](const SceneSpec& scene, int steps) {
    const Model model = compile(scene);
    State state = initial_state(model);
    double worst = 0;
    for (int i = 0; i < steps; ++i) {
      const Status status = step(model, state);
      EXPECT_TRUE(status.ok()) << "step " << i << ": " << status.message;
      if (!status.ok()) break;
      for (int p = 0; p < model.n; ++p) worst = std::max(worst, (state.x[p] - model.rest[p]).norm());
    }
    return worst;
  };
  const double healthy = largest_displacement(spec, 600);
  EXPECT_GT(healthy, 10);
  EXPECT_LT(healthy, 100);
  scale_stiffness(spec, 1000);
  const double stiff = largest_displacement(spec, 300);
  EXPECT_GT(stiff, healthy / 1.5);
  EXPECT_LE(stiff, 1.5 * healthy);
}

TEST(Stability, RefusesWhatItCannotSubstep) {
  // With max_substeps = 1 the stiff trunk cannot be sub-stepped: compile must say so.
  SceneSpec spec = trunk_spec();
  scale_stiffness(spec, 1000);
  spec.integrator.max_substeps = 1;
  spec.integrator.type = IntegratorType::SemiImplicitEuler;
  const std::string what = compile_refusal(spec);
  EXPECT_NE(what.find("time_step"), std::string::npos) << what;
  EXPECT_NE(what.find("substeps"), std::string::npos) << what;
}

}  // namespace
}  // namespace phrenic::sim

namespace phrenic::sim {
namespace {

// Every internal force is minus the gradient of internal_energy(): shape memory (full frames and
// distance memory) and fibres, on the perturbed trunk, by central differences.
TEST(ForcesEnergy, GradientReactionsAreMinusTheEnergyGradient) {
  auto scene = pipeline::load_scene(PHRENIC_SAMPLES "/trunk-healthy.yaml");
  scene.spec.reactions = Reactions::Gradient;
  const Model model = compile(scene.spec);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-3, 3);   // mm
  std::vector<Vec3> x = model.rest;
  for (int p : model.active) x[p] += Vec3(uni(rng), uni(rng), uni(rng));
  const double a = 0.6;
  std::vector<Vec3> f(model.n);
  internal_forces(model, x, a, f);
  double worst = 0, largest = 0;
  const double h = 1e-4;
  for (int p = 0; p < model.n; ++p)
    for (int k = 0; k < 3; ++k) {
      std::vector<Vec3> xp = x, xm = x;
      xp[p][k] += h;
      xm[p][k] -= h;
      const double fd = -(internal_energy(model, xp, a) - internal_energy(model, xm, a)) / (2 * h);
      worst = std::max(worst, std::abs(fd - f[p][k]));
      largest = std::max(largest, std::abs(f[p][k]));
    }
  ASSERT_GT(largest, 1.0);   // the perturbation loads the springs
  EXPECT_LE(worst, 1e-6 * largest) << "largest force " << largest;
}

}  // namespace
}  // namespace phrenic::sim
