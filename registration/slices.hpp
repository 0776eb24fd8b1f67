// A target rebuilt from thick slices: its terraces, and the contours its risers hold.
//
// A surface segmented on thick slices (10 mm MRI slices, say) and stacked is a staircase: flat
// terraces, one per slice, joined by steep risers. Its terraces lie flat whatever the slope of
// the organ beneath, so closest points on them pull a smooth surface toward the steps (up to half
// a slice off). What a staircase does hold exactly is where each riser is: the organ crosses the
// plane halfway between two terraces at the riser, whichever way the stack was built (terraces at
// the slices' centres with risers across their boundaries, or voxel faces with terraces on the
// boundaries). detect_slices() finds the stack and cuts its risers with those mid-planes; the
// elastic stage then matches the moving surface to these contours (nonrigid.hpp).
//
// Detection: the triangles whose normal lies within flat_angle_deg of the direction most of the
// area faces are terraces; they must cover at least min_terrace_share of the surface's footprint
// along that direction (its area seen along it: the risers hardly count there), sit at
// min_levels or more distinct heights along that direction, and those heights must be spaced by
// multiples of one spacing (within spacing_tolerance of it). A smooth surface, a plane or a
// surface with a few flat patches is not a stack.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::registration {

struct SliceOptions {
  double flat_angle_deg = 2;        // a terrace's normal within this of the stack direction, (0, 45)
  double min_terrace_share = 0.5;   // of the surface's footprint along the direction, (0, 1]
  int min_levels = 3;               // >= 2
  double spacing_tolerance = 0.1;   // a gap's distance to a multiple of the spacing, as a share of it, (0, 0.5)
  double contour_step_mm = 2;       // longest piece of contour one point stands for, > 0
};

// A point where a riser crosses a mid-plane, standing for a piece of the contour.
struct ContourPoint {
  Eigen::Vector3d point;
  Eigen::Vector3d normal;           // the riser triangle's unit normal
  double length_mm = 0;             // of the contour piece it stands for
};

struct SliceStack {
  bool found = false;
  std::string why_not;              // when not found: the test that failed
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();   // unit, across the slices
  double spacing_mm = 0;
  std::vector<double> levels;       // terrace heights along direction (mm), ascending
  double terrace_share = 0;         // of the footprint along direction
  std::vector<ContourPoint> contour;   // on the mid-planes between consecutive levels
  // Where the boundary crosses the same planes: points on the organ's rim (elsewhere the rim's
  // height is only known to a slice).
  std::vector<Eigen::Vector3d> rim_crossings;
};

// The slice stack of `surface`, or found = false with why_not. Throws std::invalid_argument for
// options out of range.
SliceStack detect_slices(const io::Surface& surface, const SliceOptions& options = {});

}  // namespace phrenic::registration
