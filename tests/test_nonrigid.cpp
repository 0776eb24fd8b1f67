// Optimal-step non-rigid ICP against synthetic ground truth: a dome-shaped open patch (the
// template) and the same patch deformed by a known smooth field of up to 20 mm, meshed again on
// a finer grid (so vertices do not correspond one to one), then noisy, partly missing, or
// rebuilt from 10 mm slices. The rigid part is tested with the rigid stage; here the target is
// already aligned.
#include "registration/nonrigid.hpp"

#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <tuple>

#include <Eigen/Geometry>

#include "test_util.hpp"

namespace phrenic::registration {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using Map = std::function<Vector3d(const Vector2d&)>;

constexpr double kHalf = 100;  // the patch covers [−100, 100]² mm in parameter space

// exp(−|q − c|² / 2σ²)
double gaussian(const Vector2d& q, const Vector2d& c, double sigma) {
  return std::exp(-(q - c).squaredNorm() / (2 * sigma * sigma));
}

// The template's shape, a diaphragm-like double dome: a shallow bowl with two cupolas of
// different heights (no symmetry along which the surface could slide).
Vector3d dome(const Vector2d& q) {
  return {q.x(), q.y(),
          20 * (1 - q.squaredNorm() / (2 * kHalf * kHalf)) + 40 * gaussian(q, {40, 5}, 35) +
              32 * gaussian(q, {-45, -8}, 35)};
}

// The unit upward normal of the template's surface at parameter q.
Vector3d dome_normal(const Vector2d& q) {
  const double h = 1e-4;
  const double zx = (dome(q + Vector2d(h, 0)).z() - dome(q - Vector2d(h, 0)).z()) / (2 * h);
  const double zy = (dome(q + Vector2d(0, h)).z() - dome(q - Vector2d(0, h)).z()) / (2 * h);
  return Vector3d(-zx, -zy, 1).normalized();
}

// The known deformation of the template point of parameter q: along the surface normal, two
// Gaussian bumps (+14 mm, −10 mm) and a low-frequency wave (±4 mm); at most 18 mm. Along the
// normal, because a tangential motion of a smooth surface leaves its shape unchanged: no
// surface-to-surface registration can see it, so none could be held to it.
Vector3d deformation(const Vector2d& q) {
  const double height = 14 * gaussian(q, {25, -20}, 35) - 10 * gaussian(q, {-40, 35}, 30) +
                        4 * std::sin(M_PI * q.x() / 150) * std::cos(M_PI * q.y() / 200);
  return height * dome_normal(q);
}

// The deformed dome: the template point of parameter q after the deformation.
Vector3d truth(const Vector2d& q) {
  return dome(q) + deformation(q);
}

// The parameter of grid node (i, j) of an n × n grid over the square.
Vector2d node(int i, int j, int n) { return {-kHalf + 2 * kHalf * i / (n - 1), -kHalf + 2 * kHalf * j / (n - 1)}; }

// An n × n grid over the square mapped by f, two triangles per cell oriented towards +z;
// `flip` picks the other diagonal. params (when given) receives each vertex's parameter.
io::Surface grid(int n, const Map& f, bool flip, std::vector<Vector2d>* params = nullptr) {
  io::Surface s;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      s.vertices.push_back(f(node(i, j, n)));
      if (params) params->push_back(node(i, j, n));
    }
  const auto id = [&](int i, int j) { return j * n + i; };
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      if (flip) {
        s.triangles.push_back({a, b, d});
        s.triangles.push_back({b, c, d});
      } else {
        s.triangles.push_back({a, b, c});
        s.triangles.push_back({a, c, d});
      }
    }
  return s;
}

// The target surface without the triangles whose parameters all lie where `drop` holds
// (vertices stay; unused ones are harmless to the distance query).
io::Surface without(const io::Surface& s, const std::vector<Vector2d>& params,
                    const std::function<bool(const Vector2d&)>& drop) {
  io::Surface out = s;
  out.triangles.clear();
  for (const auto& t : s.triangles)
    if (!(drop(params[t[0]]) && drop(params[t[1]]) && drop(params[t[2]]))) out.triangles.push_back(t);
  return out;
}

// The deformed dome as a segmentation from 10 mm thick axial slices would give it: the top of the
// union of slabs [10k − 5, 10k + 5] whose cross-section at z = 10k contains the point, i.e. over
// every cell of an n × n grid (in parameter space) a flat terrace at 10 floor(z / 10) + 5 of the
// true height z at the cell's centre, and vertical walls where neighbouring terraces differ.
// The walls are split at every level they cross so the mesh is conforming; its only boundary is
// the outer rim. Oriented upwards (walls face the lower side).
io::Surface staircase(int n) {
  io::Surface s;
  std::map<std::tuple<int, int, int>, int> ids;  // (corner i, corner j, level) → vertex
  const auto vertex = [&](int i, int j, int level) {
    const auto key = std::make_tuple(i, j, level);
    const auto found = ids.find(key);
    if (found != ids.end()) return found->second;
    Vector3d p = truth(node(i, j, n + 1));
    p.z() = 10.0 * level + 5;
    s.vertices.push_back(p);
    return ids[key] = int(s.vertices.size()) - 1;
  };
  std::vector<int> level(n * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const Vector2d q = (node(i, j, n + 1) + node(i + 1, j + 1, n + 1)) / 2;
      level[j * n + i] = int(std::floor(truth(q).z() / 10));
    }
  // Adds triangle (a, b, c), flipped when its normal opposes `towards`.
  const auto add = [&](int a, int b, int c, const Vector3d& towards) {
    const Vector3d normal = (s.vertices[b] - s.vertices[a]).cross(s.vertices[c] - s.vertices[a]);
    if (normal.dot(towards) < 0) std::swap(b, c);
    s.triangles.push_back({a, b, c});
  };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int l = level[j * n + i];
      const int a = vertex(i, j, l), b = vertex(i + 1, j, l), c = vertex(i + 1, j + 1, l), d = vertex(i, j + 1, l);
      add(a, b, c, Vector3d::UnitZ());
      add(a, c, d, Vector3d::UnitZ());
      // Walls towards the right and upper neighbours, along the shared cell edge (p, q).
      for (const auto& [di, dj] : {std::pair{1, 0}, std::pair{0, 1}}) {
        if (i + di >= n || j + dj >= n) continue;
        const int other = level[(j + dj) * n + i + di];
        if (other == l) continue;
        const int pi = i + di, pj = j + dj, qi = i + 1, qj = j + 1;
        const Vector3d towards = other < l ? Vector3d(di, dj, 0) : Vector3d(-di, -dj, 0);
        for (int k = std::min(l, other); k < std::max(l, other); ++k) {
          const int p0 = vertex(pi, pj, k), q0 = vertex(qi, qj, k), p1 = vertex(pi, pj, k + 1),
                    q1 = vertex(qi, qj, k + 1);
          add(p0, q0, q1, towards);
          add(p0, q1, p1, towards);
        }
      }
    }
  return s;
}

// Errors of a matched template against the ground truth.
struct Errors {
  double mean_mm = 0;          // mean |x_i − truth_i| over the selected vertices
  double max_mm = 0;
  double rms_to_surface_mm = 0;  // RMS distance of the selected vertices to `surface`
};

Errors errors(const std::vector<Vector3d>& x, const std::vector<Vector2d>& params, const SurfaceDistance& surface,
              const std::function<bool(const Vector2d&)>& select = [](const Vector2d&) { return true; }) {
  Errors e;
  int count = 0;
  double sum2 = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!select(params[i])) continue;
    const double error = (x[i] - truth(params[i])).norm();
    e.mean_mm += error;
    e.max_mm = std::max(e.max_mm, error);
    sum2 += std::pow(surface.closest(x[i]).distance, 2);
    ++count;
  }
  e.mean_mm /= count;
  e.rms_to_surface_mm = std::sqrt(sum2 / count);
  return e;
}

// The target with Gaussian noise of σ = `sigma` mm on every coordinate of every vertex.
io::Surface noisy(io::Surface s, double sigma) {
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0, sigma);
  for (auto& v : s.vertices)
    for (int k = 0; k < 3; ++k) v[k] += noise(random);
  return s;
}

// The fixture's shapes: the template (60 × 60 vertices) and the deformed dome on a 97 × 97 grid.
struct Shapes {
  std::vector<Vector2d> params, target_params;
  io::Surface moving = grid(60, dome, false, &params);
  io::Surface target = grid(97, truth, true, &target_params);
  SurfaceDistance target_distance{target};
};

const Shapes& shapes() {
  static const Shapes s;
  return s;
}

NonrigidResult match(const io::Surface& target, const NonrigidOptions& options = {}) {
  const SurfaceDistance distance(target);
  return match_nonrigid(shapes().moving, target, distance, options);
}

// Mean edge length of the matched surface over that of the template, smallest over the edges
// whose both ends are selected: a part dragged onto an edge of the target collapses (→ 0).
double smallest_stretch(const io::Surface& moving, const std::vector<Vector3d>& x, const std::vector<Vector2d>& params,
                        const std::function<bool(const Vector2d&)>& select) {
  double smallest = 1e300;
  for (const auto& t : moving.triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      if (!select(params[a]) || !select(params[b])) continue;
      smallest = std::min(smallest, (x[a] - x[b]).norm() / (moving.vertices[a] - moving.vertices[b]).norm());
    }
  return smallest;
}

// The largest angle (degrees) between a triangle's normal on the matched surface and on the true
// deformed surface, over the triangles whose corners are all selected.
double largest_turn(const io::Surface& moving, const std::vector<Vector3d>& x, const std::vector<Vector2d>& params,
                    const std::function<bool(const Vector2d&)>& select) {
  double largest = 0;
  for (const auto& t : moving.triangles) {
    if (!select(params[t[0]]) || !select(params[t[1]]) || !select(params[t[2]])) continue;
    const Vector3d got = (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]);
    const Vector3d a = truth(params[t[0]]), b = truth(params[t[1]]), c = truth(params[t[2]]);
    const Vector3d want = (b - a).cross(c - a);
    const double cos = got.dot(want) / (got.norm() * want.norm());
    largest = std::max(largest, std::acos(std::clamp(cos, -1.0, 1.0)) * 180 / M_PI);
  }
  return largest;
}

void print(const char* what, const NonrigidResult& r, const Errors& e) {
  std::printf("  %s: mean %.3f max %.3f mm, RMS to the true surface %.3f mm; %d steps, %d CG iterations, %.3f s\n",
              what, e.mean_mm, e.max_mm, e.rms_to_surface_mm, r.steps, r.solver_iterations, r.seconds);
}

TEST(Nonrigid, RecoversASmoothDeformationOnAnotherMesh) {
  const Shapes& s = shapes();
  const NonrigidResult r = match(s.target);
  ASSERT_TRUE(r.ok) << r.message;
  const Errors before = errors(s.moving.vertices, s.params, s.target_distance);
  const Errors e = errors(r.vertices, s.params, s.target_distance);
  print("before", r, before);
  print("clean", r, e);
  EXPECT_GT(before.mean_mm, 4);  // the deformation is not small
  EXPECT_GT(before.max_mm, 15);
  EXPECT_LT(e.mean_mm, 2);
  EXPECT_LE(e.rms_to_surface_mm, 0.5);
  // One RMS per level, over the kept correspondences, falling as the stiffness is relaxed.
  ASSERT_EQ(r.rms_history.size(), NonrigidOptions{}.stiffness.size());
  EXPECT_LT(r.rms_history.back(), r.rms_history.front());
  EXPECT_LT(r.rms_history.back(), 0.5);
  EXPECT_GE(r.steps, int(r.rms_history.size()));
  EXPECT_GT(r.solver_iterations, 0);
  EXPECT_GT(r.rejected, 0);  // the rim: its closest points lie on the target's boundary
  EXPECT_LT(r.rejected, int(s.moving.vertices.size()) / 10);
}

// The registration stage's options (pipeline/register.hpp: rim pairs, the global stage, a softer
// schedule) on this fixture, whose deformation lies along the normal only: the surface is matched
// as closely, but the global affine stage absorbs part of the bumps as a vertical stretch whose
// slide along the sloped surface the schedule does not undo (a known limit, docs/registration.md).
TEST(Nonrigid, PipelineOptionsOnADeformationAlongTheNormal) {
  const Shapes& s = shapes();
  NonrigidOptions o;
  o.rim_distance_mm = 20;
  o.global_steps = 20;
  o.stiffness = {2, 1, 0.5, 0.2, 0.1};
  const NonrigidResult r = match(s.target, o);
  ASSERT_TRUE(r.ok) << r.message;
  o.global_steps = 0;
  const NonrigidResult without_global = match(s.target, o);
  const Errors e = errors(r.vertices, s.params, s.target_distance), e0 = errors(without_global.vertices, s.params, s.target_distance);
  print("pipeline options", r, e);
  print("the same without the global stage", without_global, e0);
  EXPECT_EQ(r.global_model, "affine");
  EXPECT_LE(e.rms_to_surface_mm, 0.1);
  EXPECT_LE(e0.rms_to_surface_mm, 0.1);
  EXPECT_LT(e0.mean_mm, 1);
  EXPECT_LT(e.mean_mm, 6);   // measured 5.3: the limit above, held so that it does not grow unseen
}

TEST(Nonrigid, NoisyTarget) {
  const Shapes& s = shapes();
  const NonrigidResult r = match(noisy(s.target, 1.0));
  ASSERT_TRUE(r.ok) << r.message;
  const Errors e = errors(r.vertices, s.params, s.target_distance);  // against the noiseless surface
  print("noise σ = 1 mm", r, e);
  EXPECT_LT(e.mean_mm, 2);
  EXPECT_LE(e.rms_to_surface_mm, 0.5);
}

// 30 % of the target removed (parameters x > 40): the covered part is matched, and the part of
// the template over the hole follows its neighbours instead of being dragged onto the cut edge,
// which is what happens without the boundary rejection.
TEST(Nonrigid, PartialTargetDoesNotDragTheRim) {
  const Shapes& s = shapes();
  const auto missing = [](const Vector2d& q) { return q.x() > 40; };
  const auto covered = [&](const Vector2d& q) { return !missing(q); };
  const io::Surface partial = without(s.target, s.target_params, missing);
  EXPECT_NEAR(1 - double(partial.triangles.size()) / s.target.triangles.size(), 0.3, 0.01);
  NonrigidOptions keep_rim;
  keep_rim.reject_target_boundary = false;
  const NonrigidResult r = match(partial), dragged = match(partial, keep_rim);
  ASSERT_TRUE(r.ok) << r.message;
  ASSERT_TRUE(dragged.ok) << dragged.message;

  const Errors in = errors(r.vertices, s.params, s.target_distance, covered);
  const Errors out = errors(r.vertices, s.params, s.target_distance, missing);
  const Errors out_before = errors(s.moving.vertices, s.params, s.target_distance, missing);
  const Errors out_dragged = errors(dragged.vertices, s.params, s.target_distance, missing);
  print("partial, covered part", r, in);
  print("partial, over the hole", r, out);
  print("partial, over the hole, before", r, out_before);
  print("partial, over the hole, no boundary rejection", dragged, out_dragged);
  EXPECT_LT(in.mean_mm, 2);
  EXPECT_LE(in.rms_to_surface_mm, 0.5);
  // Over the hole the deformation is unknown and the template extends its neighbours' affine
  // transforms (so it need not end nearer the truth than it started), but it is not dragged:
  // its edges keep their lengths and its normals stay near the true surface's, where without the
  // boundary rejection it is pulled onto the cut edge, edges collapsed and folded.
  EXPECT_LT(out.mean_mm, 10);
  EXPECT_LT(out.mean_mm, out_dragged.mean_mm / 3);
  const double stretch = smallest_stretch(s.moving, r.vertices, s.params, missing);
  const double stretch_dragged = smallest_stretch(s.moving, dragged.vertices, s.params, missing);
  const double turn = largest_turn(s.moving, r.vertices, s.params, missing);
  const double turn_dragged = largest_turn(s.moving, dragged.vertices, s.params, missing);
  std::printf("  over the hole: smallest edge stretch %.3f, largest normal turn from the truth %.1f degrees "
              "(no boundary rejection: %.3f, %.1f degrees)\n", stretch, turn, stretch_dragged, turn_dragged);
  EXPECT_GT(stretch, 0.8);
  EXPECT_LT(turn, 30);
  EXPECT_LT(stretch_dragged, 0.1);
  EXPECT_GT(turn_dragged, 60);
}

// The target as 10 mm thick axial slices would give it: terraces and vertical walls, ±5 mm off
// the true surface. Slices carry no detail finer than their spacing, so the schedule stops at
// α = 1 instead of following the terraces down to 0.2.
TEST(Nonrigid, StaircaseTarget) {
  const Shapes& s = shapes();
  const io::Surface stairs = staircase(100);
  const SurfaceDistance stairs_distance(stairs);
  EXPECT_GT(stairs.triangles.size(), 2 * 100 * 100u);  // the walls
  NonrigidOptions o;
  o.stiffness = {5, 2, 1};
  const NonrigidResult r = match_nonrigid(s.moving, stairs, stairs_distance, o);
  ASSERT_TRUE(r.ok) << r.message;
  const Errors e = errors(r.vertices, s.params, s.target_distance);  // against the smooth surface
  const Errors staircase_itself = errors(s.target.vertices, s.target_params, stairs_distance);
  print("staircase", r, e);
  std::printf("  the true surface's vertices are %.3f mm RMS from the staircase\n", staircase_itself.rms_to_surface_mm);
  EXPECT_GT(staircase_itself.rms_to_surface_mm, 1.5);
  EXPECT_LT(e.mean_mm, 2);
  EXPECT_LT(e.rms_to_surface_mm, 0.75 * staircase_itself.rms_to_surface_mm);
}

// The same staircase found as a slice stack and matched through its contours (the risers cut
// halfway between terraces) and its slabs instead of its terraces: the terraces' ±5 mm steps no
// longer pull.
TEST(Nonrigid, StaircaseTargetThroughItsContours) {
  const Shapes& s = shapes();
  const io::Surface stairs = staircase(100);
  const SurfaceDistance stairs_distance(stairs);
  const SliceStack stack = detect_slices(stairs);
  ASSERT_TRUE(stack.found) << stack.why_not;
  EXPECT_NEAR(stack.direction.z(), 1, 1e-12);
  EXPECT_NEAR(stack.spacing_mm, 10, 1e-9);
  NonrigidOptions o;
  o.stiffness = {5, 2, 1};
  const NonrigidResult through_terraces = match_nonrigid(s.moving, stairs, stairs_distance, o);
  const NonrigidResult r = match_nonrigid(s.moving, stairs, stairs_distance, o, stack);
  ASSERT_TRUE(through_terraces.ok) << through_terraces.message;
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.contour_points, int(stack.contour.size()));
  EXPECT_GT(r.contour_pairs, 0.9 * r.contour_points);
  const Errors e = errors(r.vertices, s.params, s.target_distance), before = errors(through_terraces.vertices, s.params, s.target_distance);
  print("staircase, its terraces", through_terraces, before);
  print("staircase, its contours", r, e);
  std::printf("  contour points %d, kept %d, %.3f mm RMS from the matched surface\n", r.contour_points, r.contour_pairs, r.contour_rms_mm);
  // measured: mean 1.41 → 0.98 mm, RMS to the true surface 1.21 → 0.81 mm (what is left lies
  // where no contour is: the square's border, with no rim pairs here, and the tops)
  EXPECT_LT(e.mean_mm, before.mean_mm);
  EXPECT_LT(e.rms_to_surface_mm, 0.75 * before.rms_to_surface_mm);
}

// The icosahedron subdivided `levels` times (each triangle into four), on the unit sphere.
io::Surface unit_sphere(int levels) {
  io::Surface s;
  for (const auto& v : test::icosahedron_vertices()) s.vertices.push_back(v.normalized());
  s.triangles = test::icosahedron_triangles();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> middle;
    const auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto found = middle.find(key);
      if (found != middle.end()) return found->second;
      s.vertices.push_back((s.vertices[a] + s.vertices[b]).normalized());
      return middle[key] = int(s.vertices.size()) - 1;
    };
    std::vector<std::array<int, 3>> finer;
    for (const auto& t : s.triangles) {
      const int ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
      finer.push_back({t[0], ab, ca});
      finer.push_back({t[1], bc, ab});
      finer.push_back({t[2], ca, bc});
      finer.push_back({ab, bc, ca});
    }
    s.triangles = finer;
  }
  return s;
}

// A closed surface: a sphere of radius 80 mm (2562 vertices) onto the same sphere deformed
// radially by up to 16 mm, meshed four times finer. Nothing is on a boundary, nothing rejected.
TEST(Nonrigid, ClosedSurface) {
  const auto radius = [](const Vector3d& d) { return 80 + 10 * d.x() * d.y() + 6 * d.z() * d.z() - 4 * d.x(); };
  io::Surface moving = unit_sphere(4), target = unit_sphere(5);
  std::vector<Vector3d> truth_at;
  for (auto& v : moving.vertices) {
    truth_at.push_back(radius(v) * v);
    v *= 80;
  }
  for (auto& v : target.vertices) v *= radius(v);
  const SurfaceDistance distance(target);
  const NonrigidResult r = match_nonrigid(moving, target, distance, {});
  ASSERT_TRUE(r.ok) << r.message;
  double mean = 0, before = 0, sum2 = 0;
  for (std::size_t i = 0; i < moving.vertices.size(); ++i) {
    mean += (r.vertices[i] - truth_at[i]).norm() / moving.vertices.size();
    before += (moving.vertices[i] - truth_at[i]).norm() / moving.vertices.size();
    sum2 += std::pow(distance.closest(r.vertices[i]).distance, 2);
  }
  const double rms = std::sqrt(sum2 / moving.vertices.size());
  std::printf("  closed: mean %.3f mm (before %.3f), RMS to the target %.3f mm; %d steps, %d CG iterations, %.3f s\n",
              mean, before, rms, r.steps, r.solver_iterations, r.seconds);
  EXPECT_GT(before, 3);
  EXPECT_LT(mean, 2);
  EXPECT_LT(mean, before / 3);
  EXPECT_LE(rms, 0.5);
  EXPECT_EQ(r.rejected, 0);
}

// The distance queries run on several threads; nothing else may depend on their number.
TEST(Nonrigid, SameBitsForAnyThreadCount) {
  const Shapes& s = shapes();
  NonrigidOptions one, two;
  one.threads = 1;
  two.threads = 2;
  one.stiffness = two.stiffness = {5, 1};
  const NonrigidResult a = match_nonrigid(s.moving, s.target, s.target_distance, one);
  const NonrigidResult b = match_nonrigid(s.moving, s.target, s.target_distance, two);
  ASSERT_TRUE(a.ok && b.ok);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.solver_iterations, b.solver_iterations);
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  for (std::size_t i = 0; i < a.vertices.size(); ++i)
    for (int k = 0; k < 3; ++k) ASSERT_EQ(test::bits(a.vertices[i][k]), test::bits(b.vertices[i][k])) << i;
  for (std::size_t l = 0; l < a.rms_history.size(); ++l)
    EXPECT_EQ(test::bits(a.rms_history[l]), test::bits(b.rms_history[l]));
}

// LDLT refactorisation and conjugate gradients solve the same equations (a coarse template, so
// the direct solver stays quick); a vertex of no triangle is left where it is.
TEST(Nonrigid, LdltAgreesWithConjugateGradients) {
  const Shapes& s = shapes();
  io::Surface coarse = grid(25, dome, false);
  coarse.vertices.push_back({1e3, 0, 0});
  NonrigidOptions cg, ldlt;
  cg.solver_tolerance = 1e-10;
  ldlt.solver = NonrigidSolver::LDLT;
  const NonrigidResult a = match_nonrigid(coarse, s.target, s.target_distance, cg);
  const NonrigidResult b = match_nonrigid(coarse, s.target, s.target_distance, ldlt);
  ASSERT_TRUE(a.ok) << a.message;
  ASSERT_TRUE(b.ok) << b.message;
  EXPECT_EQ(b.solver_iterations, 0);
  EXPECT_EQ(a.steps, b.steps);
  double largest = 0;
  for (std::size_t i = 0; i < a.vertices.size(); ++i) largest = std::max(largest, (a.vertices[i] - b.vertices[i]).norm());
  EXPECT_LT(largest, 1e-4);
  EXPECT_EQ(a.vertices.back(), coarse.vertices.back());
  EXPECT_GT((a.vertices.front() - coarse.vertices.front()).norm(), 1);  // the others moved
}

// A second piece of the template 1 m away has every correspondence rejected (too far): its block
// of the normal equations is the stiffness alone, singular. Both solvers must leave it where it
// was, not collapse it onto the centroid.
TEST(Nonrigid, APieceWithoutCorrespondencesStaysPut) {
  const Shapes& s = shapes();
  io::Surface two = grid(25, dome, false);
  const io::Surface far = two;
  const int base = int(two.vertices.size());
  for (const auto& v : far.vertices) two.vertices.push_back(v + Vector3d(1000, 0, 0));
  for (const auto& t : far.triangles) two.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  for (const NonrigidSolver solver : {NonrigidSolver::ConjugateGradient, NonrigidSolver::LDLT}) {
    NonrigidOptions o;
    o.solver = solver;
    const NonrigidResult r = match_nonrigid(two, s.target, s.target_distance, o);
    ASSERT_TRUE(r.ok) << r.message;
    double moved = 0;
    for (int i = base; i < int(two.vertices.size()); ++i) moved = std::max(moved, (r.vertices[i] - two.vertices[i]).norm());
    EXPECT_LT(moved, 1e-3) << (solver == NonrigidSolver::LDLT ? "LDLT" : "CG");
    EXPECT_GT((r.vertices.front() - two.vertices.front()).norm(), 1);  // the near piece matched
  }
}

// A flat patch stretched, sheared and shifted in its own plane: every vertex already lies on the
// target, so closest points see nothing (the default options leave it where it is); pairing the
// rims and the affine stage recover the motion.
TEST(Nonrigid, RimPairsAndTheAffineStageRecoverAnInPlaneMotion) {
  Eigen::Matrix2d A;
  A << 1.05, 0.03, -0.02, 0.97;
  const Vector2d shift(4, -3);
  const auto flat = [](const Vector2d& q) { return Vector3d(q.x(), q.y(), 0); };
  const auto moved = [&](const Vector2d& q) { return flat(A * q + shift); };
  std::vector<Vector2d> params;
  const io::Surface moving = grid(15, flat, false, &params), target = grid(41, moved, true);
  const SurfaceDistance target_distance(target);
  const auto error = [&](const NonrigidResult& r) {
    double sum = 0;
    for (std::size_t i = 0; i < params.size(); ++i) sum += (r.vertices[i] - moved(params[i])).norm();
    return sum / double(params.size());
  };
  const NonrigidResult plain = match_nonrigid(moving, target, target_distance, NonrigidOptions{});
  NonrigidOptions o;
  o.rim_distance_mm = 20;
  o.global_steps = 20;
  const NonrigidResult paired = match_nonrigid(moving, target, target_distance, o);
  ASSERT_TRUE(plain.ok) << plain.message;
  ASSERT_TRUE(paired.ok) << paired.message;
  EXPECT_EQ(plain.global_steps, 0);
  EXPECT_EQ(paired.global_model, "affine");
  EXPECT_GT(error(plain), 3.0);
  EXPECT_GT(paired.global_steps, 0);
  EXPECT_GE(paired.rim_pairs_at_start, 0.8 * paired.rim_vertices);   // not the corners: their two edges turn 90°
  EXPECT_LT(error(paired), 0.3) << "without rims " << error(plain);
}

// With half of the target gone, the target's rim runs along less than 80 % of the moving rim: the
// global stage is rigid, then a damped affine (stretch toward the missing side is unobserved); with a
// quarter of the rim left, there is none. Either way the rim pairs that remain do not fold the
// part beyond the cut.
TEST(Nonrigid, TheGlobalStageIsAffineOnlyWithMostOfTheRim) {
  const auto flat = [](const Vector2d& q) { return Vector3d(q.x(), q.y(), 0); };
  std::vector<Vector2d> params;
  const io::Surface moving = grid(15, flat, false), full = grid(41, flat, true, &params);
  NonrigidOptions o;
  o.rim_distance_mm = 20;
  o.global_steps = 20;
  o.rigid_min_rim_share = 0.4;   // half of the rim pairs 27 of 56, a quarter about 21
  for (const double keep : {0.0, -60.0}) {   // keep x < 0: half of the rim; x < −60: a quarter
    const io::Surface part = without(full, params, [&](const Vector2d& q) { return q.x() > keep; });
    const SurfaceDistance target_distance(part);
    const NonrigidResult r = match_nonrigid(moving, part, target_distance, o);
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_LT(r.rim_pairs_at_start, 0.8 * r.rim_vertices);
    EXPECT_EQ(r.global_model, keep == 0 ? "rigid, then damped affine" : "none") << r.rim_pairs_at_start << " of " << r.rim_vertices;
    double largest = 0;
    for (std::size_t i = 0; i < moving.vertices.size(); ++i) largest = std::max(largest, (r.vertices[i] - moving.vertices[i]).norm());
    EXPECT_LT(largest, 1.0) << keep;
  }
}

TEST(Nonrigid, BadOptionsAndInputsFailWithAMessage) {
  const Shapes& s = shapes();
  const auto fails = [&](const NonrigidOptions& o, const std::string& what, const io::Surface* moving = nullptr) {
    const NonrigidResult r = match_nonrigid(moving ? *moving : s.moving, s.target, s.target_distance, o);
    EXPECT_FALSE(r.ok) << what;
    EXPECT_NE(r.message.find(what), std::string::npos) << r.message;
    const auto& unchanged = moving ? moving->vertices : s.moving.vertices;
    ASSERT_EQ(r.vertices.size(), unchanged.size());
    for (std::size_t i = 0; i < unchanged.size(); ++i)
      for (int k = 0; k < 3; ++k) ASSERT_EQ(test::bits(r.vertices[i][k]), test::bits(unchanged[i][k])) << what;
  };
  const auto with = [](const std::function<void(NonrigidOptions&)>& change) {
    NonrigidOptions o;
    change(o);
    return o;
  };
  fails(with([](NonrigidOptions& o) { o.stiffness.clear(); }), "stiffness schedule is empty");
  fails(with([](NonrigidOptions& o) { o.stiffness = {10, 0}; }), "stiffness[1] = 0");
  fails(with([](NonrigidOptions& o) { o.stiffness = {-1}; }), "stiffness[0] = -1");
  fails(with([](NonrigidOptions& o) { o.stiffness = {std::nan("")}; }), "stiffness[0]");
  fails(with([](NonrigidOptions& o) { o.stiffness = {HUGE_VAL}; }), "stiffness[0]");
  fails(with([](NonrigidOptions& o) { o.gamma = 0; }), "gamma");
  fails(with([](NonrigidOptions& o) { o.max_steps_per_stiffness = 0; }), "max_steps_per_stiffness");
  fails(with([](NonrigidOptions& o) { o.tolerance = -1; }), "tolerance = -1");
  fails(with([](NonrigidOptions& o) { o.max_distance_mm = 0; }), "max_distance_mm");
  fails(with([](NonrigidOptions& o) { o.max_normal_angle_deg = 0; }), "max_normal_angle_deg");
  fails(with([](NonrigidOptions& o) { o.max_normal_angle_deg = 181; }), "max_normal_angle_deg");
  fails(with([](NonrigidOptions& o) { o.solver_tolerance = 0; }), "solver_tolerance");
  fails(with([](NonrigidOptions& o) { o.max_solver_iterations = 0; }), "max_solver_iterations");
  fails(with([](NonrigidOptions& o) { o.threads = -1; }), "threads");
  fails(with([](NonrigidOptions& o) { o.rim_distance_mm = -1; }), "rim_distance_mm");
  fails(with([](NonrigidOptions& o) { o.rim_weight = 0; }), "rim_weight");
  fails(with([](NonrigidOptions& o) { o.global_steps = -1; }), "global_steps");
  fails(with([](NonrigidOptions& o) { o.global_trim = 0.95; }), "global_trim");
  fails(with([](NonrigidOptions& o) { o.affine_min_rim_share = 1.5; }), "affine_min_rim_share");
  fails(with([](NonrigidOptions& o) { o.rigid_min_rim_share = 0.9; }), "rigid_min_rim_share");
  fails(with([](NonrigidOptions& o) { o.schedule_rim_weight = -1; }), "schedule_rim_weight");
  fails(with([](NonrigidOptions& o) { o.partial_stretch_prior = std::nan(""); }), "partial_stretch_prior");

  io::Surface no_edges;
  no_edges.vertices = {{0, 0, 0}, {1, 0, 0}};
  fails({}, "no edges", &no_edges);
  io::Surface bad_index = s.moving;
  bad_index.triangles[5][1] = -3;
  fails({}, "triangle 5 refers to vertex -3", &bad_index);
  io::Surface not_finite = s.moving;
  not_finite.vertices[7].x() = std::nan("");
  fails({}, "vertex 7 is not finite", &not_finite);
  // Far from the target: every correspondence is rejected.
  io::Surface away = s.moving;
  for (auto& v : away.vertices) v.z() += 500;
  fails({}, "none of the 3600 correspondences survive: 3600 farther than 30 mm", &away);
  // Upside down: every normal opposes the target's.
  io::Surface flipped = s.moving;
  for (auto& t : flipped.triangles) std::swap(t[1], t[2]);
  fails({}, "normals more than 60 degrees apart", &flipped);
  // Too few iterations for the conjugate gradients.
  fails(with([](NonrigidOptions& o) { o.max_solver_iterations = 2; }), "conjugate gradients did not converge");
  // A query object that is not the target's.
  const io::Surface other = grid(10, dome, false);
  const NonrigidResult r = match_nonrigid(s.moving, other, s.target_distance, {});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("distance query"), std::string::npos) << r.message;
}

}  // namespace
}  // namespace phrenic::registration
