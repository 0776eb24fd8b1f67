// Exact point-to-surface distance (registration/distance.hpp, registration/cgal_distance.hpp):
// the closest point on a triangle in each of its seven Voronoi regions, the hierarchy against an
// independent brute-force oracle (long double, every point against every triangle) on random
// meshes and awkward points, hints, thread counts, the sign from pseudo-normals, boundary flags,
// CGAL's AABB tree as a second oracle, and what the constructors refuse.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Geometry>

#include "io/surface.hpp"
#include "registration/cgal_distance.hpp"
#include "registration/distance.hpp"
#include "sim/geometry.hpp"
#include "test_util.hpp"

namespace phrenic::registration {
namespace {

using V3 = Eigen::Vector3d;
using Tri = std::array<int, 3>;
using Rng = std::mt19937_64;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- the oracle ----------------------------------------------------------------------------
// Written without closest_point_on_triangle: the squared distance to a triangle is the smaller
// of the distances to its three segments and, when the foot of the perpendicular on the plane
// lies inside the triangle, the distance to the plane. The foot's barycentrics solve the 2×2
// normal equations [e0·e0 e0·e1; e0·e1 e1·e1](u, v) = ((p−a)·e0, (p−a)·e1), by Cramer's rule
// with the determinant as |e0 × e1|² (Lagrange's identity: no cancellation).
//
// Long double where the triangle is fat. A sliver's plane is ill-conditioned (rounding the edge
// vectors tilts it by about eps × length / height), so where the sine of the angle at a is under
// 0.01 the same formulas run in __float128: differences and products of doubles are then exact
// and the tilt is ~1e-34 × length / height. Exactly zero area (to 1e-25 in sine): the segments.

template <typename T>
struct P3 {
  T x[3];
  P3 operator-(const P3& o) const { return {{x[0] - o.x[0], x[1] - o.x[1], x[2] - o.x[2]}}; }
  P3 operator+(const P3& o) const { return {{x[0] + o.x[0], x[1] + o.x[1], x[2] + o.x[2]}}; }
  P3 operator*(T s) const { return {{x[0] * s, x[1] * s, x[2] * s}}; }
  T dot(const P3& o) const { return x[0] * o.x[0] + x[1] * o.x[1] + x[2] * o.x[2]; }
  T norm2() const { return dot(*this); }
  P3 cross(const P3& o) const {
    return {{x[1] * o.x[2] - x[2] * o.x[1], x[2] * o.x[0] - x[0] * o.x[2], x[0] * o.x[1] - x[1] * o.x[0]}};
  }
};

template <typename T>
P3<T> wide(const V3& v) {
  return {{T(v.x()), T(v.y()), T(v.z())}};
}

template <typename T>
T segment_d2(const P3<T>& p, const P3<T>& a, const P3<T>& b) {
  const P3<T> e = b - a;
  const T ee = e.norm2();
  T t = ee > 0 ? (p - a).dot(e) / ee : T(0);
  t = t < 0 ? T(0) : t > 1 ? T(1) : t;
  return (p - (a + e * t)).norm2();
}

template <typename T>
long double triangle_d2(const V3& pd, const V3& ad, const V3& bd, const V3& cd) {
  const P3<T> p = wide<T>(pd), a = wide<T>(ad), b = wide<T>(bd), c = wide<T>(cd);
  T best = segment_d2(p, a, b);
  for (T d : {segment_d2(p, b, c), segment_d2(p, c, a)}) best = d < best ? d : best;
  const P3<T> e0 = b - a, e1 = c - a, r = p - a, n = e0.cross(e1);
  const T nn = n.norm2();
  if (nn > T(1e-50L) * e0.norm2() * e1.norm2()) {
    const T u = r.cross(e1).dot(n) / nn, v = e0.cross(r).dot(n) / nn;
    if (u >= 0 && v >= 0 && u + v <= 1) {
      const T h = r.dot(n), plane = h * h / nn;
      best = plane < best ? plane : best;
    }
  }
  return (long double)best;
}

long double oracle_triangle_d2(const V3& p, const V3& a, const V3& b, const V3& c) {
  const P3<long double> e0 = wide<long double>(b) - wide<long double>(a), e1 = wide<long double>(c) - wide<long double>(a);
  const bool fat = e0.cross(e1).norm2() > 1e-4L * e0.norm2() * e1.norm2();
  return fat ? triangle_d2<long double>(p, a, b, c) : triangle_d2<__float128>(p, a, b, c);
}

double oracle_triangle(const io::Surface& s, int t, const V3& p) {
  const Tri& f = s.triangles[t];
  return double(std::sqrt(oracle_triangle_d2(p, s.vertices[f[0]], s.vertices[f[1]], s.vertices[f[2]])));
}

// The distance from p to the surface: every triangle, O(triangles).
double oracle_distance(const io::Surface& s, const V3& p) {
  long double best = std::numeric_limits<long double>::infinity();
  for (const Tri& f : s.triangles)
    best = std::min(best, oracle_triangle_d2(p, s.vertices[f[0]], s.vertices[f[1]], s.vertices[f[2]]));
  return double(std::sqrt(best));
}

// The tolerance of a distance at p: 1e-12 mm, scaled up beyond 1000 mm from the origin, where
// one rounding of a coordinate is already larger (1e-9 mm at 1e6 mm).
double tolerance(const V3& p) { return 1e-12 * std::max(1.0, p.norm() / 1000); }

// ---- meshes --------------------------------------------------------------------------------

io::Surface surface(std::vector<V3> vertices, std::vector<Tri> triangles) {
  io::Surface s;
  s.vertices = std::move(vertices);
  s.triangles = std::move(triangles);
  return s;
}

// `levels` midpoint subdivisions (sim::subdivide) of the icosahedron, vertices at radius r, outward.
io::Surface icosphere(int levels, double r) {
  io::Surface s = surface(test::icosahedron_vertices(), test::icosahedron_triangles());
  std::vector<std::array<int, 2>> parents;
  for (int l = 0; l < levels; ++l) sim::subdivide(s.vertices, {&s.triangles}, {}, parents);
  for (auto& v : s.vertices) v = r * v.normalized();
  return s;
}

// An n × n grid of unit squares in z = 0 split along a diagonal, heights uniform in ±noise,
// every triangle counter-clockwise seen from +z (so an oriented open patch, normals up).
io::Surface grid(int n, double noise, Rng& rng) {
  std::uniform_real_distribution<double> h(-noise, noise);
  io::Surface s;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) s.vertices.push_back({double(i), double(j), noise > 0 ? h(rng) : 0.0});
  auto at = [n](int i, int j) { return i * (n + 1) + j; };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      s.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      s.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return s;
}

V3 random_in_box(Rng& rng, double half) {
  std::uniform_real_distribution<double> u(-half, half);
  return {u(rng), u(rng), u(rng)};
}

V3 random_direction(Rng& rng) {
  std::normal_distribution<double> g;
  return V3(g(rng), g(rng), g(rng)).normalized();
}

// `count` independent triangles in a box of half-width 10, sizes log-uniform from 0.01 to 5.
io::Surface random_soup(int count, Rng& rng) {
  std::uniform_real_distribution<double> log_size(std::log(0.01), std::log(5.0));
  io::Surface s;
  for (int t = 0; t < count; ++t) {
    const V3 centre = random_in_box(rng, 10);
    const double size = std::exp(log_size(rng));
    for (int k = 0; k < 3; ++k) s.vertices.push_back(centre + size * random_in_box(rng, 1));
    s.triangles.push_back({3 * t, 3 * t + 1, 3 * t + 2});
  }
  return s;
}

// The awkward triangles, `count` of one kind added to a random soup of `count`.
enum class Awkward {
  Needles,     // one side 1e-9 to 1e-5 long, the others up to 5
  Slivers,     // every side long, the height 1e-9 to 1e-5 (the third corner near the middle)
  ZeroArea,    // exactly collinear corners, two coincident corners, three
  Duplicates,  // triangles of the soup repeated as they are, rotated and reversed
};

io::Surface awkward_soup(Awkward kind, int count, Rng& rng) {
  io::Surface s = random_soup(count, rng);
  std::uniform_int_distribution<int> pick(0, count - 1), small(-8, 8);
  std::uniform_real_distribution<double> log_width(std::log(1e-9), std::log(1e-5)), along(0.2, 0.8);
  auto add = [&s](const V3& a, const V3& b, const V3& c) {
    const int base = int(s.vertices.size());
    s.vertices.insert(s.vertices.end(), {a, b, c});
    s.triangles.push_back({base, base + 1, base + 2});
  };
  for (int t = 0; t < count; ++t) {
    const V3 a = random_in_box(rng, 10), d = random_in_box(rng, 3);
    const double width = std::exp(log_width(rng));
    const V3 i(small(rng), small(rng), small(rng)), j(small(rng), small(rng), small(rng));
    const Tri f = s.triangles[pick(rng)];
    switch (kind) {
      case Awkward::Needles: add(a, a + d, a + d + width * random_direction(rng)); break;
      case Awkward::Slivers: add(a, a + d, a + along(rng) * d + width * random_direction(rng)); break;
      case Awkward::ZeroArea:
        add(i, i + j, i + 2 * j);   // collinear, exactly (small integers)
        add(a, a, a + d);
        add(a, a, a);
        break;
      case Awkward::Duplicates:
        s.triangles.push_back(f);
        s.triangles.push_back({f[1], f[2], f[0]});
        s.triangles.push_back({f[2], f[1], f[0]});
        break;
    }
  }
  return s;
}

// Query points of every kind: on vertices, on edges, on faces, just off the surface, in the
// box around it, and 1e6 mm away.
std::vector<V3> query_points(const io::Surface& s, int per_kind, Rng& rng) {
  std::uniform_int_distribution<int> tri(0, int(s.triangles.size()) - 1), corner(0, 2);
  std::uniform_real_distribution<double> u(0, 1), offset(-1, 1);
  V3 lo = s.vertices[0], hi = s.vertices[0];
  for (const V3& v : s.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  const V3 centre = (lo + hi) / 2;
  const double half = (hi - lo).maxCoeff();
  std::vector<V3> points;
  for (int i = 0; i < per_kind; ++i) {
    const Tri& f = s.triangles[tri(rng)];
    const V3 &a = s.vertices[f[0]], &b = s.vertices[f[1]], &c = s.vertices[f[2]];
    const int k = corner(rng);
    points.push_back(s.vertices[f[k]]);
    points.push_back(s.vertices[f[k]] + u(rng) * (s.vertices[f[(k + 1) % 3]] - s.vertices[f[k]]));
    double x = u(rng), y = u(rng);
    if (x + y > 1) x = 1 - x, y = 1 - y;
    const V3 on_face = a + x * (b - a) + y * (c - a);
    points.push_back(on_face);
    points.push_back(on_face + 0.1 * offset(rng) * random_direction(rng));
    points.push_back(centre + random_in_box(rng, half));
    points.push_back(centre + 1e6 * random_direction(rng));
  }
  return points;
}

// Every field of two answers, bit for bit (NaN equal to NaN).
void expect_same_bits(const Closest& a, const Closest& b, const std::string& where) {
  for (int k = 0; k < 3; ++k) EXPECT_EQ(test::bits(a.point[k]), test::bits(b.point[k])) << where;
  EXPECT_EQ(test::bits(a.distance), test::bits(b.distance)) << where;
  EXPECT_EQ(test::bits(a.signed_distance), test::bits(b.signed_distance)) << where;
  EXPECT_EQ(a.triangle, b.triangle) << where;
  EXPECT_EQ(a.feature, b.feature) << where;
  EXPECT_EQ(a.on_boundary, b.on_boundary) << where;
}

// The fast query against the oracle at every point: the distance, the closest point (at that
// distance from p), and the triangle it names (that far from p too).
void expect_matches_oracle(const io::Surface& s, const std::vector<V3>& points, const std::string& name) {
  const SurfaceDistance d(s);
  ASSERT_EQ(d.triangle_count(), int(s.triangles.size()));
  int failures = 0;
  for (std::size_t i = 0; i < points.size() && failures < 10; ++i) {
    const V3& p = points[i];
    const Closest c = d.closest(p);
    const double want = oracle_distance(s, p), tol = tolerance(p);
    const bool ok = std::abs(c.distance - want) <= tol && c.triangle >= 0 &&
                    c.triangle < int(s.triangles.size()) &&
                    std::abs((p - c.point).norm() - want) <= tol &&
                    std::abs(oracle_triangle(s, c.triangle, p) - want) <= tol;
    if (!ok) {
      ++failures;
      ADD_FAILURE() << name << " point " << i << " (" << p.transpose() << "): distance " << c.distance
                    << ", oracle " << want << ", |p - point| " << (p - c.point).norm() << ", triangle "
                    << c.triangle;
    }
  }
}

// ---- closest point on one triangle ---------------------------------------------------------

struct RegionCase {
  V3 p, want;
  Feature feature;
};

// Triangle a = 0, b = x, c = y: a point strictly inside each Voronoi region and its answer.
const std::vector<RegionCase> kRegions = {
    {{-1, -1, 0.5}, {0, 0, 0}, Feature::VertexA},  {{2, -0.5, 1}, {1, 0, 0}, Feature::VertexB},
    {{-0.5, 2, -1}, {0, 1, 0}, Feature::VertexC},  {{0.3, -1, 2}, {0.3, 0, 0}, Feature::EdgeAB},
    {{1, 1, 0.7}, {0.5, 0.5, 0}, Feature::EdgeBC}, {{-2, 0.4, -3}, {0, 0.4, 0}, Feature::EdgeCA},
    {{0.2, 0.3, 5}, {0.2, 0.3, 0}, Feature::Face},
};

TEST(ClosestPointOnTriangle, EachVoronoiRegionGivesItsFeature) {
  const V3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  for (const auto& r : kRegions) {
    const TrianglePoint q = closest_point_on_triangle(r.p, a, b, c);
    EXPECT_LE((q.point - r.want).norm(), 1e-15) << r.p.transpose();
    EXPECT_EQ(q.feature, r.feature) << r.p.transpose();
  }
}

TEST(ClosestPointOnTriangle, RegionsSurviveARigidMotionAndScale) {
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, V3(1, 2, 3).normalized()).toRotationMatrix() * 37.5;
  const V3 t(-120.25, 33, 1e3);
  auto move = [&](const V3& x) -> V3 { return R * x + t; };
  for (const auto& r : kRegions) {
    const TrianglePoint q = closest_point_on_triangle(move(r.p), move({0, 0, 0}), move({1, 0, 0}), move({0, 1, 0}));
    EXPECT_LE((q.point - move(r.want)).norm(), 1e-11) << r.p.transpose();
    EXPECT_EQ(q.feature, r.feature) << r.p.transpose();
  }
}

TEST(ClosestPointOnTriangle, ZeroAreaTrianglesAreTheirEdges) {
  // Collinear corners (c between a and b), two coincident corners, and a single point.
  const V3 a(0, 0, 0), b(4, 0, 0), c(1, 0, 0), p(2, 3, 4);
  TrianglePoint q = closest_point_on_triangle(p, a, b, c);
  EXPECT_LE((q.point - V3(2, 0, 0)).norm(), 1e-15);
  EXPECT_NE(q.feature, Feature::Face);
  q = closest_point_on_triangle(V3(-3, 1, 0), a, a, b);
  EXPECT_LE((q.point - a).norm(), 1e-15);
  EXPECT_NE(q.feature, Feature::Face);
  q = closest_point_on_triangle(p, b, b, b);
  EXPECT_EQ(q.point, b);
  EXPECT_NE(q.feature, Feature::Face);
}

// Cases of closest_point_on_triangle against the oracle: how many miss by more than 1e-12 (in
// the distance, or the answer's own distance to the triangle), the worst miss, and the first few.
struct TriangleCheck {
  int cases = 0, misses = 0;
  double worst = 0;
  std::string first;
  void add(const V3& p, const V3& a, const V3& b, const V3& c) {
    ++cases;
    const TrianglePoint q = closest_point_on_triangle(p, a, b, c);
    const double want = double(std::sqrt(oracle_triangle_d2(p, a, b, c)));
    const double miss = std::max(std::abs((p - q.point).norm() - want),
                                 double(std::sqrt(oracle_triangle_d2(q.point, a, b, c))));
    worst = std::max(worst, miss);
    if (miss <= 1e-12) return;
    if (++misses <= 3) {
      char line[400];
      std::snprintf(line, sizeof line,
                    "  a (%.17g, %.17g, %.17g) b (%.17g, %.17g, %.17g) c (%.17g, %.17g, %.17g)\n"
                    "  p (%.17g, %.17g, %.17g): distance %.3g, oracle %.3g\n",
                    a.x(), a.y(), a.z(), b.x(), b.y(), b.z(), c.x(), c.y(), c.z(), p.x(), p.y(), p.z(),
                    (p - q.point).norm(), want);
      first += line;
    }
  }
  void expect_none(const std::string& what) const {
    EXPECT_EQ(misses, 0) << what << ": " << misses << " of " << cases << " miss by more than 1e-12, worst "
                         << worst << ", the first:\n" << first;
  }
};

TEST(ClosestPointOnTriangle, AgreesWithTheOracleOnRandomTrianglesAndPoints) {
  Rng rng(11);
  std::uniform_real_distribution<double> log_width(std::log(1e-9), std::log(1.0)), along(-0.5, 1.5);
  TriangleCheck check;
  for (int i = 0; i < 20000; ++i) {
    const V3 a = random_in_box(rng, 10), d = random_in_box(rng, 5);
    const V3 c = a + along(rng) * d + std::exp(log_width(rng)) * random_direction(rng);
    check.add(a + random_in_box(rng, 8), a, a + d, c);
  }
  check.expect_none("random triangles");
}

TEST(ClosestPointOnTriangle, NeedlesAndSliversWithPointsOnAndNearTheFace) {
  // One short side (needle) or a short height (sliver), height / length from 1e-10 to 0.1 (so
  // thin and fat triangles on both sides of any thinness threshold); p on the face, or 1e-3 mm
  // off it along the normal.
  Rng rng(12);
  std::uniform_real_distribution<double> log_ratio(std::log(1e-10), std::log(0.1)), u(0, 1);
  TriangleCheck needles, slivers;
  for (int i = 0; i < 40000; ++i) {
    const V3 a = random_in_box(rng, 10), d = random_in_box(rng, 3);
    const V3 across = d.cross(random_direction(rng)).normalized();
    const V3 b = a + d, c = a + (i % 2 ? 1.0 : 0.2 + 0.6 * u(rng)) * d + std::exp(log_ratio(rng)) * d.norm() * across;
    double x = u(rng), y = u(rng);
    if (x + y > 1) x = 1 - x, y = 1 - y;
    const V3 n = (b - a).cross(c - a).normalized();
    const V3 p = a + x * (b - a) + y * (c - a) + (i % 4 < 2 ? 0.0 : 1e-3) * n;
    (i % 2 ? needles : slivers).add(p, a, b, c);
  }
  needles.expect_none("needles");
  slivers.expect_none("slivers");
}

// ---- the hierarchy against the oracle ------------------------------------------------------

TEST(DistanceOracle, RandomTriangleSoups) {
  Rng rng(1);
  for (int count : {1, 2, 7, 300}) {
    const io::Surface s = random_soup(count, rng);
    expect_matches_oracle(s, query_points(s, 100, rng), "soup of " + std::to_string(count));
  }
}

TEST(DistanceOracle, Icospheres) {
  Rng rng(2);
  for (int levels : {0, 2, 3}) {
    const io::Surface s = icosphere(levels, 50);
    expect_matches_oracle(s, query_points(s, 200, rng), "icosphere " + std::to_string(levels));
  }
}

TEST(DistanceOracle, NoisyGrid) {
  Rng rng(3);
  const io::Surface s = grid(24, 0.4, rng);
  expect_matches_oracle(s, query_points(s, 300, rng), "grid");
}

// 60 triangles of one awkward kind in a soup of 60, 1800 points.
void expect_awkward_matches_oracle(Awkward kind, std::uint64_t seed, const std::string& name) {
  Rng rng(seed);
  const io::Surface s = awkward_soup(kind, 60, rng);
  expect_matches_oracle(s, query_points(s, 300, rng), name);
}

TEST(DistanceOracle, NeedleTriangles) { expect_awkward_matches_oracle(Awkward::Needles, 4, "needles"); }
TEST(DistanceOracle, SliverTriangles) { expect_awkward_matches_oracle(Awkward::Slivers, 41, "slivers"); }
TEST(DistanceOracle, ZeroAreaTriangles) { expect_awkward_matches_oracle(Awkward::ZeroArea, 42, "zero area"); }
TEST(DistanceOracle, DuplicatedTriangles) { expect_awkward_matches_oracle(Awkward::Duplicates, 43, "duplicates"); }

TEST(DistanceOracle, ExactlyOnEveryVertexIsZero) {
  Rng rng(5);
  const io::Surface s = grid(10, 0.4, rng);
  const SurfaceDistance d(s);
  for (const V3& v : s.vertices) {
    const Closest c = d.closest(v);
    EXPECT_EQ(c.distance, 0.0) << v.transpose();
    EXPECT_EQ(c.point, v);
  }
}

// ---- hints ---------------------------------------------------------------------------------

// The hinted distance against the unhinted one, for every point and five hints each.
void expect_hints_change_nothing(const std::vector<io::Surface>& surfaces, Rng& rng) {
  for (const io::Surface& s : surfaces) {
    const SurfaceDistance d(s);
    const int n = int(s.triangles.size());
    std::uniform_int_distribution<int> any(0, n - 1);
    const auto points = query_points(s, 60, rng);
    for (const V3& p : points) {
      const Closest plain = d.closest(p);
      // The right triangle, a random one, the first, the last and the farthest from p.
      int farthest = 0;
      double far_d = -1;
      for (int t = 0; t < n; ++t)
        if (double e = oracle_triangle(s, t, p); e > far_d) far_d = e, farthest = t;
      for (int hint : {plain.triangle, any(rng), 0, n - 1, farthest}) {
        const Closest hinted = d.closest(p, hint);
        ASSERT_NEAR(hinted.distance, plain.distance, tolerance(p)) << p.transpose() << " hint " << hint;
        ASSERT_NEAR(oracle_triangle(s, hinted.triangle, p), plain.distance, tolerance(p));
      }
    }
  }
}

TEST(DistanceHint, AnyHintGivesTheUnhintedDistance) {
  Rng rng(6);
  expect_hints_change_nothing({icosphere(3, 50), grid(20, 0.5, rng), random_soup(200, rng)}, rng);
}

TEST(DistanceHint, AnyHintOnAwkwardTriangles) {
  Rng rng(61);
  for (Awkward kind : {Awkward::Needles, Awkward::Slivers, Awkward::ZeroArea, Awkward::Duplicates})
    expect_hints_change_nothing({awkward_soup(kind, 30, rng)}, rng);
}

// ---- threads -------------------------------------------------------------------------------

TEST(DistanceThreads, ClosestAllIsClosestPointwiseForEveryThreadCount) {
  Rng rng(7);
  const io::Surface s = icosphere(3, 50);
  const SurfaceDistance d(s);
  const auto points = query_points(s, 600, rng);
  std::vector<Closest> one;
  for (const V3& p : points) one.push_back(d.closest(p));
  for (int threads : {1, 2, 3, 7, 0}) {
    const auto all = d.closest_all(points, threads);
    ASSERT_EQ(all.size(), points.size());
    for (std::size_t i = 0; i < points.size(); ++i)
      expect_same_bits(all[i], one[i], "threads " + std::to_string(threads) + " point " + std::to_string(i));
  }
  EXPECT_TRUE(d.closest_all({}, 3).empty());
}

TEST(DistanceThreads, HintedClosestAllIsHintedClosestPointwise) {
  Rng rng(8);
  const io::Surface s = grid(30, 0.5, rng);
  const SurfaceDistance d(s);
  const auto points = query_points(s, 400, rng);
  std::uniform_int_distribution<int> any(0, d.triangle_count() - 1);
  std::vector<int> hints;
  std::vector<Closest> one;
  for (const V3& p : points) {
    hints.push_back(any(rng));
    one.push_back(d.closest(p, hints.back()));
  }
  for (int threads : {1, 2, 3, 7}) {
    const auto all = d.closest_all(points, threads, hints);
    ASSERT_EQ(all.size(), points.size());
    for (std::size_t i = 0; i < points.size(); ++i)
      expect_same_bits(all[i], one[i], "threads " + std::to_string(threads) + " point " + std::to_string(i));
  }
}

// ---- signed distance -----------------------------------------------------------------------

// The answer's sign is `sign` (±1) and its magnitude the distance.
void expect_sign(const SurfaceDistance& d, const V3& p, int sign) {
  const Closest c = d.closest(p);
  EXPECT_EQ(std::abs(c.signed_distance), c.distance) << p.transpose();
  EXPECT_GT(sign * c.signed_distance, 0) << p.transpose() << " signed " << c.signed_distance;
}

TEST(SignedDistance, InsideAndOutsideAnIcosphere) {
  Rng rng(9);
  const double r = 50;
  const SurfaceDistance d(icosphere(3, r));
  ASSERT_TRUE(d.signed_available());
  std::uniform_real_distribution<double> inner(0, 0.95 * r), outer(1.001 * r, 3 * r);
  for (int i = 0; i < 2000; ++i) {
    expect_sign(d, inner(rng) * random_direction(rng), -1);
    expect_sign(d, outer(rng) * random_direction(rng), +1);
  }
  // Just outside and inside every vertex (outside, the closest feature is the vertex).
  for (const V3& v : icosphere(3, r).vertices) {
    expect_sign(d, 1.01 * v, +1);
    expect_sign(d, 0.99 * v, -1);
  }
}

// The cube [-1, 1]³, two triangles a face, outward.
io::Surface cube() {
  std::vector<V3> x;
  for (int i = 0; i < 8; ++i) x.push_back({i & 1 ? 1.0 : -1.0, i & 2 ? 1.0 : -1.0, i & 4 ? 1.0 : -1.0});
  return surface(x, {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                     {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}});
}

TEST(SignedDistance, CubeAtEdgesAndVertices) {
  const SurfaceDistance d(cube());
  ASSERT_TRUE(d.signed_available());
  const double e = 1e-3;
  for (int i = 0; i < 8; ++i) {
    const V3 v(i & 1 ? 1.0 : -1.0, i & 2 ? 1.0 : -1.0, i & 4 ? 1.0 : -1.0);
    // Outside, closest to the vertex, along directions on which one or two of the three faces'
    // normals are perpendicular to p − v (their face normal gives 0, not a sign).
    for (const V3& dir : {V3(1, 1, 1), V3(1, 1, 0), V3(1, 0, 1), V3(0, 1, 1), V3(1, 0, 0), V3(0, 1, 0), V3(0, 0, 1)})
      expect_sign(d, v + e * v.cwiseProduct(dir), +1);
    // Inside, near the vertex.
    expect_sign(d, v - e * v.cwiseProduct(V3(1, 2, 3)), -1);
    // Near the middle of each of its three edges (along axis k): outside straight out from one
    // face (the other face's normal is perpendicular to p − q), outside and inside diagonally.
    for (int k = 0; k < 3; ++k) {
      V3 mid = v;
      mid[k] = 0;
      for (int j = 0; j < 3; ++j)
        if (j != k) expect_sign(d, mid + e * v[j] * V3::Unit(j), +1);
      expect_sign(d, mid + e * mid, +1);
      expect_sign(d, mid - e * mid, -1);
    }
  }
  expect_sign(d, V3::Zero(), -1);
  expect_sign(d, V3(3, -4, 5), +1);
}

TEST(SignedDistance, SharpTetrahedronEdgesWhereOneFaceNormalIsWrong) {
  // A regular tetrahedron: the faces meet at 70.5°, so just outside an edge, straight out from
  // one face, the other face's normal points away from p − q.
  const std::vector<V3> x = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  const std::vector<Tri> tris = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};
  const io::Surface s = surface(x, tris);
  const SurfaceDistance d(s);
  ASSERT_TRUE(d.signed_available());
  auto normal = [&](int t) {
    return (x[tris[t][1]] - x[tris[t][0]]).cross(x[tris[t][2]] - x[tris[t][0]]).normalized();
  };
  int checked = 0;
  for (int t = 0; t < 4; ++t)
    for (int u = 0; u < 4; ++u) {
      if (t == u) continue;
      // The edge they share, its midpoint q, p = q + a little along t's normal and u's.
      std::vector<int> shared;
      for (int i : tris[t])
        if (std::find(tris[u].begin(), tris[u].end(), i) != tris[u].end()) shared.push_back(i);
      ASSERT_EQ(shared.size(), 2u);
      const V3 q = (x[shared[0]] + x[shared[1]]) / 2;
      const V3 p = q + 1e-3 * (normal(t) + 0.05 * normal(u));
      ASSERT_LT((p - q).dot(normal(u)), 0);   // u's face normal would say inside
      const Closest c = d.closest(p);
      EXPECT_NEAR(c.distance, (p - q).norm(), 1e-14);
      expect_sign(d, p, +1);
      ++checked;
    }
  EXPECT_EQ(checked, 12);
  // Just outside each vertex, straight out from one face: the other two normals disagree.
  for (int v = 0; v < 4; ++v)
    for (int t = 0; t < 4; ++t)
      if (std::find(tris[t].begin(), tris[t].end(), v) != tris[t].end()) {
        const V3 p = x[v] + 1e-3 * (normal(t) + 0.05 * x[v].normalized());   // in the vertex's normal cone
        double least = 1;
        for (int u = 0; u < 4; ++u)
          if (std::find(tris[u].begin(), tris[u].end(), v) != tris[u].end())
            least = std::min(least, (p - x[v]).dot(normal(u)));
        ASSERT_LT(least, 0);   // some incident face's normal would say inside
        EXPECT_NEAR(d.closest(p).distance, (p - x[v]).norm(), 1e-14);
        expect_sign(d, p, +1);
      }
}

TEST(SignedDistance, NaNWhenTheOrientationIsInconsistent) {
  io::Surface s = icosphere(2, 50);
  std::swap(s.triangles[17][1], s.triangles[17][2]);
  const SurfaceDistance d(s);
  EXPECT_FALSE(d.signed_available());
  Rng rng(10);
  for (int i = 0; i < 100; ++i) {
    const Closest c = d.closest(random_in_box(rng, 100));
    EXPECT_TRUE(std::isnan(c.signed_distance));
    EXPECT_FALSE(std::isnan(c.distance));
  }
  for (const auto& c : d.closest_all({V3(0, 0, 0), V3(0, 0, 100)}, 2)) EXPECT_TRUE(std::isnan(c.signed_distance));
}

TEST(SignedDistance, NaNOnANonManifoldEdge) {
  // Three triangles on the edge (0, 1).
  const SurfaceDistance d(surface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}},
                                  {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}}));
  EXPECT_FALSE(d.signed_available());
  EXPECT_TRUE(std::isnan(d.closest(V3(0.2, 0.2, 0.3)).signed_distance));
}

TEST(SignedDistance, AnOrientedOpenPatchHasASign) {
  Rng rng(12);
  const io::Surface s = grid(16, 0.3, rng);
  const SurfaceDistance d(s);
  ASSERT_TRUE(d.signed_available());
  std::uniform_real_distribution<double> xy(1, 15), z(0.5, 5);
  for (int i = 0; i < 500; ++i) {
    const double x = xy(rng), y = xy(rng);
    expect_sign(d, V3(x, y, z(rng)), +1);
    expect_sign(d, V3(x, y, -z(rng)), -1);
  }
}

// ---- boundary ------------------------------------------------------------------------------

TEST(DistanceBoundary, BeyondTheRimOfAnOpenPatchIsOnTheBoundary) {
  Rng rng(13);
  const SurfaceDistance d(grid(10, 0, rng));   // flat, [0, 10]²
  for (const V3& p : {V3(12, 5, 0.5), V3(-1, 3.3, -2), V3(4.5, 10.5, 0), V3(7.2, -0.1, 1)}) {
    const Closest c = d.closest(p);
    EXPECT_TRUE(c.on_boundary) << p.transpose();
    EXPECT_NE(c.feature, Feature::Face) << p.transpose();
  }
  for (const V3& p : {V3(-1, -1, 0.3), V3(11, 12, -1), V3(10.5, -3, 0)}) {   // beyond the corners
    const Closest c = d.closest(p);
    EXPECT_TRUE(c.on_boundary) << p.transpose();
    EXPECT_TRUE(c.feature == Feature::VertexA || c.feature == Feature::VertexB || c.feature == Feature::VertexC)
        << p.transpose();
  }
  // Projections inside: a face, an interior vertex, an interior edge (grid line and diagonal).
  for (const V3& p : {V3(5.3, 5.6, 1), V3(5, 5, 2), V3(5.5, 5, -1), V3(3, 2.25, 0.5), V3(2.5, 2.5, 1), V3(9.9, 0.1, 3)})
    EXPECT_FALSE(d.closest(p).on_boundary) << p.transpose();
}

TEST(DistanceBoundary, AClosedSurfaceHasNoBoundary) {
  Rng rng(14);
  const SurfaceDistance d(icosphere(2, 50));
  for (int i = 0; i < 500; ++i) EXPECT_FALSE(d.closest(random_in_box(rng, 200)).on_boundary);
}

// ---- CGAL ----------------------------------------------------------------------------------

TEST(CgalDistance, AgreesWithTheHierarchy) {
  Rng rng(15);
  for (const io::Surface& s : {icosphere(3, 50), grid(24, 0.4, rng), random_soup(300, rng)}) {
    const SurfaceDistance ours(s);
    const CgalDistance cgal(s);
    for (const V3& p : query_points(s, 200, rng)) {
      const V3 q = cgal.closest_point(p);
      ASSERT_NEAR((p - q).norm(), ours.closest(p).distance, tolerance(p)) << p.transpose();
      ASSERT_LE(oracle_distance(s, q), tolerance(q)) << "CGAL's point is off the surface";
    }
  }
}

TEST(CgalDistance, QueriesFromSeveralThreadsAgree) {
  Rng rng(16);
  const io::Surface s = icosphere(3, 50);
  const CgalDistance cgal(s);
  const auto points = query_points(s, 300, rng);
  std::vector<V3> one(points.size()), two(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) one[i] = cgal.closest_point(points[i]);
  auto half = [&](std::size_t begin) {
    for (std::size_t i = begin; i < points.size(); i += 2) two[i] = cgal.closest_point(points[i]);
  };
  std::thread other(half, 1);
  half(0);
  other.join();
  for (std::size_t i = 0; i < points.size(); ++i) EXPECT_EQ(one[i], two[i]) << i;
}

// ---- construction --------------------------------------------------------------------------

TEST(DistanceConstruction, RefusesNoTrianglesAndNonFiniteVertices) {
  const io::Surface empty;
  const io::Surface points_only = surface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {});
  io::Surface nan = surface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}});
  nan.vertices[1].y() = kNaN;
  io::Surface inf = nan;
  inf.vertices[1].y() = std::numeric_limits<double>::infinity();
  for (const io::Surface* s : std::vector<const io::Surface*>{&empty, &points_only, &nan, &inf}) {
    EXPECT_THROW(SurfaceDistance{*s}, std::invalid_argument);
    EXPECT_THROW(CgalDistance{*s}, std::invalid_argument);
  }
  // Lines alone are not triangles.
  io::Surface lines = points_only;
  lines.lines = {{0, 1}, {1, 2}};
  EXPECT_THROW(SurfaceDistance{lines}, std::invalid_argument);
}

TEST(DistanceConstruction, OneTriangle) {
  const SurfaceDistance d(surface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}));
  EXPECT_EQ(d.triangle_count(), 1);
  EXPECT_TRUE(d.signed_available());
  const Closest c = d.closest(V3(0.25, 0.25, -2));
  EXPECT_DOUBLE_EQ(c.distance, 2);
  EXPECT_DOUBLE_EQ(c.signed_distance, -2);
  EXPECT_EQ(c.triangle, 0);
  EXPECT_EQ(c.feature, Feature::Face);
  EXPECT_FALSE(c.on_boundary);
  EXPECT_TRUE(d.closest(V3(2, 2, 0)).on_boundary);
}

}  // namespace
}  // namespace phrenic::registration
