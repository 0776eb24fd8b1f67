// Small mesh utilities the compiler needs: clean-up, orientation, boundaries, one-rings.
#pragma once
#include "sim/spec.hpp"
#include <array>
#include <utility>
#include <vector>

namespace phrenic::sim {

using Tri = std::array<int, 3>;
using Edge = std::pair<int, int>;   // (smaller, larger) particle index

// Drops triangles with a repeated particle and repeats of a triangle (the same three particles in
// any order; the first one seen is kept). Returns how many were dropped.
int drop_degenerate_and_duplicate(std::vector<Tri>& tris);

// Every edge with the number of triangles using it, sorted by edge.
std::vector<std::pair<Edge, int>> edge_counts(const std::vector<Tri>& tris);

// Flips triangles so that neighbours across every manifold edge agree (each connected piece
// keeps the orientation of its first triangle). Returns false if some piece is not orientable.
bool orient_consistently(std::vector<Tri>& tris);

// Boundary loops (edges used once) as closed cycles of particle indices, following the
// triangles' orientation. Returns false when the boundary is not a set of simple loops.
bool boundary_loops(const std::vector<Tri>& tris, std::vector<std::vector<int>>& loops);

// Neighbours of every particle (offset + count into `neighbours`), ordered around the particle
// as a fan when its incident triangles allow it, then the segment neighbours; n = particle count.
struct Neighbourhoods {
  std::vector<int> offset;   // n + 1 entries
  std::vector<int> neighbours;
  std::vector<char> ordered; // 1 when the triangle fan around the particle could be chained
};
Neighbourhoods one_rings(int n, const std::vector<Tri>& tris,
                         const std::vector<std::array<int, 2>>& segments);

// Midpoint subdivision: every triangle into four, every segment into two; new particles are
// appended to x (one per edge, shared by the triangles and segments that use the edge).
// parents receives, for each new particle, the two particles of its edge.
void subdivide(std::vector<Vec3>& x, std::vector<std::vector<Tri>*> surfaces,
               std::vector<std::vector<std::array<int, 2>>*> polylines,
               std::vector<std::array<int, 2>>& parents);

}  // namespace phrenic::sim
