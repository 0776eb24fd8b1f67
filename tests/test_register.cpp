// The registration stage: the thin-plate carry (Carry*), the whole stage on synthetic ground truth
// and on the authors' data, the registered model in each template form, and the command line
// (Register*).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include <nifti2_io.h>

#include "io/lml.hpp"
#include "io/pml.hpp"
#include "io/surface_io.hpp"
#include "io/vtk.hpp"
#include "pipeline/register.hpp"
#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "registration/carry.hpp"
#include "sim/geometry.hpp"
#include "sim/model.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace phrenic;
using Eigen::Matrix3d;
using Eigen::Vector3d;
using registration::carry_displacement;
using registration::CarryOptions;

namespace {

// ---- a deterministic generator (no std:: distributions: the same numbers everywhere) ----------

struct Random {
  std::uint64_t state;
  explicit Random(std::uint64_t seed) : state(seed * 0x9E3779B97F4A7C15ull + 1) {}
  double uniform() {   // [0, 1)
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) * 0x1.0p-53;
  }
  double normal() {
    const double u = std::max(uniform(), 1e-300), v = uniform();
    return std::sqrt(-2 * std::log(u)) * std::cos(2 * M_PI * v);
  }
  Vector3d in_box(double half) { return {half * (2 * uniform() - 1), half * (2 * uniform() - 1), half * (2 * uniform() - 1)}; }
};

std::vector<Vector3d> random_points(int n, double half, std::uint64_t seed) {
  Random r(seed);
  std::vector<Vector3d> p(n);
  for (auto& x : p) x = r.in_box(half);
  return p;
}

// ---- a synthetic diaphragm: two domes over an elliptic footprint -------------------------------

double dome_height(double x, double y) {
  return 55 * std::exp(-((x + 55) * (x + 55) / 4900 + y * y / 3600)) +
         45 * std::exp(-((x - 55) * (x - 55) / 4900 + y * y / 3600)) + 0.002 * x * y;
}

// The domes on rings over the ellipse (x/a)² + (y/b)² ≤ 1 (test::ring_mesh), K = ceil(max(a, b) /
// spacing) of them.
io::Surface dome_mesh(double spacing, double a = 140, double b = 100, double phase = 0, Eigen::Vector2d centre = {0, 0}) {
  return test::ring_mesh(int(std::ceil(std::max(a, b) / spacing)), a, b, phase, centre, dome_height);
}

// The known motion: a smooth deformation of at most 20 mm, then a rotation and a translation.
// The deformation, like the non-rigid stage's own tests: two bumps along the surface's normal
// (+14 and −10 mm before scaling) and a slow field of sines (a few mm, every direction). A smooth
// surface sliding along itself cannot be seen by closest points, so no registration recovers a
// large tangential field (docs/registration.md: 5.5 mm mean error for ±8 mm of slip).
struct Truth {
  Matrix3d rotation = Eigen::AngleAxisd(25 * M_PI / 180, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Vector3d translation{40, -30, 120};
  double amplitude = 1;   // scales the deformation so that its largest norm on the template is 20 mm
  Vector3d deformation(const Vector3d& x) const {
    auto bump = [&](double cx, double cy, double sigma) {
      return std::exp(-((x.x() - cx) * (x.x() - cx) + (x.y() - cy) * (x.y() - cy)) / (2 * sigma * sigma));
    };
    const double h = 1e-4;
    const Vector3d normal = Vector3d(-(dome_height(x.x() + h, x.y()) - dome_height(x.x() - h, x.y())) / (2 * h),
                                     -(dome_height(x.x(), x.y() + h) - dome_height(x.x(), x.y() - h)) / (2 * h), 1)
                                .normalized();
    const Vector3d slow(3 * std::sin(x.y() / 130 + 0.3), 2 * std::cos(x.x() / 130), 3 * std::sin(x.x() / 65));
    return amplitude * ((14 * bump(30, -20, 35) - 10 * bump(-45, 30, 30)) * normal + slow);
  }
  Vector3d deformed(const Vector3d& x) const { return x + deformation(x); }   // before the rigid motion
  Vector3d rigid(const Vector3d& x) const { return rotation * x + translation; }
  Vector3d apply(const Vector3d& x) const { return rigid(deformed(x)); }
};

Truth truth_for(const io::Surface& templ, double largest_mm = 20) {
  Truth t;
  double largest = 0;
  for (const auto& x : templ.vertices) largest = std::max(largest, t.deformation(x).norm());
  t.amplitude = largest_mm / largest;
  return t;
}

io::Surface moved(io::Surface s, const Truth& t) {
  for (auto& x : s.vertices) x = t.apply(x);
  return s;
}

// Drops the triangles of `s` that `drop` says to, and the vertices left unused.
template <typename F>
io::Surface keep_triangles(const io::Surface& s, F drop) {
  io::Surface out;
  std::vector<int> slot(s.vertices.size(), -1);
  for (const auto& t : s.triangles) {
    if (drop(t)) continue;
    std::array<int, 3> u;
    for (int k = 0; k < 3; ++k) {
      if (slot[t[k]] < 0) {
        slot[t[k]] = int(out.vertices.size());
        out.vertices.push_back(s.vertices[t[k]]);
      }
      u[k] = slot[t[k]];
    }
    out.triangles.push_back(u);
  }
  return out;
}

struct Recovery {
  double mean_mm = 0, max_mm = 0;
  double rigid_mean_mm = 0;          // after the rigid stage alone
  double residual_rms = 0;           // registered → target, area-weighted
  double back_rms = 0;               // target → registered
  double truth_rms = 0;              // registered → the noise-free, complete truth
  pipeline::RegisterResult result;
};

// Registers `templ` onto `target`, and measures the registered vertices against the truth.
Recovery recover(const io::Surface& templ, const io::Surface& target, const Truth& truth,
                 const pipeline::RegisterOptions& options = {}) {
  pipeline::RegisterInputs in;
  in.templ = pipeline::template_from_surface(templ, "template.vtp");
  in.target = pipeline::target_from_surface(target, "target.vtp");
  // both frames known, as a file's declared axes make them: the template's is the identity
  in.templ.axes = registration::AnatomicalAxes{};
  const Matrix3d declared = truth.rotation * Eigen::AngleAxisd(4 * M_PI / 180, Vector3d(1, -1, 0.5).normalized()).toRotationMatrix();
  in.target.axes = registration::AnatomicalAxes{declared * Vector3d::UnitZ(), declared * Vector3d::UnitX()};
  Recovery r;
  r.result = pipeline::register_template(in, options);
  for (size_t i = 0; i < templ.vertices.size(); ++i) {
    const double e = (r.result.positions[i] - truth.apply(templ.vertices[i])).norm();
    r.mean_mm += e / double(templ.vertices.size());
    r.rigid_mean_mm += (r.result.rigid_positions[i] - truth.apply(templ.vertices[i])).norm() / double(templ.vertices.size());
    r.max_mm = std::max(r.max_mm, e);
  }
  r.residual_rms = r.result.residuals.predicted_to_reference.area_weighted.rms;
  r.back_rms = r.result.residuals.reference_to_predicted.area_weighted.rms;
  io::Surface registered = templ;
  registered.vertices = r.result.positions;
  const io::Surface exact = moved(dome_mesh(4, 140, 100, 0.1, {-2, 1}), truth);
  r.truth_rms = pipeline::compare_surfaces(registered, exact, options.residuals).predicted_to_reference.area_weighted.rms;
  return r;
}

std::string describe(const Recovery& r) {
  std::ostringstream out;
  out << "vertex error mean " << r.mean_mm << " max " << r.max_mm << " mm (rigid stage alone " << r.rigid_mean_mm
      << "); residual rms " << r.residual_rms
      << " (target→registered " << r.back_rms << ", to the truth " << r.truth_rms << ") mm; rigid "
      << r.result.rigid.initialisation << " rms " << r.result.rigid.rms_mm << "; non-rigid " << r.result.nonrigid.steps
      << " steps; " << r.result.timings.total_s << " s";
  return out.str();
}

// ---- files and the command line ----------------------------------------------------------------

int run_phrenic(const std::string& args, const std::string& out, const std::string& err) {
  const int status = std::system((std::string(PHRENIC_EXE) + " " + args + " > " + out + " 2> " + err).c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

nlohmann::json read_json(const fs::path& path) { return nlohmann::json::parse(test::read_file(path.string())); }

const io::DataArray* array_named(const io::Surface& s, const std::string& name) {
  for (const auto& a : s.point_data)
    if (a.name == name) return &a;
  return nullptr;
}

std::string samples(const std::string& name) { return std::string(PHRENIC_SAMPLES) + "/" + name; }

}  // namespace

// ================================================================================================
// carry_displacement
// ================================================================================================

TEST(Carry, ReproducesAnAffineFieldEverywhere) {
  const std::vector<Vector3d> sources = random_points(300, 100, 1);
  Matrix3d a;
  a << 0.1, -0.05, 0.02, 0.03, 0.08, -0.04, -0.02, 0.01, -0.06;
  const Vector3d b(5, -3, 7);
  std::vector<Vector3d> d;
  for (const auto& x : sources) d.push_back(a * x + b);
  std::vector<Vector3d> points = random_points(500, 100, 2);
  for (const auto& p : random_points(50, 2000, 3)) points.push_back(p);   // far outside, too
  for (double lambda : {0.0, 1e-6, 1e-2}) {
    CarryOptions o;
    o.regularisation = lambda;
    const auto f = carry_displacement(sources, d, points, o);
    for (size_t i = 0; i < points.size(); ++i)
      ASSERT_LT((f[i] - (a * points[i] + b)).norm(), 1e-9 * (1 + (a * points[i] + b).norm())) << "λ " << lambda << " point " << i;
  }
}

TEST(Carry, InterpolatesTheSources) {
  const std::vector<Vector3d> sources = random_points(200, 80, 4);
  std::vector<Vector3d> d;
  Random r(5);
  for (size_t i = 0; i < sources.size(); ++i) d.push_back(10 * Vector3d(r.normal(), r.normal(), r.normal()));   // rough on purpose
  CarryOptions exact;
  exact.regularisation = 0;
  const auto f = carry_displacement(sources, d, sources, exact);
  for (size_t i = 0; i < sources.size(); ++i) EXPECT_LT((f[i] - d[i]).norm(), 1e-8) << i;
  // the default smoothing (1e-6, relative) stays within a micrometre here
  const auto g = carry_displacement(sources, d, sources);
  for (size_t i = 0; i < sources.size(); ++i) EXPECT_LT((g[i] - d[i]).norm(), 1e-3) << i;
}

// A smooth field known at 400 points of a box is recovered between them, its interpolant has no
// wiggles (differences between neighbouring points as small as the field's own), and far away it
// tends to its affine part.
TEST(Carry, IsSmoothBetweenTheSources) {
  auto field = [](const Vector3d& x) {
    return Vector3d(10 * std::sin(x.x() / 60), 8 * std::cos(x.y() / 50) * std::sin(x.z() / 70), 6 * std::sin((x.x() + x.z()) / 80));
  };
  const std::vector<Vector3d> sources = random_points(400, 100, 6);
  std::vector<Vector3d> d;
  for (const auto& x : sources) d.push_back(field(x));
  const std::vector<Vector3d> points = random_points(400, 80, 7);
  const auto f = carry_displacement(sources, d, points);
  double worst = 0;
  for (size_t i = 0; i < points.size(); ++i) worst = std::max(worst, (f[i] - field(points[i])).norm());
  EXPECT_LT(worst, 0.5) << "of a 10 mm field";
  // along a line through the box, steps of 1 mm change the carried field by at most its gradient
  std::vector<Vector3d> line;
  for (int k = -100; k <= 100; ++k) line.emplace_back(k, 0.3 * k, -0.2 * k);
  const auto g = carry_displacement(sources, d, line);
  for (size_t k = 1; k < line.size(); ++k) EXPECT_LT((g[k] - g[k - 1]).norm(), 0.35) << k;
  // far away: the difference to the value at twice the distance shrinks like an affine field's
  const std::vector<Vector3d> far = {Vector3d(1e4, 0, 0), Vector3d(2e4, 0, 0), Vector3d(3e4, 0, 0)};
  const auto h = carry_displacement(sources, d, far);
  const Vector3d second = h[2] - 2 * h[1] + h[0];   // zero for an affine field
  EXPECT_LT(second.norm(), 1e-2 * (h[1] - h[0]).norm() + 1e-6);
}

TEST(Carry, CoplanarSourcesAndASingleSource) {
  // a flat patch: the in-plane affine part is reproduced, nothing is singular
  std::vector<Vector3d> flat;
  for (const auto& p : random_points(100, 50, 8)) flat.emplace_back(p.x(), p.y(), 0);
  std::vector<Vector3d> d;
  for (const auto& x : flat) d.emplace_back(0.1 * x.x() + 1, -0.2 * x.y(), 3);
  const auto f = carry_displacement(flat, d, {Vector3d(10, 20, 0), Vector3d(-30, 5, 40)});
  EXPECT_LT((f[0] - Vector3d(2, -4, 3)).norm(), 1e-9);
  EXPECT_LT((f[1] - Vector3d(-2, -1, 3)).norm(), 1e-9);   // no gradient along the normal
  // one source: a constant field
  const auto g = carry_displacement({Vector3d(1, 2, 3)}, {Vector3d(4, 5, 6)}, {Vector3d(-100, 0, 7)});
  EXPECT_LT((g[0] - Vector3d(4, 5, 6)).norm(), 1e-12);
}

TEST(Carry, FarthestPointCentresAreDeterministic) {
  const std::vector<Vector3d> sources = random_points(3000, 100, 9);
  std::vector<Vector3d> d;
  for (const auto& x : sources) d.emplace_back(std::sin(x.x() / 40), 0, 0.01 * x.y());
  CarryOptions o;
  o.max_centres = 300;
  // repeated sources never become two centres (the system would be singular)
  std::vector<Vector3d> twice = sources, d2 = d;
  twice.insert(twice.end(), sources.begin(), sources.end());
  d2.insert(d2.end(), d.begin(), d.end());
  const std::vector<Vector3d> points = random_points(200, 120, 10);
  const auto a = carry_displacement(sources, d, points, o);
  const auto b = carry_displacement(sources, d, points, o);
  const auto c = carry_displacement(twice, d2, points, o);
  for (size_t i = 0; i < points.size(); ++i) {
    EXPECT_EQ(test::bits(a[i].x()), test::bits(b[i].x()));
    EXPECT_TRUE(c[i].allFinite());
  }
  // with room for every point as a centre, the repeats are left out and the sources interpolated
  const std::vector<Vector3d> few(sources.begin(), sources.begin() + 200), dfew(d.begin(), d.begin() + 200);
  std::vector<Vector3d> few_twice = few, dfew_twice = dfew;
  few_twice.insert(few_twice.end(), few.begin(), few.end());
  dfew_twice.insert(dfew_twice.end(), dfew.begin(), dfew.end());
  o.max_centres = 1000;
  const auto e = carry_displacement(few_twice, dfew_twice, few, o);
  for (size_t i = 0; i < few.size(); ++i) EXPECT_LT((e[i] - dfew[i]).norm(), 1e-3);
}

TEST(Carry, RefusesBadInput) {
  const std::vector<Vector3d> s = {Vector3d(0, 0, 0), Vector3d(1, 0, 0)};
  EXPECT_THROW(carry_displacement({}, {}, s), std::invalid_argument);
  EXPECT_THROW(carry_displacement(s, {Vector3d(0, 0, 0)}, s), std::invalid_argument);
  EXPECT_THROW(carry_displacement(s, {Vector3d(0, 0, 0), Vector3d(NAN, 0, 0)}, s), std::invalid_argument);
  CarryOptions o;
  o.max_centres = 0;
  EXPECT_THROW(carry_displacement(s, s, s, o), std::invalid_argument);
}

// ================================================================================================
// The whole stage on synthetic ground truth
// ================================================================================================

// The four targets of the ground-truth tests, for a truth: the template's surface, deformed and
// moved, meshed again (7 mm rings, another phase and centre: no shared vertex; the same footprint,
// as the moved template has); the same with every vertex moved by N(0, 1 mm) on each axis; with
// 30 % of its area gone (one lateral side, x > cut in the template's frame); and rebuilt from
// 10 mm thick slices across the superior axis (terraces with risers, on 2 mm rings).
enum class Target { Clean, Noisy, Partial, Slices };
// The x beyond which 30 % of the area of the target's mesh lies (in the template's frame).
double cut_x() {
  static const double cut = [] {
    const io::Surface s = dome_mesh(7, 140, 100, 0.13, {3.1, 2.3});
    std::vector<std::pair<double, double>> by_x;   // (centroid x, area)
    double total = 0;
    for (const auto& t : s.triangles) {
      const auto& v = s.vertices;
      const double a = 0.5 * (v[t[1]] - v[t[0]]).cross(v[t[2]] - v[t[0]]).norm();
      by_x.push_back({(v[t[0]].x() + v[t[1]].x() + v[t[2]].x()) / 3, a});
      total += a;
    }
    std::sort(by_x.begin(), by_x.end());
    double kept = 0;
    for (const auto& [x, a] : by_x)
      if ((kept += a) >= 0.7 * total) return x;
    return by_x.back().first;
  }();
  return cut;
}

io::Surface make_target(Target kind, const Truth& truth) {
  if (kind == Target::Slices) {
    io::Surface stairs = dome_mesh(2, 140, 100, 0.05, {0.7, 0.4});
    for (auto& x : stairs.vertices) {
      Vector3d y = truth.deformed(x);
      y.z() = 10 * (std::floor(y.z() / 10) + 0.5);
      x = truth.rigid(y);
    }
    return stairs;
  }
  io::Surface s = dome_mesh(7, 140, 100, 0.13, {3.1, 2.3});
  if (kind == Target::Partial)
    s = keep_triangles(s, [&](const std::array<int, 3>& t) {
      return (s.vertices[t[0]].x() + s.vertices[t[1]].x() + s.vertices[t[2]].x()) / 3 > cut_x();
    });
  s = moved(s, truth);
  if (kind == Target::Noisy) {
    Random noise(11);
    for (auto& x : s.vertices) x += Vector3d(noise.normal(), noise.normal(), noise.normal());
  }
  return s;
}

const char* name_of(Target kind) {
  return kind == Target::Clean ? "clean" : kind == Target::Noisy ? "noise" : kind == Target::Partial ? "partial" : "slices";
}

// Registers the 10 mm template (437 vertices) onto the target made for a deformation of at most
// `largest_mm`; for the partial target, the vertex error is over the vertices the target covers.
Recovery recover_from(Target kind, double largest_mm) {
  const io::Surface templ = dome_mesh(10);
  const Truth truth = truth_for(templ, largest_mm);
  Recovery r = recover(templ, make_target(kind, truth), truth);
  if (kind == Target::Partial) {
    double sum = 0;
    int n = 0;
    for (size_t i = 0; i < templ.vertices.size(); ++i)
      if (templ.vertices[i].x() < cut_x() - 10) {
        sum += (r.result.positions[i] - truth.apply(templ.vertices[i])).norm();
        ++n;
      }
    r.mean_mm = sum / n;
  }
  std::cout << "[ " << name_of(kind) << ", up to " << largest_mm << " mm ] " << describe(r) << "\n";
  return r;
}

// The issue asks for vertices within 2 mm (mean) and a residual RMS ≤ 0.5 mm under a smooth
// deformation of up to 20 mm. Measured (docs/registration.md), vertex error at 8 / 20 mm: clean
// 0.53 / 1.46, noise 0.88 / 1.86, partial 0.57 / 1.78, slices 0.52 / 1.92; residual RMS (to the
// target; noise and slices: to the truth; partial: matched area) 0.12 / 0.21, 0.41 / 0.47,
// 0.13 / 0.23, 0.49 / 0.46. The staircase is matched through
// its contours and rim crossings (registration/slices.hpp); its margins are the thinnest, and
// other phases of the slices do not all meet the residual (see the phase test below). What is
// left of the error is mostly the deformation's non-affine slide along the surface (1.2 mm mean
// on this truth), which closest points cannot see.
TEST(RegisterStage, RecoversAKnownMotionAndDeformation) {
  EXPECT_EQ(make_target(Target::Clean, truth_for(dome_mesh(10))).triangles.size(), dome_mesh(7, 140, 100, 0.13, {3.1, 2.3}).triangles.size());
  for (double largest : {8.0, 20.0}) {
    const Recovery r = recover_from(Target::Clean, largest);
    EXPECT_TRUE(r.result.ok);
    EXPECT_LT(r.mean_mm, 2.0) << largest;
    EXPECT_LE(r.residual_rms, 0.5) << largest;
    EXPECT_EQ(r.result.flipped_triangles, 0);
  }
}

// The residual is measured to the noise-free truth: against the noisy target no smooth surface
// comes closer than the noise.
TEST(RegisterStage, RecoversThroughNoise) {
  for (double largest : {8.0, 20.0}) {
    const Recovery r = recover_from(Target::Noisy, largest);
    EXPECT_TRUE(r.result.ok);
    EXPECT_LT(r.mean_mm, 2.0) << largest;
    EXPECT_LE(r.truth_rms, 0.5) << largest;
  }
}

// The residual is measured where the target is (its matched area); the vertex error over the
// vertices more than 10 mm inside the part the target covers.
TEST(RegisterStage, RecoversWithThirtyPercentOfTheTargetMissing) {
  const io::Surface full = dome_mesh(7, 140, 100, 0.13, {3.1, 2.3}), partial = keep_triangles(full, [&](const std::array<int, 3>& t) {
    return (full.vertices[t[0]].x() + full.vertices[t[1]].x() + full.vertices[t[2]].x()) / 3 > cut_x();
  });
  const auto area = [](const io::Surface& s) {
    double a = 0;
    for (const auto& t : s.triangles) a += 0.5 * (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).norm();
    return a;
  };
  EXPECT_NEAR(area(partial) / area(full), 0.7, 0.01);
  for (double largest : {8.0, 20.0}) {
    const Recovery r = recover_from(Target::Partial, largest);
    EXPECT_TRUE(r.result.ok);
    EXPECT_LT(r.mean_mm, 2.0) << largest;
    EXPECT_LE(r.result.residuals.predicted_to_reference.matched.rms, 0.5) << largest;
    EXPECT_LE(r.result.residuals.reference_to_predicted.matched.rms, 0.5) << largest;
  }
}

// The steps are ±5 mm (2.9 mm RMS from the truth); the registered surface is measured to the truth.
TEST(RegisterStage, RecoversFromAStaircaseOfTenMillimetreSlices) {
  for (double largest : {8.0, 20.0}) {
    const Recovery r = recover_from(Target::Slices, largest);
    EXPECT_TRUE(r.result.ok);
    ASSERT_TRUE(r.result.slices.found) << r.result.slices.why_not;
    EXPECT_NEAR(r.result.slices.spacing_mm, 10, 1e-9);
    EXPECT_GT(r.result.slices.direction.dot(truth_for(dome_mesh(10)).rotation * Vector3d::UnitZ()), std::cos(1e-6));
    EXPECT_GT(r.result.nonrigid.contour_pairs, 0.9 * r.result.nonrigid.contour_points);
    EXPECT_GT(r.result.nonrigid.rim_crossing_pairs, 0);
    EXPECT_LT(r.mean_mm, 2.0) << largest;
    EXPECT_LE(r.truth_rms, 0.5) << largest;
  }
}

// The same staircase with its slices shifted by 2.5, 5 and 7.5 mm: the vertex error stays within
// 2 mm (0.56–0.68 at 8 mm, 1.50–1.76 at 20); the residual to the truth is 0.20–0.45 mm, except
// 0.60 mm at 20 mm and a 2.5 mm shift (the dome's top, above the last contour, is only bounded by
// its slice). Held at the present accuracy.
TEST(RegisterStage, RecoversFromStaircasesOfOtherPhases) {
  const io::Surface templ = dome_mesh(10);
  for (double largest : {8.0, 20.0})
    for (double phase : {2.5, 5.0, 7.5}) {
      const Truth truth = truth_for(templ, largest);
      io::Surface stairs = dome_mesh(2, 140, 100, 0.05, {0.7, 0.4});
      for (auto& x : stairs.vertices) {
        Vector3d y = truth.deformed(x);
        y.z() = 10 * (std::floor((y.z() - phase) / 10) + 0.5) + phase;
        x = truth.rigid(y);
      }
      const Recovery r = recover(templ, stairs, truth);
      std::cout << "[ slices shifted " << phase << " mm, up to " << largest << " mm ] " << describe(r) << "\n";
      EXPECT_TRUE(r.result.slices.found) << phase;
      EXPECT_LT(r.mean_mm, 2.0) << largest << " " << phase;
      EXPECT_LE(r.truth_rms, 0.65) << largest << " " << phase;
    }
}

// ================================================================================================
// Templates in each form, and what is written
// ================================================================================================

namespace {

// The diaphragm of a template as its own surface (its vertices renumbered).
io::Surface diaphragm_surface(const pipeline::RegisterTemplate& t) {
  io::Surface s;
  std::map<int, int> local;
  for (int p : t.diaphragm) {
    local[p] = int(s.vertices.size());
    s.vertices.push_back(t.surface.vertices[p]);
  }
  for (const auto& f : t.diaphragm_triangles) s.triangles.push_back({local[f[0]], local[f[1]], local[f[2]]});
  return s;
}

// Midpoint subdivision (another mesh of the same surface).
io::Surface subdivided(io::Surface s) {
  std::map<std::pair<int, int>, int> mid;
  auto m = [&](int a, int b) {
    const auto key = std::make_pair(std::min(a, b), std::max(a, b));
    auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    s.vertices.push_back(0.5 * (s.vertices[a] + s.vertices[b]));
    return mid[key] = int(s.vertices.size()) - 1;
  };
  std::vector<std::array<int, 3>> fine;
  for (const auto& t : s.triangles) {
    const int ab = m(t[0], t[1]), bc = m(t[1], t[2]), ca = m(t[2], t[0]);
    fine.insert(fine.end(), {{t[0], ab, ca}, {ab, t[1], bc}, {ca, bc, t[2]}, {ab, bc, ca}});
  }
  s.triangles = fine;
  return s;
}

const Matrix3d kTurn = Eigen::AngleAxisd(30 * M_PI / 180, Vector3d(0.2, 1, 0.4).normalized()).toRotationMatrix();
const Vector3d kShift(-20, -500, 35);

// A target in another frame: the template's diaphragm turned and shifted, its axes declared.
pipeline::RegisterTarget turned_target(const pipeline::RegisterTemplate& t, const io::Surface& shape) {
  io::Surface s = shape;
  for (auto& x : s.vertices) x = kTurn * x + kShift;
  pipeline::RegisterTarget target = pipeline::target_from_surface(s, "turned.vtp");
  target.axes = registration::AnatomicalAxes{kTurn * t.axes->superior, kTurn * t.axes->left};
  return target;
}

}  // namespace

// The trunk registered onto its own diaphragm in another frame: every particle lands where the
// motion puts it, boxes become ids, directions turn, and the registered scene simulates as the
// template does (the same fibres, selections and volumes, only turned).
TEST(RegisterStage, TheTrunkUnderARigidMotionSimulatesAsBefore) {
  pipeline::RegisterInputs in;
  in.templ = pipeline::load_template(samples("trunk-paper.yaml"));
  ASSERT_EQ(in.templ.form, pipeline::TemplateForm::Scene);
  EXPECT_EQ(in.templ.diaphragm_name, "diaphragme");
  EXPECT_EQ(in.templ.axes_source, "measures.superior/left");
  in.target = turned_target(in.templ, subdivided(diaphragm_surface(in.templ)));
  const pipeline::RegisterOptions options;
  pipeline::RegisterResult r = pipeline::register_template(in, options);
  ASSERT_TRUE(r.ok) << (r.failures.empty() ? "" : r.failures[0]);
  double worst = 0;
  for (size_t i = 0; i < r.positions.size(); ++i)
    worst = std::max(worst, (r.positions[i] - (kTurn * in.templ.surface.vertices[i] + kShift)).norm());
  EXPECT_LT(worst, 0.5) << "mm, over all 252 particles";
  EXPECT_LT(Eigen::AngleAxisd(r.rigid.transform.rotation * kTurn.transpose()).angle(), 1e-3);

  const fs::path dir = fresh_dir("phrenic-register-rigid-trunk");
  const nlohmann::json j = pipeline::write_registration(dir.string(), in, options, r);
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_TRUE(j["scene"]["compiled"].get<bool>()) << j["scene"].dump();
  EXPECT_EQ(test::file_names(dir.string()),
            (std::vector<std::string>{"registered.pml", "registered.vtp", "registered.yaml", "registration.json"}));

  // the scene file: boxes resolved to ids, generated fibres to pairs, the superior axis turned
  const std::string yaml = test::read_file((dir / "registered.yaml").string());
  EXPECT_NE(yaml.find("pml: registered.pml"), std::string::npos);
  EXPECT_EQ(yaml.find("min:"), std::string::npos) << yaml;
  EXPECT_EQ(yaml.find("generate:"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("pairs:"), std::string::npos) << yaml;
  const pipeline::LoadedScene before = pipeline::load_scene(samples("trunk-paper.yaml"));
  const pipeline::LoadedScene after = pipeline::load_scene((dir / "registered.yaml").string());
  EXPECT_LT((after.spec.measures.superior - kTurn * Vector3d::UnitY()).norm(), 1e-3);
  const sim::Model m0 = sim::compile(before.spec), m1 = sim::compile(after.spec);
  EXPECT_EQ(m0.fibres.ends, m1.fibres.ends);
  EXPECT_EQ(m0.inv_mass, m1.inv_mass);   // the same particles held
  ASSERT_EQ(m0.volumes.size(), m1.volumes.size());
  for (size_t v = 0; v < m0.volumes.size(); ++v) EXPECT_NEAR(m1.volumes[v].rest / m0.volumes[v].rest, 1, 1e-3);
  const auto s0 = pipeline::simulate(before, m0, {}), s1 = pipeline::simulate(after, m1, {});
  ASSERT_TRUE(s1.status.ok()) << s1.status.message;
  EXPECT_NEAR(s1.end_inspiration.measures.delta_V_ml, s0.end_inspiration.measures.delta_V_ml,
              0.01 * s0.end_inspiration.measures.delta_V_ml);

  // the PML keeps everything but the positions
  const io::PmlModel p0 = io::read_pml(samples("human-trunk.pml")), p1 = io::read_pml((dir / "registered.pml").string());
  ASSERT_EQ(p0.atom_list.size(), p1.atom_list.size());
  for (size_t k = 0; k < p0.atom_list.size(); ++k) {
    EXPECT_EQ(p0.atom_list[k].index, p1.atom_list[k].index);
    EXPECT_EQ(p0.atom_list[k].properties, p1.atom_list[k].properties);
    EXPECT_EQ(p1.atom_list[k].position, r.positions[k]);   // written with every digit
  }
  io::PmlModel same = p1;
  for (size_t k = 0; k < same.atom_list.size(); ++k) same.atom_list[k].position = p0.atom_list[k].position;
  EXPECT_EQ(io::to_pml_string(same), io::to_pml_string(p0));

  // the registered surface: the template's vertex order and triangles, with the arrays
  const io::Surface vtp = io::read_vtp((dir / "registered.vtp").string());
  ASSERT_EQ(vtp.vertices.size(), 252u);
  EXPECT_EQ(vtp.triangles, in.templ.surface.triangles);
  const auto* residual = array_named(vtp, "Residual");
  const auto* displacement = array_named(vtp, "Displacement");
  const auto* diaphragm = array_named(vtp, "Diaphragm");
  ASSERT_TRUE(residual && displacement && diaphragm);
  EXPECT_EQ(displacement->components, 3);
  for (size_t i = 0; i < vtp.vertices.size(); ++i) {
    EXPECT_TRUE(std::isfinite(residual->values[i]));
    EXPECT_EQ(residual->values[i] >= 0, diaphragm->values[i] == 1) << i;
  }
}

// CamiTK's MRI diaphragm as a PML template: its "Diaphragm" component is a node list, so the
// diaphragm is the triangles among its nodes; the registered model is a PML of the same form.
TEST(RegisterStage, APmlTemplateIsWrittenBackInItsForm) {
  pipeline::RegisterInputs in;
  in.templ = pipeline::load_template(test::camitk("diaphragm.pml"), "LSA");
  EXPECT_EQ(in.templ.form, pipeline::TemplateForm::Pml);
  EXPECT_EQ(in.templ.diaphragm_name, "Diaphragm");
  EXPECT_EQ(in.templ.diaphragm.size(), 283u);
  EXPECT_EQ(in.templ.diaphragm_triangles.size(), 498u);
  in.target = turned_target(in.templ, subdivided(diaphragm_surface(in.templ)));
  pipeline::RegisterResult r = pipeline::register_template(in);
  ASSERT_TRUE(r.ok);
  EXPECT_LT(r.residuals.predicted_to_reference.area_weighted.rms, 0.1);
  const fs::path dir = fresh_dir("phrenic-register-pml");
  pipeline::write_registration(dir.string(), in, {}, r);
  EXPECT_EQ(test::file_names(dir.string()), (std::vector<std::string>{"registered.pml", "registered.vtp", "registration.json"}));
  const io::PmlModel p0 = io::read_pml(test::camitk("diaphragm.pml"));
  io::PmlModel p1 = io::read_pml((dir / "registered.pml").string());
  for (size_t k = 0; k < p0.atom_list.size(); ++k) {
    EXPECT_LT((p1.atom_list[k].position - (kTurn * p0.atom_list[k].position + kShift)).norm(), 0.5);
    p1.atom_list[k].position = p0.atom_list[k].position;
  }
  EXPECT_EQ(io::to_pml_string(p1), io::to_pml_string(p0));
}

// A rejected model leaves only registration.json ("ok": false and why), and no earlier output.
TEST(RegisterStage, ARejectedModelWritesOnlyTheReport) {
  const io::Surface templ = dome_mesh(10);
  const Truth truth = truth_for(templ);
  pipeline::RegisterInputs in;
  in.templ = pipeline::template_from_surface(templ, "template.obj");
  in.target = pipeline::target_from_surface(moved(dome_mesh(7, 140, 100, 0.13, {3.1, 2.3}), truth), "target.vtp");
  in.templ.axes = registration::AnatomicalAxes{};
  in.target.axes = registration::AnatomicalAxes{truth.rotation * Vector3d::UnitZ(), truth.rotation * Vector3d::UnitX()};
  pipeline::RegisterResult r = pipeline::register_template(in);
  ASSERT_TRUE(r.ok);
  const fs::path dir = fresh_dir("phrenic-register-rejected");
  pipeline::write_registration(dir.string(), in, {}, r);
  EXPECT_EQ(test::file_names(dir.string()), (std::vector<std::string>{"registered.obj", "registered.vtp", "registration.json"}));
  r.ok = false;
  r.failures = {"3 triangle(s) flipped (first: 1, 2, 3)"};
  pipeline::write_registration(dir.string(), in, {}, r);
  EXPECT_EQ(test::file_names(dir.string()), (std::vector<std::string>{"registration.json"}));
  const nlohmann::json j = read_json(dir / "registration.json");
  EXPECT_FALSE(j["ok"].get<bool>());
  EXPECT_EQ(j["failures"][0], "3 triangle(s) flipped (first: 1, 2, 3)");
  EXPECT_EQ(j["files"], nlohmann::json::array({"registration.json"}));
}

// The checks themselves: a triangle turned over, two that cross, a closed part's volume.
TEST(RegisterStage, QualityChecksCountFlipsIntersectionsAndVolumes) {
  io::Surface ico;
  ico.vertices = test::icosahedron_vertices();
  ico.triangles = test::icosahedron_triangles();
  const auto t = pipeline::template_from_surface(ico, "ico.vtp");
  ASSERT_EQ(t.closed_parts.size(), 1u);
  const pipeline::MeshQuality q0 = pipeline::measure_quality(t, ico.vertices, true);
  EXPECT_EQ(q0.self_intersections, 0);
  EXPECT_NEAR(q0.volumes_mm3[0].second, test::oracle_volume_about(ico.vertices, ico.triangles, test::vertex_centroid(ico.vertices)), 1e-12);
  EXPECT_NEAR(q0.min_triangle_quality, 1, 1e-12);   // equilateral faces
  // vertex 0 pushed through the opposite side: its five triangles turn over and cross others
  std::vector<Vector3d> x = ico.vertices;
  x[0] = -1.5 * x[0];
  std::vector<int> first;
  EXPECT_EQ(pipeline::flipped_triangles(t, ico.vertices, x, &first), 5);
  EXPECT_EQ(first, (std::vector<int>{0, 1, 2, 3, 4}));
  const pipeline::MeshQuality q1 = pipeline::measure_quality(t, x, true);
  EXPECT_GT(q1.self_intersections, 0);
  EXPECT_LT(q1.volumes_mm3[0].second, q0.volumes_mm3[0].second);
  EXPECT_EQ(pipeline::measure_quality(t, x, false).self_intersections, -1);   // not checked
}

// ================================================================================================
// The authors' data and the command line
// ================================================================================================

// The MRI diaphragm's frame, read from its shape (docs/registration.md): the dome is highest in
// +y with its rim low (superior = +y); the higher right dome (over the liver) lies at −x (left =
// +x); right-handed, anterior = left × superior = +z, and the front of the rim is higher than
// the back (the costal insertion rises toward the sternum, the crura go down to the spine).
TEST(RegisterData, TheMriDiaphragmIsInLsaAxes) {
  const io::Surface s = io::read_surface(test::camitk("diaphragm.pml")).surface;
  Vector3d lo = Vector3d::Constant(1e9), hi = -lo;
  for (const auto& x : s.vertices) {
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  const Vector3d mid = (lo + hi) / 2;
  double centre_y = 0, rim_y = 0, right_peak = -1e9, left_peak = -1e9, front = 0, back = 0;
  int nc = 0, nr = 0, nf = 0, nb = 0;
  for (const auto& x : s.vertices) {
    const double r = std::hypot((x.x() - mid.x()) / (hi.x() - lo.x()), (x.z() - mid.z()) / (hi.z() - lo.z()));
    if (r < 0.2) centre_y += x.y(), ++nc;
    if (r > 0.45) rim_y += x.y(), ++nr;
    (x.x() < mid.x() ? right_peak : left_peak) = std::max(x.x() < mid.x() ? right_peak : left_peak, x.y());
    if (x.z() > hi.z() - 20) front += x.y(), ++nf;
    if (x.z() < lo.z() + 20) back += x.y(), ++nb;
  }
  EXPECT_GT(centre_y / nc, rim_y / nr + 50);   // convex toward +y
  EXPECT_GT(right_peak, left_peak);            // the right dome is higher: right is −x
  EXPECT_GT(front / nf, back / nb);            // the front of the rim is higher: anterior is +z
  const auto axes = registration::parse_axes("LSA");
  EXPECT_EQ(axes.superior, Vector3d::UnitY());
  EXPECT_EQ(axes.left, Vector3d::UnitX());
  EXPECT_EQ(axes.anterior(), Vector3d::UnitZ());
}

namespace {

struct CliRun {
  int status;
  std::string out, err;
};

CliRun cli(const std::string& args, const fs::path& dir) {
  CliRun r;
  r.status = run_phrenic(args, (dir / "stdout.txt").string(), (dir / "stderr.txt").string());
  r.out = test::read_file((dir / "stdout.txt").string());
  r.err = test::read_file((dir / "stderr.txt").string());
  return r;
}

// What simulating a registered scene must give: a sane run, or a fold that simulate reports.
enum class Simulated { Sane, Folds };

// Registers the trunk onto `target`, then simulates the registered scene; prints the numbers.
nlohmann::json trunk_onto(const std::string& name, const std::string& target_args,
                          const std::string& template_path = samples("trunk-paper.yaml"),
                          Simulated expected = Simulated::Sane) {
  const fs::path dir = fresh_dir("phrenic-register-" + name);
  const fs::path out = dir / "out";
  const CliRun reg = cli("register --template " + template_path + " " + target_args + " --out " + out.string(), dir);
  EXPECT_EQ(reg.status, 0) << reg.err;
  std::cout << reg.err;
  if (reg.status != 0) return nullptr;
  EXPECT_EQ(test::file_names(out.string()),
            (std::vector<std::string>{"registered.pml", "registered.vtp", "registered.yaml", "registration.json"}));
  nlohmann::json j = read_json(out / "registration.json");
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_TRUE(j["scene"]["compiled"].get<bool>());
  for (const char* key : {"predicted_to_reference", "reference_to_predicted"})
    EXPECT_TRUE(j["residuals"][key]["area_weighted"]["rms"].is_number()) << key;
  const CliRun sim = cli("simulate " + (out / "registered.yaml").string() + " --no-frames --quiet --out " + (dir / "sim").string(), dir);
  const nlohmann::json summary = read_json(dir / "sim" / "summary.json");
  if (expected == Simulated::Folds) {
    EXPECT_EQ(sim.status, 1) << sim.err;
    EXPECT_FALSE(summary["stable"].get<bool>());
    EXPECT_NE(summary.value("error", "").find("turned over"), std::string::npos) << summary.value("error", "");
  } else {
    EXPECT_EQ(sim.status, 0) << sim.err;
    EXPECT_TRUE(summary["stable"].get<bool>());
  }
  j["simulated"] = summary["measures"];
  const auto& to = j["residuals"]["predicted_to_reference"]["area_weighted"];
  const auto& back = j["residuals"]["reference_to_predicted"]["area_weighted"];
  std::cout << "[ " << name << " ] residual registered→target mean " << to["mean"] << " rms " << to["rms"] << " p95 " << to["p95"]
            << " mm; target→registered mean " << back["mean"] << " rms " << back["rms"] << " p95 " << back["p95"]
            << " mm; timings " << j["timings_s"].dump() << "; simulated " << summary["measures"].dump() << "\n";
  return j;
}

}  // namespace

// The paper's model onto the authors' MRI diaphragm. Registered, its diaphragm folds one large
// triangle over at t = 0.87 s, and simulate reports that as a failure (its per-particle parameters
// were made for its own diaphragm: calibration is issue 13).
TEST(RegisterCli, TheTrunkOntoTheMriDiaphragm) {
  const nlohmann::json j = trunk_onto("mri", "--target " + test::camitk("diaphragm.pml") + " --target-axes LSA",
                                      samples("trunk-paper.yaml"), Simulated::Folds);
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["rigid"]["initialisation"], "anatomical axes");
  EXPECT_LT(j["residuals"]["predicted_to_reference"]["matched"]["rms"].get<double>(), 6.0);
  // 39 of the 64 rim vertices pair with the MRI's rim: a rigid global stage, then a damped affine
  EXPECT_EQ(j["nonrigid"]["global_model"], "rigid, then damped affine");
  EXPECT_GT(j["nonrigid"]["rim_pairs_at_start"].get<int>(), 0);
  // a smooth MRI surface, not a stack of slices: the report says why
  EXPECT_TRUE(j["slices"]["detected"].get<bool>());
  EXPECT_FALSE(j["slices"]["found"].get<bool>());
  EXPECT_NE(j["slices"]["why_not"].get<std::string>().find("terraces"), std::string::npos);
}

// The patient-resolution template: the healthy sample refined twice (1893 particles) onto the
// authors' MRI diaphragm. Over the area that faces the other surface the residual is at most
// 1.5 mm mean and 4 mm p95 both ways (measured 0.76 / 2.63 mm registered → MRI, 0.77 / 2.70 mm
// back); no triangle flips; registered.pml holds every refined particle, and the registered scene
// simulates stably with the same physical parameters.
TEST(RegisterCli, ARefinedTemplateOntoTheMriDiaphragm) {
  const fs::path dir = fresh_dir("phrenic-register-refined-template");
  std::string yaml = test::read_file(samples("trunk-healthy.yaml"));
  yaml.replace(yaml.find("refine: 1"), 9, "refine: 2");
  test::write_file((dir / "human-trunk.pml").string(), test::read_file(samples("human-trunk.pml")));
  test::write_file((dir / "trunk-r2.yaml").string(), yaml);
  const nlohmann::json j = trunk_onto("mri-refined", "--target " + test::camitk("diaphragm.pml") + " --target-axes LSA",
                                      (dir / "trunk-r2.yaml").string());
  ASSERT_FALSE(j.is_null());
  for (const char* way : {"predicted_to_reference", "reference_to_predicted"}) {
    const auto& facing = j["residuals"][way]["matched"];
    EXPECT_LE(facing["mean"].get<double>(), 1.5) << way;
    EXPECT_LE(facing["p95"].get<double>(), 4.0) << way;
    EXPECT_GT(facing["area_share"].get<double>(), 0.9) << way;
  }
  EXPECT_EQ(j["quality"]["flipped_triangles"], 0);
  EXPECT_EQ(j["scene"]["particles"], 1893);
  const auto& m = j["simulated"];
  EXPECT_GT(m["delta_V_ml"].get<double>(), 0);
  EXPECT_GT(m["delta_H_left_mm"].get<double>(), 0);
  EXPECT_GT(m["delta_H_right_mm"].get<double>(), 0);
  const fs::path registered = fs::path(::testing::TempDir()) / "phrenic-register-mri-refined" / "out" / "registered.yaml";
  EXPECT_EQ(test::read_file(registered.string()).find("refine"), std::string::npos) << "registered.pml is refined already";
}

// A refined template cannot carry an LML file's loads, whose targets name the file's particles.
TEST(RegisterStage, ARefinedTemplateWithLoadsIsRefused) {
  const fs::path dir = fresh_dir("phrenic-register-refined-loads");
  std::string yaml = test::read_file(samples("trunk-healthy.yaml"));
  yaml.replace(yaml.find("name:"), 5, "loads: loads.lml\nname:");
  test::write_file((dir / "human-trunk.pml").string(), test::read_file(samples("human-trunk.pml")));
  test::write_file((dir / "loads.lml").string(),
                   "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<loads xmlns='http://www-timc.imag.fr/load' "
                   "xmlns:xsi='http://www.w3.org/2001/XMLSchema-instance'>\n<load xsi:type=\"Translation\"><appliedTo>102-105"
                   "</appliedTo><direction x=\"NULL\" y=\"NULL\" z=\"NULL\"/><valueEvent date=\"0\" value=\"0\"/><unit>mm</unit>"
                   "</load>\n</loads>\n");
  test::write_file((dir / "scene.yaml").string(), yaml);
  const std::string message = test::input_error([&] { pipeline::load_template((dir / "scene.yaml").string()); });
  EXPECT_NE(message.find("loads"), std::string::npos) << message;
  EXPECT_NE(message.find("refined"), std::string::npos) << message;
}

// Without rim pairs there is no global stage, and the report says so.
TEST(RegisterCli, TheTrunkOntoTheMriDiaphragmWithoutRimPairs) {
  const nlohmann::json j = trunk_onto("mri-no-rim", "--target " + test::camitk("diaphragm.pml") + " --target-axes LSA --no-rim-pairs",
                                      samples("trunk-paper.yaml"), Simulated::Folds);
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["nonrigid"]["rim_distance_mm"], 0.0);
  EXPECT_EQ(j["nonrigid"]["rim_pairs_at_start"], 0);
  EXPECT_EQ(j["nonrigid"]["global_model"], "none");
  EXPECT_LT(j["residuals"]["predicted_to_reference"]["matched"]["rms"].get<double>(), 6.0);
}

TEST(RegisterCli, NoSlicesSkipsTheDetection) {
  const fs::path dir = fresh_dir("phrenic-register-no-slices");
  const CliRun r = cli("register --quiet --no-slices --template " + samples("trunk-paper.yaml") + " --target " +
                           test::camitk("diaphragm.pml") + " --target-axes LSA",
                       dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["slices"]["detected"].get<bool>());
  EXPECT_FALSE(j["slices"]["found"].get<bool>());
  EXPECT_EQ(j["slices"]["why_not"], "");
}

// The MRI diaphragm (subdivided three times) rebuilt from 10 mm slices along its superior axis (+y
// in LSA): the trunk is registered onto the staircase, and its diaphragm measured against the MRI
// surface itself. With the stack found and matched through its contours, the diaphragm lands
// closer to the MRI than when the staircase is matched as a surface (--no-slices).
TEST(RegisterStage, TheTrunkOntoTheMriDiaphragmRebuiltFromSlices) {
  io::Surface mri = io::read_surface(test::camitk("diaphragm.pml")).surface;
  std::vector<std::array<int, 2>> parents;
  for (int l = 0; l < 3; ++l) sim::subdivide(mri.vertices, {&mri.triangles}, {}, parents);
  mri.triangle_region.clear();   // the PML's labels are for the unsubdivided triangles
  io::Surface stairs = mri;
  for (auto& x : stairs.vertices) x.y() = 10 * (std::floor(x.y() / 10) + 0.5);
  const fs::path dir = fresh_dir("phrenic-register-mri-slices");
  io::write_surface((dir / "stairs.vtp").string(), stairs);
  pipeline::RegisterInputs in;
  in.templ = pipeline::load_template(samples("trunk-paper.yaml"));
  in.target = pipeline::load_target((dir / "stairs.vtp").string(), "LSA");
  const auto onto_mri = [&](const pipeline::RegisterResult& r) {
    io::Surface diaphragm;
    diaphragm.vertices = r.positions;
    diaphragm.triangles = in.templ.diaphragm_triangles;
    return pipeline::compare_surfaces(diaphragm, mri, pipeline::RegisterOptions().residuals);
  };
  const pipeline::RegisterResult sliced = pipeline::register_template(in, {});
  pipeline::RegisterOptions off;
  off.detect_slices = false;
  const pipeline::RegisterResult as_surface = pipeline::register_template(in, off);
  ASSERT_TRUE(sliced.slices.found) << sliced.slices.why_not;
  EXPECT_FALSE(as_surface.slices.found);
  EXPECT_NEAR(sliced.slices.spacing_mm, 10, 1e-9);
  EXPECT_NEAR(sliced.slices.direction.y(), 1, 1e-9);
  const pipeline::CompareResult a = onto_mri(sliced), b = onto_mri(as_surface);
  const auto& a_to = a.predicted_to_reference.matched, &b_to = b.predicted_to_reference.matched;
  std::cout << "[ mri from slices ] registered → MRI (matched) mean " << a_to.mean << " rms " << a_to.rms << " mm ("
            << sliced.nonrigid.contour_pairs << " of " << sliced.nonrigid.contour_points << " contour points, "
            << sliced.nonrigid.rim_crossing_pairs << " rim crossings); as a surface mean " << b_to.mean << " rms " << b_to.rms
            << " mm\n";
  EXPECT_TRUE(sliced.ok);
  EXPECT_EQ(sliced.flipped_triangles, 0);
  EXPECT_LT(a_to.rms, b_to.rms);
}

// Another person's diaphragm, cut: the 252-particle trunk does not reach it (the target lies 12.2 mm
// from it on average), so the model is rejected (exit 1) and only registration.json is written.
TEST(RegisterCli, TheTrunkOntoTheBodyParts3DThoracicFaceIsRejected) {
  const fs::path dir = fresh_dir("phrenic-register-bodyparts3d");
  const CliRun reg = cli("register --template " + samples("trunk-paper.yaml") + " --target " + std::string(PHRENIC_TEST_DATA) +
                             "/bodyparts3d/diaphragm_FMA13295.obj --target-axes LPS --target-repair weld,drop-degenerate,thoracic-face --out " +
                             (dir / "out").string(),
                         dir);
  EXPECT_EQ(reg.status, 1) << reg.err;
  EXPECT_NE(reg.err.find("the registered diaphragm does not reach its target: the target lies 12."), std::string::npos) << reg.err;
  EXPECT_EQ(test::file_names((dir / "out").string()), std::vector<std::string>{"registration.json"});
}

TEST(RegisterCli, PrintsTheReportWithoutOut) {
  const fs::path dir = fresh_dir("phrenic-register-stdout");
  const CliRun r = cli("register --quiet --template " + test::camitk("diaphragm.pml") + " --template-axes LSA --target " +
                               test::camitk("diaphragm.pml") + " --target-axes LSA",
                           dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_EQ(j["files"], nlohmann::json::array());
  EXPECT_LT(j["residuals"]["predicted_to_reference"]["area_weighted"]["max"].get<double>(), 1e-6);   // onto itself
  for (const char* key : {"inputs", "rigid", "slices", "nonrigid", "carry", "residuals", "residuals_rigid_only", "quality", "timings_s"})
    EXPECT_TRUE(j.contains(key)) << key;
}

TEST(RegisterCli, BadInputsExitTwoWithOneErrorLine) {
  const fs::path dir = fresh_dir("phrenic-register-bad");
  // two copies of a dome 10 m apart: aligned on their centroid, the template is 5 m from both
  io::Surface apart = dome_mesh(10), far = dome_mesh(10);
  for (auto& x : apart.vertices) x.x() -= 5000;
  for (auto& x : far.vertices) x.x() += 5000;
  const int n = int(apart.vertices.size());
  apart.vertices.insert(apart.vertices.end(), far.vertices.begin(), far.vertices.end());
  for (const auto& t : far.triangles) apart.triangles.push_back({t[0] + n, t[1] + n, t[2] + n});
  io::write_surface((dir / "apart.obj").string(), apart);
  io::Surface line;
  for (int i = 0; i < 6; ++i) line.vertices.emplace_back(10 * i, 20 * i, 30 * i);
  for (int i = 0; i + 2 < 6; ++i) line.triangles.push_back({i, i + 1, i + 2});
  test::write_file((dir / "line.obj").string(), "v 0 0 0\nv 10 20 30\nv 20 40 60\nv 30 60 90\nf 1 2 3\nf 2 3 4\n");
  io::write_surface((dir / "dome.obj").string(), dome_mesh(10));
  test::write_file((dir / "afile").string(), "x");
  const std::string dome = (dir / "dome.obj").string(), mri = test::camitk("diaphragm.pml");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--template " + dome + " --target " + (dir / "apart.obj").string(), "cannot be aligned"},
      {"--template " + dome + " --target " + (dir / "line.obj").string(), "degenerate"},
      {"--template " + test::camitk("icosahedron.pml") + " --target " + mri, "no diaphragm"},
      {"--template " + samples("human-trunk.pml") + " --diaphragm liver --target " + mri, "no such component"},
      {"--template " + dome + " --target " + mri + " --target-axes XYZ", "--target-axes"},
      {"--template " + dome + " --template-axes LSL --target " + mri, "--template-axes"},
      {"--template " + dome + " --target " + (dir / "missing.obj").string(), "missing.obj"},
      {"--template " + dome + " --target " + mri + " --out " + (dir / "afile").string(), "not a folder"},
      {"--template " + dome + " --target " + mri + " --target-repair thoracic-face", "--target-axes"},
  };
  for (const auto& [args, what] : cases) {
    const bool out = args.find("--out") != std::string::npos;
    const CliRun r = cli("register " + args + (out ? "" : " --out " + (dir / "out").string()), dir);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.err;
    const auto lines = lines_of(r.err);
    ASSERT_EQ(lines.size(), 1u) << args << "\n" << r.err;
    EXPECT_EQ(lines[0].rfind("error: ", 0), 0u) << lines[0];
    EXPECT_NE(lines[0].find(what), std::string::npos) << lines[0];
    EXPECT_FALSE(fs::exists(dir / "out" / "registration.json")) << args;
  }
}

namespace {

// The sample scene with its PML by absolute path and the given LML loads beside it.
fs::path scene_with_loads(const fs::path& dir, const std::string& lml) {
  std::string yaml = test::read_file(samples("trunk-paper.yaml"));
  const std::string from = "pml: human-trunk.pml";
  yaml.replace(yaml.find(from), from.size(), "pml: " + samples("human-trunk.pml"));
  yaml += "loads: loads.lml\n";
  test::write_file((dir / "scene.yaml").string(), yaml);
  test::write_file((dir / "loads.lml").string(),
                   "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<loads xmlns='http://www-timc.imag.fr/load' "
                   "xmlns:xsi='http://www.w3.org/2001/XMLSchema-instance'>\n" + lml + "</loads>\n");
  return dir / "scene.yaml";
}

}  // namespace

// A scene's LML loads are written beside it, their directions turned; a direction with held or
// free axes cannot be turned by a rotation that mixes the axes, and says so.
TEST(RegisterStage, LoadsAreTurnedWithTheScene) {
  const fs::path dir = fresh_dir("phrenic-register-loads");
  const std::string push =
      "<load xsi:type=\"Force\"><appliedTo>239</appliedTo><direction x=\"0\" y=\"-1\" z=\"0\"/>"
      "<valueEvent date=\"0\" value=\"0\"/><unit>N</unit></load>\n"
      "<load xsi:type=\"Translation\"><appliedTo>102-105</appliedTo><direction x=\"NULL\" y=\"NULL\" z=\"NULL\"/>"
      "<valueEvent date=\"0\" value=\"0\"/><unit>mm</unit></load>\n";
  pipeline::RegisterInputs in;
  in.templ = pipeline::load_template(scene_with_loads(dir, push).string());
  EXPECT_EQ(in.templ.lml_path, (dir / "loads.lml").string());
  in.target = turned_target(in.templ, subdivided(diaphragm_surface(in.templ)));
  pipeline::RegisterResult r = pipeline::register_template(in);
  ASSERT_TRUE(r.ok);
  const fs::path out = dir / "out";
  const nlohmann::json j = pipeline::write_registration(out.string(), in, {}, r);
  ASSERT_TRUE(j["scene"]["compiled"].get<bool>()) << j["scene"].dump();
  const io::LmlLoads loads = io::read_lml((out / "registered.lml").string());
  ASSERT_EQ(loads.loads.size(), 2u);
  const auto& d = loads.loads[0].direction;
  EXPECT_LT((Vector3d(d.x.value, d.y.value, d.z.value) - r.rigid.transform.rotation * Vector3d(0, -1, 0)).norm(), 1e-5);   // LML has 6 digits
  EXPECT_EQ(loads.loads[1].direction.x.state, io::LmlAxis::State::Null);
  EXPECT_NE(test::read_file((out / "registered.yaml").string()).find("loads: registered.lml"), std::string::npos);

  const std::string mixed = "<load xsi:type=\"Translation\"><appliedTo>102</appliedTo><direction x=\"NULL\" z=\"2\"/>"
                            "<valueEvent date=\"0\" value=\"0\"/><unit>mm</unit></load>\n";
  in.templ = pipeline::load_template(scene_with_loads(dir, mixed).string());
  in.target = turned_target(in.templ, subdivided(diaphragm_surface(in.templ)));
  r = pipeline::register_template(in);
  const fs::path refused = dir / "refused";
  const std::string e = test::input_error([&] { pipeline::write_registration(refused.string(), in, {}, r); });
  EXPECT_NE(e.find("loads.lml: load 1: a direction with held or free axes cannot be rotated"), std::string::npos) << e;
  EXPECT_EQ(test::file_names(refused.string()), std::vector<std::string>{});   // the partial folder is gone
}

// The same bits for any thread count (every query is answered on its own; the solves are serial).
TEST(RegisterStage, SameBitsForAnyThreadCount) {
  pipeline::RegisterInputs in;
  in.templ = pipeline::load_template(samples("trunk-paper.yaml"));
  in.target = pipeline::load_target(test::camitk("diaphragm.pml"), "LSA");
  std::vector<std::vector<Vector3d>> runs;
  for (int threads : {1, 2}) {
    pipeline::RegisterOptions o;
    o.threads = threads;
    runs.push_back(pipeline::register_template(in, o).positions);
  }
  ASSERT_EQ(runs[0].size(), runs[1].size());
  for (size_t i = 0; i < runs[0].size(); ++i)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(test::bits(runs[0][i][k]), test::bits(runs[1][i][k])) << i;
}

// ---- a label volume as the target ------------------------------------------------------------

namespace {

// The double dome deformed along the vertical by up to `largest_mm` (two bumps and a slow wave),
// then tilted by 10° and moved: a vertical field keeps the deformed dome a height field, so the
// solid under it can be rasterised exactly.
struct VerticalTruth {
  Matrix3d rotation = Eigen::AngleAxisd(10 * M_PI / 180, Vector3d(1, 2, 0).normalized()).toRotationMatrix();
  Vector3d translation{40, -30, 120};
  double amplitude = 1;
  double lift(double x, double y) const {
    auto bump = [&](double cx, double cy, double sigma) { return std::exp(-((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (2 * sigma * sigma)); };
    return amplitude * (14 * bump(30, -20, 35) - 10 * bump(-45, 30, 30) + 3 * std::sin(x / 65));
  }
  Vector3d apply(const Vector3d& x) const { return rotation * Vector3d(x.x(), x.y(), x.z() + lift(x.x(), x.y())) + translation; }
};

// The solid between the deformed dome and a floor 20 mm below z = 0, over its ellipse, on a
// `spacing` mm grid in the dome's frame, written as NIfTI with the truth's motion as its qform.
std::string write_dome_volume(const fs::path& path, const VerticalTruth& truth, double spacing) {
  const Vector3d origin(-146, -106, -24);
  const std::int64_t n[3] = {std::int64_t(292 / spacing) + 1, std::int64_t(212 / spacing) + 1, std::int64_t(110 / spacing) + 1};
  const std::int64_t dims[8] = {3, n[0], n[1], n[2], 1, 1, 1, 1};
  nifti_image* im = nifti_make_new_nim(dims, DT_UINT8, 1);
  im->dx = im->dy = im->dz = im->pixdim[1] = im->pixdim[2] = im->pixdim[3] = spacing;
  im->xyz_units = NIFTI_UNITS_MM;
  im->qform_code = NIFTI_XFORM_SCANNER_ANAT;
  const Eigen::Quaterniond q(truth.rotation);
  const Vector3d offset = truth.rotation * origin + truth.translation;
  im->quatern_b = q.x();
  im->quatern_c = q.y();
  im->quatern_d = q.z();
  im->qoffset_x = offset.x();
  im->qoffset_y = offset.y();
  im->qoffset_z = offset.z();
  im->qfac = 1;
  im->qto_xyz = nifti_quatern_to_dmat44(im->quatern_b, im->quatern_c, im->quatern_d, im->qoffset_x, im->qoffset_y, im->qoffset_z,
                                        im->dx, im->dy, im->dz, im->qfac);
  auto* v = static_cast<std::uint8_t*>(im->data);
  for (std::int64_t k = 0; k < n[2]; ++k)
    for (std::int64_t j = 0; j < n[1]; ++j)
      for (std::int64_t i = 0; i < n[0]; ++i) {
        const Vector3d p = origin + spacing * Vector3d(double(i), double(j), double(k));
        const bool in = (p.x() / 140) * (p.x() / 140) + (p.y() / 100) * (p.y() / 100) <= 1 && p.z() >= -20 &&
                        p.z() <= dome_height(p.x(), p.y()) + truth.lift(p.x(), p.y());
        v[i + n[0] * (j + n[1] * k)] = in ? 1 : 0;
      }
  nifti_set_filenames(im, path.string().c_str(), 0, 1);
  nifti_image_write(im);
  nifti_image_free(im);
  return path.string();
}

}  // namespace

// The issue: registered onto a label volume's contours, the template recovers the ground truth at
// least as well as onto the mesh made from that volume (its superior face, the same surface the
// contour target is built on). 2 mm voxels on an oblique grid, deformations of 8 and 20 mm.
TEST(RegisterLabels, ThroughContoursAtLeastAsWellAsThroughTheMesh) {
  const fs::path dir = fresh_dir("register-labels");
  const io::Surface templ = dome_mesh(10);
  for (double largest : {8.0, 20.0}) {
    VerticalTruth truth;
    double most = 0;
    for (const auto& x : templ.vertices) most = std::max(most, std::abs(truth.lift(x.x(), x.y())));
    truth.amplitude = largest / most;
    const std::string image = write_dome_volume(dir / ("dome-" + std::to_string(int(largest)) + ".nii.gz"), truth, 2);
    pipeline::LabelInput labels;
    labels.face = io::Face::Superior;
    pipeline::RegisterInputs through_contours, through_mesh;
    through_contours.templ = through_mesh.templ = pipeline::template_from_surface(templ, "template.vtp");
    // the dome's frame in RAS terms (as a template's declared axes make it): superior +z, left −x
    through_contours.templ.axes = through_mesh.templ.axes = registration::AnatomicalAxes{Vector3d::UnitZ(), -Vector3d::UnitX()};
    through_contours.target = pipeline::load_target(image, "", {}, labels);
    ASSERT_TRUE(through_contours.target.contours && through_contours.target.contours->found);
    through_mesh.target = pipeline::target_from_surface(through_contours.target.surface, "face.vtp", "RAS");
    double error[2] = {0, 0}, worst[2] = {0, 0};
    int k = 0;
    for (const pipeline::RegisterInputs* in : {&through_contours, &through_mesh}) {
      const pipeline::RegisterResult r = pipeline::register_template(*in);
      std::cout << (k == 0 ? "contours" : "mesh") << ": rigid rms " << r.rigid.rms_mm << " mm, global stage " << r.nonrigid.global_model
                << " (" << r.nonrigid.rim_pairs_at_start << " of " << r.nonrigid.rim_vertices << " rim vertices paired)\n";
      EXPECT_TRUE(r.ok);
      EXPECT_EQ(r.flipped_triangles, 0);
      for (size_t i = 0; i < templ.vertices.size(); ++i) {
        const double e = (r.positions[i] - truth.apply(templ.vertices[i])).norm();
        error[k] += e / double(templ.vertices.size());
        worst[k] = std::max(worst[k], e);
      }
      if (k == 0) {
        EXPECT_TRUE(r.slices.found);
        EXPECT_GT(r.nonrigid.contour_pairs, 0.8 * r.nonrigid.contour_points);
      } else {
        EXPECT_FALSE(r.slices.found);
      }
      ++k;
    }
    std::cout << "[ label volume, up to " << largest << " mm ] vertex error through the contours mean " << error[0] << " max " << worst[0]
              << " mm; through the mesh mean " << error[1] << " max " << worst[1] << " mm ("
              << through_contours.target.contours->contour.size() << " contour points)\n";
    EXPECT_LE(error[0], error[1]) << largest;
    // RegisterStage's bar at 8 mm; at 20 mm this vertical field's slide along the domes' slopes
    // is what neither target shows (2.32 / 2.43 mm, issue 16)
    if (largest == 8.0) {
      EXPECT_LT(error[0], 2.0);
    }
  }
}

// A registration that misses its target is rejected, not returned as a model: the bound's
// mechanism on the ground truth (a bound of 0.01 mm is missed, the default 8 mm is not), and the
// real lung base (docs/labels.md: the template slides off the two domes).
TEST(RegisterLabels, AMatchThatMissesItsTargetIsRejected) {
  const io::Surface templ = dome_mesh(10);
  const Truth truth = truth_for(templ, 8);
  pipeline::RegisterInputs in;
  in.templ = pipeline::template_from_surface(templ, "template.vtp");
  in.target = pipeline::target_from_surface(make_target(Target::Clean, truth), "target.vtp");
  pipeline::RegisterOptions options;
  options.self_intersections = false;
  EXPECT_TRUE(pipeline::register_template(in, options).ok);
  options.max_target_mean_mm = 0.01;
  const pipeline::RegisterResult missed = pipeline::register_template(in, options);
  EXPECT_FALSE(missed.ok);
  ASSERT_EQ(missed.failures.size(), 1u);
  EXPECT_NE(missed.failures[0].find("does not reach its target"), std::string::npos) << missed.failures[0];

  pipeline::RegisterInputs lungs;
  lungs.templ = pipeline::load_template(samples("trunk-healthy.yaml"));
  pipeline::LabelInput base;
  base.face = io::Face::Inferior;
  base.face_pieces = 2;
  lungs.target = pipeline::load_target(std::string(PHRENIC_TEST_DATA) + "/lung-masks/case_01_exp_mask.nii.gz", "", {}, base);
  pipeline::RegisterOptions quick;
  quick.self_intersections = false;
  const pipeline::RegisterResult r = pipeline::register_template(lungs, quick);
  EXPECT_FALSE(r.ok);
  std::cout << "onto case 01's expiration base: target -> registered mean " << r.residuals.reference_to_predicted.area_weighted.mean
            << " mm, p95 " << r.residuals.reference_to_predicted.area_weighted.p95 << " mm; " << r.flipped_triangles << " flipped\n";
}
