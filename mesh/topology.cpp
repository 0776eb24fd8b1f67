#include "mesh/topology.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <set>

namespace phrenic::mesh {

// ---- disjoint sets and the edge table --------------------------------------------------------

UnionFind::UnionFind(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }

int UnionFind::find(int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

void UnionFind::unite(int a, int b) {
  a = find(a);
  b = find(b);
  if (a == b) return;
  if (a < b)
    parent[b] = a;
  else
    parent[a] = b;
}

EdgeTable edge_table(const std::vector<Tri>& tris, const std::vector<char>& include) {
  struct Item {
    int a, b, face, corner;
    bool forward;
  };
  std::vector<Item> items;
  items.reserve(tris.size() * 3);
  for (int f = 0; f < int(tris.size()); ++f) {
    if (!include.empty() && !include[f]) continue;
    const Tri& t = tris[f];
    for (int c = 0; c < 3; ++c) {
      const int u = t[c], v = t[(c + 1) % 3];
      items.push_back({std::min(u, v), std::max(u, v), f, c, u < v});
    }
  }
  std::sort(items.begin(), items.end(), [](const Item& p, const Item& q) {
    if (p.a != q.a) return p.a < q.a;
    if (p.b != q.b) return p.b < q.b;
    if (p.face != q.face) return p.face < q.face;
    return p.corner < q.corner;
  });
  EdgeTable et;
  et.uses.reserve(items.size());
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i == 0 || items[i].a != items[i - 1].a || items[i].b != items[i - 1].b)
      et.edges.push_back({items[i].a, items[i].b, int(i), 0});
    et.edges.back().count++;
    et.uses.push_back({items[i].face, items[i].corner, items[i].forward});
  }
  return et;
}

int find_edge(const EdgeTable& et, int a, int b) {
  const Edge key = make_edge(a, b);
  const auto less = [](const EdgeTable::Edge& e, const Edge& k) { return e.a != k.first ? e.a < k.first : e.b < k.second; };
  const auto it = std::lower_bound(et.edges.begin(), et.edges.end(), key, less);
  return it != et.edges.end() && it->a == key.first && it->b == key.second ? int(it - et.edges.begin()) : -1;
}

std::vector<std::pair<Edge, int>> edge_counts(const std::vector<Tri>& tris) {
  const EdgeTable et = edge_table(tris);
  std::vector<std::pair<Edge, int>> out;
  out.reserve(et.edges.size());
  for (const auto& e : et.edges) out.push_back({{e.a, e.b}, e.count});
  return out;
}

// ---- boundary --------------------------------------------------------------------------------

std::vector<std::array<int, 3>> boundary_edges(const std::vector<Tri>& tris) {
  const EdgeTable et = edge_table(tris);
  std::vector<std::array<int, 3>> once;
  for (const auto& e : et.edges)
    if (e.count == 1 && e.a != e.b) once.push_back({e.a, e.b, et.uses[e.first].face});
  return once;
}

bool boundary_loops(const std::vector<Tri>& tris, std::vector<std::vector<int>>& loops) {
  const EdgeTable et = edge_table(tris);
  // Directed boundary edges a→b as the triangles walk them.
  std::map<int, int> next;
  for (const Tri& t : tris)
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      if (et.edges[find_edge(et, a, b)].count != 1) continue;
      if (next.count(a)) return false;   // two boundary edges leave a: not a simple loop
      next[a] = b;
    }
  loops.clear();
  std::set<int> used;
  for (const auto& [start, unused] : next) {
    if (used.count(start)) continue;
    std::vector<int> loop;
    int v = start;
    while (!used.count(v)) {
      used.insert(v);
      loop.push_back(v);
      auto it = next.find(v);
      if (it == next.end()) return false;
      v = it->second;
    }
    if (v != start) return false;
    loops.push_back(std::move(loop));
  }
  return true;
}

int count_boundary_loops(const EdgeTable& et) {
  std::vector<std::array<int, 2>> boundary;
  int nv = 0;
  for (const auto& e : et.edges)
    if (e.count == 1) {
      boundary.push_back({e.a, e.b});
      nv = std::max(nv, e.b + 1);
    }
  // Boundary edges at each vertex (compressed rows), then walks that take the next unused one.
  const int ne = int(boundary.size());
  std::vector<int> start(nv + 1, 0), adj(2 * ne);
  for (const auto& e : boundary) {
    start[e[0] + 1]++;
    start[e[1] + 1]++;
  }
  for (int v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (int i = 0; i < ne; ++i) {
    adj[fill[boundary[i][0]]++] = i;
    adj[fill[boundary[i][1]]++] = i;
  }
  std::vector<char> done(ne, 0);
  std::vector<int> cursor(start.begin(), start.end() - 1);
  int loops = 0;
  for (int i = 0; i < ne; ++i) {
    if (done[i]) continue;
    ++loops;
    done[i] = 1;
    const int first = boundary[i][0];
    int cur = boundary[i][1];
    while (cur != first) {
      int next = -1;
      while (cursor[cur] < start[cur + 1]) {
        const int e = adj[cursor[cur]++];
        if (!done[e]) {
          next = e;
          break;
        }
      }
      if (next < 0) break;  // an open chain (only where boundary edges meet oddly)
      done[next] = 1;
      cur = boundary[next][0] == cur ? boundary[next][1] : boundary[next][0];
    }
  }
  return loops;
}

// ---- orientation -----------------------------------------------------------------------------

bool consistently_oriented(const std::vector<Tri>& tris) {
  const EdgeTable et = edge_table(tris);
  for (const auto& e : et.edges) {
    if (e.a == e.b) continue;
    int forward = 0, backward = 0;
    for (int k = 0; k < e.count; ++k) (et.uses[e.first + k].forward ? forward : backward)++;
    if (forward > 1 || backward > 1) return false;
  }
  return true;
}

std::vector<std::array<int, 2>> disagreeing_edges(const EdgeTable& et) {
  std::vector<std::array<int, 2>> out;
  for (const auto& e : et.edges)
    if (e.count == 2 && et.uses[e.first].forward == et.uses[e.first + 1].forward) out.push_back({e.a, e.b});
  return out;
}

bool orient_consistently(std::vector<Tri>& tris) {
  // Orientation spreads only across manifold (two-use) edges, depth first from each seed.
  const EdgeTable et = edge_table(tris);

  // Does triangle t use the directed edge a→b?
  auto has_directed = [&](int t, int a, int b) {
    for (int k = 0; k < 3; ++k)
      if (tris[t][k] == a && tris[t][(k + 1) % 3] == b) return true;
    return false;
  };

  std::vector<char> done(tris.size(), 0);
  bool orientable = true;
  for (size_t seed = 0; seed < tris.size(); ++seed) {
    if (done[seed]) continue;
    done[seed] = 1;
    std::vector<int> stack{static_cast<int>(seed)};
    while (!stack.empty()) {
      const int t = stack.back();
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        const int a = tris[t][k], b = tris[t][(k + 1) % 3];
        const EdgeTable::Edge& e = et.edges[find_edge(et, a, b)];
        if (e.count != 2) continue;
        const int u0 = et.uses[e.first].face, u1 = et.uses[e.first + 1].face;
        const int u = u0 == t ? u1 : u0;
        // Agreeing neighbours walk the shared edge in opposite directions.
        const bool agrees = has_directed(u, b, a);
        if (done[u]) {
          if (!agrees) orientable = false;
          continue;
        }
        if (!agrees) std::swap(tris[u][1], tris[u][2]);
        done[u] = 1;
        stack.push_back(u);
      }
    }
  }
  return orientable;
}

// ---- components ------------------------------------------------------------------------------

namespace {
// Which of the n_faces faces have a use in et.
std::vector<char> faces_in(const EdgeTable& et, int n_faces) {
  std::vector<char> in(n_faces, 0);
  for (const auto& u : et.uses) in[u.face] = 1;
  return in;
}
}  // namespace

std::vector<int> triangle_components(const EdgeTable& et, int n_faces, std::vector<int>* sizes) {
  const int nf = n_faces;
  const std::vector<char> in = faces_in(et, nf);
  UnionFind uf(nf);
  for (const auto& e : et.edges)
    for (int k = 1; k < e.count; ++k) uf.unite(et.uses[e.first].face, et.uses[e.first + k].face);
  // Roots are the lowest face of each component; order components by size, then lowest face.
  std::vector<int> count(nf, 0);
  for (int f = 0; f < nf; ++f)
    if (in[f]) count[uf.find(f)]++;
  std::vector<int> roots;
  for (int f = 0; f < nf; ++f)
    if (count[f] > 0) roots.push_back(f);
  std::stable_sort(roots.begin(), roots.end(), [&](int p, int q) { return count[p] > count[q]; });
  std::vector<int> id_of_root(nf, -1);
  if (sizes) sizes->clear();
  for (int i = 0; i < int(roots.size()); ++i) {
    id_of_root[roots[i]] = i;
    if (sizes) sizes->push_back(count[roots[i]]);
  }
  std::vector<int> comp(nf, -1);
  for (int f = 0; f < nf; ++f)
    if (in[f]) comp[f] = id_of_root[uf.find(f)];
  return comp;
}

std::vector<int> triangle_components(const std::vector<Tri>& tris, std::vector<int>* sizes) {
  return triangle_components(edge_table(tris), int(tris.size()), sizes);
}

std::vector<int> manifold_patches(const EdgeTable& et, int n_faces) {
  const std::vector<char> in = faces_in(et, n_faces);
  UnionFind uf(n_faces);
  for (const auto& e : et.edges)
    if (e.count == 2) uf.unite(et.uses[e.first].face, et.uses[e.first + 1].face);
  std::vector<int> patch(n_faces, -1);
  for (int f = 0; f < n_faces; ++f)
    if (in[f]) patch[f] = uf.find(f);
  return patch;
}

// ---- clean-up --------------------------------------------------------------------------------

int drop_degenerate_and_duplicate(std::vector<Tri>& tris) {
  std::set<Tri> seen;
  std::vector<Tri> kept;
  kept.reserve(tris.size());
  for (const Tri& t : tris) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    Tri key = t;
    std::sort(key.begin(), key.end());
    if (seen.insert(key).second) kept.push_back(t);
  }
  const int dropped = static_cast<int>(tris.size() - kept.size());
  tris = std::move(kept);
  return dropped;
}

// ---- measures --------------------------------------------------------------------------------

double signed_volume(const std::vector<Vec3>& x, const std::vector<Tri>& tris, const Vec3& o) {
  double six_v = 0;
  for (const auto& t : tris) six_v += (x[t[0]] - o).dot((x[t[1]] - o).cross(x[t[2]] - o));
  return six_v / 6;
}

double signed_volume(const std::vector<Vec3>& x, const std::vector<Tri>& tris) {
  std::vector<char> seen(x.size(), 0);
  Vec3 c = Vec3::Zero();
  long n = 0;
  for (const Tri& t : tris)
    for (int v : t)
      if (!seen[v]) {
        seen[v] = 1;
        c += x[v];
        ++n;
      }
  if (n == 0) return 0;
  c /= double(n);
  return signed_volume(x, tris, c);
}

std::vector<Vec3> vertex_normals(const std::vector<Vec3>& x, const std::vector<Tri>& tris) {
  std::vector<Vec3> normals(x.size(), Vec3::Zero());
  for (const Tri& t : tris) {
    const Vec3 n = (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]);
    for (int v : t) normals[v] += n;
  }
  for (auto& n : normals) {
    const double length = n.norm();
    n = length > 0 && std::isfinite(length) ? Vec3(n / length) : Vec3::Zero();
  }
  return normals;
}

}  // namespace phrenic::mesh
