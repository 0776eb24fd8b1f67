// A label image wherever a surface is taken (check, convert, register --target, compare, a case's
// surfaces): which labels, which face, and how its surface and contours are made (docs/labels.md).
#pragma once
#include <string>
#include <vector>

#include "io/label_contours.hpp"
#include "io/label_image.hpp"
#include "io/label_surface.hpp"
#include "io/slice_stack.hpp"

namespace phrenic::pipeline {

struct LabelInput {
  std::vector<int> labels;               // empty: every label but 0
  io::Face face = io::Face::All;
  int face_pieces = 0;                   // the face's largest pieces kept; 0: all
  io::LabelSurfaceOptions surface;       // its labels are replaced by `labels`
  io::ContourOptions contours;           // likewise

  bool is_default() const { return labels.empty() && face == io::Face::All && face_pieces == 0; }
};

// InputError naming the image, and listing the labels it holds, when one of `labels` is absent.
void check_labels_present(const io::LabelImage& image, const std::vector<int>& labels);

// The surface of the chosen labels (checked present), or its face when one is asked for.
io::Surface label_image_surface(const io::LabelImage& image, const LabelInput& in);

// The contours of the chosen labels.
io::SliceContours label_image_contours(const io::LabelImage& image, const LabelInput& in);

// InputError when label options are given for an input that is not a label image.
void refuse_label_options(const LabelInput& in, const std::string& path);

}  // namespace phrenic::pipeline
