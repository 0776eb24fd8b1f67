// Benchmark of the registration stage (a program, not a test): a synthetic template — a
// diaphragm-like double dome of N vertices plus a "body" below it (a wall of N/2 vertices that
// the displacement is carried to) — registered onto the dome deformed by up to 20 mm, turned and
// shifted, meshed on its own grid of M triangles (both frames declared, as files do). Times per
// stage from RegisterResult::timings (rigid includes building the target's distance query;
// residuals are both directions of the compare statistics; quality counts self-intersections
// before and after), then how the total grows with both sizes, as ratios to the smallest run
// measured in the same program.
//
// usage: bench_register [--quick] [--threads N]
//   --quick   the 10k × 100k case and the growth table without its 40k-vertex row
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <cstring>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bench_main.hpp"
#include "pipeline/register.hpp"

using namespace phrenic;
using Eigen::Vector3d;

namespace {

double dome_height(double x, double y) {
  return 55 * std::exp(-((x + 55) * (x + 55) / 4900 + y * y / 3600)) +
         45 * std::exp(-((x - 55) * (x - 55) / 4900 + y * y / 3600)) + 0.002 * x * y;
}

// The domes over the ellipse (x/a)² + (y/b)² ≤ 1 on a grid of about `vertices` vertices (turned
// by `turn`, so that two meshes share no vertex), appended to `s` as region `region`.
void add_dome(io::Surface& s, int vertices, double a, double b, double turn, int region) {
  const double spacing = std::sqrt(M_PI * a * b / vertices);
  const int n = int(std::ceil(1.2 * std::max(a, b) / spacing));
  const int first = int(s.vertices.size());
  std::vector<int> id((2 * n + 1) * (2 * n + 1), -1);
  const double c = std::cos(turn), sn = std::sin(turn);
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j) {
      const double u = i * spacing + 0.31 * spacing, v = j * spacing + 0.17 * spacing;
      const double x = c * u - sn * v, y = sn * u + c * v;
      if ((x / a) * (x / a) + (y / b) * (y / b) > 1) continue;
      id[(i + n) * (2 * n + 1) + j + n] = int(s.vertices.size());
      s.vertices.emplace_back(x, y, dome_height(x, y));
    }
  auto at = [&](int i, int j) { return id[i * (2 * n + 1) + j]; };
  for (int i = 0; i < 2 * n; ++i)
    for (int j = 0; j < 2 * n; ++j) {
      const int p = at(i, j), q = at(i + 1, j), r = at(i + 1, j + 1), t = at(i, j + 1);
      if (p >= 0 && q >= 0 && r >= 0) s.triangles.push_back({p, q, r});
      if (p >= 0 && r >= 0 && t >= 0) s.triangles.push_back({p, r, t});
    }
  s.triangle_region.resize(s.triangles.size(), region);
  (void)first;
}

// An elliptic wall below the dome's rim (the body the displacement is carried to).
void add_body(io::Surface& s, int vertices, double a, double b, int region) {
  const double perimeter = M_PI * (3 * (a + b) - std::sqrt((3 * a + b) * (a + 3 * b)));
  const double height = 200, spacing = std::sqrt(perimeter * height / vertices);
  const int around = int(perimeter / spacing), rows = int(height / spacing) + 1;
  const int first = int(s.vertices.size());
  for (int r = 0; r < rows; ++r)
    for (int k = 0; k < around; ++k) {
      const double phi = 2 * M_PI * k / around;
      s.vertices.emplace_back(1.02 * a * std::cos(phi), 1.02 * b * std::sin(phi), -10 - r * spacing);
    }
  for (int r = 0; r + 1 < rows; ++r)
    for (int k = 0; k < around; ++k) {
      const int p = first + r * around + k, q = first + r * around + (k + 1) % around;
      s.triangles.push_back({p, q + around, q});
      s.triangles.push_back({p, p + around, q + around});
    }
  s.triangle_region.resize(s.triangles.size(), region);
}

const Eigen::Matrix3d kRotation = Eigen::AngleAxisd(25 * M_PI / 180, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
const Vector3d kTranslation(40, -30, 120);

// The deformation: two bumps along z and a slow field, at most about 20 mm.
Vector3d deformed(const Vector3d& x) {
  auto bump = [&](double cx, double cy, double sigma) {
    return std::exp(-((x.x() - cx) * (x.x() - cx) + (x.y() - cy) * (x.y() - cy)) / (2 * sigma * sigma));
  };
  return x + Vector3d(3 * std::sin(x.y() / 130 + 0.3), 2 * std::cos(x.x() / 130),
                      14 * bump(30, -20, 35) - 10 * bump(-45, 30, 30) + 3 * std::sin(x.x() / 65));
}

struct Run {
  int template_vertices = 0, target_triangles = 0;
  pipeline::RegisterTimings timings;
  double rms = 0;
  bool ok = false;                 // registered, and a slice stack found exactly when one is made and looked for
  int contour_points = 0;
};

// A 10k × m registration; `stairs`: the target rebuilt from 10 mm slices (its vertices snapped to
// the slices' centres before the turn), matched through its contours unless `as_surface`.
Run run(int n, int m, int threads, bool stairs = false, bool as_surface = false) {
  io::Surface templ;
  add_dome(templ, n, 140, 100, 0, 0);
  add_body(templ, n / 2, 140, 100, 1);
  templ.region_names = {"diaphragm", "body"};
  io::Surface target;
  add_dome(target, m / 2, 151, 108, 0.3, 0);   // a grid of v vertices has about 2v triangles
  for (auto& x : target.vertices) {
    Vector3d y = deformed(x);
    if (stairs) y.z() = 10 * (std::floor(y.z() / 10) + 0.5);
    x = kRotation * y + kTranslation;
  }
  pipeline::RegisterInputs in;
  in.templ = pipeline::template_from_surface(templ, "template.vtp", "", "diaphragm");
  in.templ.axes = registration::AnatomicalAxes{};
  in.target = pipeline::target_from_surface(target, "target.vtp");
  in.target.axes = registration::AnatomicalAxes{kRotation * Vector3d::UnitZ(), kRotation * Vector3d::UnitX()};
  pipeline::RegisterOptions options;
  options.threads = threads;
  options.detect_slices = !as_surface;
  const pipeline::RegisterResult r = pipeline::register_template(in, options);
  Run out;
  out.template_vertices = int(in.templ.diaphragm.size());
  out.target_triangles = int(target.triangles.size());
  out.timings = r.timings;
  out.rms = r.residuals.predicted_to_reference.area_weighted.rms;
  out.ok = r.ok && r.slices.found == (stairs && !as_surface);
  out.contour_points = r.nonrigid.contour_points;
  return out;
}

// One table row; `more`: further cells, each ending in "|".
void print_row(const Run& r, const Run* base, const std::string& more = "") {
  const auto& t = r.timings;
  std::printf("| %6d | %7d | %6.3f | %6.3f | %6.3f | %6.3f | %6.3f | %6.3f | %6.3f |", r.template_vertices, r.target_triangles,
              t.target_query_s, t.rigid_s, t.nonrigid_s, t.carry_s, t.residuals_s, t.quality_s, t.total_s);
  if (base) std::printf(" %5.1f |", t.total_s / base->timings.total_s);
  std::printf(" %5.2f | %s |%s\n", r.rms, r.ok ? "ok" : "rejected", more.c_str());
}

}  // namespace

int run_program(int argc, char** argv) {
  bool quick = false;
  int threads = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) quick = true;
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::printf("usage: bench_register [--quick] [--threads N]\n"
                  "The registration stage's time per stage, and how it grows with both sizes.\n"
                  "Exit status: 0; 2 for a bad argument.\n");
      return 0;
    } else {
      std::fprintf(stderr, "error: unknown argument %s; usage: bench_register [--quick] [--threads N]\n", argv[i]);
      return 2;
    }
  }
  std::printf("Registration stage, seconds per stage (template: a double dome + a carried body of half its\n"
              "vertices; target: the dome deformed, turned and shifted; residual rms registered → target, mm)\n\n");
  std::printf("| template vertices | target triangles | target query | rigid | non-rigid | carry | residuals | quality | total | rms | |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  print_row(run(10000, 100000, threads), nullptr);

  std::printf("\nGrowth: total time relative to the 2.5k × 25k run\n\n");
  std::printf("| template vertices | target triangles | target query | rigid | non-rigid | carry | residuals | quality | total | ×base | rms | |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  const std::vector<int> templates = quick ? std::vector<int>{2500, 10000} : std::vector<int>{2500, 10000, 40000};
  Run base;
  bool first = true;
  for (int n : templates)
    for (int m : {25000, 100000, 400000}) {
      const Run r = run(n, m, threads);
      if (first) base = r, first = false;
      print_row(r, &base);
      std::fflush(stdout);
    }

  std::printf("\nA target rebuilt from 10 mm slices (a staircase): matched through its contours, and as a\n"
              "surface (--no-slices) in the same process; residual rms to the staircase itself\n\n");
  std::printf("| template vertices | target triangles | target query | rigid | non-rigid | carry | residuals | quality | total | rms | | contour points | non-rigid × as a surface |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (int m : quick ? std::vector<int>{100000} : std::vector<int>{25000, 100000, 400000}) {
    Run contours = run(10000, m, threads, true);
    const Run surface = run(10000, m, threads, true, true);
    contours.ok = contours.ok && surface.ok;
    char more[64];
    std::snprintf(more, sizeof more, " %6d | %5.2f |", contours.contour_points, contours.timings.nonrigid_s / surface.timings.nonrigid_s);
    print_row(contours, nullptr, more);
    std::fflush(stdout);
  }
  return 0;
}

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run_program, argc, argv); }
