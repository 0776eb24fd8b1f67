// OpenCV behind report/render.hpp: an orthographic painter's-algorithm renderer of a surface
// coloured per triangle, with a colour bar and a title.
#include "report/render.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace phrenic::report {
namespace {

using V3 = Eigen::Vector3d;

constexpr int kShift = 4;                      // fillConvexPoly's fractional bits: 1/16 pixel
constexpr double kOne = 1 << kShift;
const cv::Scalar kBackground(242, 242, 242);   // BGR, light grey so that white (0) still shows
const cv::Scalar kInk(40, 40, 40);
constexpr double kGrey = 150.0 / 255.0;        // NaN
constexpr double kAmbient = 0.3;               // shade = ambient + (1 - ambient) |cos|
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// Diverging map, linear in RGB from blue (59, 76, 192) at t = -1 through white at 0 to red
// (180, 4, 38) at t = +1 (Moreland's cool-warm end colours); OpenCV 4.6 has no diverging map.
cv::Vec3d diverging_rgb(double t) {
  t = std::clamp(t, -1.0, 1.0);
  const cv::Vec3d end = t < 0 ? cv::Vec3d(59, 76, 192) / 255.0 : cv::Vec3d(180, 4, 38) / 255.0;
  const double a = std::abs(t);
  return (1 - a) * cv::Vec3d(1, 1, 1) + a * end;
}

cv::Scalar bgr(const cv::Vec3d& rgb, double shade) {
  return cv::Scalar(255 * shade * rgb[2], 255 * shade * rgb[1], 255 * shade * rgb[0]);
}

std::string tick_label(double v) {
  char buf[32];
  const double a = std::abs(v);
  if (a >= 1000 && a < 1e6)
    std::snprintf(buf, sizeof buf, "%.0f", v);
  else
    std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

cv::Size text_size(const std::string& s, double scale, int thickness, int* baseline) {
  return cv::getTextSize(s, kFont, scale, thickness, baseline);
}

cv::Point fixed(double x, double y) {
  return cv::Point(static_cast<int>(std::lround(x * kOne)), static_cast<int>(std::lround(y * kOne)));
}

}  // namespace

std::vector<unsigned char> render_png(const io::Surface& surface, const std::vector<double>& values,
                                      const View& view, const Picture& picture) {
  const auto& verts = surface.vertices;
  if (values.size() != verts.size())
    throw std::invalid_argument("render_png: " + std::to_string(values.size()) + " values for " +
                                std::to_string(verts.size()) + " vertices");
  if (surface.triangles.empty()) throw std::invalid_argument("render_png: the surface has no triangle");
  const int n = static_cast<int>(verts.size());
  for (const auto& t : surface.triangles)
    for (int i : t)
      if (i < 0 || i >= n) throw std::invalid_argument("render_png: a triangle indexes vertex " + std::to_string(i));
  if (picture.width < 64 || picture.height < 64)
    throw std::invalid_argument("render_png: the picture must be at least 64 x 64 pixels");
  if (!(picture.range_mm >= 0) || !std::isfinite(picture.range_mm))
    throw std::invalid_argument("render_png: range_mm must be finite and >= 0");
  if (!(view.toward.norm() > 0) || !view.toward.allFinite())
    throw std::invalid_argument("render_png: the view direction is zero");

  // Camera frame: d along the view, u screen up (up made orthogonal to d), r = d x u screen right.
  const V3 d = view.toward.normalized();
  V3 u = view.up - view.up.dot(d) * d;
  if (!(u.norm() > 1e-9 * view.up.norm()) || !u.allFinite()) {  // up along the view: any perpendicular
    u = d.unitOrthogonal();
  }
  u.normalize();
  const V3 r = d.cross(u);

  double range = picture.range_mm;
  if (range == 0) {
    for (double v : values)
      if (std::isfinite(v)) range = std::max(range, std::abs(v));
    if (range == 0) range = 1;
  }

  // Per triangle: screen corners, depth, colour.
  struct Tri {
    double depth;
    cv::Vec3d rgb;
    double shade;
    std::array<Eigen::Vector2d, 3> p;
  };
  std::vector<Tri> tris;
  tris.reserve(surface.triangles.size());
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (const auto& t : surface.triangles) {
    const V3 &a = verts[t[0]], &b = verts[t[1]], &c = verts[t[2]];
    if (!a.allFinite() || !b.allFinite() || !c.allFinite()) continue;
    Tri tri;
    const V3 normal = (b - a).cross(c - a);
    const double len = normal.norm();
    tri.shade = kAmbient + (1 - kAmbient) * (len > 0 ? std::abs(normal.dot(d)) / len : 0.0);
    tri.depth = (a + b + c).dot(d) / 3;
    const double mean = (values[t[0]] + values[t[1]] + values[t[2]]) / 3;
    tri.rgb = std::isnan(mean) ? cv::Vec3d(kGrey, kGrey, kGrey) : diverging_rgb(mean / range);
    for (int k = 0; k < 3; ++k) {
      const V3& v = verts[t[k]];
      tri.p[k] = Eigen::Vector2d(v.dot(r), v.dot(u));
      xmin = std::min(xmin, tri.p[k].x()), xmax = std::max(xmax, tri.p[k].x());
      ymin = std::min(ymin, tri.p[k].y()), ymax = std::max(ymax, tri.p[k].y());
    }
    tris.push_back(tri);
  }

  const int W = picture.width, H = picture.height;
  cv::Mat img(H, W, CV_8UC3, kBackground);

  // Title: at the top, shrunk to fit the width.
  int top = 8;
  if (!picture.title.empty()) {
    double scale = 0.55;
    int base = 0;
    cv::Size ts = text_size(picture.title, scale, 1, &base);
    if (ts.width > W - 16) {
      scale *= double(W - 16) / ts.width;
      ts = text_size(picture.title, scale, 1, &base);
    }
    cv::putText(img, picture.title, cv::Point((W - ts.width) / 2, 8 + ts.height), kFont, scale, kInk, 1,
                cv::LINE_AA);
    top = 8 + ts.height + base + 8;
  }

  // Colour bar on the right: units above, ticks at +range (top), 0, -range (bottom).
  const double label_scale = 0.4;
  const std::string labels[3] = {tick_label(range), "0", tick_label(-range)};
  int base = 0, label_w = 0;
  for (const auto& s : labels) label_w = std::max(label_w, text_size(s, label_scale, 1, &base).width);
  const cv::Size units_size = text_size(picture.units, label_scale, 1, &base);
  const int label_h = text_size("0", label_scale, 1, &base).height;
  const int bar_w = 14;
  const int bar_region = 10 + bar_w + 5 + std::max(label_w, units_size.width - bar_w - 5) + 8;
  const int bar_x = W - bar_region + 10;
  const int units_y = top + units_size.height;  // baseline of the units, above the bar
  const int bar_top = units_y + 8 + label_h / 2, bar_bottom = H - 8 - label_h / 2;
  if (bar_bottom - bar_top >= 8) {
    for (int y = bar_top; y <= bar_bottom; ++y) {
      const double t = 1 - 2.0 * (y - bar_top) / (bar_bottom - bar_top);
      cv::rectangle(img, cv::Point(bar_x, y), cv::Point(bar_x + bar_w - 1, y), bgr(diverging_rgb(t), 1),
                    cv::FILLED);
    }
    cv::rectangle(img, cv::Point(bar_x - 1, bar_top - 1), cv::Point(bar_x + bar_w, bar_bottom + 1), kInk, 1);
    cv::putText(img, picture.units, cv::Point(bar_x, units_y), kFont, label_scale, kInk, 1, cv::LINE_AA);
    const int tick_y[3] = {bar_top, (bar_top + bar_bottom) / 2, bar_bottom};
    for (int k = 0; k < 3; ++k) {
      cv::line(img, cv::Point(bar_x + bar_w, tick_y[k]), cv::Point(bar_x + bar_w + 3, tick_y[k]), kInk, 1);
      cv::putText(img, labels[k], cv::Point(bar_x + bar_w + 5, tick_y[k] + label_h / 2), kFont, label_scale,
                  kInk, 1, cv::LINE_AA);
    }
  }

  // The plot box left of the bar, with a margin; the surface's screen bounds fitted into it.
  const double box_x0 = 8, box_x1 = std::max(box_x0 + 1, double(W - bar_region));
  const double box_y0 = top, box_y1 = std::max(box_y0 + 1, double(H - 8));
  const double margin = 0.05 * std::min(box_x1 - box_x0, box_y1 - box_y0);
  const double avail_w = std::max(1.0, box_x1 - box_x0 - 2 * margin);
  const double avail_h = std::max(1.0, box_y1 - box_y0 - 2 * margin);
  double scale = 1;
  if (!tris.empty()) {
    const double ew = xmax - xmin, eh = ymax - ymin;
    if (ew > 0 || eh > 0) scale = std::min(ew > 0 ? avail_w / ew : INFINITY, eh > 0 ? avail_h / eh : INFINITY);
  }
  const double cx = (xmin + xmax) / 2, cy = (ymin + ymax) / 2;
  const double px = (box_x0 + box_x1) / 2, py = (box_y0 + box_y1) / 2;

  // Painter's order: farthest (largest depth along d) first; ties by input order (deterministic).
  std::vector<int> order(tris.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int i, int j) { return tris[i].depth > tris[j].depth; });
  for (int i : order) {
    const Tri& t = tris[i];
    cv::Point pts[3];
    for (int k = 0; k < 3; ++k)
      pts[k] = fixed(px + (t.p[k].x() - cx) * scale, py - (t.p[k].y() - cy) * scale);
    // (OpenCV fills the interior solid and blends only the anti-aliased outline over it, so
    // neighbours sharing an edge leave no background seam between them.)
    cv::fillConvexPoly(img, pts, 3, bgr(t.rgb, t.shade), cv::LINE_AA, kShift);
  }

  std::vector<unsigned char> png;
  if (!cv::imencode(".png", img, png)) throw std::runtime_error("render_png: PNG encoding failed");
  return png;
}

std::vector<View> standard_views(const Eigen::Vector3d& superior, const Eigen::Vector3d& left) {
  const V3 anterior = left.cross(superior);
  return {
      View{"anterior", -anterior, superior},
      View{"left", -left, superior},
      View{"superior", -superior, anterior},
  };
}

std::string base64(const std::vector<unsigned char>& bytes) {
  static const char* abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = bytes[i] << 16 | bytes[i + 1] << 8 | bytes[i + 2];
    out += abc[v >> 18 & 63], out += abc[v >> 12 & 63], out += abc[v >> 6 & 63], out += abc[v & 63];
  }
  if (i + 1 == bytes.size()) {
    const unsigned v = bytes[i] << 16;
    out += abc[v >> 18 & 63], out += abc[v >> 12 & 63], out += "==";
  } else if (i + 2 == bytes.size()) {
    const unsigned v = bytes[i] << 16 | bytes[i + 1] << 8;
    out += abc[v >> 18 & 63], out += abc[v >> 12 & 63], out += abc[v >> 6 & 63], out += '=';
  }
  return out;
}

}  // namespace phrenic::report
