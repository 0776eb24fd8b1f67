#include "mesh/facing.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace phrenic::mesh {

std::vector<int> facing_triangles(const std::vector<Vec3>& x, const std::vector<Tri>& tris, const Vec3& direction,
                                  const FacingOptions& o) {
  std::vector<int> out;
  if (tris.empty() || !(direction.norm() > 0)) return out;
  const Vec3 d = direction.normalized();
  // a frame (e1, e2, d): the height map lives on (e1, e2)
  const Vec3 e1 = (std::abs(d.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).cross(d).normalized();
  const Vec3 e2 = d.cross(e1);
  std::vector<double> edges;
  for (const Tri& t : tris)
    for (int c = 0; c < 3; ++c) edges.push_back((x[t[c]] - x[t[(c + 1) % 3]]).norm());
  std::nth_element(edges.begin(), edges.begin() + edges.size() / 2, edges.end());
  const double cell = std::max(edges[edges.size() / 2], 1e-9);
  const bool visibility = std::isfinite(o.depth_cells);   // an infinite depth: no visibility test
  // the height map: per cell, the greatest height along d of the surface over it
  std::map<std::pair<long, long>, double> top;
  const auto key = [&](const Vec3& p) { return std::pair<long, long>(long(std::floor(p.dot(e1) / cell)), long(std::floor(p.dot(e2) / cell))); };
  const auto raise = [&](const std::pair<long, long>& k, double h) {
    auto [it, fresh] = top.emplace(k, h);
    if (!fresh && h > it->second) it->second = h;
  };
  for (const Tri& t : tris) {
    if (!visibility) break;
    const Vec3 &a = x[t[0]], &b = x[t[1]], &c = x[t[2]];
    raise(key((a + b + c) / 3), d.dot(a + b + c) / 3);
    // the cell centres the triangle covers, seen along d, at the triangle's height there
    const Eigen::Vector2d pa(a.dot(e1), a.dot(e2)), pb(b.dot(e1), b.dot(e2)), pc(c.dot(e1), c.dot(e2));
    const double det = (pb - pa).x() * (pc - pa).y() - (pb - pa).y() * (pc - pa).x();
    if (!(std::abs(det) > 1e-12)) continue;
    const long i0 = long(std::floor(std::min({pa.x(), pb.x(), pc.x()}) / cell)), i1 = long(std::floor(std::max({pa.x(), pb.x(), pc.x()}) / cell));
    const long j0 = long(std::floor(std::min({pa.y(), pb.y(), pc.y()}) / cell)), j1 = long(std::floor(std::max({pa.y(), pb.y(), pc.y()}) / cell));
    for (long i = i0; i <= i1; ++i)
      for (long j = j0; j <= j1; ++j) {
        const Eigen::Vector2d q((double(i) + 0.5) * cell, (double(j) + 0.5) * cell);
        const double u = ((q - pa).x() * (pc - pa).y() - (q - pa).y() * (pc - pa).x()) / det;
        const double v = ((pb - pa).x() * (q - pa).y() - (pb - pa).y() * (q - pa).x()) / det;
        if (u < 0 || v < 0 || u + v > 1) continue;
        raise({i, j}, (1 - u - v) * d.dot(a) + u * d.dot(b) + v * d.dot(c));
      }
  }
  // the normals (area-weighted), averaged with their edge neighbours'
  std::vector<std::vector<int>> neighbours(tris.size());   // across each edge
  {
    const EdgeTable et = edge_table(tris);
    for (const auto& e : et.edges)
      for (int u = e.first; u < e.first + e.count; ++u)
        for (int w = e.first; w < e.first + e.count; ++w)
          if (u != w) neighbours[size_t(et.uses[size_t(u)].face)].push_back(et.uses[size_t(w)].face);
  }
  std::vector<Vec3> normal(tris.size());
  for (size_t f = 0; f < tris.size(); ++f) normal[f] = (x[tris[f][1]] - x[tris[f][0]]).cross(x[tris[f][2]] - x[tris[f][0]]);
  if (o.smoothing_steps > 0) {
    std::vector<Vec3> next(tris.size());
    for (int step = 0; step < o.smoothing_steps; ++step) {
      for (size_t f = 0; f < tris.size(); ++f) {
        next[f] = normal[f];
        for (int g : neighbours[f]) next[f] += normal[size_t(g)];
      }
      normal.swap(next);
    }
  }
  const double min_cos = std::cos(o.max_angle_deg * M_PI / 180);
  std::vector<char> keep(tris.size(), 0);
  for (size_t f = 0; f < tris.size(); ++f) {
    const Vec3 &a = x[tris[f][0]], &b = x[tris[f][1]], &c = x[tris[f][2]];
    const Vec3& n = normal[f];
    if (!(n.norm() > 0) || n.dot(d) < min_cos * n.norm()) continue;
    const Vec3 g = (a + b + c) / 3;
    // a triangle sloped by θ spans cell · tan θ of height over one cell: that much more is allowed
    const double cos = n.dot(d) / n.norm(), tan = std::sqrt(std::max(0.0, 1 - cos * cos)) / cos;
    keep[f] = !visibility || d.dot(g) >= top[key(g)] - (o.depth_cells + tan) * cell;
  }
  // a closing (grown, then shrunk, by closing_rings rings of neighbours): cracks narrower than twice
  // that are filled, the rest of the boundary is where it was
  for (int ring = 0; ring < 2 * o.closing_rings; ++ring) {
    const bool grow = ring < o.closing_rings;
    std::vector<char> next = keep;
    for (size_t f = 0; f < tris.size(); ++f)
      for (int g : neighbours[f])
        if (grow ? keep[size_t(g)] && !keep[f] : !keep[size_t(g)] && keep[f]) next[f] = grow ? 1 : 0;
    keep.swap(next);
  }
  // the pieces of the kept triangles, and their areas
  std::vector<Tri> kept;
  std::vector<int> index;
  for (size_t f = 0; f < tris.size(); ++f)
    if (keep[f]) {
      kept.push_back(tris[f]);
      index.push_back(int(f));
    }
  if (kept.empty()) return out;
  std::vector<int> sizes;
  const std::vector<int> piece = triangle_components(kept, &sizes);
  std::vector<double> area(sizes.size(), 0.0);
  double total = 0;
  for (size_t k = 0; k < kept.size(); ++k) {
    const Vec3 &a = x[kept[k][0]], &b = x[kept[k][1]], &c = x[kept[k][2]];
    const double s = 0.5 * (b - a).cross(c - a).norm();
    area[size_t(piece[k])] += s;
    total += s;
  }
  std::vector<char> wanted(area.size(), 0);
  std::vector<int> order(area.size());
  for (size_t p = 0; p < order.size(); ++p) order[p] = int(p);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return area[size_t(a)] > area[size_t(b)]; });
  for (size_t r = 0; r < order.size(); ++r)
    wanted[size_t(order[r])] = area[size_t(order[r])] >= o.min_piece_share * total && (o.max_pieces <= 0 || int(r) < o.max_pieces);
  for (size_t k = 0; k < kept.size(); ++k)
    if (wanted[size_t(piece[k])]) out.push_back(index[k]);
  return out;
}

}  // namespace phrenic::mesh
