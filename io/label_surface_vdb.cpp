// label_surface(): the only file that includes OpenVDB. The smoothed indicator is copied into a
// sparse VDB grid (its constant inside and outside become tiles) and its ½ iso-surface is meshed
// by OpenVDB's volumeToMesh (TBB-parallel), quads split along their shorter diagonal.
#include "io/label_surface.hpp"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/VolumeToMesh.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "io/errors.hpp"
#include "mesh/topology.hpp"

namespace phrenic::io {

namespace {

// A separable Gaussian of σ (in voxels along each axis) over a grid of n[0] × n[1] × n[2], in place.
void gaussian(std::vector<float>& v, const std::array<std::int64_t, 3>& n, const Eigen::Vector3d& sigma) {
  std::vector<float> line;
  for (int axis = 0; axis < 3; ++axis) {
    if (!(sigma[axis] > 0.05)) continue;
    const int r = int(std::ceil(3 * sigma[axis]));
    std::vector<float> w(std::size_t(2 * r + 1));
    double sum = 0;
    for (int k = -r; k <= r; ++k) sum += w[std::size_t(k + r)] = float(std::exp(-0.5 * k * k / (sigma[axis] * sigma[axis])));
    for (auto& x : w) x = float(x / sum);
    const std::int64_t stride = axis == 0 ? 1 : axis == 1 ? n[0] : n[0] * n[1];
    const std::int64_t len = n[axis];
    line.resize(std::size_t(len));
    // every line along `axis`: its start runs over the other two axes
    const std::int64_t outer = axis == 2 ? 1 : n[2], inner = axis == 0 ? n[1] : axis == 1 ? n[0] : n[0] * n[1];
    for (std::int64_t o = 0; o < outer; ++o)
      for (std::int64_t q = 0; q < inner; ++q) {
        const std::int64_t a = axis == 0 ? (q + n[1] * o) * n[0] : axis == 1 ? q + o * n[0] * n[1] : q;
        float* p = &v[std::size_t(a)];
        for (std::int64_t t = 0; t < len; ++t) {
          float s = 0;
          const std::int64_t lo = std::max<std::int64_t>(-r, -t), hi = std::min<std::int64_t>(r, len - 1 - t);
          for (std::int64_t k = lo; k <= hi; ++k) s += w[std::size_t(k + r)] * p[(t + k) * stride];
          line[std::size_t(t)] = s;
        }
        for (std::int64_t t = 0; t < len; ++t) p[t * stride] = line[std::size_t(t)];
      }
  }
}

}  // namespace

Surface label_surface(const LabelImage& image, const LabelSurfaceOptions& o) {
  if (!(o.adaptivity >= 0 && o.adaptivity <= 1)) throw std::invalid_argument("label surface: adaptivity must lie in [0, 1]");
  const double h = image.spacing.minCoeff();
  const double sigma_mm = o.smoothing_mm < 0 ? 0.5 * h : o.smoothing_mm;
  std::int64_t count = 0;
  const std::vector<std::uint8_t> in = label_indicator(image, o.labels, &count);
  if (count == 0) throw InputError(image.path + ": no voxel holds the labels asked for");
  // the labels' bounding box, padded so that the smoothing and the surface close inside it
  std::array<std::int64_t, 3> lo = {image.size[0], image.size[1], image.size[2]}, hi = {-1, -1, -1};
  for (std::int64_t k = 0; k < image.size[2]; ++k)
    for (std::int64_t j = 0; j < image.size[1]; ++j) {
      const std::uint8_t* row = &in[std::size_t(image.size[0] * (j + image.size[1] * k))];
      for (std::int64_t i = 0; i < image.size[0]; ++i)
        if (row[i]) {
          lo = {std::min(lo[0], i), std::min(lo[1], j), std::min(lo[2], k)};
          hi = {std::max(hi[0], i), std::max(hi[1], j), std::max(hi[2], k)};
        }
    }
  const Eigen::Vector3d sigma = Eigen::Vector3d::Constant(sigma_mm).cwiseQuotient(image.spacing);
  std::array<std::int64_t, 3> origin, n;   // the padded box: its first voxel (may be negative) and size
  for (int a = 0; a < 3; ++a) {
    const std::int64_t pad = 2 + std::int64_t(std::ceil(3 * sigma[a]));
    origin[a] = lo[a] - pad;
    n[a] = hi[a] - lo[a] + 1 + 2 * pad;
  }
  std::vector<float> v(std::size_t(n[0] * n[1] * n[2]), 0.f);
  for (std::int64_t k = lo[2]; k <= hi[2]; ++k)
    for (std::int64_t j = lo[1]; j <= hi[1]; ++j)
      for (std::int64_t i = lo[0]; i <= hi[0]; ++i)
        if (in[std::size_t(i + image.size[0] * (j + image.size[1] * k))])
          v[std::size_t((i - origin[0]) + n[0] * ((j - origin[1]) + n[1] * (k - origin[2])))] = 1.f;
  gaussian(v, n, sigma);

  static std::once_flag initialised;
  std::call_once(initialised, [] { openvdb::initialize(); });
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.f);
  const openvdb::CoordBBox box(openvdb::Coord(0, 0, 0), openvdb::Coord(int(n[0] - 1), int(n[1] - 1), int(n[2] - 1)));
  const openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, v.data());
  openvdb::tools::copyFromDense(dense, *grid, 1e-4f);
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(*grid, points, triangles, quads, 0.5, o.adaptivity);

  Surface s;
  s.vertices.reserve(points.size());
  for (const auto& p : points)
    s.vertices.push_back(image.world(double(p.x()) + double(origin[0]), double(p.y()) + double(origin[1]), double(p.z()) + double(origin[2])));
  s.triangles.reserve(triangles.size() + 2 * quads.size());
  for (const auto& t : triangles) s.triangles.push_back({int(t[0]), int(t[1]), int(t[2])});
  for (const auto& q : quads) {
    const bool short02 = (s.vertices[q[0]] - s.vertices[q[2]]).squaredNorm() <= (s.vertices[q[1]] - s.vertices[q[3]]).squaredNorm();
    if (short02) {
      s.triangles.push_back({int(q[0]), int(q[1]), int(q[2])});
      s.triangles.push_back({int(q[0]), int(q[2]), int(q[3])});
    } else {
      s.triangles.push_back({int(q[0]), int(q[1]), int(q[3])});
      s.triangles.push_back({int(q[1]), int(q[2]), int(q[3])});
    }
  }
  mesh::drop_degenerate_and_duplicate(s.triangles);
  // outward: each closed piece turned so that it encloses a positive volume
  mesh::orient_consistently(s.triangles);
  const std::vector<int> piece = mesh::triangle_components(s.triangles);
  const int pieces = piece.empty() ? 0 : *std::max_element(piece.begin(), piece.end()) + 1;
  std::vector<std::vector<mesh::Tri>> by_piece(static_cast<std::size_t>(pieces));
  for (size_t t = 0; t < s.triangles.size(); ++t) by_piece[std::size_t(piece[t])].push_back(s.triangles[t]);
  std::vector<char> inward(by_piece.size());
  for (size_t p = 0; p < by_piece.size(); ++p) inward[p] = mesh::signed_volume(s.vertices, by_piece[p]) < 0;
  for (size_t t = 0; t < s.triangles.size(); ++t)
    if (inward[std::size_t(piece[t])]) std::swap(s.triangles[t][1], s.triangles[t][2]);
  return s;
}

}  // namespace phrenic::io
