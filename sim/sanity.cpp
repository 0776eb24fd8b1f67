#include "sim/sanity.hpp"

#include <sstream>

namespace phrenic::sim {

int flipped_triangles(const Triangles& tris, const std::vector<Vec3>& rest, const std::vector<Vec3>& now,
                      std::vector<int>* first) {
  int count = 0;
  for (size_t f = 0; f < tris.size(); ++f) {
    const auto& t = tris[f];
    const Vec3 n0 = (rest[t[1]] - rest[t[0]]).cross(rest[t[2]] - rest[t[0]]);
    if (!(n0.norm() > 0)) continue;
    const Vec3 n1 = (now[t[1]] - now[t[0]]).cross(now[t[2]] - now[t[0]]);
    if (!(n0.dot(n1) > 0)) {
      ++count;
      if (first && first->size() < 10) first->push_back(int(f));
    }
  }
  return count;
}

Status check_sane(const Model& m, const State& s) {
  std::vector<int> first;
  if (const int flipped = flipped_triangles(m.surface, m.rest, s.x, &first); flipped > 0) {
    std::ostringstream out;
    out << flipped << " surface triangle(s) turned over at t = " << s.t << " s (the first, with particle ids:";
    for (int f : first)
      out << " (" << m.ids[m.surface[f][0]] << ", " << m.ids[m.surface[f][1]] << ", " << m.ids[m.surface[f][2]] << ")";
    out << "): the surface folded over, under a load too strong for its stiffness or too large a time step";
    return {Status::Code::Unphysical, out.str()};
  }
  for (const auto& v : m.volumes) {
    const double now = volume_of(m, v, s.x);
    const double ratio = now / v.rest;   // a surface oriented inwards has a negative rest volume
    if (ratio >= 1 / kVolumeRange && ratio <= kVolumeRange) continue;
    std::ostringstream out;
    out << "volume '" << v.name << "' is " << now / 1000 << " ml at t = " << s.t << " s against " << v.rest / 1000
        << " ml at rest (outside 1/" << kVolumeRange << " to " << kVolumeRange << " times): "
        << (!(ratio > 0) ? "the surface turned inside out" : ratio < 1 ? "the cavity collapsed" : "the cavity blew up");
    return {Status::Code::Unphysical, out.str()};
  }
  return {};
}

}  // namespace phrenic::sim
