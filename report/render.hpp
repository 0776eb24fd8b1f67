// Pictures for the HTML report: a surface coloured by a per-vertex value (a distance, a
// displacement), seen orthographically, as PNG bytes to embed as data: URIs. OpenCV draws them,
// behind this header (it appears in no header).
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::report {

struct View {
  std::string name;
  Eigen::Vector3d toward = -Eigen::Vector3d::UnitZ();  // the direction the camera looks along (need not be unit)
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();       // screen up (projected orthogonal to toward)
};

struct Picture {
  int width = 520, height = 420;  // pixels, each at least 64
  double range_mm = 0;            // colour scale is [-range, +range]; 0: the largest |value| (1 if all zero)
  std::string title;              // drawn at the top (ASCII: OpenCV's Hershey fonts)
  std::string units = "mm";
};

// A PNG (bytes) of the surface seen orthographically from `view`, each triangle filled with the
// colour of its vertices' mean value on a diverging map (blue negative, white 0, red positive;
// values beyond the range take the end colours), shaded by |cos| of its normal to the view (both
// sides lit), drawn back to front (painter's order by mean depth), fitted to the frame with a
// margin, with a vertical colour bar labelled in `units` (ticks at -range, 0, +range) and the
// title. Values: one per vertex; a triangle with a NaN vertex is grey. Deterministic: the same
// input gives the same bytes. std::invalid_argument if values.size() != vertices.size(), the
// surface has no triangle, a triangle indexes no vertex, toward is zero, or the picture is
// smaller than 64 x 64 or its range negative or not finite.
std::vector<unsigned char> render_png(const io::Surface& surface, const std::vector<double>& values,
                                      const View& view, const Picture& picture);

// The three standard views for a patient frame given by unit vectors superior and left, with
// anterior = left x superior (a right-handed frame: in RAS or LPS world coordinates this is the
// true anterior, not a mirror image):
//   "anterior" (from the front: toward = -anterior, up = superior; patient's left on screen right),
//   "left"     (from the patient's left: toward = -left, up = superior; anterior on screen left),
//   "superior" (from above: toward = -superior, up = anterior; patient's right on screen right).
std::vector<View> standard_views(const Eigen::Vector3d& superior, const Eigen::Vector3d& left);

// RFC 4648 base64 (standard alphabet, '=' padding) of bytes, for data: URIs.
std::string base64(const std::vector<unsigned char>& bytes);

}  // namespace phrenic::report
