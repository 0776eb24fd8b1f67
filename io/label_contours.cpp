// label_contours(): OpenCV's findContours per slice, each point moved to the smoothed indicator's ½.
#include "io/label_contours.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <algorithm>
#include <limits>
#include <stdexcept>

#include "io/errors.hpp"

namespace phrenic::io {

namespace {

// Bilinear value of a float image at (x, y) (column, row), 0 outside.
double sample(const cv::Mat& f, double x, double y) {
  const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
  const double ax = x - x0, ay = y - y0;
  const auto at = [&](int c, int r) { return (c < 0 || r < 0 || c >= f.cols || r >= f.rows) ? 0.0 : double(f.at<float>(r, c)); };
  return (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) + ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
}

// The point where the smoothed indicator f crosses ½ along the line through p with direction d
// (pixels; d points out of the labels), within ±2 pixels of p, the crossing nearest p; false
// when there is none.
bool half_crossing(const cv::Mat& f, const Eigen::Vector2d& p, const Eigen::Vector2d& d, Eigen::Vector2d& out) {
  constexpr double step = 0.25, reach = 2;
  double best = std::numeric_limits<double>::infinity();
  double prev_t = -reach, prev_v = sample(f, p.x() - reach * d.x(), p.y() - reach * d.y()) - 0.5;
  for (double t = -reach + step; t <= reach + 1e-9; t += step) {
    const double v = sample(f, p.x() + t * d.x(), p.y() + t * d.y()) - 0.5;
    if ((prev_v >= 0) != (v >= 0)) {
      double lo = prev_t, hi = t, vlo = prev_v;
      for (int it = 0; it < 30; ++it) {
        const double mid = 0.5 * (lo + hi), vm = sample(f, p.x() + mid * d.x(), p.y() + mid * d.y()) - 0.5;
        if ((vm >= 0) == (vlo >= 0)) lo = mid, vlo = vm;
        else hi = mid;
      }
      const double root = 0.5 * (lo + hi);
      if (std::abs(root) < std::abs(best)) best = root;
    }
    prev_t = t;
    prev_v = v;
  }
  if (!std::isfinite(best)) return false;
  out = p + best * d;
  return true;
}

double polygon_area(const std::vector<Eigen::Vector2d>& p) {
  double a = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector2d& u = p[i];
    const Eigen::Vector2d& v = p[(i + 1) % p.size()];
    a += u.x() * v.y() - v.x() * u.y();
  }
  return 0.5 * std::abs(a);
}

}  // namespace

SliceContours label_contours(const LabelImage& image, const ContourOptions& o) {
  if (!(o.smoothing_voxels >= 0 && o.smoothing_voxels <= 3))
    throw std::invalid_argument("contours: smoothing must lie in [0, 3] pixels");
  std::int64_t count = 0;
  const std::vector<std::uint8_t> in = label_indicator(image, o.labels, &count);
  if (count == 0) throw InputError(image.path + ": no voxel holds the labels asked for");
  const Eigen::Matrix3d A = image.voxel_to_world.topLeftCorner<3, 3>();
  SliceContours out;
  // across the slices: the normal of the (i, j) plane, toward increasing k
  out.normal = A.col(0).cross(A.col(1)).normalized();
  if (out.normal.dot(A.col(2)) < 0) out.normal = -out.normal;
  out.slice_spacing_mm = std::abs(out.normal.dot(A.col(2)));
  const double pixel_area = A.col(0).cross(A.col(1)).norm();   // mm² per pixel
  // a direction normal to the contour in pixels to one in the slice, in the world: a normal maps
  // by the inverse transpose of the in-plane axes B (B (BᵀB)⁻¹), not by B (anisotropic pixels)
  Eigen::Matrix<double, 3, 2> B;
  B << A.col(0), A.col(1);
  const Eigen::Matrix<double, 3, 2> to_world_normal = B * (B.transpose() * B).inverse();
  out.min_area_mm2 = o.min_area_mm2 < 0 ? 4 * pixel_area : o.min_area_mm2;
  const int pad = 2 + int(std::ceil(3 * o.smoothing_voxels));
  const int nx = int(image.size[0]), ny = int(image.size[1]);
  for (std::int64_t k = 0; k < image.size[2]; ++k) {
    cv::Mat mask = cv::Mat::zeros(ny + 2 * pad, nx + 2 * pad, CV_8U);
    bool any = false;
    for (int j = 0; j < ny; ++j) {
      const std::uint8_t* row = &in[std::size_t(nx * (j + std::int64_t(ny) * k))];
      std::uint8_t* dst = mask.ptr<std::uint8_t>(j + pad) + pad;
      for (int i = 0; i < nx; ++i) any |= (dst[i] = row[i]) != 0;
    }
    if (!any) continue;
    cv::Mat smooth;
    mask.convertTo(smooth, CV_32F);
    if (o.smoothing_voxels > 0.05) cv::GaussianBlur(smooth, smooth, cv::Size(0, 0), o.smoothing_voxels, o.smoothing_voxels, cv::BORDER_CONSTANT);
    std::vector<std::vector<cv::Point>> polygons;
    std::vector<cv::Vec4i> hierarchy;
    cv::findContours(mask, polygons, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
    bool kept_any = false;
    for (size_t c = 0; c < polygons.size(); ++c) {
      const auto& poly = polygons[c];
      const size_t n = poly.size();
      std::vector<Eigen::Vector2d> moved, dirs;
      for (size_t a = 0; a < n; ++a) {
        const Eigen::Vector2d p(poly[a].x, poly[a].y);
        // out of the labels: down the smoothed indicator's gradient; where it is flat (a speck's
        // centre), the polygon's own normal
        Eigen::Vector2d g(sample(smooth, p.x() + 0.5, p.y()) - sample(smooth, p.x() - 0.5, p.y()),
                          sample(smooth, p.x(), p.y() + 0.5) - sample(smooth, p.x(), p.y() - 0.5));
        Eigen::Vector2d d = -g;
        if (!(d.norm() > 1e-3)) {
          const cv::Point& u = poly[(a + n - 1) % n];
          const cv::Point& v = poly[(a + 1) % n];
          d = Eigen::Vector2d(v.y - u.y, -(v.x - u.x));
          if (!(d.norm() > 0)) continue;
        }
        d.normalize();
        Eigen::Vector2d q;
        if (!half_crossing(smooth, p, d, q)) q = p + 0.5 * d;   // no crossing near: the pixel's edge
        if (!moved.empty() && (q - moved.back()).norm() < 1e-6) continue;
        moved.push_back(q);
        dirs.push_back(d);
      }
      if (moved.size() < 3) {
        ++out.specks;
        continue;
      }
      Contour contour;
      contour.slice = int(k);
      contour.hole = hierarchy[c][3] >= 0;
      contour.area_mm2 = polygon_area(moved) * pixel_area;
      if (contour.area_mm2 < out.min_area_mm2) {
        ++out.specks;
        continue;
      }
      for (size_t a = 0; a < moved.size(); ++a) {
        contour.points.push_back(image.world(moved[a].x() - pad, moved[a].y() - pad, double(k)));
        contour.normals.push_back((to_world_normal * dirs[a]).normalized());
      }
      out.contours.push_back(std::move(contour));
      kept_any = true;
    }
    if (kept_any) out.heights.push_back(out.normal.dot(image.world(0, 0, double(k))));
  }
  std::sort(out.heights.begin(), out.heights.end());
  return out;
}

Surface contour_lines(const SliceContours& contours) {
  Surface s;
  DataArray normal{"Normal", 3, {}}, slice{"Slice", 1, {}}, hole{"Hole", 1, {}};
  for (const Contour& c : contours.contours) {
    const int first = int(s.vertices.size());
    const int n = int(c.points.size());
    for (int a = 0; a < n; ++a) {
      s.vertices.push_back(c.points[a]);
      for (int d = 0; d < 3; ++d) normal.values.push_back(c.normals[a][d]);
      slice.values.push_back(c.slice);
      hole.values.push_back(c.hole ? 1 : 0);
      s.lines.push_back({first + a, first + (a + 1) % n});
    }
  }
  s.point_data = {normal, slice, hole};
  return s;
}

}  // namespace phrenic::io
