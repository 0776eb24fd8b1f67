// The contours of a label image, slice by slice (k = const): the boundary of the chosen labels as
// closed polygons at sub-voxel accuracy, holes kept, through OpenCV.
//
// In each slice OpenCV's findContours gives the polygons and their holes; each of its points (a
// boundary pixel's centre, the staircase) is then moved along the smoothed indicator's gradient to
// where that indicator crosses ½. So a contour lies where the labels' boundary does, not on the
// pixels.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "io/label_image.hpp"
#include "io/surface.hpp"

namespace phrenic::io {

struct ContourOptions {
  std::vector<int> labels;          // the labels inside; empty: every label but 0
  double smoothing_voxels = 0.5;    // σ of the Gaussian on each slice's indicator, in pixels, [0, 3]
  double min_area_mm2 = -1;         // a polygon enclosing less is a speck, dropped; < 0: 4 pixels' area
};

struct Contour {
  int slice = 0;                    // k
  bool hole = false;                // the boundary of a hole inside a polygon
  std::vector<Eigen::Vector3d> points;    // world (the image's frame, mm), closed (the last joins the first)
  std::vector<Eigen::Vector3d> normals;   // unit, in the slice plane, pointing out of the labels
  double area_mm2 = 0;              // enclosed
};

struct SliceContours {
  std::vector<Contour> contours;    // by slice, then as OpenCV found them
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();   // unit, across the slices, toward increasing k
  double slice_spacing_mm = 0;      // between neighbouring slices along `normal`
  std::vector<double> heights;      // of each slice that holds a contour, along `normal` (mm), ascending
  int specks = 0;                   // polygons dropped for their area
  double min_area_mm2 = 0;          // the area they were judged by
};

// Throws InputError naming the image when no voxel holds the labels, std::invalid_argument for
// options out of range.
SliceContours label_contours(const LabelImage& image, const ContourOptions& options = {});

// The contours as closed polylines (Surface::lines, no triangles) with point data "Normal" (3),
// "Slice" (k) and "Hole" (1 on a hole's boundary); write_surface writes them as VTP/VTK lines.
Surface contour_lines(const SliceContours& contours);

}  // namespace phrenic::io
