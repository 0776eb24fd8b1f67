// The mesh core (mesh/topology.hpp) against hand-counted answers and brute-force oracles: edges
// and their counts (a non-manifold edge, degenerate sides), boundary edges and loops of a disc, a
// strip and an annulus, orientation fixed on flipped triangles and refused on a Möbius strip,
// components of separate pieces, signed volumes against closed forms, area-weighted normals, and a
// random soup checked pair by pair.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "mesh/topology.hpp"
#include "test_util.hpp"

namespace phrenic::mesh {
namespace {

using Tris = std::vector<Tri>;

// ---- meshes ----------------------------------------------------------------------------------

// A hexagonal disc: centre 0, rim 1..6 counter-clockwise seen from +z, normals +z.
Tris disc() {
  Tris t;
  for (int i = 1; i <= 6; ++i) t.push_back({0, i, i % 6 + 1});
  return t;
}

// A strip of n quads: bottom row 0..n, top row n+1..2n+1, two triangles per quad.
Tris strip(int n) {
  Tris t;
  for (int i = 0; i < n; ++i) {
    const int b0 = i, b1 = i + 1, t0 = n + 1 + i, t1 = n + 2 + i;
    t.push_back({b0, b1, t1});
    t.push_back({b0, t1, t0});
  }
  return t;
}

// An annulus: inner ring 0..5, outer ring 6..11.
Tris annulus() {
  Tris t;
  for (int i = 0; i < 6; ++i) {
    const int j = (i + 1) % 6;
    t.push_back({i, 6 + i, 6 + j});
    t.push_back({i, 6 + j, j});
  }
  return t;
}

// A Möbius strip of n quads: the strip's ends glued with a half twist (bottom n = top 0, top n = bottom 0).
Tris moebius(int n) {
  Tris t;
  auto b = [&](int i) { return i; };
  auto top = [&](int i) { return n + i; };
  for (int i = 0; i + 1 < n; ++i) {
    t.push_back({b(i), b(i + 1), top(i + 1)});
    t.push_back({b(i), top(i + 1), top(i)});
  }
  t.push_back({b(n - 1), top(0), b(0)});
  t.push_back({b(n - 1), b(0), top(n - 1)});
  return t;
}

// The unit cube [0, 1]³: vertex i at (i & 1, i >> 1 & 1, i >> 2 & 1), 12 outward triangles.
std::vector<Vec3> cube_vertices() {
  std::vector<Vec3> x;
  for (int i = 0; i < 8; ++i) x.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  return x;
}
Tris cube() {
  return {{0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}, {0, 1, 5}, {0, 5, 4},
          {2, 6, 7}, {2, 7, 3}, {0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}};
}

// A tetrahedron on vertices o, o+1, o+2, o+3, outward for (0,0,0), (1,0,0), (0,1,0), (0,0,1).
Tris tetrahedron(int o) { return {{o, o + 2, o + 1}, {o, o + 1, o + 3}, {o, o + 3, o + 2}, {o + 1, o + 2, o + 3}}; }

Tris joined(Tris a, const Tris& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// ---- brute-force oracles ---------------------------------------------------------------------

// Sides of all triangles on the undirected edge {a, b}, counted one triangle and side at a time.
int sides_on(const Tris& tris, int a, int b) {
  int n = 0;
  for (const Tri& t : tris)
    for (int k = 0; k < 3; ++k) {
      const int u = t[k], v = t[(k + 1) % 3];
      n += (u == a && v == b) || (u == b && v == a);
    }
  return n;
}

int max_vertex(const Tris& tris) {
  int m = -1;
  for (const Tri& t : tris) m = std::max({m, t[0], t[1], t[2]});
  return m;
}

// Whether triangles p and q share an edge (two distinct common vertices).
bool share_edge(const Tri& p, const Tri& q) {
  std::set<int> common;
  for (int u : p)
    for (int v : q)
      if (u == v) common.insert(u);
  return common.size() >= 2;
}

// The pieces of `tris` joined through shared edges, by flood fill, each as its sorted faces.
std::vector<std::vector<int>> flood_pieces(const Tris& tris) {
  std::vector<int> piece(tris.size(), -1);
  std::vector<std::vector<int>> pieces;
  for (std::size_t s = 0; s < tris.size(); ++s) {
    if (piece[s] >= 0) continue;
    pieces.emplace_back();
    std::vector<int> todo{int(s)};
    piece[s] = int(pieces.size()) - 1;
    while (!todo.empty()) {
      const int f = todo.back();
      todo.pop_back();
      pieces.back().push_back(f);
      for (std::size_t g = 0; g < tris.size(); ++g)
        if (piece[g] < 0 && share_edge(tris[f], tris[g])) {
          piece[g] = piece[s];
          todo.push_back(int(g));
        }
    }
    std::sort(pieces.back().begin(), pieces.back().end());
  }
  return pieces;
}

// ---- edges -----------------------------------------------------------------------------------

TEST(MeshTopology, EdgeCountsOfAStripMatchHandCounts) {
  const int n = 5;
  const Tris t = strip(n);
  const auto counts = edge_counts(t);
  EXPECT_EQ(int(counts.size()), 4 * n + 1);   // Euler: V + F − 1 for a disc
  int once = 0, twice = 0;
  for (const auto& [e, c] : counts) {
    EXPECT_LT(e.first, e.second);
    EXPECT_EQ(c, sides_on(t, e.first, e.second)) << e.first << "-" << e.second;
    once += c == 1;
    twice += c == 2;
  }
  EXPECT_EQ(once, 2 * n + 2);   // bottom, top and the two ends
  EXPECT_EQ(twice, 2 * n - 1);  // verticals and diagonals inside
  EXPECT_TRUE(std::is_sorted(counts.begin(), counts.end()));
}

TEST(MeshTopology, ANonManifoldEdgeIsCountedThreeTimes) {
  const Tris t = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const auto counts = edge_counts(t);
  const auto it = std::find_if(counts.begin(), counts.end(), [](const auto& p) { return p.first == Edge{0, 1}; });
  ASSERT_NE(it, counts.end());
  EXPECT_EQ(it->second, 3);
  EXPECT_EQ(boundary_edges(t).size(), 6u);
  EXPECT_FALSE(consistently_oriented(t));        // 0 → 1 is run twice
  EXPECT_TRUE(disagreeing_edges(edge_table(t)).empty());   // no manifold edge disagrees
  const std::vector<int> patch = manifold_patches(edge_table(t), 3);
  EXPECT_EQ(patch, (std::vector<int>{0, 1, 2}));  // no two-use edge joins them
  std::vector<int> sizes;
  EXPECT_EQ(triangle_components(t, &sizes), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(sizes, (std::vector<int>{3}));
}

TEST(MeshTopology, DegenerateSidesAreEdgesForCountsButNotForTheBoundary) {
  const Tris t = {{0, 0, 1}};
  const auto counts = edge_counts(t);
  ASSERT_EQ(counts.size(), 2u);
  EXPECT_EQ(counts[0], (std::pair<Edge, int>{{0, 0}, 1}));
  EXPECT_EQ(counts[1], (std::pair<Edge, int>{{0, 1}, 2}));
  EXPECT_TRUE(boundary_edges(t).empty());
  EXPECT_TRUE(consistently_oriented(t));
}

TEST(MeshTopology, EdgeTableListsUsesAndFindsEdges) {
  const Tris t = {{0, 1, 2}, {2, 1, 3}, {5, 6, 7}};
  const EdgeTable et = edge_table(t, {1, 1, 0});   // the third face left out
  ASSERT_EQ(et.edges.size(), 5u);
  const int e = find_edge(et, 2, 1);
  ASSERT_GE(e, 0);
  EXPECT_EQ(et.edges[e].a, 1);
  EXPECT_EQ(et.edges[e].b, 2);
  ASSERT_EQ(et.edges[e].count, 2);
  const auto& u0 = et.uses[et.edges[e].first];
  const auto& u1 = et.uses[et.edges[e].first + 1];
  EXPECT_EQ(u0.face, 0);
  EXPECT_EQ(u0.corner, 1);
  EXPECT_TRUE(u0.forward);   // face 0 runs 1 → 2
  EXPECT_EQ(u1.face, 1);
  EXPECT_EQ(u1.corner, 0);
  EXPECT_FALSE(u1.forward);  // face 1 runs 2 → 1
  EXPECT_EQ(find_edge(et, 5, 6), -1);
  EXPECT_EQ(find_edge(et, 0, 3), -1);
  EXPECT_EQ(triangle_components(et, 3), (std::vector<int>{0, 0, -1}));
  EXPECT_EQ(manifold_patches(et, 3), (std::vector<int>{0, 0, -1}));
}

// ---- boundary --------------------------------------------------------------------------------

TEST(MeshTopology, BoundaryOfADiscIsItsRim) {
  const Tris t = disc();
  const std::vector<std::array<int, 3>> expected = {{1, 2, 0}, {1, 6, 5}, {2, 3, 1}, {3, 4, 2}, {4, 5, 3}, {5, 6, 4}};
  EXPECT_EQ(boundary_edges(t), expected);
  std::vector<std::vector<int>> loops;
  ASSERT_TRUE(boundary_loops(t, loops));
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_EQ(loops[0], (std::vector<int>{1, 2, 3, 4, 5, 6}));   // as the triangles run it
  EXPECT_EQ(count_boundary_loops(edge_table(t)), 1);
}

TEST(MeshTopology, BoundaryEdgesMatchBruteForce) {
  for (const Tris& t : {strip(4), annulus(), disc(), joined(tetrahedron(0), strip(2))}) {
    std::set<std::array<int, 2>> oracle;
    const int n = max_vertex(t) + 1;
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b)
        if (sides_on(t, a, b) == 1) oracle.insert({a, b});
    std::set<std::array<int, 2>> got;
    for (const auto& [a, b, f] : boundary_edges(t)) {
      got.insert({a, b});
      EXPECT_EQ(sides_on({t[f]}, a, b), 1) << "triangle " << f << " is not on " << a << "-" << b;
    }
    EXPECT_EQ(got, oracle);
  }
}

TEST(MeshTopology, AnAnnulusHasTwoLoopsAndAClosedSurfaceNone) {
  std::vector<std::vector<int>> loops;
  ASSERT_TRUE(boundary_loops(annulus(), loops));
  ASSERT_EQ(loops.size(), 2u);
  for (const auto& loop : loops) {
    EXPECT_EQ(loop.size(), 6u);
    for (std::size_t i = 0; i < loop.size(); ++i) EXPECT_EQ(sides_on(annulus(), loop[i], loop[(i + 1) % loop.size()]), 1);
  }
  EXPECT_EQ(count_boundary_loops(edge_table(annulus())), 2);
  ASSERT_TRUE(boundary_loops(test::icosahedron_triangles(), loops));
  EXPECT_TRUE(loops.empty());
  EXPECT_EQ(count_boundary_loops(edge_table(test::icosahedron_triangles())), 0);
  EXPECT_EQ(count_boundary_loops(edge_table(strip(3))), 1);
}

TEST(MeshTopology, TwoTrianglesMeetingAtAVertexHaveNoSimpleBoundary) {
  std::vector<std::vector<int>> loops;
  EXPECT_FALSE(boundary_loops({{0, 1, 2}, {0, 3, 4}}, loops));   // two boundary edges leave 0
}

// ---- orientation -----------------------------------------------------------------------------

TEST(MeshTopology, OrientationFixesFlippedTriangles) {
  const Tris good = test::icosahedron_triangles();
  Tris t = good;
  for (int f : {3, 7, 12, 19}) std::swap(t[f][1], t[f][2]);
  EXPECT_FALSE(consistently_oriented(t));
  EXPECT_EQ(disagreeing_edges(edge_table(t)).size(), 12u);   // three edges round each flipped face
  ASSERT_TRUE(orient_consistently(t));
  EXPECT_EQ(t, good);   // the first triangle kept its orientation, so all are back
  EXPECT_TRUE(consistently_oriented(t));
  EXPECT_TRUE(disagreeing_edges(edge_table(t)).empty());

  // Flipping the first triangle instead turns the whole surface around it.
  Tris u = good;
  std::swap(u[0][1], u[0][2]);
  ASSERT_TRUE(orient_consistently(u));
  EXPECT_EQ(u[0], (Tri{good[0][0], good[0][2], good[0][1]}));
  EXPECT_LT(signed_volume(test::icosahedron_vertices(), u), 0);
  EXPECT_TRUE(consistently_oriented(u));
}

TEST(MeshTopology, OrientationSpreadsPerPieceAndStopsAtNonManifoldEdges) {
  Tris t = joined(disc(), tetrahedron(10));
  std::swap(t[2][1], t[2][2]);
  std::swap(t[8][1], t[8][2]);   // a tetrahedron face
  ASSERT_TRUE(orient_consistently(t));
  EXPECT_EQ(t, joined(disc(), tetrahedron(10)));
  // A third triangle on the disc's inner edge 0-1 runs it 0 → 1 like face 0, but that edge is
  // not manifold any more: orientation does not spread across it, so the fin stays as it is.
  Tris fin = disc();
  fin.push_back({0, 1, 9});
  ASSERT_TRUE(orient_consistently(fin));
  EXPECT_EQ(fin, joined(disc(), {{0, 1, 9}}));
}

TEST(MeshTopology, AMoebiusStripIsNotOrientable) {
  Tris t = moebius(5);
  for (const auto& [e, c] : edge_counts(t)) EXPECT_LE(c, 2);   // manifold, yet one-sided
  EXPECT_FALSE(orient_consistently(t));
  EXPECT_FALSE(consistently_oriented(t));
  EXPECT_EQ(disagreeing_edges(edge_table(t)).size(), 1u);   // the seam the spreading ran into
}

// ---- components ------------------------------------------------------------------------------

TEST(MeshTopology, TwoSeparateTetrahedraAreTwoComponents) {
  std::vector<int> sizes;
  EXPECT_EQ(triangle_components(joined(tetrahedron(0), tetrahedron(4)), &sizes),
            (std::vector<int>{0, 0, 0, 0, 1, 1, 1, 1}));
  EXPECT_EQ(sizes, (std::vector<int>{4, 4}));
  // Sharing only a vertex (3 is the second one's 0) does not join them.
  EXPECT_EQ(triangle_components(joined(tetrahedron(0), tetrahedron(3)), &sizes),
            (std::vector<int>{0, 0, 0, 0, 1, 1, 1, 1}));
  // The larger piece comes first, whatever its faces' indices.
  const std::vector<int> comp = triangle_components(joined(tetrahedron(100), test::icosahedron_triangles()), &sizes);
  EXPECT_EQ(sizes, (std::vector<int>{20, 4}));
  for (int f = 0; f < 24; ++f) EXPECT_EQ(comp[f], f < 4 ? 1 : 0) << f;
}

// ---- clean-up --------------------------------------------------------------------------------

TEST(MeshTopology, DropsDegenerateAndRepeatedTrianglesKeepingTheFirst) {
  Tris t = {{0, 1, 2}, {2, 1, 0}, {0, 0, 1}, {1, 2, 0}, {0, 1, 3}, {3, 3, 3}};
  EXPECT_EQ(drop_degenerate_and_duplicate(t), 4);
  EXPECT_EQ(t, (Tris{{0, 1, 2}, {0, 1, 3}}));
  EXPECT_EQ(drop_degenerate_and_duplicate(t), 0);
}

// ---- measures --------------------------------------------------------------------------------

TEST(MeshTopology, SignedVolumesMatchClosedForms) {
  const std::vector<Vec3> x = cube_vertices();
  EXPECT_NEAR(signed_volume(x, cube()), 1, 1e-15);
  EXPECT_NEAR(signed_volume(x, cube(), Vec3(3, -7, 11)), 1, 1e-12);   // any origin, a closed surface
  Tris inward = cube();
  for (auto& t : inward) std::swap(t[1], t[2]);
  EXPECT_NEAR(signed_volume(x, inward), -1, 1e-15);
  // Far away, about the vertex centroid: every digit stays.
  std::vector<Vec3> far = x;
  for (auto& p : far) p += Vec3(1e8, -2e8, 3e8);
  EXPECT_EQ(signed_volume(far, cube()), 1.0);

  const std::vector<Vec3> ico = test::icosahedron_vertices();   // edge 2
  const double analytic = 5.0 / 12 * (3 + std::sqrt(5.0)) * 8;
  EXPECT_NEAR(signed_volume(ico, test::icosahedron_triangles()), analytic, 1e-14 * analytic);
  EXPECT_NEAR(signed_volume(ico, test::icosahedron_triangles(), Vec3::Zero()), analytic, 1e-14 * analytic);

  std::vector<Vec3> tet = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  EXPECT_NEAR(signed_volume(tet, tetrahedron(0)), 1.0 / 6, 1e-15);
  EXPECT_EQ(signed_volume(tet, {}), 0.0);
}

TEST(MeshTopology, VertexNormalsAreAreaWeighted) {
  std::vector<Vec3> x = cube_vertices();
  x.push_back({5, 5, 5});   // used by no triangle
  const std::vector<Vec3> n = vertex_normals(x, cube());
  ASSERT_EQ(n.size(), 9u);
  // Vertex 0 has both triangles of its three faces; vertex 1 both of x = 1, one each of y = 0, z = 0.
  EXPECT_LT((n[0] - Vec3(-1, -1, -1).normalized()).norm(), 1e-15);
  EXPECT_LT((n[7] - Vec3(1, 1, 1).normalized()).norm(), 1e-15);
  EXPECT_LT((n[1] - Vec3(2, -1, -1).normalized()).norm(), 1e-15);
  EXPECT_EQ(n[8], Vec3::Zero());
  const std::vector<Vec3> ico = test::icosahedron_vertices();
  const std::vector<Vec3> m = vertex_normals(ico, test::icosahedron_triangles());
  for (std::size_t v = 0; v < ico.size(); ++v) EXPECT_LT((m[v] - ico[v].normalized()).norm(), 1e-12) << v;
}

// ---- a random soup, pair by pair -------------------------------------------------------------

TEST(MeshTopology, RandomSoupAgreesWithBruteForce) {
  std::mt19937 rng(7);
  for (int round = 0; round < 20; ++round) {
    const int nv = 6 + round % 5, nf = 4 + round;
    std::uniform_int_distribution<int> pick(0, nv - 1);
    Tris t;
    while (int(t.size()) < nf) {
      const Tri f = {pick(rng), pick(rng), pick(rng)};
      if (f[0] != f[1] && f[1] != f[2] && f[0] != f[2]) t.push_back(f);
    }
    // counts
    std::map<Edge, int> oracle;
    for (int a = 0; a < nv; ++a)
      for (int b = a + 1; b < nv; ++b)
        if (int c = sides_on(t, a, b)) oracle[{a, b}] = c;
    EXPECT_EQ(edge_counts(t), (std::vector<std::pair<Edge, int>>(oracle.begin(), oracle.end()))) << round;
    // orientation: no directed side twice
    bool repeated = false;
    for (std::size_t f = 0; f < t.size(); ++f)
      for (std::size_t g = 0; g < t.size(); ++g)
        for (int k = 0; k < 3; ++k)
          for (int l = 0; l < 3; ++l)
            if ((f != g || k != l) && t[f][k] == t[g][l] && t[f][(k + 1) % 3] == t[g][(l + 1) % 3]) repeated = true;
    EXPECT_EQ(consistently_oriented(t), !repeated) << round;
    // components: the same pieces, largest first, ties by lowest face
    std::vector<std::vector<int>> pieces = flood_pieces(t);
    std::stable_sort(pieces.begin(), pieces.end(), [](const auto& p, const auto& q) {
      return p.size() != q.size() ? p.size() > q.size() : p.front() < q.front();
    });
    std::vector<int> sizes;
    const std::vector<int> comp = triangle_components(t, &sizes);
    ASSERT_EQ(sizes.size(), pieces.size()) << round;
    for (std::size_t c = 0; c < pieces.size(); ++c) {
      EXPECT_EQ(sizes[c], int(pieces[c].size()));
      for (int f : pieces[c]) EXPECT_EQ(comp[f], int(c)) << round << " face " << f;
    }
  }
}

}  // namespace
}  // namespace phrenic::mesh
