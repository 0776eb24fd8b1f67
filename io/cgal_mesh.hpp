// Internal to the phrenic_mesh library (io/validate_cgal.cpp, io/repair_cgal.cpp); not installed,
// not included by any public header. The combinatorial facts of a triangle soup, computed exactly
// in plain code on the stored indices (a soup may be non-manifold, inconsistently oriented and
// hold duplicates, which a CGAL::Surface_mesh cannot always represent), plus the small helpers
// both translation units share. CGAL itself is included by the .cpp files only.
//
// Conventions used throughout:
//  - a face is *usable* when its three indices are in range and distinct; faces with a repeated
//    index ("collapsed") or an out-of-range one take no part in the edge-based facts (edges,
//    boundary, manifoldness, orientation, components, volume);
//  - vertices are told apart by index, as stored; "identical" vertices (equal coordinates, compared
//    with ==, so -0 equals +0; never a non-finite one) are reported, and welded only on request.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "io/surface.hpp"

namespace phrenic::io::mesh_detail {

using Tri = std::array<int, 3>;

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n);
  int find(int i);
  void unite(int a, int b);  // the smaller root becomes the root (deterministic, lowest index)
};

inline bool in_range(const Tri& t, int nv) {
  return t[0] >= 0 && t[1] >= 0 && t[2] >= 0 && t[0] < nv && t[1] < nv && t[2] < nv;
}
inline bool usable(const Tri& t, int nv) {
  return in_range(t, nv) && t[0] != t[1] && t[1] != t[2] && t[0] != t[2];
}

// Undirected edges of the usable faces, each with the faces that use it.
struct EdgeTable {
  struct Use {
    int face;
    int corner;    // position (0..2) in the face of the edge's start: the face runs t[c] → t[c+1]
    bool forward;  // the face runs a → b
  };
  struct Edge {
    int a, b;           // a < b
    int first, count;   // uses[first .. first + count)
  };
  std::vector<Edge> edges;  // sorted by (a, b)
  std::vector<Use> uses;
};
EdgeTable build_edges(const std::vector<Tri>& tris, int nv);

// Component (joined through shared edges) of every face, -1 for unusable faces. Components are
// numbered by decreasing face count (ties: the one holding the lowest face first); `sizes` gets
// the face count of each.
std::vector<int> face_components(const std::vector<Tri>& tris, int nv, const EdgeTable& et,
                                 std::vector<int>* sizes);

// Orientation patches: faces joined through manifold edges (exactly two uses), -1 for unusable.
std::vector<int> manifold_patches(const std::vector<Tri>& tris, int nv, const EdgeTable& et);

// For every vertex, the lowest index of a vertex at the identical position (itself when unique;
// non-finite vertices are always themselves).
std::vector<int> identical_position_ids(const std::vector<Eigen::Vector3d>& x);

bool finite(const Eigen::Vector3d& p);

// Signed volume enclosed by the faces (by their orientation), summed about the centroid of their
// vertices (each vertex once) rather than the origin, so that far-away coordinates cost no digits.
double signed_volume(const std::vector<Eigen::Vector3d>& x, const std::vector<Tri>& tris,
                     const std::vector<int>& faces);

// Keeps the vertices with keep[v] (their order kept) and remaps triangles, lines and point data;
// every triangle and line must use kept vertices only. Returns the number removed.
int compact_vertices(Surface& s, const std::vector<char>& keep);
// Removes the vertices no triangle or line uses. Returns the number removed.
int remove_unused_vertices(Surface& s);
// Keeps the faces with keep[f] (their order kept) and their regions. Returns the number dropped.
int keep_faces(Surface& s, const std::vector<char>& keep);

// "7, 8, 9" — the first max_listed numbers, then ", ..." when there are more.
std::string list(const std::vector<int>& v, int max_listed);
// "(12, 40), (40, 41)"
std::string list_pairs(const std::vector<std::array<int, 2>>& v, int max_listed);
std::string plural(long n, const char* one, const char* many);
std::string fmt(double v);  // %.6g

}  // namespace phrenic::io::mesh_detail
