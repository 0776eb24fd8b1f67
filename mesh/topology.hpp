// The combinatorial facts of a triangle list (edges and their uses, boundaries, orientation,
// components) and the two measures that follow the orientation (signed volume, vertex normals),
// each defined once here for io (validation, repair), sim (the compiler) and registration.
//
// Triangles are index triples into a vertex list, taken as stored: nothing here checks that an
// index is in range (callers that read files filter first, e.g. io's "usable" faces). A side of a
// triangle runs t[c] → t[c+1]; a degenerate triangle's repeated side shows as the edge (a, a).
#pragma once
#include <array>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace phrenic::mesh {

using Tri = std::array<int, 3>;
using Edge = std::pair<int, int>;  // (smaller, larger) vertex index
using Vec3 = Eigen::Vector3d;

inline Edge make_edge(int a, int b) { return a < b ? Edge{a, b} : Edge{b, a}; }

// Disjoint sets over 0..n-1; the smaller root becomes the root, so a set's root is its lowest index.
struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n);
  int find(int i);
  void unite(int a, int b);
};

// Undirected edges of triangles, each with the sides that use it.
struct EdgeTable {
  struct Use {
    int face;
    int corner;    // position (0..2) in the face of the side's start: the face runs t[c] → t[c+1]
    bool forward;  // the face runs a → b
  };
  struct Edge {
    int a, b;          // a <= b
    int first, count;  // uses[first .. first + count), by face then corner
  };
  std::vector<Edge> edges;  // sorted by (a, b)
  std::vector<Use> uses;
};

// The edge table of the faces f with include[f] (every face when `include` is empty).
EdgeTable edge_table(const std::vector<Tri>& tris, const std::vector<char>& include = {});

// Index in et.edges of the edge {a, b}, or -1.
int find_edge(const EdgeTable& et, int a, int b);

// Every edge with the number of triangle sides using it, sorted by edge.
std::vector<std::pair<Edge, int>> edge_counts(const std::vector<Tri>& tris);

// The boundary: edges used by exactly one side, as (low vertex, high vertex, that triangle),
// sorted; degenerate sides (a → a) are not edges.
std::vector<std::array<int, 3>> boundary_edges(const std::vector<Tri>& tris);

// Boundary loops (edges used once) as closed cycles of vertex indices, following the triangles'
// orientation. Returns false when the boundary is not a set of simple loops.
bool boundary_loops(const std::vector<Tri>& tris, std::vector<std::vector<int>>& loops);

// The number of boundary loops (edges of one use in `et`) walked vertex to vertex regardless of
// direction; tolerant where boundary edges meet oddly (where more than two meet at a vertex the
// split into loops is a choice), unlike boundary_loops.
int count_boundary_loops(const EdgeTable& et);

// Whether no directed side (a → b, a != b) is used twice: neighbours agree across every edge and
// no edge has three or more triangles, so normals can be compared with their sign.
bool consistently_oriented(const std::vector<Tri>& tris);

// Manifold edges (exactly two uses) that both faces run the same way, as (a, b), sorted.
std::vector<std::array<int, 2>> disagreeing_edges(const EdgeTable& et);

// Flips triangles so that neighbours across every manifold edge agree (each connected piece
// keeps the orientation of its first triangle). Returns false if some piece is not orientable.
bool orient_consistently(std::vector<Tri>& tris);

// Component (joined through shared edges; a shared vertex alone does not join) of each of the
// n_faces faces, -1 for a face with no use in `et`. Numbered by decreasing face count (ties: the
// one holding the lowest face first); `sizes` gets the face count of each.
std::vector<int> triangle_components(const EdgeTable& et, int n_faces, std::vector<int>* sizes = nullptr);
std::vector<int> triangle_components(const std::vector<Tri>& tris, std::vector<int>* sizes = nullptr);

// Orientation patches: faces joined through manifold edges (exactly two uses), each named by its
// lowest face; -1 for a face with no use in `et`.
std::vector<int> manifold_patches(const EdgeTable& et, int n_faces);

// Drops triangles with a repeated vertex and repeats of a triangle (the same three vertices in
// any order; the first one seen is kept). Returns how many were dropped.
int drop_degenerate_and_duplicate(std::vector<Tri>& tris);

// Signed volume enclosed by the triangles (by their orientation): Σ det[a − o, b − o, c − o] / 6.
// The result does not depend on o for a closed surface, but a far-away o costs digits.
double signed_volume(const std::vector<Vec3>& x, const std::vector<Tri>& tris, const Vec3& origin);
// The same about the centroid of the vertices the triangles use (each once); 0 without triangles.
double signed_volume(const std::vector<Vec3>& x, const std::vector<Tri>& tris);

// Area-weighted unit vertex normals (the sum of the incident triangles' cross products), zero for
// a vertex of no triangle of positive area or whose sum is not finite.
std::vector<Vec3> vertex_normals(const std::vector<Vec3>& x, const std::vector<Tri>& tris);

}  // namespace phrenic::mesh
