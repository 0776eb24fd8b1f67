// Volumes of closed meshes (mesh::signed_volume), their gradients, the exact projection onto a
// target volume and the cubic solver behind it (sim/volume.hpp), checked against analytic answers,
// independent oracles and finite differences.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iterator>
#include <set>
#include <random>
#include <string>
#include <vector>

#include "io/pml.hpp"
#include "pipeline/pml_geometry.hpp"
#include "sim/geometry.hpp"
#include "sim/model.hpp"
#include "sim/step.hpp"
#include "sim/volume.hpp"
#include "test_util.hpp"

namespace phrenic::sim {
namespace {

using test::camitk;
using test::max_norm;

struct Mesh {
  std::vector<Vec3> x;
  Triangles tris;
};

// An independent signed volume: 1/6 Σ det[a − o, b − o, c − o] in long double, about the
// vertex centroid (not the triangles' centroid reference_point uses).
double oracle_volume(const std::vector<Vec3>& x, const Triangles& tris) {
  return test::oracle_volume_about(x, tris, test::vertex_centroid(x));
}

double volume_about_centroid(const std::vector<Vec3>& x, const Triangles& tris) {
  return mesh::signed_volume(x, tris, reference_point(x, tris));
}

// Flips every triangle when the mesh encloses a negative volume (inward orientation).
void orient_outward(Mesh& m) {
  ASSERT_TRUE(mesh::orient_consistently(m.tris));
  if (oracle_volume(m.x, m.tris) < 0)
    for (auto& t : m.tris) std::swap(t[1], t[2]);
}

// The regular icosahedron of edge 2 ((0, ±1, ±φ) and cyclic permutations), outward faces.
Mesh unit_icosahedron() {
  Mesh m;
  m.x = test::icosahedron_vertices();
  m.tris = test::icosahedron_triangles();
  return m;
}

// An icosphere of radius r about c, `levels` midpoint subdivisions (sim::subdivide), every
// vertex at distance r (1 + noise·u), u uniform in [−1, 1].
Mesh noisy_icosphere(int levels, double r, const Vec3& c, double noise, std::mt19937& rng) {
  Mesh m = unit_icosahedron();
  for (int l = 0; l < levels; ++l) {
    std::vector<std::array<int, 2>> parents;
    subdivide(m.x, {&m.tris}, {}, parents);
  }
  std::uniform_real_distribution<double> u(-1, 1);
  for (auto& p : m.x) p = c + r * (1 + noise * u(rng)) * p.normalized();
  orient_outward(m);
  return m;
}

// A star-shaped closed mesh: a latitude/longitude sphere (two poles, `rings` rings of `segments`
// vertices) whose every vertex gets an independent random radius in [0.5 r, 1.5 r].
Mesh random_star(int rings, int segments, double r, const Vec3& c, std::mt19937& rng) {
  std::uniform_real_distribution<double> radius(0.5 * r, 1.5 * r);
  Mesh m;
  auto add = [&](double theta, double phi) {
    const Vec3 d(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
    m.x.push_back(c + radius(rng) * d);
  };
  add(0, 0);   // north pole: 0
  for (int i = 1; i <= rings; ++i)
    for (int j = 0; j < segments; ++j) add(M_PI * i / (rings + 1), 2 * M_PI * j / segments);
  add(M_PI, 0);   // south pole: last
  const int south = int(m.x.size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
  for (int j = 0; j < segments; ++j) {
    m.tris.push_back({0, ring(1, j + 1), ring(1, j)});
    m.tris.push_back({south, ring(rings, j), ring(rings, j + 1)});
  }
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      m.tris.push_back({ring(i, j), ring(i, j + 1), ring(i + 1, j)});
      m.tris.push_back({ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j)});
    }
  orient_outward(m);
  return m;
}

// Moves every vertex by a random vector of length up to `amount`.
void perturb(std::vector<Vec3>& x, double amount, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  for (auto& p : x) {
    Vec3 d;
    do d = Vec3(u(rng), u(rng), u(rng));
    while (d.norm() > 1);
    p += amount * d;
  }
}

// The icosahedron of icosahedron.pml: atoms, and the TRIANGLE cells of its informative components.
Mesh pml_icosahedron() {
  const io::PmlModel pml = io::read_pml(camitk("icosahedron.pml"));
  Mesh m;
  for (const auto& a : pml.atom_list) m.x.push_back(a.position);
  std::function<void(const io::PmlMultiComponent&)> walk = [&](const io::PmlMultiComponent& mc) {
    for (const auto& sc : mc.components)
      for (const auto& cell : sc.cells)
        if (cell.type == "TRIANGLE") {
          EXPECT_EQ(cell.atoms.size(), 3u);
          m.tris.push_back({pml.find_atom(cell.atoms[0]), pml.find_atom(cell.atoms[1]),
                            pml.find_atom(cell.atoms[2])});
        }
    for (const auto& child : mc.children) walk(child);
  };
  if (pml.informative) walk(*pml.informative);
  return m;
}

// ---------------------------------------------------------------------------------------------
// mesh::signed_volume

TEST(VolumeMesh, UnitIcosahedronIsAnalytic) {
  // Edge 2, coordinates exact up to the rounding of φ: V = 5/12 (3 + √5) · 2³ to round-off.
  const Mesh m = unit_icosahedron();
  const double analytic = 5.0 / 12 * (3 + std::sqrt(5.0)) * 8;
  EXPECT_NEAR(volume_about_centroid(m.x, m.tris), analytic, 1e-14 * analytic);
  EXPECT_NEAR(mesh::signed_volume(m.x, m.tris, Vec3::Zero()), analytic, 1e-14 * analytic);
}

TEST(VolumeMesh, PmlIcosahedronMatchesAnalyticWithinCoordinateRounding) {
  Mesh m = pml_icosahedron();
  ASSERT_EQ(m.x.size(), 12u);
  ASSERT_EQ(m.tris.size(), 20u);
  // The mesh is closed: each of its 30 edges is used by exactly two triangles.
  const auto edges = mesh::edge_counts(m.tris);
  ASSERT_EQ(edges.size(), 30u);
  for (const auto& [e, count] : edges) EXPECT_EQ(count, 2) << e.first << "-" << e.second;
  orient_outward(m);

  const double a = 50;
  const double analytic = 5.0 / 12 * (3 + std::sqrt(5.0)) * a * a * a;   // 272711.87 mm³
  const double v = volume_about_centroid(m.x, m.tris);

  // Tolerance: CamiTK prints coordinates with 6 significant digits, so each coordinate x is
  // within δ(x) = ½·10^(⌊log10|x|⌋ − 5) of the exact vertex (0 is exact, by symmetry). V is
  // affine in each coordinate, so to first order |ΔV| ≤ Σ |∂V/∂x| δ(x); the second-order terms
  // (δ² · edge ≈ 1e-5 mm³) are covered by a 2 % margin. This gives 3.36 mm³, i.e. a relative
  // 1.23e-5 (the file is 3.16 mm³ off: its coordinates are rounded as coarsely as 6 digits allow).
  std::vector<Vec3> grad(m.x.size(), Vec3::Zero());
  volume_gradient(m.x, m.tris, reference_point(m.x, m.tris), grad);
  double bound = 0;
  for (size_t i = 0; i < m.x.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const double c = m.x[i][k];
      const double delta = c == 0 ? 0 : 0.5 * std::pow(10.0, std::floor(std::log10(std::abs(c))) - 5);
      bound += std::abs(grad[i][k]) * delta;
    }
  bound *= 1.02;
  EXPECT_GT(bound, 0);
  EXPECT_LT(bound, 2e-5 * analytic);   // the derivation itself is sane
  EXPECT_NEAR(v, analytic, bound) << "relative tolerance " << bound / analytic;
  EXPECT_NEAR(v, oracle_volume(m.x, m.tris), 1e-12 * analytic);
}

TEST(VolumeMesh, PmlIcosahedronThroughGeometryFromPml) {
  // The same surface reaches the simulator through pipeline::geometry_from_pml: the facet of
  // region #0 (merged into the component "icosahedron") and "Facet of Chapeau(5)" together are
  // the closed surface; compile() gives it the volume of the raw cells.
  Mesh raw = pml_icosahedron();
  orient_outward(raw);
  const double expected = volume_about_centroid(raw.x, raw.tris);
  SceneSpec spec;
  spec.geometry = pipeline::geometry_from_pml(io::read_pml(camitk("icosahedron.pml")), "icosahedron.pml");
  std::vector<std::string> names;
  size_t triangles = 0;
  for (const auto& c : spec.geometry.components)
    if (c.name == "icosahedron" || c.name == "Facet of Chapeau(5)") {
      names.push_back(c.name);
      triangles += c.triangles.size();
    }
  ASSERT_EQ(names.size(), 2u);
  EXPECT_EQ(triangles, 20u);
  for (const auto& name : names) {
    MaterialSpec m;
    m.component = name;
    m.k_elasticity = 0;
    m.particle_mass = 1;
    spec.materials.push_back(m);
  }
  VolumeSpec v;
  v.name = "ico";
  v.components = names;
  v.constrained = true;
  spec.volumes = {v};
  const Model model = compile(spec);
  ASSERT_EQ(model.volumes.size(), 1u);
  EXPECT_NEAR(model.volumes[0].rest, expected, 1e-12 * expected);
  EXPECT_NEAR(volume_of(model, model.volumes[0], model.rest), expected, 1e-12 * expected);
}

TEST(VolumeMesh, IndependentOfTheReferencePoint) {
  const Mesh m = pml_icosahedron();
  const double v = volume_about_centroid(m.x, m.tris);
  // Near points (the centroid, a vertex, the file's origin ~100 mm away, a point outside):
  // the closed-surface volume does not depend on o, to round-off.
  for (const Vec3& o : {Vec3(m.x[3]), Vec3(0, 0, 0), Vec3(80, -40, 200), Vec3(0, 99, 0)})
    EXPECT_NEAR(mesh::signed_volume(m.x, m.tris, o), v, 1e-12 * std::abs(v)) << o.transpose();
  // Far away (1e4 mm): each triple product is ~|o|/size ≈ 200 times larger than the volume it
  // contributes, so some digits are lost but the answer is still the same to ~1e-10.
  const Vec3 far(1e4, -7e3, 5e3);
  EXPECT_NEAR(mesh::signed_volume(m.x, m.tris, far), v, 1e-9 * std::abs(v));
  // Translating the mesh far away and using reference_point keeps every digit.
  std::vector<Vec3> moved = m.x;
  for (auto& p : moved) p += far;
  EXPECT_NEAR(volume_about_centroid(moved, m.tris), v, 1e-12 * std::abs(v));
  // reference_point is the centroid of the triangles' corners: here (by symmetry) the centre.
  const Vec3 o = reference_point(m.x, m.tris);
  Vec3 corner_mean = Vec3::Zero();
  for (const auto& t : m.tris) corner_mean += m.x[t[0]] + m.x[t[1]] + m.x[t[2]];
  corner_mean /= 3.0 * m.tris.size();
  EXPECT_LT((o - corner_mean).norm(), 1e-12);
}

TEST(VolumeMesh, RandomMeshesAgreeWithOracle) {
  std::mt19937 rng(101);
  const Mesh a = noisy_icosphere(2, 40, Vec3(300, -120, 900), 0.2, rng);
  const Mesh b = random_star(9, 14, 25, Vec3(-50, 700, 20), rng);
  for (const Mesh* m : {&a, &b}) {
    const double v = oracle_volume(m->x, m->tris);
    EXPECT_GT(v, 0);
    EXPECT_NEAR(volume_about_centroid(m->x, m->tris), v, 1e-13 * v);
  }
  // A noiseless icosphere of radius 40 (1280 faces) is inscribed in the ball: its volume is a
  // little below the ball's.
  std::mt19937 rng2(5);
  const Mesh s = noisy_icosphere(3, 40, Vec3::Zero(), 0, rng2);
  const double ball = 4.0 / 3 * M_PI * 40 * 40 * 40;
  const double v = volume_about_centroid(s.x, s.tris);
  EXPECT_LT(v, ball);
  EXPECT_GT(v, 0.98 * ball);
}

// ---------------------------------------------------------------------------------------------
// plane_capped_volume: an open height field under the plane s·x = top, closed by vertical walls.

// Height field y = f(x, z) on an n×n grid over [x0, x0 + L]×[z0, z0 + L].
Mesh height_field(int n, double L, double base, double amp, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  Mesh m;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) m.x.push_back(Vec3(10 + L * i / n, base + amp * u(rng), -5 + L * j / n));
  auto id = [&](int i, int j) { return i * (n + 1) + j; };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      // oriented with normals toward −y... then flipped below to +y (s·area > 0)
      m.tris.push_back({id(i, j), id(i + 1, j), id(i, j + 1)});
      m.tris.push_back({id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  const Vec3 s = Vec3::UnitY();
  for (auto& t : m.tris)
    if (s.dot((m.x[t[1]] - m.x[t[0]]).cross(m.x[t[2]] - m.x[t[0]])) < 0) std::swap(t[1], t[2]);
  return m;
}

TEST(VolumePlaneCapped, EqualsTheClosedSolidVolume) {
  // Oracle: close the height field explicitly (walls up to y = top along the grid's rim, a cap
  // fanned from the cap's centre) and take the closed mesh's volume.
  std::mt19937 rng(7);
  const int n = 6;
  const double L = 60, top = 130;
  Mesh m = height_field(n, L, 80, 12, rng);
  const Vec3 s = Vec3::UnitY();
  const double capped = plane_capped_volume(m.x, m.tris, s, top);

  Mesh closed = m;
  std::vector<std::vector<int>> loops;
  ASSERT_TRUE(mesh::boundary_loops(m.tris, loops));
  ASSERT_EQ(loops.size(), 1u);
  const auto& loop = loops[0];
  std::vector<int> upper;
  for (int p : loop) {
    Vec3 q = m.x[p];
    q.y() = top;
    upper.push_back(int(closed.x.size()));
    closed.x.push_back(q);
  }
  const int centre = int(closed.x.size());
  closed.x.push_back(Vec3(10 + L / 2, top, -5 + L / 2));
  for (size_t i = 0; i < loop.size(); ++i) {
    const size_t j = (i + 1) % loop.size();
    closed.tris.push_back({loop[j], loop[i], upper[i]});
    closed.tris.push_back({loop[j], upper[i], upper[j]});
    closed.tris.push_back({upper[j], upper[i], centre});
  }
  ASSERT_TRUE(mesh::orient_consistently(closed.tris));
  for (const auto& [e, count] : mesh::edge_counts(closed.tris)) ASSERT_EQ(count, 2);
  const double oracle = std::abs(oracle_volume(closed.x, closed.tris));
  EXPECT_GT(capped, 0);   // surface normals along +s: the volume above it counts positive
  EXPECT_NEAR(capped, oracle, 1e-12 * oracle);
  // A flat square at height 80 under top = 130: 60 · 60 · 50 exactly.
  Mesh flat = m;
  for (auto& p : flat.x) p.y() = 80;
  EXPECT_NEAR(plane_capped_volume(flat.x, flat.tris, s, top), 60.0 * 60 * 50, 1e-9);
}

// ---------------------------------------------------------------------------------------------
// Gradients against central differences. V is affine in each single coordinate (each triple
// product is linear in each of its vertices) and the plane-capped volume is quadratic in each,
// so central differences are exact up to round-off: the tolerance is a round-off one.

double max_difference(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, (a[i] - b[i]).norm());
  return m;
}

TEST(VolumeGradient, MatchesCentralDifferences) {
  std::mt19937 rng(11);
  Mesh a = noisy_icosphere(1, 30, Vec3(120, 40, -60), 0.3, rng);
  Mesh b = random_star(5, 8, 20, Vec3(0, 500, 0), rng);
  perturb(b.x, 4, rng);
  for (Mesh* m : {&a, &b}) {
    const Vec3 o = m->x[0] + Vec3(3, -2, 5);   // any fixed origin
    std::vector<Vec3> g(m->x.size(), Vec3::Zero());
    volume_gradient(m->x, m->tris, o, g);
    const auto fd = test::central_differences(
        [&](const std::vector<Vec3>& x) { return mesh::signed_volume(x, m->tris, o); }, m->x, 0.5);
    EXPECT_LT(max_difference(g, fd), 1e-9 * max_norm(g));
    // The gradient of a closed surface's volume sums to zero (translation invariance) and
    // Σ x·∇V = 3V about the origin (V is homogeneous of degree 3).
    Vec3 sum = Vec3::Zero();
    double euler = 0;
    for (size_t i = 0; i < g.size(); ++i) {
      sum += g[i];
      euler += (m->x[i] - o).dot(g[i]);
    }
    const double v = mesh::signed_volume(m->x, m->tris, o);
    EXPECT_LT(sum.norm(), 1e-12 * max_norm(g) * g.size());
    EXPECT_NEAR(euler, 3 * v, 1e-12 * v);
  }
}

TEST(VolumeGradient, AddVolumeGradientScalesAndAccumulates) {
  std::mt19937 rng(12);
  const Mesh m = noisy_icosphere(1, 25, Vec3(-30, 200, 10), 0.25, rng);
  Model model;
  Model::Volume v;
  v.triangles = m.tris;
  const double scale = -2.5;
  std::vector<Vec3> grad(m.x.size(), Vec3(1, 2, 3));   // accumulates onto what is there
  add_volume_gradient(model, v, m.x, scale, grad);
  const auto fd = test::central_differences(
      [&](const std::vector<Vec3>& x) { return volume_of(model, v, x); }, m.x, 0.25);
  std::vector<Vec3> expected(m.x.size());
  for (size_t i = 0; i < fd.size(); ++i) expected[i] = Vec3(1, 2, 3) + scale * fd[i];
  EXPECT_LT(max_difference(grad, expected), 1e-9 * std::abs(scale) * max_norm(fd));
}

TEST(VolumeGradient, PlaneCappedMatchesCentralDifferences) {
  std::mt19937 rng(13);
  Mesh m = height_field(5, 40, 60, 10, rng);
  perturb(m.x, 3, rng);   // no longer a height field over a grid: any open surface
  const Vec3 s = Vec3(0.2, 1, -0.3).normalized();
  const double top = 95;
  std::vector<Vec3> g(m.x.size(), Vec3::Zero());
  plane_capped_gradient(m.x, m.tris, s, top, 1.0, g);
  const auto fd = test::central_differences(
      [&](const std::vector<Vec3>& x) { return plane_capped_volume(x, m.tris, s, top); }, m.x, 0.5);
  EXPECT_LT(max_difference(g, fd), 1e-9 * max_norm(fd));

  // Through the model: add_volume_gradient on a plane-capped volume.
  Model model;
  model.measures.superior = s;
  Model::Volume v;
  v.triangles = m.tris;
  v.plane_cap = true;
  v.top = top;
  EXPECT_NEAR(volume_of(model, v, m.x), plane_capped_volume(m.x, m.tris, s, top), 1e-9);
  std::vector<Vec3> g2(m.x.size(), Vec3::Zero());
  add_volume_gradient(model, v, m.x, 3.0, g2);
  for (auto& e : g2) e /= 3.0;
  EXPECT_LT(max_difference(g2, fd), 1e-9 * max_norm(fd));
}

TEST(VolumeCubic, CoefficientsMatchVolumesAlongTheDirection) {
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> u(-1, 1);
  Mesh a = noisy_icosphere(1, 30, Vec3(10, 300, -20), 0.3, rng);
  Mesh b = random_star(6, 9, 20, Vec3(-400, 0, 100), rng);
  for (Mesh* m : {&a, &b}) {
    std::vector<Vec3> g(m->x.size());
    for (auto& e : g) e = 8 * Vec3(u(rng), u(rng), u(rng));
    const Vec3 o = reference_point(m->x, m->tris);
    const auto c = volume_cubic(m->x, g, m->tris, o);
    // c0 is the volume, c1 the directional derivative ∇V·g.
    const double v0 = mesh::signed_volume(m->x, m->tris, o);
    EXPECT_NEAR(c[0], v0, 1e-13 * std::abs(v0));
    std::vector<Vec3> grad(m->x.size(), Vec3::Zero());
    volume_gradient(m->x, m->tris, o, grad);
    double d1 = 0, d1_abs = 0;
    for (size_t i = 0; i < g.size(); ++i) {
      d1 += grad[i].dot(g[i]);
      d1_abs += std::abs(grad[i].dot(g[i]));
    }
    EXPECT_NEAR(c[1], d1, 1e-12 * d1_abs);
    // V(x + λ g) evaluated directly, for six λ (a cubic is fixed by four of them).
    for (double lambda : {-1.5, -0.6, -0.1, 0.35, 1.0, 2.2}) {
      std::vector<Vec3> y = m->x;
      for (size_t i = 0; i < y.size(); ++i) y[i] += lambda * g[i];
      const double direct = mesh::signed_volume(y, m->tris, o);
      const double poly = ((c[3] * lambda + c[2]) * lambda + c[1]) * lambda + c[0];
      const double scale = std::abs(c[0]) + std::abs(c[1] * lambda) + std::abs(c[2] * lambda * lambda) +
                           std::abs(c[3] * lambda * lambda * lambda);
      EXPECT_NEAR(poly, direct, 1e-12 * scale) << "lambda " << lambda;
    }
    // And the coefficients recovered by an exact cubic fit through λ = −1, 0, 1, 2:
    // c1 = (−2V(−1) − 3V(0) + 6V(1) − V(2))/6, c2 = (V(−1) − 2V(0) + V(1))/2,
    // c3 = (−V(−1) + 3V(0) − 3V(1) + V(2))/6.
    auto at = [&](double lambda) {
      std::vector<Vec3> y = m->x;
      for (size_t i = 0; i < y.size(); ++i) y[i] += lambda * g[i];
      return mesh::signed_volume(y, m->tris, o);
    };
    const double vm = at(-1), v00 = at(0), vp = at(1), v2 = at(2);
    const double scale = std::abs(vm) + std::abs(v00) + std::abs(vp) + std::abs(v2);
    EXPECT_NEAR(c[1], (-2 * vm - 3 * v00 + 6 * vp - v2) / 6, 1e-12 * scale);
    EXPECT_NEAR(c[2], (vm - 2 * v00 + vp) / 2, 1e-12 * scale);
    EXPECT_NEAR(c[3], (-vm + 3 * v00 - 3 * vp + v2) / 6, 1e-12 * scale);
    EXPECT_GT(std::abs(c[3]), 1e-6 * scale);   // the direction really exercises the cubic term
  }
}

// ---------------------------------------------------------------------------------------------
// cubic_root_nearest_zero

// Coefficients (c0, c1, c2, c3) of s (λ − r1)(λ − r2)(λ − r3).
std::array<double, 4> from_roots(double s, double r1, double r2, double r3) {
  return {-s * r1 * r2 * r3, s * (r1 * r2 + r2 * r3 + r1 * r3), -s * (r1 + r2 + r3), s};
}

// Oracle: bisection in long double on a sign change of the cubic in [lo, hi].
double bisect(const std::array<double, 4>& c, long double lo, long double hi) {
  auto f = [&](long double x) { return ((c[3] * x + c[2]) * x + c[1]) * x + c[0]; };
  long double flo = f(lo);
  for (int it = 0; it < 200; ++it) {
    const long double mid = (lo + hi) / 2;
    const long double fm = f(mid);
    if ((fm < 0) == (flo < 0)) {
      lo = mid;
      flo = fm;
    } else {
      hi = mid;
    }
  }
  return double((lo + hi) / 2);
}

double root_of(const std::array<double, 4>& c, bool* found = nullptr) {
  double r = std::nan("");
  const bool ok = cubic_root_nearest_zero(c, r);
  if (found) *found = ok;
  EXPECT_TRUE(ok) << "no root found for " << c[0] << " + " << c[1] << " λ + " << c[2] << " λ² + " << c[3] << " λ³";
  return r;
}

TEST(VolumeCubicRoot, ThreeRealRoots) {
  EXPECT_NEAR(root_of(from_roots(1, 1, -2, 3)), 1, 1e-12);
  EXPECT_NEAR(root_of(from_roots(2, -0.25, 4, -7)), -0.25, 1e-12 * 0.25);
  EXPECT_NEAR(root_of(from_roots(-3, 5, 6, 0.125)), 0.125, 1e-12 * 0.125);
  // Large and tiny scales of the coefficients change nothing.
  EXPECT_NEAR(root_of(from_roots(1e12, 2, -3, 9)), 2, 2e-12);
  EXPECT_NEAR(root_of(from_roots(1e-12, 2, -3, 9)), 2, 2e-12);
  // Random well-separated roots.
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-10, 10), s(0.1, 10);
  for (int trial = 0; trial < 200; ++trial) {
    double r[3];
    do {
      for (double& v : r) v = u(rng);
      std::sort(r, r + 3);
    } while (r[1] - r[0] < 0.5 || r[2] - r[1] < 0.5 || std::min({std::abs(r[0]), std::abs(r[1]), std::abs(r[2])}) < 0.1);
    const double nearest = *std::min_element(r, r + 3, [](double a, double b) { return std::abs(a) < std::abs(b); });
    const auto c = from_roots(trial % 2 ? s(rng) : -s(rng), r[0], r[1], r[2]);
    EXPECT_NEAR(root_of(c), nearest, 1e-11 * std::abs(nearest)) << r[0] << " " << r[1] << " " << r[2];
  }
}

TEST(VolumeCubicRoot, OneRealRoot) {
  // (λ − 2)(λ² + λ + 1): the quadratic factor has no real root.
  EXPECT_NEAR(root_of({-2, -1, -1, 1}), 2, 2e-12);
  // (λ + 0.3)(λ² − 2λ + 5) scaled by −4.
  const double s = -4;
  EXPECT_NEAR(root_of({s * 1.5, s * 4.4, s * -1.7, s}), -0.3, 0.3e-12);
  // A volume-projection-like cubic: large constant, small curvature.
  const std::array<double, 4> c{-1.0e5, 3.0e4, 1.0e2, 1.0};
  const double r = root_of(c);
  const double f = ((c[3] * r + c[2]) * r + c[1]) * r + c[0];
  EXPECT_LT(std::abs(f), 1e-10 * 1e5);
  EXPECT_NEAR(r, bisect(c, 0, 10), 1e-12 * std::abs(r));
}

TEST(VolumeCubicRoot, DoubleAndTripleRoots) {
  // Triple root: (λ − 2)³. Multiple roots are only determined to ~eps^(1/m) by perturbations,
  // but these coefficients are exact, so the answer must be close.
  EXPECT_NEAR(root_of(from_roots(1, 2, 2, 2)), 2, 1e-5);
  // Double root farther than the simple root: (λ − 3)²(λ − 1) → 1.
  EXPECT_NEAR(root_of(from_roots(1, 3, 3, 1)), 1, 1e-12);
  // Double root nearest zero: (λ − 1)²(λ + 2) → 1, not −2.
  EXPECT_NEAR(root_of(from_roots(1, 1, 1, -2)), 1, 1e-7);
  // Same, mirrored and scaled: 5 (λ + 0.5)²(λ − 4) → −0.5.
  EXPECT_NEAR(root_of(from_roots(5, -0.5, -0.5, 4)), -0.5, 1e-7);
  // Nearly double roots nearest zero: two real roots 1e-9 (or 1e-12) apart near 1 (near 0.01),
  // the third far away. Rounding may merge the close pair into a double root, never drop it:
  // the answer is the pair (to √eps-ish accuracy), not the far root.
  EXPECT_NEAR(root_of(from_roots(1, 1, 1 + 1e-9, -2)), 1, 1e-6);
  EXPECT_NEAR(root_of(from_roots(3, 0.01, 0.01 + 1e-12, 5)), 0.01, 1e-8);
}

TEST(VolumeCubicRoot, DegenerateLeadingCoefficients) {
  // Quadratic: 2λ² − 3λ + 1 = (2λ − 1)(λ − 1) → 0.5.
  EXPECT_NEAR(root_of({1, -3, 2, 0}), 0.5, 1e-15);
  // Quadratic with a negative nearest root: λ² + 9λ − 10 = (λ + 10)(λ − 1) → 1; and
  // λ² + 11λ + 10 → −1.
  EXPECT_NEAR(root_of({-10, 9, 1, 0}), 1, 1e-15);
  EXPECT_NEAR(root_of({10, 11, 1, 0}), -1, 1e-15);
  // Linear: 4λ − 2 → 0.5; and with c1 tiny but the only term: 1e-20 λ + 3e-20 → −3.
  EXPECT_NEAR(root_of({-2, 4, 0, 0}), 0.5, 1e-15);
  EXPECT_NEAR(root_of({3e-20, 1e-20, 0, 0}), -3, 1e-15 * 3);
  // Tiny c3: 1e-18 λ³ + λ² − 3λ + 2 has roots near 1, 2 (and one near −1e18) → ≈ 1.
  {
    const std::array<double, 4> c{2, -3, 1, 1e-18};
    const double r = root_of(c);
    EXPECT_NEAR(r, bisect(c, 0.5, 1.5), 1e-12);
  }
  // Small but not negligible c3 = 1e-9: roots near 1 and 2 shift by ~1e-9; the solver must
  // still return the exact nearest root of the full cubic.
  {
    const std::array<double, 4> c{2, -3, 1, 1e-9};
    const double r = root_of(c);
    const double oracle = bisect(c, 0.5, 1.5);
    EXPECT_GT(std::abs(oracle - 1), 1e-10);   // the cubic term matters at this precision
    EXPECT_NEAR(r, oracle, 1e-12);
  }
  // Tiny c2 and c3 relative to c1: λ³·1e-17 + λ²·1e-16 + λ − 0.25 → ≈ 0.25.
  {
    const std::array<double, 4> c{-0.25, 1, 1e-16, 1e-17};
    EXPECT_NEAR(root_of(c), bisect(c, 0, 1), 1e-15);
  }
}

TEST(VolumeCubicRoot, NoRealRoot) {
  double r = 123;
  EXPECT_FALSE(cubic_root_nearest_zero({1, 0, 0, 0}, r)) << "constant 1 has no root, got " << r;
  EXPECT_FALSE(cubic_root_nearest_zero({-3.5, 0, 0, 0}, r)) << "constant has no root, got " << r;
  // λ² + 1 (exact quadratic, c3 = 0): no real root.
  EXPECT_FALSE(cubic_root_nearest_zero({1, 0, 1, 0}, r)) << "λ² + 1 has no real root, got " << r;
  // The zero polynomial's "nearest root" is 0; a zero constant term gives 0 too.
  EXPECT_TRUE(cubic_root_nearest_zero({0, 5, 1, 2}, r));
  EXPECT_EQ(r, 0);
}

// ---------------------------------------------------------------------------------------------
// project_volume

// Projects and checks: the volume is the target to 1e-12, held axes are bit-for-bit unchanged,
// and every particle moved along w_i ∇V(x̂)_i with one common λ.
void check_projection(const Mesh& rest, std::vector<Vec3> x, const std::vector<Vec3>& w) {
  const double target = volume_about_centroid(rest.x, rest.tris);
  std::vector<int> particles(x.size());
  for (size_t i = 0; i < x.size(); ++i) particles[i] = int(i);
  const std::vector<Vec3> before_x = x;
  std::vector<Vec3> grad(x.size(), Vec3::Zero());
  volume_gradient(x, rest.tris, reference_point(x, rest.tris), grad);
  std::vector<Vec3> scratch(x.size(), Vec3::Zero());
  double before = std::nan("");
  ASSERT_TRUE(project_volume(x, rest.tris, w, particles, target, scratch, before));
  // `before` reports the volume of the configuration it was given.
  const double v_hat = oracle_volume(before_x, rest.tris);
  EXPECT_NEAR(before, v_hat, 1e-12 * std::abs(v_hat));
  const double v = volume_about_centroid(x, rest.tris);
  EXPECT_LE(std::abs(v - target) / target, 1e-12) << "V = " << v << ", V0 = " << target;
  EXPECT_NEAR(oracle_volume(x, rest.tris), target, 1e-12 * target);
  // Common λ from the largest weighted gradient component.
  double lambda = 0, biggest = 0;
  for (size_t i = 0; i < x.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const double gk = w[i][k] * grad[i][k];
      if (std::abs(gk) > biggest) {
        biggest = std::abs(gk);
        lambda = (x[i][k] - before_x[i][k]) / gk;
      }
    }
  double move = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    for (int k = 0; k < 3; ++k)
      if (w[i][k] == 0) {
        EXPECT_EQ(x[i][k], before_x[i][k]) << "held particle " << i << " axis " << k;
      }
    move = std::max(move, (x[i] - before_x[i]).norm());
    const Vec3 expected = before_x[i] + lambda * w[i].cwiseProduct(grad[i]);
    EXPECT_LT((x[i] - expected).norm(), 1e-9 * (1 + move)) << "particle " << i;
  }
}

TEST(VolumeProjection, RestoresVolumeAfterRandomPerturbations) {
  std::mt19937 rng(31);
  std::vector<Mesh> meshes;
  meshes.push_back(pml_icosahedron());
  orient_outward(meshes.back());
  meshes.push_back(noisy_icosphere(2, 60, Vec3(20, 850, -40), 0.15, rng));
  meshes.push_back(noisy_icosphere(3, 35, Vec3(-200, 400, 90), 0.3, rng));
  meshes.push_back(random_star(10, 16, 45, Vec3(0, 0, 0), rng));
  meshes.push_back(random_star(4, 7, 10, Vec3(5e3, -5e3, 1e3), rng));
  for (size_t k = 0; k < meshes.size(); ++k) {
    SCOPED_TRACE("mesh " + std::to_string(k));
    const Mesh& rest = meshes[k];
    double size = 0;   // radius about the centroid
    const Vec3 c = reference_point(rest.x, rest.tris);
    for (const auto& p : rest.x) size = std::max(size, (p - c).norm());
    for (int trial = 0; trial < 5; ++trial) {
      std::vector<Vec3> x = rest.x;
      perturb(x, 0.2 * size, rng);   // up to 20 % of the size
      check_projection(rest, x, std::vector<Vec3>(x.size(), Vec3::Ones()));
    }
  }
}

TEST(VolumeProjection, HeldParticlesDoNotMove) {
  std::mt19937 rng(32);
  const Mesh rest = noisy_icosphere(2, 50, Vec3(0, 700, 0), 0.2, rng);
  std::uniform_int_distribution<int> pick(0, 3);
  std::uniform_real_distribution<double> mass(0.2, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<Vec3> w(rest.x.size());
    for (auto& e : w) {
      switch (pick(rng)) {
        case 0: e = Vec3::Zero(); break;                         // held
        case 1: e = Vec3(1, 0, 1); break;                        // y held only
        default: e = Vec3::Constant(mass(rng)); break;           // relative inverse masses
      }
    }
    std::vector<Vec3> x = rest.x;
    perturb(x, 10, rng);
    check_projection(rest, x, w);
  }
}

// Two closed boxes sharing the wall x = 1 (its vertices and, after subdivision, its midpoints):
// a double bubble. Components "left" and "right"; the wall belongs to both.
SceneSpec double_bubble(int levels, double scale) {
  std::vector<Vec3> x;
  for (int i = 0; i <= 2; ++i)
    for (int j = 0; j <= 1; ++j)
      for (int k = 0; k <= 1; ++k) x.push_back(scale * Vec3(i, j, k) + Vec3(100, 200, 300));
  auto id = [](int i, int j, int k) { return i * 4 + j * 2 + k; };
  // A box [i0, i0+1]×[0,1]×[0,1] as 12 triangles (orientation fixed by compile).
  auto box = [&](int i0) {
    std::vector<Tri> t;
    auto quad = [&](int a, int b, int c, int d) {
      t.push_back({a, b, c});
      t.push_back({a, c, d});
    };
    const int i1 = i0 + 1;
    quad(id(i0, 0, 0), id(i0, 1, 0), id(i0, 1, 1), id(i0, 0, 1));
    quad(id(i1, 0, 0), id(i1, 0, 1), id(i1, 1, 1), id(i1, 1, 0));
    quad(id(i0, 0, 0), id(i0, 0, 1), id(i1, 0, 1), id(i1, 0, 0));
    quad(id(i0, 1, 0), id(i1, 1, 0), id(i1, 1, 1), id(i0, 1, 1));
    quad(id(i0, 0, 0), id(i1, 0, 0), id(i1, 1, 0), id(i0, 1, 0));
    quad(id(i0, 0, 1), id(i0, 1, 1), id(i1, 1, 1), id(i1, 0, 1));
    return t;
  };
  std::vector<Tri> left = box(0), right = box(1);
  for (int l = 0; l < levels; ++l) {
    std::vector<std::array<int, 2>> parents;
    subdivide(x, {&left, &right}, {}, parents);
  }
  SceneSpec s;
  s.name = "double-bubble";
  s.geometry.positions = x;
  for (size_t p = 0; p < x.size(); ++p) {
    s.geometry.ids.push_back(int(p) + 1000);
    s.geometry.masses.push_back(1.0 + 0.01 * (p % 7));
  }
  auto component = [&](const std::string& name, const std::vector<Tri>& t) {
    GeometrySpec::Component c;
    c.name = name;
    c.triangles = t;
    std::set<int> used;
    for (const auto& tri : t) used.insert(tri.begin(), tri.end());
    c.particles.assign(used.begin(), used.end());
    return c;
  };
  s.geometry.components = {component("left", left), component("right", right)};
  for (const char* name : {"left", "right"}) {
    MaterialSpec m;
    m.component = name;
    m.kind = Kind::Elastic;
    m.k_elasticity = 0;   // no shape memory: only the constraints matter here
    s.materials.push_back(m);
    VolumeSpec v;
    v.name = std::string(name) + "_volume";
    v.components = {name};
    v.constrained = true;
    s.volumes.push_back(v);
  }
  return s;
}

TEST(VolumeProjection, SharedParticlesBothVolumesHold) {
  SceneSpec spec = double_bubble(2, 40);
  // Hold a few particles (every 9th) on all axes, and the y axis of every 5th.
  BoundarySpec held;
  held.name = "held";
  BoundarySpec y_held;
  y_held.name = "y_held";
  y_held.imposed = {false, true, false};
  for (size_t p = 0; p < spec.geometry.positions.size(); ++p) {
    if (p % 9 == 4) held.where.ids.push_back(spec.geometry.ids[p]);
    else if (p % 5 == 2) y_held.where.ids.push_back(spec.geometry.ids[p]);
  }
  spec.boundaries = {held, y_held};
  const Model model = compile(spec);
  ASSERT_EQ(model.volumes.size(), 2u);
  const double cube = 40.0 * 40 * 40;
  for (const auto& v : model.volumes) {
    EXPECT_NEAR(v.rest, cube, 1e-9 * cube) << v.name;
    EXPECT_TRUE(v.constrained);
  }
  // The volumes share the wall's particles.
  std::vector<int> shared;
  std::set_intersection(model.volumes[0].particles.begin(), model.volumes[0].particles.end(),
                        model.volumes[1].particles.begin(), model.volumes[1].particles.end(),
                        std::back_inserter(shared));
  EXPECT_EQ(shared.size(), 25u);   // a 5×5 grid after two subdivisions

  std::mt19937 rng(33);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<Vec3> x = model.rest;
    perturb(x, 0.2 * 40, rng);
    for (int p = 0; p < model.n; ++p)
      for (int k = 0; k < 3; ++k)
        if (model.free_axes[p][k] == 0) x[p][k] = model.rest[p][k];
    const std::vector<Vec3> before = x;
    std::vector<Vec3> scratch(model.n, Vec3::Zero());
    std::string why;
    ASSERT_TRUE(project_volumes(model, 0, x, scratch, why)) << why;
    for (const auto& v : model.volumes) {
      const double now = oracle_volume(x, v.triangles);
      EXPECT_LE(std::abs(now - v.rest) / v.rest, 1e-12) << v.name << ": " << now << " vs " << v.rest;
    }
    for (int p = 0; p < model.n; ++p)
      for (int k = 0; k < 3; ++k)
        if (model.projection_weight[p][k] == 0) {
          EXPECT_EQ(x[p][k], before[p][k]) << "particle " << p;
        }
  }
}

TEST(VolumeProjection, SharedParticlesFollowTheVolumeControl) {
  // V0(t) = V0 · rest_scale(t): both bubbles reach 1.3 and 0.8 times their rest volume.
  SceneSpec spec = double_bubble(1, 30);
  spec.volumes[0].rest_scale = Table{{{0, 1}, {1, 1.3}}};
  spec.volumes[1].rest_scale = Table{{{0, 1}, {1, 0.8}}};
  const Model model = compile(spec);
  std::vector<Vec3> x = model.rest;
  std::vector<Vec3> scratch(model.n, Vec3::Zero());
  std::string why;
  ASSERT_TRUE(project_volumes(model, 2.0, x, scratch, why)) << why;
  const double v0 = 30.0 * 30 * 30;
  EXPECT_LE(std::abs(oracle_volume(x, model.volumes[0].triangles) - 1.3 * v0) / (1.3 * v0), 1e-12);
  EXPECT_LE(std::abs(oracle_volume(x, model.volumes[1].triangles) - 0.8 * v0) / (0.8 * v0), 1e-12);
}

// A volume that cannot be kept: its control asks for 1.3 times its rest volume while none of its
// particles can move. The projection refuses, naming the volume and the cause.
TEST(VolumeProjection, AVolumeThatCannotBeKeptIsRefusedWithItsCause) {
  SceneSpec spec = double_bubble(1, 30);
  spec.volumes[0].rest_scale = Table{{{0, 1}, {1, 1.3}}};
  Model model = compile(spec);
  for (auto& w : model.projection_weight) w.setZero();   // every particle held
  std::vector<Vec3> x = model.rest;
  std::vector<Vec3> scratch(model.n, Vec3::Zero());
  std::string why;
  EXPECT_FALSE(project_volumes(model, 2.0, x, scratch, why));
  EXPECT_NE(why.find("volume '" + model.volumes[0].name + "' cannot be kept"), std::string::npos) << why;
  EXPECT_NE(why.find("all are held"), std::string::npos) << why;
  EXPECT_EQ(x, model.rest);
}

}  // namespace
}  // namespace phrenic::sim
