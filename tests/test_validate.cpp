// validate() and repair() (io/validate.hpp): known answers on generated meshes, every real mesh in
// tests/data/bodyparts3d against independent oracles (union-find over edges, divergence-theorem
// volume in long double), and the thoracic face of the BodyParts3D diaphragm.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <fstream>
#include <iostream>
#include <map>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "io/errors.hpp"
#include "io/surface.hpp"
#include "io/surface_io.hpp"
#include "io/validate.hpp"
#include "test_util.hpp"

namespace phrenic::io {
namespace {

using V3 = Eigen::Vector3d;
using Tri = std::array<int, 3>;
const double kPi = 3.14159265358979323846;

using test::contains;

std::string joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += "  " + l + "\n";
  return out;
}

// ---- generated meshes ----------------------------------------------------------------------

// Regular icosahedron on the unit sphere, outward faces.
Surface icosahedron() {
  Surface s;
  s.vertices = test::icosahedron_vertices();
  for (auto& v : s.vertices) v.normalize();
  s.triangles = test::icosahedron_triangles();
  return s;
}

// Icosphere: `levels` midpoint subdivisions of the icosahedron, every vertex at radius r about c.
Surface icosphere(int levels, double r, const V3& c = V3::Zero()) {
  Surface s = icosahedron();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      s.vertices.push_back((s.vertices[a] + s.vertices[b]).normalized());
      return mid[key] = int(s.vertices.size()) - 1;
    };
    std::vector<Tri> next;
    for (const auto& t : s.triangles) {
      int ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
      next.push_back({t[0], ab, ca});
      next.push_back({t[1], bc, ab});
      next.push_back({t[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    s.triangles = next;
  }
  for (auto& v : s.vertices) v = c + r * v;
  return s;
}

// Independent volume oracle: 1/6 Σ det[a − o, b − o, c − o] in long double, o = bounding-box centre.
// Faces with a repeated vertex are left out.
double oracle_volume(const Surface& s) {
  std::vector<Tri> proper;
  for (const auto& t : s.triangles)
    if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) proper.push_back(t);
  return test::oracle_volume_about(s.vertices, proper, test::bounding_box_centre(s.vertices));
}

// Smallest distance from c to a face plane (the radius of the ball the polyhedron contains).
double inradius(const Surface& s, const V3& c) {
  double r = 1e300;
  for (const auto& t : s.triangles) {
    V3 n = (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).normalized();
    r = std::min(r, std::abs(n.dot(s.vertices[t[0]] - c)));
  }
  return r;
}

// Flat disc in z = 0: a centre vertex and `rings` rings of `sectors` vertices, faces upward.
Surface disc(int rings, int sectors, double radius) {
  Surface s;
  s.vertices.push_back(V3::Zero());
  for (int r = 1; r <= rings; ++r)
    for (int k = 0; k < sectors; ++k) {
      const double a = 2 * kPi * k / sectors;
      s.vertices.push_back(V3(std::cos(a), std::sin(a), 0) * radius * r / rings);
    }
  auto id = [&](int r, int k) { return r == 0 ? 0 : 1 + (r - 1) * sectors + (k % sectors); };
  for (int k = 0; k < sectors; ++k) s.triangles.push_back({0, id(1, k), id(1, k + 1)});
  for (int r = 1; r < rings; ++r)
    for (int k = 0; k < sectors; ++k) {
      s.triangles.push_back({id(r, k), id(r + 1, k), id(r + 1, k + 1)});
      s.triangles.push_back({id(r, k), id(r + 1, k + 1), id(r, k + 1)});
    }
  return s;
}

// Outward tetrahedron faces on vertices a, b, c, d (d above the triangle a, b, c counter-clockwise).
void add_tetrahedron(Surface& s, int a, int b, int c, int d) {
  s.triangles.push_back({a, c, b});
  s.triangles.push_back({a, b, d});
  s.triangles.push_back({b, c, d});
  s.triangles.push_back({c, a, d});
}

// Unit cube [0, 1]^3, 12 outward triangles; top face (z = 1) is faces 10, 11 split along y = x.
Surface cube() {
  Surface s;
  s.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  s.triangles = {{0, 2, 1}, {0, 3, 2}, {0, 1, 5}, {0, 5, 4}, {1, 2, 6}, {1, 6, 5},
                 {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}, {4, 5, 6}, {4, 6, 7}};
  return s;
}

// The same, then turned outward if it came out inward (by the oracle volume of its four faces).
void add_outward_tetrahedron(Surface& s, int a, int b, int c, int d);

void flip_face(Surface& s, int f) { std::swap(s.triangles[f][1], s.triangles[f][2]); }

void add_outward_tetrahedron(Surface& s, int a, int b, int c, int d) {
  Surface t;
  t.vertices = s.vertices;
  add_tetrahedron(t, a, b, c, d);
  if (oracle_volume(t) < 0)
    for (auto& f : t.triangles) std::swap(f[1], f[2]);
  s.triangles.insert(s.triangles.end(), t.triangles.begin(), t.triangles.end());
}

// ---- independent combinatorial oracle ------------------------------------------------------

struct Oracle {
  int components = 0, boundary_edges = 0;
};

Oracle oracle_topology(const Surface& s) {
  const int nf = int(s.triangles.size());
  std::vector<int> parent(nf);
  std::iota(parent.begin(), parent.end(), 0);
  std::function<int(int)> find = [&](int i) { return parent[i] == i ? i : parent[i] = find(parent[i]); };
  std::map<std::pair<int, int>, std::vector<int>> edges;
  std::vector<char> live(nf, 0);
  for (int f = 0; f < nf; ++f) {
    const auto& t = s.triangles[f];
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    live[f] = 1;
    for (int k = 0; k < 3; ++k) edges[std::minmax(t[k], t[(k + 1) % 3])].push_back(f);
  }
  Oracle o;
  for (const auto& [e, faces] : edges) {
    if (faces.size() == 1) ++o.boundary_edges;
    for (std::size_t k = 1; k < faces.size(); ++k) parent[find(faces[k])] = find(faces[0]);
  }
  for (int f = 0; f < nf; ++f) o.components += live[f] && find(f) == f;
  return o;
}

// ---- a minimal OBJ reader (v and f lines; f a, a/b, a//c, a/b/c; negative indices; polygons
// fanned) --------------------------------------------------------------------------------------

Surface read_obj(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  Surface s;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      V3 p;
      ls >> p.x() >> p.y() >> p.z();
      s.vertices.push_back(p);
    } else if (tag == "f") {
      std::vector<int> ids;
      std::string w;
      while (ls >> w) {
        const int i = std::stoi(w.substr(0, w.find('/')));
        ids.push_back(i < 0 ? int(s.vertices.size()) + i : i - 1);
      }
      for (std::size_t k = 2; k < ids.size(); ++k) s.triangles.push_back({ids[0], ids[k - 1], ids[k]});
    }
  }
  return s;
}

std::string bodyparts(const std::string& name = "") {
  return std::string(PHRENIC_TEST_DATA) + "/bodyparts3d/" + name;
}

// ---- known answers ---------------------------------------------------------------------------

TEST(ValidateIcosphere, ClosedOutwardWithThePolyhedronVolume) {
  const V3 c(12, -30, 1100);  // far from the origin, as real scans are
  const double r = 120;
  const Surface s = icosphere(3, r, c);
  const MeshReport m = validate(s);
  EXPECT_EQ(m.vertices, 642);
  EXPECT_EQ(m.faces, 1280);
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(m.manifold);
  EXPECT_TRUE(m.consistently_oriented);
  EXPECT_TRUE(m.outward);
  EXPECT_EQ(m.boundary_edges, 0);
  EXPECT_EQ(m.boundary_loops, 0);
  EXPECT_EQ(m.components, 1);
  EXPECT_EQ(m.self_intersections, 0);
  EXPECT_TRUE(m.problems.empty()) << joined(m.problems);
  EXPECT_TRUE(m.warnings.empty()) << joined(m.warnings);
  // Exactly the polyhedron's volume ...
  const double v_poly = oracle_volume(s);
  EXPECT_NEAR(m.volume_mm3, v_poly, 1e-12 * v_poly);
  // ... and within the tessellation bound: an inscribed polyhedron lies inside the ball of radius
  // r and contains the ball of its inradius r_in (the nearest face plane), so
  // 4/3 π r_in³ <= V <= 4/3 π r³.
  const double r_in = inradius(s, c);
  const double ball = 4.0 / 3 * kPi * r * r * r;
  EXPECT_LT(m.volume_mm3, ball);
  EXPECT_GT(m.volume_mm3, 4.0 / 3 * kPi * r_in * r_in * r_in);
  EXPECT_GT(r_in, 0.99 * r);  // level 3: the bound is within 3 % of the ball
  EXPECT_LT(m.area_mm2, 4 * kPi * r * r);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(m.bbox_mm[k], c[k] - r, 1e-9);
    EXPECT_NEAR(m.bbox_mm[3 + k], c[k] + r, 1e-9);
  }
}

TEST(ValidateDisc, OneBoundaryLoopOfTheRim) {
  const Surface s = disc(3, 16, 150);
  const MeshReport m = validate(s);
  EXPECT_FALSE(m.closed);
  EXPECT_TRUE(m.manifold);
  EXPECT_TRUE(m.consistently_oriented);
  EXPECT_FALSE(m.outward);
  EXPECT_EQ(m.boundary_edges, 16);
  EXPECT_EQ(m.boundary_loops, 1);
  EXPECT_EQ(m.components, 1);
  EXPECT_EQ(m.volume_mm3, 0);
  EXPECT_TRUE(contains(m.problems, "open: 16 boundary edges in 1 loop")) << joined(m.problems);
  EXPECT_NEAR(m.area_mm2, 0.5 * 16 * 150 * 150 * std::sin(2 * kPi / 16), 1e-9);
}

TEST(ValidateNonManifold, TwoTetrahedraSharingAnEdge) {
  Surface s;
  s.vertices = {{0, 0, 0}, {100, 0, 0}, {50, 80, 0}, {50, 30, 80}, {50, -80, 0}, {50, -30, -80}};
  add_outward_tetrahedron(s, 0, 1, 2, 3);
  add_outward_tetrahedron(s, 1, 0, 4, 5);  // on the edge (0, 1)
  const MeshReport m = validate(s);
  EXPECT_EQ(m.nonmanifold_edges, 1);
  EXPECT_EQ(m.nonmanifold_vertices, 0);  // the ends of a non-manifold edge are not counted again
  EXPECT_FALSE(m.manifold);
  EXPECT_TRUE(m.closed);
  EXPECT_EQ(m.components, 1);
  EXPECT_EQ(m.boundary_edges, 0);
  EXPECT_TRUE(contains(m.problems, "1 non-manifold edge (more than two faces), e.g. (0, 1)"))
      << joined(m.problems);
  EXPECT_NEAR(m.volume_mm3, oracle_volume(s), 1e-9 * std::abs(oracle_volume(s)));
  EXPECT_GT(m.volume_mm3, 0);
}

TEST(ValidateNonManifold, TwoTetrahedraSharingAVertex) {
  Surface s;
  s.vertices = {{0, 0, 0},    {100, 0, 0},  {50, 80, 0},   {50, 30, 80},
                {-100, 0, 0}, {-50, -80, 0}, {-50, -30, -80}};
  add_outward_tetrahedron(s, 0, 1, 2, 3);
  add_outward_tetrahedron(s, 0, 4, 5, 6);
  const MeshReport m = validate(s);
  EXPECT_EQ(m.nonmanifold_edges, 0);
  EXPECT_EQ(m.nonmanifold_vertices, 1);
  EXPECT_FALSE(m.manifold);
  EXPECT_EQ(m.components, 2);  // a shared vertex does not join components
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(contains(m.problems, "1 non-manifold vertex (faces around it in separate fans), e.g. vertices 0"))
      << joined(m.problems);
}

TEST(ValidateOrientation, OneFlippedFaceIsFoundAndRepaired) {
  Surface s = icosphere(2, 100, V3(0, 0, 1000));
  const double v0 = validate(s).volume_mm3;
  flip_face(s, 17);
  const MeshReport m = validate(s);
  EXPECT_FALSE(m.consistently_oriented);
  EXPECT_FALSE(m.outward);
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(contains(m.problems, "not consistently oriented: 3 edges are run the same way"))
      << joined(m.problems);
  EXPECT_TRUE(contains(m.problems, "flipping 1 face fixes it, e.g. faces 17")) << joined(m.problems);

  RepairOptions o;
  o.orient = true;
  const auto lines = repair(s, o);
  ASSERT_EQ(lines.size(), 1u) << joined(lines);
  EXPECT_TRUE(contains(lines, "flipped 1 face of 320, e.g. faces 17")) << joined(lines);
  const MeshReport after = validate(s);
  EXPECT_TRUE(after.consistently_oriented);
  EXPECT_TRUE(after.outward);
  EXPECT_TRUE(after.problems.empty()) << joined(after.problems);
  EXPECT_NEAR(after.volume_mm3, v0, 1e-12 * v0);
  // Nothing left to do.
  EXPECT_TRUE(repair(s, o).empty());
}

TEST(RepairOrient, InwardSphereTurnedOutward) {
  Surface s = icosphere(2, 100);
  for (int f = 0; f < int(s.triangles.size()); ++f) flip_face(s, f);
  const MeshReport m = validate(s);
  EXPECT_TRUE(m.consistently_oriented);
  EXPECT_FALSE(m.outward);
  EXPECT_LT(m.volume_mm3, 0);
  EXPECT_TRUE(contains(m.problems, "oriented inward")) << joined(m.problems);
  RepairOptions o;
  o.orient = true;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "flipped 320 faces of 320")) << joined(lines);
  EXPECT_TRUE(validate(s).outward);
}

TEST(RepairOrient, ClosedNonManifoldPiecesEachOutward) {
  // Two tetrahedra sharing an edge (two orientation patches in one closed component), the second
  // inward and one face of the first flipped: outwardness comes from ray parity per patch.
  Surface s;
  s.vertices = {{0, 0, 0}, {100, 0, 0}, {50, 80, 0}, {50, 30, 80}, {50, -80, 0}, {50, -30, -80}};
  add_tetrahedron(s, 0, 1, 2, 3);
  Surface t;
  t.vertices = s.vertices;
  add_tetrahedron(t, 1, 0, 4, 5);
  if (oracle_volume(t) > 0)
    for (auto& f : t.triangles) std::swap(f[1], f[2]);  // inward
  s.triangles.insert(s.triangles.end(), t.triangles.begin(), t.triangles.end());
  flip_face(s, 2);
  RepairOptions o;
  o.orient = true;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "flipped 5 faces")) << joined(lines);
  const MeshReport m = validate(s);
  EXPECT_TRUE(m.consistently_oriented) << joined(m.problems);
  EXPECT_TRUE(m.outward);
  Surface a, b;
  a.vertices = b.vertices = s.vertices;
  a.triangles.assign(s.triangles.begin(), s.triangles.begin() + 4);
  b.triangles.assign(s.triangles.begin() + 4, s.triangles.end());
  EXPECT_GT(oracle_volume(a), 0);
  EXPECT_GT(oracle_volume(b), 0);
}

// An icosahedron (faces 0-19, vertices 0-11) and a tetrahedron (vertices 12-15, faces 20-23) far
// apart; face 24 repeats face 0 (the same way round), face 25 repeats a vertex; vertex 16 is a copy of vertex
// 13 that face 20 uses instead of 13; vertex 17 is used by nothing.
Surface defective() {
  Surface s = icosahedron();
  for (auto& v : s.vertices) v *= 100;
  s.vertices.push_back({500, 0, 0});
  s.vertices.push_back({600, 0, 0});
  s.vertices.push_back({550, 80, 0});
  s.vertices.push_back({550, 30, 80});
  add_tetrahedron(s, 12, 13, 14, 15);  // face 20 = (12, 14, 13)
  s.vertices.push_back(s.vertices[13]);
  s.triangles[20] = {12, 14, 16};
  s.vertices.push_back({0, 0, 700});
  s.triangles.push_back({s.triangles[0][1], s.triangles[0][2], s.triangles[0][0]});
  s.triangles.push_back({0, 0, 1});
  DataArray id{"id", 1, {}};
  for (int v = 0; v < int(s.vertices.size()); ++v) id.values.push_back(v);
  s.point_data.push_back(id);
  s.region_names = {"ico", "tet", "junk"};
  s.triangle_region.assign(20, 0);
  s.triangle_region.insert(s.triangle_region.end(), 4, 1);
  s.triangle_region.insert(s.triangle_region.end(), 2, 2);
  return s;
}

TEST(ValidateDefects, DuplicateAndDegenerateFacesDuplicateVerticesComponents) {
  const Surface s = defective();
  const MeshReport m = validate(s);
  EXPECT_EQ(m.vertices, 18);
  EXPECT_EQ(m.faces, 26);
  EXPECT_EQ(m.degenerate_faces, 1);
  EXPECT_EQ(m.duplicate_faces, 1);
  EXPECT_EQ(m.duplicate_vertices, 1);
  EXPECT_EQ(m.isolated_vertices, 1);
  EXPECT_EQ(m.components, 2);
  EXPECT_EQ(m.component_faces, (std::vector<int>{21, 4}));
  EXPECT_EQ(m.nonmanifold_edges, 3);  // the duplicate shares its three edges with face 0
  EXPECT_EQ(m.boundary_edges, 4);     // the tetrahedron, cut open at vertices 13 / 16
  EXPECT_EQ(m.boundary_loops, 1);
  EXPECT_FALSE(m.closed);
  EXPECT_TRUE(contains(m.problems, "1 degenerate face (1 with a repeated vertex, 0 of zero area), e.g. faces 25"))
      << joined(m.problems);
  EXPECT_TRUE(contains(m.problems, "1 duplicate face (the same three vertices as an earlier face), e.g. faces 24 = 0"))
      << joined(m.problems);
  EXPECT_TRUE(contains(m.problems, "e.g. vertices 16 = 13")) << joined(m.problems);
  EXPECT_TRUE(contains(m.problems, "1 isolated vertex (used by no triangle), e.g. vertices 17"))
      << joined(m.problems);
  EXPECT_TRUE(contains(m.problems, "2 components (joined by shared edges), faces in each: 21, 4"))
      << joined(m.problems);
}

TEST(RepairDefects, WeldDropKeepLargestRemapsData) {
  Surface s = defective();
  RepairOptions o;
  o.weld = true;
  o.drop_degenerate = true;
  auto lines = repair(s, o);
  ASSERT_EQ(lines.size(), 3u) << joined(lines);
  EXPECT_TRUE(contains(lines, "welded 1 vertex onto others at identical positions: 18 -> 17 vertices"))
      << joined(lines);
  EXPECT_TRUE(contains(lines, "dropped 1 degenerate face (1 with a repeated vertex, 0 with a non-finite vertex, 0 of zero area), e.g. faces 25"))
      << joined(lines);
  EXPECT_TRUE(contains(lines, "dropped 1 duplicate face (the same three vertices, the same way round, as an earlier face), e.g. faces 24; removed 1 vertex"))
      << joined(lines);
  MeshReport m = validate(s);
  EXPECT_EQ(m.vertices, 16);
  EXPECT_EQ(m.faces, 24);
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(m.manifold);
  EXPECT_TRUE(m.outward);
  EXPECT_EQ(m.components, 2);
  ASSERT_EQ(m.problems.size(), 1u) << joined(m.problems);  // only the two components remain
  // Vertices kept in order, their data with them; regions follow their faces.
  ASSERT_EQ(s.point_data[0].values.size(), 16u);
  for (int v = 0; v < 16; ++v) EXPECT_EQ(s.point_data[0].values[v], v);
  ASSERT_EQ(s.triangle_region.size(), 24u);
  for (int f = 0; f < 24; ++f) EXPECT_EQ(s.triangle_region[f], f < 20 ? 0 : 1);

  o = RepairOptions{};
  o.keep_largest = 1;
  lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "kept the 1 largest of 2 components (20 of 24 faces; dropped 4); removed 4 vertices"))
      << joined(lines);
  m = validate(s);
  EXPECT_EQ(m.components, 1);
  EXPECT_TRUE(m.problems.empty()) << joined(m.problems);
  EXPECT_NEAR(m.volume_mm3, oracle_volume(s), 1e-9 * oracle_volume(s));
}

TEST(RepairDefects, CoincidentOppositeFacesCancel) {
  // A zero-thickness fin on an edge of a closed sphere (as in the welded BodyParts3D diaphragm):
  // two faces on the same three vertices, opposite ways round. Dropping one would leave a
  // dangling face; both go.
  Surface s = icosphere(2, 100);
  const double v0 = validate(s).volume_mm3;
  const auto e = s.triangles[0];
  s.vertices.push_back((s.vertices[e[0]] + s.vertices[e[1]]) * 0.6);
  const int w = int(s.vertices.size()) - 1;
  s.triangles.push_back({e[0], e[1], w});
  s.triangles.push_back({e[1], e[0], w});
  MeshReport m = validate(s);
  EXPECT_TRUE(m.closed);
  EXPECT_EQ(m.duplicate_faces, 1);
  EXPECT_EQ(m.nonmanifold_edges, 1);
  RepairOptions o;
  o.drop_degenerate = true;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "dropped 1 pair of coincident faces of opposite orientation (they cancel), e.g. faces 320, 321; removed 1 vertex"))
      << joined(lines);
  m = validate(s);
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(m.manifold);
  EXPECT_TRUE(m.problems.empty()) << joined(m.problems);
  EXPECT_NEAR(m.volume_mm3, v0, 1e-12 * v0);
}

TEST(ValidateDefects, ZeroAreaFaceAndNonFiniteVertex) {
  Surface s = disc(1, 6, 100);
  s.vertices.push_back({0, 0, 50});
  s.vertices.push_back({0, 0, 100});
  s.vertices.push_back({0, 0, 150});  // collinear
  s.triangles.push_back({7, 8, 9});
  s.vertices.push_back({NAN, 0, 0});
  s.triangles.push_back({1, 2, 10});
  const MeshReport m = validate(s);
  EXPECT_EQ(m.degenerate_faces, 1);
  EXPECT_EQ(m.nonfinite_vertices, 1);
  EXPECT_TRUE(contains(m.problems, "1 degenerate face (0 with a repeated vertex, 1 of zero area), e.g. faces 6"))
      << joined(m.problems);
  EXPECT_TRUE(contains(m.problems, "1 non-finite vertex (NaN or infinite coordinates), e.g. vertices 10; used by 1 face, e.g. 7"))
      << joined(m.problems);
  RepairOptions o;
  o.drop_degenerate = true;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "dropped 2 degenerate faces (0 with a repeated vertex, 1 with a non-finite vertex, 1 of zero area), e.g. faces 6, 7; removed 4 vertices"))
      << joined(lines);
  const MeshReport after = validate(s);
  EXPECT_EQ(after.vertices, 7);
  EXPECT_EQ(after.nonfinite_vertices, 0);
  EXPECT_EQ(after.degenerate_faces, 0);
}

TEST(ValidateSelfIntersection, CrossingTouchingAndOverlappingTriangles) {
  Surface crossing;
  crossing.vertices = {{0, 0, 0}, {100, 0, 0}, {0, 100, 0}, {20, 20, -50}, {20, 20, 50}, {120, 120, 0}};
  crossing.triangles = {{0, 1, 2}, {3, 4, 5}};
  MeshReport m = validate(crossing);
  EXPECT_EQ(m.self_intersections, 1);
  EXPECT_TRUE(contains(m.problems, "1 pair of intersecting faces, e.g. faces (0, 1)")) << joined(m.problems);

  Surface hinge;  // two faces on an edge at 90 degrees: they touch, they do not intersect
  hinge.vertices = {{0, 0, 0}, {100, 0, 0}, {50, 80, 0}, {50, 0, 80}};
  hinge.triangles = {{0, 1, 2}, {1, 0, 3}};
  EXPECT_EQ(validate(hinge).self_intersections, 0);

  Surface folded = hinge;  // coplanar, the third points on the same side of the edge: overlap
  folded.vertices[3] = {60, 40, 0};
  EXPECT_EQ(validate(folded).self_intersections, 1);

  Surface fan;  // sharing a vertex only, apart
  fan.vertices = {{0, 0, 0}, {100, 0, 0}, {0, 100, 0}, {-100, 0, 10}, {0, -100, 10}};
  fan.triangles = {{0, 1, 2}, {0, 3, 4}};
  EXPECT_EQ(validate(fan).self_intersections, 0);
  Surface pierce = fan;  // sharing a vertex, the other face passes through the first
  pierce.vertices[3] = {60, 10, -30};
  pierce.vertices[4] = {10, 60, 30};
  EXPECT_EQ(validate(pierce).self_intersections, 1);

  Surface split = hinge;  // identical positions at distinct indices count as shared
  split.vertices.push_back(split.vertices[0]);
  split.triangles[1] = {1, 4, 3};
  m = validate(split);
  EXPECT_EQ(m.self_intersections, 0);
  EXPECT_EQ(m.duplicate_vertices, 1);

  ValidateOptions fast;
  fast.self_intersections = false;
  m = validate(crossing, fast);
  EXPECT_EQ(m.self_intersections, 0);
  EXPECT_TRUE(contains(m.warnings, "self-intersections not checked"));
}

TEST(ValidateSelfIntersection, CubeWithAnInnerFacePokingOut) {
  Surface s = cube();
  for (auto& v : s.vertices) v *= 100;
  EXPECT_EQ(validate(s).self_intersections, 0);
  EXPECT_EQ(validate(icosphere(3, 100)).self_intersections, 0);
  s.vertices.push_back({30, 20, 50});
  s.vertices.push_back({40, 30, 50});
  s.vertices.push_back({35, 25, 150});
  s.triangles.push_back({8, 9, 10});  // crosses the top face z = 100 inside triangle 10 (y < x)
  const MeshReport m = validate(s);
  EXPECT_EQ(m.self_intersections, 1);
  EXPECT_TRUE(contains(m.problems, "e.g. faces (10, 12)")) << joined(m.problems);
  EXPECT_EQ(m.components, 2);
}

TEST(ValidateUnits, MetresMicrometresAndAbsurdCoordinates) {
  MeshReport m = validate(icosphere(2, 0.15));
  EXPECT_TRUE(contains(m.warnings, "extent 0.3 (largest bounding-box side): metres, not mm?"))
      << joined(m.warnings);
  m = validate(icosphere(2, 150000));
  EXPECT_TRUE(contains(m.warnings, "extent 300000 (largest bounding-box side): micrometres or voxel"))
      << joined(m.warnings);
  m = validate(icosphere(2, 150));
  EXPECT_TRUE(m.warnings.empty()) << joined(m.warnings);
  Surface far = icosphere(1, 150);
  far.vertices[3] = {2e6, 0, 0};
  m = validate(far);
  EXPECT_TRUE(contains(m.warnings, "1 vertex has a coordinate beyond 1e6 in absolute value, e.g. vertices 3"))
      << joined(m.warnings);
}

TEST(RepairScale, MetresToMillimetres) {
  Surface s = icosphere(2, 0.15, V3(0.01, 0.02, 1.1));
  const double v = validate(s).volume_mm3;
  RepairOptions o;
  o.scale = 1000;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "scaled coordinates by 1000")) << joined(lines);
  const MeshReport m = validate(s);
  EXPECT_TRUE(m.warnings.empty()) << joined(m.warnings);
  EXPECT_NEAR(m.bbox_mm[5] - m.bbox_mm[2], 300, 1e-9);
  EXPECT_NEAR(m.volume_mm3, v * 1e9, 1e-9 * v * 1e9);
  RepairOptions bad;
  bad.scale = -1;
  EXPECT_THROW(repair(s, bad), std::invalid_argument);
}

TEST(RepairFillHoles, SphereWithACapRemoved) {
  const double r = 100;
  Surface s = icosphere(3, r);
  const double v_full = validate(s).volume_mm3;
  std::vector<Tri> kept;
  for (const auto& t : s.triangles)
    if ((s.vertices[t[0]] + s.vertices[t[1]] + s.vertices[t[2]]).z() / 3 < 0.85 * r) kept.push_back(t);
  s.triangles = kept;
  MeshReport m = validate(s);
  ASSERT_FALSE(m.closed);
  ASSERT_EQ(m.boundary_loops, 1);
  const int rim = m.boundary_edges;
  // The lowest boundary vertex bounds the cut: everything removed and the patch lie above it.
  double z_low = r;
  std::map<std::pair<int, int>, int> uses;
  for (const auto& t : s.triangles)
    for (int k = 0; k < 3; ++k) uses[std::minmax(t[k], t[(k + 1) % 3])]++;
  for (const auto& [e, n] : uses)
    if (n == 1) z_low = std::min({z_low, s.vertices[e.first].z(), s.vertices[e.second].z()});
  const double h = r - z_low;
  const double cap = kPi * h * h * (3 * r - h) / 3;

  RepairOptions o;
  o.fill_holes_max_edges = rim - 1;  // too short: nothing filled
  Surface s2 = s;
  EXPECT_TRUE(repair(s2, o).empty());
  EXPECT_EQ(s2.triangles.size(), s.triangles.size());

  o.fill_holes_max_edges = rim;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "filled 1 hole (" + std::to_string(rim) + " boundary edges) with " +
                                  std::to_string(rim - 2) + " triangles"))
      << joined(lines);
  m = validate(s);
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(m.manifold);
  EXPECT_TRUE(m.outward);
  EXPECT_EQ(m.self_intersections, 0);
  // Only the cap's vertices, now used by nothing, remain as a problem.
  ASSERT_EQ(m.problems.size(), 1u) << joined(m.problems);
  EXPECT_TRUE(contains(m.problems, "isolated vertices")) << joined(m.problems);
  EXPECT_LE(std::abs(m.volume_mm3 - v_full), cap);
  EXPECT_LT(cap, 0.02 * v_full);
}

TEST(RepairFillHoles, InwardCapOrientedOutwardAfterClosing) {
  Surface s = icosphere(2, 100);
  std::vector<Tri> kept;
  for (const auto& t : s.triangles)
    if ((s.vertices[t[0]] + s.vertices[t[1]] + s.vertices[t[2]]).z() / 3 < 0.8 * 100) kept.push_back({t[0], t[2], t[1]});
  s.triangles = kept;  // open and inward
  RepairOptions o;
  o.orient = true;
  o.fill_holes_max_edges = 100;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "so that the closed result faces outward")) << joined(lines);
  const MeshReport m = validate(s);
  EXPECT_TRUE(m.closed);
  EXPECT_TRUE(m.outward);
}

TEST(RepairFillHoles, LeavesBareSheetsAlone) {
  Surface tri;  // a lone triangle: its rim is not a hole
  tri.vertices = {{0, 0, 0}, {100, 0, 0}, {0, 100, 0}};
  tri.triangles = {{0, 1, 2}};
  RepairOptions o;
  o.fill_holes_max_edges = 10;
  EXPECT_TRUE(repair(tri, o).empty());
  EXPECT_EQ(tri.triangles.size(), 1u);
  // A closed sphere with a fin (a dangling face on a non-manifold edge): splitting the edge to
  // build a mesh opens loops that are not holes; nothing is filled.
  Surface s = icosphere(1, 100);
  const auto e = s.triangles[0];
  s.vertices.push_back((s.vertices[e[0]] + s.vertices[e[1]]) * 0.6);
  s.triangles.push_back({e[0], e[1], int(s.vertices.size()) - 1});
  const std::size_t n = s.triangles.size();
  EXPECT_TRUE(repair(s, o).empty());
  EXPECT_EQ(s.triangles.size(), n);
}

TEST(ValidateBadMeshes, EveryReadableFileGetsAnAnswer) {
  int readable = 0, refused = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::string(PHRENIC_TEST_DATA) + "/bad-meshes")) {
    const std::string ext = e.path().extension().string();
    if (ext == ".md") continue;
    ReadResult rr;
    try {
      rr = read_surface(e.path().string());
    } catch (const InputError&) {
      ++refused;
      continue;
    }
    ++readable;
    const std::string name = e.path().filename().string();
    const MeshReport m = validate(rr.surface);
    EXPECT_EQ(m.faces, int(rr.surface.triangles.size())) << name;
    RepairOptions o;
    o.weld = o.drop_degenerate = o.orient = true;
    o.keep_largest = 1;
    o.fill_holes_max_edges = 50;
    Surface s = rr.surface;
    std::vector<std::string> lines;
    ASSERT_NO_THROW(lines = repair(s, o)) << name;
    const MeshReport after = validate(s);
    EXPECT_LE(after.components, 1) << name;
    EXPECT_EQ(after.duplicate_vertices, 0) << name;
    EXPECT_EQ(after.degenerate_faces, 0) << name;
    for (const auto& p : s.vertices) EXPECT_TRUE(p.allFinite()) << name;
  }
  EXPECT_GT(readable, 5);
  EXPECT_GT(refused, 5);
}

TEST(RepairOptionsCheck, BadInputsThrow) {
  Surface s = icosphere(1, 100);
  RepairOptions o;
  o.weld = true;
  o.weld_tolerance_mm = -1;
  EXPECT_THROW(repair(s, o), std::invalid_argument);
  s.triangles.push_back({0, 1, 999});
  EXPECT_FALSE(validate(s).problems.empty());
  EXPECT_TRUE(contains(validate(s).problems, "1 face refers to vertices out of range [0, 42), e.g. faces 80"));
  EXPECT_ANY_THROW(repair(s, RepairOptions{}));
}

TEST(RepairWeld, WithinTolerance) {
  Surface s = disc(2, 8, 100);
  // Split the disc along one spoke by copying its vertices, moved by 0.01 mm.
  const int n = int(s.vertices.size());
  for (int v : {1, 9}) s.vertices.push_back(s.vertices[v] + V3(0.01, 0, 0));  // n, n + 1
  for (int f : {0, 8, 9})  // the faces of sector 0 take the copies
    for (int& v : s.triangles[f]) v = v == 1 ? n : v == 9 ? n + 1 : v;
  MeshReport m = validate(s);
  const int open_before = m.boundary_edges;
  EXPECT_EQ(open_before, 12);
  RepairOptions o;
  o.weld = true;
  o.weld_tolerance_mm = 0.001;  // too tight
  EXPECT_TRUE(repair(s, o).empty());
  o.weld_tolerance_mm = 0.02;
  const auto lines = repair(s, o);
  EXPECT_TRUE(contains(lines, "welded 2 vertices onto others within 0.02 mm")) << joined(lines);
  m = validate(s);
  EXPECT_LT(m.boundary_edges, open_before);
  EXPECT_EQ(m.boundary_edges, 8);
  EXPECT_EQ(m.vertices, n);
}

// ---- real meshes -----------------------------------------------------------------------------

TEST(ValidateBodyParts3D, EveryMeshAgainstIndependentOracles) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(bodyparts()))
    if (e.path().extension() == ".obj") files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 13u);
  std::printf("%-48s %8s %8s %5s %8s %6s %6s %6s %10s\n", "mesh", "vertices", "faces", "comp",
              "boundary", "closed", "nm_e", "dup_v", "volume_ml");
  for (const auto& name : files) {
    const Surface s = read_obj(bodyparts(name));
    ASSERT_GT(s.triangles.size(), 0u) << name;
    const MeshReport m = validate(s);
    const Oracle o = oracle_topology(s);
    EXPECT_EQ(m.components, o.components) << name;
    EXPECT_EQ(m.boundary_edges, o.boundary_edges) << name;
    EXPECT_EQ(m.closed, o.boundary_edges == 0) << name;
    EXPECT_EQ(m.vertices, int(s.vertices.size()));
    EXPECT_EQ(m.faces, int(s.triangles.size()));
    if (m.closed) {
      const double v = oracle_volume(s);
      EXPECT_NEAR(m.volume_mm3, v, 1e-9 * std::abs(v)) << name;
    }
    char vol[32] = "-";
    if (m.closed) std::snprintf(vol, sizeof vol, "%.1f", m.volume_mm3 / 1000);
    std::printf("%-48s %8d %8d %5d %8d %6s %6d %6d %10s\n", name.c_str(), m.vertices, m.faces,
                m.components, m.boundary_edges, m.closed ? "yes" : "no", m.nonmanifold_edges,
                m.duplicate_vertices,
                vol);
    for (const auto& p : m.problems) std::printf("    %s\n", p.c_str());
    for (const auto& w : m.warnings) std::printf("    warning: %s\n", w.c_str());
    // Cross-check: the project's reader gives the same surface, hence the same report.
    ReadResult rr;
    ASSERT_NO_THROW(rr = read_surface(bodyparts(name))) << name;
    EXPECT_EQ(rr.surface.vertices, s.vertices) << name;
    EXPECT_EQ(rr.surface.triangles, s.triangles) << name;
    const MeshReport m2 = validate(rr.surface);
    EXPECT_EQ(m2.components, m.components) << name;
    EXPECT_EQ(m2.boundary_edges, m.boundary_edges) << name;
    EXPECT_EQ(m2.volume_mm3, m.volume_mm3) << name;
  }
  std::fflush(stdout);
}

// Highest point of the surface above each node of a grid over [lo, hi] (x, y), -inf where none:
// each triangle rasterised onto the grid with exact-enough barycentric coordinates.
std::vector<double> tops_on_grid(const Surface& s, const V3& lo, const V3& hi, int n) {
  std::vector<double> top(std::size_t(n) * n, -INFINITY);
  const double dx = (hi.x() - lo.x()) / n, dy = (hi.y() - lo.y()) / n;
  for (const auto& t : s.triangles) {
    const V3 &a = s.vertices[t[0]], &b = s.vertices[t[1]], &c = s.vertices[t[2]];
    const double det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (det == 0) continue;
    const int i0 = std::max(0, int(std::floor((std::min({a.x(), b.x(), c.x()}) - lo.x()) / dx - 0.5)));
    const int i1 = std::min(n - 1, int(std::ceil((std::max({a.x(), b.x(), c.x()}) - lo.x()) / dx - 0.5)));
    const int j0 = std::max(0, int(std::floor((std::min({a.y(), b.y(), c.y()}) - lo.y()) / dy - 0.5)));
    const int j1 = std::min(n - 1, int(std::ceil((std::max({a.y(), b.y(), c.y()}) - lo.y()) / dy - 0.5)));
    for (int i = i0; i <= i1; ++i)
      for (int j = j0; j <= j1; ++j) {
        const double x = lo.x() + (i + 0.5) * dx, y = lo.y() + (j + 0.5) * dy;
        const double u = ((x - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (y - a.y())) / det;
        const double v = ((b.x() - a.x()) * (y - a.y()) - (x - a.x()) * (b.y() - a.y())) / det;
        if (u < 0 || v < 0 || u + v > 1) continue;
        const double z = a.z() + u * (b.z() - a.z()) + v * (c.z() - a.z());
        double& tp = top[std::size_t(i) * n + j];
        tp = std::max(tp, z);
      }
  }
  return top;
}

TEST(RepairThoracicFace, BodyParts3DDiaphragm) {
  const Surface slab = read_obj(bodyparts("diaphragm_FMA13295.obj"));
  const MeshReport before = validate(slab);
  Surface s = slab;
  RepairOptions o;
  o.thoracic_face = true;  // +z is superior in BodyParts3D
  const auto lines = repair(s, o);
  ASSERT_EQ(lines.size(), 1u);
  std::cout << "  " << lines[0] << "\n";
  EXPECT_EQ(lines[0].find("not closed"), std::string::npos) << lines[0];
  const MeshReport m = validate(s);
  std::cout << "  thoracic face: " << m.vertices << " vertices, " << m.faces << " faces, "
            << m.boundary_edges << " boundary edges in " << m.boundary_loops << " loops, area "
            << m.area_mm2 << " mm2 (closed slab " << before.area_mm2 << " mm2)\n";
  for (const auto& p : m.problems) std::cout << "    " << p << "\n";
  EXPECT_FALSE(m.closed);
  EXPECT_EQ(m.components, 1);
  EXPECT_GT(m.boundary_edges, 0);
  EXPECT_TRUE(m.consistently_oriented);
  EXPECT_GT(m.area_mm2, 0.3 * before.area_mm2);
  EXPECT_LT(m.area_mm2, 0.6 * before.area_mm2);
  // Normals toward +z: every face by construction; the area-weighted mean normal upward.
  V3 sum = V3::Zero();
  double steep = 0;
  int up = 0;
  for (const auto& t : s.triangles) {
    const V3 n = (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]);
    sum += n / 2;
    up += n.z() > 0;
    if (n.normalized().z() < 0.2) steep += n.norm() / 2;
  }
  EXPECT_EQ(up, m.faces);
  EXPECT_GT(sum.z() / m.area_mm2, 0.25);
  std::cout << "  area-weighted mean normal z " << sum.z() / m.area_mm2 << ", area with n_z < 0.2: "
            << 100 * steep / m.area_mm2 << " %\n";
  // It is the top of the slab: seen from above, on a grid over the slab, the highest point of
  // the kept surface is the highest point of the slab in most columns.
  const V3 lo(before.bbox_mm[0], before.bbox_mm[1], 0), hi(before.bbox_mm[3], before.bbox_mm[4], 0);
  const int n = 80;
  const auto top_slab = tops_on_grid(slab, lo, hi, n), top_kept = tops_on_grid(s, lo, hi, n);
  int columns = 0, same = 0;
  for (std::size_t k = 0; k < top_slab.size(); ++k)
    if (std::isfinite(top_slab[k])) {
      ++columns;
      same += top_kept[k] == top_slab[k];
    }
  std::cout << "  columns over the slab " << columns << ", whose top the thoracic face holds "
            << same << " (" << 100.0 * same / columns << " %)\n";
  EXPECT_GT(same, 0.9 * columns);
}

}  // namespace
}  // namespace phrenic::io
