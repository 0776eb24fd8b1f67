#include "sim/shape_memory.hpp"

namespace phrenic::sim {

namespace {
// Relative size below which a vector area or a tangent counts as degenerate.
constexpr double kDegenerate = 1e-8;
}  // namespace

Vec3 neighbourhood_centre(const Vec3* const* q, int m) {
  Vec3 g = Vec3::Zero();
  for (int k = 0; k < m; ++k) g += *q[k];
  return g / m;
}

bool neighbourhood_frame(const Vec3* const* q, int m, int ref, LocalFrame& f) {
  if (m < 3) return false;
  f.g = neighbourhood_centre(q, m);
  // Vector area of the neighbour polygon, and its squared size for the degeneracy test.
  Vec3 area = Vec3::Zero();
  double size2 = 0;
  Vec3 previous = *q[m - 1] - f.g;
  for (int k = 0; k < m; ++k) {
    const Vec3 current = *q[k] - f.g;
    area += previous.cross(current);
    size2 += current.squaredNorm();
    previous = current;
  }
  const double area_norm = area.norm();
  if (!(area_norm > kDegenerate * size2)) return false;
  f.n = area / area_norm;
  const Vec3 r = *q[ref] - f.g;
  const Vec3 tangent = r - r.dot(f.n) * f.n;
  const double tangent_norm = tangent.norm();
  if (!(tangent_norm > kDegenerate * r.norm())) return false;
  f.t1 = tangent / tangent_norm;
  f.t2 = f.n.cross(f.t1);
  return true;
}

int choose_reference(const Vec3* const* q, int m) {
  LocalFrame f;
  for (int ref = 0; ref < m; ++ref) {
    if (!neighbourhood_frame(q, m, ref, f)) continue;
    const Vec3 r = *q[ref] - f.g;
    // well away from the normal: at least about 6 degrees off it
    if ((r - r.dot(f.n) * f.n).norm() >= 0.1 * r.norm()) return ref;
  }
  return 0;
}

Vec3 distance_target(const Vec3& g, const Vec3& p, double gamma0) {
  const Vec3 d = p - g;
  const double len = d.norm();
  if (!(len > 0)) return p;
  return g + (gamma0 / len) * d;
}

}  // namespace phrenic::sim
