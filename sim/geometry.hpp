// The mesh utilities only the compiler needs: one-rings and midpoint subdivision. The topology
// (edges, boundaries, orientation, clean-up) is mesh/topology.hpp.
#pragma once
#include "mesh/topology.hpp"
#include "sim/spec.hpp"
#include <array>
#include <utility>
#include <vector>

namespace phrenic::sim {

using Tri = mesh::Tri;
using Edge = mesh::Edge;   // (smaller, larger) particle index

// Kept as a sim name for pipeline/case.cpp; everything else calls mesh::edge_counts.
using mesh::edge_counts;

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
