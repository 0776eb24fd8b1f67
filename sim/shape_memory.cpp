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
  f.area_norm = area.norm();
  if (!(f.area_norm > kDegenerate * size2)) return false;
  f.n = area / f.area_norm;
  f.r = *q[ref] - f.g;
  const Vec3 tangent = f.r - f.r.dot(f.n) * f.n;
  f.tangent_norm = tangent.norm();
  if (!(f.tangent_norm > kDegenerate * f.r.norm())) return false;
  f.t1 = tangent / f.tangent_norm;
  f.t2 = f.n.cross(f.t1);
  return true;
}

void frame_reactions(const Vec3* const* q, int m, int ref, const LocalFrame& f, const Vec3& local,
                     const Vec3& force, Vec3* reaction) {
  // φ = w·P_minE, w = force; P_minE = G + c1 t1 + c2 (n × t1) + c3 n. Adjoints, back to front:
  const Vec3& w = force;
  const Vec3 d_t1 = local[0] * w + local[1] * w.cross(f.n);
  Vec3 d_n = local[2] * w + local[1] * f.t1.cross(w);
  // t1 = t̃/|t̃|, t̃ = r − (r·n) n
  const Vec3 d_tangent = (d_t1 - f.t1 * f.t1.dot(d_t1)) / f.tangent_norm;
  const double along = f.n.dot(d_tangent);
  const Vec3 d_r = d_tangent - along * f.n;
  d_n -= along * f.r + f.r.dot(f.n) * d_tangent;
  // n = A/|A|, A = Σ Q_k × Q_k+1: ∂(a·A)/∂Q_j = (Q_j+1 − Q_j−1) × a
  const Vec3 d_area = (d_n - f.n * f.n.dot(d_n)) / f.area_norm;
  // G = ΣQ/m is reached directly and through r = Q_ref − G
  const Vec3 through_centre = (w - d_r) / m;
  for (int j = 0; j < m; ++j) {   // neighbours j − 1 and j + 1, around the ring (no modulo: it is a division)
    const Vec3& next = *q[j + 1 == m ? 0 : j + 1];
    const Vec3& prev = *q[j == 0 ? m - 1 : j - 1];
    reaction[j] = -(through_centre + (next - prev).cross(d_area));
  }
  reaction[ref] -= d_r;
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
