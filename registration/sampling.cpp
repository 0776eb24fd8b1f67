#include "registration/sampling.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

// The samples must be the same bits on every platform: no fused multiply-add may be contracted
// out of the expressions below (GCC contracts by default in its GNU dialects, and AArch64 has FMA).
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

namespace phrenic::registration {

namespace {

// SplitMix64 (Steele, Lea & Flood 2014): expands the seed into xoshiro's state.
std::uint64_t splitmix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// xoshiro256** 1.0 (Blackman & Vigna 2018), and doubles uniform in [0, 1) from its top 53 bits.
class Xoshiro256 {
 public:
  explicit Xoshiro256(std::uint64_t seed) {
    for (auto& word : s_) word = splitmix64(seed);
  }
  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

// Half the norm of (b − a) × (c − a), written out so that the rounding is the same everywhere.
double triangle_area(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double ux = b.x() - a.x(), uy = b.y() - a.y(), uz = b.z() - a.z();
  const double vx = c.x() - a.x(), vy = c.y() - a.y(), vz = c.z() - a.z();
  const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
  return 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
}

}  // namespace

SurfaceSamples sample_surface(const io::Surface& surface, double density_per_mm2, std::uint64_t seed) {
  if (!(density_per_mm2 > 0) || !std::isfinite(density_per_mm2))
    throw std::invalid_argument("sample_surface: the density must be a positive number of samples per mm², got " +
                                std::to_string(density_per_mm2));
  const int n_vertices = int(surface.vertices.size());
  // First the count of every triangle, so that the arrays are allocated once and an absurd
  // request is refused before any memory is taken.
  std::vector<double> area(surface.triangles.size(), 0.0);
  std::vector<long long> count(surface.triangles.size(), 0);
  constexpr double kMaxSamples = double(std::numeric_limits<int>::max());
  double total = 0;
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    const auto& tri = surface.triangles[t];
    for (int v : tri)
      if (v < 0 || v >= n_vertices)
        throw std::invalid_argument("sample_surface: triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(v) + ", out of range");
    area[t] = triangle_area(surface.vertices[tri[0]], surface.vertices[tri[1]], surface.vertices[tri[2]]);
    if (!(area[t] > 0) || !std::isfinite(area[t])) continue;   // zero area (or not a number): no sample
    const double wanted = std::max(1.0, std::round(area[t] * density_per_mm2));
    total += wanted;
    if (!(total <= kMaxSamples))
      throw std::invalid_argument("sample_surface: more than " + std::to_string(std::numeric_limits<int>::max()) +
                                  " samples at " + std::to_string(density_per_mm2) + " per mm²");
    count[t] = (long long)wanted;
  }

  SurfaceSamples samples;
  samples.points.reserve(std::size_t(total));
  samples.weights.reserve(std::size_t(total));
  samples.triangle.reserve(std::size_t(total));
  Xoshiro256 random(seed);
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    if (count[t] == 0) continue;
    const auto& tri = surface.triangles[t];
    const Eigen::Vector3d& a = surface.vertices[tri[0]];
    const Eigen::Vector3d& b = surface.vertices[tri[1]];
    const Eigen::Vector3d& c = surface.vertices[tri[2]];
    const double weight = area[t] / double(count[t]);
    for (long long k = 0; k < count[t]; ++k) {
      // Uniform in the triangle (Osada et al. 2002): with r1, r2 uniform in [0, 1),
      // p = (1 − √r1) a + √r1 (1 − r2) b + √r1 r2 c.
      const double s = std::sqrt(random.uniform());
      const double r2 = random.uniform();
      const double wa = 1 - s, wb = s * (1 - r2), wc = s * r2;
      samples.points.emplace_back(wa * a.x() + wb * b.x() + wc * c.x(), wa * a.y() + wb * b.y() + wc * c.y(),
                                  wa * a.z() + wb * b.z() + wc * c.z());
      samples.weights.push_back(weight);
      samples.triangle.push_back(int(t));
    }
  }
  return samples;
}

}  // namespace phrenic::registration
