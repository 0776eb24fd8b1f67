// Rigid and similarity alignment (registration/rigid.hpp) and anatomical axes
// (registration/transform.hpp): an open dome and a closed bumpy blob moved by known transforms
// are recovered exactly from anatomical axes and from principal axes, within noise bounds from a
// noisy target, from a target with 30 % of it cut away, with a scale; area-weighted normals;
// every three-letter axes code against its letters; what cannot be aligned says why; the same
// bits for any thread count.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "io/surface.hpp"
#include "mesh/topology.hpp"
#include "registration/distance.hpp"
#include "registration/rigid.hpp"
#include "registration/transform.hpp"
#include "sim/geometry.hpp"
#include "test_util.hpp"

namespace phrenic::registration {
namespace {

using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;
const double kPi = std::acos(-1.0);

// ---- shapes ----------------------------------------------------------------------------------

// An open, asymmetric dome: an (n+1)² grid over 160 × 110 mm, heights up to ~30 mm with a
// skewed ripple; triangles counter-clockwise seen from +z (normals up).
io::Surface dome(int n = 40) {
  io::Surface s;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double u = -1 + 2.0 * i / n, v = -1 + 2.0 * j / n;
      s.vertices.emplace_back(80 * u, 55 * v,
                              30 * std::exp(-(u * u + 1.5 * v * v)) + 4 * std::sin(2 * u + 0.5) * std::cos(1.7 * v) + 3 * u * v);
    }
  const auto at = [n](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      s.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      s.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return s;
}

// A closed, outward, star-shaped blob: a subdivided icosahedron whose unit directions d are
// pushed out by bumps and stretched by `radii` (distinct radii: distinct principal axes).
io::Surface blob(int levels = 4, V3 radii = V3(60, 42, 30)) {
  io::Surface s;
  s.vertices = test::icosahedron_vertices();
  s.triangles = test::icosahedron_triangles();
  std::vector<std::array<int, 2>> parents;
  for (int l = 0; l < levels; ++l) sim::subdivide(s.vertices, {&s.triangles}, {}, parents);
  for (auto& x : s.vertices) {
    const V3 d = x.normalized();
    const double bump = 1 + 0.12 * std::sin(3 * d.x() + 1) * std::cos(2 * d.y() - 0.3) + 0.08 * d.z() * d.x();
    x = radii.cwiseProduct(d) * bump;
  }
  return s;
}

// The transform the tests move surfaces by: 110° about an oblique axis, ~110 mm away.
Similarity known_motion(double scale = 1) {
  return {M3(Eigen::AngleAxisd(110 * kPi / 180, V3(1, -2, 0.5).normalized())), scale, V3(100, -40, 25)};
}

io::Surface moved(io::Surface s, const Similarity& t) {
  for (auto& x : s.vertices) x = t.apply(x);
  return s;
}

// The anatomical axes of a surface moved by t from one in the default frame.
AnatomicalAxes moved_axes(const Similarity& t) {
  AnatomicalAxes a;
  a.superior = t.rotation * a.superior;
  a.left = t.rotation * a.left;
  return a;
}

double angle_between(const M3& a, const M3& b) { return Eigen::AngleAxisd(a * b.transpose()).angle(); }

// Only the triangles whose centroid has x below the 70th percentile (30 % cut off one side).
io::Surface cut(const io::Surface& s) {
  std::vector<double> xs;
  for (const auto& f : s.triangles) xs.push_back((s.vertices[f[0]] + s.vertices[f[1]] + s.vertices[f[2]]).x());
  std::vector<double> sorted = xs;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 7 / 10, sorted.end());
  const double limit = sorted[sorted.size() * 7 / 10];
  io::Surface out = s;
  out.triangles.clear();
  for (std::size_t t = 0; t < s.triangles.size(); ++t)
    if (xs[t] < limit) out.triangles.push_back(s.triangles[t]);
  return out;
}

struct Aligned {
  RigidResult result;
  double angle;   // rad, from the truth
  double shift;   // mm, translation from the truth
};

Aligned align(const io::Surface& moving, const io::Surface& target, const Similarity& truth,
              RigidOptions options = {}) {
  const SurfaceDistance distance(target);
  Aligned a{align_rigid(moving, target, distance, options), 0, 0};
  EXPECT_TRUE(a.result.ok) << a.result.message;
  a.angle = angle_between(a.result.transform.rotation, truth.rotation);
  a.shift = (a.result.transform.translation - truth.translation).norm();
  return a;
}

RigidOptions anatomical(const Similarity& truth) {
  RigidOptions o;
  o.moving_axes = AnatomicalAxes{};
  o.target_axes = moved_axes(truth);
  return o;
}

// ---- exact recovery ---------------------------------------------------------------------------

// Aligns m onto itself moved by `truth`: the transform within 1e-6 rad and 1e-4 mm.
Aligned expect_exact(const io::Surface& m, const Similarity& truth, const RigidOptions& options,
                     const std::string& initialisation) {
  const Aligned a = align(m, moved(m, truth), truth, options);
  EXPECT_EQ(a.result.initialisation, initialisation);
  EXPECT_LT(a.angle, 1e-6) << initialisation;
  EXPECT_LT(a.shift, 1e-4) << initialisation;
  return a;
}

TEST(Rigid, DomeFromAnatomicalAxesExact) {
  const Similarity truth = known_motion();
  const Aligned a = expect_exact(dome(), truth, anatomical(truth), "anatomical axes");
  EXPECT_LT(a.result.rms_mm, 1e-6);
  EXPECT_EQ(a.result.transform.scale, 1.0);
}

TEST(Rigid, DomeFromPrincipalAxesExact) {
  expect_exact(dome(), known_motion(), {}, "principal axes (best of 4)");
}

TEST(Rigid, BlobFromAnatomicalAxesExact) {
  const Similarity truth = known_motion();
  expect_exact(blob(), truth, anatomical(truth), "anatomical axes");
}

TEST(Rigid, BlobFromPrincipalAxesExactAtLargeAngles) {
  for (double degrees : {30.0, 95.0, 150.0, 179.0}) {
    SCOPED_TRACE(degrees);
    const Similarity truth{M3(Eigen::AngleAxisd(degrees * kPi / 180, V3(-0.3, 0.8, 1).normalized())), 1,
                           V3(-70, 60, 50)};
    expect_exact(blob(), truth, {}, "principal axes (best of 4)");
  }
}

// Radii within 10 %: every axis may swap with every other, so all 24 proper signed permutations
// are tried, and the bumps decide.
TEST(Rigid, NearlyRoundBlobTriesPermutations) {
  expect_exact(blob(4, V3(50, 47, 45)), known_motion(), {}, "principal axes (best of 24)");
}

TEST(Rigid, GivenInitialTransformIsTheStart) {
  const Similarity truth = known_motion();
  const io::Surface m = blob();
  RigidOptions o;
  o.initial = Similarity{M3(Eigen::AngleAxisd(0.05, V3::UnitX())) * truth.rotation, 1, truth.translation + V3(3, -2, 1)};
  const Aligned a = align(m, moved(m, truth), truth, o);
  EXPECT_EQ(a.result.initialisation, "given");
  EXPECT_LT(a.angle, 1e-6);
  EXPECT_LT(a.shift, 1e-4);
  EXPECT_GT(a.result.iterations, 1);
  EXPECT_EQ(a.result.rms_history.size(), std::size_t(a.result.iterations) + 1);
  EXPECT_LT(a.result.rms_history.back(), a.result.rms_history.front());
}

// ---- noise, missing parts, scale --------------------------------------------------------------

io::Surface noisy(io::Surface s, double sigma, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, sigma);
  for (auto& x : s.vertices) x += V3(noise(rng), noise(rng), noise(rng));
  return s;
}

TEST(Rigid, NoisyTargetWithinHalfADegreeAndAMillimetre) {
  const Similarity truth = known_motion();
  for (const io::Surface& m : {dome(), blob()}) {
    const io::Surface target = noisy(moved(m, truth), 1.0, 7);
    for (const RigidOptions& o : {RigidOptions{}, anatomical(truth)}) {
      const Aligned a = align(m, target, truth, o);
      EXPECT_LT(a.angle, 0.5 * kPi / 180) << a.result.initialisation;
      EXPECT_LT(a.shift, 1.0) << a.result.initialisation;
      EXPECT_GT(a.result.rms_mm, 0.3);   // the noise is there to be seen
      EXPECT_LT(a.result.rms_mm, 1.5);
    }
  }
}

// 30 % of the target cut off one side: the centroids differ by ~15 mm, the moving surface's
// cut-off part finds its closest points on the cut's rim, and rejecting those keeps it exact.
TEST(Rigid, TargetMissingThirtyPercentStillConverges) {
  const Similarity truth = known_motion();
  for (const io::Surface& m : {dome(), blob()}) {
    const io::Surface target = moved(cut(m), truth);
    for (const RigidOptions& o : {RigidOptions{}, anatomical(truth)}) {
      const Aligned a = align(m, target, truth, o);
      EXPECT_LT(a.angle, 1e-6) << a.result.initialisation;
      EXPECT_LT(a.shift, 1e-4) << a.result.initialisation;
    }
  }
}

// The same without rejecting the rim (and without trimming): the blob's cut-off part pulls it
// several millimetres and degrees toward the rim.
TEST(Rigid, TargetMissingThirtyPercentWithoutBoundaryRejectionIsPulled) {
  const Similarity truth = known_motion();
  const io::Surface m = blob();
  RigidOptions o = anatomical(truth);
  o.reject_target_boundary = false;
  o.trim_fraction = 0;
  const Aligned a = align(m, moved(cut(m), truth), truth, o);
  EXPECT_GT(a.shift, 1.0);
  EXPECT_GT(a.angle, 1 * kPi / 180);
}

TEST(Rigid, SimilarityRecoversScale) {
  const Similarity truth = known_motion(1.2);
  for (const io::Surface& m : {dome(), blob()}) {
    RigidOptions o;
    o.similarity = true;
    const Aligned a = align(m, moved(m, truth), truth, o);
    EXPECT_NEAR(a.result.transform.scale, 1.2, 1e-4);
    EXPECT_LT(a.angle, 1e-6);
    EXPECT_LT(a.shift, 1e-4);
  }
}

TEST(Rigid, SimilarityRecoversScaleFromACutTarget) {
  const Similarity truth = known_motion(0.8);
  const io::Surface m = blob();
  RigidOptions o = anatomical(truth);
  o.similarity = true;
  const Aligned a = align(m, moved(cut(m), truth), truth, o);
  EXPECT_NEAR(a.result.transform.scale, 0.8, 1e-4);
  EXPECT_LT(a.angle, 1e-5);
  EXPECT_LT(a.shift, 1e-3);
}

// ---- what cannot be aligned ---------------------------------------------------------------------

// Two copies of the blob 10 m apart: the centroid alignment puts the moving blob halfway, 5 m
// from every target point.
TEST(Rigid, NoOverlapIsNotOk) {
  const io::Surface m = blob(3);
  io::Surface target = moved(m, {M3::Identity(), 1, V3(-5000, 0, 0)});
  const io::Surface other = moved(m, {M3::Identity(), 1, V3(5000, 0, 0)});
  const int offset = int(target.vertices.size());
  target.vertices.insert(target.vertices.end(), other.vertices.begin(), other.vertices.end());
  for (auto f : other.triangles) target.triangles.push_back({f[0] + offset, f[1] + offset, f[2] + offset});
  const SurfaceDistance distance(target);
  for (bool axes : {false, true}) {
    RigidOptions o;
    if (axes) o = anatomical({M3::Identity(), 1, V3::Zero()});
    const RigidResult r = align_rigid(m, target, distance, o);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("no overlap"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("farther than 50"), std::string::npos) << r.message;
  }
}

TEST(Rigid, DegenerateSurfacesAreNotOk) {
  const io::Surface good = blob(2);
  io::Surface line;
  for (int i = 0; i < 10; ++i) line.vertices.emplace_back(i, 2 * i, 3 * i);
  for (int i = 0; i + 2 < 10; ++i) line.triangles.push_back({i, i + 1, i + 2});
  io::Surface flat = dome(6);
  for (auto& x : flat.vertices) x.z() = 0;
  const std::vector<std::pair<io::Surface, std::string>> cases = {{line, "on a line"}, {flat, "coplanar"}};
  for (const auto& [bad, why] : cases) {
    const RigidResult as_target = align_rigid(good, bad, SurfaceDistance(bad), {});
    EXPECT_FALSE(as_target.ok);
    EXPECT_NE(as_target.message.find("the target surface is degenerate"), std::string::npos) << as_target.message;
    EXPECT_NE(as_target.message.find(why), std::string::npos) << as_target.message;
    const RigidResult as_moving = align_rigid(bad, good, SurfaceDistance(good), {});
    EXPECT_FALSE(as_moving.ok);
    EXPECT_NE(as_moving.message.find("the moving surface is degenerate"), std::string::npos) << as_moving.message;
  }
}

TEST(Rigid, BadOptionsThrow) {
  const io::Surface m = blob(1);
  const SurfaceDistance distance(m);
  const auto with = [&](auto change) {
    RigidOptions o;
    change(o);
    return o;
  };
  const std::vector<RigidOptions> bad = {
      with([](RigidOptions& o) { o.trim_fraction = 0.95; }),
      with([](RigidOptions& o) { o.max_distance_mm = 0; }),
      with([](RigidOptions& o) { o.max_normal_angle_deg = 0; }),
      with([](RigidOptions& o) { o.max_iterations = -1; }),
      with([](RigidOptions& o) { o.max_samples = 2; }),
      with([](RigidOptions& o) {
        o.moving_axes = AnatomicalAxes{};
        o.target_axes = AnatomicalAxes{V3::UnitZ(), V3::UnitZ()};   // left parallel to superior
      }),
  };
  for (const RigidOptions& o : bad) EXPECT_THROW(align_rigid(m, m, distance, o), std::invalid_argument);
  io::Surface broken = m;
  broken.triangles[0][1] = 999;
  EXPECT_THROW(align_rigid(broken, m, distance, {}), std::invalid_argument);
  EXPECT_THROW(align_rigid(m, blob(2), distance, {}), std::invalid_argument);   // distance of another surface
}

// ---- determinism ----------------------------------------------------------------------------------

TEST(Rigid, SameBitsForAnyThreadCount) {
  const Similarity truth = known_motion(1.1);
  const io::Surface m = blob();
  const io::Surface target = noisy(moved(cut(m), truth), 1.0, 3);
  const SurfaceDistance distance(target);
  RigidOptions o;
  o.similarity = true;
  o.threads = 1;
  const RigidResult one = align_rigid(m, target, distance, o);
  o.threads = 2;
  const RigidResult two = align_rigid(m, target, distance, o);
  ASSERT_TRUE(one.ok && two.ok);
  for (int k = 0; k < 9; ++k) EXPECT_EQ(test::bits(one.transform.rotation(k)), test::bits(two.transform.rotation(k)));
  for (int k = 0; k < 3; ++k)
    EXPECT_EQ(test::bits(one.transform.translation[k]), test::bits(two.transform.translation[k]));
  EXPECT_EQ(test::bits(one.transform.scale), test::bits(two.transform.scale));
  EXPECT_EQ(test::bits(one.rms_mm), test::bits(two.rms_mm));
  EXPECT_EQ(one.iterations, two.iterations);
}

// ---- normals --------------------------------------------------------------------------------------

// Two triangles at vertex 0: one of area 2 with normal +z, one of area 1 with normal +x; an unused
// vertex and a vertex only on a zero-area triangle get zero.
TEST(Rigid, VertexNormalsAreAreaWeighted) {
  io::Surface s;
  s.vertices = {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0, 0, 1}, {0, 1, 0}, {9, 9, 9}, {5, 5, 5}, {6, 6, 6}, {7, 7, 7}};
  s.triangles = {{0, 1, 2}, {0, 4, 3}, {6, 7, 8}};
  const std::vector<V3> n = mesh::vertex_normals(s.vertices, s.triangles);
  ASSERT_EQ(n.size(), s.vertices.size());
  EXPECT_LT((n[0] - V3(0.5, 0, 2).normalized()).norm(), 1e-15);   // cross products 4 ẑ and 1 x̂
  EXPECT_LT((n[1] - V3::UnitZ()).norm(), 1e-15);
  EXPECT_LT((n[3] - V3::UnitX()).norm(), 1e-15);
  EXPECT_EQ(n[5], V3::Zero());
  EXPECT_EQ(n[6], V3::Zero());
}

TEST(Rigid, VertexNormalsOfTheBlobPointOutward) {
  const io::Surface s = blob(3);
  const std::vector<V3> n = mesh::vertex_normals(s.vertices, s.triangles);
  for (std::size_t v = 0; v < s.vertices.size(); ++v) {
    EXPECT_NEAR(n[v].norm(), 1, 1e-12);
    EXPECT_GT(n[v].dot(s.vertices[v].normalized()), 0.5) << v;
  }
}

// ---- anatomical axes --------------------------------------------------------------------------------

void expect_axes(const std::string& code, const V3& left, const V3& superior, const V3& anterior) {
  const AnatomicalAxes a = parse_axes(code);
  EXPECT_EQ(a.left, left) << code;
  EXPECT_EQ(a.superior, superior) << code;
  EXPECT_EQ(a.anterior(), anterior) << code;
}

TEST(Axes, CommonCodes) {
  const V3 x = V3::UnitX(), y = V3::UnitY(), z = V3::UnitZ();
  expect_axes("LPS", x, z, -y);
  expect_axes("RAS", -x, z, y);
  expect_axes("LSA", x, y, z);
  expect_axes("ras", -x, z, y);
  expect_axes("PSL", z, y, -x);
}

// Every code of one letter per anatomical axis: exactly the 24 right-handed ones are read, each
// with its letters' directions (anterior included), and the 24 mirrored ones are refused.
TEST(Axes, EveryCodeAgreesWithItsLetters) {
  const std::string pairs[3] = {"LR", "PA", "SI"};
  int accepted = 0, refused = 0;
  std::array<int, 3> perm = {0, 1, 2};
  do {
    for (int signs = 0; signs < 8; ++signs) {
      std::string code(3, ' ');
      V3 left = V3::Zero(), superior = V3::Zero(), anterior = V3::Zero();
      for (int j = 0; j < 3; ++j) {
        const int axis = perm[j], flip = signs >> j & 1;
        code[j] = pairs[axis][flip];
        const V3 e = V3::Unit(j) * (flip ? -1.0 : 1.0);   // where +x_j's letter points, as e_j
        if (axis == 0) left = e;
        if (axis == 1) anterior = -e;
        if (axis == 2) superior = e;
      }
      // Right-handed when (left, posterior, superior) is: det[left, −anterior, superior] = +1.
      M3 frame;
      frame << left, -anterior, superior;
      if (frame.determinant() > 0) {
        ++accepted;
        expect_axes(code, left, superior, anterior);
      } else {
        ++refused;
        try {
          parse_axes(code);
          ADD_FAILURE() << code << " read";
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("left-handed"), std::string::npos) << e.what();
        }
      }
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  EXPECT_EQ(accepted, 24);
  EXPECT_EQ(refused, 24);
}

TEST(Axes, BadCodesNameTheProblem) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"LP", "2 letters"}, {"LPSA", "4 letters"}, {"", "0 letters"}, {"LPX", "'X' is not a direction"},
      {"LRS", "left-right (L/R) axis appears twice"}, {"SPI", "superior-inferior (S/I) axis appears twice"},
      {"LAS", "left-handed"}};
  for (const auto& [code, what] : cases) {
    try {
      parse_axes(code);
      ADD_FAILURE() << code << " read";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << code << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find("'" + code + "'"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace phrenic::registration
