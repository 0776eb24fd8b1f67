// The registration's ground-truth suite over real shapes (issue 16).
//
// Each shape is registered onto a copy of itself that a known smooth field deformed and a known
// pose moved, made into a target four ways; every template vertex's true place is known.
//  - shapes: the authors' MRI diaphragm, the BodyParts3D diaphragm's thoracic face, the refined
//    trunk's diaphragm, a lung base (case 01's expiration mask, inferior face, two pieces);
//  - field: three Gaussian bumps (σ 30–80 mm, random directions) scaled so that the largest
//    displacement on the shape is the cell's amplitude (10 or 20 mm); pose: a rotation of up to
//    ±20° about a random axis through the centroid, a translation of up to ±60 mm per axis;
//  - targets: remeshed (tests/twin_surfaces.hpp), the same with 1 mm noise, 30 % of the area
//    missing (one side, across a random direction), rebuilt from 10 mm slices along the target's
//    superior axis.
// Seeds: 1–999 are the tuning set (--tune), 1001 on the reporting set (the default). Say which.
// Prints one line per cell (shape × target × amplitude): the cases' mean vertex errors (median,
// 95th percentile, worst), the worst vertex, the matched residual's p95, the median case's error
// along the normal and along the surface, folds (flipped triangles), rejected models and the
// time; then the issue's targets, met or not.
//
//   bench_register_truth [--seeds N] [--tune] [--quick] [--issue-cells] [--explain-folds] [--threads N]
//                        [--global-steps N] [--stiffness A,B,...]
//   --issue-cells: only the remeshed and noisy targets (the issue's targets' cells)
//   --global-steps, --stiffness: the register stage's options, for experiments on the tuning seeds
//   --explain-folds: for each case that folds, its first flipped triangles (quality, area, on the
//   rim or not, how far the elastic stage moved them) on stderr
//   --landmarks N [--landmark-noise MM] [--landmark-weight W]: N landmarks a case, the template
//   vertices farthest apart (farthest-point sampling from the one nearest the centroid, among the
//   vertices the target covers) paired with their true places moved by Gaussian noise of MM per
//   axis (default 2 mm, a hand-placed point's), as `register --landmarks` takes them
//   --quick: one seed, 10 mm, remeshed and noisy targets only (the test's reduced form); exit 1
//   when a case breaks the guard (mean vertex error over 10 mm: a guard at today's figures, not
//   the issue's target)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bench_main.hpp"
#include "io/errors.hpp"
#include "mesh/topology.hpp"
#include "pipeline/register.hpp"
#include "../tests/twin_surfaces.hpp"

using namespace phrenic;
using Eigen::Vector3d;

namespace {

struct Shape {
  std::string name;
  io::Surface surface;
  registration::AnatomicalAxes axes;
};

io::Surface compact(const std::vector<Vector3d>& x, const std::vector<std::array<int, 3>>& tris) {
  io::Surface s;
  std::vector<int> slot(x.size(), -1);
  for (const auto& t : tris) {
    std::array<int, 3> u{};
    for (int c = 0; c < 3; ++c) {
      int& k = slot[size_t(t[size_t(c)])];
      if (k < 0) {
        k = int(s.vertices.size());
        s.vertices.push_back(x[size_t(t[size_t(c)])]);
      }
      u[size_t(c)] = k;
    }
    s.triangles.push_back(u);
  }
  return s;
}

std::vector<Shape> load_shapes() {
  const std::string data = PHRENIC_TEST_DATA, samples = PHRENIC_SAMPLES;
  std::vector<Shape> shapes;
  {
    const pipeline::RegisterTarget t = pipeline::load_target(data + "/camitk/diaphragm.pml", "LSA");
    shapes.push_back({"MRI diaphragm", t.surface, *t.axes});
  }
  {
    const pipeline::RegisterTarget t =
        pipeline::load_target(data + "/bodyparts3d/diaphragm_FMA13295.obj", "LPS", {"weld", "drop-degenerate", "thoracic-face"});
    shapes.push_back({"BodyParts3D thoracic face", t.surface, *t.axes});
  }
  {
    const pipeline::RegisterTemplate t = pipeline::load_template(samples + "/trunk-healthy.yaml", "", "", 1);
    shapes.push_back({"refined trunk's diaphragm", compact(t.surface.vertices, t.diaphragm_triangles), *t.axes});
  }
  {
    pipeline::LabelInput base;
    base.face = io::Face::Inferior;
    base.face_pieces = 2;
    const pipeline::RegisterTarget t = pipeline::load_target(data + "/lung-masks/case_01_exp_mask.nii.gz", "", {}, base);
    shapes.push_back({"lung base", t.surface, *t.axes});
  }
  return shapes;
}

struct Truth {
  std::vector<Vector3d> centre, direction;
  std::vector<double> sigma;
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Vector3d pivot = Vector3d::Zero(), translation = Vector3d::Zero();

  Vector3d field(const Vector3d& x) const {
    Vector3d u = Vector3d::Zero();
    for (size_t k = 0; k < centre.size(); ++k) u += direction[k] * std::exp(-(x - centre[k]).squaredNorm() / (2 * sigma[k] * sigma[k]));
    return scale * u;
  }
  Vector3d apply(const Vector3d& x) const { return rotation * (x + field(x) - pivot) + pivot + translation; }
};

Truth random_truth(const io::Surface& s, double amplitude, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> normal(0, 1);
  const auto random_direction = [&] {
    Vector3d v(normal(rng), normal(rng), normal(rng));
    return v.normalized();
  };
  Truth t;
  for (int k = 0; k < 3; ++k) {
    t.centre.push_back(s.vertices[size_t(unit(rng) * double(s.vertices.size())) % s.vertices.size()]);
    t.sigma.push_back(30 + 50 * unit(rng));
    t.direction.push_back(random_direction());
  }
  double largest = 0;
  for (const auto& x : s.vertices) largest = std::max(largest, t.field(x).norm());
  t.scale = amplitude / largest;
  for (const auto& x : s.vertices) t.pivot += x / double(s.vertices.size());
  t.rotation = Eigen::AngleAxisd((2 * unit(rng) - 1) * 20 * M_PI / 180, random_direction()).toRotationMatrix();
  t.translation = Vector3d(2 * unit(rng) - 1, 2 * unit(rng) - 1, 2 * unit(rng) - 1) * 60;
  return t;
}

enum class Kind { Remeshed, Noisy, Missing, Slices };
const char* kind_name(Kind k) {
  return k == Kind::Remeshed ? "remeshed" : k == Kind::Noisy ? "1 mm noise" : k == Kind::Missing ? "30 % missing" : "10 mm slices";
}

double area(const io::Surface& s, const std::array<int, 3>& t) {
  return 0.5 * (s.vertices[size_t(t[1])] - s.vertices[size_t(t[0])]).cross(s.vertices[size_t(t[2])] - s.vertices[size_t(t[0])]).norm();
}

// The target of one case; `covered` receives, per template vertex, whether the target holds it.
io::Surface make_target(const Shape& shape, const Truth& truth, Kind kind, std::uint32_t seed, std::vector<char>& covered) {
  const io::Surface& s = shape.surface;
  covered.assign(s.vertices.size(), 1);
  io::Surface target = test::remeshed(s, seed);
  if (kind == Kind::Slices) target = test::remeshed(target, seed + 1);   // finer, for the steps
  if (kind == Kind::Missing) {
    // drop the 30 % of the area farthest along a random direction across the superior axis
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> angle(0, 2 * M_PI);
    const Vector3d up = shape.axes.superior.normalized(), left = shape.axes.left.normalized(), front = up.cross(left);
    const double a = angle(rng);
    const Vector3d across = std::cos(a) * left + std::sin(a) * front;
    std::vector<std::pair<double, size_t>> by;
    double total = 0;
    for (size_t f = 0; f < target.triangles.size(); ++f) {
      const auto& t = target.triangles[f];
      by.push_back({across.dot(target.vertices[size_t(t[0])] + target.vertices[size_t(t[1])] + target.vertices[size_t(t[2])]) / 3, f});
      total += area(target, t);
    }
    std::sort(by.begin(), by.end());
    double kept = 0, cut = by.back().first;
    std::vector<std::array<int, 3>> tris;
    for (const auto& [h, f] : by) {
      if (kept >= 0.7 * total) {
        cut = std::min(cut, h);
        continue;
      }
      kept += area(target, target.triangles[f]);
      tris.push_back(target.triangles[f]);
    }
    target = compact(target.vertices, tris);
    for (size_t i = 0; i < s.vertices.size(); ++i) covered[i] = across.dot(s.vertices[i]) < cut - 10;   // 10 mm inside the cut
  }
  for (auto& x : target.vertices) x = truth.apply(x);
  if (kind == Kind::Noisy) target = test::noisy(target, 1.0, seed + 7);
  if (kind == Kind::Slices) {
    const Vector3d up = (truth.rotation * shape.axes.superior).normalized();
    for (auto& x : target.vertices) {
      const double h = up.dot(x);
      x += up * (10 * (std::floor(h / 10) + 0.5) - h);
    }
  }
  return target;
}

// n vertices of `s` among the `covered` ones, spread: farthest-point sampling from the covered
// vertex nearest the centroid.
std::vector<int> spread_vertices(const io::Surface& s, const std::vector<char>& covered, int n) {
  Vector3d centre = Vector3d::Zero();
  int count = 0;
  for (size_t i = 0; i < s.vertices.size(); ++i)
    if (covered[i]) centre += s.vertices[i], ++count;
  centre /= std::max(1, count);
  std::vector<double> d(s.vertices.size(), std::numeric_limits<double>::infinity());
  std::vector<int> picked;
  int next = -1;
  for (size_t i = 0; i < s.vertices.size(); ++i)
    if (covered[i] && (next < 0 || (s.vertices[i] - centre).norm() < (s.vertices[size_t(next)] - centre).norm())) next = int(i);
  while (next >= 0 && int(picked.size()) < n) {
    picked.push_back(next);
    for (size_t i = 0; i < s.vertices.size(); ++i) d[i] = std::min(d[i], (s.vertices[i] - s.vertices[size_t(next)]).norm());
    next = -1;
    for (size_t i = 0; i < s.vertices.size(); ++i)
      if (covered[i] && d[i] > 0 && (next < 0 || d[i] > d[size_t(next)])) next = int(i);
  }
  return picked;
}

struct Case {
  double mean = 0, worst = 0, residual_p95 = 0, seconds = 0;
  double normal = 0, tangential = 0;   // the mean error's parts: along the surface's normal, along the surface
  int flipped = 0;
  bool ok = false, error = false;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[size_t(std::min<double>(double(v.size() - 1), std::floor(p * double(v.size() - 1) + 0.5)))];
}

int run(int argc, char** argv) {
  int seeds = 5, threads = 0, landmarks = 0;
  double landmark_noise = 2;
  bool tune = false, quick = false, explain_folds = false, issue_cells = false;
  pipeline::RegisterOptions base;   // what the experiments change (--global-steps, --stiffness)
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::cout << "usage: bench_register_truth [--seeds N] [--tune] [--quick] [--issue-cells] [--explain-folds] [--threads N]\n"
                   "       [--global-steps N] [--stiffness A,B,...]   (experiments: the register stage's options)\n"
                   "       [--landmarks N [--landmark-noise MM] [--landmark-weight W]]\n"
                   "The registration's ground-truth suite over real shapes (see the source's header).\n"
                   "Exit status: 0; 1 when --quick finds a case over its guard; 2 for a bad argument.\n";
      return 0;
    }
    if (arg == "--tune") tune = true;
    else if (arg == "--explain-folds") explain_folds = true;
    else if (arg == "--issue-cells") issue_cells = true;
    else if (arg == "--global-steps" && a + 1 < argc) base.nonrigid.global_steps = std::atoi(argv[++a]);
    else if (arg == "--stiffness" && a + 1 < argc) {
      base.nonrigid.stiffness.clear();
      std::string list = argv[++a];
      for (size_t at = 0; at < list.size();) {
        const size_t comma = list.find(',', at);
        base.nonrigid.stiffness.push_back(std::stod(list.substr(at, comma - at)));
        at = comma == std::string::npos ? list.size() : comma + 1;
      }
    }
    else if (arg == "--quick") quick = true;
    else if (arg == "--landmarks" && a + 1 < argc) landmarks = std::max(0, std::atoi(argv[++a]));
    else if (arg == "--landmark-noise" && a + 1 < argc) landmark_noise = std::atof(argv[++a]);
    else if (arg == "--landmark-weight" && a + 1 < argc) base.nonrigid.landmark_weight = std::atof(argv[++a]);
    else if ((arg == "--seeds" || arg == "--threads") && a + 1 < argc) {
      const int v = std::atoi(argv[++a]);
      if (v < (arg == "--seeds" ? 1 : 0)) {
        std::cerr << "error: " << arg << ": expected a count, got " << argv[a] << "\n";
        return 2;
      }
      (arg == "--seeds" ? seeds : threads) = v;
    } else {
      std::cerr << "error: unknown argument " << arg << " (see --help)\n";
      return 2;
    }
  }
  if (quick) seeds = 1;
  const std::vector<Shape> shapes = load_shapes();
  const std::vector<Kind> kinds = quick || issue_cells ? std::vector<Kind>{Kind::Remeshed, Kind::Noisy}
                                        : std::vector<Kind>{Kind::Remeshed, Kind::Noisy, Kind::Missing, Kind::Slices};
  const std::vector<double> amplitudes = quick ? std::vector<double>{10} : std::vector<double>{10, 20};
  const std::uint32_t first_seed = tune ? 1 : 1001;
  std::printf("seeds %u-%u (%s set), %d per cell\n", first_seed, first_seed + unsigned(seeds) - 1, tune ? "tuning" : "reporting", seeds);
  if (landmarks > 0)
    std::printf("%d landmarks a case, %.1f mm noise per axis, weight %g\n", landmarks, landmark_noise, base.nonrigid.landmark_weight);
  std::printf("%-26s %-13s %5s %6s | %-28s | %8s %8s | %-15s | %5s %5s %7s\n", "shape", "target", "field", "cases",
              "mean vertex error: med p95 worst", "vertex", "res p95", "normal | tangent", "folds", "rej", "time");
  std::vector<double> target_cases;   // mean errors of the issue's cells (≤ 20 mm, remeshed or noisy)
  std::vector<double> residual_p95s;
  int folds_total = 0;
  bool guard_broken = false;
  for (const Shape& shape : shapes)
    for (const Kind kind : kinds)
      for (const double amplitude : amplitudes) {
        std::vector<Case> cases;
        for (int k = 0; k < seeds; ++k) {
          const std::uint32_t seed = first_seed + std::uint32_t(k);
          std::mt19937_64 rng(seed * 7919ull + std::hash<std::string>{}(shape.name) % 1000);
          const Truth truth = random_truth(shape.surface, amplitude, rng);
          std::vector<char> covered;
          const io::Surface target = make_target(shape, truth, kind, seed, covered);
          pipeline::RegisterInputs in;
          in.templ = pipeline::template_from_surface(shape.surface, shape.name);
          in.templ.axes = shape.axes;
          in.target = pipeline::target_from_surface(target, "target");
          in.target.axes = registration::AnatomicalAxes{truth.rotation * shape.axes.superior, truth.rotation * shape.axes.left};
          std::mt19937_64 landmark_rng(seed * 104729ull + 17);
          std::normal_distribution<double> noise(0, landmark_noise);
          for (int v : spread_vertices(shape.surface, covered, landmarks)) {
            const Vector3d at = shape.surface.vertices[size_t(v)];
            const Vector3d jitter(noise(landmark_rng), noise(landmark_rng), noise(landmark_rng));
            in.landmarks.push_back({at, truth.apply(at) + jitter});
          }
          in.landmarks_path = "landmarks";
          pipeline::RegisterOptions options = base;
          options.self_intersections = false;
          options.threads = threads;
          Case c;
          const auto t0 = std::chrono::steady_clock::now();
          try {
            const pipeline::RegisterResult r = pipeline::register_template(in, options);
            const std::vector<Vector3d> normals = mesh::vertex_normals(shape.surface.vertices, shape.surface.triangles);
            int n = 0;
            for (size_t i = 0; i < shape.surface.vertices.size(); ++i) {
              if (!covered[i]) continue;
              const Vector3d miss = r.positions[i] - truth.apply(shape.surface.vertices[i]);
              const double e = miss.norm();
              const Vector3d up = (truth.rotation * normals[i]).normalized();   // the field's turn of the normal aside
              c.normal += std::abs(up.dot(miss));
              c.tangential += (miss - up * up.dot(miss)).norm();
              c.mean += e;
              c.worst = std::max(c.worst, e);
              ++n;
            }
            c.mean /= std::max(1, n);
            c.normal /= std::max(1, n);
            c.tangential /= std::max(1, n);
            c.residual_p95 = r.residuals.predicted_to_reference.matched.p95;
            c.flipped = r.flipped_triangles;
            if (explain_folds && r.flipped_triangles > 0) {
              std::fprintf(stderr, "%s, %s, %g mm, seed %u: %d of %zu triangles flipped\n", shape.name.c_str(), kind_name(kind), amplitude, seed,
                           r.flipped_triangles, shape.surface.triangles.size());
              std::vector<int> first;
              pipeline::flipped_triangles(in.templ, r.rigid_positions, r.positions, &first);
              std::vector<char> rim(shape.surface.vertices.size(), 0);
              for (const auto& e : mesh::boundary_edges(shape.surface.triangles)) rim[size_t(e[0])] = rim[size_t(e[1])] = 1;
              for (int f : first) {
                const auto& t = shape.surface.triangles[size_t(f)];
                const auto& x = shape.surface.vertices;
                const double a = area(shape.surface, t), e2 = (x[t[1]] - x[t[0]]).squaredNorm() + (x[t[2]] - x[t[1]]).squaredNorm() + (x[t[0]] - x[t[2]]).squaredNorm();
                std::fprintf(stderr, "  %s triangle %d: quality %.3f, area %.3f mm2, on the rim %d, moved %.2f mm\n", shape.name.c_str(), f, 4 * std::sqrt(3.0) * a / e2, a,
                             int(rim[t[0]] || rim[t[1]] || rim[t[2]]), (r.positions[t[0]] - r.rigid_positions[t[0]]).norm());
              }
            }
            c.ok = r.ok;
          } catch (const std::exception& e) {
            c.error = true;
            c.mean = c.worst = std::nan("");
            std::fprintf(stderr, "%s, %s, %g mm, seed %u: %s\n", shape.name.c_str(), kind_name(kind), amplitude, seed, e.what());
          }
          c.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          if (quick && !(c.mean <= 10)) guard_broken = true;
          cases.push_back(c);
        }
        std::vector<double> means, worst, res, secs, normal, tangential;
        int folds = 0, rejected = 0;
        for (const Case& c : cases) {
          means.push_back(c.error ? 1e9 : c.mean);
          worst.push_back(c.error ? 1e9 : c.worst);
          res.push_back(c.residual_p95);
          secs.push_back(c.seconds);
          normal.push_back(c.normal);
          tangential.push_back(c.tangential);
          folds += c.flipped > 0;
          rejected += !c.ok;
          if ((kind == Kind::Remeshed || kind == Kind::Noisy) && amplitude <= 20) {
            target_cases.push_back(c.error ? 1e9 : c.mean);
            residual_p95s.push_back(c.residual_p95);
          }
        }
        folds_total += folds;
        std::printf("%-26s %-13s %3.0f mm %6zu | %8.2f %8.2f %8.2f mm | %6.1f mm %6.2f mm | %5.2f | %5.2f mm | %5d %5d %6.2f s\n",
                    shape.name.c_str(), kind_name(kind), amplitude, cases.size(), percentile(means, 0.5), percentile(means, 0.95),
                    *std::max_element(means.begin(), means.end()), *std::max_element(worst.begin(), worst.end()), percentile(res, 0.5),
                    percentile(normal, 0.5), percentile(tangential, 0.5), folds, rejected, percentile(secs, 0.5));
        std::fflush(stdout);
      }
  const double median = percentile(target_cases, 0.5), p95 = percentile(target_cases, 0.95), res95 = percentile(residual_p95s, 0.5);
  std::printf("issue 16's targets (remeshed and noisy targets, fields up to 20 mm, %zu cases):\n", target_cases.size());
  std::printf("  median case %.2f mm (target <= 1.5): %s\n", median, median <= 1.5 ? "met" : "NOT met");
  std::printf("  95 %% of cases within %.2f mm (target <= 2.5): %s\n", p95, p95 <= 2.5 ? "met" : "NOT met");
  std::printf("  residual p95, median case %.2f mm (target <= 1): %s\n", res95, res95 <= 1 ? "met" : "NOT met");
  std::printf("  cases with folds: %d (target 0): %s\n", folds_total, folds_total == 0 ? "met" : "NOT met");
  if (quick && guard_broken) {
    std::printf("guard broken: a case's mean vertex error is over 10 mm\n");
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run, argc, argv); }
