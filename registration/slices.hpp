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
// Detection: the triangles whose normal lies within flat_angle_deg of a candidate direction
// (below) are terraces; they must cover at least min_terrace_share of the surface's footprint
// along that direction (its area seen along it: the risers hardly count there), sit at
// min_levels or more distinct heights along that direction, and those heights must be spaced by
// multiples of one spacing (within spacing_tolerance of it). Heights holding under 0.2 % of the
// terraces' area are specks, not slices, unless they sit on that spacing (a small top terrace);
// more than 5 % in specks off it is not a stack. The candidate directions are the three heaviest
// bins of the normals (up to sign), 10° apart: a steep organ's risers can outweigh its terraces,
// and a voxel surface is a stack along every axis; the stack of the thickest slices is taken. A
// smooth surface, a plane or a surface with a few flat patches is not a stack.
//
// The contours are cut at the planes between slices: halfway between the levels of the regular
// grid the terraces sit on, from the lowest level to the highest (none above the top terrace or
// below the bottom one). ContourPoint::normal is the riser triangle's, oriented as the surface's
// triangles are. The rim crossings are the surface's boundary edges cut by the same planes.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "io/label_contours.hpp"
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
  double flat_angle_deg = 0;        // how far from the direction a terrace's normal may lie (the options')
  std::vector<ContourPoint> contour;   // on the planes between the slices (contour_stack: on the slices)
  // The target surface is smooth (a label image's, contour_stack), not a staircase: its closest
  // points are matched beside the contours, not replaced by terrace pairs.
  bool smooth_surface = false;
  // Where the boundary crosses the same planes: points on the organ's rim (elsewhere the rim's
  // height is only known to a slice).
  std::vector<Eigen::Vector3d> rim_crossings;
};

// The slice stack of `surface`, or found = false with why_not. Throws std::invalid_argument for
// options out of range.
SliceStack detect_slices(const io::Surface& surface, const SliceOptions& options = {});

// A slice stack from contours known on the slices themselves (a label image's,
// io/label_contours.hpp), for the part of the organ that `surface` holds (a label surface, or its
// superior or inferior face). A contour point is kept when its closest point on `surface` lies
// within one slice spacing and off its boundary, so a face's stack leaves the rest of the organ
// out. The stack's smooth_surface is set: the surface's closest points are matched beside the
// contours, and its rim by the rim pairs (no rim crossings). The terraces are the slices. Each
// polygon is cut into pieces of at most contour_step_mm, one point each. found = false, with why_not, when no point is kept.
SliceStack contour_stack(const io::SliceContours& contours, const io::Surface& surface, double contour_step_mm = 2);

}  // namespace phrenic::registration
