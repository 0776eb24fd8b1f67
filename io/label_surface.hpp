// A surface from a label image: the boundary of the chosen labels, smooth and closed, through
// OpenVDB's volumeToMesh on the image's (Gaussian-smoothed) indicator of those labels, iso-value ½.
#pragma once
#include <string>
#include <vector>

#include "io/label_image.hpp"
#include "io/surface.hpp"

namespace phrenic::io {

struct LabelSurfaceOptions {
  std::vector<int> labels;          // the labels inside; empty: every label but 0
  double smoothing_mm = -1;         // σ of the Gaussian on the indicator; < 0: 0.5 × the smallest spacing
  double adaptivity = 0;            // OpenVDB's, [0, 1]: 0 a vertex in every crossed cell, more merges flat parts
};

// Which part of a label surface is wanted: all of it, or the part facing superior (+z, in RAS and
// LPS alike) or inferior (−z), mesh/facing.hpp.
enum class Face { All, Superior, Inferior };

// "", "all", "superior" or "inferior"; InputError naming `where` otherwise.
Face parse_face(const std::string& text, const std::string& where);
const char* face_name(Face face);

// The triangles of `surface` facing `face`, as a surface of their own (the vertices they use, in
// order), in its `max_pieces` largest pieces (0: all). InputError naming `name` when no triangle
// faces that way.
Surface facing_part(const Surface& surface, Face face, const std::string& name, int max_pieces = 0);

// The surface in the image's world frame (RAS, mm), outward, closed where the labels are closed
// (the image's outside counts as outside). InputError naming the image when no voxel holds the
// labels.
Surface label_surface(const LabelImage& image, const LabelSurfaceOptions& options = {});

}  // namespace phrenic::io
