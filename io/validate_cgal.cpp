// validate(): every fact of io/validate.hpp measured on the triangle soup as stored.
//
// The combinatorial facts are plain, exact code on the stored indices (io/cgal_mesh.hpp); CGAL
// supplies what it does better: exact predicates (zero-area faces are exactly collinear ones,
// triangle/triangle and segment/triangle intersection) and box_self_intersection_d, the
// bounding-box sweep Polygon_mesh_processing::self_intersections runs on. PMP's own
// self_intersections needs a valid Surface_mesh, which a soup is not in general, so the pair test
// below is PMP's (do_faces_intersect) restated on the soup.
//
// Definitions (the ones the report's counts follow):
//  - boundary edge: used by exactly one face; non-manifold edge: by more than two;
//  - non-manifold vertex: its faces split into more than one fan, faces of a fan being joined
//    through edges at that vertex (any edge, so the two ends of a non-manifold edge are not
//    counted again: two tetrahedra sharing an edge give one non-manifold edge, two sharing a
//    vertex one non-manifold vertex);
//  - degenerate face: a repeated index, or three exactly collinear points (zero area);
//  - duplicate face: the same three vertex indices (either orientation) as an earlier face;
//  - duplicate vertex: the same coordinates as an earlier vertex (counted once per extra copy);
//  - isolated vertex: used by no triangle;
//  - components: faces joined through shared edges (a shared vertex alone does not join);
//  - boundary loops: boundary edges walked vertex to vertex (where more than two boundary edges
//    meet at a vertex the split into loops is a choice);
//  - consistently oriented: every manifold edge is run in opposite directions by its two faces;
//  - self-intersection: a pair of faces that meet other than in their shared vertices or edge,
//    told apart by position (identical vertices count as shared); duplicate faces are not
//    counted again, degenerate faces are skipped (both are reported on their own);
//  - volume: when closed, Σ det/6 about the vertex centroid, signed by the stored orientation.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "io/cgal_mesh.hpp"
#include "io/validate.hpp"

namespace phrenic::io {
namespace mesh_detail {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

bool finite(const Eigen::Vector3d& p) {
  return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z());
}

EdgeTable build_edges(const std::vector<Tri>& tris, int nv) {
  std::vector<char> include(tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f) include[f] = usable(tris[f], nv);
  return mesh::edge_table(tris, include);
}

std::vector<int> identical_position_ids(const std::vector<Eigen::Vector3d>& x) {
  const int nv = int(x.size());
  std::vector<int> order;
  order.reserve(nv);
  for (int i = 0; i < nv; ++i)
    if (finite(x[i])) order.push_back(i);
  auto less = [&](int p, int q) {
    for (int k = 0; k < 3; ++k)
      if (x[p][k] != x[q][k]) return x[p][k] < x[q][k];
    return p < q;
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<int> id(nv);
  std::iota(id.begin(), id.end(), 0);
  for (std::size_t i = 1; i < order.size(); ++i) {
    int p = order[i - 1], q = order[i];
    if (x[p] == x[q]) id[q] = id[p];  // sorted by index within a group: id[p] is the lowest
  }
  return id;
}

double faces_volume(const std::vector<Eigen::Vector3d>& x, const std::vector<Tri>& tris,
                    const std::vector<int>& faces) {
  std::vector<Tri> picked;
  picked.reserve(faces.size());
  for (int f : faces) picked.push_back(tris[f]);
  return mesh::signed_volume(x, picked);
}

int compact_vertices(Surface& s, const std::vector<char>& keep) {
  const int nv = int(s.vertices.size());
  std::vector<int> map(nv, -1);
  int n = 0;
  for (int v = 0; v < nv; ++v)
    if (keep[v]) {
      map[v] = n;
      s.vertices[n] = s.vertices[v];
      ++n;
    }
  s.vertices.resize(n);
  for (auto& t : s.triangles)
    for (int& v : t) v = map[v];
  for (auto& l : s.lines)
    for (int& v : l) v = map[v];
  for (auto& a : s.point_data) {
    const int c = a.components;
    for (int v = 0; v < nv; ++v)
      if (map[v] >= 0 && map[v] != v)
        for (int k = 0; k < c; ++k) a.values[std::size_t(map[v]) * c + k] = a.values[std::size_t(v) * c + k];
    a.values.resize(std::size_t(n) * c);
  }
  return nv - n;
}

int remove_unused_vertices(Surface& s) {
  std::vector<char> used(s.vertices.size(), 0);
  for (const auto& t : s.triangles)
    for (int v : t) used[v] = 1;
  for (const auto& l : s.lines)
    for (int v : l) used[v] = 1;
  return compact_vertices(s, used);
}

int keep_faces(Surface& s, const std::vector<char>& keep) {
  const bool regions = s.triangle_region.size() == s.triangles.size();
  std::size_t n = 0;
  for (std::size_t f = 0; f < s.triangles.size(); ++f)
    if (keep[f]) {
      s.triangles[n] = s.triangles[f];
      if (regions) s.triangle_region[n] = s.triangle_region[f];
      ++n;
    }
  const int dropped = int(s.triangles.size() - n);
  s.triangles.resize(n);
  if (regions) s.triangle_region.resize(n);
  return dropped;
}

std::string list(const std::vector<int>& v, int max_listed) {
  std::string out;
  const int n = std::min<int>(int(v.size()), std::max(1, max_listed));
  for (int i = 0; i < n; ++i) out += (i ? ", " : "") + std::to_string(v[i]);
  if (int(v.size()) > n) out += ", ...";
  return out;
}

std::string list_pairs(const std::vector<std::array<int, 2>>& v, int max_listed) {
  std::string out;
  const int n = std::min<int>(int(v.size()), std::max(1, max_listed));
  for (int i = 0; i < n; ++i)
    out += (i ? ", (" : "(") + std::to_string(v[i][0]) + ", " + std::to_string(v[i][1]) + ")";
  if (int(v.size()) > n) out += ", ...";
  return out;
}

std::string plural(long n, const char* one, const char* many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace mesh_detail

namespace {

using namespace mesh_detail;
using K = mesh_detail::K;
using Point = K::Point_3;

Point P(const Eigen::Vector3d& p) { return Point(p.x(), p.y(), p.z()); }

// PMP's do_faces_intersect, on a soup: faces a and b, given by their vertex ids (identical
// positions share an id), meet other than in the vertices or edge they share.
bool faces_intersect(const std::vector<Eigen::Vector3d>& x, const Tri& a, const Tri& b) {
  int shared = 0, ia = -1, ib = -1, ja = -1, jb = -1;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (a[i] == b[j]) {
        if (shared == 0) {
          ia = i;
          ib = j;
        } else {
          ja = i;
          jb = j;
        }
        ++shared;
      }
  const Point a0 = P(x[a[0]]), a1 = P(x[a[1]]), a2 = P(x[a[2]]);
  const Point b0 = P(x[b[0]]), b1 = P(x[b[1]]), b2 = P(x[b[2]]);
  if (shared >= 3) return true;  // coincident faces
  if (shared == 2) {
    // They overlap only when coplanar with their third points on the same side of the edge.
    const Point p = P(x[a[ia]]), q = P(x[a[ja]]);
    const Point r = P(x[a[3 - ia - ja]]), s = P(x[b[3 - ib - jb]]);
    return CGAL::coplanar(p, q, r, s) && CGAL::coplanar_orientation(p, q, r, s) == CGAL::POSITIVE;
  }
  const K::Triangle_3 ta(a0, a1, a2), tb(b0, b1, b2);
  if (shared == 1) {
    // Through the shared vertex: they meet elsewhere when an opposite edge meets the other face.
    const K::Segment_3 sa(P(x[a[(ia + 1) % 3]]), P(x[a[(ia + 2) % 3]]));
    const K::Segment_3 sb(P(x[b[(ib + 1) % 3]]), P(x[b[(ib + 2) % 3]]));
    return CGAL::do_intersect(ta, sb) || CGAL::do_intersect(tb, sa);
  }
  return CGAL::do_intersect(ta, tb);
}

// Pairs (f, g), f < g, of intersecting faces among the usable, finite, non-degenerate ones,
// sorted.
std::vector<std::array<int, 2>> self_intersecting_pairs(const Surface& s,
                                                        const std::vector<char>& candidate,
                                                        const std::vector<int>& pos_id) {
  using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, int>;
  std::vector<Box> boxes;
  for (int f = 0; f < int(s.triangles.size()); ++f) {
    if (!candidate[f]) continue;
    const Tri& t = s.triangles[f];
    CGAL::Bbox_3 b = P(s.vertices[t[0]]).bbox() + P(s.vertices[t[1]]).bbox() +
                     P(s.vertices[t[2]]).bbox();
    boxes.emplace_back(b, f);
  }
  std::vector<std::array<int, 2>> pairs;
  auto callback = [&](const Box& p, const Box& q) {
    const int f = p.info(), g = q.info();
    const Tri& tf = s.triangles[f];
    const Tri& tg = s.triangles[g];
    Tri a{pos_id[tf[0]], pos_id[tf[1]], pos_id[tf[2]]};
    Tri b{pos_id[tg[0]], pos_id[tg[1]], pos_id[tg[2]]};
    Tri sf = tf, sg = tg;
    std::sort(sf.begin(), sf.end());
    std::sort(sg.begin(), sg.end());
    if (sf == sg) return;  // a duplicate face, reported as such
    if (faces_intersect(s.vertices, a, b)) pairs.push_back({std::min(f, g), std::max(f, g)});
  };
  CGAL::box_self_intersection_d(boxes.begin(), boxes.end(), callback);
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace

MeshReport validate(const Surface& s, const ValidateOptions& options) {
  using mesh_detail::list;
  MeshReport r;
  const int nv = int(s.vertices.size());
  const int nf = int(s.triangles.size());
  const int ml = options.max_listed;
  r.vertices = nv;
  r.faces = nf;
  std::vector<std::string> problems;

  // Vertices: non-finite ones, bounding box, absurd coordinates, identical positions.
  std::vector<int> nonfinite, absurd;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (int v = 0; v < nv; ++v) {
    const auto& p = s.vertices[v];
    if (!finite(p)) {
      nonfinite.push_back(v);
      continue;
    }
    if (p.cwiseAbs().maxCoeff() > 1e6) absurd.push_back(v);
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p[k]);
      hi[k] = std::max(hi[k], p[k]);
    }
  }
  r.nonfinite_vertices = int(nonfinite.size());
  const bool any_finite = int(nonfinite.size()) < nv;
  if (any_finite)
    for (int k = 0; k < 3; ++k) {
      r.bbox_mm[k] = lo[k];
      r.bbox_mm[3 + k] = hi[k];
    }
  const std::vector<int> pos_id = identical_position_ids(s.vertices);
  std::vector<std::array<int, 2>> dup_vertices;  // (copy, first)
  for (int v = 0; v < nv; ++v)
    if (pos_id[v] != v) dup_vertices.push_back({v, pos_id[v]});
  r.duplicate_vertices = int(dup_vertices.size());

  // Faces: out of range, collapsed (repeated index), zero area, duplicates.
  std::vector<int> out_of_range, collapsed, zero_area, touches_nonfinite;
  std::vector<char> usable_face(nf, 0), finite_face(nf, 0);
  std::vector<char> used(nv, 0);
  for (int f = 0; f < nf; ++f) {
    const Tri& t = s.triangles[f];
    if (!in_range(t, nv)) {
      out_of_range.push_back(f);
      continue;
    }
    for (int v : t) used[v] = 1;
    if (!usable(t, nv)) {
      collapsed.push_back(f);
      continue;
    }
    usable_face[f] = 1;
    if (!finite(s.vertices[t[0]]) || !finite(s.vertices[t[1]]) || !finite(s.vertices[t[2]])) {
      touches_nonfinite.push_back(f);
      continue;
    }
    finite_face[f] = 1;
    if (CGAL::collinear(P(s.vertices[t[0]]), P(s.vertices[t[1]]), P(s.vertices[t[2]])))
      zero_area.push_back(f);
  }
  r.degenerate_faces = int(collapsed.size() + zero_area.size());
  std::vector<int> isolated;
  for (int v = 0; v < nv; ++v)
    if (!used[v]) isolated.push_back(v);
  r.isolated_vertices = int(isolated.size());

  // (copy, first) pairs for the report; mesh::drop_degenerate_and_duplicate would only remove them
  std::vector<std::array<int, 2>> dup_faces;
  {
    std::vector<std::pair<Tri, int>> keyed;
    for (int f = 0; f < nf; ++f)
      if (usable_face[f]) {
        Tri k = s.triangles[f];
        std::sort(k.begin(), k.end());
        keyed.push_back({k, f});
      }
    std::sort(keyed.begin(), keyed.end());
    std::size_t group = 0;  // first (lowest face) of the current run of equal keys
    for (std::size_t i = 1; i < keyed.size(); ++i) {
      if (keyed[i].first != keyed[group].first)
        group = i;
      else
        dup_faces.push_back({keyed[i].second, keyed[group].second});
    }
    std::sort(dup_faces.begin(), dup_faces.end());
  }
  r.duplicate_faces = int(dup_faces.size());

  // Edges: boundary, non-manifold, orientation disagreements.
  const EdgeTable et = build_edges(s.triangles, nv);
  std::vector<std::array<int, 2>> boundary, nm_edges;
  std::vector<int> nm_edge_faces;
  for (const auto& e : et.edges) {
    if (e.count == 1) boundary.push_back({e.a, e.b});
    if (e.count > 2) {
      nm_edges.push_back({e.a, e.b});
      if (int(nm_edges.size()) <= std::max(1, ml))
        for (int k = 0; k < e.count; ++k) nm_edge_faces.push_back(et.uses[e.first + k].face);
    }
  }
  const std::vector<std::array<int, 2>> disagree = mesh::disagreeing_edges(et);
  std::sort(nm_edge_faces.begin(), nm_edge_faces.end());
  nm_edge_faces.erase(std::unique(nm_edge_faces.begin(), nm_edge_faces.end()), nm_edge_faces.end());
  r.boundary_edges = int(boundary.size());
  r.nonmanifold_edges = int(nm_edges.size());

  // Non-manifold vertices: corners (face, vertex) joined through the edges at that vertex.
  std::vector<int> nm_vertices;
  {
    UnionFind corners(3 * nf);
    for (const auto& e : et.edges)
      for (int k = 1; k < e.count; ++k) {
        const auto& u0 = et.uses[e.first];
        const auto& uk = et.uses[e.first + k];
        // the edge runs from corner c to corner c+1 of its face; match the same vertex
        auto corner_of = [&](const EdgeTable::Use& u, int vertex) {
          const Tri& t = s.triangles[u.face];
          return 3 * u.face + (t[u.corner] == vertex ? u.corner : (u.corner + 1) % 3);
        };
        corners.unite(corner_of(u0, e.a), corner_of(uk, e.a));
        corners.unite(corner_of(u0, e.b), corner_of(uk, e.b));
      }
    std::vector<int> first_root(nv, -1);
    std::vector<char> flagged(nv, 0);
    for (int f = 0; f < nf; ++f)
      if (usable_face[f])
        for (int c = 0; c < 3; ++c) {
          const int v = s.triangles[f][c];
          const int root = corners.find(3 * f + c);
          if (first_root[v] < 0)
            first_root[v] = root;
          else if (first_root[v] != root && !flagged[v]) {
            flagged[v] = 1;
          }
        }
    for (int v = 0; v < nv; ++v)
      if (flagged[v]) nm_vertices.push_back(v);
  }
  r.nonmanifold_vertices = int(nm_vertices.size());
  r.manifold = r.nonmanifold_edges == 0 && r.nonmanifold_vertices == 0;

  // Components through shared edges.
  std::vector<int> comp_sizes;
  mesh::triangle_components(et, nf, &comp_sizes);
  r.components = int(comp_sizes.size());
  r.component_faces = comp_sizes;
  r.boundary_loops = mesh::count_boundary_loops(et);

  // Orientation: which faces to flip so that the manifold edges agree. mesh::orient_consistently
  // on the usable faces keeps each patch's first face; the report flips the smaller side instead.
  std::vector<int> to_flip;
  bool orientable = true;
  {
    std::vector<int> ids;
    std::vector<Tri> oriented;
    for (int f = 0; f < nf; ++f)
      if (usable_face[f]) {
        ids.push_back(f);
        oriented.push_back(s.triangles[f]);
      }
    orientable = mesh::orient_consistently(oriented);
    const std::vector<int> patch = mesh::manifold_patches(et, nf);
    std::vector<char> flipped(nf, 0);
    std::vector<long> ones(nf, 0), size(nf, 0);
    for (std::size_t i = 0; i < ids.size(); ++i) {
      const int f = ids[i];
      flipped[f] = oriented[i] != s.triangles[f];
      ones[patch[f]] += flipped[f];
      size[patch[f]]++;
    }
    for (int f : ids) {
      const long n_flipped = ones[patch[f]];
      const int minority = 2 * n_flipped > size[patch[f]] ? 0 : 1;
      if (flipped[f] == minority && n_flipped > 0) to_flip.push_back(f);
    }
  }
  r.consistently_oriented = disagree.empty() && r.faces > 0;

  // Geometry: area, and the volume when closed.
  int n_usable = 0;
  for (int f = 0; f < nf; ++f)
    if (usable_face[f]) {
      ++n_usable;
      if (finite_face[f]) {
        const Tri& t = s.triangles[f];
        r.area_mm2 +=
            0.5 * (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).norm();
      }
    }
  r.closed = n_usable > 0 && r.boundary_edges == 0;
  if (r.closed && touches_nonfinite.empty()) {
    std::vector<int> faces;
    for (int f = 0; f < nf; ++f)
      if (usable_face[f]) faces.push_back(f);
    r.volume_mm3 = faces_volume(s.vertices, s.triangles, faces);
  }
  r.outward = r.closed && r.consistently_oriented && r.volume_mm3 > 0;

  // Self-intersections.
  std::vector<std::array<int, 2>> crossing;
  if (options.self_intersections) {
    std::vector<char> candidate(nf, 0);
    for (int f = 0; f < nf; ++f) candidate[f] = finite_face[f];
    for (int f : zero_area) candidate[f] = 0;
    crossing = self_intersecting_pairs(s, candidate, pos_id);
    r.self_intersections = int(crossing.size());
    r.intersecting_faces = crossing;
  }

  // Problems, one line each with counts and the first indices.
  if (nf == 0) problems.push_back("no faces");
  if (!nonfinite.empty())
    problems.push_back(plural(long(nonfinite.size()), "non-finite vertex", "non-finite vertices") +
                       " (NaN or infinite coordinates), e.g. vertices " + list(nonfinite, ml) +
                       (touches_nonfinite.empty()
                            ? std::string()
                            : "; used by " + plural(long(touches_nonfinite.size()), "face", "faces") +
                                  ", e.g. " + list(touches_nonfinite, ml)));
  if (!out_of_range.empty())
    problems.push_back(plural(long(out_of_range.size()), "face refers", "faces refer") +
                       " to vertices out of range [0, " + std::to_string(nv) + "), e.g. faces " +
                       list(out_of_range, ml));
  if (r.degenerate_faces > 0) {
    std::vector<int> all = collapsed;
    all.insert(all.end(), zero_area.begin(), zero_area.end());
    std::sort(all.begin(), all.end());
    problems.push_back(plural(r.degenerate_faces, "degenerate face", "degenerate faces") + " (" +
                       std::to_string(collapsed.size()) + " with a repeated vertex, " +
                       std::to_string(zero_area.size()) + " of zero area), e.g. faces " +
                       list(all, ml));
  }
  if (!dup_faces.empty()) {
    std::string eg;
    for (int i = 0; i < std::min<int>(int(dup_faces.size()), std::max(1, ml)); ++i)
      eg += (i ? ", " : "") + std::to_string(dup_faces[i][0]) + " = " + std::to_string(dup_faces[i][1]);
    if (int(dup_faces.size()) > std::max(1, ml)) eg += ", ...";
    problems.push_back(plural(long(dup_faces.size()), "duplicate face", "duplicate faces") +
                       " (the same three vertices as an earlier face), e.g. faces " + eg);
  }
  if (!dup_vertices.empty()) {
    std::string eg;
    for (int i = 0; i < std::min<int>(int(dup_vertices.size()), std::max(1, ml)); ++i)
      eg += (i ? ", " : "") + std::to_string(dup_vertices[i][0]) + " = " +
            std::to_string(dup_vertices[i][1]);
    if (int(dup_vertices.size()) > std::max(1, ml)) eg += ", ...";
    problems.push_back(plural(long(dup_vertices.size()), "duplicate vertex", "duplicate vertices") +
                       " (identical coordinates to an earlier vertex; weld them), e.g. vertices " + eg);
  }
  if (!isolated.empty())
    problems.push_back(plural(long(isolated.size()), "isolated vertex", "isolated vertices") +
                       " (used by no triangle), e.g. vertices " + list(isolated, ml));
  if (!nm_edges.empty())
    problems.push_back(plural(long(nm_edges.size()), "non-manifold edge", "non-manifold edges") +
                       " (more than two faces), e.g. " + list_pairs(nm_edges, ml) + "; faces " +
                       list(nm_edge_faces, ml));
  if (!nm_vertices.empty())
    problems.push_back(plural(long(nm_vertices.size()), "non-manifold vertex", "non-manifold vertices") +
                       " (faces around it in separate fans), e.g. vertices " + list(nm_vertices, ml));
  if (!boundary.empty())
    problems.push_back("open: " + plural(r.boundary_edges, "boundary edge", "boundary edges") +
                       " in " + plural(r.boundary_loops, "loop", "loops") + ", e.g. " +
                       list_pairs(boundary, ml));
  if (r.components > 1)
    problems.push_back(std::to_string(r.components) +
                       " components (joined by shared edges), faces in each: " +
                       list(comp_sizes, ml));
  if (!disagree.empty()) {
    std::string fix = orientable ? "; flipping " + plural(long(to_flip.size()), "face", "faces") +
                                       " fixes it, e.g. faces " + list(to_flip, ml)
                                 : "; no choice of face orientations fixes it (non-orientable)";
    problems.push_back("not consistently oriented: " +
                       plural(long(disagree.size()), "edge is", "edges are") +
                       " run the same way by both faces, e.g. " + list_pairs(disagree, ml) + fix);
  }
  if (r.closed && r.consistently_oriented && r.volume_mm3 < 0)
    problems.push_back("oriented inward: closed with volume " + fmt(r.volume_mm3) +
                       " mm^3 (flip every face)");
  if (!crossing.empty())
    problems.push_back(plural(long(crossing.size()), "pair", "pairs") +
                       " of intersecting faces, e.g. faces " + list_pairs(crossing, ml));
  r.problems = std::move(problems);

  // Warnings: units, absurd coordinates.
  if (any_finite) {
    const double extent =
        std::max({r.bbox_mm[3] - r.bbox_mm[0], r.bbox_mm[4] - r.bbox_mm[1], r.bbox_mm[5] - r.bbox_mm[2]});
    if (extent < 2 && r.faces > 0)
      r.warnings.push_back("extent " + fmt(extent) +
                           " (largest bounding-box side): metres, not mm? (a diaphragm spans about "
                           "100-400 mm; repair with scale 1000)");
    else if (extent > 5000)
      r.warnings.push_back("extent " + fmt(extent) +
                           " (largest bounding-box side): micrometres or voxel units, not mm? (a "
                           "diaphragm spans about 100-400 mm)");
  }
  if (!absurd.empty())
    r.warnings.push_back(plural(long(absurd.size()), "vertex has", "vertices have") +
                         " a coordinate beyond 1e6 in absolute value, e.g. vertices " + list(absurd, ml));
  if (!options.self_intersections) r.warnings.push_back("self-intersections not checked");
  return r;
}

}  // namespace phrenic::io
