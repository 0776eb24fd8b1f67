// Benchmark of exact point-to-surface distance (a program, not a test): our hierarchy
// (registration::SurfaceDistance) against CGAL's AABB tree (registration::CgalDistance, default
// settings) measured in the same run, on the same points.
//
// The surface is a geodesic sphere of radius 100 mm (each icosahedron face cut into f² triangles,
// 20 f² in all) whose radius varies smoothly by up to ±8 %, so the tessellation is neither
// regular nor symmetric; or the surface in the file given as SURFACE. The query points are
// uniform on the surface (area-weighted) and then moved along the face normal by a uniform
// offset in ±5 mm, from a fixed seed. Measured: build times; queries per second of CGAL on one
// and two threads (its tree is only read by queries once built: the constructor builds the tree
// and, with accelerate_distance_queries(), its search structure, so the lazy builds behind the
// first query never run concurrently); ours on one and two threads (closest_all); ours warm-
// started, registration-loop style: the points moved by up to 0.5 mm, the previous answer's
// triangle as the hint, against the same moved points cold. The largest |distance difference|
// between ours and CGAL over all points is printed (they compute the same exact quantity).
// Then how our time grows with the surface: 10k, 100k and 1M triangles.
//
// usage: bench_distance [SURFACE] [--points N] [--quick]
//   --points N   query points (default 1 000 000)
//   --quick      200 000 points, and the growth table without its 1M-triangle row
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Geometry>

#include "bench_main.hpp"
#include "io/surface_io.hpp"
#include "registration/cgal_distance.hpp"
#include "registration/distance.hpp"

using namespace phrenic;
using V3 = Eigen::Vector3d;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// splitmix64: the same numbers on every platform.
struct Random {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }   // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
};

// The smooth radius factor of the sphere in direction u (|u| = 1): 1 ± 0.08 at most.
double bumps(const V3& u) {
  return 1 + 0.04 * std::sin(2.1 * u.x() + 0.3) * std::sin(1.7 * u.y() + 0.8) +
         0.03 * std::cos(3.3 * u.z() + 1.1 * u.x()) + 0.01 * std::sin(5.0 * u.y() * u.z());
}

// A geodesic sphere: every icosahedron face cut into f² triangles (vertices shared along the
// icosahedron's edges), projected to radius 100 mm × bumps(direction). Closed, outward.
io::Surface bumpy_sphere(int f) {
  const double phi = (1 + std::sqrt(5.0)) / 2;
  const std::vector<V3> ico = {{-1, phi, 0}, {1, phi, 0}, {-1, -phi, 0}, {1, -phi, 0},
                               {0, -1, phi}, {0, 1, phi}, {0, -1, -phi}, {0, 1, -phi},
                               {phi, 0, -1}, {phi, 0, 1}, {-phi, 0, -1}, {-phi, 0, 1}};
  const std::vector<std::array<int, 3>> faces = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  io::Surface s;
  s.vertices = ico;
  // The k-th of the f − 1 inner points of icosahedron edge (a, b), counted from a.
  std::map<std::pair<int, int>, int> edge_first;
  auto on_edge = [&](int a, int b, int k) {
    const bool flip = a > b;
    const auto key = flip ? std::make_pair(b, a) : std::make_pair(a, b);
    auto it = edge_first.find(key);
    if (it == edge_first.end()) {
      it = edge_first.emplace(key, int(s.vertices.size())).first;
      for (int i = 1; i < f; ++i) s.vertices.push_back(ico[key.first] + (ico[key.second] - ico[key.first]) * i / f);
    }
    return it->second + (flip ? f - k : k) - 1;
  };
  for (const auto& t : faces) {
    // Point (i, j) of the face is a + i (b − a)/f + j (c − a)/f, i + j ≤ f.
    std::vector<int> id((f + 1) * (f + 1), -1);
    auto at = [&](int i, int j) -> int& { return id[i * (f + 1) + j]; };
    for (int i = 0; i <= f; ++i)
      for (int j = 0; i + j <= f; ++j) {
        int& v = at(i, j);
        if (i == 0 && j == 0) v = t[0];
        else if (i == f) v = t[1];
        else if (j == f) v = t[2];
        else if (j == 0) v = on_edge(t[0], t[1], i);
        else if (i == 0) v = on_edge(t[0], t[2], j);
        else if (i + j == f) v = on_edge(t[1], t[2], j);
        else {
          v = int(s.vertices.size());
          s.vertices.push_back(ico[t[0]] + ((ico[t[1]] - ico[t[0]]) * i + (ico[t[2]] - ico[t[0]]) * j) / f);
        }
      }
    for (int i = 0; i < f; ++i)
      for (int j = 0; i + j < f; ++j) {
        s.triangles.push_back({at(i, j), at(i + 1, j), at(i, j + 1)});
        if (i + j + 1 < f) s.triangles.push_back({at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
      }
  }
  for (auto& v : s.vertices) {
    const V3 u = v.normalized();
    v = 100 * bumps(u) * u;
  }
  return s;
}

// `count` points uniform on the surface by area, each moved along its triangle's normal by a
// uniform offset in ±offset mm.
std::vector<V3> points_near(const io::Surface& s, long count, double offset, std::uint64_t seed) {
  std::vector<double> cumulative;
  double area = 0;
  for (const auto& t : s.triangles) {
    area += (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).norm() / 2;
    cumulative.push_back(area);
  }
  Random rng{seed};
  std::vector<V3> points;
  points.reserve(count);
  for (long i = 0; i < count; ++i) {
    const std::size_t k = std::min(cumulative.size() - 1,
        std::size_t(std::upper_bound(cumulative.begin(), cumulative.end(), rng.uniform() * area) - cumulative.begin()));
    const V3 &a = s.vertices[s.triangles[k][0]], &b = s.vertices[s.triangles[k][1]], &c = s.vertices[s.triangles[k][2]];
    double x = rng.uniform(), y = rng.uniform();
    if (x + y > 1) x = 1 - x, y = 1 - y;
    V3 n = (b - a).cross(c - a);
    n = n.norm() > 0 ? V3(n.normalized()) : V3::Zero();
    points.push_back(a + x * (b - a) + y * (c - a) + rng.uniform(-offset, offset) * n);
  }
  return points;
}

// CGAL's closest point for every point, on `threads` threads (interleaved blocks).
std::vector<V3> cgal_all(const registration::CgalDistance& cgal, const std::vector<V3>& points, int threads) {
  std::vector<V3> out(points.size());
  auto work = [&](int id) {
    for (std::size_t i = id; i < points.size(); i += threads) out[i] = cgal.closest_point(points[i]);
  };
  std::vector<std::thread> pool;
  for (int id = 1; id < threads; ++id) pool.emplace_back(work, id);
  work(0);
  for (auto& t : pool) t.join();
  return out;
}

struct Row {
  std::string name;
  double seconds;
  long queries;
};

}  // namespace

int run(int argc, char** argv) {
  std::string file;
  long count = 1000000;
  bool quick = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--points") && i + 1 < argc) count = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--quick")) quick = true, count = 200000;
    else if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::printf("usage: bench_distance [SURFACE] [--points N] [--quick]\n"
                  "Exact point-to-surface distance: ours against CGAL's AABB tree, and how ours grows.\n"
                  "Exit status: 0; 2 for a bad argument.\n");
      return 0;
    } else if (argv[i][0] == '-') {
      std::fprintf(stderr, "error: unknown argument %s; usage: bench_distance [SURFACE] [--points N] [--quick]\n", argv[i]);
      return 2;
    } else file = argv[i];
  }
  if (count < 1) count = 1;

  io::Surface surface;
  if (!file.empty()) {
    try {
      surface = io::read_surface(file).surface;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "error: %s\n", e.what());
      return 2;
    }
  } else {
    surface = bumpy_sphere(71);
  }
  std::printf("# surface: %s, %zu triangles, %zu vertices; %ld query points within 5 mm (seed 1)\n",
              file.empty() ? "bumpy geodesic sphere, r 100 mm" : file.c_str(), surface.triangles.size(),
              surface.vertices.size(), count);
  std::printf("# hardware threads: %u\n", std::thread::hardware_concurrency());
  const std::vector<V3> points = points_near(surface, count, 5.0, 1);

  auto t0 = std::chrono::steady_clock::now();
  const registration::SurfaceDistance ours(surface);
  const double ours_build = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const registration::CgalDistance cgal(surface);
  const double cgal_build = seconds_since(t0);

  // Warm-up (page in both structures), not timed.
  const std::vector<V3> warm(points.begin(), points.begin() + std::min<long>(count, 20000));
  (void)cgal_all(cgal, warm, 1);
  (void)ours.closest_all(warm, 1);

  std::vector<Row> rows;
  auto timed = [&](const std::string& name, auto&& run) {
    const auto start = std::chrono::steady_clock::now();
    auto result = run();
    rows.push_back({name, seconds_since(start), count});
    return result;
  };
  const auto cgal1 = timed("CGAL AABB tree, 1 thread", [&] { return cgal_all(cgal, points, 1); });
  const auto cgal2 = timed("CGAL AABB tree, 2 threads", [&] { return cgal_all(cgal, points, 2); });
  // The same points sorted by 10 mm cell, so that consecutive queries share the tree's paths as
  // closest_all's own ordering makes them do (sorting not timed).
  std::vector<V3> sorted = points;
  auto cell = [](const V3& p) {
    return std::array<long, 3>{long(std::floor(p.x() / 10)), long(std::floor(p.y() / 10)), long(std::floor(p.z() / 10))};
  };
  std::sort(sorted.begin(), sorted.end(), [&](const V3& p, const V3& q) { return cell(p) < cell(q); });
  timed("CGAL AABB tree, points sorted, 1 thread", [&] { return cgal_all(cgal, sorted, 1); });
  const auto ours1 = timed("ours, 1 thread", [&] { return ours.closest_all(points, 1); });
  const auto ours2 = timed("ours, 2 threads", [&] { return ours.closest_all(points, 2); });
  // closest() point by point in the points' (random) order, as CGAL is called: no batching.
  const auto loop1 = timed("ours, closest() in a loop, 1 thread", [&] {
    std::vector<registration::Closest> out;
    out.reserve(points.size());
    for (const V3& p : points) out.push_back(ours.closest(p));
    return out;
  });

  // Registration-loop style: every point moved by up to 0.5 mm, the last answer's triangle as hint.
  Random jitter{2};
  std::vector<V3> moved(points.size());
  std::vector<int> hints(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    moved[i] = points[i] + V3(jitter.uniform(-0.5, 0.5), jitter.uniform(-0.5, 0.5), jitter.uniform(-0.5, 0.5));
    hints[i] = ours1[i].triangle;
  }
  const auto cold1 = timed("ours, moved points, cold, 1 thread", [&] { return ours.closest_all(moved, 1); });
  const auto warm1 = timed("ours, moved points, hinted, 1 thread", [&] { return ours.closest_all(moved, 1, hints); });
  const auto cold2 = timed("ours, moved points, cold, 2 threads", [&] { return ours.closest_all(moved, 2); });
  const auto warm2 = timed("ours, moved points, hinted, 2 threads", [&] { return ours.closest_all(moved, 2, hints); });

  // Same answers: ours against CGAL, threads against thread, warm against cold.
  double max_diff = 0, max_cgal2 = 0, max_warm = 0, max_d = 0;
  long thread_mismatch = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double dc = (points[i] - cgal1[i]).norm();
    max_diff = std::max(max_diff, std::abs(ours1[i].distance - dc));
    max_cgal2 = std::max(max_cgal2, (cgal2[i] - cgal1[i]).norm());
    max_warm = std::max({max_warm, std::abs(warm1[i].distance - cold1[i].distance),
                         std::abs(warm2[i].distance - cold1[i].distance), std::abs(cold2[i].distance - cold1[i].distance)});
    max_d = std::max(max_d, ours1[i].distance);
    if (std::memcmp(&ours1[i].distance, &ours2[i].distance, sizeof(double)) != 0 || ours1[i].triangle != ours2[i].triangle ||
        std::memcmp(&ours1[i].distance, &loop1[i].distance, sizeof(double)) != 0)
      ++thread_mismatch;
  }

  const double cgal_rate = count / rows[0].seconds;
  std::printf("\n| %-40s | %9s | %12s | %9s |\n", "query", "seconds", "queries/s", "vs CGAL 1");
  std::printf("|%s|%s|%s|%s|\n", std::string(42, '-').c_str(), std::string(11, '-').c_str(),
              std::string(14, '-').c_str(), std::string(11, '-').c_str());
  for (const Row& r : rows)
    std::printf("| %-40s | %9.3f | %12.0f | %9.2f |\n", r.name.c_str(), r.seconds, r.queries / r.seconds,
                r.queries / r.seconds / cgal_rate);
  std::printf("\n| %-40s | %9s | %9s |\n", "build", "seconds", "vs CGAL");
  std::printf("|%s|%s|%s|\n", std::string(42, '-').c_str(), std::string(11, '-').c_str(), std::string(11, '-').c_str());
  std::printf("| %-40s | %9.3f | %9.2f |\n", "CGAL AABB tree + accelerate", cgal_build, 1.0);
  std::printf("| %-40s | %9.3f | %9.2f |\n", "ours", ours_build, ours_build / cgal_build);
  std::printf("\n# ours / CGAL, queries/s: 1 thread %.2f, 2 threads %.2f, both one query at a time in the points' order %.2f, "
              "both on sorted points %.2f; ours on 2 threads / CGAL on 1: %.2f\n",
              rows[0].seconds / rows[3].seconds, rows[1].seconds / rows[4].seconds, rows[0].seconds / rows[5].seconds,
              rows[2].seconds / rows[3].seconds, rows[0].seconds / rows[4].seconds);
  std::printf("# hinted / cold, queries/s: 1 thread %.2f, 2 threads %.2f\n", rows[6].seconds / rows[7].seconds,
              rows[8].seconds / rows[9].seconds);
  std::printf("# max |distance(ours) - distance(CGAL)| = %.3g mm over %ld points (largest distance %.3f mm)\n",
              max_diff, count, max_d);
  std::printf("# max |CGAL 2 threads - CGAL 1 thread| = %.3g mm; ours 1 vs 2 threads vs loop: %ld answers differ; "
              "max |hinted or 2-thread - cold| = %.3g mm\n",
              max_cgal2, thread_mismatch, max_warm);

  // Growth with the surface (ours): the same kind of sphere and points.
  const long growth_points = std::min<long>(count, 200000);
  std::printf("\n# ours against surface size, %ld points within 5 mm each\n", growth_points);
  std::printf("| %9s | %9s | %12s | %12s | %13s |\n", "triangles", "build s", "1 thread q/s", "2 thread q/s",
              "ns/query (1)");
  std::printf("|%s|%s|%s|%s|%s|\n", std::string(11, '-').c_str(), std::string(11, '-').c_str(),
              std::string(14, '-').c_str(), std::string(14, '-').c_str(), std::string(15, '-').c_str());
  for (int f : {22, 71, 224}) {
    if (quick && f > 100) break;
    const io::Surface s = bumpy_sphere(f);
    const std::vector<V3> q = points_near(s, growth_points, 5.0, 3);
    t0 = std::chrono::steady_clock::now();
    const registration::SurfaceDistance d(s);
    const double build = seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    const auto one = d.closest_all(q, 1);
    const double s1 = seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    const auto two = d.closest_all(q, 2);
    const double s2 = seconds_since(t0);
    std::printf("| %9zu | %9.3f | %12.0f | %12.0f | %13.0f |\n", s.triangles.size(), build, growth_points / s1,
                growth_points / s2, s1 / growth_points * 1e9);
  }
  return thread_mismatch == 0 && max_diff < 1e-9 ? 0 : 1;
}

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run, argc, argv); }
