// Slice-stack detection against analytic staircases: a height field over a disc whose vertices are
// snapped to the centres of 10 mm slabs (as a segmentation stacked from thick slices gives it),
// then turned and moved. What the stack's contours and rim crossings claim, that they lie on the
// organ, is checked against the height field itself.
#include "registration/slices.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <random>
#include <tuple>
#include <stdexcept>

#include "io/surface_io.hpp"
#include "test_util.hpp"

namespace phrenic::registration {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

// The organ: a dome over the disc of radius 100 mm, its rim tilted (from 12 to 42 mm high).
double height(double x, double y) { return 60 - (x * x + y * y) / 300 + 0.15 * x; }

// The dome on rings 2 mm apart (ring k: 6k vertices), its rim on the circle of radius 100.
io::Surface dome_rings() { return test::ring_mesh(50, 100, 100, 0.1, {0, 0}, height); }

// The pose of the stack in the scanner: turned 20° about (1, 2, 3), moved by (40, −30, 120).
const Matrix3d kTurn = Eigen::AngleAxisd(20 * M_PI / 180, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
const Vector3d kMove(40, -30, 120);
Vector3d placed(const Vector3d& x) { return kTurn * x + kMove; }
Vector3d unplaced(const Vector3d& y) { return kTurn.transpose() * (y - kMove); }

// Every vertex's height snapped to the centre of its slab [level(z) − s/2, level(z) + s/2).
template <typename Level>
io::Surface snapped(io::Surface s, Level level) {
  for (auto& x : s.vertices) x.z() = level(x.z());
  for (auto& x : s.vertices) x = placed(x);
  return s;
}

io::Surface ten_mm_stack() {
  return snapped(dome_rings(), [](double z) { return 10 * (std::floor(z / 10) + 0.5); });
}

TEST(Slices, FindsAStaircaseItsContoursAndItsRimCrossings) {
  const SliceStack stack = detect_slices(ten_mm_stack());
  ASSERT_TRUE(stack.found) << stack.why_not;
  EXPECT_GT(stack.direction.dot(kTurn * Vector3d::UnitZ()), std::cos(1e-6));
  EXPECT_NEAR(stack.spacing_mm, 10, 1e-9);
  EXPECT_GT(stack.terrace_share, 0.5);
  // the levels are the slab centres 15 … 65 (the dome reaches 61.7 mm), seen along the direction
  const double offset = stack.direction.dot(kMove);
  ASSERT_EQ(stack.levels.size(), 6u);
  for (std::size_t k = 0; k < stack.levels.size(); ++k) EXPECT_NEAR(stack.levels[k] - offset, 15 + 10.0 * k, 1e-9) << k;

  // Every contour point lies on a plane halfway between two terraces and, within the mesh's 2 mm
  // spacing, on the organ.
  ASSERT_GT(stack.contour.size(), 500u);
  double sum2 = 0, worst = 0, length = 0;
  for (const ContourPoint& c : stack.contour) {
    const Vector3d x = unplaced(c.point);
    const double plane = std::round((x.z() - 10) / 10) * 10 + 10;   // 20, 30, … 60
    EXPECT_NEAR(x.z(), plane, 1e-9);
    const double off = x.z() - height(x.x(), x.y());
    sum2 += off * off;
    worst = std::max(worst, std::abs(off));
    length += c.length_mm;
    EXPECT_LE(c.length_mm, SliceOptions{}.contour_step_mm + 1e-12);
    EXPECT_NEAR(c.normal.norm(), 1, 1e-12);
  }
  std::printf("  %zu contour points, %.0f mm of contour; height off the organ: RMS %.3f, worst %.3f mm\n",
              stack.contour.size(), length, std::sqrt(sum2 / stack.contour.size()), worst);
  EXPECT_LT(std::sqrt(sum2 / stack.contour.size()), 0.3);
  EXPECT_LT(worst, 1.0);
  // the organ's contour at height P is the circle (x − 22.5)² + y² = 300 (60 − P) + 22.5², the
  // part of it within the disc; their lengths summed over the planes, by fine sampling:
  double expected = 0;
  for (double plane = 20; plane <= 60; plane += 10) {
    const double r = std::sqrt(300 * (60 - plane) + 22.5 * 22.5);
    const int n = 100000;
    for (int k = 0; k < n; ++k) {
      const double angle = 2 * M_PI * (k + 0.5) / n;
      if (std::hypot(22.5 + r * std::cos(angle), r * std::sin(angle)) <= 100) expected += 2 * M_PI * r / n;
    }
  }
  // the cut through the 2 mm mesh zigzags about the circle: measured 1576 mm against 1436
  EXPECT_GT(length, expected);
  EXPECT_LT(length, 1.15 * expected);

  // The rim climbs from 12 to 42 mm and back: it crosses the planes at 20, 30 and 40 mm twice each.
  ASSERT_EQ(stack.rim_crossings.size(), 6u);
  for (const Vector3d& y : stack.rim_crossings) {
    const Vector3d x = unplaced(y);
    EXPECT_NEAR(std::hypot(x.x(), x.y()), 100, 0.01);
    EXPECT_NEAR(x.z(), height(x.x(), x.y()), 0.5);
  }
}

// A steep organ (a paraboloid 80 mm high over a disc of radius 30 mm) voxelised on 2 × 2 mm
// columns and 10 mm slices: every column inside the disc a flat top at its slice's centre, walls
// where neighbouring tops differ (split at every level, so the mesh is conforming), a wall down
// to level 0 at the disc's edge. Its walls outweigh its tops and are stacks themselves, along x
// and y at the 2 mm column size.
io::Surface voxel_stack() {
  const int n = 30;   // columns across
  const auto top = [](double x, double y) { return 80 * (1 - (x * x + y * y) / 900); };
  const auto inside = [&](int i, int j) {
    const double x = -30 + 2 * (i + 0.5), y = -30 + 2 * (j + 0.5);
    return i >= 0 && j >= 0 && i < n && j < n && top(x, y) > 0;
  };
  const auto level = [&](int i, int j) {
    return inside(i, j) ? int(std::floor(top(-30 + 2 * (i + 0.5), -30 + 2 * (j + 0.5)) / 10)) : -1;
  };
  io::Surface s;
  std::map<std::tuple<int, int, int>, int> ids;   // (corner i, corner j, height index: 2 level + 1 or 0 for the base)
  const auto vertex = [&](int i, int j, int h) {
    const auto key = std::make_tuple(i, j, h);
    if (const auto found = ids.find(key); found != ids.end()) return found->second;
    s.vertices.emplace_back(-30 + 2.0 * i, -30 + 2.0 * j, h == 0 ? 0.0 : 10.0 * ((h - 1) / 2) + 5);
    return ids[key] = int(s.vertices.size()) - 1;
  };
  const auto height_index = [](int l) { return l < 0 ? 0 : 2 * l + 1; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      if (!inside(i, j)) continue;
      const int h = height_index(level(i, j));
      s.triangles.push_back({vertex(i, j, h), vertex(i + 1, j, h), vertex(i + 1, j + 1, h)});
      s.triangles.push_back({vertex(i, j, h), vertex(i + 1, j + 1, h), vertex(i, j + 1, h)});
      // walls toward every lower neighbour (outside counts as the base), one slice at a time
      const std::array<std::array<int, 4>, 4> sides = {{{1, 0, 1, 1}, {-1, 0, 0, 0}, {0, 1, 0, 1}, {0, -1, 0, 0}}};
      for (const auto& [di, dj, ci, cj] : sides) {
        const int other = level(i + di, j + dj);
        if (other >= level(i, j)) continue;
        // the shared edge's corners (p, q)
        const int pi = i + ci, pj = j + cj, qi = di != 0 ? pi : pi + 1, qj = di != 0 ? pj + 1 : pj;
        for (int l = level(i, j); l > other; --l) {
          const int a = height_index(l), b = height_index(l - 1);
          s.triangles.push_back({vertex(pi, pj, a), vertex(qi, qj, a), vertex(qi, qj, b)});
          s.triangles.push_back({vertex(pi, pj, a), vertex(qi, qj, b), vertex(pi, pj, b)});
        }
      }
    }
  return s;
}

TEST(Slices, AVoxelStackIsFoundAlongItsThickSlices) {
  const io::Surface s = voxel_stack();
  double tops = 0, walls = 0;
  for (const auto& t : s.triangles) {
    const Vector3d n = (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]);
    (std::abs(n.z()) > 0.99 * n.norm() ? tops : walls) += 0.5 * n.norm();
  }
  std::printf("  tops %.0f mm², walls %.0f mm²\n", tops, walls);
  EXPECT_GT(walls, 2 * tops);   // each of the x and y walls outweighs the tops
  const SliceStack stack = detect_slices(s);
  ASSERT_TRUE(stack.found) << stack.why_not;
  EXPECT_NEAR(std::abs(stack.direction.z()), 1, 1e-12);
  EXPECT_NEAR(stack.spacing_mm, 10, 1e-9);
}

TEST(Slices, TheDirectionDoesNotDependOnOrientationOrPhase) {
  io::Surface stack = ten_mm_stack();
  const SliceStack a = detect_slices(stack);
  for (auto& t : stack.triangles) std::swap(t[1], t[2]);
  const SliceStack b = detect_slices(stack);
  const SliceStack c = detect_slices(snapped(dome_rings(), [](double z) { return 10 * (std::floor((z - 3) / 10) + 0.5) + 3; }));
  ASSERT_TRUE(a.found && b.found && c.found);
  EXPECT_LT((a.direction - b.direction).norm(), 1e-12);
  EXPECT_LT((a.direction - c.direction).norm(), 1e-9);
  EXPECT_EQ(a.contour.size(), b.contour.size());
  EXPECT_NEAR(c.spacing_mm, 10, 1e-9);
}

TEST(Slices, SmoothNoisyAndRealSurfacesAreNotStacks) {
  io::Surface smooth = dome_rings();
  const SliceStack s = detect_slices(smooth);
  EXPECT_FALSE(s.found);
  EXPECT_NE(s.why_not.find("terraces"), std::string::npos) << s.why_not;
  EXPECT_TRUE(s.contour.empty());
  // the stack with 0.3 mm of noise on every vertex: no triangle stays flat
  io::Surface noisy = ten_mm_stack();
  std::mt19937 random(3);
  std::normal_distribution<double> noise(0, 0.3);
  for (auto& x : noisy.vertices) x += Vector3d(noise(random), noise(random), noise(random));
  EXPECT_FALSE(detect_slices(noisy).found);
  // the authors' MRI diaphragm and the BodyParts3D one
  EXPECT_FALSE(detect_slices(io::read_surface(test::camitk("diaphragm.pml")).surface).found);
  EXPECT_FALSE(detect_slices(io::read_surface(std::string(PHRENIC_TEST_DATA) + "/bodyparts3d/diaphragm_FMA13295.obj").surface).found);
}

TEST(Slices, APlaneTwoTerracesOrUnevenTerracesAreNotAStack) {
  const SliceStack plane = detect_slices(snapped(dome_rings(), [](double) { return 0.0; }));
  EXPECT_FALSE(plane.found);
  EXPECT_NE(plane.why_not.find("1 heights"), std::string::npos) << plane.why_not;
  const SliceStack two = detect_slices(snapped(dome_rings(), [](double z) { return z < 50 ? 0.0 : 30.0; }));
  EXPECT_FALSE(two.found);
  EXPECT_NE(two.why_not.find("2 heights"), std::string::npos) << two.why_not;
  const SliceStack uneven = detect_slices(snapped(dome_rings(), [](double z) { return z < 40 ? 0.0 : z < 60 ? 10.0 : 23.0; }));
  EXPECT_FALSE(uneven.found);
  EXPECT_NE(uneven.why_not.find("not evenly spaced"), std::string::npos) << uneven.why_not;
  // a missing level is allowed: the gaps are multiples of one spacing
  const SliceStack gap = detect_slices(snapped(dome_rings(), [](double z) { return z < 40 ? 0.0 : z < 60 ? 10.0 : 30.0; }));
  EXPECT_TRUE(gap.found) << gap.why_not;
  EXPECT_NEAR(gap.spacing_mm, 10, 1e-9);
}

TEST(Slices, RefusesBadOptions) {
  const io::Surface s = ten_mm_stack();
  const auto refuses = [&](auto change) {
    SliceOptions o;
    change(o);
    EXPECT_THROW(detect_slices(s, o), std::invalid_argument);
  };
  refuses([](SliceOptions& o) { o.flat_angle_deg = 0; });
  refuses([](SliceOptions& o) { o.flat_angle_deg = 45; });
  refuses([](SliceOptions& o) { o.min_terrace_share = 0; });
  refuses([](SliceOptions& o) { o.min_levels = 1; });
  refuses([](SliceOptions& o) { o.spacing_tolerance = 0.5; });
  refuses([](SliceOptions& o) { o.contour_step_mm = NAN; });
  refuses([](SliceOptions& o) { o.contour_step_mm = 0; });
  refuses([](SliceOptions& o) { o.contour_step_mm = INFINITY; });
  refuses([](SliceOptions& o) { o.spacing_tolerance = 0; });
  refuses([](SliceOptions& o) { o.min_terrace_share = 1.5; });
  io::Surface bad = s;
  bad.triangles[7][1] = int(bad.vertices.size());
  EXPECT_THROW(detect_slices(bad), std::invalid_argument);
  EXPECT_FALSE(detect_slices(io::Surface{}).found);
}

}  // namespace
}  // namespace phrenic::registration
