// The part of a closed, outward surface that faces a direction: a label surface's superior or
// inferior face. A lung's base, its inferior face, is the diaphragm's upper face.
//
// A triangle belongs to it when its outward normal (averaged over its neighbours, smoothing_steps
// times, so that a voxel surface's steps do not count) lies within max_angle_deg of the direction and
// no other part of the surface lies in front of it along the direction (looking back from far
// along it, the triangle is the first surface met, within depth_cells cells of a height map whose
// cell is the median edge length, plus the cell · tan θ a triangle sloped by θ spans over a cell).
// The selection is then closed (grown and shrunk by closing_rings rings of neighbours: a voxel
// surface's steps leave cracks across a face). Of the connected pieces that remain, those holding less than
// min_piece_share of the kept area are dropped (specks where the surface wrinkles), and only the
// max_pieces largest are kept when it is set (a lung mask's two bases, without the lung's face
// over the heart, which faces down too).
#pragma once
#include <vector>

#include "mesh/topology.hpp"

namespace phrenic::mesh {

struct FacingOptions {
  double max_angle_deg = 70;       // (0, 90]
  int smoothing_steps = 5;         // >= 0: passes of averaging each normal with its edge neighbours
  int closing_rings = 3;           // >= 0: cracks narrower than twice this many triangles are filled
  double depth_cells = 2;          // > 0
  double min_piece_share = 0.05;   // [0, 1)
  int max_pieces = 0;              // >= 0; 0: every piece
};

// The indices of the triangles facing `direction` (need not be unit), ascending.
std::vector<int> facing_triangles(const std::vector<Vec3>& x, const std::vector<Tri>& tris, const Vec3& direction,
                                  const FacingOptions& options = {});

}  // namespace phrenic::mesh
