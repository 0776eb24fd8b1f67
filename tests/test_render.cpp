// Report pictures (report/render.hpp): the PNG decodes to the requested size, a square's colour
// follows its value's sign (red +, blue -, grey NaN), the picture is not blank, an edge-on view
// still renders, the bytes are deterministic, the standard views' frame, base64 against RFC 4648's
// test vectors, and what render_png refuses.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/surface.hpp"
#include "report/render.hpp"

namespace phrenic::report {
namespace {

using V3 = Eigen::Vector3d;

// An n x n grid of squares (2 triangles each) on [-1, 1]^2 in the plane z = 0.
io::Surface square(int n = 4) {
  io::Surface s;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) s.vertices.emplace_back(-1 + 2.0 * i / n, -1 + 2.0 * j / n, 0);
  auto id = [n](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      s.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      s.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return s;
}

// A bumpy sheet z = 0.3 sin(2x) cos(2y) with values = z: shading and colours vary.
io::Surface bumpy(std::vector<double>* values, int n = 40) {
  io::Surface s = square(n);
  values->clear();
  for (auto& v : s.vertices) {
    v.z() = 0.3 * std::sin(2 * v.x()) * std::cos(2 * v.y());
    values->push_back(10 * v.z());
  }
  return s;
}

cv::Mat decode(const std::vector<unsigned char>& png) {
  return cv::imdecode(png, cv::IMREAD_COLOR);  // BGR
}

const View kFront{"front", V3(0, 0, -1), V3(0, 1, 0)};  // looking down -z at the z = 0 square

// The colour at the centre of the plot (left of the colour bar), averaged over a 5 x 5 patch.
cv::Vec3d centre_bgr(const cv::Mat& img, int bar_px = 80) {
  const int cx = (img.cols - bar_px) / 2, cy = img.rows / 2;
  cv::Vec3d sum(0, 0, 0);
  for (int y = cy - 2; y <= cy + 2; ++y)
    for (int x = cx - 2; x <= cx + 2; ++x) sum += cv::Vec3d(img.at<cv::Vec3b>(y, x));
  return sum / 25.0;
}

TEST(Render, DecodesToTheRequestedSize) {
  const io::Surface s = square();
  for (auto [w, h] : {std::pair{520, 420}, std::pair{300, 200}, std::pair{64, 64}, std::pair{1001, 333}}) {
    Picture pic;
    pic.width = w, pic.height = h, pic.title = "size";
    const auto png = render_png(s, std::vector<double>(s.vertices.size(), 0.5), kFront, pic);
    ASSERT_GT(png.size(), 8u);
    EXPECT_EQ(png[1], 'P');
    EXPECT_EQ(png[2], 'N');
    EXPECT_EQ(png[3], 'G');
    const cv::Mat img = decode(png);
    ASSERT_FALSE(img.empty());
    EXPECT_EQ(img.cols, w);
    EXPECT_EQ(img.rows, h);
  }
}

TEST(Render, PositiveIsRedNegativeIsBlue) {
  const io::Surface s = square();
  const cv::Vec3d red = centre_bgr(decode(render_png(s, std::vector<double>(s.vertices.size(), 1.0), kFront, {})));
  EXPECT_GT(red[2], 150);              // R
  EXPECT_LT(red[0], 80);               // B
  EXPECT_LT(red[1], 80);               // G
  const cv::Vec3d blue = centre_bgr(decode(render_png(s, std::vector<double>(s.vertices.size(), -1.0), kFront, {})));
  EXPECT_GT(blue[0], 150);
  EXPECT_LT(blue[2], 100);
  EXPECT_GT(blue[0], blue[1] + 60);
  // Seen from behind (toward +z) the square is lit the same: |cos|.
  const View back{"back", V3(0, 0, 1), V3(0, 1, 0)};
  const cv::Vec3d red_back =
      centre_bgr(decode(render_png(s, std::vector<double>(s.vertices.size(), 1.0), back, {})));
  EXPECT_NEAR(red_back[2], red[2], 2);
  // Zero is white (the front-facing square is unshaded), and a range twice the value is paler.
  const cv::Vec3d white = centre_bgr(decode(render_png(s, std::vector<double>(s.vertices.size(), 0.0), kFront, {})));
  for (int c = 0; c < 3; ++c) EXPECT_GT(white[c], 245);
  Picture wide;
  wide.range_mm = 2;
  const cv::Vec3d pale = centre_bgr(decode(render_png(s, std::vector<double>(s.vertices.size(), 1.0), kFront, wide)));
  EXPECT_GT(pale[2], red[2] - 5);
  EXPECT_GT(pale[1], red[1] + 60);  // halfway to white
}

TEST(Render, MostlyRedInTheMiddle) {
  const io::Surface s = square(8);
  const cv::Mat img = decode(render_png(s, std::vector<double>(s.vertices.size(), 1.0), kFront, {}));
  // The square fills most of the plot box: count red pixels in its central third.
  const int x0 = (img.cols - 80) / 3, x1 = 2 * (img.cols - 80) / 3, y0 = img.rows / 3, y1 = 2 * img.rows / 3;
  int red = 0, total = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x, ++total) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      red += p[2] > 150 && p[1] < 80 && p[0] < 80;
    }
  EXPECT_GT(red, 0.98 * total);  // no seams between the anti-aliased triangles
}

TEST(Render, NaNIsGrey) {
  const io::Surface s = square();
  const cv::Vec3d grey = centre_bgr(decode(render_png(
      s, std::vector<double>(s.vertices.size(), std::numeric_limits<double>::quiet_NaN()), kFront, {})));
  EXPECT_NEAR(grey[0], grey[1], 3);
  EXPECT_NEAR(grey[1], grey[2], 3);
  EXPECT_GT(grey[0], 100);
  EXPECT_LT(grey[0], 200);  // not the background
}

TEST(Render, NotBlank) {
  std::vector<double> values;
  const io::Surface s = bumpy(&values);
  Picture pic;
  pic.title = "bumpy sheet";
  const View oblique{"oblique", V3(-1, -1, -1.5), V3(0, 0, 1)};
  const cv::Mat img = decode(render_png(s, values, oblique, pic));
  std::set<int> colours;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      colours.insert(p[0] << 16 | p[1] << 8 | p[2]);
    }
  EXPECT_GT(colours.size(), 500u);
  // Both ends of the map appear somewhere (the colour bar at least).
  bool reddish = false, bluish = false;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      reddish |= p[2] > 150 && p[0] < 60;
      bluish |= p[0] > 150 && p[2] < 80;
    }
  EXPECT_TRUE(reddish);
  EXPECT_TRUE(bluish);
  if (const char* out = std::getenv("PHRENIC_RENDER_PNG")) {  // to look at it
    const auto png = render_png(s, values, oblique, pic);
    if (FILE* f = std::fopen(out, "wb")) {
      std::fwrite(png.data(), 1, png.size(), f);
      std::fclose(f);
    }
  }
}

TEST(Render, EdgeOnViewStillRenders) {
  const io::Surface s = square();
  const View edge{"edge", V3(1, 0, 0), V3(0, 0, 1)};  // along the square's plane
  Picture pic;
  pic.width = 200, pic.height = 150;
  const cv::Mat img = decode(render_png(s, std::vector<double>(s.vertices.size(), 1.0), edge, pic));
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 200);
  EXPECT_EQ(img.rows, 150);
  // Up along the view: some perpendicular is chosen, still a picture.
  const View degenerate{"degenerate", V3(0, 0, -1), V3(0, 0, 2)};
  EXPECT_FALSE(decode(render_png(s, std::vector<double>(s.vertices.size(), 1.0), degenerate, pic)).empty());
}

TEST(Render, Deterministic) {
  std::vector<double> values;
  const io::Surface s = bumpy(&values, 20);
  Picture pic;
  pic.title = "twice";
  const View v{"v", V3(0.3, -1, -0.7), V3(0, 0, 1)};
  const auto a = render_png(s, values, v, pic), b = render_png(s, values, v, pic);
  EXPECT_EQ(a, b);
  values[0] += 5;  // and it depends on its input
  EXPECT_NE(render_png(s, values, v, pic), a);
}

TEST(Render, PaintersOrderDrawsTheNearSquareOnTop) {
  // A red square at z = 0 and a blue one at z = 1, seen from +z (toward -z): blue is nearer.
  io::Surface s = square(2);
  const int n = static_cast<int>(s.vertices.size());
  const io::Surface lifted = square(2);
  for (const auto& v : lifted.vertices) s.vertices.push_back(v + V3(0, 0, 1));
  for (const auto& t : lifted.triangles) s.triangles.push_back({t[0] + n, t[1] + n, t[2] + n});
  std::vector<double> values(2 * n, 1.0);
  std::fill(values.begin() + n, values.end(), -1.0);
  const cv::Vec3d from_above = centre_bgr(decode(render_png(s, values, kFront, {})));
  EXPECT_GT(from_above[0], from_above[2] + 60);  // blue
  const View below{"below", V3(0, 0, 1), V3(0, 1, 0)};
  const cv::Vec3d from_below = centre_bgr(decode(render_png(s, values, below, {})));
  EXPECT_GT(from_below[2], from_below[0] + 60);  // red
}

TEST(Render, StandardViews) {
  const V3 superior(0, 0, 1), left(1, 0, 0);  // LPS: x left, y posterior, z superior
  const auto views = standard_views(superior, left);
  ASSERT_EQ(views.size(), 3u);
  EXPECT_EQ(views[0].name, "anterior");
  EXPECT_EQ(views[1].name, "left");
  EXPECT_EQ(views[2].name, "superior");
  const V3 anterior(0, -1, 0);
  EXPECT_TRUE(views[0].toward.normalized().isApprox(-anterior));  // camera in front, looking back
  EXPECT_TRUE(views[0].up.isApprox(superior));
  EXPECT_TRUE(views[1].toward.normalized().isApprox(-left));
  EXPECT_TRUE(views[2].toward.normalized().isApprox(-superior));
  EXPECT_TRUE(views[2].up.normalized().isApprox(anterior));
  // Seen from the front, the patient's left is on the screen's right (screen right = toward x up).
  EXPECT_GT(views[0].toward.cross(views[0].up).dot(left), 0.99);
}

TEST(Render, Base64Rfc4648) {
  auto b = [](const std::string& s) { return base64(std::vector<unsigned char>(s.begin(), s.end())); };
  EXPECT_EQ(b(""), "");
  EXPECT_EQ(b("f"), "Zg==");
  EXPECT_EQ(b("fo"), "Zm8=");
  EXPECT_EQ(b("foo"), "Zm9v");
  EXPECT_EQ(b("foob"), "Zm9vYg==");
  EXPECT_EQ(b("fooba"), "Zm9vYmE=");
  EXPECT_EQ(b("foobar"), "Zm9vYmFy");
  EXPECT_EQ(base64({0xff, 0xfe, 0x00}), "//4A");
}

TEST(Render, Refuses) {
  const io::Surface s = square();
  const std::vector<double> ok(s.vertices.size(), 0.0);
  EXPECT_THROW(render_png(s, std::vector<double>(s.vertices.size() - 1, 0.0), kFront, {}), std::invalid_argument);
  EXPECT_THROW(render_png(s, std::vector<double>(s.vertices.size() + 1, 0.0), kFront, {}), std::invalid_argument);
  io::Surface no_triangle = s;
  no_triangle.triangles.clear();
  EXPECT_THROW(render_png(no_triangle, ok, kFront, {}), std::invalid_argument);
  io::Surface bad_index = s;
  bad_index.triangles[0][1] = static_cast<int>(s.vertices.size());
  EXPECT_THROW(render_png(bad_index, ok, kFront, {}), std::invalid_argument);
  EXPECT_THROW(render_png(s, ok, View{"zero", V3::Zero(), V3(0, 1, 0)}, {}), std::invalid_argument);
  Picture tiny;
  tiny.width = 10;
  EXPECT_THROW(render_png(s, ok, kFront, tiny), std::invalid_argument);
  Picture negative;
  negative.range_mm = -1;
  EXPECT_THROW(render_png(s, ok, kFront, negative), std::invalid_argument);
}

}  // namespace
}  // namespace phrenic::report
