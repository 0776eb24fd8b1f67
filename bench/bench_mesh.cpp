// Benchmark of surface import (a program, not a test): write a binary STL of about a million
// triangles (a UV sphere of radius 150 mm), then time reading it, validating it with and without
// the self-intersection test, and report peak memory. The baseline measured in the same run is
// reading the file's bytes into memory: the ratios say how far each stage is from raw I/O.
//
// usage: bench_mesh [TRIANGLES]
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_main.hpp"
#include "io/surface_io.hpp"
#include "io/validate.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

// A closed UV sphere with about `target` triangles.
io::Surface uv_sphere(long target, double radius) {
  const int rings = std::max(3, int(std::sqrt(target / 4.0)));
  const int segments = 2 * rings;
  io::Surface s;
  s.vertices.push_back({0, 0, radius});
  for (int i = 1; i < rings; ++i) {
    const double theta = M_PI * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * M_PI * j / segments;
      s.vertices.push_back({radius * std::sin(theta) * std::cos(phi), radius * std::sin(theta) * std::sin(phi),
                            radius * std::cos(theta)});
    }
  }
  s.vertices.push_back({0, 0, -radius});
  const int south = int(s.vertices.size()) - 1;
  auto at = [&](int ring, int seg) { return 1 + (ring - 1) * segments + (seg % segments); };
  for (int j = 0; j < segments; ++j) s.triangles.push_back({0, at(1, j), at(1, j + 1)});
  for (int i = 1; i < rings - 1; ++i)
    for (int j = 0; j < segments; ++j) {
      s.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      s.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  for (int j = 0; j < segments; ++j) s.triangles.push_back({south, at(rings - 1, j + 1), at(rings - 1, j)});
  return s;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double peak_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

}  // namespace

int run(int argc, char** argv) {
  long target = 1000000;
  if (argc > 2) {
    std::fprintf(stderr, "error: too many arguments (see --help)\n");
    return 2;
  }
  if (argc == 2) {
    const std::string a = argv[1];
    if (a == "--help" || a == "-h") {
      std::printf("usage: bench_mesh [TRIANGLES]\n"
                  "Writes a sphere of about TRIANGLES triangles (default 1000000) as STL, then times reading and validating it.\n"
                  "Exit status: 0; 1 when a stage fails; 2 for a bad argument.\n");
      return 0;
    }
    char* end = nullptr;
    target = std::strtol(a.c_str(), &end, 10);
    if (end == a.c_str() || *end != '\0' || target < 8) {
      std::fprintf(stderr, "error: TRIANGLES: expected a whole number >= 8, got %s\n", a.c_str());
      return 2;
    }
  }
  const fs::path path = fs::temp_directory_path() / "phrenic-bench-sphere.stl";
  {
    const io::Surface sphere = uv_sphere(target, 150);
    io::write_surface(path.string(), sphere);
    std::printf("# %zu triangles, %zu vertices, %.1f MB binary STL (%s)\n", sphere.triangles.size(),
                sphere.vertices.size(), fs::file_size(path) / 1e6, path.c_str());
  }
  const double before = peak_mb();

  auto t0 = std::chrono::steady_clock::now();
  std::vector<char> bytes(fs::file_size(path));
  std::FILE* raw = std::fopen(path.c_str(), "rb");
  const std::size_t got = raw ? std::fread(bytes.data(), 1, bytes.size(), raw) : 0;
  if (raw) std::fclose(raw);
  const double raw_s = seconds_since(t0);
  if (got != bytes.size()) return 1;

  t0 = std::chrono::steady_clock::now();
  const io::ReadResult read = io::read_surface(path.string());
  const double read_s = seconds_since(t0);

  io::ValidateOptions fast;
  fast.self_intersections = false;
  t0 = std::chrono::steady_clock::now();
  const io::MeshReport quick = io::validate(read.surface, fast);
  const double validate_s = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  const io::MeshReport full = io::validate(read.surface);
  const double full_s = seconds_since(t0);

  std::printf("%-36s %10s %12s\n", "stage", "seconds", "vs raw read");
  std::printf("%-36s %10.3f %12.1f\n", "read the bytes (baseline)", raw_s, 1.0);
  std::printf("%-36s %10.3f %12.1f\n", "read_surface (weld STL vertices)", read_s, read_s / raw_s);
  std::printf("%-36s %10.3f %12.1f\n", "validate, no self-intersections", validate_s, validate_s / raw_s);
  std::printf("%-36s %10.3f %12.1f\n", "validate, with self-intersections", full_s, full_s / raw_s);
  std::printf("%-36s %10.3f\n", "load + validate (with)", read_s + full_s);
  std::printf("# peak memory %.0f MB (%.0f MB before loading); closed %d, components %d, self-intersections %d, volume %.6g ml (sphere %.6g)\n",
              peak_mb(), before, int(full.closed), full.components, full.self_intersections, full.volume_mm3 / 1000,
              4.0 / 3.0 * M_PI * 150 * 150 * 150 / 1000);
  (void)quick;
  fs::remove(path);
  return 0;
}

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run, argc, argv); }
