#include "registration/distance.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>

#include "mesh/topology.hpp"

namespace phrenic::registration {

namespace {

using Eigen::Vector3d;

// A triangle is "thin" when its area is small against its longest edge (2·area / longest² ≤ 1e-2,
// about the sine of its smallest angle for a needle; or zero area): the fast path's dot-product region tests and its
// normal lose accuracy there (the normal of a sliver of height w and length L is only known to
// about eps·L/w in double), so thin triangles take the exact path below.
bool is_thin(const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const double l2 = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return (b - a).cross(c - a).squaredNorm() <= 1e-4 * l2 * l2;
}

// The thin path computes in quadruple precision (GCC's __float128, in software; thin triangles
// are rare), where the differences of double coordinates are exact and the normal is good to
// far below a double's rounding even for a sliver of height 1e-9 mm. Squared distances are
// compared, so no square root is needed.
#ifdef __SIZEOF_FLOAT128__
using Wide = __float128;
#else
using Wide = long double;
#endif

struct WideVector {
  Wide x, y, z;
  WideVector operator-(const WideVector& o) const { return {x - o.x, y - o.y, z - o.z}; }
  WideVector operator+(const WideVector& o) const { return {x + o.x, y + o.y, z + o.z}; }
  WideVector operator*(Wide s) const { return {x * s, y * s, z * s}; }
  Wide dot(const WideVector& o) const { return x * o.x + y * o.y + z * o.z; }
  WideVector cross(const WideVector& o) const { return {y * o.z - z * o.y, z * o.x - x * o.z, x * o.y - y * o.x}; }
};

WideVector wide(const Vector3d& v) { return {Wide(v.x()), Wide(v.y()), Wide(v.z())}; }
Vector3d narrow(const WideVector& v) { return {double(v.x), double(v.y), double(v.z)}; }

struct WidePoint {
  WideVector point;
  Feature feature;
};

// The point of segment [a, b] closest to p (a zero-length segment is its point).
// `at_a`, `at_b`, `inside` are the features reported for the three outcomes.
WidePoint closest_on_segment(const WideVector& p, const WideVector& a, const WideVector& b, Feature at_a,
                             Feature at_b, Feature inside) {
  const WideVector ab = b - a;
  const Wide len2 = ab.dot(ab);
  const Wide t = len2 > 0 ? (p - a).dot(ab) / len2 : Wide(0);
  if (t <= 0) return {a, at_a};
  if (t >= 1) return {b, at_b};
  return {a + ab * t, inside};
}

// The thin path: the best of the three edges and, when p projects inside the triangle, the
// projection. Any misjudged "inside" near an edge is covered by that edge.
TrianglePoint closest_on_thin_triangle(const Vector3d& pd, const Vector3d& ad, const Vector3d& bd,
                                       const Vector3d& cd) {
  const WideVector p = wide(pd), a = wide(ad), b = wide(bd), c = wide(cd);
  WidePoint best = closest_on_segment(p, a, b, Feature::VertexA, Feature::VertexB, Feature::EdgeAB);
  Wide best_d2 = (p - best.point).dot(p - best.point);
  const auto consider = [&](const WidePoint& candidate) {
    const WideVector d = p - candidate.point;
    const Wide d2 = d.dot(d);
    if (d2 < best_d2) best = candidate, best_d2 = d2;
  };
  consider(closest_on_segment(p, b, c, Feature::VertexB, Feature::VertexC, Feature::EdgeBC));
  consider(closest_on_segment(p, c, a, Feature::VertexC, Feature::VertexA, Feature::EdgeCA));
  const WideVector n = (b - a).cross(c - a);
  const Wide n2 = n.dot(n);
  if (n2 > 0) {
    const WideVector q = p - n * ((p - a).dot(n) / n2);
    const bool inside = (b - a).cross(q - a).dot(n) >= 0 && (c - b).cross(q - b).dot(n) >= 0 &&
                        (a - c).cross(q - c).dot(n) >= 0;
    if (inside) consider({q, Feature::Face});
  }
  return {narrow(best.point), best.feature};
}

// The fast path (Ericson, Real-Time Collision Detection §5.1.5): classify p into the Voronoi
// region of a vertex, an edge or the face by dot products, then project. In the face region
// the projection along the unit normal is more accurate than Ericson's barycentric point
// (error about eps/sin rather than eps/sin² of the triangle's angles).
TrianglePoint closest_on_fat_triangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                      const Vector3d& c, const Vector3d& unit_normal) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Feature::VertexA};
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Feature::VertexB};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return {a + (d1 / (d1 - d3)) * ab, Feature::EdgeAB};
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, Feature::VertexC};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return {a + (d2 / (d2 - d6)) * ac, Feature::EdgeCA};
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0)
    return {b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b), Feature::EdgeBC};
  return {p - (p - a).dot(unit_normal) * unit_normal, Feature::Face};
}

// Squared distance from p to the box [lo, hi] (0 inside).
inline double box_distance2(const float lo[3], const float hi[3], const Vector3d& p) {
  // At most one of the two gaps is positive on each axis.
  const double dx = std::max(lo[0] - p[0], 0.0) + std::max(p[0] - hi[0], 0.0);
  const double dy = std::max(lo[1] - p[1], 0.0) + std::max(p[1] - hi[1], 0.0);
  const double dz = std::max(lo[2] - p[2], 0.0) + std::max(p[2] - hi[2], 0.0);
  return dx * dx + dy * dy + dz * dz;
}

int edge_of_feature(Feature f) {
  return f == Feature::EdgeAB ? 0 : f == Feature::EdgeBC ? 1 : 2;
}

int corner_of_feature(Feature f) {
  return f == Feature::VertexA ? 0 : f == Feature::VertexB ? 1 : 2;
}

bool is_vertex(Feature f) {
  return f == Feature::VertexA || f == Feature::VertexB || f == Feature::VertexC;
}

// The largest float ≤ x and the smallest float ≥ x (box corners rounded outwards).
float float_below(double x) {
  const float f = float(x);
  return double(f) > x ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float float_above(double x) {
  const float f = float(x);
  return double(f) < x ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}

// Spreads the low 10 bits of x to every third bit (for a 30-bit Morton code).
std::uint32_t spread_bits(std::uint32_t x) {
  x &= 0x3ff;
  x = (x | x << 16) & 0x030000ff;
  x = (x | x << 8) & 0x0300f00f;
  x = (x | x << 4) & 0x030c30c3;
  x = (x | x << 2) & 0x09249249;
  return x;
}

// The points' indices in Morton (Z-curve) order on a 1024³ grid over their box: neighbours in
// the list are neighbours in space, so consecutive queries walk the same part of the hierarchy
// (from cache, not from memory). Sorted by a three-pass radix sort on the 30-bit codes.
std::vector<int> morton_order(const std::vector<Vector3d>& points) {
  Eigen::AlignedBox3d box;
  for (const auto& p : points)
    if (p.allFinite()) box.extend(p);
  const Vector3d lo = box.isEmpty() ? Vector3d::Zero() : box.min();
  const double extent = box.isEmpty() ? 1.0 : std::max(box.sizes().maxCoeff(), 1e-300);
  const double scale = 1023.0 / extent;
  const std::size_t n = points.size();
  std::vector<std::uint32_t> key(n), key_next(n);
  std::vector<int> order(n), order_next(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t code = 0;
    if (points[i].allFinite())
      for (int k = 0; k < 3; ++k) code |= spread_bits(std::uint32_t((points[i][k] - lo[k]) * scale)) << k;
    key[i] = code;
    order[i] = int(i);
  }
  for (int shift = 0; shift < 30; shift += 10) {
    std::vector<std::size_t> start(1025, 0);
    for (std::size_t i = 0; i < n; ++i) ++start[((key[i] >> shift) & 0x3ff) + 1];
    for (int b = 0; b < 1024; ++b) start[b + 1] += start[b];
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t at = start[(key[i] >> shift) & 0x3ff]++;
      key_next[at] = key[i];
      order_next[at] = order[i];
    }
    key.swap(key_next);
    order.swap(order_next);
  }
  return order;
}

}  // namespace

TrianglePoint closest_point_on_triangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                        const Vector3d& c) {
  if (is_thin(a, b, c)) return closest_on_thin_triangle(p, a, b, c);
  return closest_on_fat_triangle(p, a, b, c, (b - a).cross(c - a).normalized());
}

SurfaceDistance::SurfaceDistance(const io::Surface& surface) {
  if (surface.triangles.empty()) throw std::invalid_argument("distance: the surface has no triangles");
  const int nv = int(surface.vertices.size());
  for (int i = 0; i < nv; ++i)
    if (!surface.vertices[i].allFinite())
      throw std::invalid_argument("distance: vertex " + std::to_string(i) + " is not finite");
  for (std::size_t t = 0; t < surface.triangles.size(); ++t)
    for (int v : surface.triangles[t])
      if (v < 0 || v >= nv)
        throw std::invalid_argument("distance: triangle " + std::to_string(t) + " names vertex " +
                                    std::to_string(v) + " of " + std::to_string(nv));

  const int nt = int(surface.triangles.size());
  corners_ = surface.triangles;
  std::vector<int> order(nt);
  std::vector<Vector3d> centroids(nt);
  for (int t = 0; t < nt; ++t) {
    order[t] = t;
    const auto& f = surface.triangles[t];
    centroids[t] = (surface.vertices[f[0]] + surface.vertices[f[1]] + surface.vertices[f[2]]) / 3;
  }
  // Leaves are appended to triangles_ in depth-first order, so a leaf's triangles are contiguous.
  triangles_.reserve(nt);
  nodes_.reserve(std::max(1, nt / kLeafSize));
  build(surface.vertices, order, centroids, 0, nt);
  leaf_slot_.assign(nt, -1);
  for (int s = 0; s < nt; ++s) leaf_slot_[triangles_[s].index] = s;
  compute_pseudo_normals(surface);
}

// Makes the node for triangles order[begin, end) and returns its index: the range is split at
// the median centroid along its longest extent.
int SurfaceDistance::build(const std::vector<Vector3d>& vertices, std::vector<int>& order,
                           const std::vector<Vector3d>& centroids, int begin, int end) {
  const int index = int(nodes_.size());
  nodes_.emplace_back();
  const int mid = begin + (end - begin + 1) / 2;
  if (end - begin >= 2) {
    Eigen::AlignedBox3d extent;
    for (int i = begin; i < end; ++i) extent.extend(centroids[order[i]]);
    int axis = 0;
    extent.sizes().maxCoeff(&axis);
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                     [&](int s, int t) { return centroids[s][axis] < centroids[t][axis]; });
  }
  const int ranges[2][2] = {{begin, mid}, {mid, end}};
  for (int side = 0; side < 2; ++side) {
    const int b = ranges[side][0], e = ranges[side][1];
    Node& node = nodes_[index];
    if (b == e) {  // the empty second half of a one-triangle surface: a box nothing is near
      node.child[side] = 0;
      node.count[side] = 0;
      for (int k = 0; k < 3; ++k) {
        node.lo[side][k] = std::numeric_limits<float>::infinity();
        node.hi[side][k] = -std::numeric_limits<float>::infinity();
      }
      continue;
    }
    Eigen::AlignedBox3d box;
    for (int i = b; i < e; ++i)
      for (int v : corners_[order[i]]) box.extend(vertices[v]);
    int child = 0, count = 0;
    if (e - b <= kLeafSize) {
      child = int(triangles_.size());
      count = e - b;
      for (int i = b; i < e; ++i) triangles_.push_back(make_triangle(vertices, order[i]));
    } else {
      child = build(vertices, order, centroids, b, e);
    }
    Node& built = nodes_[index];  // build() may have grown nodes_
    built.child[side] = child;
    built.count[side] = count;
    for (int k = 0; k < 3; ++k) {
      built.lo[side][k] = float_below(box.min()[k]);
      built.hi[side][k] = float_above(box.max()[k]);
    }
  }
  return index;
}

// The leaf record of triangle t: its corners and the data of its distance lower bound.
SurfaceDistance::Triangle SurfaceDistance::make_triangle(const std::vector<Vector3d>& vertices, int t) const {
  const auto& f = corners_[t];
  const Vector3d &a = vertices[f[0]], &b = vertices[f[1]], &c = vertices[f[2]];
  const bool thin = is_thin(a, b, c);
  const Vector3d normal = thin ? Vector3d::Zero() : Vector3d((b - a).cross(c - a).normalized());
  const Vector3d centroid = (a + b + c) / 3;
  const double radius = std::sqrt(std::max(
      {(a - centroid).squaredNorm(), (b - centroid).squaredNorm(), (c - centroid).squaredNorm()}));
  return {a, b, c, normal, centroid, normal.dot(centroid), radius, t, thin};
}

// Pseudo-normals (Bærentzen & Aanæs 2005): the sign of (p − q)·N at the closest point q is right
// for every feature when N is the face normal on a face, the sum of the two face normals on an
// edge and the angle-weighted sum of face normals at a vertex.
void SurfaceDistance::compute_pseudo_normals(const io::Surface& surface) {
  const int nt = int(corners_.size()), nv = int(surface.vertices.size());
  face_normal_.assign(nt, Vector3d::Zero());
  vertex_normal_.assign(nv, Vector3d::Zero());
  for (int t = 0; t < nt; ++t) {
    const auto& f = corners_[t];
    const Vector3d n = (surface.vertices[f[1]] - surface.vertices[f[0]]).cross(surface.vertices[f[2]] - surface.vertices[f[0]]);
    const double len = n.norm();
    if (!(len > 0)) continue;  // zero area: no normal, no weight
    face_normal_[t] = n / len;
    for (int k = 0; k < 3; ++k) {
      const Vector3d u = surface.vertices[f[(k + 1) % 3]] - surface.vertices[f[k]];
      const Vector3d w = surface.vertices[f[(k + 2) % 3]] - surface.vertices[f[k]];
      vertex_normal_[f[k]] += std::atan2(u.cross(w).norm(), u.dot(w)) * face_normal_[t];
    }
  }

  // Edges: every side of every triangle (a degenerate side a → a too), from the mesh core's table.
  // Signs need no non-manifold edge and no flipped neighbour, degenerate sides included (stricter
  // than mesh::consistently_oriented, which skips them).
  const mesh::EdgeTable et = mesh::edge_table(corners_);
  edge_normal_.assign(nt, {Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero()});
  edge_on_boundary_.assign(nt, {false, false, false});
  vertex_on_boundary_.assign(nv, false);
  bool consistent = true;
  for (const auto& e : et.edges) {
    const mesh::EdgeTable::Use* uses = &et.uses[e.first];
    Vector3d sum = Vector3d::Zero();
    for (int k = 0; k < e.count; ++k) sum += face_normal_[uses[k].face];
    if (e.count > 2) consistent = false;                                       // non-manifold edge
    if (e.count == 2 && uses[0].forward == uses[1].forward) consistent = false;  // flipped neighbour
    for (int k = 0; k < e.count; ++k) {
      edge_normal_[uses[k].face][uses[k].corner] = sum;
      edge_on_boundary_[uses[k].face][uses[k].corner] = e.count == 1;
    }
    if (e.count == 1) {
      const auto& f = corners_[uses[0].face];
      vertex_on_boundary_[f[uses[0].corner]] = true;
      vertex_on_boundary_[f[(uses[0].corner + 1) % 3]] = true;
    }
  }
  signed_available_ = consistent;
}

// Tests the triangle in leaf slot `slot` against the best answer so far.
inline void SurfaceDistance::test_triangle(int slot, const Vector3d& p, Closest& best, double& best_d2) const {
  const Triangle& t = triangles_[slot];
  const double h = t.normal.dot(p) - t.offset;
  const double rest = best_d2 - h * h;
  if (rest <= 0) return;
  const double r = std::sqrt(std::max((p - t.centroid).squaredNorm() - h * h, 0.0)) - t.radius;
  if (r > 0 && r * r >= rest) return;
  const TrianglePoint q = t.thin ? closest_on_thin_triangle(p, t.a, t.b, t.c)
                                 : closest_on_fat_triangle(p, t.a, t.b, t.c, t.normal);
  const double d2 = (p - q.point).squaredNorm();
  if (d2 < best_d2) {
    best_d2 = d2;
    best.point = q.point;
    best.feature = q.feature;
    best.triangle = t.index;
  }
}

// Depth-first descent, nearer child first; a subtree whose box is no nearer than the best
// answer so far is skipped (pruning only: the answer is exact).
void SurfaceDistance::search(const Vector3d& p, Closest& best, double& best_d2) const {
  struct Entry {
    double d2;
    int child, count;
  };
  Entry stack[128];
  int top = 0;
  stack[top++] = {0.0, 0, 0};
  while (top > 0) {
    const Entry e = stack[--top];
    if (e.d2 >= best_d2) continue;
    if (e.count > 0) {
      for (int s = e.child; s < e.child + e.count; ++s) test_triangle(s, p, best, best_d2);
      continue;
    }
    const Node& n = nodes_[e.child];
    const double d0 = box_distance2(n.lo[0], n.hi[0], p), d1 = box_distance2(n.lo[1], n.hi[1], p);
    const int near = d1 < d0 ? 1 : 0, far = 1 - near;
    const double dn = near ? d1 : d0, df = near ? d0 : d1;
    assert(top + 2 <= 128);
    if (df < best_d2) stack[top++] = {df, n.child[far], n.count[far]};
    if (dn < best_d2) stack[top++] = {dn, n.child[near], n.count[near]};
  }
}

// Distance, sign and boundary flag of the answer found.
void SurfaceDistance::finish(const Vector3d& p, Closest& best) const {
  if (best.triangle < 0) return;  // a non-finite query point
  best.distance = (p - best.point).norm();
  const auto& f = corners_[best.triangle];
  if (best.feature == Feature::Face) {
    best.on_boundary = false;
  } else if (is_vertex(best.feature)) {
    best.on_boundary = vertex_on_boundary_[f[corner_of_feature(best.feature)]];
  } else {
    best.on_boundary = edge_on_boundary_[best.triangle][edge_of_feature(best.feature)];
  }
  if (!signed_available_) return;
  const Vector3d& normal = best.feature == Feature::Face ? face_normal_[best.triangle]
                           : is_vertex(best.feature)     ? vertex_normal_[f[corner_of_feature(best.feature)]]
                                                         : edge_normal_[best.triangle][edge_of_feature(best.feature)];
  best.signed_distance = (p - best.point).dot(normal) < 0 ? -best.distance : best.distance;
}

Closest SurfaceDistance::closest(const Vector3d& p) const {
  Closest best;
  double best_d2 = std::numeric_limits<double>::infinity();
  search(p, best, best_d2);
  finish(p, best);
  return best;
}

Closest SurfaceDistance::closest(const Vector3d& p, int hint_triangle) const {
  Closest best;
  double best_d2 = std::numeric_limits<double>::infinity();
  if (hint_triangle >= 0 && hint_triangle < int(leaf_slot_.size()))
    test_triangle(leaf_slot_[hint_triangle], p, best, best_d2);
  search(p, best, best_d2);
  finish(p, best);
  return best;
}

std::vector<Closest> SurfaceDistance::closest_all(const std::vector<Vector3d>& points, int threads,
                                                  const std::vector<int>& hints) const {
  if (!hints.empty() && hints.size() != points.size())
    throw std::invalid_argument("distance: " + std::to_string(hints.size()) + " hints for " +
                                std::to_string(points.size()) + " points");
  std::vector<Closest> out(points.size());
  const std::vector<int> order = morton_order(points);
  const auto answer = [&](std::size_t k) {
    const int i = order[k];
    out[i] = hints.empty() ? closest(points[i]) : closest(points[i], hints[i]);
  };
  if (threads <= 0) threads = int(std::max(1u, std::thread::hardware_concurrency()));
  constexpr std::size_t kChunk = 1024;
  const std::size_t chunks = (points.size() + kChunk - 1) / kChunk;
  threads = int(std::min<std::size_t>(std::size_t(threads), std::max<std::size_t>(1, chunks)));
  // Workers take chunks from a shared counter; each point's answer depends on that point only.
  std::atomic<std::size_t> next{0};
  const auto work = [&] {
    for (std::size_t c; (c = next.fetch_add(1)) < chunks;)
      for (std::size_t i = c * kChunk; i < std::min(points.size(), (c + 1) * kChunk); ++i) answer(i);
  };
  std::vector<std::thread> pool;
  try {
    for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  } catch (const std::system_error&) {
    // No more threads to be had: the ones started and this one share the chunks left.
  }
  work();
  for (auto& t : pool) t.join();
  return out;
}

}  // namespace phrenic::registration
