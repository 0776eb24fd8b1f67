// The part of a closed, outward surface that faces a direction: a label surface's superior or
// inferior face (a lung's base, its inferior face, is the diaphragm's upper face), and the
// thoracic-face repair's per-face rule. A triangle is kept when
//  1. its normal, averaged smoothing_steps times with its edge neighbours', lies within
//     max_angle_deg of the direction;
//  2. nothing lies in front of it along the direction: on a height map of cells of the median
//     edge length, within depth_cells cells plus the cell · tan θ its own slope θ spans;
//  3. after a closing by closing_rings rings (a voxel surface's steps leave cracks), its piece
//     holds min_piece_share of the area and is among the max_pieces largest.
// docs/labels.md says how the defaults were set.
#pragma once
#include <vector>

#include "mesh/topology.hpp"

namespace phrenic::mesh {

struct FacingOptions {
  double max_angle_deg = 70;       // (0, 90]
  int smoothing_steps = 5;         // >= 0: passes of averaging each normal with its edge neighbours
  int closing_rings = 3;           // >= 0: cracks narrower than twice this many triangles are filled
  double depth_cells = 2;          // > 0; infinite: no visibility test
  double min_piece_share = 0.05;   // [0, 1)
  int max_pieces = 0;              // >= 0; 0: every piece
};

// The indices of the triangles facing `direction` (need not be unit), ascending.
std::vector<int> facing_triangles(const std::vector<Vec3>& x, const std::vector<Tri>& tris, const Vec3& direction,
                                  const FacingOptions& options = {});

}  // namespace phrenic::mesh
