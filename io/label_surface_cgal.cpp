// label_surface(): the only file that includes CGAL's Mesh_3.
#include "io/label_surface.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Image_3.h>
#include <CGAL/Labeled_mesh_domain_3.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/facets_in_complex_3_to_triangle_mesh.h>
#include <CGAL/make_mesh_3.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "io/errors.hpp"
#include "mesh/topology.hpp"

namespace phrenic::io {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Domain = CGAL::Labeled_mesh_domain_3<K>;
using Tr = CGAL::Mesh_triangulation_3<Domain, CGAL::Default, CGAL::Sequential_tag>::type;
using C3t3 = CGAL::Mesh_complex_3_in_triangulation_3<Tr>;
using Criteria = CGAL::Mesh_criteria_3<Tr>;

// A separable Gaussian of σ (in voxels along each axis) over a grid of n[0] × n[1] × n[2], in place.
void gaussian(std::vector<float>& v, const std::array<std::int64_t, 3>& n, const Eigen::Vector3d& sigma) {
  std::vector<float> line;
  for (int axis = 0; axis < 3; ++axis) {
    if (!(sigma[axis] > 0.05)) continue;
    const int r = int(std::ceil(3 * sigma[axis]));
    std::vector<double> w(2 * r + 1);
    double sum = 0;
    for (int k = -r; k <= r; ++k) sum += w[k + r] = std::exp(-0.5 * k * k / (sigma[axis] * sigma[axis]));
    for (auto& x : w) x /= sum;
    const std::int64_t stride = axis == 0 ? 1 : axis == 1 ? n[0] : n[0] * n[1];
    const std::int64_t len = n[axis];
    line.resize(std::size_t(len));
    for (std::int64_t a = 0; a < n[0] * n[1] * n[2]; ++a) {
      if ((a / stride) % len != 0) continue;   // a is the start of a line along `axis`
      for (std::int64_t t = 0; t < len; ++t) {
        double s = 0;
        for (int k = -r; k <= r; ++k) {
          const std::int64_t u = t + k;
          if (u >= 0 && u < len) s += w[k + r] * v[std::size_t(a + u * stride)];
        }
        line[std::size_t(t)] = float(s);
      }
      for (std::int64_t t = 0; t < len; ++t) v[std::size_t(a + t * stride)] = line[std::size_t(t)];
    }
  }
}

}  // namespace

Surface label_surface(const LabelImage& image, const LabelSurfaceOptions& o) {
  const double h = image.spacing.minCoeff();
  const double sigma_mm = o.smoothing_mm < 0 ? 0.5 * h : o.smoothing_mm;
  const double size = o.facet_size_mm > 0 ? o.facet_size_mm : 2 * h;
  const double distance = o.facet_distance_mm > 0 ? o.facet_distance_mm : 0.25 * h;
  // the indicator, padded so that the smoothing and the surface close inside the grid
  const Eigen::Vector3d sigma = Eigen::Vector3d::Constant(sigma_mm).cwiseQuotient(image.spacing);
  std::array<std::int64_t, 3> pad, n;
  for (int a = 0; a < 3; ++a) {
    pad[a] = 2 + std::int64_t(std::ceil(3 * sigma[a]));
    n[a] = image.size[a] + 2 * pad[a];
  }
  std::vector<float> v(std::size_t(n[0] * n[1] * n[2]), 0.f);
  std::int64_t count = 0;
  const std::vector<std::uint8_t> in = label_indicator(image, o.labels, &count);
  for (std::int64_t k = 0; k < image.size[2]; ++k)
    for (std::int64_t j = 0; j < image.size[1]; ++j)
      for (std::int64_t i = 0; i < image.size[0]; ++i)
        if (in[std::size_t(i + image.size[0] * (j + image.size[1] * k))])
          v[std::size_t((i + pad[0]) + n[0] * ((j + pad[1]) + n[1] * (k + pad[2])))] = 1.f;
  if (count == 0) throw InputError(image.path + ": no voxel holds the labels asked for");
  gaussian(v, n, sigma);

  _image* im = _createImage(std::size_t(n[0]), std::size_t(n[1]), std::size_t(n[2]), 1, image.spacing.x(), image.spacing.y(),
                            image.spacing.z(), 4, WK_FLOAT, SGN_SIGNED);
  std::copy(v.begin(), v.end(), static_cast<float*>(im->data));
  const CGAL::Image_3 cgal_image(im);
  namespace params = CGAL::parameters;
  const Domain domain = Domain::create_gray_image_mesh_domain(cgal_image, params::iso_value = 0.5f, params::value_outside = 0.f);
  // the surface alone: no criterion on the cells, so the inside is not refined
  const Criteria criteria(params::facet_angle = 30, params::facet_size = size, params::facet_distance = distance);
  CGAL::get_default_random() = CGAL::Random(0);   // the same surface every run
  const C3t3 c3t3 = CGAL::make_mesh_3<C3t3>(domain, criteria, params::no_perturb(), params::no_exude(), params::manifold());

  std::vector<K::Point_3> points;
  std::vector<std::array<std::size_t, 3>> faces;
  CGAL::Mesh_3::internal::facets_in_complex_3_to_triangle_soup(c3t3, points, faces);
  Surface s;
  for (const auto& p : points) {
    // image coordinates (mm from the padded grid's first voxel centre) → voxel index → world
    const Eigen::Vector3d ijk(p.x() / image.spacing.x() - double(pad[0]), p.y() / image.spacing.y() - double(pad[1]),
                              p.z() / image.spacing.z() - double(pad[2]));
    s.vertices.push_back(image.world(ijk.x(), ijk.y(), ijk.z()));
  }
  for (const auto& f : faces) s.triangles.push_back({int(f[0]), int(f[1]), int(f[2])});
  // outward: each closed piece turned so that it encloses a positive volume
  mesh::orient_consistently(s.triangles);
  const std::vector<int> piece = mesh::triangle_components(s.triangles);
  const int pieces = piece.empty() ? 0 : *std::max_element(piece.begin(), piece.end()) + 1;
  std::vector<std::vector<mesh::Tri>> by_piece;
  by_piece.resize(std::size_t(pieces));
  for (size_t t = 0; t < s.triangles.size(); ++t) by_piece[std::size_t(piece[t])].push_back(s.triangles[t]);
  std::vector<char> inward(by_piece.size());
  for (size_t p = 0; p < by_piece.size(); ++p) inward[p] = mesh::signed_volume(s.vertices, by_piece[p]) < 0;
  for (size_t t = 0; t < s.triangles.size(); ++t)
    if (inward[std::size_t(piece[t])]) std::swap(s.triangles[t][1], s.triangles[t][2]);
  return s;
}

}  // namespace phrenic::io
