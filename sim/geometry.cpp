#include "sim/geometry.hpp"

#include <algorithm>
#include <map>
#include <set>

namespace phrenic::sim {

Neighbourhoods one_rings(int n, const std::vector<Tri>& tris,
                         const std::vector<std::array<int, 2>>& segments) {
  // For each particle, the opposite edges (a→b) of its incident triangles, in triangle order.
  std::vector<std::vector<std::array<int, 2>>> fan(n);
  for (const Tri& t : tris)
    for (int k = 0; k < 3; ++k) fan[t[k]].push_back({t[(k + 1) % 3], t[(k + 2) % 3]});
  std::vector<std::vector<int>> extra(n);
  for (const auto& s : segments) {
    extra[s[0]].push_back(s[1]);
    extra[s[1]].push_back(s[0]);
  }

  Neighbourhoods nb;
  nb.offset.assign(n + 1, 0);
  nb.ordered.assign(n, 0);
  for (int p = 0; p < n; ++p) {
    std::vector<int> ring;
    const auto& edges = fan[p];
    // Chain the opposite edges a→b, b→c, ...; start at an edge whose start no edge ends at
    // (the particle is on a boundary), else anywhere (an interior fan). The chain is good when
    // it visits every neighbour once; otherwise (non-manifold or inconsistently oriented fan)
    // the neighbours are taken in increasing index order.
    std::set<int> all;
    for (const auto& e : edges) all.insert({e[0], e[1]});
    bool chained = !edges.empty();
    std::map<int, int> next;
    std::set<int> ends;
    for (const auto& e : edges) {
      if (next.count(e[0])) chained = false;
      next[e[0]] = e[1];
      ends.insert(e[1]);
    }
    if (chained) {
      int v = edges.front()[0];
      for (const auto& e : edges)
        if (!ends.count(e[0])) {
          v = e[0];
          break;
        }
      std::set<int> seen;
      while (seen.insert(v).second) {
        ring.push_back(v);
        auto it = next.find(v);
        if (it == next.end()) break;
        v = it->second;
      }
      chained = ring.size() == all.size();
    }
    if (!chained) ring.assign(all.begin(), all.end());
    for (int q : extra[p])
      if (std::find(ring.begin(), ring.end(), q) == ring.end()) ring.push_back(q);
    nb.ordered[p] = chained ? 1 : 0;
    nb.offset[p + 1] = nb.offset[p] + static_cast<int>(ring.size());
    nb.neighbours.insert(nb.neighbours.end(), ring.begin(), ring.end());
  }
  return nb;
}

void subdivide(std::vector<Vec3>& x, std::vector<std::vector<Tri>*> surfaces,
               std::vector<std::vector<std::array<int, 2>>*> polylines,
               std::vector<std::array<int, 2>>& parents) {
  std::map<Edge, int> midpoint;
  auto mid = [&](int a, int b) {
    const Edge e = mesh::make_edge(a, b);
    auto it = midpoint.find(e);
    if (it != midpoint.end()) return it->second;
    const int m = static_cast<int>(x.size());
    x.push_back(0.5 * (x[e.first] + x[e.second]));
    parents.push_back({e.first, e.second});
    midpoint.emplace(e, m);
    return m;
  };
  for (auto* tris : surfaces) {
    std::vector<Tri> fine;
    fine.reserve(tris->size() * 4);
    for (const Tri& t : *tris) {
      const int ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
      fine.push_back({t[0], ab, ca});
      fine.push_back({ab, t[1], bc});
      fine.push_back({ca, bc, t[2]});
      fine.push_back({ab, bc, ca});
    }
    *tris = std::move(fine);
  }
  for (auto* segs : polylines) {
    std::vector<std::array<int, 2>> fine;
    for (const auto& s : *segs) {
      const int m = mid(s[0], s[1]);
      fine.push_back({s[0], m});
      fine.push_back({m, s[1]});
    }
    *segs = std::move(fine);
  }
}

}  // namespace phrenic::sim
