// repair(): the repairs of io/validate.hpp, in the order of RepairOptions, each reported.
//
//  weld            vertices at identical positions (tolerance 0) or within the tolerance (grid of
//                  cells of that size; clusters are closed transitively, so a chain of vertices
//                  each within tolerance of the next becomes one) are merged into the lowest index
//                  of their cluster, which keeps its position and point data.
//  drop_degenerate faces with a repeated index, a non-finite vertex or exactly zero area
//                  (collinear, an exact CGAL predicate), then duplicates: of faces on the same
//                  three vertices, a pair of opposite orientations cancels (both dropped: together
//                  they bound nothing, and keeping one would leave a dangling face, as in the
//                  welded BodyParts3D diaphragm's zero-thickness fins), and of the copies left the
//                  first is kept. (A surface stored twice, once each way round, therefore vanishes.)
//                  Dropping a zero-area face with three distinct vertices leaves a zero-area slit
//                  (a 3-edge boundary loop) in a closed surface.
//  orient          CGAL::Polygon_mesh_processing::orient_polygon_soup (on a copy; the points it
//                  duplicates at non-manifold vertices are mapped back) decides which faces to
//                  reverse so that neighbours agree across manifold edges. Then, per component
//                  (faces joined by shared edges): a closed one is made to enclose a positive volume
//                  (its signed volume about its centroid when it is one orientation patch; when
//                  non-manifold edges split it into several patches, each patch by the parity of
//                  ray crossings, with an AABB tree, cast from its largest faces along their
//                  normals); an open one keeps the orientation most of its faces had.
//  keep_largest    components by shared edges, largest face count first (ties: lowest face).
//  fill_holes      boundary loops of at most that many edges are closed with
//                  Polygon_mesh_processing::triangulate_hole (no new vertices, so the vertex arrays
//                  and point data stay as they are; the patch is the minimal-area-like
//                  triangulation of the loop, not a faired surface), on a Surface_mesh built from
//                  the soup (through orient_polygon_soup when the soup is not a polygon mesh).
//                  Only loops of true boundary edges are filled (splitting non-manifold vertices
//                  opens loops that are not holes), and not a loop through every vertex of its
//                  piece (a lone triangle or quad: filling would only double it). The outer rim of an open surface is a loop like
//                  any other. With orient also asked, a surface the filling closed is oriented
//                  outward again afterwards.
//  scale           coordinates multiplied (point data are left as they are).
//  thoracic_face   for a closed sheet (a muscle slab): on a copy welded at identical positions,
//                  without degenerate and duplicate faces, oriented outward as above, keep the faces
//                  whose outward normal n has n · superior > 0, then the largest component.
//                  Limits: it is a per-face normal test, not a visibility test. Faces of the slab's
//                  rim (its thin side wall) that tilt superior are kept, so the border is ragged by
//                  about the slab thickness; parts of the thoracic face that turn to face
//                  inferiorly (steep posterior crura, the lowest costal margin) are lost, and
//                  sheets folded over themselves keep both superior-facing layers until the
//                  largest-component step. When the cleaned copy is not closed, "outward" is the
//                  stored majority orientation and the result says so.
// After every repair that drops faces, vertices no face (or line) uses are removed, the order of
// the others kept, and point data and lines remapped.
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <limits>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <unordered_map>

#include "io/cgal_mesh.hpp"
#include "io/errors.hpp"
#include "io/validate.hpp"
#include "mesh/facing.hpp"

namespace phrenic::io {
namespace {

namespace PMP = CGAL::Polygon_mesh_processing;
using namespace mesh_detail;
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Poly = std::array<std::size_t, 3>;

Point P(const Eigen::Vector3d& p) { return Point(p.x(), p.y(), p.z()); }

bool finite_face(const Surface& s, const Tri& t) {
  return finite(s.vertices[t[0]]) && finite(s.vertices[t[1]]) && finite(s.vertices[t[2]]);
}

Eigen::Vector3d face_normal(const Surface& s, const Tri& t) {  // |n| = 2 area
  return (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]);
}

// Records where orient_polygon_soup puts copies of points (new id → the id it copied).
struct DuplicateVisitor : PMP::Default_orientation_visitor {
  std::vector<std::size_t>* origin;
  void duplicated_vertex(std::size_t old_id, std::size_t new_id) {
    if (origin->size() <= new_id) origin->resize(new_id + 1, std::size_t(-1));
    (*origin)[new_id] = old_id;
  }
};

// Runs orient_polygon_soup on the usable faces; returns, per soup polygon, whether it was reversed,
// and leaves `points`/`polys` as CGAL left them (`origin` maps the added points back).
std::vector<char> cgal_orient(std::vector<Point>& points, std::vector<Poly>& polys,
                              std::vector<std::size_t>& origin) {
  const std::vector<Poly> before = polys;
  const std::size_t n0 = points.size();
  origin.clear();
  DuplicateVisitor visitor;
  visitor.origin = &origin;
  PMP::orient_polygon_soup(points, polys, CGAL::parameters::visitor(visitor));
  auto back = [&](std::size_t id) {
    while (id >= n0) id = origin[id];
    return id;
  };
  std::vector<char> reversed(polys.size(), 0);
  for (std::size_t i = 0; i < polys.size(); ++i) {
    const Poly o{back(polys[i][0]), back(polys[i][1]), back(polys[i][2])};
    const Poly& t = before[i];
    const bool same = (o == t) || (o == Poly{t[1], t[2], t[0]}) || (o == Poly{t[2], t[0], t[1]});
    reversed[i] = !same;
  }
  return reversed;
}

// The surface as a CGAL polygon soup: every vertex (a non-finite one at the origin, so that the
// indices stay the surface's) and the usable faces, with the surface face of each polygon.
struct Soup {
  std::vector<Point> points;
  std::vector<Poly> polys;
  std::vector<int> face_of;  // per polygon, its index in s.triangles
};

Soup polygon_soup(const Surface& s) {
  const int nv = int(s.vertices.size()), nf = int(s.triangles.size());
  Soup soup;
  soup.points.reserve(nv);
  for (const auto& p : s.vertices) soup.points.push_back(finite(p) ? P(p) : Point(0, 0, 0));
  for (int f = 0; f < nf; ++f)
    if (usable(s.triangles[f], nv)) {
      const Tri& t = s.triangles[f];
      soup.polys.push_back({std::size_t(t[0]), std::size_t(t[1]), std::size_t(t[2])});
      soup.face_of.push_back(f);
    }
  return soup;
}

// Face orientations that make the surface consistent, and closed components outward.
struct Orientation {
  std::vector<char> flip;  // per face
  int flipped = 0;
  int closed_components = 0, open_components = 0;
  int disagreeing_edges_left = 0;
};

Orientation orient_faces(const Surface& s) {
  const int nv = int(s.vertices.size()), nf = int(s.triangles.size());
  Orientation out;
  out.flip.assign(nf, 0);
  Soup soup = polygon_soup(s);
  std::vector<std::size_t> origin;
  const std::vector<char> reversed = cgal_orient(soup.points, soup.polys, origin);
  for (std::size_t i = 0; i < soup.polys.size(); ++i) out.flip[soup.face_of[i]] = reversed[i];

  // The soup with CGAL's choice applied, then outward / majority per component.
  std::vector<Tri> tris = s.triangles;
  auto apply = [&](int f) { std::swap(tris[f][1], tris[f][2]); };
  for (int f = 0; f < nf; ++f)
    if (out.flip[f]) apply(f);
  const EdgeTable et = build_edges(tris, nv);
  std::vector<int> sizes;
  const std::vector<int> comp = mesh::triangle_components(et, nf, &sizes);
  const std::vector<int> patch = mesh::manifold_patches(et, nf);
  const int nc = int(sizes.size());
  std::vector<char> comp_open(nc, 0);
  for (const auto& e : et.edges)
    if (e.count == 1) comp_open[comp[et.uses[e.first].face]] = 1;
  std::vector<std::vector<int>> members(nc);
  for (int f = 0; f < nf; ++f)
    if (comp[f] >= 0) members[comp[f]].push_back(f);

  // An AABB tree over the finite, non-degenerate faces, built only if some closed component has
  // several orientation patches.
  using Iter = std::vector<K::Triangle_3>::const_iterator;
  using Prim = CGAL::AABB_triangle_primitive<K, Iter>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Prim>>;
  std::vector<K::Triangle_3> tree_tris;
  std::vector<int> tree_face;
  std::unique_ptr<Tree> tree;
  auto inward_votes = [&](int f) {  // +1 when the normal of f points into the material
    if (!tree) {
      for (int g = 0; g < nf; ++g) {
        const Tri& t = tris[g];
        if (!usable(t, nv) || !finite_face(s, t)) continue;
        K::Triangle_3 tr(P(s.vertices[t[0]]), P(s.vertices[t[1]]), P(s.vertices[t[2]]));
        if (tr.is_degenerate()) continue;
        tree_tris.push_back(tr);
        tree_face.push_back(g);
      }
      tree = std::make_unique<Tree>(tree_tris.begin(), tree_tris.end());
    }
    const Tri& t = tris[f];
    const Eigen::Vector3d c = (s.vertices[t[0]] + s.vertices[t[1]] + s.vertices[t[2]]) / 3;
    const Eigen::Vector3d n = face_normal(s, t).normalized();
    const Eigen::Vector3d e1 = (s.vertices[t[1]] - s.vertices[t[0]]).normalized();
    const Eigen::Vector3d e2 = n.cross(e1);
    int votes = 0;
    const double tilt[3][2] = {{0, 0}, {0.13, 0.07}, {-0.05, 0.11}};
    for (const auto& d : tilt) {
      const Eigen::Vector3d dir = n + d[0] * e1 + d[1] * e2;
      K::Ray_3 ray(P(c), K::Vector_3(dir.x(), dir.y(), dir.z()));
      std::vector<Prim::Id> hits;
      tree->all_intersected_primitives(ray, std::back_inserter(hits));
      int count = 0;
      for (const auto& id : hits)
        if (tree_face[id - tree_tris.cbegin()] != f) ++count;
      votes += (count % 2 == 1) ? 1 : -1;
    }
    return votes;
  };

  for (int c = 0; c < nc; ++c) {
    const auto& m = members[c];
    if (comp_open[c]) {
      ++out.open_components;
      long reversed_here = 0;
      for (int f : m) reversed_here += out.flip[f];
      if (2 * reversed_here > long(m.size()))
        for (int f : m) out.flip[f] = !out.flip[f];  // keep the stored majority orientation
      continue;
    }
    ++out.closed_components;
    std::vector<int> patches;
    for (int f : m) patches.push_back(patch[f]);
    std::sort(patches.begin(), patches.end());
    patches.erase(std::unique(patches.begin(), patches.end()), patches.end());
    bool finite_all = true;
    for (int f : m) finite_all = finite_all && finite_face(s, tris[f]);
    if (!finite_all) continue;
    if (patches.size() == 1) {
      if (faces_volume(s.vertices, tris, m) < 0)
        for (int f : m) out.flip[f] = !out.flip[f];
      continue;
    }
    for (int p : patches) {
      std::vector<std::pair<double, int>> by_area;
      for (int f : m)
        if (patch[f] == p) by_area.push_back({-face_normal(s, tris[f]).norm(), f});
      std::sort(by_area.begin(), by_area.end());
      int votes = 0;
      for (std::size_t i = 0; i < std::min<std::size_t>(5, by_area.size()); ++i)
        if (by_area[i].first < 0) votes += inward_votes(by_area[i].second);
      if (votes > 0)
        for (int f : m)
          if (patch[f] == p) out.flip[f] = !out.flip[f];
    }
  }
  for (int f = 0; f < nf; ++f) out.flipped += out.flip[f];

  // Edges that still disagree (non-manifold cuts, non-orientable patches).
  std::vector<Tri> fin = s.triangles;
  for (int f = 0; f < nf; ++f)
    if (out.flip[f]) std::swap(fin[f][1], fin[f][2]);
  out.disagreeing_edges_left = int(mesh::disagreeing_edges(build_edges(fin, nv)).size());
  return out;
}

// Weld; returns the number of vertices merged away and sets `collapsed` to the faces that now
// repeat an index.
int weld(Surface& s, double tol, int* collapsed) {
  const int nv = int(s.vertices.size());
  std::vector<int> rep;
  if (tol <= 0) {
    rep = identical_position_ids(s.vertices);
  } else {
    UnionFind uf(nv);
    struct Hash {
      std::size_t operator()(const std::array<long long, 3>& k) const {
        return std::size_t(k[0] * 73856093LL ^ k[1] * 19349663LL ^ k[2] * 83492791LL);
      }
    };
    std::unordered_map<std::array<long long, 3>, std::vector<int>, Hash> grid;
    auto cell = [&](const Eigen::Vector3d& p) {
      std::array<long long, 3> k;
      for (int i = 0; i < 3; ++i) k[i] = (long long)std::floor(std::clamp(p[i] / tol, -4e18, 4e18));
      return k;
    };
    for (int v = 0; v < nv; ++v)
      if (finite(s.vertices[v])) grid[cell(s.vertices[v])].push_back(v);
    for (int v = 0; v < nv; ++v) {
      if (!finite(s.vertices[v])) continue;
      const auto k = cell(s.vertices[v]);
      for (long long dx = -1; dx <= 1; ++dx)
        for (long long dy = -1; dy <= 1; ++dy)
          for (long long dz = -1; dz <= 1; ++dz) {
            auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
            if (it == grid.end()) continue;
            for (int w : it->second)
              if (w < v && (s.vertices[w] - s.vertices[v]).norm() <= tol) uf.unite(v, w);
          }
    }
    rep.resize(nv);
    for (int v = 0; v < nv; ++v) rep[v] = uf.find(v);  // the lowest index of the cluster
  }
  int merged = 0;
  for (int v = 0; v < nv; ++v) merged += rep[v] != v;
  *collapsed = 0;
  if (merged == 0) return 0;
  for (auto& t : s.triangles) {
    for (int& v : t) v = rep[v];
    *collapsed += (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]);
  }
  for (auto& l : s.lines)
    for (int& v : l) v = rep[v];
  std::vector<char> keep(nv);
  for (int v = 0; v < nv; ++v) keep[v] = rep[v] == v;
  compact_vertices(s, keep);
  return merged;
}

struct Dropped {
  std::vector<int> repeated, nonfinite, zero_area;  // face indices before dropping
  std::vector<int> duplicate;                        // same orientation as a kept copy
  std::vector<int> cancelled;                        // opposite pairs, both dropped
  int vertices_removed = 0;
};

// Not mesh::drop_degenerate_and_duplicate: repair also drops non-finite and zero-area faces and
// cancels opposite pairs, and reports every face it drops.
Dropped drop_degenerate(Surface& s) {
  const int nv = int(s.vertices.size()), nf = int(s.triangles.size());
  Dropped d;
  std::vector<char> keep(nf, 1);
  std::vector<std::pair<Tri, int>> keyed;
  for (int f = 0; f < nf; ++f) {
    const Tri& t = s.triangles[f];
    if (!usable(t, nv)) {
      d.repeated.push_back(f);
      keep[f] = 0;
    } else if (!finite_face(s, t)) {
      d.nonfinite.push_back(f);
      keep[f] = 0;
    } else if (CGAL::collinear(P(s.vertices[t[0]]), P(s.vertices[t[1]]), P(s.vertices[t[2]]))) {
      d.zero_area.push_back(f);
      keep[f] = 0;
    } else {
      Tri k = t;
      std::sort(k.begin(), k.end());
      keyed.push_back({k, f});
    }
  }
  // Faces on the same three vertices: as a 2-chain they add up to (n+ - n-) times one face, so
  // opposite pairs cancel (both go: together they bound nothing, and keeping one would leave a
  // dangling face) and of the rest one copy, the first, stays.
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t i = 0; i < keyed.size();) {
    std::size_t j = i + 1;
    while (j < keyed.size() && keyed[j].first == keyed[i].first) ++j;
    if (j - i > 1) {
      const Tri& ref = s.triangles[keyed[i].second];
      std::vector<int> plus, minus;  // by orientation relative to the first face of the group
      for (std::size_t k = i; k < j; ++k) {
        const int f = keyed[k].second;
        const Tri& t = s.triangles[f];
        const bool same = t == ref || t == Tri{ref[1], ref[2], ref[0]} || t == Tri{ref[2], ref[0], ref[1]};
        (same ? plus : minus).push_back(f);
      }
      const std::size_t pairs = std::min(plus.size(), minus.size());
      // cancel the last `pairs` of each side, keep the first of the side that remains
      for (std::size_t k = 0; k < pairs; ++k) {
        d.cancelled.push_back(plus[plus.size() - 1 - k]);
        d.cancelled.push_back(minus[minus.size() - 1 - k]);
      }
      std::vector<int>& rest = plus.size() > minus.size() ? plus : minus;
      for (std::size_t k = 1; k + pairs < rest.size(); ++k) d.duplicate.push_back(rest[k]);
    }
    i = j;
  }
  for (int f : d.duplicate) keep[f] = 0;
  for (int f : d.cancelled) keep[f] = 0;
  std::sort(d.cancelled.begin(), d.cancelled.end());
  std::sort(d.duplicate.begin(), d.duplicate.end());
  if (keep_faces(s, keep) > 0) d.vertices_removed = remove_unused_vertices(s);
  return d;
}

std::string removed_note(int n) {
  return n > 0 ? "; removed " + plural(n, "vertex", "vertices") + " no face uses any more" : "";
}

void apply_flips(Surface& s, const std::vector<char>& flip) {
  for (std::size_t f = 0; f < s.triangles.size(); ++f)
    if (flip[f]) std::swap(s.triangles[f][1], s.triangles[f][2]);
}

// Keeps the faces of the n largest components (by shared edges); returns the vertices removed.
int keep_largest_components(Surface& s, int n, int* components, int* kept_faces) {
  const int nv = int(s.vertices.size());
  const EdgeTable et = build_edges(s.triangles, nv);
  std::vector<int> sizes;
  const std::vector<int> comp = mesh::triangle_components(et, int(s.triangles.size()), &sizes);
  *components = int(sizes.size());
  std::vector<char> keep(s.triangles.size(), 0);
  *kept_faces = 0;
  for (std::size_t f = 0; f < s.triangles.size(); ++f)
    if (comp[f] >= 0 && comp[f] < n) {
      keep[f] = 1;
      ++*kept_faces;
    }
  if (keep_faces(s, keep) == 0) return 0;
  return remove_unused_vertices(s);
}

std::string fill_holes(Surface& s, int max_edges) {
  const int nv = int(s.vertices.size()), nf = int(s.triangles.size());
  Soup soup = polygon_soup(s);
  std::vector<char> reversed(soup.polys.size(), 0);
  std::vector<std::size_t> origin;
  const std::size_t n0 = soup.points.size();
  bool through_orient = false;
  if (!PMP::is_polygon_soup_a_polygon_mesh(soup.polys)) {
    reversed = cgal_orient(soup.points, soup.polys, origin);
    through_orient = true;
    if (!PMP::is_polygon_soup_a_polygon_mesh(soup.polys))
      return "fill holes: not done, the surface is not a polygon mesh even after orienting it and "
             "splitting its non-manifold vertices";
  }
  auto back = [&](std::size_t id) {
    while (id >= n0) id = origin[id];
    return int(id);
  };
  Mesh m;
  PMP::polygon_soup_to_polygon_mesh(soup.points, soup.polys, m);
  std::vector<Mesh::Halfedge_index> cycles;
  PMP::extract_boundary_cycles(m, std::back_inserter(cycles));
  const bool regions = s.triangle_region.size() == s.triangles.size();
  int filled = 0, failed = 0, too_long = 0, longest_left = 0, added = 0, filled_edges = 0;
  // Only loops of true boundary edges (one face in the soup as given) are holes; splitting
  // non-manifold vertices on the way to a Surface_mesh opens loops that are not.
  const EdgeTable et = build_edges(s.triangles, nv);
  auto is_boundary = [&](int a, int b) {
    const int e = mesh::find_edge(et, a, b);
    return e >= 0 && et.edges[e].count == 1;
  };
  // Vertices per component: a loop through every vertex of its component is the rim of a sheet
  // with no interior vertex (a lone triangle, a quad); "filling" it would only double the sheet.
  std::vector<int> comp_sizes;
  const std::vector<int> comp = mesh::triangle_components(et, int(s.triangles.size()), &comp_sizes);
  std::vector<int> comp_vertices(comp_sizes.size(), 0);
  {
    std::vector<std::pair<int, int>> cv;
    for (int f = 0; f < nf; ++f)
      if (comp[f] >= 0)
        for (int v : s.triangles[f]) cv.push_back({comp[f], v});
    std::sort(cv.begin(), cv.end());
    cv.erase(std::unique(cv.begin(), cv.end()), cv.end());
    for (const auto& p : cv) comp_vertices[p.first]++;
  }
  int whole_rims = 0;
  for (auto h : cycles) {
    int len = 0;
    bool all_finite = true, real = true;
    for (auto g : CGAL::halfedges_around_face(h, m)) {
      ++len;
      const int a = back(std::size_t(m.source(g))), b = back(std::size_t(m.target(g)));
      all_finite = all_finite && finite(s.vertices[b]);
      real = real && is_boundary(a, b);
    }
    if (!real) continue;
    const std::size_t neighbour_poly = std::size_t(m.face(m.opposite(h)));
    if (len == comp_vertices[comp[soup.face_of[neighbour_poly]]]) {
      ++whole_rims;
      continue;
    }
    if (len > max_edges) {
      ++too_long;
      longest_left = std::max(longest_left, len);
      continue;
    }
    if (!all_finite) {
      ++failed;
      continue;
    }
    const bool flip = neighbour_poly < reversed.size() && reversed[neighbour_poly];
    const int region = regions ? s.triangle_region[soup.face_of[neighbour_poly]] : 0;
    std::vector<Mesh::Face_index> patch;
    PMP::triangulate_hole(m, h, std::back_inserter(patch));
    if (patch.empty()) {
      ++failed;
      continue;
    }
    ++filled;
    filled_edges += len;
    for (auto f : patch) {
      Tri t;
      int k = 0;
      for (auto v : CGAL::vertices_around_face(m.halfedge(f), m)) t[k++] = back(std::size_t(v));
      if (flip) std::swap(t[1], t[2]);
      s.triangles.push_back(t);
      if (regions) s.triangle_region.push_back(region);
      ++added;
    }
  }
  if (filled == 0 && failed == 0) return "";  // loops too long or whole rims: nothing done
  std::string line = "filled " + plural(filled, "hole", "holes") + " (" +
                     plural(filled_edges, "boundary edge", "boundary edges") + ") with " +
                     plural(added, "triangle", "triangles");
  if (too_long > 0)
    line += "; left " + plural(too_long, "loop", "loops") + " longer than " +
            std::to_string(max_edges) + " edges (longest " + std::to_string(longest_left) + ")";
  if (whole_rims > 0)
    line += "; left " + plural(whole_rims, "loop", "loops") +
            " that run through every vertex of their piece (the rim of a sheet with no interior "
            "vertex)";
  if (failed > 0) line += "; " + plural(failed, "hole", "holes") + " could not be triangulated";
  if (through_orient) line += " (built the mesh through orient_polygon_soup)";
  return line;
}

std::string pluralf(const std::vector<int>& v, const char* one, const char* many) {
  return plural(long(v.size()), one, many);
}

}  // namespace

std::vector<std::string> repair(Surface& s, const RepairOptions& o) {
  const int ml = 10;
  std::vector<std::string> lines;
  // Options and the surface's own consistency, before anything changes.
  if (!(std::isfinite(o.weld_tolerance_mm) && o.weld_tolerance_mm >= 0))
    throw std::invalid_argument("repair: weld_tolerance_mm must be finite and >= 0, got " +
                                fmt(o.weld_tolerance_mm));
  if (o.keep_largest < 0)
    throw std::invalid_argument("repair: keep_largest must be >= 0, got " +
                                std::to_string(o.keep_largest));
  if (!(std::isfinite(o.fill_holes_max_edges) && o.fill_holes_max_edges >= 0))
    throw std::invalid_argument("repair: fill_holes_max_edges must be finite and >= 0, got " +
                                fmt(o.fill_holes_max_edges));
  if (!(std::isfinite(o.scale) && o.scale > 0))
    throw std::invalid_argument("repair: scale must be finite and > 0, got " + fmt(o.scale));
  const Eigen::Vector3d sup(o.superior[0], o.superior[1], o.superior[2]);
  if (o.thoracic_face && !(finite(sup) && sup.norm() > 0))
    throw std::invalid_argument("repair: superior must be a finite non-zero direction");
  const int nv0 = int(s.vertices.size());
  for (std::size_t f = 0; f < s.triangles.size(); ++f)
    if (!in_range(s.triangles[f], nv0))
      throw InputError("repair: face " + std::to_string(f) + " refers to a vertex outside [0, " +
                       std::to_string(nv0) + ")");
  for (const auto& l : s.lines)
    if (l[0] < 0 || l[1] < 0 || l[0] >= nv0 || l[1] >= nv0)
      throw InputError("repair: a line refers to a vertex outside [0, " + std::to_string(nv0) + ")");
  for (const auto& a : s.point_data)
    if (a.components < 1 || a.values.size() != std::size_t(nv0) * a.components)
      throw InputError("repair: point data '" + a.name + "' does not hold " +
                       std::to_string(a.components) + " values per vertex");
  if (!s.triangle_region.empty() && s.triangle_region.size() != s.triangles.size())
    throw InputError("repair: triangle_region does not hold one label per triangle");

  if (o.weld) {
    const int before = int(s.vertices.size());
    int collapsed = 0;
    const int merged = weld(s, o.weld_tolerance_mm, &collapsed);
    if (merged > 0)
      lines.push_back("welded " + plural(merged, "vertex", "vertices") +
                      (o.weld_tolerance_mm > 0
                           ? " onto others within " + fmt(o.weld_tolerance_mm) + " mm"
                           : std::string(" onto others at identical positions")) +
                      ": " + std::to_string(before) + " -> " + std::to_string(s.vertices.size()) +
                      " vertices" +
                      (collapsed > 0 ? "; " + plural(collapsed, "face", "faces") +
                                           " now repeat a vertex (drop_degenerate removes them)"
                                     : std::string()));
  }

  if (o.drop_degenerate) {
    const Dropped d = drop_degenerate(s);
    std::vector<int> deg = d.repeated;
    deg.insert(deg.end(), d.nonfinite.begin(), d.nonfinite.end());
    deg.insert(deg.end(), d.zero_area.begin(), d.zero_area.end());
    std::sort(deg.begin(), deg.end());
    const bool dups = !d.duplicate.empty() || !d.cancelled.empty();
    if (!deg.empty())
      lines.push_back("dropped " + pluralf(deg, "degenerate face", "degenerate faces") + " (" +
                      std::to_string(d.repeated.size()) + " with a repeated vertex, " +
                      std::to_string(d.nonfinite.size()) + " with a non-finite vertex, " +
                      std::to_string(d.zero_area.size()) + " of zero area), e.g. faces " +
                      list(deg, ml) + (dups ? "" : removed_note(d.vertices_removed)));
    if (dups) {
      std::string line = "dropped ";
      if (!d.duplicate.empty())
        line += pluralf(d.duplicate, "duplicate face", "duplicate faces") +
                " (the same three vertices, the same way round, as an earlier face), e.g. faces " +
                list(d.duplicate, ml);
      if (!d.duplicate.empty() && !d.cancelled.empty()) line += "; and ";
      if (!d.cancelled.empty())
        line += plural(long(d.cancelled.size() / 2), "pair", "pairs") +
                " of coincident faces of opposite orientation (they cancel), e.g. faces " +
                list(d.cancelled, ml);
      lines.push_back(line + removed_note(d.vertices_removed));
    }
  }

  if (o.orient) {
    const Orientation ori = orient_faces(s);
    apply_flips(s, ori.flip);
    if (ori.flipped > 0) {
      std::vector<int> which;
      for (std::size_t f = 0; f < ori.flip.size(); ++f)
        if (ori.flip[f]) which.push_back(int(f));
      lines.push_back("oriented: flipped " + plural(ori.flipped, "face", "faces") + " of " +
                      std::to_string(s.triangles.size()) + ", e.g. faces " + list(which, ml) +
                      " (neighbours agree; " + plural(ori.closed_components, "closed component", "closed components") +
                      " made outward, " + plural(ori.open_components, "open one", "open ones") +
                      " kept in their majority orientation)" +
                      (ori.disagreeing_edges_left > 0
                           ? "; " + plural(ori.disagreeing_edges_left, "edge", "edges") +
                                 " still disagree (non-manifold or non-orientable)"
                           : std::string()));
    }
  }

  if (o.keep_largest > 0) {
    const int before = int(s.triangles.size());
    int components = 0, kept = 0;
    const int removed = keep_largest_components(s, o.keep_largest, &components, &kept);
    if (components > o.keep_largest || kept < before)
      lines.push_back("kept the " + std::to_string(std::min(o.keep_largest, components)) +
                      " largest of " + plural(components, "component", "components") + " (" +
                      std::to_string(kept) + " of " + std::to_string(before) +
                      " faces; dropped " + std::to_string(before - kept) + ")" + removed_note(removed));
  }

  if (o.fill_holes_max_edges >= 3) {
    const std::size_t before = s.triangles.size();
    std::string line = fill_holes(s, int(std::floor(o.fill_holes_max_edges)));
    if (o.orient && s.triangles.size() > before) {
      // Closing a surface may show it to be inward: orient again, as asked.
      const Orientation ori = orient_faces(s);
      apply_flips(s, ori.flip);
      if (ori.flipped > 0)
        line += "; then flipped " + plural(ori.flipped, "face", "faces") +
                " so that the closed result faces outward";
    }
    if (!line.empty()) lines.push_back(line);
  }

  if (o.scale != 1) {
    for (auto& p : s.vertices) p *= o.scale;
    lines.push_back("scaled coordinates by " + fmt(o.scale));
  }

  if (o.thoracic_face) {
    Surface w = s;
    std::string prep;
    int collapsed = 0;
    const int merged = weld(w, 0, &collapsed);
    if (merged > 0) prep += "welded " + plural(merged, "identical vertex", "identical vertices") + ", ";
    const Dropped d = drop_degenerate(w);
    const int dropped = int(d.repeated.size() + d.nonfinite.size() + d.zero_area.size() +
                            d.duplicate.size() + d.cancelled.size());
    if (dropped > 0) prep += "dropped " + plural(dropped, "degenerate or duplicate face", "degenerate or duplicate faces") + ", ";
    const Orientation ori = orient_faces(w);
    apply_flips(w, ori.flip);
    if (ori.flipped > 0) prep += "flipped " + plural(ori.flipped, "face", "faces") + " to face outward, ";
    const int total = int(w.triangles.size());
    // the faces whose own normal points superior (mesh/facing.hpp with no smoothing, no closing
    // and no visibility test: the per-face rule this repair has always used)
    mesh::FacingOptions per_face;
    per_face.max_angle_deg = 90;
    per_face.smoothing_steps = 0;
    per_face.closing_rings = 0;
    per_face.depth_cells = std::numeric_limits<double>::infinity();
    per_face.min_piece_share = 0;
    std::vector<char> keep(w.triangles.size(), 0);
    const std::vector<int> facing = mesh::facing_triangles(w.vertices, w.triangles, sup, per_face);
    for (int f : facing) keep[std::size_t(f)] = 1;
    const int selected = int(facing.size());
    keep_faces(w, keep);
    remove_unused_vertices(w);
    int components = 0, kept = 0;
    keep_largest_components(w, 1, &components, &kept);
    std::string line = "thoracic face: kept " + std::to_string(kept) + " of " +
                       std::to_string(total) + " faces, those whose outward normal points toward superior (" +
                       fmt(sup.x()) + ", " + fmt(sup.y()) + ", " + fmt(sup.z()) + ") (" +
                       std::to_string(selected) + "), in the largest of " +
                       plural(components, "piece", "pieces") + "; " + std::to_string(s.vertices.size()) +
                       " -> " + std::to_string(w.vertices.size()) + " vertices";
    if (!prep.empty()) line += "; first " + prep.substr(0, prep.size() - 2);
    if (ori.open_components > 0)
      line += "; warning: the surface is not closed (" +
              plural(ori.open_components, "open component", "open components") +
              "), outward taken from its stored majority orientation";
    lines.push_back(line);
    s = std::move(w);
  }
  return lines;
}

}  // namespace phrenic::io
