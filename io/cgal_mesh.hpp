// Internal to phrenic_io (io/validate_cgal.cpp, io/repair_cgal.cpp); not installed, not included
// by any public header. The combinatorial facts of a triangle soup come from the mesh core
// (mesh/topology.hpp), computed exactly on the stored indices (a soup may be non-manifold,
// inconsistently oriented and hold duplicates, which a CGAL::Surface_mesh cannot always
// represent); here are io's conventions on top of it and the small helpers both translation units
// share. CGAL itself is included by the .cpp files only.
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
#include "mesh/topology.hpp"

namespace phrenic::io::mesh_detail {

using Tri = std::array<int, 3>;
using mesh::EdgeTable;
using mesh::UnionFind;

inline bool in_range(const Tri& t, int nv) {
  return t[0] >= 0 && t[1] >= 0 && t[2] >= 0 && t[0] < nv && t[1] < nv && t[2] < nv;
}
inline bool usable(const Tri& t, int nv) {
  return in_range(t, nv) && t[0] != t[1] && t[1] != t[2] && t[0] != t[2];
}

// The mesh core's edge table of the usable faces (io's convention, hence not mesh::edge_table alone).
EdgeTable build_edges(const std::vector<Tri>& tris, int nv);

// For every vertex, the lowest index of a vertex at the identical position (itself when unique;
// non-finite vertices are always themselves).
std::vector<int> identical_position_ids(const std::vector<Eigen::Vector3d>& x);

bool finite(const Eigen::Vector3d& p);

// mesh::signed_volume of the faces listed (about the centroid of their vertices, each once).
double faces_volume(const std::vector<Eigen::Vector3d>& x, const std::vector<Tri>& tris,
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
