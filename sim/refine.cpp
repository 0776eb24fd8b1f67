#include "sim/refine.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "sim/geometry.hpp"

namespace phrenic::sim {

namespace {

using Key = std::array<int, 3>;
Key sorted(Tri t) {
  std::sort(t.begin(), t.end());
  return t;
}

// What the smooth rules need of one level's mesh (all components together).
struct Smoothing {
  const std::vector<Vec3>& x;
  std::set<Edge> feature;                       // boundary, non-manifold, between components, polylines
  std::vector<std::vector<int>> curve;          // each particle's neighbours along feature edges
  std::vector<std::vector<int>> ring;           // the closed, ordered one-ring of a smooth particle, else empty

  Smoothing(const std::vector<Vec3>& positions, const std::vector<GeometrySpec::Component>& components)
      : x(positions), curve(positions.size()), ring(positions.size()) {
    // each distinct triangle, with the set of components it belongs to
    std::map<Key, std::vector<int>> member;
    std::map<Key, Tri> first;
    std::set<Edge> segments;
    for (size_t c = 0; c < components.size(); ++c) {
      for (const Tri& t : components[c].triangles) {
        if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
        auto& m = member[sorted(t)];
        if (m.empty() || m.back() != int(c)) m.push_back(int(c));
        first.emplace(sorted(t), t);
      }
      for (const auto& e : components[c].segments)
        if (e[0] != e[1]) segments.insert(mesh::make_edge(e[0], e[1]));
    }
    std::vector<Tri> tris;
    // per edge, the components of its triangles (not mesh::edge_table: refinement's feature test needs them)
    std::map<Edge, std::vector<const std::vector<int>*>> across;
    for (const auto& [key, t] : first) {
      tris.push_back(t);
      for (int k = 0; k < 3; ++k) across[mesh::make_edge(t[k], t[(k + 1) % 3])].push_back(&member[key]);
    }
    for (const auto& [e, sides] : across)
      if (sides.size() != 2 || *sides[0] != *sides[1]) feature.insert(e);
    feature.insert(segments.begin(), segments.end());
    for (const auto& [a, b] : feature) {
      curve[a].push_back(b);
      curve[b].push_back(a);
    }
    // smooth particles: a closed fan with no feature edge
    mesh::orient_consistently(tris);
    const Neighbourhoods nb = one_rings(int(x.size()), tris, {});
    std::vector<int> incident(x.size(), 0);
    for (const Tri& t : tris)
      for (int p : t) ++incident[p];
    for (size_t p = 0; p < x.size(); ++p) {
      const int begin = nb.offset[p], count = nb.offset[p + 1] - begin;
      if (!nb.ordered[p] || !curve[p].empty() || count < 3 || incident[p] != count) continue;
      ring[p].assign(nb.neighbours.begin() + begin, nb.neighbours.begin() + begin + count);
    }
  }

  // The curve's next particle beyond v, coming from `from`; −1 at a corner: an end of the curve,
  // a branch (not exactly two feature edges) or a turn of more than 60°.
  int beyond(int v, int from) const {
    if (curve[v].size() != 2) return -1;
    const int next = curve[v][0] == from ? curve[v][1] : curve[v][0];
    const Vec3 in = (x[v] - x[from]).normalized(), out = (x[next] - x[v]).normalized();
    return in.dot(out) >= 0.5 ? next : -1;
  }

  // The interpolating 4-point rule along a feature curve (9/16, −1/16); the 3-point rule beside
  // a corner (3/8 at the corner, 3/4, −1/8), the midpoint between two corners.
  Vec3 along_curve(int a, int b) const {
    const int pa = beyond(a, b), pb = beyond(b, a);
    if (pa >= 0 && pb >= 0) return 9.0 / 16 * (x[a] + x[b]) - 1.0 / 16 * (x[pa] + x[pb]);
    if (pb >= 0) return 0.375 * x[a] + 0.75 * x[b] - 0.125 * x[pb];
    if (pa >= 0) return 0.375 * x[b] + 0.75 * x[a] - 0.125 * x[pa];
    return 0.5 * (x[a] + x[b]);
  }

  // v's ring, starting at neighbour `other`.
  std::vector<int> ring_from(int v, int other) const {
    std::vector<int> r = ring[v];
    std::rotate(r.begin(), std::find(r.begin(), r.end(), other), r.end());
    return r;
  }

  // The modified butterfly's rule at one end v of edge (v, other) (Zorin, Schröder & Sweldens 1996).
  Vec3 from_ring(int v, int other) const {
    const std::vector<int> r = ring_from(v, other);
    const int k = int(r.size());
    Vec3 p = 0.75 * x[v];
    for (int j = 0; j < k; ++j) {
      double s;
      if (k == 3) s = j == 0 ? 5.0 / 12 : -1.0 / 12;
      else if (k == 4) s = j == 0 ? 3.0 / 8 : j == 2 ? -1.0 / 8 : 0.0;
      else s = (0.25 + std::cos(2 * M_PI * j / k) + 0.5 * std::cos(4 * M_PI * j / k)) / k;
      p += s * x[r[j]];
    }
    return p;
  }

  // The new particle on edge (a, b).
  Vec3 midpoint(int a, int b) const {
    if (feature.count(mesh::make_edge(a, b))) return along_curve(a, b);
    const bool sa = !ring[a].empty(), sb = !ring[b].empty();
    if (sa && sb && ring[a].size() == 6 && ring[b].size() == 6) {
      // both regular: the 8-point butterfly
      const std::vector<int> ra = ring_from(a, b), rb = ring_from(b, a);
      return 0.5 * (x[a] + x[b]) + 0.125 * (x[ra[1]] + x[ra[5]]) -
             0.0625 * (x[ra[2]] + x[ra[4]] + x[rb[2]] + x[rb[4]]);
    }
    if (sa && sb && ring[a].size() != 6 && ring[b].size() != 6) return 0.5 * (from_ring(a, b) + from_ring(b, a));
    if (sa && (!sb || ring[a].size() != 6)) return from_ring(a, b);
    if (sb) return from_ring(b, a);
    return 0.5 * (x[a] + x[b]);
  }
};

std::array<int, 2> key(int a, int b) { return a < b ? std::array<int, 2>{a, b} : std::array<int, 2>{b, a}; }

// Each new edge's source edge, from the level before: a triangle (a, b, c) with edge midpoints
// ab, bc, ca has the halves of its edges and three midlines, (ab, bc) ∥ (c, a), (bc, ca) ∥ (a, b),
// (ca, ab) ∥ (b, c); a segment has its two halves.
void trace_edges(const std::vector<GeometrySpec::Component>& coarse, const std::vector<std::array<int, 2>>& parents,
                 int first_new, std::map<std::array<int, 2>, std::array<int, 2>>& source) {
  std::map<std::array<int, 2>, int> midpoint;
  for (size_t i = 0; i < parents.size(); ++i) midpoint[key(parents[i][0], parents[i][1])] = first_new + int(i);
  const std::map<std::array<int, 2>, std::array<int, 2>> before = source;
  auto root = [&](int a, int b) {
    const auto it = before.find(key(a, b));
    return it == before.end() ? key(a, b) : it->second;
  };
  auto link = [&](int a, int b, int u, int v) { source[key(a, b)] = root(u, v); };
  for (const auto& c : coarse) {
    for (const Tri& t : c.triangles) {
      if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
      const int ab = midpoint.at(key(t[0], t[1])), bc = midpoint.at(key(t[1], t[2])), ca = midpoint.at(key(t[2], t[0]));
      link(t[0], ab, t[0], t[1]);
      link(ab, t[1], t[0], t[1]);
      link(t[1], bc, t[1], t[2]);
      link(bc, t[2], t[1], t[2]);
      link(t[2], ca, t[2], t[0]);
      link(ca, t[0], t[2], t[0]);
      link(ab, bc, t[2], t[0]);
      link(bc, ca, t[0], t[1]);
      link(ca, ab, t[1], t[2]);
    }
    for (const auto& e : c.segments) {
      if (e[0] == e[1]) continue;
      const int m = midpoint.at(key(e[0], e[1]));
      link(e[0], m, e[0], e[1]);
      link(m, e[1], e[0], e[1]);
    }
  }
  // the coarse edges themselves are no longer edges
  for (const auto& [k, v] : midpoint) source.erase(k);
}

}  // namespace

double refine_geometry(GeometrySpec& g, int levels) {
  if (levels <= 0 || g.positions.empty()) return 1;
  const size_t n0 = g.positions.size();
  if (g.parents.size() < n0) g.parents.resize(n0, {-1, -1});
  double total = 0;
  for (double m : g.masses) total += std::isfinite(m) ? m : 0;
  int next_id = *std::max_element(g.ids.begin(), g.ids.end()) + 1;
  for (int level = 0; level < levels; ++level) {
    std::vector<std::vector<Tri>*> surfaces;
    std::vector<std::vector<std::array<int, 2>>*> polylines;
    for (auto& c : g.components) {
      surfaces.push_back(&c.triangles);
      polylines.push_back(&c.segments);
    }
    std::vector<std::array<int, 2>> parents;
    const size_t before = g.positions.size();
    const std::vector<Vec3> coarse = g.positions;
    const Smoothing smooth(coarse, g.components);
    std::vector<GeometrySpec::Component> coarse_components = g.components;
    subdivide(g.positions, surfaces, polylines, parents);
    trace_edges(coarse_components, parents, int(before), g.source_edge);
    // the new particles on the smooth surface the coarse one interpolates, not on its chords
    for (size_t i = 0; i < parents.size(); ++i) g.positions[before + i] = smooth.midpoint(parents[i][0], parents[i][1]);
    for (const auto& edge : parents) {
      g.ids.push_back(next_id++);
      g.masses.push_back(0.5 * (g.masses[edge[0]] + g.masses[edge[1]]));
      g.parents.push_back(edge);
    }
    // A component gains the new particles on its own triangles and segments.
    for (auto& c : g.components) {
      std::set<int> members(c.particles.begin(), c.particles.end());
      for (const auto& t : c.triangles) members.insert(t.begin(), t.end());
      for (const auto& e : c.segments) members.insert(e.begin(), e.end());
      c.particles.assign(members.begin(), members.end());
    }
  }
  double refined_total = 0;
  for (double m : g.masses) refined_total += std::isfinite(m) ? m : 0;
  const double scale = refined_total > 0 ? total / refined_total : 1;
  for (double& m : g.masses) m *= scale;
  return double(n0) / double(g.positions.size());
}

void close_over_parents(const GeometrySpec& g, std::vector<char>& picked) {
  // Parents always come before the particle they make, so one pass in index order suffices.
  for (size_t p = 0; p < g.parents.size() && p < picked.size(); ++p) {
    const auto& [a, b] = g.parents[p];
    if (a >= 0 && picked[a] && picked[b]) picked[p] = 1;
  }
}

}  // namespace phrenic::sim
